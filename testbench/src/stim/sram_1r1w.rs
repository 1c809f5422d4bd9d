//! Stimulus of `rtl/pm_sram_1r1w.sv` (cycle model `pm_model::hw::sram_1r1w`, test
//! `tests/sram_1r1w.rs`): random traffic in phases that reach the SRAM's corners: reads and
//! writes of the same address in one cycle (the read-first rule), a read of the word written in
//! the cycle before, back-to-back streams on both ports, every address including the first and
//! the last, idle cycles with garbage (and out-of-range addresses) on the disabled ports, and
//! traffic while the reset is held (the SRAM has none). Optionally one out-of-range access, to
//! prove the RTL's range assertions (and so the depth both sides assume).

use crate::harness::lockstep::Stimulus;
use pm_model::hw::sram_1r1w::{addr_width, Sram1r1w, Sram1r1wPorts};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Cycles with the reset held at the start of a run (traffic flows all the same).
pub const RESET_CYCLES: u64 = 3;

/// Traffic phases shared with the single-port stimulus ([`crate::stim::sram_1rw`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Enables and addresses uniformly random.
    Random,
    /// Both ports every cycle, streaming through consecutive addresses, the read `lag` words
    /// behind the write (0: the same address, 1: the word written in the cycle before).
    Stream { lag: usize },
    /// Reads and writes aimed at the same few addresses.
    Collide,
    /// Only the first and last two addresses.
    Edges,
    /// Enables mostly low, garbage on the disabled ports.
    Idle,
}

/// Picks phases and addresses for an SRAM of `depth` words with `aw` address bits.
#[derive(Clone, Debug)]
pub struct Traffic {
    pub rng: Pcg64,
    pub depth: usize,
    pub aw: usize,
    pub phase: Phase,
    left: u64,
    next: usize,
    hot: [usize; 4],
}

impl Traffic {
    pub fn new(seed: u64, depth: usize, aw: usize) -> Self {
        Traffic {
            rng: Pcg64::seed_from_u64(seed),
            depth,
            aw,
            phase: Phase::Random,
            left: 0,
            next: 0,
            hot: [0; 4],
        }
    }

    /// Advance the phase clock (call once per cycle).
    pub fn step(&mut self) {
        if self.left == 0 {
            self.phase = match self.rng.random_range(0..10) {
                0..=2 => Phase::Random,
                3..=4 => Phase::Stream {
                    lag: self.rng.random_range(0..3),
                },
                5..=6 => Phase::Collide,
                7 => Phase::Edges,
                _ => Phase::Idle,
            };
            self.left = self.rng.random_range(20..400);
            self.next = self.rng.random_range(0..self.depth);
            let d = self.depth;
            self.hot = std::array::from_fn(|_| self.rng.random_range(0..d));
        }
        self.left -= 1;
    }

    /// An address inside the array.
    pub fn any(&mut self) -> usize {
        self.rng.random_range(0..self.depth)
    }

    /// One of the current hot addresses.
    pub fn hot(&mut self) -> usize {
        self.hot[self.rng.random_range(0..self.hot.len())]
    }

    /// The first or last two addresses.
    pub fn edge(&mut self) -> usize {
        [0, 1, self.depth - 2, self.depth - 1][self.rng.random_range(0..4)]
    }

    /// The next address of a stream (wrapping at the depth).
    pub fn stream(&mut self) -> usize {
        let a = self.next;
        self.next = (self.next + 1) % self.depth;
        a
    }

    /// Any value of the address port, in range or not (for a disabled port).
    pub fn garbage(&mut self) -> usize {
        self.rng.random_range(0..1usize << self.aw)
    }

    /// A random data word of `words` `u32`s.
    pub fn data(&mut self, buf: &mut [u32]) {
        for w in buf {
            *w = self.rng.random();
        }
    }
}

/// What the stimulus has exercised, for the tests' coverage checks.
#[derive(Clone, Debug, Default)]
pub struct Coverage {
    pub reads: u64,
    pub writes: u64,
    /// Cycles with a read and a write of the same address.
    pub same_address: u64,
    /// Reads of the address written in the cycle before.
    pub read_after_write: u64,
    /// Reads in consecutive cycles.
    pub back_to_back_reads: u64,
    /// Writes in consecutive cycles.
    pub back_to_back_writes: u64,
    /// Per address: read at least once, written at least once.
    pub read_addr: Vec<bool>,
    pub written_addr: Vec<bool>,
}

