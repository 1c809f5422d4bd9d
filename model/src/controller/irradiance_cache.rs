//! The controller's irradiance cache (section 7.3.3 and the dissertation's chapter 5): an
//! unordered list of records per tile instead of an octree, pixels considered in the order
//! they arrive, and linked lists of pixels waiting on a record's not-yet-computed irradiance.
//!
//! A record `j` (a pixel that final-gathers) is usable at a pixel `x, n` when its error
//! `eps_j = |x - x_j| / R_j + sqrt(1 - n . n_j)` is below `eps_max` (Ward's criterion with
//! `R_j` the photon map's `R_avg` at `x_j`); its weight is `w_j = 1 - eps_j / eps_max`, so a
//! record fades out continuously at the edge of its zone (Tabellion and Lamorlette's variant;
//! Ward's `1 / eps` is infinite at the record itself). A pixel with usable records links to
//! each with `w_j / sum(w)`; a pixel without becomes a record and final-gathers. `R_j` is
//! `+inf` when no photon near `x_j` carries `R_avg`; the record then uses the gather's maximum
//! radius instead, so an unknown distance never makes a record usable across the whole tile.
//!
//! Arithmetic is binary32 in the order written, after the distance `|x - x_j|` (binary64
//! between the positions the controller holds: decoded codes in packet numerics).

use crate::num::QDir;
use glam::DVec3;

/// One record: a pixel of the tile that final-gathers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    /// Pixel index within the tile (`yo * 16 + xo`).
    pub pixel: u8,
    pub x: DVec3,
    pub n: [f32; 3],
    /// `R_avg` in scene units (finite, > 0).
    pub r_avg: f32,
}

/// A usable record and its normalised weight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Use {
    /// Index into [`IrradianceCache::records`].
    pub record: usize,
    pub weight: f32,
}

/// The per-tile record list.
#[derive(Clone, Debug, Default)]
pub struct IrradianceCache {
    pub records: Vec<Record>,
    /// Records considered over all lookups (the chapter's 5-FLOP search cost).
    pub records_considered: u64,
}

/// A normal code as a unit binary32 vector.
pub fn normal_f32(n: QDir) -> [f32; 3] {
    let d = n.decode();
    [d.x as f32, d.y as f32, d.z as f32]
}

/// `R_avg` of an IS/Ravg result (a fraction of the position frame's extent, `+inf` if
/// unknown) in scene units, with the documented fallback.
pub fn record_radius(r_avg_fraction: f32, extent: f64, max_radius: f64) -> f32 {
    let r = r_avg_fraction * extent as f32;
    if r.is_finite() && r > 0.0 {
        r
    } else {
        max_radius as f32
    }
}

impl IrradianceCache {
    /// The usable records at `x, n` with normalised weights (empty if none).
    pub fn lookup(&mut self, x: DVec3, n: [f32; 3], eps_max: f32) -> Vec<Use> {
        let mut uses = Vec::new();
        let mut total = 0f32;
        for (i, r) in self.records.iter().enumerate() {
            self.records_considered += 1;
            let dist = (x - r.x).length() as f32;
            let dot = n[0] * r.n[0] + n[1] * r.n[1] + n[2] * r.n[2];
            let eps = dist / r.r_avg + (1.0 - dot).max(0.0).sqrt();
            if eps < eps_max {
                let w = 1.0 - eps / eps_max;
                total += w;
                uses.push(Use {
                    record: i,
                    weight: w,
                });
            }
        }
        if total > 0.0 {
            for u in &mut uses {
                u.weight /= total;
            }
        } else {
            uses.clear();
        }
        uses
    }

    pub fn insert(&mut self, r: Record) -> usize {
        self.records.push(r);
        self.records.len() - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(pixel: u8, x: f64, n: [f32; 3]) -> Record {
        Record {
            pixel,
            x: DVec3::new(x, 0.0, 0.0),
            n,
            r_avg: 1.0,
        }
    }

    #[test]
    fn usable_records_are_near_with_similar_normals() {
        let mut ic = IrradianceCache::default();
        let up = [0.0, 1.0, 0.0];
        ic.insert(rec(0, 0.0, up));
        ic.insert(rec(1, 0.1, up));
        ic.insert(rec(2, 0.001, [1.0, 0.0, 0.0]));
        // Record 1 is 0.1 away (eps 0.1), record 0 at 0, record 2 tilted 90 degrees.
        let u = ic.lookup(DVec3::ZERO, up, 0.2);
        assert_eq!(u.len(), 2);
        assert_eq!((u[0].record, u[1].record), (0, 1));
        assert!((u[0].weight + u[1].weight - 1.0).abs() < 1e-6);
        assert!(u[0].weight > u[1].weight);
        assert!(ic.lookup(DVec3::new(0.5, 0.0, 0.0), up, 0.2).is_empty());
        assert_eq!(ic.records_considered, 6);
    }

    #[test]
    fn unknown_ravg_falls_back_to_the_radius() {
        assert_eq!(record_radius(f32::INFINITY, 2.0, 0.1), 0.1f32);
        assert_eq!(record_radius(0.0, 2.0, 0.1), 0.1f32);
        assert_eq!(record_radius(0.25, 2.0, 0.1), 0.5f32);
    }
}
