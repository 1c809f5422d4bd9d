//! Stimulus of `rtl/pm_fp16_add.sv` (cycle model `pm_model::hw::fp16_add`, test
//! `tests/fp16_add.rs`): a new operand pair every cycle, a special value (zeros, subnormal and
//! normal edges, infinities, NaNs) a quarter of the time. [`Fp16PairStim`] also drives
//! `pm_fp16_mul` (`stim/fp16_mul.rs`).

use super::selftest_top::fp16_operand;
use crate::harness::lockstep::Stimulus;
use pm_model::sim::PortHandle;
use rand::SeedableRng;
use rand_pcg::Pcg64;

/// Random operand pairs on `a_i`, `b_i`.
pub struct Fp16PairStim {
    rng: Pcg64,
    a: PortHandle,
    b: PortHandle,
}

impl Fp16PairStim {
    pub fn new(a: PortHandle, b: PortHandle, seed: u64) -> Self {
        Fp16PairStim {
            rng: Pcg64::seed_from_u64(seed),
            a,
            b,
        }
    }

    /// For `pm_fp16_add`.
    pub fn add(seed: u64) -> Self {
        let p = pm_model::hw::fp16_add::Fp16AddPorts::new();
        Self::new(p.a_i, p.b_i, seed)
    }
}

impl Stimulus for Fp16PairStim {
    fn drive(&mut self, _cycle: u64, _prev_out: &[u32], inp: &mut [u32]) {
        self.a.set(inp, fp16_operand(&mut self.rng) as u64);
        self.b.set(inp, fp16_operand(&mut self.rng) as u64);
    }
}
