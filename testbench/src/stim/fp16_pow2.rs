//! Stimulus of `rtl/pm_fp16_pow2.sv` (cycle model `pm_model::hw::fp16_pow2`, test
//! `tests/fp16_pow2.rs`): an exhaustive sweep, every one of the 2^16 inputs for each shift of a
//! list, one input per cycle (cycle `c` is shift `c >> 16`, input `c & 0xffff`).

use crate::harness::lockstep::Stimulus;
use pm_model::hw::fp16_pow2::Fp16Pow2Ports;

/// The shifts the finish can produce, and the ends of the port's range.
pub fn shifts() -> Vec<i32> {
    (-70..=40)
        .chain([-512, -300, -100, 100, 300, 511])
        .collect()
}

/// Every input for every shift of `shifts`.
pub struct Pow2Sweep {
    p: Fp16Pow2Ports,
    shifts: Vec<i32>,
}

impl Pow2Sweep {
    pub fn new(shifts: Vec<i32>) -> Self {
        Pow2Sweep {
            p: Fp16Pow2Ports::new(),
            shifts,
        }
    }

    /// Cycles of the whole sweep.
    pub fn cycles(&self) -> u64 {
        self.shifts.len() as u64 * 65_536
    }
}

impl Stimulus for Pow2Sweep {
    fn drive(&mut self, cycle: u64, _prev_out: &[u32], inp: &mut [u32]) {
        let s = self.shifts[((cycle >> 16) as usize).min(self.shifts.len() - 1)];
        self.p.s_i.set(inp, s as u64);
        self.p.x_i.set(inp, cycle & 0xffff);
    }
}