/// A deliberate protocol violation, for proving the RTL's assertions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Violation {
    /// A read of address `Depth` (the first one out of range).
    ReadOutOfRange,
    /// A write of address `Depth`.
    WriteOutOfRange,
}

/// Random traffic for `pm_sram_1r1w` with its default parameters.
pub struct Sram1r1wStim {
    t: Traffic,
    p: Sram1r1wPorts,
    data: Vec<u32>,
    last: Option<(bool, usize, bool)>,
    pub cov: Coverage,
    /// Make `violation` at this cycle.
    pub violate: Option<(u64, Violation)>,
}

impl Sram1r1wStim {
    pub fn new(ports: &Sram1r1wPorts, seed: u64) -> Self {
        let depth = Sram1r1w::DEFAULT_DEPTH;
        Sram1r1wStim {
            t: Traffic::new(seed, depth, addr_width(depth)),
            p: ports.clone(),
            data: vec![0; ports.wdata_i.width.div_ceil(32)],
            last: None,
            cov: Coverage {
                read_addr: vec![false; depth],
                written_addr: vec![false; depth],
                ..Coverage::default()
            },
            violate: None,
        }
    }

    /// One cycle's (we, waddr, re, raddr) for the current phase.
    fn pick(&mut self) -> (bool, usize, bool, usize) {
        let t = &mut self.t;
        match t.phase {
            Phase::Random => {
                let (we, re) = (t.rng.random_bool(0.5), t.rng.random_bool(0.5));
                (we, t.any(), re, t.any())
            }
            Phase::Stream { lag } => {
                let w = t.stream();
                (true, w, true, (w + t.depth - lag) % t.depth)
            }
            Phase::Collide => {
                let w = t.hot();
                let r = if t.rng.random_bool(0.7) { w } else { t.hot() };
                (t.rng.random_bool(0.8), w, t.rng.random_bool(0.8), r)
            }
            Phase::Edges => {
                let (we, re) = (t.rng.random_bool(0.6), t.rng.random_bool(0.6));
                (we, t.edge(), re, t.edge())
            }
            Phase::Idle => (
                t.rng.random_bool(0.05),
                t.garbage(),
                t.rng.random_bool(0.05),
                t.garbage(),
            ),
        }
    }
}

impl Stimulus for Sram1r1wStim {
    fn drive(&mut self, cycle: u64, _prev_out: &[u32], inp: &mut [u32]) {
        let p = &self.p;
        p.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        self.t.step();
        let (mut we, mut waddr, mut re, mut raddr) = self.pick();
        // A disabled port may carry any address; an enabled one stays in range.
        let d = self.t.depth;
        if we && waddr >= d {
            we = false;
        }
        if re && raddr >= d {
            re = false;
        }
        match self.violate {
            Some((c, Violation::ReadOutOfRange)) if c == cycle => (re, raddr) = (true, d),
            Some((c, Violation::WriteOutOfRange)) if c == cycle => (we, waddr) = (true, d),
            _ => {}
        }
        self.t.data(&mut self.data);
        let p = &self.p;
        p.we_i.set(inp, we as u64);
        p.waddr_i.set(inp, waddr as u64);
        p.wdata_i.words_mut(inp).copy_from_slice(&self.data);
        p.re_i.set(inp, re as u64);
        p.raddr_i.set(inp, raddr as u64);

        let c = &mut self.cov;
        if re && raddr < d {
            c.reads += 1;
            c.read_addr[raddr] = true;
            if we && waddr == raddr {
                c.same_address += 1;
            }
            if self.last.is_some_and(|(lwe, la, _)| lwe && la == raddr) {
                c.read_after_write += 1;
            }
            if self.last.is_some_and(|(_, _, lre)| lre) {
                c.back_to_back_reads += 1;
            }
        }
        if we && waddr < d {
            c.writes += 1;
            c.written_addr[waddr] = true;
            if self.last.is_some_and(|(lwe, _, _)| lwe) {
                c.back_to_back_writes += 1;
            }
        }
        self.last = Some((we, waddr, re));
    }
}
