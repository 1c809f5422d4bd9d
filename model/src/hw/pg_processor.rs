//! Cycle model of `rtl/pm_pg_processor.sv`, the photon gatherer's pipelined, multithreaded
//! photon processor (seed section 7.3.4, Figure 7.3; Table 7.6 results): the same registers
//! (`_q` in the RTL) and memories (registered-read arrays, read-first), updated at the same
//! clock edges, the same outputs (functions of the registers only). The micro-architecture
//! (threads, check pipeline S0..S3, k-list insertion pipeline I0..I7 over bank memories, stack
//! pops, finish unit) is described in the RTL's header and in docs/gatherer.md, "Processor";
//! the arithmetic is [`crate::gatherer::datapath`], the traversal addresses
//! [`crate::gatherer::config::record_addr`]. Stimulus `testbench/src/stim/pg_processor.rs`,
//! test `testbench/tests/pg_processor.rs`; the functional answers it must equal are
//! [`crate::gatherer::functional`].

use crate::gatherer::config::{
    job_kind, job_width, record_addr, PgMapConfig, CFG_W, K_MAX, LIST_BANKS, LIST_ROW,
    MAP_CFG_FIELDS, PG_MEM_ID_W, PG_THREADS, STACK_DEPTH,
};
use crate::gatherer::datapath::{
    self, add, dot_q14, mul, mul_q14, phi_boundaries, photon_angles_q14, pow2, r2_normalise,
    recip_lut, sin_q14, FinishScale,
};
use crate::gatherer::packets::GatherResult;
use crate::num::{Fp16, QDir};
use crate::packet::{layout, Family, PacketLayout, MAX_TABLE_CELLS};
use crate::params::Params;
use crate::sim::{get_bits, set_bits, CycleModel, PortKind, PortMap, TraceSignal};

/// Width of the pg_res bus (Table 7.6).
pub const PG_RES_W: usize = 539;
/// `u32` words of a result.
pub const RES_WORDS: usize = PG_RES_W.div_ceil(32);

crate::ports! {
    /// Ports of `pm_pg_processor` (any `Threads`: the ports do not depend on it).
    pub struct PgProcessorPorts(params: &Params) {
        rst_ni: input(1),
        job_valid_i: input(1),
        job_ready_o: output(1),
        job_kind_i: input(2),
        job_bits_i: input(job_width(params)).handshake("job_valid_i", Some("job_ready_o")),
        mem_req_valid_o: output(1),
        mem_req_ready_i: input(1),
        mem_req_addr_o: output(32).handshake("mem_req_valid_o", Some("mem_req_ready_i")),
        mem_req_id_o: output(PG_MEM_ID_W).handshake("mem_req_valid_o", Some("mem_req_ready_i")),
        mem_rsp_valid_i: input(1),
        mem_rsp_id_i: input(PG_MEM_ID_W).handshake("mem_rsp_valid_i", None),
        mem_rsp_data_i: input(128).handshake("mem_rsp_valid_i", None),
        // Declared second in the RTL; Verilator 5.006 lays packed-struct ports out after the
        // plain ones of their storage class, and the buffers follow its header.
        cfg_i: input(CFG_W),
        res_valid_o: output(1),
        res_ready_i: input(1),
        res_o: output(GatherResult::bus_width(params))
            .kind(PortKind::Packet("pg_res"))
            .handshake("res_valid_o", Some("res_ready_i")),
        busy_o: output(1),
    }
}

/// A thread's state (`th_e`, the RTL's encodings).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ThState {
    /// No job.
    #[default]
    Free = 0,
    /// The query normal is being computed.
    Setup = 1,
    /// Its node is to be read.
    Req = 2,
    /// Its read is outstanding, buffered, or its record is in S1..S3.
    Wait = 3,
    /// The next node comes from the stack.
    Pop = 4,
    /// Its stack read is in flight.
    PopW = 5,
    /// Traversal over; waiting for the finish unit.
    Done = 6,
    /// The finish unit reads its list.
    Fin = 7,
}

/// The finish unit's state (`f_e`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FinState {
    #[default]
    Idle = 0,
    Wait = 1,
    Load = 2,
    Frame = 3,
    List = 4,
    Drain = 5,
    R0 = 6,
    R1 = 7,
    R2 = 8,
    R3 = 9,
    R4 = 10,
    R5 = 11,
    R6 = 12,
    R7 = 13,
    Res = 14,
}

/// Deliberate deviations from the RTL, to prove that lockstep catches them (never set
/// outside the mutation tests).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProcMutation {
    /// A response is buffered for thread `id ^ 1` instead of `id` (a wrong tag routing).
    SwapTag,
    /// The insertion breaks ties of dist2 by the larger node (a wrong list order; shows only
    /// where two candidates of a list are equally far).
    TieLargerNode,
    /// The bound is taken from list position k instead of k - 1 (a wrong bound: more reads).
    BoundOffByOne,
    /// The far child is pushed even when already beyond the bound (an extra record read).
    NoEarlyCull,
}

/// A list entry's payload (`pay_t`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Pay {
    power: [Fp16; 3],
    ravg: u16,
    theta7: u8,
    phi7: u8,
}

/// A list entry (`ent_t`): the key `(d2, node)` and the payload.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Ent {
    d2: u64,
    node: u32,
    pay: Pay,
}

impl Ent {
    fn lt(&self, o: &Ent, tie_larger: bool) -> bool {
        if tie_larger {
            self.d2 < o.d2 || (self.d2 == o.d2 && self.node > o.node)
        } else {
            (self.d2, self.node) < (o.d2, o.node)
        }
    }
}

/// One thread's registers (`th_*_q`).
#[derive(Clone, Copy, Debug, Default)]
struct Thread {
    state: ThState,
    kind: u8,
    qx: [u16; 3],
    qn: [i32; 3],
    node: u32,
    sp: usize,
    cnt: usize,
    full: bool,
    bd2: u64,
}

/// The op of a pipeline stage: valid, read-out (else a record), thread, read-out row.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Op {
    v: bool,
    ro: bool,
    th: usize,
    row: usize,
}

/// S2's registers.
#[derive(Clone, Copy, Debug, Default)]
struct S2 {
    op: Op,
    node: u32,
    dd: [i64; 3],
    sq: [u64; 3],
    psc: [i32; 4],
    pay: Pay,
    axis: u8,
}

/// S3's registers.
#[derive(Clone, Copy, Debug, Default)]
struct S3 {
    op: Op,
    node: u32,
    d2: u64,
    wq: [i32; 3],
    disc: u64,
    b2: u64,
    nbit: bool,
    axis: u8,
    pay: Pay,
}

