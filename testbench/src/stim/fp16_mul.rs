//! Stimulus of `rtl/pm_fp16_mul.sv` (cycle model `pm_model::hw::fp16_mul`, test
//! `tests/fp16_mul.rs`): [`super::fp16_add::Fp16PairStim`] on the multiplier's operands.

use super::fp16_add::Fp16PairStim;

/// Random operand pairs for `pm_fp16_mul`.
pub fn fp16_mul_stim(seed: u64) -> Fp16PairStim {
    let p = pm_model::hw::fp16_mul::Fp16MulPorts::new();
    Fp16PairStim::new(p.a_i, p.b_i, seed)
}
