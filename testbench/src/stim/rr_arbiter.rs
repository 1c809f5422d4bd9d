//! Stimulus of `rtl/pm_rr_arbiter.sv` with its default parameter (cycle model
//! `pm_model::hw::rr_arbiter`, test `tests/rr_arbiter.rs`): random request masks that change
//! often, one requester held for long runs (lock-in), and acknowledges that come late, as a
//! stalled consumer gives them. `ack_i` is only raised while some request is up (the RTL asserts
//! that an acknowledge has a grant, and `valid_o` is "any request").

use super::common::RESET_CYCLES;
use crate::harness::lockstep::Stimulus;
use pm_model::hw::rr_arbiter::{RrArbiter, RrArbiterPorts};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Random requests and acknowledges for `pm_rr_arbiter`.
pub struct RrArbiterStim {
    rng: Pcg64,
    p: RrArbiterPorts,
    n: usize,
    req: u64,
}

impl RrArbiterStim {
    pub fn new(n: usize, seed: u64) -> Self {
        RrArbiterStim {
            rng: Pcg64::seed_from_u64(seed),
            p: RrArbiterPorts::new(n),
            n,
            req: 0,
        }
    }

    pub fn with_defaults(seed: u64) -> Self {
        Self::new(RrArbiter::DEFAULT_N, seed)
    }
}

impl Stimulus for RrArbiterStim {
    fn drive(&mut self, cycle: u64, _prev_out: &[u32], inp: &mut [u32]) {
        self.p.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        let all = (1u64 << self.n) - 1;
        // Requests: mostly kept, sometimes one bit toggled, sometimes a new mask.
        match self.rng.random_range(0..10) {
            0..=5 => {}
            6..=8 => self.req ^= 1 << self.rng.random_range(0..self.n),
            _ => self.req = self.rng.random::<u64>() & all,
        }
        self.p.req_i.set(inp, self.req);
        let ack = self.req != 0 && self.rng.random_bool(0.4);
        self.p.ack_i.set(inp, ack as u64);
    }
}
