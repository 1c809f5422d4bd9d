//! Stimulus of `rtl/pm_selftest_top.sv` (cycle model `pm_model::hw::selftest_top`, test
//! `tests/selftest_top.rs`, `pmsim selftest`): random operand pairs into the FIFO under
//! free / slow / stalled backpressure, and random packets on every loopback port
//! ([`super::packet_loopback::PacketDriver`]).

use super::packet_loopback::PacketDriver;
use crate::harness::lockstep::Stimulus;
use pm_model::hw::selftest_top::SelftestTopPorts;
use pm_model::params::Params;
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
    p: SelftestTopPorts,
    packets: PacketDriver,
    last_valid: bool,
    last_data: u64,
    drain: Drain,
    phase_left: u64,
    /// Break the input handshake at this cycle (drop `in_valid` while it is being held), to
    /// prove the RTL's stability assertion fires.
    pub violate_at: Option<u64>,
}

impl SelftestStim {
    pub fn new(params: &Params, seed: u64) -> Self {
        let p = SelftestTopPorts::new(params);
        let packets = PacketDriver::new(&p.map, params);
        SelftestStim {
            rng: Pcg64::seed_from_u64(seed),
            p,
            packets,
            last_valid: false,
            last_data: 0,
            drain: Drain::Free,
            phase_left: 0,
            violate_at: None,
        }
    }
}

impl Stimulus for SelftestStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let in_reset = cycle < RESET_CYCLES;
        self.p.rst_ni.set(inp, (!in_reset) as u64);

        // Input side: an offered word stays offered, unchanged, until taken.
        let held = self.last_valid && !self.p.in_ready_o.bit(prev_out) && !in_reset;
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
        self.p.in_valid_i.set(inp, valid as u64);
        self.p.in_data_i.set(inp, data);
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
        self.p.out_ready_i.set(inp, ready as u64);

        self.packets.drive(&mut self.rng, cycle, inp);
    }
}
