//! Combined importance sampling of final-gather directions (section 7.3.3 and the
//! dissertation's chapter 6): the photon gatherer's energy table of `C_J` cells (Table 7.6) is
//! merged with the BRDF's p.d.f. into one table, `p = (N_B / N) p_B + (N_P / N) p_P`, and the
//! `N_FG` directions are drawn from it.
//!
//! Cells (the photon gatherer's definition, docs/gatherer.md): over the hemisphere frame
//! `(t, b, n)` of the normal's spherical angles, row `r` covers `1 - cos^2 theta` in
//! `[r / C_theta, (r + 1) / C_theta)` and column `c` covers `phi` in `[2 pi c / C_phi,
//! 2 pi (c + 1) / C_phi)`, measured from `t` towards `b`. Every cell has the same mass, `1 /
//! C_J`, under the cosine-weighted p.d.f., so the Lambertian BRDF's table `p_B` is uniform.
//!
//! `p_P` is the table normalised after adding a floor of `is_floor` times the mean cell to
//! every cell (cells without photons keep a non-zero probability, so the estimator stays
//! unbiased); a table with no energy at all makes `p_P` uniform. `N_B / N = N_P / N = 1/2`.
//! Within a cell the direction is cosine-distributed, so its density is
//! `p_cell C_J cos(theta) / pi` and the irradiance weight of one ray is
//! `W_IC = pi / (N_FG p_cell C_J)`. Arithmetic is binary32 in the order written (the chapter
//! gives the controller an embedded CPU).

use crate::controller::rng::{uniform, Dim};
use crate::num::{Fp16, QDir};
use crate::packet::PixelOffset;
use crate::params::Params;
use glam::DVec3;

/// Fraction of the combined p.d.f. taken from the BRDF, `N_B / N`.
pub const BRDF_FRACTION: f32 = 0.5;

/// The hemisphere frame `(t, b, n)` of a normal code, at the angles the photon gatherer's
/// energy table uses ([`crate::gatherer::datapath::hemisphere_frame_f64`]): the controller
/// samples its directions in the frame the table's cells were binned in.
pub fn hemisphere_frame(n: QDir) -> (DVec3, DVec3, DVec3) {
    crate::gatherer::datapath::hemisphere_frame_f64(n)
}

/// The same frame for an unquantised unit normal (`--numerics f64`).
pub fn hemisphere_frame_of(n: DVec3) -> (DVec3, DVec3, DVec3) {
    crate::gatherer::datapath::frame_from_angles(n.z.clamp(-1.0, 1.0).acos(), n.y.atan2(n.x))
}

/// The energy-table cell of an arrival direction `w` (pointing away from the surface) in the
/// frame `(t, b, n)`, or `None` from behind. Binary64; the photon gatherer's integer version
/// is the hardware's (docs/gatherer.md).
pub fn cell_of(frame: &(DVec3, DVec3, DVec3), w: DVec3, params: &Params) -> Option<usize> {
    let (t, b, n) = frame;
    let wz = w.dot(*n);
    if wz <= 0.0 {
        return None;
    }
    let (ct, cp) = (params.c_j_theta, params.c_j_phi);
    let row = (((1.0 - wz * wz).max(0.0) * ct as f64) as usize).min(ct - 1);
    let mut phi = w.dot(*b).atan2(w.dot(*t));
    if phi < 0.0 {
        phi += std::f64::consts::TAU;
    }
    let col = ((phi / std::f64::consts::TAU * cp as f64) as usize).min(cp - 1);
    Some(row * cp + col)
}

/// A combined table: per-cell probabilities and their running sum.
#[derive(Clone, Debug, PartialEq)]
pub struct CombinedTable {
    pub p: Vec<f32>,
    pub cdf: Vec<f32>,
}

impl CombinedTable {
    /// Merge an energy table (cell luminances) with the uniform BRDF table.
    pub fn new(energy: &[f32], is_floor: f32) -> CombinedTable {
        let c = energy.len().max(1);
        let uni = 1.0 / c as f32;
        let clean: Vec<f32> = energy
            .iter()
            .map(|&e| if e.is_finite() && e > 0.0 { e } else { 0.0 })
            .collect();
        let sum: f32 = clean.iter().sum();
        let floor = is_floor * (sum / c as f32);
        let total = sum + floor * c as f32;
        let p: Vec<f32> = clean
            .iter()
            .map(|&e| {
                let pp = if total > 0.0 && total.is_finite() {
                    (e + floor) / total
                } else {
                    uni
                };
                BRDF_FRACTION * uni + (1.0 - BRDF_FRACTION) * pp
            })
            .collect();
        let mut cdf = Vec::with_capacity(p.len());
        let mut run = 0f32;
        for &x in &p {
            run += x;
            cdf.push(run);
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        CombinedTable { p, cdf }
    }

    /// The cell a uniform in `[0, 1)` selects: the first whose running sum exceeds it.
    pub fn pick(&self, u: f32) -> usize {
        self.cdf
            .iter()
            .position(|&c| u < c)
            .unwrap_or(self.cdf.len() - 1)
    }
}

/// The luminance table of an IS/Ravg result's fp16 cells.
pub fn energy_of(cells: &[Fp16]) -> Vec<f32> {
    cells.iter().map(|c| c.to_f32()).collect()
}

/// One generated final-gather direction: the direction and the weight on the irradiance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FgDirection {
    pub dir: DVec3,
    /// `W_IC = pi / (N_FG p)` with `p` the direction's density over cosine-weighted measure.
    pub w_ic: f32,
}

