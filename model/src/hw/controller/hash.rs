//! The controller top's counter hash: [`crate::controller::rng::hash24`] stepped as the RTL
//! steps it, one 64-bit multiply a cycle. Partners: `settle.rs` (the multiplier's input),
//! `cycle.rs` (the hash registers).

const MIX_C1: u64 = 0xbf58_476d_1ce4_e5b9;
const MIX_C2: u64 = 0x94d0_49bb_1331_11eb;

/// One step of the RTL's hash: the multiplier's product at step `step` from register `hz`
/// with the counters of dims U, V and Cell (`ctr_u`, `ctr_v`, `ctr_c`) and the seed.
pub fn hash_product(step: u32, hz: u64, ctr_u: u64, ctr_v: u64, ctr_c: u64, seed: u64) -> u64 {
    let fin = hz ^ (hz >> 31);
    if step & 1 == 1 {
        (hz ^ (hz >> 27)).wrapping_mul(MIX_C2)
    } else {
        let a = match step {
            0 => ctr_u,
            4 => ctr_v,
            8 => ctr_c,
            _ => seed ^ fin,
        };
        (a ^ (a >> 30)).wrapping_mul(MIX_C1)
    }
}

/// The hash24 counter (`tile << 32 | ofs << 24 | ray << 8 | dim`).
pub fn counter(tile: u32, pix: u32, ray: u32, dim: u64) -> u64 {
    u64::from(tile) << 32 | u64::from(pix & 0xff) << 24 | u64::from(ray) << 8 | dim
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::rng::{hash24, Dim};
    use crate::packet::PixelOffset;

    /// The RTL's nine hash steps give `hash24` of dims U and V; with importance sampling four
    /// more give dim Cell.
    #[test]
    fn stepped_hash_is_hash24() {
        let mut s = 3u64;
        for i in 0..2000u64 {
            s = crate::sampling::mix64(s ^ i);
            let (tile, pix, ray, seed) =
                (s as u32 >> 12, (s >> 20) as u32 & 0xff, i as u32 % 64, s);
            let (cu, cv) = (counter(tile, pix, ray, 1), counter(tile, pix, ray, 2));
            let mut hz = 0u64;
            let (mut hu, mut hv) = (0, 0);
            for step in 0..12 {
                if step == 4 {
                    hu = ((hz ^ (hz >> 31)) >> 40) as u32;
                }
                if step == 8 {
                    hv = ((hz ^ (hz >> 31)) >> 40) as u32;
                }
                hz = hash_product(step, hz, cu, cv, counter(tile, pix, ray, 0), seed);
            }
            let hc = ((hz ^ (hz >> 31)) >> 40) as u32;
            let ofs = PixelOffset {
                xo: (pix & 15) as u8,
                yo: (pix >> 4) as u8,
            };
            assert_eq!(hu, hash24(seed, tile, ofs, ray as u16, Dim::U));
            assert_eq!(hv, hash24(seed, tile, ofs, ray as u16, Dim::V));
            assert_eq!(hc, hash24(seed, tile, ofs, ray as u16, Dim::Cell));
        }
    }
}
