//! Final-gather reordering in the controller (section 7.3.3; the tiled direction-binned
//! reordering of the dissertation's chapter 3): all `P R_FG N_FG` rays of a tile are generated
//! and stored first, then the store is swept once per direction bin, sending the rays of that
//! bin in store order. Rays in one bin are nearly parallel and start in one tile, so their hit
//! points, and the photon-map nodes their gathers read, are close together.
//!
//! Bins are a `b x b` grid over the ray direction's [`QDir`] codes (world-space theta, phi):
//! `bin = (theta * b >> 16) * b + (phi * b >> 16)`. Integer only.

use crate::num::QDir;
use crate::scene::Reorder;

/// Direction bin of `d` among `bins_per_axis^2` bins.
pub fn bin_of(d: QDir, bins_per_axis: u32) -> u32 {
    let b = bins_per_axis.max(1);
    let t = (u32::from(d.theta) * b) >> 16;
    let p = (u32::from(d.phi) * b) >> 16;
    t * b + p
}

/// The send order of `dirs` (indices into the store): store order for [`Reorder::None`],
/// one stable pass per bin for [`Reorder::Binned`].
pub fn send_order(dirs: &[QDir], reorder: Reorder, bins_per_axis: u32) -> Vec<usize> {
    let mut order: Vec<usize> = (0..dirs.len()).collect();
    if reorder == Reorder::Binned {
        // A stable sort by bin is exactly the multi-pass sweep (bin-major, store order within).
        order.sort_by_key(|&i| bin_of(dirs[i], bins_per_axis));
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_cover_the_grid_and_sweep_is_stable() {
        let d = |theta, phi| QDir { theta, phi };
        assert_eq!(bin_of(d(0, 0), 8), 0);
        assert_eq!(bin_of(d(u16::MAX, u16::MAX), 8), 63);
        assert_eq!(bin_of(d(0x8000, 0x4000), 4), 2 * 4 + 1);
        let dirs = [d(0x9000, 0), d(0, 0), d(0x9000, 1), d(0, 5)];
        assert_eq!(send_order(&dirs, Reorder::Binned, 2), vec![1, 3, 0, 2]);
        assert_eq!(send_order(&dirs, Reorder::None, 2), vec![0, 1, 2, 3]);
    }
}