/// Direction `ray` of `n_fg` for the pixel at `ofs` of tile `tile` in the hemisphere `frame`
/// ([`hemisphere_frame`]): from `table` if given (combined importance sampling), else
/// cosine-distributed.
#[allow(clippy::too_many_arguments)]
pub fn direction(
    seed: u64,
    tile: u32,
    ofs: PixelOffset,
    ray: u16,
    frame: &(DVec3, DVec3, DVec3),
    n_fg: u32,
    table: Option<&CombinedTable>,
    params: &Params,
) -> FgDirection {
    let (t, b, nn) = *frame;
    let u1 = uniform(seed, tile, ofs, ray, Dim::U);
    let u2 = uniform(seed, tile, ofs, ray, Dim::V);
    let (ct, cp) = (params.c_j_theta as f32, params.c_j_phi as f32);
    let (u, v, w_ic) = match table {
        Some(tab) => {
            let cell = tab.pick(uniform(seed, tile, ofs, ray, Dim::Cell));
            let (row, col) = (
                (cell / params.c_j_phi) as f32,
                (cell % params.c_j_phi) as f32,
            );
            let pc = tab.p[cell];
            let w = std::f32::consts::PI / (n_fg as f32 * pc * params.c_j() as f32);
            ((row + u1) / ct, (col + u2) / cp, w)
        }
        None => (u1, u2, std::f32::consts::PI / n_fg as f32),
    };
    let sin_t = f64::from(u).sqrt();
    let cos_t = (1.0 - f64::from(u)).max(0.0).sqrt();
    let phi = std::f64::consts::TAU * f64::from(v);
    let d = t * (sin_t * phi.cos()) + b * (sin_t * phi.sin()) + nn * cos_t;
    FgDirection { dir: d, w_ic }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_a_distribution_with_a_floor() {
        let e = [0.0, 4.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0];
        let t = CombinedTable::new(&e, 0.1);
        let s: f32 = t.p.iter().sum();
        assert!((s - 1.0).abs() < 1e-6);
        assert!(t.p.iter().all(|&p| p > 0.0));
        assert!(t.p[1] > t.p[4] && t.p[4] > t.p[0]);
        assert_eq!(*t.cdf.last().unwrap(), 1.0);
        assert_eq!(t.pick(0.0), 0);
        assert_eq!(t.pick(0.999_999), 7);
        // No energy: uniform.
        let z = CombinedTable::new(&[0.0; 8], 0.1);
        assert!(z.p.iter().all(|&p| (p - 0.125).abs() < 1e-7));
        // Garbage cells count as empty.
        let g = CombinedTable::new(&[f32::NAN, f32::INFINITY, 1.0, -1.0], 0.0);
        assert!((g.p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn directions_lie_in_the_hemisphere_and_frame_is_orthonormal() {
        let params = Params::HARDWARE;
        let tab = CombinedTable::new(&[1.0; 32], 0.1);
        for (i, n) in [
            QDir { theta: 0, phi: 0 },
            QDir::encode(DVec3::new(0.3, -0.8, 0.2)).unwrap(),
            QDir::encode(DVec3::new(0.0, -1.0, 0.0)).unwrap(),
        ]
        .into_iter()
        .enumerate()
        {
            let (t, b, nn) = hemisphere_frame(n);
            assert!(t.dot(b).abs() < 1e-12 && t.dot(nn).abs() < 1e-12);
            assert!((t.cross(b) - nn).length() < 1e-12);
            for r in 0..64 {
                let o = PixelOffset { xo: i as u8, yo: 0 };
                for table in [None, Some(&tab)] {
                    let d = direction(3, 1, o, r, &(t, b, nn), 64, table, &params);
                    assert!((d.dir.length() - 1.0).abs() < 1e-9);
                    assert!(d.dir.dot(nn) >= 0.0);
                    assert!(d.w_ic > 0.0 && d.w_ic.is_finite());
                }
            }
        }
    }

    /// The combined estimator is unbiased: with an arbitrary table, the mean of
    /// `W_IC * L(dir)` over many rays equals the irradiance of a known radiance field.
    #[test]
    fn combined_estimator_is_unbiased() {
        let params = Params::HARDWARE;
        let seed = crate::sampling::seed_from_env("combined_estimator_is_unbiased", 11);
        let n = QDir::encode(DVec3::new(0.2, 0.9, -0.1)).unwrap();
        let frame = hemisphere_frame(n);
        let nn = frame.2;
        // L = cos(theta)^2 over the hemisphere: E = int L cos dw = 2 pi / 4 = pi / 2.
        let l = |d: DVec3| d.dot(nn).powi(2);
        let e: Vec<f32> = (0..32).map(|c| if c < 8 { 5.0 } else { 0.1 }).collect();
        let tab = CombinedTable::new(&e, 0.1);
        let n_fg = 1u32;
        let mut sum = [0f64; 2];
        let count = 200_000u32;
        for i in 0..count {
            let o = PixelOffset {
                xo: (i & 15) as u8,
                yo: ((i >> 4) & 15) as u8,
            };
            let tile = i >> 8;
            for (k, table) in [None, Some(&tab)].into_iter().enumerate() {
                let d = direction(seed, tile, o, 0, &frame, n_fg, table, &params);
                sum[k] += f64::from(d.w_ic) * l(d.dir);
            }
        }
        for s in sum {
            let m = s / f64::from(count);
            assert!((m - std::f64::consts::FRAC_PI_2).abs() < 0.01, "mean {m}");
        }
    }
}
