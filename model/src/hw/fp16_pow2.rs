//! Cycle model of `rtl/pm_fp16_pow2.sv`, the photon processor's exact power-of-two scaling of
//! a non-negative binary16 (seed section 7.3.4; docs/gatherer.md, "Datapath"): a combinational
//! leaf whose single definition is [`crate::gatherer::datapath::pow2`]. Test
//! `testbench/tests/fp16_pow2.rs` (every input against the RTL).

use crate::gatherer::datapath::pow2;
use crate::num::Fp16;
use crate::sim::{CycleModel, PortKind, PortMap};

crate::ports! {
    /// Ports of `pm_fp16_pow2`.
    pub struct Fp16Pow2Ports {
        x_i: input(16).kind(PortKind::Fp16),
        s_i: input(10),
        y_o: output(16).kind(PortKind::Fp16),
    }
}

/// `y_o = pow2(x_i, s_i)` (`s_i` a 10-bit two's-complement shift).
#[derive(Clone, Debug)]
pub struct Fp16Pow2 {
    pub p: Fp16Pow2Ports,
}

impl Default for Fp16Pow2 {
    fn default() -> Self {
        Self::new()
    }
}

impl Fp16Pow2 {
    pub fn new() -> Self {
        Fp16Pow2 {
            p: Fp16Pow2Ports::new(),
        }
    }

    /// The shift on `s_i` as a signed integer.
    pub fn shift(s_bits: u64) -> i32 {
        ((s_bits as u32 & 0x3ff) << 22) as i32 >> 22
    }
}

impl CycleModel for Fp16Pow2 {
    fn top(&self) -> &str {
        "pm_fp16_pow2"
    }
    fn ports(&self) -> &PortMap {
        &self.p.map
    }
    #[inline]
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        let x = Fp16::from_bits(self.p.x_i.get(inp) as u16);
        let s = Self::shift(self.p.s_i.get(inp));
        self.p.y_o.set(out, pow2(x, s).to_bits().into());
    }
    fn tick(&mut self, _inp: &[u32]) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shift_is_ten_bit_twos_complement() {
        assert_eq!(Fp16Pow2::shift(0x3ff), -1);
        assert_eq!(Fp16Pow2::shift(0x200), -512);
        assert_eq!(Fp16Pow2::shift(0x1ff), 511);
        let mut m = Fp16Pow2::new();
        let mut i = vec![0; m.ports().in_words()];
        let mut o = vec![0; m.ports().out_words()];
        m.p.x_i.set(&mut i, Fp16::from_f64(1.5).to_bits().into());
        m.p.s_i.set(&mut i, (-1i64) as u64);
        m.eval(&i, &mut o);
        assert_eq!(m.p.y_o.get(&o), u64::from(Fp16::from_f64(0.75).to_bits()));
    }
}