/// An insertion stage's registers (`iv_q` .. `icnt_q`).
#[derive(Clone, Copy, Debug, Default)]
struct Ins {
    op: Op,
    c: Ent,
    cv: bool,
    cnt: usize,
}

/// The job fields the RTL's `decode_job` gives.
#[derive(Clone, Copy, Debug, Default)]
struct JobFields {
    hit: bool,
    tag: bool,
    ofs: u64,
    x: [u16; 3],
    dir: QDir,
    w_acc: [Fp16; 3],
    f_d: [Fp16; 3],
    w_ic: Fp16,
}

/// The finish unit's registers (`f_*_q`, `e*_q`).
#[derive(Clone, Debug, Default)]
struct Finish {
    st: FinState,
    th: usize,
    ptr: usize,
    kind: u8,
    tag: bool,
    ofs: u64,
    wacc: [Fp16; 3],
    fd: [Fp16; 3],
    wic: Fp16,
    n: usize,
    r2: u64,
    sc: [i32; 4],
    fr: [[i32; 3]; 3],
    ronext: usize,
    rowait: u8,
    row: [Pay; LIST_ROW],
    rowv: bool,
    idx: usize,
    sum: [Fp16; 3],
    ravg: u16,
    found: bool,
    e: u32,
    ri: usize,
    lut: Fp16,
    p: Fp16,
    s: i32,
    v: [Fp16; 3],
    fp: [Fp16; 3],
    ep: [Fp16; 3],
    e1_v: bool,
    e2_v: bool,
    e3_v: bool,
    e4_v: bool,
    e1_sc: [i32; 4],
    e1_m: [Fp16; 3],
    e2_w: [i32; 3],
    e2_la: Fp16,
    e2_mb: Fp16,
    e3_w: [i64; 3],
    e3_lum: Fp16,
    e4_ix: usize,
    e4_ok: bool,
    e4_lum: Fp16,
}

/// Most threads a processor can have (one read tag each).
const MAX_THREADS: usize = 1 << PG_MEM_ID_W;

/// The threads' registers, with the set of threads written since the set was last cleared:
/// writes go through `IndexMut`, which marks the thread, so that [`Regs::sync_from`] copies
/// only the threads the last edge wrote (most threads wait for memory and keep their state).
/// Reads index it by thread or take the first threads (`th[..nt]`).
#[derive(Clone, Copy, Debug)]
struct Threads {
    t: [Thread; MAX_THREADS],
    /// Bit i: thread i was written.
    dirty: u64,
}

const _: () = assert!(
    MAX_THREADS <= u64::BITS as usize,
    "one dirty bit per thread"
);

impl std::ops::Index<usize> for Threads {
    type Output = Thread;
    fn index(&self, i: usize) -> &Thread {
        &self.t[i]
    }
}

impl std::ops::Index<std::ops::RangeTo<usize>> for Threads {
    type Output = [Thread];
    fn index(&self, r: std::ops::RangeTo<usize>) -> &[Thread] {
        &self.t[r]
    }
}

impl std::ops::IndexMut<usize> for Threads {
    fn index_mut(&mut self, i: usize) -> &mut Thread {
        self.dirty |= 1 << i;
        &mut self.t[i]
    }
}

/// Every register with a reset (the memories' contents and read registers have none). Fixed
/// sizes (the first `threads` threads, `c_j` cells are used), so that a copy per cycle does
/// not allocate.
#[derive(Clone, Debug)]
struct Regs {
    th: Threads,
    su1_v: bool,
    su1_th: usize,
    su1_dir: QDir,
    su2_v: bool,
    su2_th: usize,
    su2_sc: [i32; 4],
    rq_v: bool,
    rq_addr: u32,
    rq_id: usize,
    rq_ptr: usize,
    rsp_full: [bool; MAX_THREADS],
    sc_ptr: usize,
    pop_ptr: usize,
    pk_v: bool,
    pk_th: usize,
    s1: Op,
    s2: S2,
    s3: S3,
    ins: [Ins; LIST_BANKS],
    f: Finish,
    /// The finish unit's energy cells (`f_cell_q`).
    f_cell: [Fp16; MAX_TABLE_CELLS],
}

impl Regs {
    fn new() -> Regs {
        Regs {
            th: Threads {
                t: [Thread::default(); MAX_THREADS],
                dirty: 0,
            },
            su1_v: false,
            su1_th: 0,
            su1_dir: QDir { theta: 0, phi: 0 },
            su2_v: false,
            su2_th: 0,
            su2_sc: [0; 4],
            rq_v: false,
            rq_addr: 0,
            rq_id: 0,
            rq_ptr: 0,
            rsp_full: [false; MAX_THREADS],
            sc_ptr: 0,
            pop_ptr: 0,
            pk_v: false,
            pk_th: 0,
            s1: Op::default(),
            s2: S2::default(),
            s3: S3::default(),
            ins: [Ins::default(); LIST_BANKS],
            f: Finish {
                ravg: 0x7c00,
                ..Finish::default()
            },
            f_cell: [Fp16::ZERO; MAX_TABLE_CELLS],
        }
    }

    /// Make `self`, which holds the registers of the edge before `o`'s, equal to `o`: the
    /// threads `o`'s edge wrote and every other register (the destructuring names every field,
    /// so a new register cannot be forgotten here). Clears the written set for the next edge.
    fn sync_from(&mut self, o: &Regs) {
        let Regs {
            th,
            su1_v,
            su1_th,
            su1_dir,
            su2_v,
            su2_th,
            su2_sc,
            rq_v,
            rq_addr,
            rq_id,
            rq_ptr,
            rsp_full,
            sc_ptr,
            pop_ptr,
            pk_v,
            pk_th,
            s1,
            s2,
            s3,
            ins,
            f,
            f_cell,
        } = o;
        let mut d = th.dirty;
        while d != 0 {
            let i = d.trailing_zeros() as usize;
            self.th.t[i] = th.t[i];
            d &= d - 1;
        }
        self.th.dirty = 0;
        self.su1_v = *su1_v;
        self.su1_th = *su1_th;
        self.su1_dir = *su1_dir;
        self.su2_v = *su2_v;
        self.su2_th = *su2_th;
        self.su2_sc = *su2_sc;
        self.rq_v = *rq_v;
        self.rq_addr = *rq_addr;
        self.rq_id = *rq_id;
        self.rq_ptr = *rq_ptr;
        self.rsp_full = *rsp_full;
        self.sc_ptr = *sc_ptr;
        self.pop_ptr = *pop_ptr;
        self.pk_v = *pk_v;
        self.pk_th = *pk_th;
        self.s1 = *s1;
        self.s2 = *s2;
        self.s3 = *s3;
        self.ins = *ins;
        self.f.clone_from(f);
        self.f_cell = *f_cell;
    }
}

