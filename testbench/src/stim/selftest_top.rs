//! `pmsim selftest`: the FIFO, the fp16 units and the packet loopback of `pm_selftest_top` in
//! lockstep with their cycle models, under random traffic and backpressure.

use crate::harness::lockstep::Stimulus;
use pm_model::catalog;
use pm_model::packet::LeafLayout;
use pm_model::params::Params;
use pm_model::sim::{PortHandle, PortMap};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Cycles with the reset held at the start of a run.
pub const RESET_CYCLES: u64 = 3;

/// Interesting binary16 operands: zeros, subnormal edges, normal edges, one, max, infinities,
/// NaNs with several payloads.
pub const FP16_SPECIALS: &[u16] = &[
    0x0000, 0x8000, 0x0001, 0x8001, 0x03ff, 0x83ff, 0x0400, 0x8400, 0x3c00, 0xbc00, 0x3bff, 0x3c01,
    0x7bff, 0xfbff, 0x7c00, 0xfc00, 0x7e00, 0x7c01, 0xfe00, 0x7fff, 0x0200, 0x4000, 0xc000, 0x5bff,
    0x1400, 0x9400,
];

/// A binary16 operand: a special one a quarter of the time, else random bits.
pub fn fp16_operand(rng: &mut Pcg64) -> u16 {
    if rng.random_range(0..4) == 0 {
        FP16_SPECIALS[rng.random_range(0..FP16_SPECIALS.len())]
    } else {
        rng.random()
    }
}

/// Phases of the output side's readiness.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Drain {
    Free,
    Slow,
    Stall,
}

/// Random traffic for `pm_selftest_top`.
pub struct SelftestStim {
    rng: Pcg64,
    rst_ni: PortHandle,
    in_valid: PortHandle,
    in_ready: PortHandle,
    in_data: PortHandle,
    out_ready: PortHandle,
    lanes: Vec<(PortHandle, Vec<LeafLayout>, Vec<Option<u64>>)>,
    last_valid: bool,
    last_data: u64,
    drain: Drain,
    phase_left: u64,
    /// Break the input handshake at this cycle (drop `in_valid` while it is being held), to
    /// prove the RTL's stability assertion fires.
    pub violate_at: Option<u64>,
}

impl SelftestStim {
    pub fn new(ports: &PortMap, params: &Params, seed: u64) -> Self {
        let lanes = catalog::packets(params)
            .into_iter()
            .map(|l| {
                let leaves = l.leaves();
                // Type codes are fixed per variant; keep them right in the valid-shaped half.
                let fixed = leaves
                    .iter()
                    .map(|leaf| {
                        let top = leaf.path.split('.').next().unwrap_or("");
                        l.field(top).and_then(|f| f.value)
                    })
                    .collect();
                (ports.handle(&format!("{}_i", l.name)), leaves, fixed)
            })
            .collect();
        SelftestStim {
            rng: Pcg64::seed_from_u64(seed),
            rst_ni: ports.handle("rst_ni"),
            in_valid: ports.handle("in_valid_i"),
            in_ready: ports.handle("in_ready_o"),
            in_data: ports.handle("in_data_i"),
            out_ready: ports.handle("out_ready_i"),
            lanes,
            last_valid: false,
            last_data: 0,
            drain: Drain::Free,
            phase_left: 0,
            violate_at: None,
        }
    }

    fn packet(&mut self, lane: usize, inp: &mut [u32]) {
        let (h, leaves, fixed) = &self.lanes[lane];
        let words = h.words_mut(inp);
        words.fill(0);
        let shaped = self.rng.random_bool(0.5);
        for (leaf, fixed) in leaves.iter().zip(fixed) {
            let mut v: u64 = self.rng.random();
            if leaf.width < 64 {
                v &= (1u64 << leaf.width) - 1;
            }
            if shaped {
                if let Some(c) = fixed {
                    v = *c;
                } else if leaf.path.ends_with("reserved") {
                    v = 0;
                } else if leaf.fp16 {
                    v &= 0x7fff;
                    if v & 0x7c00 == 0x7c00 {
                        v = 0x7c00; // +inf, not a NaN
                    }
                }
            }
            pm_model::sim::set_bits(words, leaf.offset, leaf.width, v);
        }
    }
}

impl Stimulus for SelftestStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let in_reset = cycle < RESET_CYCLES;
        self.rst_ni.set(inp, (!in_reset) as u64);

        // Input side: an offered word stays offered, unchanged, until taken.
        let held = self.last_valid && self.in_ready.get(prev_out) == 0 && !in_reset;
        let (valid, data) = if held && self.violate_at != Some(cycle) {
            (true, self.last_data)
        } else if held {
            (false, self.last_data)
        } else {
            let p = match self.drain {
                Drain::Free => 0.6,
                Drain::Slow => 0.9,
                Drain::Stall => 0.95,
            };
            let v = !in_reset && self.rng.random_bool(p);
            let a = fp16_operand(&mut self.rng) as u64;
            let b = fp16_operand(&mut self.rng) as u64;
            (v, a | b << 16)
        };
        self.in_valid.set(inp, valid as u64);
        self.in_data.set(inp, data);
        self.last_valid = valid;
        self.last_data = data;

        // Output side: free-running, slow, or stalled long enough to fill the FIFO.
        if self.phase_left == 0 {
            self.drain = match self.rng.random_range(0..3) {
                0 => Drain::Free,
                1 => Drain::Slow,
                _ => Drain::Stall,
            };
            self.phase_left = self.rng.random_range(50..600);
        }
        self.phase_left -= 1;
        let ready = match self.drain {
            Drain::Free => self.rng.random_bool(0.9),
            Drain::Slow => self.rng.random_bool(0.2),
            Drain::Stall => false,
        };
        self.out_ready.set(inp, ready as u64);

        // Each packet port takes a new packet now and then (and every port in the first
        // cycles), like a bus that is idle most of the time.
        for lane in 0..self.lanes.len() {
            if cycle < 2 || self.rng.random_range(0..8) == 0 {
                self.packet(lane, inp);
            }
        }
    }
}
