//! The controller's random source for final-gather directions (section 7.3.3 and chapter 6:
//! "a deterministic hardware-style random source"). A counter-based hash, so any unit, the
//! RTL included, reproduces every sample from its coordinates alone and the result never
//! depends on the order work is done in:
//!
//! `u = mix64(seed ^ mix64(tile << 32 | ofs << 24 | ray << 8 | dim)) >> 40`, a 24-bit integer,
//! and the uniform is `u * 2^-24` (exact in binary32, in `[0, 1)`). `mix64` is SplitMix64's
//! finaliser ([`crate::sampling::mix64`]): two 64-bit multiplies, shifts and xors.

use crate::packet::PixelOffset;
use crate::sampling::mix64;

/// What a uniform is used for (the `dim` field of the counter).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Dim {
    /// Cell choice in the combined table.
    Cell = 0,
    /// First coordinate within the cell (or of the cosine hemisphere).
    U = 1,
    /// Second coordinate.
    V = 2,
}

/// The 24-bit counter hash.
pub fn hash24(seed: u64, tile: u32, ofs: PixelOffset, ray: u16, dim: Dim) -> u32 {
    let o = u64::from(ofs.yo) << 4 | u64::from(ofs.xo);
    let counter = u64::from(tile) << 32 | o << 24 | u64::from(ray) << 8 | dim as u64;
    (mix64(seed ^ mix64(counter)) >> 40) as u32
}

/// Uniform in `[0, 1)` with 24 bits, as binary32.
pub fn uniform(seed: u64, tile: u32, ofs: PixelOffset, ray: u16, dim: Dim) -> f32 {
    hash24(seed, tile, ofs, ray, dim) as f32 * (1.0 / 16_777_216.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_give_distinct_repeatable_uniforms() {
        let o = PixelOffset { xo: 3, yo: 9 };
        let a = uniform(1, 5, o, 7, Dim::U);
        assert_eq!(a, uniform(1, 5, o, 7, Dim::U));
        assert_ne!(a, uniform(1, 5, o, 7, Dim::V));
        assert_ne!(a, uniform(1, 5, o, 8, Dim::U));
        assert_ne!(a, uniform(2, 5, o, 7, Dim::U));
        // Roughly uniform: mean of 4096 samples near 1/2.
        let m: f32 = (0..4096u16)
            .map(|r| uniform(9, 0, o, r, Dim::Cell))
            .sum::<f32>()
            / 4096.0;
        assert!((m - 0.5).abs() < 0.02, "mean {m}");
        assert!((0..4096u16).all(|r| uniform(9, 1, o, r, Dim::V) < 1.0));
    }
}
