//! Cycle model of `rtl/pm_fp16_pow2.sv`, the photon processor's exact power-of-two scaling
//! (combinational, docs/gatherer.md "Datapath"): its function is
//! [`datapath::pow2`](crate::gatherer::datapath::pow2), which the processor's model calls
//! directly for its `u_pow2` instances. Stimulus `testbench/src/stim/fp16_pow2.rs`, test
//! `testbench/tests/fp16_pow2.rs`.

use crate::gatherer::datapath::pow2;
use crate::num::Fp16;
use crate::sim::{CycleModel, PortKind, PortMap};

/// Width of the signed shift `s_i`.
pub const SHIFT_W: usize = 10;

crate::ports! {
    /// Ports of `pm_fp16_pow2`.
    pub struct Fp16Pow2Ports {
        x_i: input(16).kind(PortKind::Fp16),
        s_i: input(SHIFT_W),
        y_o: output(16).kind(PortKind::Fp16),
    }
}

/// The scaler (no registers).
#[derive(Clone, Debug)]
pub struct Fp16Pow2 {
    pub p: Fp16Pow2Ports,
}

impl Default for Fp16Pow2 {
    fn default() -> Self {
        Fp16Pow2 {
            p: Fp16Pow2Ports::new(),
        }
    }
}

/// `s_i` as the signed shift it encodes (two's complement, [`SHIFT_W`] bits).
pub fn shift_of(bits: u64) -> i32 {
    let v = (bits & ((1 << SHIFT_W) - 1)) as i32;
    if v >= 1 << (SHIFT_W - 1) {
        v - (1 << SHIFT_W)
    } else {
        v
    }
}

impl CycleModel for Fp16Pow2 {
    fn top(&self) -> &str {
        "pm_fp16_pow2"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        let x = Fp16::from_bits(self.p.x_i.get(inp) as u16);
        let s = shift_of(self.p.s_i.get(inp));
        self.p.y_o.set(out, pow2(x, s).to_bits() as u64);
    }
    fn tick(&mut self, _inp: &[u32]) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shift_port_is_twos_complement() {
        assert_eq!(shift_of(0), 0);
        assert_eq!(shift_of(511), 511);
        assert_eq!(shift_of(512), -512);
        assert_eq!(shift_of(0x3ff), -1);
    }
}