/// The memories and their read registers (no reset).
#[derive(Clone, Debug)]
struct Mems {
    job: Vec<Vec<u32>>,
    job_rdata: Vec<u32>,
    rsp: Vec<[u32; 4]>,
    rsp_rdata: [u32; 4],
    stk: Vec<(u32, u32)>,
    stk_rdata: (u32, u32),
    bank: Vec<Vec<[Ent; LIST_ROW]>>,
    bank_rdata: Vec<[Ent; LIST_ROW]>,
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

    /// The RTL's `decode_job`.
    fn decode(&self, w: &[u32], kind: u8) -> JobFields {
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
        match kind & 3 {
            job_kind::FINAL_GATHER => JobFields {
                hit: get_bits(w, self.fg_hit, 1) != 0,
                tag: get_bits(w, self.fg_tag, 1) != 0,
                ofs: get_bits(w, self.fg_ofs, 8),
                x: pos(self.fg_y),
                dir: dir(self.fg_n),
                w_acc: rgb(self.fg_wacc),
                f_d: rgb(self.fg_fd),
                w_ic: fp(get_bits(w, self.fg_wic, 16)),
            },
            job_kind::CAUSTIC => JobFields {
                hit: true,
                tag: get_bits(w, self.ca_tag, 1) != 0,
                ofs: get_bits(w, self.ca_ofs, 8),
                x: pos(self.ca_x),
                dir: dir(self.ca_n),
                w_acc: rgb(self.ca_wacc),
                f_d: rgb(self.ca_fd),
                w_ic: Fp16::ZERO,
            },
            _ => JobFields {
                hit: true,
                tag: get_bits(w, self.is_tag, 1) != 0,
                ofs: get_bits(w, self.is_ofs, 8),
                x: pos(self.is_x),
                dir: dir(self.is_n),
                ..JobFields::default()
            },
        }
    }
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

/// Round robin: the first requester at or after `ptr` (0 if none), as the RTL's `rr_pick`.
/// (A mask and a rotate-free search: the scan with a modulo per candidate was a hot spot of
/// the model, called several times per cycle over 32 threads.)
fn rr_pick(req: impl Fn(usize) -> bool, ptr: usize, n: usize) -> usize {
    debug_assert!((1..=64).contains(&n));
    let mask = (0..n).fold(0u64, |m, j| m | (u64::from(req(j)) << j));
    let at_or_after = mask & (u64::MAX << (ptr % n));
    let pick = if at_or_after != 0 { at_or_after } else { mask };
    if pick == 0 {
        0
    } else {
        pick.trailing_zeros() as usize
    }
}

/// The RTL's `bound_of`.
fn bound_of(t: &Thread, mc: &PgMapConfig) -> u64 {
    if t.full {
        t.bd2
    } else {
        mc.max_radius2
    }
}

/// The pipelined photon processor's cycle model.
pub struct PgProcessor {
    /// The port handles (public so that parents and stimuli share them).
    pub p: PgProcessorPorts,
    params: Params,
    threads: usize,
    off: Offsets,
    bounds: Vec<[i32; 2]>,
    /// `cfg_q` (the registered `cfg_i`, loaded at every edge) and its two maps decoded.
    cfg_words: Vec<u32>,
    maps: [PgMapConfig; 2],
    r: Regs,
    /// The next registers (computed from `r` at each edge, then swapped in). Between edges it
    /// holds the registers before the last edge, which [`Regs::sync_from`] brings up to `r`.
    next: Regs,
    /// `next` is not the edge before `r` (after a reset): the next edge copies all of `r`.
    next_stale: bool,
    m: Mems,
    /// Deliberate model bug for mutation tests (never set outside them).
    pub mutation: Option<ProcMutation>,
    /// Counters for figures (not registers of the RTL).
    pub stats: ProcStats,
}

/// Work counted by the model (for figures; not in the RTL).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ProcStats {
    pub cycles: u64,
    /// Records that entered the check pipeline.
    pub records: u64,
    /// Read-out ops (list rows read by the finish unit).
    pub readouts: u64,
    /// Records accepted into a list.
    pub inserted: u64,
    /// Stack entries popped and culled.
    pub culled: u64,
    /// Far children not pushed because already beyond the bound.
    pub early_culled: u64,
    pub jobs: u64,
    pub results: u64,
    /// Cycles with a record in S1.
    pub busy_s1: u64,
}

impl PgProcessor {
    /// The processor for `params` with the RTL's default thread count
    /// ([`PG_THREADS`]; the RTL is generated for [`Params::HARDWARE`]).
    pub fn new(params: &Params) -> PgProcessor {
        Self::with_threads(params, PG_THREADS)
    }

    /// The processor with `threads` hardware threads (`Threads` parameter of the RTL).
    pub fn with_threads(params: &Params, threads: usize) -> PgProcessor {
        assert!(
            (1..=1 << PG_MEM_ID_W).contains(&threads),
            "threads must be 1..=2^PG_MEM_ID_W"
        );
        let jw = job_width(params).div_ceil(32);
        PgProcessor {
            p: PgProcessorPorts::new(params),
            params: *params,
            threads,
            off: Offsets::new(params),
            bounds: phi_boundaries(params.c_j_phi),
            cfg_words: Vec::new(),
            maps: [PgMapConfig::default(); 2],
            r: Regs::new(),
            next: Regs::new(),
            next_stale: false,
            m: Mems {
                job: vec![vec![0; jw]; threads],
                job_rdata: vec![0; jw],
                rsp: vec![[0; 4]; threads],
                rsp_rdata: [0; 4],
                stk: vec![(0, 0); threads * STACK_DEPTH],
                stk_rdata: (0, 0),
                bank: vec![vec![[Ent::default(); LIST_ROW]; threads]; LIST_BANKS],
                bank_rdata: vec![[Ent::default(); LIST_ROW]; LIST_BANKS],
            },
            mutation: None,
            stats: ProcStats::default(),
        }
    }

    /// Hardware threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The state of every thread and of the finish unit.
    pub fn states(&self) -> (Vec<ThState>, FinState) {
        (
            self.r.th[..self.threads].iter().map(|t| t.state).collect(),
            self.r.f.st,
        )
    }

    /// A one-line description of the state, for stuck-state reports.
    pub fn describe(&self) -> String {
        let th: Vec<String> = self.r.th[..self.threads]
            .iter()
            .map(|t| format!("{:?}", t.state))
            .collect();
        format!(
            "threads [{}], finish {:?} (thread {}), request {}, buffered {:?}",
            th.join(" "),
            self.r.f.st,
            self.r.f.th,
            if self.r.rq_v {
                format!("id {} at {:#x}", self.r.rq_id, self.r.rq_addr)
            } else {
                "none".into()
            },
            &self.r.rsp_full[..self.threads]
        )
    }

