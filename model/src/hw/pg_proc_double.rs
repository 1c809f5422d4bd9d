//! Cycle model of `rtl/pm_pg_proc_double.sv`, a TEST DOUBLE of the photon processor
//! implementing its interface ([`ProcModel`], [`super::pg_processor`]), and its golden answers
//! ([`double_answer`]).
//!
//! The double is not the photon processor: it reads a few records at addresses derived from the
//! request's position and returns their XOR, so that the queues, dispatch, shared cache, memory
//! port and output arbiter can be checked cycle by cycle, and every result checked against an
//! answer, before the real processor is integrated. Its results are never reported as gathers.

use super::pg_processor::{ProcIn, ProcModel, RES_WORDS};
use super::pg_queues::JobKind;
use crate::sim::get_bits;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum PState {
    Idle = 0,
    Req = 1,
    Wait = 2,
    Res = 3,
}

/// Cycle model of `pm_pg_proc_double` (a test double, see the module doc).
#[derive(Clone, Debug)]
pub struct ProcDouble {
    state: PState,
    kind: u8,
    tag: bool,
    xo_yo: u8,
    cell: u32,
    start: u32,
    n: u32,
    i: u32,
    acc: [u32; 4],
    res: [u32; RES_WORDS],
}

/// Base address of the caustic map for the double.
pub const DOUBLE_CAUSTIC_BASE: u32 = 0x0100_0000;

/// What the double reads for a job: (number of reads, address of read `i`).
pub fn double_reads(kind: JobKind, bits: &[u32]) -> (u32, impl Fn(u32) -> u32) {
    let pos = |k: usize| get_bits(bits, 10 + 16 * k + 12, 4) as u32;
    let cell = pos(2) << 8 | pos(1) << 4 | pos(0);
    let start = get_bits(bits, 9, 6) as u32;
    let n = 1 + get_bits(bits, 1, 4) as u32;
    let base = if kind == JobKind::Caustic {
        DOUBLE_CAUSTIC_BASE
    } else {
        0
    };
    (n, move |i: u32| {
        base.wrapping_add(cell << 10 | ((start + 5 * i) & 63) << 4)
    })
}

/// The double's result for a job, reading 16-byte records through `rec`.
pub fn double_answer(
    kind: JobKind,
    bits: &[u32],
    rec: &dyn Fn(u32) -> [u32; 4],
) -> [u32; RES_WORDS] {
    let (n, addr) = double_reads(kind, bits);
    let mut acc = [0u32; 4];
    for i in 0..n {
        let r = rec(addr(i));
        for k in 0..4 {
            acc[k] ^= r[k];
        }
    }
    let tag = bits[0] & 1 == 1;
    let xo_yo = if kind == JobKind::FinalGather {
        get_bits(bits, 1, 8)
    } else {
        get_bits(bits, 2, 8)
    } as u8;
    pack(tag, kind as u8, xo_yo, &acc, n)
}

fn pack(tag: bool, kind: u8, xo_yo: u8, acc: &[u32; 4], n: u32) -> [u32; RES_WORDS] {
    let mut w = [0u32; RES_WORDS];
    crate::sim::set_bits(&mut w, 0, 1, tag as u64);
    crate::sim::set_bits(&mut w, 1, 2, kind as u64);
    crate::sim::set_bits(&mut w, 3, 8, xo_yo as u64);
    for (k, a) in acc.iter().enumerate() {
        crate::sim::set_bits(&mut w, 11 + 32 * k, 32, *a as u64);
    }
    crate::sim::set_bits(&mut w, 139, 4, (n & 15) as u64);
    w
}

impl ProcDouble {
    pub fn new() -> Self {
        ProcDouble {
            state: PState::Idle,
            kind: 0,
            tag: false,
            xo_yo: 0,
            cell: 0,
            start: 0,
            n: 0,
            i: 0,
            acc: [0; 4],
            res: [0; RES_WORDS],
        }
    }

    fn addr(&self) -> u32 {
        let base = if self.kind == 1 {
            DOUBLE_CAUSTIC_BASE
        } else {
            0
        };
        let slot = (self.start + 5 * self.i) & 63;
        base.wrapping_add(self.cell << 10 | slot << 4)
    }
}

impl Default for ProcDouble {
    fn default() -> Self {
        Self::new()
    }
}

impl ProcModel for ProcDouble {
    fn reset(&mut self, _cfg: &[u32]) {
        *self = Self::new();
    }
    #[inline]
    fn job_ready(&self) -> bool {
        self.state == PState::Idle
    }
    #[inline]
    fn mem_req(&self) -> (bool, u32, u32) {
        // One read outstanding: tag 0.
        if self.state == PState::Req {
            (true, self.addr(), 0)
        } else {
            (false, 0, 0)
        }
    }
    #[inline]
    fn res(&self) -> (bool, &[u32]) {
        (self.state == PState::Res, &self.res)
    }
    #[inline]
    fn busy(&self) -> bool {
        self.state != PState::Idle
    }
    fn tick(&mut self, i: &ProcIn) {
        match self.state {
            PState::Idle => {
                if i.job_valid {
                    let b = i.job_bits;
                    let fg = i.job_kind == JobKind::FinalGather;
                    self.kind = i.job_kind as u8;
                    self.tag = b[0] & 1 == 1;
                    self.xo_yo = get_bits(b, if fg { 1 } else { 2 }, 8) as u8;
                    let pos = |k: usize| get_bits(b, 10 + 16 * k + 12, 4) as u32;
                    self.cell = pos(2) << 8 | pos(1) << 4 | pos(0);
                    self.start = get_bits(b, 9, 6) as u32;
                    self.n = 1 + get_bits(b, 1, 4) as u32;
                    self.i = 0;
                    self.acc = [0; 4];
                    self.state = PState::Req;
                }
            }
            PState::Req => {
                if i.mem_req_ready {
                    self.state = PState::Wait;
                }
            }
            PState::Wait => {
                if i.mem_rsp_valid {
                    for k in 0..4 {
                        self.acc[k] ^= i.mem_rsp_data[k];
                    }
                    self.i += 1;
                    if self.i == self.n {
                        self.res = pack(self.tag, self.kind, self.xo_yo, &self.acc, self.n);
                        self.state = PState::Res;
                    } else {
                        self.state = PState::Req;
                    }
                }
            }
            PState::Res => {
                if i.res_ready {
                    self.res = [0; RES_WORDS];
                    self.state = PState::Idle;
                }
            }
        }
    }
    fn describe(&self) -> String {
        format!(
            "double {:?} kind {} read {}/{} addr {:#x}",
            self.state,
            self.kind,
            self.i,
            self.n,
            self.addr()
        )
    }
}
