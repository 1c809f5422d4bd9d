//! Cycle model of `rtl/pm_pg_processor.sv`, the photon gatherer's photon processor (seed
//! section 7.3.4): the same registers (`_q` in the RTL), updated at the same clock edges, the
//! same outputs (functions of the registers only). The FSM and its cycle counts are described
//! in the RTL's header and in docs/gatherer.md, "Processor"; the arithmetic is
//! [`crate::gatherer::datapath`].

use super::pg_queues::JobKind;
use crate::gatherer::config::{
    job_kind, job_width, PgConfig, PgMapConfig, CFG_W, K_MAX, MAP_CFG_FIELDS, STACK_DEPTH,
};
use crate::gatherer::datapath::{
    self, add, hemisphere_frame_q14, mul, phi_boundaries, photon_dir_q14, pow2, r2_normalise,
    recip_lut, FinishScale,
};
use crate::num::{Fp16, QDir};
use crate::packet::{layout, Family, PacketLayout};
use crate::params::Params;
use crate::sim::{
    get_bits, set_bits, CycleModel, Port, PortHandle, PortKind, PortMap, TraceSignal,
};

/// Width of the pg_res bus (Table 7.6).
pub const PG_RES_W: usize = 539;
/// `u32` words of a result.
pub const RES_WORDS: usize = PG_RES_W.div_ceil(32);

/// Inputs of one processor in one cycle.
#[derive(Clone, Copy, Debug)]
pub struct ProcIn<'a> {
    /// `cfg_i` (static configuration, pg_cfg_t words).
    pub cfg: &'a [u32],
    pub job_valid: bool,
    pub job_kind: JobKind,
    pub job_bits: &'a [u32],
    pub mem_req_ready: bool,
    pub mem_rsp_valid: bool,
    pub mem_rsp_data: &'a [u32],
    pub res_ready: bool,
}

/// A photon processor's cycle model, with the ports of `pm_pg_processor`. Every output depends
/// on registered state only (the top's model evaluates them before its inputs are known).
pub trait ProcModel {
    /// Asynchronous reset with `cfg_i` = `cfg`.
    fn reset(&mut self, cfg: &[u32]);
    fn job_ready(&self) -> bool;
    /// `mem_req_valid_o`, `mem_req_addr_o`.
    fn mem_req(&self) -> (bool, u32);
    /// `res_valid_o`, `res_o` (zero while not valid).
    fn res(&self) -> (bool, &[u32]);
    fn busy(&self) -> bool;
    fn tick(&mut self, i: &ProcIn);
    /// A one-line description of the state, for stuck-state reports.
    fn describe(&self) -> String;
}

/// FSM states, with the RTL's encodings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Idle = 0,
    Start = 1,
    Req = 2,
    Wait = 3,
    Exam = 4,
    Pop = 5,
    Loop = 6,
    Fin = 7,
    Res = 8,
}

/// The processor's inputs in one cycle (clock excepted), for composing it into a larger cycle
/// model without port buffers. Word slices are LSB-first like the ports.
#[derive(Clone, Copy, Debug)]
pub struct PgInputs<'a> {
    pub rst_n: bool,
    /// `cfg_i` ([`PgConfig::to_words`]).
    pub cfg: &'a [u32],
    pub job_valid: bool,
    pub job_kind: u8,
    /// `job_bits_i` (`JOB_W` bits).
    pub job_bits: &'a [u32],
    pub mem_req_ready: bool,
    pub mem_rsp_valid: bool,
    /// `mem_rsp_data_i`: four words, byte 0 in bits 7:0.
    pub mem_rsp_data: &'a [u32],
    pub res_ready: bool,
}

/// The processor's single-bit and address outputs (the result word is written separately).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PgOutputs {
    pub job_ready: bool,
    pub mem_req_valid: bool,
    pub mem_req_addr: u32,
    pub res_valid: bool,
    pub busy: bool,
}

