//! Stimulus of `rtl/pm_sram_1rw.sv` (cycle model `pm_model::hw::sram_1rw`, test
//! `tests/sram_1rw.rs`): random traffic in the phases of [`crate::stim::sram_1r1w::Traffic`]:
//! a read of the word written in the cycle before, back-to-back reads and writes, writes right
//! after reads (the read word must be held), every address including the first and the last,
//! idle cycles with garbage on the ports, traffic while the reset is held. Optionally one
//! out-of-range access, to prove the RTL's range assertion (and so the depth both sides
//! assume).

use crate::harness::lockstep::Stimulus;
use crate::stim::sram_1r1w::{Coverage, Phase, Traffic, RESET_CYCLES};
use pm_model::hw::sram_1r1w::addr_width;
use pm_model::hw::sram_1rw::{Sram1rw, Sram1rwPorts};
use rand::Rng;

/// Random traffic for `pm_sram_1rw` with its default parameters.
pub struct Sram1rwStim {
    t: Traffic,
    p: Sram1rwPorts,
    data: Vec<u32>,
    /// (req, we, addr) of the previous cycle.
    last: Option<(bool, bool, usize)>,
    /// The address last written.
    written: usize,
    pub cov: Coverage,
    /// Cycles with a write right after a read (rdata_o must hold the read word).
    pub write_after_read: u64,
    /// Make a request to address `Depth` (the first one out of range) at this cycle.
    pub violate_at: Option<u64>,
}

impl Sram1rwStim {
    pub fn new(ports: &Sram1rwPorts, seed: u64) -> Self {
        let depth = Sram1rw::DEFAULT_DEPTH;
        Sram1rwStim {
            t: Traffic::new(seed, depth, addr_width(depth)),
            p: ports.clone(),
            data: vec![0; ports.wdata_i.width.div_ceil(32)],
            last: None,
            written: 0,
            cov: Coverage {
                read_addr: vec![false; depth],
                written_addr: vec![false; depth],
                ..Coverage::default()
            },
            write_after_read: 0,
            violate_at: None,
        }
    }

    /// One cycle's (req, we, addr) for the current phase.
    fn pick(&mut self) -> (bool, bool, usize) {
        let t = &mut self.t;
        match t.phase {
            Phase::Random => (t.rng.random_bool(0.7), t.rng.random_bool(0.5), t.any()),
            Phase::Stream { lag } => {
                if t.rng.random_bool(0.5) {
                    (true, true, t.stream())
                } else {
                    (true, false, (self.written + t.depth - lag) % t.depth)
                }
            }
            Phase::Collide => {
                let a = if t.rng.random_bool(0.7) {
                    self.written
                } else {
                    t.hot()
                };
                (t.rng.random_bool(0.9), t.rng.random_bool(0.5), a)
            }
            Phase::Edges => (t.rng.random_bool(0.7), t.rng.random_bool(0.5), t.edge()),
            Phase::Idle => (t.rng.random_bool(0.05), t.rng.random_bool(0.5), t.garbage()),
        }
    }
}

impl Stimulus for Sram1rwStim {
    fn drive(&mut self, cycle: u64, _prev_out: &[u32], inp: &mut [u32]) {
        self.p.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        self.t.step();
        let (mut req, we, mut addr) = self.pick();
        let d = self.t.depth;
        // An idle port may carry any address; a request stays in range.
        if req && addr >= d {
            req = false;
        }
        if self.violate_at == Some(cycle) {
            (req, addr) = (true, d);
        }
        self.t.data(&mut self.data);
        let p = &self.p;
        p.req_i.set(inp, req as u64);
        p.we_i.set(inp, we as u64);
        p.addr_i.set(inp, addr as u64);
        p.wdata_i.words_mut(inp).copy_from_slice(&self.data);

        let c = &mut self.cov;
        let last_read = self.last.is_some_and(|(r, w, _)| r && !w);
        let last_write = self.last.filter(|&(r, w, _)| r && w).map(|l| l.2);
        if req && addr < d {
            if we {
                c.writes += 1;
                c.written_addr[addr] = true;
                self.written = addr;
                if last_write.is_some() {
                    c.back_to_back_writes += 1;
                }
                if last_read {
                    self.write_after_read += 1;
                }
            } else {
                c.reads += 1;
                c.read_addr[addr] = true;
                if last_write == Some(addr) {
                    c.read_after_write += 1;
                }
                if last_read {
                    c.back_to_back_reads += 1;
                }
            }
        }
        self.last = Some((req, we, addr));
    }
}
