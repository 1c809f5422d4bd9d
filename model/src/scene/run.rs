//! The run's parameters, the `[run]` table of a scene file (defaults and limits in
//! `docs/scenes.md`): photon counts, k and the gather radius, the tile size (at most the 16 x 16
//! of the 4-bit pixel offsets, Table 7.4), N_S and N_FG, the energy-table size C_J (Tables 7.4
//! and 7.6), seeds, and the controller's choices of section 7.3.3: irradiance caching,
//! combined importance sampling, direction-binned reordering. Partners: `raw.rs` (the serde
//! form), `builder.rs` (the rest of the validation), `crate::params` (C_J's limits).

use super::builder::{above, Builder};
use super::error::SceneError;
use super::raw::{self, RawScene};
use crate::params::Params;

/// Pixel reconstruction filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFilter {
    /// Average over the pixel's square (one pixel wide box).
    Box,
}

/// The run's parameters (`[run]`; defaults in `docs/scenes.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunParams {
    /// Photons emitted for the global photon map.
    pub global_photons: u64,
    /// Photons emitted for the caustic photon map (0: no caustic map).
    pub caustic_photons: u64,
    /// Photons per radiance estimate (k nearest).
    pub k: u32,
    /// Maximum gather radius, scene units.
    pub max_radius: f64,
    /// Tile width in pixels (1..=16).
    pub tile_width: u32,
    /// Tile height in pixels (1..=16).
    pub tile_height: u32,
    /// Shadow rays per light sample point (N_S).
    pub shadow_rays: u32,
    /// Final-gather rays per pixel sample (N_FG).
    pub final_gather_rays: u32,
    /// Energy-table size C_J = theta x phi cells.
    pub energy_table: Params,
    /// Seed of the photon tracing.
    pub photon_seed: u64,
    /// Seed of the rendering pass (pixel samples, final gather, shadow rays).
    pub render_seed: u64,
    /// Samples per pixel: whole passes of the controller over the tile, each with its own
    /// central table, irradiance cache and final gathers.
    pub pixel_samples: u32,
    /// Eye samples per pixel within one pass, traced by the ray caster at stratified
    /// positions of the pixel: their direct light is averaged into the pixel's Table 7.2
    /// packet, and one of them with a diffuse hit carries the pixel's hit (docs/render.md,
    /// "Anti-aliasing"). 1: the chapter's one eye ray per pixel.
    pub eye_samples: u32,
    /// Stratify the shadow rays of a pixel over each light (jittered grid of
    /// `eye_samples * shadow_rays` light points, randomly assigned to the rays) instead of
    /// drawing each point independently.
    pub shadow_strata: bool,
    /// Pixel filter.
    pub filter: PixelFilter,
    /// Irradiance caching in the controller (section 7.3.3, chapter 5).
    pub irradiance_cache: bool,
    /// Which records a tile's irradiance-cache lookups see.
    pub ic_scope: IcScope,
    /// Irradiance-cache error bound eps_max on `|x - x_j| / Ravg + sqrt(1 - n . n_j)`.
    pub eps_max: f64,
    /// Combined importance sampling of final-gather directions (chapter 6).
    pub importance_sampling: bool,
    /// Floor added to every energy-table cell, as a fraction of the table's mean cell.
    pub is_floor: f64,
    /// Order in which a tile's final-gather rays leave the controller.
    pub reorder: Reorder,
    /// Direction bins per axis of the reordering (bins = direction_bins^2).
    pub direction_bins: u32,
    /// Which photons of a full k-nearest list the radiance estimates sum (caustic and
    /// final-gather gathers; docs/render.md, "The k-nearest estimate's bias").
    pub density_estimate: DensityEstimate,
}

/// The photons a radiance estimate `sum(power) / (pi r^2)` sums when the search found its k
/// nearest, `r` being the distance of the k-th (docs/render.md, "The k-nearest estimate's
/// bias"). With fewer than k within the maximum radius, `r` is that radius and both sum every
/// photon found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum DensityEstimate {
    /// All k (Jensen's estimate; the chapter's gatherer and its RTL): biased high by a factor
    /// `k / (k - 1)` where the photon density is locally uniform (+2.0 % at k = 50).
    #[default]
    #[serde(rename = "k")]
    K,
    /// The k - 1 nearest: the k-th photon, which only sets `r`, is left out (unbiased for a
    /// locally uniform density). Model only: the co-simulations and recordings refuse it.
    #[serde(rename = "k_minus_1")]
    KMinus1,
}

/// The records an irradiance-cache lookup sees (docs/render.md, "Irradiance cache beyond one
/// tile").
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IcScope {
    /// The chapter's design: the tile's own list, empty when the tile starts.
    Tile,
    /// The tile's own records and the finished records (with their irradiance) of the
    /// tiles rendered before it that touch it: left, upper-left, upper, upper-right.
    Neighbours,
}

/// The order of a tile's final-gather rays (section 7.3.3, chapter 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Reorder {
    /// Pixel by pixel, as generated.
    None,
    /// Direction-binned: one pass per bin over the stored rays.
    Binned,
}