/// One list entry's payload.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Pay {
    power: [Fp16; 3],
    ravg: u16,
    theta7: u8,
    phi7: u8,
}

/// Bit offsets of the job and result fields (from the packet layouts).
#[derive(Clone, Debug)]
struct Offsets {
    fg_tag: usize,
    fg_ofs: usize,
    fg_hit: usize,
    fg_y: usize,
    fg_wacc: usize,
    fg_wic: usize,
    fg_n: usize,
    fg_fd: usize,
    ca_tag: usize,
    ca_ofs: usize,
    ca_x: usize,
    ca_wacc: usize,
    ca_n: usize,
    ca_fd: usize,
    is_tag: usize,
    is_ofs: usize,
    is_x: usize,
    is_n: usize,
    res_ofs: usize,
    res_fp: usize,
    res_ep: usize,
    res_ravg: usize,
    res_pli: usize,
}

fn top_offset(l: &PacketLayout, name: &str) -> usize {
    l.field(name)
        .unwrap_or_else(|| panic!("{} has no field {name}", l.name))
        .offset
}

fn leaf_offset(l: &PacketLayout, path: &str) -> usize {
    l.leaves()
        .into_iter()
        .find(|f| f.path == path)
        .unwrap_or_else(|| panic!("{} has no leaf {path}", l.name))
        .offset
}

impl Offsets {
    fn new(params: &Params) -> Offsets {
        let fg = layout::<crate::ray_caster::packets::FgHit>(params);
        let ca = layout::<crate::controller::packets::CausticRequest>(params);
        let is = layout::<crate::controller::packets::IsRavgRequest>(params);
        let rf = layout::<crate::gatherer::packets::FgResult>(params);
        let ri = layout::<crate::gatherer::packets::IsRavgResult>(params);
        Offsets {
            fg_tag: top_offset(&fg, "tag"),
            fg_ofs: top_offset(&fg, "xo_yo"),
            fg_hit: top_offset(&fg, "hit"),
            fg_y: top_offset(&fg, "y"),
            fg_wacc: top_offset(&fg, "w_acc"),
            fg_wic: top_offset(&fg, "w_ic"),
            fg_n: leaf_offset(&fg, "f_p.n.theta"),
            fg_fd: leaf_offset(&fg, "f_p.f_d.r"),
            ca_tag: top_offset(&ca, "tag"),
            ca_ofs: top_offset(&ca, "xo_yo"),
            ca_x: top_offset(&ca, "x"),
            ca_wacc: top_offset(&ca, "w_acc"),
            ca_n: leaf_offset(&ca, "f_p.n.theta"),
            ca_fd: leaf_offset(&ca, "f_p.f_d.r"),
            is_tag: top_offset(&is, "tag"),
            is_ofs: top_offset(&is, "xo_yo"),
            is_x: top_offset(&is, "x"),
            is_n: top_offset(&is, "n"),
            res_ofs: top_offset(&rf, "xo_yo"),
            res_fp: top_offset(&rf, "fp_part"),
            res_ep: top_offset(&rf, "e_part"),
            res_ravg: top_offset(&ri, "r_avg"),
            res_pli: leaf_offset(&ri, "p_li[0]"),
        }
    }
}

/// The job's fields as the RTL's combinational decode sees them.
struct Job {
    tag: bool,
    ofs: u64,
    hit: bool,
    x: [u16; 3],
    n: QDir,
    w_acc: [Fp16; 3],
    w_ic: Fp16,
    f_d: [Fp16; 3],
}

struct Handles {
    rst_ni: PortHandle,
    cfg: PortHandle,
    job_valid: PortHandle,
    job_ready: PortHandle,
    job_kind: PortHandle,
    job_bits: PortHandle,
    req_valid: PortHandle,
    req_ready: PortHandle,
    req_addr: PortHandle,
    rsp_valid: PortHandle,
    rsp_data: PortHandle,
    res_valid: PortHandle,
    res_ready: PortHandle,
    res: PortHandle,
    busy: PortHandle,
}