    fn refresh_cfg(&mut self, cfg: &[u32]) {
        if self.cfg_words != cfg {
            self.cfg_words.clear();
            self.cfg_words.extend_from_slice(cfg);
            self.maps = [
                map_cfg(cfg, 0),
                map_cfg(cfg, MAP_CFG_FIELDS.iter().map(|f| f.1).sum()),
            ];
        }
    }

    /// The asynchronous reset: every register with a reset value.
    fn reset(&mut self) {
        self.r = Regs::new();
        self.next_stale = true;
    }

    /// The outputs for the current registers.
    fn outputs(&self, out: &mut [u32]) {
        let r = &self.r;
        let p = &self.p;
        let th = &r.th[..self.threads];
        p.job_ready_o
            .set(out, th.iter().any(|t| t.state == ThState::Free) as u64);
        p.mem_req_valid_o.set(out, r.rq_v as u64);
        p.mem_req_addr_o
            .set(out, if r.rq_v { r.rq_addr.into() } else { 0 });
        p.mem_req_id_o
            .set(out, if r.rq_v { r.rq_id as u64 } else { 0 });
        p.res_valid_o.set(out, (r.f.st == FinState::Res) as u64);
        p.busy_o.set(
            out,
            (r.f.st != FinState::Idle || th.iter().any(|t| t.state != ThState::Free)) as u64,
        );
        let res = p.res_o.words_mut(out);
        res.fill(0);
        let f = &r.f;
        if f.st == FinState::Res {
            let o = &self.off;
            set_bits(res, 0, 1, f.tag.into());
            set_bits(res, 1, 2, f.kind.min(2).into());
            set_bits(res, o.res_ofs, 8, f.ofs);
            match f.kind {
                job_kind::FINAL_GATHER | job_kind::CAUSTIC => {
                    for c in 0..3 {
                        set_bits(res, o.res_fp + 16 * c, 16, f.fp[c].to_bits().into());
                        if f.kind == job_kind::FINAL_GATHER {
                            set_bits(res, o.res_ep + 16 * c, 16, f.ep[c].to_bits().into());
                        }
                    }
                }
                _ => {
                    set_bits(res, o.res_ravg, 16, f.ravg.into());
                    for (i, c) in r.f_cell[..self.params.c_j()].iter().enumerate() {
                        set_bits(res, o.res_pli + 16 * i, 16, c.to_bits().into());
                    }
                }
            }
        }
    }

    /// Ops of thread `t` in S1..S3 or the insertion stages (the RTL's `f_inflight`).
    fn inflight(r: &Regs, t: usize) -> bool {
        let rec = |o: &Op| o.v && !o.ro && o.th == t;
        rec(&r.s1) || rec(&r.s2.op) || rec(&r.s3.op) || r.ins.iter().any(|s| rec(&s.op))
    }

