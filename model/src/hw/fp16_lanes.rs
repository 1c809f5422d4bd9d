//! Cycle model of `rtl/pm_fp16_lanes.sv`: combinational lanes of `pm_fp16_add` and
//! `pm_fp16_mul`, whose single definition is [`crate::num::Fp16::add`] / [`crate::num::Fp16::mul`].

use crate::num::Fp16;
use crate::sim::{CycleModel, Port, PortHandle, PortKind, PortMap};

/// Lanes in the RTL's default instance.
pub const LANES: usize = 8;

/// The lanes block.
pub struct Fp16Lanes {
    ports: PortMap,
    a: PortHandle,
    b: PortHandle,
    sum: PortHandle,
    prod: PortHandle,
}

impl Default for Fp16Lanes {
    fn default() -> Self {
        Self::new()
    }
}

impl Fp16Lanes {
    pub fn new() -> Self {
        let w = 16 * LANES;
        let ports = PortMap::new(vec![
            Port::input("a_i", w).kind(PortKind::Fp16),
            Port::input("b_i", w).kind(PortKind::Fp16),
            Port::output("sum_o", w).kind(PortKind::Fp16),
            Port::output("prod_o", w).kind(PortKind::Fp16),
        ]);
        Fp16Lanes {
            a: ports.handle("a_i"),
            b: ports.handle("b_i"),
            sum: ports.handle("sum_o"),
            prod: ports.handle("prod_o"),
            ports,
        }
    }
}

/// Lane `l` of a word buffer holding 16-bit lanes.
#[inline]
pub fn lane(words: &[u32], l: usize) -> u16 {
    (words[l / 2] >> (16 * (l % 2))) as u16
}

/// Set lane `l` of a word buffer holding 16-bit lanes.
#[inline]
pub fn set_lane(words: &mut [u32], l: usize, v: u16) {
    let sh = 16 * (l % 2);
    let w = &mut words[l / 2];
    *w = (*w & !(0xffff << sh)) | (v as u32) << sh;
}

impl CycleModel for Fp16Lanes {
    fn top(&self) -> &str {
        "pm_fp16_lanes"
    }
    fn ports(&self) -> &PortMap {
        &self.ports
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        for l in 0..LANES {
            let a = Fp16::from_bits(lane(self.a.words(inp), l));
            let b = Fp16::from_bits(lane(self.b.words(inp), l));
            set_lane(self.sum.words_mut(out), l, a.add(b).to_bits());
            set_lane(self.prod.words_mut(out), l, a.mul(b).to_bits());
        }
    }
    fn tick(&mut self, _inp: &[u32]) {}
}
