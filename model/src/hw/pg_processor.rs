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
//!
//! The model is split by concept: this file (ports, states, the model and its outputs) and, in
//! `hw/pg_processor/`, `state.rs` (registers and memories), `fields.rs` (job and configuration
//! decoding), `pipeline.rs` (the clock edge: setup, request, S0..S3, pops, insertion, memories),
//! `finish.rs` (the finish unit).
//!
//! [`ProcessorPorts`] is what the gatherer top (`hw/photon_gatherer.rs`) needs of a child in a
//! processor slot: a [`CycleModel`] with this module's declared ports ([`PgProcessorPorts`]);
//! the test double `hw/pg_proc_double.rs` (`rtl/pm_pg_proc_double.sv`, the same port list) is
//! the other one.

mod fields;
mod finish;
mod pipeline;
mod state;

use crate::gatherer::config::{
    job_kind, job_width, PgMapConfig, CFG_W, LIST_BANKS, LIST_ROW, MAP_CFG_FIELDS, PG_MEM_ID_W,
    PG_THREADS, STACK_DEPTH,
};
use crate::gatherer::datapath::phi_boundaries;
use crate::gatherer::packets::GatherResult;
use crate::packet::Family;
use crate::params::Params;
use crate::sim::{set_bits, CycleModel, PortKind, PortMap, TraceSignal};
use fields::{map_cfg, Offsets};
use state::{Ent, Mems, Op, Regs};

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

/// A block with `pm_pg_processor`'s declared ports, as the gatherer top instantiates it in each
/// processor slot (`sim::Instance<P>`, driven through these handles): [`PgProcessor`], or the
/// test double `hw::pg_proc_double::ProcDouble` (`pm_pg_proc_double` declares the same ports).
pub trait ProcessorPorts: CycleModel {
    /// The handles of the declared ports (the same layout for every implementor).
    fn proc_ports(&self) -> &PgProcessorPorts;
}

impl ProcessorPorts for PgProcessor {
    #[inline]
    fn proc_ports(&self) -> &PgProcessorPorts {
        &self.p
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
    /// Boxed, as `next`: the edge swaps the two, and a swap of the boxes moves two pointers
    /// where a swap of the registers moved some 5 kB (a fifth of the model's edge).
    r: Box<Regs>,
    /// The next registers (computed from `r` at each edge, then swapped in). Between edges it
    /// holds the registers before the last edge, which [`Regs::sync_from`] brings up to `r`.
    next: Box<Regs>,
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
            r: Box::new(Regs::new()),
            next: Box::new(Regs::new()),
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
            (0..self.threads)
                .map(|t| self.r.rsp_full >> t & 1 == 1)
                .collect::<Vec<_>>()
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
        *self.r = Regs::new();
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
    fn describe(&self) -> String {
        format!("pm_pg_processor {}", PgProcessor::describe(self))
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
            r.rsp_full,
        ]);
    }
}
