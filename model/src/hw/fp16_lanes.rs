//! Cycle model of `rtl/pm_fp16_lanes.sv`: combinational lanes of `pm_fp16_add` and
//! `pm_fp16_mul`, whose single definition is [`crate::num::Fp16::add`] / [`crate::num::Fp16::mul`].

use crate::num::Fp16;
use crate::sim::{CycleModel, PortKind, PortMap};

/// Lanes in the RTL's default instance.
pub const LANES: usize = 8;

crate::ports! {
    /// Ports of `pm_fp16_lanes` (its default `LANES`).
    pub struct Fp16LanesPorts {
        a_i: input(16 * LANES).kind(PortKind::Fp16),
        b_i: input(16 * LANES).kind(PortKind::Fp16),
        sum_o: output(16 * LANES).kind(PortKind::Fp16),
        prod_o: output(16 * LANES).kind(PortKind::Fp16),
    }
}

/// The lanes block.
pub struct Fp16Lanes {
    pub h: Fp16LanesPorts,
}

impl Default for Fp16Lanes {
    fn default() -> Self {
        Self::new()
    }
}

impl Fp16Lanes {
    pub fn new() -> Self {
        Fp16Lanes {
            h: Fp16LanesPorts::new(),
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
        &self.h.map
    }
    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        for l in 0..LANES {
            let h = &self.h;
            let a = Fp16::from_bits(lane(h.a_i.words(inp), l));
            let b = Fp16::from_bits(lane(h.b_i.words(inp), l));
            set_lane(h.sum_o.words_mut(out), l, a.add(b).to_bits());
            set_lane(h.prod_o.words_mut(out), l, a.mul(b).to_bits());
        }
    }
    fn tick(&mut self, _inp: &[u32]) {}
}
