//! The registers and memories of the photon processor's cycle model (`_q` in
//! `rtl/pm_pg_processor.sv`): threads, the check and insertion pipelines' stage registers, the
//! finish unit's registers, the reset values and the per-edge copy. Partners:
//! `hw/pg_processor.rs` (the model), `pipeline.rs` and `finish.rs` (the next-state logic that
//! writes them).

use super::{FinState, ThState};
use crate::gatherer::config::{LIST_BANKS, LIST_ROW, PG_MEM_ID_W};
use crate::num::{Fp16, QDir};
use crate::packet::MAX_TABLE_CELLS;

/// A list entry's payload (`pay_t`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Pay {
    pub(super) power: [Fp16; 3],
    pub(super) ravg: u16,
    pub(super) theta7: u8,
    pub(super) phi7: u8,
}

/// A list entry (`ent_t`): the key `(d2, node)` and the payload.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Ent {
    pub(super) d2: u64,
    pub(super) node: u32,
    pub(super) pay: Pay,
}

impl Ent {
    pub(super) fn lt(&self, o: &Ent, tie_larger: bool) -> bool {
        if tie_larger {
            self.d2 < o.d2 || (self.d2 == o.d2 && self.node > o.node)
        } else {
            (self.d2, self.node) < (o.d2, o.node)
        }
    }
}

/// One thread's registers (`th_*_q`).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Thread {
    pub(super) state: ThState,
    pub(super) kind: u8,
    pub(super) qx: [u16; 3],
    pub(super) qn: [i32; 3],
    pub(super) node: u32,
    pub(super) sp: usize,
    pub(super) cnt: usize,
    pub(super) full: bool,
    pub(super) bd2: u64,
}

/// The op of a pipeline stage: valid, read-out (else a record), thread, read-out row.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Op {
    pub(super) v: bool,
    pub(super) ro: bool,
    pub(super) th: usize,
    pub(super) row: usize,
}

/// S2's registers.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct S2 {
    pub(super) op: Op,
    pub(super) node: u32,
    pub(super) dd: [i64; 3],
    pub(super) sq: [u64; 3],
    pub(super) psc: [i32; 4],
    pub(super) pay: Pay,
    pub(super) axis: u8,
}

/// S3's registers.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct S3 {
    pub(super) op: Op,
    pub(super) node: u32,
    pub(super) d2: u64,
    pub(super) wq: [i32; 3],
    pub(super) disc: u64,
    pub(super) b2: u64,
    pub(super) nbit: bool,
    pub(super) axis: u8,
    pub(super) pay: Pay,
}

/// An insertion stage's registers (`iv_q` .. `icnt_q`).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Ins {
    pub(super) op: Op,
    pub(super) c: Ent,
    pub(super) cv: bool,
    pub(super) cnt: usize,
}

/// The finish unit's registers (`f_*_q`, `e*_q`).
#[derive(Clone, Debug, Default)]
pub(super) struct Finish {
    pub(super) st: FinState,
    pub(super) th: usize,
    pub(super) ptr: usize,
    pub(super) kind: u8,
    pub(super) tag: bool,
    pub(super) ofs: u64,
    pub(super) wacc: [Fp16; 3],
    pub(super) fd: [Fp16; 3],
    pub(super) wic: Fp16,
    pub(super) n: usize,
    pub(super) r2: u64,
    pub(super) sc: [i32; 4],
    pub(super) fr: [[i32; 3]; 3],
    pub(super) ronext: usize,
    pub(super) rowait: u8,
    pub(super) row: [Pay; LIST_ROW],
    pub(super) rowv: bool,
    pub(super) idx: usize,
    pub(super) sum: [Fp16; 3],
    pub(super) ravg: u16,
    pub(super) found: bool,
    pub(super) e: u32,
    pub(super) ri: usize,
    pub(super) lut: Fp16,
    pub(super) p: Fp16,
    pub(super) s: i32,
    pub(super) v: [Fp16; 3],
    pub(super) fp: [Fp16; 3],
    pub(super) ep: [Fp16; 3],
    pub(super) e1_v: bool,
    pub(super) e2_v: bool,
    pub(super) e3_v: bool,
    pub(super) e4_v: bool,
    pub(super) e1_sc: [i32; 4],
    pub(super) e1_m: [Fp16; 3],
    pub(super) e2_w: [i32; 3],
    pub(super) e2_la: Fp16,
    pub(super) e2_mb: Fp16,
    pub(super) e3_w: [i64; 3],
    pub(super) e3_lum: Fp16,
    pub(super) e4_ix: usize,
    pub(super) e4_ok: bool,
    pub(super) e4_lum: Fp16,
}

/// Most threads a processor can have (one read tag each).
pub(super) const MAX_THREADS: usize = 1 << PG_MEM_ID_W;

/// The threads' registers, with the set of threads written since the set was last cleared:
/// writes go through `IndexMut`, which marks the thread, so that [`Regs::sync_from`] copies
/// only the threads the last edge wrote (most threads wait for memory and keep their state).
/// Reads index it by thread or take the first threads (`th[..nt]`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Threads {
    pub(super) t: [Thread; MAX_THREADS],
    /// Bit i: thread i was written.
    pub(super) dirty: u64,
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