    /// The clock edge (reset inactive): the RTL's always_comb next-state logic, computed from
    /// the registers before the edge (`o`) into `n`; memory reads see the arrays before this
    /// edge's writes (read-first).
    fn step(&mut self, inp: &[u32]) {
        if std::mem::take(&mut self.next_stale) {
            self.next.clone_from(&self.r);
            self.next.th.dirty = 0;
        } else {
            self.next.sync_from(&self.r);
        }
        let PgProcessor {
            p,
            params,
            threads,
            off,
            bounds,
            maps,
            r: o,
            next: n,
            m,
            mutation,
            stats,
            ..
        } = self;
        let o: &Regs = o;
        let off: &Offsets = off;
        let nt = *threads;
        let mutation = *mutation;
        let maps = *maps;
        let map_of = |k: u8| maps[(k == job_kind::CAUSTIC) as usize];
        stats.cycles += 1;

        // ---- Job acceptance (lowest free thread).
        let job_valid = p.job_valid_i.bit(inp);
        let free = o.th[..nt].iter().position(|t| t.state == ThState::Free);
        let jsel = free.unwrap_or(0);
        let job_take = job_valid && free.is_some();
        let jkind = p.job_kind_i.get(inp) as u8;
        let jbits = p.job_bits_i.words(inp);
        let mut job_we = false;
        let mut su1_v = false;
        // The RTL registers the offered word's direction whatever happens.
        let su1_dir = off.decode(jbits, jkind).dir;
        if job_take {
            let jin = off.decode(jbits, jkind);
            let jmc = map_of(jkind);
            let zero =
                (jkind == job_kind::FINAL_GATHER && !jin.hit) || jmc.nodes == 0 || jmc.k == 0;
            job_we = true;
            let t = &mut n.th[jsel];
            t.state = if zero { ThState::Done } else { ThState::Setup };
            t.kind = jkind;
            t.qx = jin.x;
            t.node = 1;
            t.sp = 0;
            t.cnt = 0;
            t.full = false;
            t.bd2 = 0;
            su1_v = !zero;
            stats.jobs += 1;
        }
        // Setup stage 1 -> 2: ROM lookups; stage 2: the normal.
        let d = o.su1_dir;
        let at = u32::from(d.theta >> 4);
        let ap = u32::from(d.phi >> 3);
        let su1_sc = [
            sin_q14(at),
            datapath::cos_q14(at),
            sin_q14(ap),
            datapath::cos_q14(ap),
        ];
        if o.su2_v {
            let sc = o.su2_sc;
            let t = &mut n.th[o.su2_th];
            t.qn = [mul_q14(sc[0], sc[3]), mul_q14(sc[0], sc[2]), sc[1]];
            t.state = ThState::Req;
        }
        n.su1_v = su1_v;
        n.su1_th = jsel;
        n.su1_dir = su1_dir;
        n.su2_v = o.su1_v;
        n.su2_th = o.su1_th;
        n.su2_sc = su1_sc;

        // ---- Request register.
        let ready = p.mem_req_ready_i.bit(inp);
        let slot = !o.rq_v || ready;
        let any_req = o.th[..nt].iter().any(|t| t.state == ThState::Req);
        if slot {
            n.rq_v = false;
        }
        if slot && any_req {
            let w = rr_pick(|j| o.th[j].state == ThState::Req, o.rq_ptr, nt);
            let mc = map_of(o.th[w].kind);
            n.rq_v = true;
            n.rq_addr = record_addr(mc.base, o.th[w].node);
            n.rq_id = w;
            n.rq_ptr = (w + 1) % nt;
            n.th[w].state = ThState::Wait;
        }

        // ---- Finish unit's read-out request (from its registers).
        let f = &o.f;
        let f_rows = f.n.div_ceil(LIST_ROW);
        let ro_v = f.st == FinState::List && f.ronext != f_rows && f.rowait == 0;

        // ---- Scheduler S0.
        let any_full = o.rsp_full[..nt].iter().any(|&b| b);
        let sc_w = rr_pick(|j| o.rsp_full[j], o.sc_ptr, nt);
        let sc_rec = !ro_v && any_full;
        if sc_rec {
            n.rsp_full[sc_w] = false;
            n.sc_ptr = (sc_w + 1) % nt;
            stats.records += 1;
        }
        if ro_v {
            stats.readouts += 1;
        }
        let rsp_valid = p.mem_rsp_valid_i.bit(inp);
        let mut rsp_id = p.mem_rsp_id_i.get(inp) as usize;
        if mutation == Some(ProcMutation::SwapTag) {
            rsp_id ^= 1;
        }
        // The RTL uses the low $clog2(Threads) bits of the tag.
        let rsp_id = rsp_id & ((1 << crate::hw::fifo::ptr_width(nt)) - 1);
        if rsp_valid && rsp_id < nt {
            n.rsp_full[rsp_id] = true;
        }

        // ---- S1: the buffered record against the thread's query position.
        let rec = m.rsp_rdata;
        let s1t = o.th[o.s1.th.min(nt - 1)];
        let rp = [
            get_bits(&rec, 0, 16) as u16,
            get_bits(&rec, 16, 16) as u16,
            get_bits(&rec, 32, 16) as u16,
        ];
        let pay = Pay {
            power: [
                fp(get_bits(&rec, 48, 16)),
                fp(get_bits(&rec, 64, 16)),
                fp(get_bits(&rec, 80, 16)),
            ],
            ravg: get_bits(&rec, 96, 16) as u16,
            theta7: get_bits(&rec, 114, 7) as u8,
            phi7: get_bits(&rec, 121, 7) as u8,
        };
        let dd = [0, 1, 2].map(|a| i64::from(rp[a]) - i64::from(s1t.qx[a]));
        n.s2 = S2 {
            op: o.s1,
            node: s1t.node,
            dd,
            sq: dd.map(|x| (x * x) as u64),
            psc: photon_angles_q14(pay.theta7, pay.phi7),
            pay,
            axis: get_bits(&rec, 112, 2) as u8,
        };
        if o.s1.v && !o.s1.ro {
            stats.busy_s1 += 1;
        }

        // ---- S2.
        let s2 = &o.s2;
        let s2n = o.th[s2.op.th.min(nt - 1)].qn;
        let disc_dot: i64 = (0..3).map(|a| s2.dd[a] * i64::from(s2n[a])).sum();
        let (b2, nbit) = match s2.axis {
            a @ 0..=2 => (s2.sq[a as usize], s2.dd[a as usize] < 0),
            _ => (0, false),
        };
        n.s3 = S3 {
            op: s2.op,
            node: s2.node,
            d2: s2.sq.iter().sum(),
            wq: [
                mul_q14(s2.psc[0], s2.psc[3]),
                mul_q14(s2.psc[0], s2.psc[2]),
                s2.psc[1],
            ],
            disc: disc_dot.unsigned_abs(),
            b2,
            nbit,
            axis: s2.axis,
            pay: s2.pay,
        };

        // ---- S3: acceptance and the traversal step.
        let s3 = &o.s3;
        let s3th = s3.op.th.min(nt - 1);
        let t3 = o.th[s3th];
        let mc3 = map_of(t3.kind);
        let ff_dot: i64 = (0..3)
            .map(|a| i64::from(s3.wq[a]) * i64::from(t3.qn[a]))
            .sum();
        let acc = s3.d2 <= mc3.max_radius2
            && (!mc3.ff_en || ff_dot < 0)
            && u128::from(s3.disc) << 8 <= u128::from(mc3.disc_lim);
        let node = u64::from(s3.node);
        let nodes = u64::from(mc3.nodes);
        let kids = s3.axis != 3 && 2 * node <= nodes;
        let near = 2 * node + u64::from(s3.nbit);
        let far = 2 * node + u64::from(!s3.nbit);
        let near_ok = kids && near <= nodes;
        let far_ok = kids && far <= nodes;
        let push =
            far_ok && (s3.b2 <= bound_of(&t3, &mc3) || mutation == Some(ProcMutation::NoEarlyCull));
        let s3_rec = s3.op.v && !s3.op.ro;
        let s3_ins = s3_rec && acc;
        let mut stk_write = None;
        if s3_rec {
            if push {
                stk_write = Some((
                    s3th * STACK_DEPTH + t3.sp % STACK_DEPTH,
                    (far as u32, s3.b2 as u32),
                ));
                n.th[s3th].sp = t3.sp + 1;
            } else if far_ok {
                stats.early_culled += 1;
            }
            if near_ok {
                n.th[s3th].node = near as u32;
                n.th[s3th].state = ThState::Req;
            } else {
                n.th[s3th].state = ThState::Pop;
            }
            if acc {
                stats.inserted += 1;
                if t3.cnt < K_MAX {
                    n.th[s3th].cnt = t3.cnt + 1;
                }
            }
        }

        // ---- Stack pops.
        for (t, th) in o.th[..nt].iter().enumerate() {
            if th.state == ThState::Pop && th.sp == 0 {
                n.th[t].state = ThState::Done;
            }
        }
        let popreq = |j: usize| o.th[j].state == ThState::Pop && o.th[j].sp != 0;
        let pop_go = (0..nt).any(popreq);
        let pop_w = rr_pick(popreq, o.pop_ptr, nt);
        let mut stk_read = None;
        if pop_go {
            let sp = o.th[pop_w].sp;
            stk_read = Some(pop_w * STACK_DEPTH + (sp - 1) % STACK_DEPTH);
            n.th[pop_w].sp = sp - 1;
            n.th[pop_w].state = ThState::PopW;
            n.pop_ptr = (pop_w + 1) % nt;
        }
        if o.pk_v {
            let t = &o.th[o.pk_th];
            let (node, b2) = m.stk_rdata;
            if u64::from(b2) <= bound_of(t, &map_of(t.kind)) {
                n.th[o.pk_th].node = node;
                n.th[o.pk_th].state = ThState::Req;
            } else {
                n.th[o.pk_th].state = ThState::Pop;
                stats.culled += 1;
            }
        }
        n.pk_v = pop_go;
        n.pk_th = pop_w;

        // ---- Insertion pipeline.
        let tie = mutation == Some(ProcMutation::TieLargerNode);
        let mut bank_write: [Option<(usize, [Ent; LIST_ROW])>; LIST_BANKS] = [None; LIST_BANKS];
        let mut ro_row: Option<[Pay; LIST_ROW]> = None;
        let mut carry = [(Ent::default(), false); LIST_BANKS];
        for b in 0..LIST_BANKS {
            let s = &o.ins[b];
            let th = s.op.th.min(nt - 1);
            let e = &m.bank_rdata[b];
            let ins_op = s.op.v && !s.op.ro;
            let we = ins_op && s.cv;
            let ev = |i: usize| b * LIST_ROW + i < s.cnt;
            let lt: [bool; LIST_ROW] = std::array::from_fn(|i| ev(i) && e[i].lt(&s.c, tie));
            let mut nw = *e;
            nw[0] = if lt[0] { e[0] } else { s.c };
            for i in 1..LIST_ROW {
                nw[i] = if lt[i] {
                    e[i]
                } else if lt[i - 1] {
                    s.c
                } else {
                    e[i - 1]
                };
            }
            carry[b] = if we {
                let last = LIST_ROW - 1;
                (if lt[last] { s.c } else { e[last] }, lt[last] || ev(last))
            } else {
                (s.c, false)
            };
            if we {
                bank_write[b] = Some((th, nw));
            }
            let tk = o.th[th];
            let k = map_of(tk.kind).k;
            let kk = if mutation == Some(ProcMutation::BoundOffByOne) {
                k
            } else {
                k.wrapping_sub(1)
            };
            if ins_op && usize::from(kk) / LIST_ROW == b && s.cnt + 1 >= usize::from(k) {
                let kpos = usize::from(kk) % LIST_ROW;
                n.th[th].full = true;
                n.th[th].bd2 = if s.cv { nw[kpos].d2 } else { e[kpos].d2 };
            }
            if s.op.v && s.op.ro && s.op.row == b {
                ro_row = Some(e.map(|x| x.pay));
            }
        }
        // Bank reads for the ops entering each stage.
        let mut bank_read: [Option<usize>; LIST_BANKS] = [None; LIST_BANKS];
        if s3_ins || (s3.op.v && s3.op.ro && s3.op.row == 0) {
            bank_read[0] = Some(s3th);
        }
        for (b, read) in bank_read.iter_mut().enumerate().skip(1) {
            let s = &o.ins[b - 1];
            if s.op.v && (!s.op.ro || s.op.row == b) {
                *read = Some(s.op.th.min(nt - 1));
            }
        }
        n.ins[0] = Ins {
            op: Op {
                v: s3_ins || (s3.op.v && s3.op.ro),
                ro: s3.op.ro,
                th: s3.op.th,
                row: s3.op.row,
            },
            c: Ent {
                d2: s3.d2,
                node: s3.node,
                pay: s3.pay,
            },
            cv: s3_ins,
            cnt: t3.cnt,
        };
        for b in 1..LIST_BANKS {
            n.ins[b] = Ins {
                op: o.ins[b - 1].op,
                c: carry[b - 1].0,
                cv: carry[b - 1].1,
                cnt: o.ins[b - 1].cnt,
            };
        }

        // ---- The check pipeline's next S1 op.
        n.s1 = Op {
            v: ro_v || sc_rec,
            ro: ro_v,
            th: if ro_v { f.th } else { sc_w },
            row: f.ronext,
        };

        // ---- Finish unit.
        let mut job_read = false;
        let res_ready = p.res_ready_i.bit(inp);
        finish_step(
            &FinCtx {
                params,
                bounds,
                maps: &maps,
                off,
                job_rdata: &m.job_rdata,
                nt,
                res_ready,
            },
            stats,
            n,
            o,
            ro_v,
            ro_row,
            &mut job_read,
        );

        // ---- Memories: reads (registered, before this edge's writes), then writes.
        if job_read {
            let t = o.f.th.min(nt - 1);
            m.job_rdata.clone_from(&m.job[t]);
        }
        if sc_rec {
            m.rsp_rdata = m.rsp[sc_w];
        }
        if let Some(a) = stk_read {
            m.stk_rdata = m.stk[a];
        }
        for (b, r) in bank_read.iter().enumerate() {
            if let Some(t) = r {
                m.bank_rdata[b] = m.bank[b][*t];
            }
        }
        if job_we {
            let w = &mut m.job[jsel];
            let l = w.len();
            w.copy_from_slice(&jbits[..l]);
        }
        if rsp_valid && rsp_id < nt {
            m.rsp[rsp_id].copy_from_slice(&p.mem_rsp_data_i.words(inp)[..4]);
        }
        if let Some((a, v)) = stk_write {
            m.stk[a] = v;
        }
        for (b, w) in bank_write.iter().enumerate() {
            if let Some((t, row)) = w {
                m.bank[b][*t] = *row;
            }
        }
        std::mem::swap(&mut self.r, &mut self.next);
        let cfg_h = self.p.cfg_i;
        self.refresh_cfg(cfg_h.words(inp));
    }
}