impl RunParams {
    fn from_raw(r: &raw::RawRun) -> Self {
        Self {
            global_photons: r.global_photons,
            caustic_photons: r.caustic_photons,
            k: r.k,
            max_radius: r.max_radius,
            tile_width: r.tile_size[0],
            tile_height: r.tile_size[1],
            shadow_rays: r.shadow_rays,
            final_gather_rays: r.final_gather_rays,
            energy_table: Params {
                c_j_theta: r.c_j_theta as usize,
                c_j_phi: r.c_j_phi as usize,
            },
            photon_seed: r.photon_seed,
            render_seed: r.render_seed,
            pixel_samples: r.pixel_samples,
            eye_samples: r.eye_samples,
            shadow_strata: r.shadow_strata,
            filter: match r.filter {
                raw::RawFilter::Box => PixelFilter::Box,
            },
            irradiance_cache: r.irradiance_cache,
            ic_scope: match r.ic_scope {
                raw::RawIcScope::Tile => IcScope::Tile,
                raw::RawIcScope::Neighbours => IcScope::Neighbours,
            },
            eps_max: r.eps_max,
            importance_sampling: r.importance_sampling,
            is_floor: r.is_floor,
            reorder: match r.reorder {
                raw::RawReorder::None => Reorder::None,
                raw::RawReorder::Binned => Reorder::Binned,
            },
            direction_bins: r.direction_bins,
            density_estimate: match r.density_estimate {
                raw::RawDensityEstimate::K => DensityEstimate::K,
                raw::RawDensityEstimate::KMinus1 => DensityEstimate::KMinus1,
            },
        }
    }
}

impl Default for RunParams {
    /// The documented defaults of `[run]`.
    fn default() -> Self {
        Self::from_raw(&raw::RawRun::default())
    }
}

impl Builder<'_> {
    /// Validates `[run]`: every key's limit, naming `run.KEY`.
    pub(super) fn run(&self, raw: &RawScene) -> Result<RunParams, SceneError> {
        let r = &raw.run;
        let at_least_one = [
            ("global_photons", r.global_photons),
            ("k", u64::from(r.k)),
            ("shadow_rays", u64::from(r.shadow_rays)),
            ("final_gather_rays", u64::from(r.final_gather_rays)),
            ("c_j_theta", u64::from(r.c_j_theta)),
            ("c_j_phi", u64::from(r.c_j_phi)),
            ("pixel_samples", u64::from(r.pixel_samples)),
            ("eye_samples", u64::from(r.eye_samples)),
            ("direction_bins", u64::from(r.direction_bins)),
        ];
        for (k, v) in at_least_one {
            if v == 0 {
                return Err(self.value(&format!("run.{k}"), format!("{k} = 0: must be at least 1")));
            }
        }
        if r.eye_samples > 4096 {
            return Err(self.value(
                "run.eye_samples",
                format!("eye_samples = {}: at most 4096", r.eye_samples),
            ));
        }
        let k_max = crate::gatherer::config::K_MAX;
        if r.k as usize > k_max {
            return Err(self.value(
                "run.k",
                format!(
                    "k = {}: the photon gatherer's kNN list holds at most {k_max} photons",
                    r.k
                ),
            ));
        }
        if r.density_estimate == raw::RawDensityEstimate::KMinus1 && r.k < 2 {
            return Err(self.value(
                "run.density_estimate",
                format!(
                    "density_estimate = \"k_minus_1\" sums the k - 1 nearest photons: k must be \
                     at least 2, not {}",
                    r.k
                ),
            ));
        }
        if !above(r.max_radius, 0.0) {
            return Err(self.value(
                "run.max_radius",
                format!("max_radius {} must be positive", r.max_radius),
            ));
        }
        if !above(r.eps_max, 0.0) {
            return Err(self.value(
                "run.eps_max",
                format!("eps_max {} must be positive", r.eps_max),
            ));
        }
        if !(r.is_floor.is_finite() && r.is_floor >= 0.0) {
            return Err(self.value(
                "run.is_floor",
                format!("is_floor {} must be finite and >= 0", r.is_floor),
            ));
        }
        if r.direction_bins > 64 {
            return Err(self.value(
                "run.direction_bins",
                format!(
                    "direction_bins {} must be 1..=64 (bins = direction_bins^2)",
                    r.direction_bins
                ),
            ));
        }
        let tile_max = [crate::params::TILE_W as u32, crate::params::TILE_H as u32];
        for (&side, max) in r.tile_size.iter().zip(tile_max) {
            if side == 0 || side > max {
                return Err(self.value(
                    "run.tile_size",
                    format!(
                        "tile_size {:?}: each side must be 1..={max} (pixel offsets are 4 bits)",
                        r.tile_size
                    ),
                ));
            }
        }
        let run = RunParams::from_raw(r);
        run.energy_table
            .validate()
            .map_err(|e| self.value("run.c_j_theta", e.to_string()))?;
        Ok(run)
    }
}
