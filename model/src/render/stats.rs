//! The counters of a render (docs/stats.md): the work of the units and the controller
//! (section 7.3.3) and the transfers per packet table (Tables 7.2-7.6), summed over tiles.
//! Partners: `tile.rs` counts them, `driver.rs` turns them into `stats.json`.

use crate::gatherer::functional::GatherStats;
use crate::ray_caster::trace::RayCounts;
use serde::Serialize;

/// The controller's work on its tiles (section 7.3.3; docs/stats.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ControllerStats {
    /// Pixels whose eye ray reached a diffuse surface.
    pub hit_pixels: u64,
    /// Pixels that final-gathered (records of the irradiance cache, or every hit pixel without
    /// caching).
    pub fg_pixels: u64,
    /// Pixels that took their indirect light from the irradiance cache.
    pub ic_pixels: u64,
    /// Links in the linked lists (one per usable record of an interpolating pixel).
    pub links: u64,
    /// Records considered by irradiance-cache lookups.
    pub records_considered: u64,
    /// Shares taken from a neighbouring tile's finished record (`ic_scope = "neighbours"`).
    pub neighbour_uses: u64,
    /// Records whose R_avg was unknown (no nearby photon carried one).
    pub ravg_unknown: u64,
    /// The largest per-tile final-gather fraction and links per pixel seen.
    pub max_tile_r_fg: f64,
    pub max_tile_l_ic: f64,
    /// Final-gather rays whose stored send position differs from their generation position.
    pub fg_rays_reordered: u64,
}

impl ControllerStats {
    pub(super) fn add(&mut self, o: &ControllerStats) {
        self.hit_pixels += o.hit_pixels;
        self.fg_pixels += o.fg_pixels;
        self.ic_pixels += o.ic_pixels;
        self.links += o.links;
        self.records_considered += o.records_considered;
        self.neighbour_uses += o.neighbour_uses;
        self.ravg_unknown += o.ravg_unknown;
        self.max_tile_r_fg = self.max_tile_r_fg.max(o.max_tile_r_fg);
        self.max_tile_l_ic = self.max_tile_l_ic.max(o.max_tile_l_ic);
        self.fg_rays_reordered += o.fg_rays_reordered;
    }
}

/// Work counted by a render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RenderStats {
    pub tiles: u64,
    pub pixels: u64,
    pub eye_samples: u64,
    pub eye_hits: u64,
    pub rays: RayCounts,
    pub final_gather: GatherStats,
    pub caustic: GatherStats,
    pub is_ravg: GatherStats,
    pub controller: ControllerStats,
    /// Transfers across a unit boundary, by table: encoded packets in packet mode, the same
    /// messages unencoded in f64 mode (one per final-gather ray for 7.3, 7.5 and 7.6, also
    /// when the ray escapes and 7.3 carries `hit = 0`).
    pub packets_7_2: u64,
    pub packets_7_3: u64,
    pub packets_7_4: u64,
    pub packets_7_5: u64,
    pub packets_7_6: u64,
}

impl RenderStats {
    pub(super) fn add(&mut self, o: &RenderStats) {
        self.tiles += o.tiles;
        self.pixels += o.pixels;
        self.eye_samples += o.eye_samples;
        self.eye_hits += o.eye_hits;
        self.rays.add(&o.rays);
        self.final_gather.add(&o.final_gather);
        self.caustic.add(&o.caustic);
        self.is_ravg.add(&o.is_ravg);
        self.controller.add(&o.controller);
        self.packets_7_2 += o.packets_7_2;
        self.packets_7_3 += o.packets_7_3;
        self.packets_7_4 += o.packets_7_4;
        self.packets_7_5 += o.packets_7_5;
        self.packets_7_6 += o.packets_7_6;
    }
}
