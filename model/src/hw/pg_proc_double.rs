//! Cycle model of `rtl/pm_pg_proc_double.sv`, a TEST DOUBLE of the photon processor with its
//! declared ports ([`PgProcessorPorts`]: a [`CycleModel`] the gatherer top instantiates in a
//! processor slot through [`ProcessorPorts`], as it does `pm_pg_processor`), and its golden
//! answers ([`double_answer`]).
//!
//! The double is not the photon processor: it reads a few records at addresses derived from the
//! request's position and returns their XOR, so that the queues, dispatch, shared cache, memory
//! port and output arbiter can be checked cycle by cycle, and every result checked against an
//! answer, before the real processor is integrated. Its results are never reported as gathers.
//! It ignores `cfg_i` and `mem_rsp_id_i` and tags every read 0 (one read outstanding).
//! Partners: `hw/photon_gatherer_double.rs` (the top it serves), test
//! `testbench/tests/photon_gatherer_double.rs`.

use super::pg_processor::{PgProcessorPorts, ProcessorPorts, RES_WORDS};
use super::pg_queues::JobKind;
use crate::params::Params;
use crate::sim::{get_bits, CycleModel, PortMap};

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
    /// The port handles (`pm_pg_processor`'s list, for [`Params::HARDWARE`]).
    pub p: PgProcessorPorts,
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
            p: PgProcessorPorts::new(&Params::HARDWARE),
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

impl ProcessorPorts for ProcDouble {
    #[inline]
    fn proc_ports(&self) -> &PgProcessorPorts {
        &self.p
    }
}

impl ProcDouble {
    /// The asynchronous reset: every register to its reset value.
    fn reset(&mut self) {
        self.state = PState::Idle;
        self.kind = 0;
        self.tag = false;
        self.xo_yo = 0;
        self.cell = 0;
        self.start = 0;
        self.n = 0;
        self.i = 0;
        self.acc = [0; 4];
        self.res = [0; RES_WORDS];
    }

    /// The next-state logic at a clock edge (reset inactive).
    fn step(&mut self, inp: &[u32]) {
        let p = &self.p;
        match self.state {
            PState::Idle => {
                if p.job_valid_i.bit(inp) {
                    let b = p.job_bits_i.words(inp);
                    let kind = p.job_kind_i.get(inp) as u8;
                    let fg = kind == JobKind::FinalGather as u8;
                    self.kind = kind;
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
                if p.mem_req_ready_i.bit(inp) {
                    self.state = PState::Wait;
                }
            }
            PState::Wait => {
                if p.mem_rsp_valid_i.bit(inp) {
                    let d = p.mem_rsp_data_i.words(inp);
                    for (a, w) in self.acc.iter_mut().zip(d) {
                        *a ^= w;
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
                if p.res_ready_i.bit(inp) {
                    self.res = [0; RES_WORDS];
                    self.state = PState::Idle;
                }
            }
        }
    }
}

impl CycleModel for ProcDouble {
    fn top(&self) -> &str {
        "pm_pg_proc_double"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
        }
        let p = &self.p;
        let (req, res) = (self.state == PState::Req, self.state == PState::Res);
        p.job_ready_o.set(out, (self.state == PState::Idle) as u64);
        p.busy_o.set(out, (self.state != PState::Idle) as u64);
        p.mem_req_valid_o.set(out, req as u64);
        p.mem_req_addr_o
            .set(out, if req { self.addr().into() } else { 0 });
        // One read outstanding: tag 0.
        p.mem_req_id_o.set(out, 0);
        p.res_valid_o.set(out, res as u64);
        // `res` is zero outside Res.
        p.res_o.words_mut(out).copy_from_slice(&self.res);
    }
    fn tick(&mut self, inp: &[u32]) {
        if !self.p.rst_ni.bit(inp) {
            self.reset();
            return;
        }
        self.step(inp);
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