/// The processor's registers.
#[derive(Clone, Debug)]
struct Regs {
    state: State,
    kind: u8,
    job: Vec<u32>,
    node: u32,
    rec: [u32; 4],
    stk_node: [u32; STACK_DEPTH],
    stk_b2: [u32; STACK_DEPTH],
    sp: usize,
    lst_d2: [u64; K_MAX],
    lst_node: [u32; K_MAX],
    lst_pay: [Pay; K_MAX],
    cnt: usize,
    idx: usize,
    sum: [Fp16; 3],
    cell: Vec<Fp16>,
    ravg: u16,
    found: bool,
    fstep: u8,
    p: Fp16,
    s: i32,
    v: [Fp16; 3],
    fp: [Fp16; 3],
    ep: [Fp16; 3],
}

impl Regs {
    fn new(params: &Params, job_words: usize) -> Regs {
        Regs {
            state: State::Idle,
            kind: 0,
            job: vec![0; job_words],
            node: 0,
            rec: [0; 4],
            stk_node: [0; STACK_DEPTH],
            stk_b2: [0; STACK_DEPTH],
            sp: 0,
            lst_d2: [0; K_MAX],
            lst_node: [0; K_MAX],
            lst_pay: [Pay::default(); K_MAX],
            cnt: 0,
            idx: 0,
            sum: [Fp16::ZERO; 3],
            cell: vec![Fp16::ZERO; params.c_j()],
            ravg: 0x7c00,
            found: false,
            fstep: 0,
            p: Fp16::ZERO,
            s: 0,
            v: [Fp16::ZERO; 3],
            fp: [Fp16::ZERO; 3],
            ep: [Fp16::ZERO; 3],
        }
    }

    /// The asynchronous reset: every register with a reset value (the stack and list storage
    /// have none).
    fn reset(&mut self) {
        self.state = State::Idle;
        self.kind = 0;
        self.job.fill(0);
        self.node = 0;
        self.rec = [0; 4];
        self.sp = 0;
        self.cnt = 0;
        self.idx = 0;
        self.sum = [Fp16::ZERO; 3];
        self.cell.fill(Fp16::ZERO);
        self.ravg = 0x7c00;
        self.found = false;
        self.fstep = 0;
        self.p = Fp16::ZERO;
        self.s = 0;
        self.v = [Fp16::ZERO; 3];
        self.fp = [Fp16::ZERO; 3];
        self.ep = [Fp16::ZERO; 3];
    }
}

/// The photon processor's cycle model.
pub struct PgProcessor {
    params: Params,
    ports: PortMap,
    h: Handles,
    off: Offsets,
    r: Regs,
    bounds: Vec<[i32; 2]>,
    /// Cycles spent per state, for figures.
    pub state_cycles: [u64; 9],
}

fn fp(v: u64) -> Fp16 {
    Fp16::from_bits(v as u16)
}

fn map_cfg(words: &[u32], base: usize) -> PgMapConfig {
    let mut at = base;
    let mut v = [0u64; 8];
    for (i, (_, w)) in MAP_CFG_FIELDS.iter().enumerate() {
        v[i] = get_bits(words, at, *w);
        at += w;
    }
    PgMapConfig {
        nodes: v[0] as u32,
        base: v[1] as u32,
        k: v[2] as u8,
        max_radius2: v[3],
        disc_lim: v[4],
        ff_en: v[5] != 0,
        scale: FinishScale {
            mant: fp(v[6]),
            exp: v[7] as u8 as i8,
        },
    }
}