/// What the finish unit reads besides the registers.
struct FinCtx<'a> {
    params: &'a Params,
    bounds: &'a [[i32; 2]],
    maps: &'a [PgMapConfig; 2],
    off: &'a Offsets,
    job_rdata: &'a [u32],
    nt: usize,
    res_ready: bool,
}

/// The finish unit's next state (and the thread hand-over it drives).
fn finish_step(
    cx: &FinCtx<'_>,
    stats: &mut ProcStats,
    n: &mut Regs,
    o: &Regs,
    ro_v: bool,
    ro_row: Option<[Pay; LIST_ROW]>,
    job_read: &mut bool,
) {
    let f = &o.f;
    let nf = &mut n.f;
    let nt = cx.nt;
    let map_of = |k: u8| cx.maps[(k == job_kind::CAUSTIC) as usize];
    let is = f.kind == job_kind::IS_RAVG;
    let f_rows = f.n.div_ceil(LIST_ROW);
    let cons = f.st == FinState::List && f.rowv && f.idx != f.n;
    let ent = f.row[f.idx % LIST_ROW];
    let mc = map_of(f.kind);

    // Energy-cell pipeline.
    nf.e1_v = false;
    nf.e2_v = f.e1_v;
    nf.e3_v = f.e2_v;
    nf.e4_v = f.e3_v;
    if f.e1_v {
        let sc = f.e1_sc;
        nf.e2_w = [-mul_q14(sc[0], sc[3]), -mul_q14(sc[0], sc[2]), -sc[1]];
        nf.e2_la = add(f.e1_m[0], f.e1_m[1]);
        nf.e2_mb = f.e1_m[2];
    }
    if f.e2_v {
        nf.e3_w = [
            dot_q14(f.e2_w, f.fr[2]),
            dot_q14(f.e2_w, f.fr[0]),
            dot_q14(f.e2_w, f.fr[1]),
        ];
        nf.e3_lum = add(f.e2_la, f.e2_mb);
    }
    if f.e3_v {
        let [wz, wx, wy] = f.e3_w;
        let ct = cx.params.c_j_theta;
        let z2 = (wz * wz) as u64 * ct as u64;
        let row = (1..ct).filter(|&r| z2 <= ((ct - r) as u64) << 28).count();
        let cp = cx.bounds.len();
        let cross = |u: [i32; 2]| i64::from(u[0]) * wy - i64::from(u[1]) * wx;
        let col = (0..cp)
            .find(|&c| cross(cx.bounds[c]) >= 0 && cross(cx.bounds[(c + 1) % cp]) < 0)
            .unwrap_or(0);
        nf.e4_ix = (row * cp + col) % cx.params.c_j();
        nf.e4_ok = wz > 0;
        nf.e4_lum = f.e3_lum;
    }
    if f.e4_v && f.e4_ok {
        n.f_cell[f.e4_ix] = add(o.f_cell[f.e4_ix], f.e4_lum);
    }
    if let Some(row) = ro_row {
        nf.row = row;
    }

    match f.st {
        FinState::Idle => {
            if o.th[..nt].iter().any(|t| t.state == ThState::Done) {
                let w = rr_pick(|j| o.th[j].state == ThState::Done, f.ptr, nt);
                nf.th = w;
                nf.ptr = (w + 1) % nt;
                nf.st = FinState::Wait;
                n.th[w].state = ThState::Fin;
            }
        }
        FinState::Wait => {
            if !PgProcessor::inflight(o, f.th) {
                *job_read = true;
                nf.st = FinState::Load;
            }
        }
        FinState::Load => {
            let t = &o.th[f.th];
            let j = cx.off.decode(cx.job_rdata, t.kind);
            let jmc = map_of(t.kind);
            nf.kind = t.kind;
            nf.st = if t.kind == job_kind::IS_RAVG {
                FinState::Frame
            } else {
                FinState::List
            };
            nf.tag = j.tag;
            nf.ofs = j.ofs;
            nf.wacc = j.w_acc;
            nf.fd = j.f_d;
            nf.wic = j.w_ic;
            nf.sc = datapath::angles_q14(j.dir);
            nf.n = t.cnt.min(usize::from(jmc.k));
            nf.r2 = bound_of(t, &jmc);
            nf.ronext = 0;
            nf.rowait = 0;
            nf.rowv = false;
            nf.idx = 0;
            nf.sum = [Fp16::ZERO; 3];
            n.f_cell = [Fp16::ZERO; MAX_TABLE_CELLS];
            nf.ravg = 0x7c00;
            nf.found = false;
        }
        FinState::Frame => {
            let [st, ct, sp, cp] = f.sc;
            nf.fr = [
                [mul_q14(ct, cp), mul_q14(ct, sp), -st],
                [-sp, cp, 0],
                [mul_q14(st, cp), mul_q14(st, sp), ct],
            ];
            nf.st = FinState::List;
        }
        FinState::List => {
            if ro_v {
                nf.ronext = f.ronext + 1;
                nf.rowait = 6;
            } else if f.rowait != 0 {
                nf.rowait = f.rowait - 1;
            }
            if cons {
                nf.idx = f.idx + 1;
                if f.idx % LIST_ROW == LIST_ROW - 1 {
                    nf.rowv = false;
                }
                if is {
                    nf.e1_v = true;
                    nf.e1_sc = photon_angles_q14(ent.theta7, ent.phi7);
                    let l = datapath::luma16();
                    nf.e1_m = [0, 1, 2].map(|c| mul(ent.power[c], l[c]));
                    if !f.found && ent.ravg != 0x7c00 {
                        nf.ravg = ent.ravg;
                        nf.found = true;
                    }
                } else {
                    nf.sum = [0, 1, 2].map(|c| add(f.sum[c], ent.power[c]));
                }
            }
            if ro_row.is_some() {
                nf.rowv = true;
            }
            if f.idx == f.n && f.ronext == f_rows {
                nf.st = if is { FinState::Drain } else { FinState::R0 };
                n.th[f.th].state = ThState::Free;
            }
        }
        FinState::Drain => {
            if !(f.e1_v || f.e2_v || f.e3_v || f.e4_v) {
                nf.st = FinState::Res;
            }
        }
        FinState::R0 => {
            let (e, idx) = r2_normalise(f.r2);
            nf.e = e;
            nf.ri = idx;
            nf.st = FinState::R1;
        }
        FinState::R1 => {
            nf.lut = recip_lut()[f.ri];
            nf.s = i32::from(mc.scale.exp) - f.e as i32;
            nf.st = FinState::R2;
        }
        FinState::R2 => {
            nf.p = mul(mc.scale.mant, f.lut);
            nf.st = FinState::R3;
        }
        FinState::R3 => {
            nf.v = [0, 1, 2].map(|c| mul(f.sum[c], f.p));
            nf.st = FinState::R4;
        }
        FinState::R4 => {
            nf.v = [0, 1, 2].map(|c| pow2(f.v[c], f.s));
            nf.st = FinState::R5;
        }
        FinState::R5 => {
            nf.v = [0, 1, 2].map(|c| mul(f.v[c], f.fd[c]));
            nf.st = FinState::R6;
        }
        FinState::R6 => {
            nf.fp = [0, 1, 2].map(|c| mul(f.wacc[c], f.v[c]));
            nf.st = if f.kind == job_kind::FINAL_GATHER {
                FinState::R7
            } else {
                FinState::Res
            };
        }
        FinState::R7 => {
            nf.ep = [0, 1, 2].map(|c| mul(f.wic, f.v[c]));
            nf.st = FinState::Res;
        }
        FinState::Res => {
            if cx.res_ready {
                nf.st = FinState::Idle;
                stats.results += 1;
            }
        }
    }
}

