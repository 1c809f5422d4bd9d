//! Cycle model of `rtl/pm_fp16_add.sv`, the combinational binary16 adder (round to nearest
//! even, subnormals kept, NaN canonical 0x7e00): its function is [`Fp16::add`] (docs/formats.md),
//! which parents (`pm_fp16_lanes`, `pm_selftest_top`, the photon processor) call directly as
//! the model of their `u_add` instances. Stimulus `testbench/src/stim/fp16_add.rs`, test
//! `testbench/tests/fp16_add.rs` (and SoftFloat through `pm_fp16_lanes`).

use crate::num::Fp16;
use crate::sim::{CycleModel, PortKind, PortMap};

crate::ports! {
    /// Ports of `pm_fp16_add`.
    pub struct Fp16AddPorts {
        a_i: input(16).kind(PortKind::Fp16),
        b_i: input(16).kind(PortKind::Fp16),
        sum_o: output(16).kind(PortKind::Fp16),
    }
}

/// The adder (no registers).
#[derive(Clone, Debug)]
pub struct Fp16Add {
    pub p: Fp16AddPorts,
}

impl Default for Fp16Add {
    fn default() -> Self {
        Fp16Add {
            p: Fp16AddPorts::new(),
        }
    }
}

impl CycleModel for Fp16Add {
    fn top(&self) -> &str {
        "pm_fp16_add"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        let a = Fp16::from_bits(self.p.a_i.get(inp) as u16);
        let b = Fp16::from_bits(self.p.b_i.get(inp) as u16);
        self.p.sum_o.set(out, a.add(b).to_bits() as u64);
    }
    fn tick(&mut self, _inp: &[u32]) {}
}