impl PgProcessor {
    /// The processor for `params` (the RTL is generated for [`Params::HARDWARE`]).
    pub fn new(params: &Params) -> PgProcessor {
        let jw = job_width(params);
        let rw = crate::gatherer::packets::GatherResult::bus_width(params);
        let ports = PortMap::new(vec![
            Port::input("rst_ni", 1),
            Port::input("job_valid_i", 1),
            Port::output("job_ready_o", 1),
            Port::input("job_kind_i", 2),
            Port::input("job_bits_i", jw).handshake("job_valid_i", Some("job_ready_o")),
            Port::output("mem_req_valid_o", 1),
            Port::input("mem_req_ready_i", 1),
            Port::output("mem_req_addr_o", 32)
                .handshake("mem_req_valid_o", Some("mem_req_ready_i")),
            Port::input("mem_rsp_valid_i", 1),
            Port::input("mem_rsp_data_i", 128).handshake("mem_rsp_valid_i", None),
            // Declared second in the RTL; Verilator 5.006 lays packed-struct ports out after
            // the plain ones of their storage class, and the buffers follow its header.
            Port::input("cfg_i", CFG_W),
            Port::output("res_valid_o", 1),
            Port::input("res_ready_i", 1),
            Port::output("res_o", rw)
                .kind(PortKind::Packet("pg_res"))
                .handshake("res_valid_o", Some("res_ready_i")),
            Port::output("busy_o", 1),
        ]);
        let h = Handles {
            rst_ni: ports.handle("rst_ni"),
            cfg: ports.handle("cfg_i"),
            job_valid: ports.handle("job_valid_i"),
            job_ready: ports.handle("job_ready_o"),
            job_kind: ports.handle("job_kind_i"),
            job_bits: ports.handle("job_bits_i"),
            req_valid: ports.handle("mem_req_valid_o"),
            req_ready: ports.handle("mem_req_ready_i"),
            req_addr: ports.handle("mem_req_addr_o"),
            rsp_valid: ports.handle("mem_rsp_valid_i"),
            rsp_data: ports.handle("mem_rsp_data_i"),
            res_valid: ports.handle("res_valid_o"),
            res_ready: ports.handle("res_ready_i"),
            res: ports.handle("res_o"),
            busy: ports.handle("busy_o"),
        };
        PgProcessor {
            params: *params,
            off: Offsets::new(params),
            r: Regs::new(params, jw.div_ceil(32)),
            bounds: phi_boundaries(params.c_j_phi),
            ports,
            h,
            state_cycles: [0; 9],
        }
    }

    /// The configuration words for `cfg_i`.
    pub fn cfg_words(cfg: &PgConfig) -> Vec<u32> {
        cfg.to_words()
    }

    /// The current FSM state.
    pub fn state(&self) -> State {
        self.r.state
    }

    fn job(&self) -> Job {
        let w = &self.r.job;
        let o = &self.off;
        let pos = |at: usize| {
            [
                get_bits(w, at, 16) as u16,
                get_bits(w, at + 16, 16) as u16,
                get_bits(w, at + 32, 16) as u16,
            ]
        };
        let rgb = |at: usize| {
            [
                fp(get_bits(w, at, 16)),
                fp(get_bits(w, at + 16, 16)),
                fp(get_bits(w, at + 32, 16)),
            ]
        };
        let dir = |at: usize| QDir {
            theta: get_bits(w, at, 16) as u16,
            phi: get_bits(w, at + 16, 16) as u16,
        };
        match self.r.kind {
            job_kind::FINAL_GATHER => Job {
                tag: get_bits(w, o.fg_tag, 1) != 0,
                ofs: get_bits(w, o.fg_ofs, 8),
                hit: get_bits(w, o.fg_hit, 1) != 0,
                x: pos(o.fg_y),
                n: dir(o.fg_n),
                w_acc: rgb(o.fg_wacc),
                w_ic: fp(get_bits(w, o.fg_wic, 16)),
                f_d: rgb(o.fg_fd),
            },
            job_kind::CAUSTIC => Job {
                tag: get_bits(w, o.ca_tag, 1) != 0,
                ofs: get_bits(w, o.ca_ofs, 8),
                hit: true,
                x: pos(o.ca_x),
                n: dir(o.ca_n),
                w_acc: rgb(o.ca_wacc),
                w_ic: fp(get_bits(w, o.fg_wic, 16)),
                f_d: rgb(o.ca_fd),
            },
            _ => Job {
                tag: get_bits(w, o.is_tag, 1) != 0,
                ofs: get_bits(w, o.is_ofs, 8),
                hit: true,
                x: pos(o.is_x),
                n: dir(o.is_n),
                w_acc: [Fp16::ZERO; 3],
                w_ic: fp(get_bits(w, o.fg_wic, 16)),
                f_d: [Fp16::ZERO; 3],
            },
        }
    }

