//! Cycle model of `rtl/pm_fp16_mul.sv`, the combinational binary16 multiplier (round to nearest
//! even, subnormals kept, NaN canonical 0x7e00): its function is [`Fp16::mul`] (docs/formats.md),
//! which parents (`pm_fp16_lanes`, `pm_selftest_top`, the photon processor) call directly as
//! the model of their `u_mul` instances. Stimulus `testbench/src/stim/fp16_mul.rs`, test
//! `testbench/tests/fp16_mul.rs` (and SoftFloat through `pm_fp16_lanes`).

use crate::num::Fp16;
use crate::sim::{CycleModel, PortKind, PortMap};

crate::ports! {
    /// Ports of `pm_fp16_mul`.
    pub struct Fp16MulPorts {
        a_i: input(16).kind(PortKind::Fp16),
        b_i: input(16).kind(PortKind::Fp16),
        prod_o: output(16).kind(PortKind::Fp16),
    }
}

/// The multiplier (no registers).
#[derive(Clone, Debug)]
pub struct Fp16Mul {
    pub p: Fp16MulPorts,
}

impl Default for Fp16Mul {
    fn default() -> Self {
        Fp16Mul {
            p: Fp16MulPorts::new(),
        }
    }
}

impl CycleModel for Fp16Mul {
    fn top(&self) -> &str {
        "pm_fp16_mul"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        let a = Fp16::from_bits(self.p.a_i.get(inp) as u16);
        let b = Fp16::from_bits(self.p.b_i.get(inp) as u16);
        self.p.prod_o.set(out, a.mul(b).to_bits() as u64);
    }
    fn tick(&mut self, _inp: &[u32]) {}
}
