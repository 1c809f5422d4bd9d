//! The controller's frame-buffer and irradiance accumulators (docs/controller.md, "Frame
//! buffer"). Results return from the photon gatherer in an order that depends on its hashed
//! queues and on the controller's reordering; so that the image does not, binary16 results are
//! summed exactly, as integers in units of 2^-24 (the smallest binary16 subnormal), and rounded
//! to binary16 once, when the tile is done. Hand-written: the RTL controller must do the same.
//!
//! In `--numerics f64` the same accumulator sums f64 values (no packets, no rounding).

use crate::num::Fp16;
use crate::packet::Rgb16;
use glam::DVec3;

/// Exact units (2^-24) of a finite non-negative binary16; infinities and NaN count as the
/// largest finite value, negative values as zero (the packets' domain excludes them).
pub fn units(x: Fp16) -> i64 {
    let b = x.to_bits();
    if b & 0x8000 != 0 {
        return 0;
    }
    let e = i64::from(b >> 10);
    let m = i64::from(b & 0x3ff);
    match e {
        0 => m,
        31 => 2047 << 29,
        _ => (1024 + m) << (e - 1),
    }
}

/// Binary16 of `u * 2^-24`, one round-to-nearest-even, saturating at 65504.
pub fn from_units(u: i64) -> Fp16 {
    let max = units(Fp16::MAX);
    if u >= max {
        return Fp16::MAX;
    }
    // u < 2^40: exact in f64, so from_f64 rounds once.
    Fp16::from_f64(u.max(0) as f64 * (1.0 / 16_777_216.0))
}

/// One RGB accumulator.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Accum {
    exact: [i64; 3],
    float: DVec3,
}

impl Accum {
    /// Add a binary16 result exactly.
    pub fn add_fp16(&mut self, c: Rgb16) {
        for (a, v) in self.exact.iter_mut().zip([c.r, c.g, c.b]) {
            *a = a.saturating_add(units(v));
        }
    }

    /// Add an f64 value (`--numerics f64`).
    pub fn add_f64(&mut self, c: DVec3) {
        self.float += c;
    }

    /// The exact sum rounded to binary16.
    pub fn fp16(&self) -> Rgb16 {
        Rgb16 {
            r: from_units(self.exact[0]),
            g: from_units(self.exact[1]),
            b: from_units(self.exact[2]),
        }
    }

    /// The f64 sum.
    pub fn f64(&self) -> DVec3 {
        self.float
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_are_exact_and_round_trip() {
        for b in 0..0x7c00u16 {
            let x = Fp16::from_bits(b);
            assert_eq!(from_units(units(x)), x, "{b:#06x}");
            assert_eq!(units(x) as f64 * 2f64.powi(-24), x.to_f64());
        }
        assert_eq!(from_units(units(Fp16::MAX) * 3), Fp16::MAX);
    }

    #[test]
    fn sums_do_not_depend_on_order() {
        let seed = crate::sampling::seed_from_env("sums_do_not_depend_on_order", 5);
        let mut s = crate::sampling::Stream::new(seed, crate::sampling::Domain::Reference, 0);
        let vals: Vec<Rgb16> = (0..500)
            .map(|_| {
                let v = Fp16::from_f64(s.next_f64() * 10f64.powf(s.next_f64() * 8.0 - 6.0));
                Rgb16 { r: v, g: v, b: v }
            })
            .collect();
        let mut a = Accum::default();
        let mut b = Accum::default();
        vals.iter().for_each(|v| a.add_fp16(*v));
        vals.iter().rev().for_each(|v| b.add_fp16(*v));
        assert_eq!(a.fp16(), b.fp16());
    }
}