    fn map(&self, cfg: &[u32]) -> PgMapConfig {
        if self.r.kind == job_kind::CAUSTIC {
            map_cfg(cfg, MAP_CFG_FIELDS.iter().map(|f| f.1).sum())
        } else {
            map_cfg(cfg, 0)
        }
    }

    fn full_and_bound(&self, mc: &PgMapConfig) -> (bool, u64) {
        let r = &self.r;
        let full = r.cnt == usize::from(mc.k) && mc.k != 0;
        let last = if r.cnt == 0 {
            0
        } else {
            r.lst_d2[(r.cnt - 1) % K_MAX]
        };
        (full, if full { last } else { mc.max_radius2 })
    }

    /// The outputs for the current registers (and the static `cfg`); the result word (the
    /// `res_o` bus, [`crate::gatherer::packets::GatherResult::bus_width`] bits) goes to `res`.
    pub fn outputs(&self, cfg: &[u32], res: &mut [u32]) -> PgOutputs {
        let r = &self.r;
        let mem_req_addr = if r.state == State::Req {
            let mc = self.map(cfg);
            mc.base
                .wrapping_add(64)
                .wrapping_add(r.node.wrapping_sub(1) << 4)
        } else {
            0
        };
        self.result_word(res);
        PgOutputs {
            job_ready: r.state == State::Idle,
            mem_req_valid: r.state == State::Req,
            mem_req_addr,
            res_valid: r.state == State::Res,
            busy: r.state != State::Idle,
        }
    }

    fn result_word(&self, res: &mut [u32]) {
        let r = &self.r;
        res.fill(0);
        if r.state == State::Res {
            let j = self.job();
            let o = &self.off;
            set_bits(res, 0, 1, j.tag.into());
            set_bits(res, 1, 2, r.kind.min(2).into());
            set_bits(res, o.res_ofs, 8, j.ofs);
            match r.kind {
                job_kind::FINAL_GATHER | job_kind::CAUSTIC => {
                    for c in 0..3 {
                        set_bits(res, o.res_fp + 16 * c, 16, r.fp[c].to_bits().into());
                        if r.kind == job_kind::FINAL_GATHER {
                            set_bits(res, o.res_ep + 16 * c, 16, r.ep[c].to_bits().into());
                        }
                    }
                }
                _ => {
                    set_bits(res, o.res_ravg, 16, r.ravg.into());
                    for (i, c) in r.cell.iter().enumerate() {
                        set_bits(res, o.res_pli + 16 * i, 16, c.to_bits().into());
                    }
                }
            }
        }
    }

    /// The asynchronous reset.
    pub fn reset(&mut self) {
        self.r.reset();
    }

    /// The rising clock edge with inputs `i` (an active reset in `i` resets instead).
    pub fn clock(&mut self, i: &PgInputs<'_>) {
        if !i.rst_n {
            self.r.reset();
            return;
        }
        self.step(i);
    }