impl CycleModel for PgProcessor {
    fn top(&self) -> &str {
        "pm_pg_processor"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        self.outputs(out);
    }
    fn tick(&mut self, inp: &[u32]) {
        if !self.p.rst_ni.bit(inp) {
            // cfg_q has no reset: it is loaded at this edge too.
            self.reset();
            let cfg_h = self.p.cfg_i;
            self.refresh_cfg(cfg_h.words(inp));
            return;
        }
        self.step(inp);
    }
    fn trace_signals(&self) -> Vec<TraceSignal> {
        let tw = crate::hw::fifo::ptr_width(self.threads);
        [
            ("f_st_q", 4),
            ("f_th_q", tw),
            ("rq_v_q", 1),
            ("rq_id_q", tw),
            ("s1_v_q", 1),
            ("s2_v_q", 1),
            ("s3_v_q", 1),
            ("rsp_full_q", self.threads),
        ]
        .iter()
        .map(|(p, w)| TraceSignal {
            path: p.to_string(),
            width: *w,
        })
        .collect()
    }
    fn trace_values(&self, values: &mut Vec<u64>) {
        let r = &self.r;
        values.clear();
        values.extend([
            r.f.st as u64,
            r.f.th as u64,
            r.rq_v as u64,
            r.rq_id as u64,
            r.s1.v as u64,
            r.s2.op.v as u64,
            r.s3.op.v as u64,
            r.rsp_full
                .iter()
                .enumerate()
                .fold(0, |m, (i, &b)| m | (b as u64) << i),
        ]);
    }
}