/// The finish unit's energy cells (`f_cell_q`), with what the edge since the last
/// [`Regs::sync_from`] wrote: an edge writes one cell (the energy pipeline's sum) or clears
/// them all (a job's load), so the copy per edge need not move all 256 cells.
#[derive(Clone, Copy, Debug)]
pub(super) struct Cells {
    c: [Fp16; MAX_TABLE_CELLS],
    /// The one cell written, if only one was.
    one: Option<usize>,
    /// More than one cell was written.
    all: bool,
}

impl Cells {
    fn new() -> Cells {
        Cells {
            c: [Fp16::ZERO; MAX_TABLE_CELLS],
            one: None,
            all: false,
        }
    }

    /// Write cell `i`.
    pub(super) fn set(&mut self, i: usize, v: Fp16) {
        self.c[i] = v;
        match self.one {
            None => self.one = Some(i),
            Some(j) if j == i => {}
            Some(_) => self.all = true,
        }
    }

    /// Clear every cell.
    pub(super) fn clear(&mut self) {
        self.c = [Fp16::ZERO; MAX_TABLE_CELLS];
        self.all = true;
    }

    /// Make `self` equal to `o` (which holds the cells one edge after `self`'s), and clear the
    /// written marks for the next edge.
    fn sync_from(&mut self, o: &Cells) {
        if o.all {
            self.c = o.c;
        } else if let Some(i) = o.one {
            self.c[i] = o.c[i];
        }
        self.one = None;
        self.all = false;
    }
}

impl std::ops::Index<usize> for Cells {
    type Output = Fp16;
    fn index(&self, i: usize) -> &Fp16 {
        &self.c[i]
    }
}

impl std::ops::Index<std::ops::RangeTo<usize>> for Cells {
    type Output = [Fp16];
    fn index(&self, r: std::ops::RangeTo<usize>) -> &[Fp16] {
        &self.c[r]
    }
}

/// Every register with a reset (the memories' contents and read registers have none). Fixed
/// sizes (the first `threads` threads, `c_j` cells are used), so that a copy per cycle does
/// not allocate.
#[derive(Clone, Debug)]
pub(super) struct Regs {
    pub(super) th: Threads,
    pub(super) su1_v: bool,
    pub(super) su1_th: usize,
    pub(super) su1_dir: QDir,
    pub(super) su2_v: bool,
    pub(super) su2_th: usize,
    pub(super) su2_sc: [i32; 4],
    pub(super) rq_v: bool,
    pub(super) rq_addr: u32,
    pub(super) rq_id: usize,
    pub(super) rq_ptr: usize,
    /// `rsp_full_q`, bit t for thread t (a mask: the scheduler picks from it as one word).
    pub(super) rsp_full: u64,
    pub(super) sc_ptr: usize,
    pub(super) pop_ptr: usize,
    pub(super) pk_v: bool,
    pub(super) pk_th: usize,
    pub(super) s1: Op,
    pub(super) s2: S2,
    pub(super) s3: S3,
    pub(super) ins: [Ins; LIST_BANKS],
    pub(super) f: Finish,
    /// The finish unit's energy cells (`f_cell_q`).
    pub(super) f_cell: Cells,
}

impl Regs {
    pub(super) fn new() -> Regs {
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
            rsp_full: 0,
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
            f_cell: Cells::new(),
        }
    }

    /// Make `self`, which holds the registers of the edge before `o`'s, equal to `o` where the
    /// next edge may keep them: the threads and cells `o`'s edge wrote and every other register
    /// but those every edge writes whole (the setup stages, the pop register, S1..S3 and the
    /// insertion stages: `PgProcessor::step` assigns each of them unconditionally, so copying
    /// them here was wasted; `_` below). The destructuring names every field, so a new register
    /// cannot be forgotten here. Clears the written sets for the next edge.
    pub(super) fn sync_from(&mut self, o: &Regs) {
        let Regs {
            th,
            su1_v: _,
            su1_th: _,
            su1_dir: _,
            su2_v: _,
            su2_th: _,
            su2_sc: _,
            rq_v,
            rq_addr,
            rq_id,
            rq_ptr,
            rsp_full,
            sc_ptr,
            pop_ptr,
            pk_v: _,
            pk_th: _,
            s1: _,
            s2: _,
            s3: _,
            ins: _,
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
        self.rq_v = *rq_v;
        self.rq_addr = *rq_addr;
        self.rq_id = *rq_id;
        self.rq_ptr = *rq_ptr;
        self.rsp_full = *rsp_full;
        self.sc_ptr = *sc_ptr;
        self.pop_ptr = *pop_ptr;
        self.f.clone_from(f);
        self.f_cell.sync_from(f_cell);
    }
}

/// The memories and their read registers (no reset).
#[derive(Clone, Debug)]
pub(super) struct Mems {
    pub(super) job: Vec<Vec<u32>>,
    pub(super) job_rdata: Vec<u32>,
    pub(super) rsp: Vec<[u32; 4]>,
    pub(super) rsp_rdata: [u32; 4],
    pub(super) stk: Vec<(u32, u32)>,
    pub(super) stk_rdata: (u32, u32),
    pub(super) bank: Vec<Vec<[Ent; LIST_ROW]>>,
    pub(super) bank_rdata: Vec<[Ent; LIST_ROW]>,
}