    /// The clock edge (reset inactive): the RTL's always_comb next-state logic.
    fn step(&mut self, i: &PgInputs<'_>) {
        let cfg = i.cfg;
        self.state_cycles[self.r.state as usize] += 1;
        match self.r.state {
            State::Idle => {
                if i.job_valid {
                    let r = &mut self.r;
                    r.kind = i.job_kind & 3;
                    let n = r.job.len();
                    r.job.copy_from_slice(&i.job_bits[..n]);
                    r.sp = 0;
                    r.cnt = 0;
                    r.idx = 0;
                    r.sum = [Fp16::ZERO; 3];
                    r.cell.fill(Fp16::ZERO);
                    r.ravg = 0x7c00;
                    r.found = false;
                    r.fstep = 0;
                    r.state = State::Start;
                }
            }
            State::Start => {
                let mc = self.map(cfg);
                let j = self.job();
                let zero =
                    (self.r.kind == job_kind::FINAL_GATHER && !j.hit) || mc.nodes == 0 || mc.k == 0;
                self.r.node = 1;
                self.r.state = if zero { State::Loop } else { State::Req };
            }
            State::Req => {
                if i.mem_req_ready {
                    self.r.state = State::Wait;
                }
            }
            State::Wait => {
                if i.mem_rsp_valid {
                    self.r.rec.copy_from_slice(&i.mem_rsp_data[..4]);
                    self.r.state = State::Exam;
                }
            }
            State::Exam => self.examine(cfg),
            State::Pop => {
                let mc = self.map(cfg);
                let (_, bound) = self.full_and_bound(&mc);
                let r = &mut self.r;
                if r.sp == 0 {
                    r.idx = 0;
                    r.state = State::Loop;
                } else {
                    let top = (r.sp - 1) % STACK_DEPTH;
                    r.sp -= 1;
                    if u64::from(r.stk_b2[top]) <= bound {
                        r.node = r.stk_node[top];
                        r.state = State::Req;
                    }
                }
            }
            State::Loop => self.list_step(),
            State::Fin => self.finish_step(cfg),
            State::Res => {
                if i.res_ready {
                    self.r.state = State::Idle;
                }
            }
        }
    }

    fn examine(&mut self, cfg: &[u32]) {
        let mc = self.map(cfg);
        let j = self.job();
        let (full, _) = self.full_and_bound(&mc);
        let r = &mut self.r;
        let rec = r.rec;
        let rp = [
            get_bits(&rec, 0, 16) as u16,
            get_bits(&rec, 16, 16) as u16,
            get_bits(&rec, 32, 16) as u16,
        ];
        let ravg = get_bits(&rec, 96, 16) as u16;
        let axis = get_bits(&rec, 112, 2) as usize;
        let theta7 = get_bits(&rec, 114, 7) as u8;
        let phi7 = get_bits(&rec, 121, 7) as u8;
        let dd: Vec<i64> = (0..3)
            .map(|a| i64::from(rp[a]) - i64::from(j.x[a]))
            .collect();
        let d2: u64 = dd.iter().map(|d| (d * d) as u64).sum();
        let nrm = datapath::dir_q14(j.n);
        let wq = photon_dir_q14(theta7, phi7);
        let ff_dot: i64 = (0..3).map(|a| i64::from(wq[a]) * i64::from(nrm[a])).sum();
        let disc_dot: i64 = (0..3).map(|a| dd[a] * i64::from(nrm[a])).sum();
        let disc_lhs = u128::from(disc_dot.unsigned_abs()) << 8;
        let acc = d2 <= mc.max_radius2
            && (!mc.ff_en || ff_dot < 0)
            && disc_lhs <= u128::from(mc.disc_lim);
        let key = (d2, r.node);
        let pos = (0..r.cnt.min(K_MAX))
            .filter(|&i| (r.lst_d2[i], r.lst_node[i]) < key)
            .count();
        let lt_last = r.cnt != 0 && key < (r.lst_d2[r.cnt - 1], r.lst_node[r.cnt - 1]);
        if acc && (!full || lt_last) {
            for i in (pos + 1..K_MAX).rev() {
                r.lst_d2[i] = r.lst_d2[i - 1];
                r.lst_node[i] = r.lst_node[i - 1];
                r.lst_pay[i] = r.lst_pay[i - 1];
            }
            let p = pos % K_MAX;
            r.lst_d2[p] = d2;
            r.lst_node[p] = r.node;
            r.lst_pay[p] = Pay {
                power: [
                    fp(get_bits(&rec, 48, 16)),
                    fp(get_bits(&rec, 64, 16)),
                    fp(get_bits(&rec, 80, 16)),
                ],
                ravg,
                theta7,
                phi7,
            };
            if !full {
                r.cnt += 1;
            }
        }
        let a = axis.min(2);
        let delta = i64::from(j.x[a]) - i64::from(rp[a]);
        let node = u64::from(r.node);
        let has_kids = axis != 3 && 2 * node <= u64::from(mc.nodes);
        let (near, far) = if delta <= 0 {
            (2 * node, 2 * node + 1)
        } else {
            (2 * node + 1, 2 * node)
        };
        if has_kids && far <= u64::from(mc.nodes) {
            let s = r.sp % STACK_DEPTH;
            r.stk_node[s] = far as u32;
            r.stk_b2[s] = (delta * delta) as u32;
            r.sp += 1;
        }
        if has_kids && near <= u64::from(mc.nodes) {
            r.node = near as u32;
            r.state = State::Req;
        } else {
            r.state = State::Pop;
        }
    }