// The processor behind the old top's processor interface (`ProcModel`, one read outstanding
// per processor port): `pm_photon_gatherer` keeps each processor's last request tag in a
// register and returns it with the blocking cache's response, until the top is rebuilt on the
// tagged port (PG_INTERFACES.md).

/// Inputs of one processor in one cycle (the old top's view).
#[derive(Clone, Copy, Debug)]
pub struct ProcIn<'a> {
    /// `cfg_i` (static configuration, pg_cfg_t words).
    pub cfg: &'a [u32],
    pub job_valid: bool,
    pub job_kind: super::pg_queues::JobKind,
    pub job_bits: &'a [u32],
    pub mem_req_ready: bool,
    pub mem_rsp_valid: bool,
    /// `mem_rsp_id_i`: the tag of the answered read.
    pub mem_rsp_id: u32,
    pub mem_rsp_data: &'a [u32],
    pub res_ready: bool,
}

/// A photon processor's cycle model as the old top sees it. Every output depends on
/// registered state only (the top's model evaluates them before its inputs are known).
pub trait ProcModel {
    /// Asynchronous reset with `cfg_i` = `cfg`.
    fn reset(&mut self, cfg: &[u32]);
    fn job_ready(&self) -> bool;
    /// `mem_req_valid_o`, `mem_req_addr_o`, `mem_req_id_o`.
    fn mem_req(&self) -> (bool, u32, u32);
    /// `res_valid_o`, `res_o` (zero while not valid).
    fn res(&self) -> (bool, &[u32]);
    fn busy(&self) -> bool;
    fn tick(&mut self, i: &ProcIn);
    /// A one-line description of the state, for stuck-state reports.
    fn describe(&self) -> String;
}

/// A [`PgProcessor`] as a [`ProcModel`] (its tagged record port wired to the top's cache).
pub struct PgProcPort {
    inst: crate::sim::Instance<PgProcessor>,
}

impl PgProcPort {
    pub fn new(params: &Params) -> Self {
        PgProcPort {
            inst: crate::sim::Instance::new(PgProcessor::new(params)),
        }
    }

    /// The wrapped processor.
    pub fn processor(&self) -> &PgProcessor {
        &self.inst.model
    }
}

impl ProcModel for PgProcPort {
    /// The reset, with `cfg` on `cfg_i`: a clock edge under reset (the top's reset cycles are
    /// clocked), which also loads `cfg_q`.
    fn reset(&mut self, cfg: &[u32]) {
        let (cfg_i, rst_ni) = (self.inst.model.p.cfg_i, self.inst.model.p.rst_ni);
        cfg_i.words_mut(&mut self.inst.inp).copy_from_slice(cfg);
        rst_ni.set(&mut self.inst.inp, 0);
        self.inst.eval();
        self.inst.tick();
        rst_ni.set(&mut self.inst.inp, 1);
        self.inst.eval();
    }
    #[inline]
    fn job_ready(&self) -> bool {
        self.inst.model.p.job_ready_o.bit(&self.inst.out)
    }
    #[inline]
    fn mem_req(&self) -> (bool, u32, u32) {
        let p = &self.inst.model.p;
        (
            p.mem_req_valid_o.bit(&self.inst.out),
            p.mem_req_addr_o.get(&self.inst.out) as u32,
            p.mem_req_id_o.get(&self.inst.out) as u32,
        )
    }
    #[inline]
    fn res(&self) -> (bool, &[u32]) {
        let p = &self.inst.model.p;
        (
            p.res_valid_o.bit(&self.inst.out),
            p.res_o.words(&self.inst.out),
        )
    }
    #[inline]
    fn busy(&self) -> bool {
        self.inst.model.p.busy_o.bit(&self.inst.out)
    }
    fn tick(&mut self, i: &ProcIn) {
        let PgProcessorPorts {
            rst_ni,
            cfg_i,
            job_valid_i,
            job_kind_i,
            job_bits_i,
            mem_req_ready_i,
            mem_rsp_valid_i,
            mem_rsp_id_i,
            mem_rsp_data_i,
            res_ready_i,
            ..
        } = self.inst.model.p;
        let inp = &mut self.inst.inp;
        rst_ni.set(inp, 1);
        cfg_i.words_mut(inp).copy_from_slice(i.cfg);
        job_valid_i.set(inp, i.job_valid as u64);
        job_kind_i.set(inp, i.job_kind as u64);
        job_bits_i.words_mut(inp).copy_from_slice(i.job_bits);
        mem_req_ready_i.set(inp, i.mem_req_ready as u64);
        mem_rsp_valid_i.set(inp, i.mem_rsp_valid as u64);
        mem_rsp_id_i.set(inp, u64::from(i.mem_rsp_id));
        mem_rsp_data_i
            .words_mut(inp)
            .copy_from_slice(i.mem_rsp_data);
        res_ready_i.set(inp, i.res_ready as u64);
        self.inst.tick();
        self.inst.eval();
    }
    fn describe(&self) -> String {
        format!("pm_pg_processor {}", self.inst.model.describe())
    }
}

#[cfg(test)]
mod tests {
    use super::rr_pick;

    /// The mask search picks what the plain round-robin scan picks, for every thread count up
    /// to the tag space, every pointer and a spread of requester sets (empty, full, single
    /// bits, pseudo-random).
    #[test]
    fn rr_pick_matches_the_scan() {
        let scan = |m: u64, ptr: usize, n: usize| {
            (0..n)
                .map(|k| (ptr + k) % n)
                .find(|&j| m >> j & 1 == 1)
                .unwrap_or(0)
        };
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for n in 1..=32usize {
            let all = (1u64 << n) - 1;
            let mut masks = vec![0, all];
            masks.extend((0..n).map(|b| 1u64 << b));
            for _ in 0..64 {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                masks.push(x & all);
            }
            for &m in &masks {
                for ptr in 0..n {
                    assert_eq!(
                        rr_pick(|j| m >> j & 1 == 1, ptr, n),
                        scan(m, ptr, n),
                        "n {n} ptr {ptr} mask {m:#x}"
                    );
                }
            }
        }
    }
}