    fn list_step(&mut self) {
        let r = &self.r;
        let is = r.kind == job_kind::IS_RAVG;
        if r.idx == r.cnt {
            self.r.state = if is { State::Res } else { State::Fin };
            self.r.fstep = 0;
            return;
        }
        let ent = r.lst_pay[r.idx % K_MAX];
        if is {
            let j = self.job();
            let frame = hemisphere_frame_q14(j.n);
            let v = photon_dir_q14(ent.theta7, ent.phi7);
            let w = [-v[0], -v[1], -v[2]];
            // The RTL always computes a cell; it is written only when w_z > 0.
            let cell = datapath::energy_cell(w, &frame, self.params.c_j_theta, &self.bounds);
            if let Some(c) = cell {
                let lum = datapath::luminance(ent.power);
                self.r.cell[c] = add(self.r.cell[c], lum);
            }
            if !self.r.found && ent.ravg != 0x7c00 {
                self.r.ravg = ent.ravg;
                self.r.found = true;
            }
        } else {
            for c in 0..3 {
                self.r.sum[c] = add(self.r.sum[c], ent.power[c]);
            }
        }
        self.r.idx += 1;
    }

    fn finish_step(&mut self, cfg: &[u32]) {
        let mc = self.map(cfg);
        let j = self.job();
        let (_, bound) = self.full_and_bound(&mc);
        let r = &mut self.r;
        let step = r.fstep;
        r.fstep = (r.fstep + 1) & 7;
        match step {
            0 => {
                let (e, idx) = r2_normalise(bound);
                r.p = mul(mc.scale.mant, recip_lut()[idx]);
                r.s = i32::from(mc.scale.exp) - e as i32;
            }
            1 => r.v = [0, 1, 2].map(|c| mul(r.sum[c], r.p)),
            2 => r.v = [0, 1, 2].map(|c| pow2(r.v[c], r.s)),
            3 => r.v = [0, 1, 2].map(|c| mul(r.v[c], j.f_d[c])),
            4 => {
                r.fp = [0, 1, 2].map(|c| mul(j.w_acc[c], r.v[c]));
                if r.kind != job_kind::FINAL_GATHER {
                    r.state = State::Res;
                }
            }
            _ => {
                r.ep = [0, 1, 2].map(|c| mul(j.w_ic, r.v[c]));
                r.state = State::Res;
            }
        }
    }
}

impl CycleModel for PgProcessor {
    fn top(&self) -> &str {
        "pm_pg_processor"
    }
    fn ports(&self) -> &PortMap {
        &self.ports
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        let h = &self.h;
        if h.rst_ni.get(inp) == 0 {
            self.r.reset();
        }
        let o = self.outputs(h.cfg.words(inp), h.res.words_mut(out));
        h.job_ready.set(out, o.job_ready.into());
        h.req_valid.set(out, o.mem_req_valid.into());
        h.req_addr.set(out, o.mem_req_addr.into());
        h.res_valid.set(out, o.res_valid.into());
        h.busy.set(out, o.busy.into());
    }
    fn tick(&mut self, inp: &[u32]) {
        let h = &self.h;
        let i = PgInputs {
            rst_n: h.rst_ni.get(inp) != 0,
            cfg: h.cfg.words(inp),
            job_valid: h.job_valid.get(inp) != 0,
            job_kind: h.job_kind.get(inp) as u8,
            job_bits: h.job_bits.words(inp),
            mem_req_ready: h.req_ready.get(inp) != 0,
            mem_rsp_valid: h.rsp_valid.get(inp) != 0,
            mem_rsp_data: h.rsp_data.words(inp),
            res_ready: h.res_ready.get(inp) != 0,
        };
        self.clock(&i);
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        [
            ("state_q", 4),
            ("node_q", 32),
            ("sp_q", 6),
            ("cnt_q", 7),
            ("idx_q", 7),
        ]
        .iter()
        .map(|(p, w)| TraceSignal {
            path: p.to_string(),
            width: *w,
        })
        .collect()
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        values.clear();
        values.extend([
            self.r.state as u64,
            self.r.node.into(),
            self.r.sp as u64,
            self.r.cnt as u64,
            self.r.idx as u64,
        ]);
    }
}

// The processor behind the top's processor interface: its outputs depend on registers and the
// static `cfg_i` only, so they are computed once per clock edge and served from here.

/// A [`PgProcessor`] as a [`ProcModel`].
pub struct PgProcPort {
    p: PgProcessor,
    cfg: Vec<u32>,
    out: PgOutputs,
    res: [u32; RES_WORDS],
}

impl PgProcPort {
    pub fn new(params: &Params) -> Self {
        PgProcPort {
            p: PgProcessor::new(params),
            cfg: Vec::new(),
            out: PgOutputs::default(),
            res: [0; RES_WORDS],
        }
    }

    /// The wrapped processor (state, per-state cycle counts).
    pub fn processor(&self) -> &PgProcessor {
        &self.p
    }

    fn refresh(&mut self) {
        self.out = self.p.outputs(&self.cfg, &mut self.res);
    }
}

impl ProcModel for PgProcPort {
    fn reset(&mut self, cfg: &[u32]) {
        self.cfg.clear();
        self.cfg.extend_from_slice(cfg);
        self.p.reset();
        self.refresh();
    }
    #[inline]
    fn job_ready(&self) -> bool {
        self.out.job_ready
    }
    #[inline]
    fn mem_req(&self) -> (bool, u32) {
        (self.out.mem_req_valid, self.out.mem_req_addr)
    }
    #[inline]
    fn res(&self) -> (bool, &[u32]) {
        (self.out.res_valid, &self.res)
    }
    #[inline]
    fn busy(&self) -> bool {
        self.out.busy
    }
    fn tick(&mut self, i: &ProcIn) {
        self.p.clock(&PgInputs {
            rst_n: true,
            cfg: i.cfg,
            job_valid: i.job_valid,
            job_kind: i.job_kind as u8,
            job_bits: i.job_bits,
            mem_req_ready: i.mem_req_ready,
            mem_rsp_valid: i.mem_rsp_valid,
            mem_rsp_data: i.mem_rsp_data,
            res_ready: i.res_ready,
        });
        if self.cfg != i.cfg {
            self.cfg.clear();
            self.cfg.extend_from_slice(i.cfg);
        }
        self.refresh();
    }
    fn describe(&self) -> String {
        format!(
            "pm_pg_processor {:?}, busy {}, mem_req {:?}",
            self.p.state(),
            self.out.busy,
            self.mem_req()
        )
    }
}
