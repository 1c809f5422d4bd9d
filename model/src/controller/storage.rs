//! The controller's internal storage (section 7.3.3.2): the chapter's formula
//! `2P(27 + S_B) + 9 P L_IC + 10 P R_FG N_FG + 2P` evaluated with the instantiated parameters
//! and measured `L_IC` and `R_FG`, beside what this model's controller actually holds (its
//! frame buffer is an exact fixed-point accumulator and its stored ray is smaller; see
//! docs/controller.md, "Storage"), and beside both what the controller's RTL memories hold
//! ([`RtlStorage`], from the cycle models' sizes of `rtl/pm_ctrl_*.sv`).

use crate::params::S_B;
use serde::Serialize;

/// Bytes of one exact frame-buffer or irradiance accumulator: 3 channels x 64 bits.
pub const EXACT_ACC_BYTES: f64 = 24.0;
/// Bytes of one stored final-gather ray in this model: the direction (2 x 16 bits) and the
/// cell probability (16 bits).
pub const MODEL_RAY_BYTES: f64 = 6.0;

/// Storage figures of one configuration, bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ControllerStorage {
    pub p: u32,
    pub s_b: u32,
    pub l_ic: f64,
    pub r_fg: f64,
    pub n_fg: u32,
    /// `2P(27 + S_B)`: two tiles' central tables with their fp16 frame buffers.
    pub central_tables: f64,
    /// `9 P L_IC`: the linked lists.
    pub links: f64,
    /// `10 P R_FG N_FG`: final-gather rays stored for reordering.
    pub fg_rays: f64,
    /// `2P`: the irradiance cache's R_avg per pixel.
    pub ravg: f64,
    /// The chapter's total.
    pub chapter_total: f64,
    /// This model's total: `2P(21 + S_B + 24) + 9 P L_IC + 6 P R_FG N_FG + 2P + 24 P R_FG`
    /// (exact accumulators for the frame buffer and for each record's irradiance).
    pub model_total: f64,
}

impl ControllerStorage {
    pub fn new(p: u32, l_ic: f64, r_fg: f64, n_fg: u32) -> ControllerStorage {
        let pf = f64::from(p);
        let sb = S_B as f64;
        let central_tables = 2.0 * pf * (27.0 + sb);
        let links = 9.0 * pf * l_ic;
        let fg_rays = 10.0 * pf * r_fg * f64::from(n_fg);
        let ravg = 2.0 * pf;
        let model_total = 2.0 * pf * (21.0 + sb + EXACT_ACC_BYTES)
            + links
            + MODEL_RAY_BYTES * pf * r_fg * f64::from(n_fg)
            + ravg
            + EXACT_ACC_BYTES * pf * r_fg;
        ControllerStorage {
            p,
            s_b: S_B as u32,
            l_ic,
            r_fg,
            n_fg,
            central_tables,
            links,
            fg_rays,
            ravg,
            chapter_total: central_tables + links + fg_rays + ravg,
            model_total,
        }
    }
}

/// One memory of the controller's RTL: the declaring module, its role and its shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct RtlMemory {
    pub module: &'static str,
    pub name: &'static str,
    pub width_bits: usize,
    pub depth: usize,
}

impl RtlMemory {
    pub fn bits(&self) -> usize {
        self.width_bits * self.depth
    }
}

/// The memories of the controller's RTL blocks, from their cycle models (whose widths and
/// depths are the RTL's: the lockstep tests compare every word read). SRAM (`pm_sram_1r1w`,
/// `pm_sram_1rw`) unless the name says flip-flops.
pub fn rtl_memories() -> Vec<RtlMemory> {
    use crate::hw::{ctrl_accum, ctrl_irr_cache, ctrl_ray_store, ctrl_tile_store};
    let m = |module, name, width_bits, depth| RtlMemory {
        module,
        name,
        width_bits,
        depth,
    };
    vec![
        m(
            "pm_ctrl_tile_store",
            "central table (two tiles)",
            ctrl_tile_store::word_w(),
            ctrl_tile_store::DEPTH,
        ),
        m(
            "pm_ctrl_accum",
            "frame buffers (two tiles)",
            3 * ctrl_accum::ACC_W,
            ctrl_accum::DEPTH,
        ),
        m(
            "pm_ctrl_accum",
            "irradiance (two tiles)",
            3 * ctrl_accum::ACC_W,
            ctrl_accum::DEPTH,
        ),
        m(
            "pm_ctrl_irr_cache",
            "record list",
            ctrl_irr_cache::SLOT_BITS,
            ctrl_irr_cache::RECORDS,
        ),
        m(
            "pm_ctrl_irr_cache",
            "link buffer (a lookup's usable records)",
            ctrl_irr_cache::LINK_BITS,
            ctrl_irr_cache::RECORDS,
        ),
        m(
            "pm_ctrl_ray_store",
            "final-gather rays",
            ctrl_ray_store::RAY_BITS,
            ctrl_ray_store::MAX_RAYS,
        ),
        m(
            "pm_ctrl_ray_store",
            "next pointers",
            ctrl_ray_store::PTR_W,
            ctrl_ray_store::MAX_RAYS,
        ),
        m(
            "pm_ctrl_ray_store",
            "bin heads and tails (flip-flops)",
            2 * ctrl_ray_store::PTR_W,
            ctrl_ray_store::BINS,
        ),
        m(
            "pm_controller",
            "IS/Ravg answers (record radius and energy cells)",
            crate::hw::controller::is_w(),
            crate::params::TILE_PIXELS,
        ),
        m(
            "pm_controller",
            LINK_STORE,
            crate::hw::controller::LINK_W,
            crate::hw::controller::LINKS,
        ),
        m(
            "pm_controller",
            LIST_HEADS,
            crate::hw::controller::HEAD_W,
            crate::params::TILE_PIXELS,
        ),
    ]
}

/// The link store's name in [`rtl_memories`].
pub const LINK_STORE: &str = "links (dependent pixel, RGB binary16 weight, next)";
/// The records' list heads' name in [`rtl_memories`].
pub const LIST_HEADS: &str = "list heads (a link index per record)";

/// What the controller's RTL holds, bytes, by the chapter formula's terms, next to the
/// formula at the capacity the RTL is built for: each store for its own worst tile (`R_FG =
/// 1`, `N_FG` = the ray store's rays per pixel; `L_IC` = the link store's links per pixel, 64:
/// a tile with `k` records has at most `k (256 - k)` links).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RtlStorage {
    pub memories: Vec<RtlMemory>,
    /// The central table (`2P(27 + S_B)` without the frame buffer's 6 bytes per pixel).
    pub central_tables: f64,
    /// Frame buffers and irradiance, exact sums (the chapter: 6 bytes per pixel, in its
    /// central table).
    pub accumulators: f64,
    /// The record list (the chapter's `2P` for R_avg; here position, normal and radius) and
    /// the lookup's link buffer.
    pub records: f64,
    /// The ray store with its list pointers (`10 P R_FG N_FG`).
    pub fg_rays: f64,
    /// The tile's IS/Ravg answers, kept from the request pass to the ray pass (the chapter's
    /// `2P` radius and the `S_B`-byte energy table of `2P(27 + S_B)`, one tile's worth).
    pub is_answers: f64,
    /// The link store and the records' list heads (`9 P L_IC`).
    pub links: f64,
    pub total: f64,
    /// The chapter's formula with `L_IC` the link store's links per pixel, `R_FG = 1` and the
    /// ray store's `N_FG`.
    pub chapter_at_capacity: f64,
}

impl RtlStorage {
    pub fn new() -> RtlStorage {
        let mem = rtl_memories();
        let bytes = |module: &str| {
            mem.iter()
                .filter(|m| m.module == module && m.name != LINK_STORE && m.name != LIST_HEADS)
                .map(|m| m.bits() as f64 / 8.0)
                .sum::<f64>()
        };
        let links = mem
            .iter()
            .filter(|m| m.name == LINK_STORE || m.name == LIST_HEADS)
            .map(|m| m.bits() as f64 / 8.0)
            .sum::<f64>();
        let p = crate::params::TILE_PIXELS;
        let n_fg = crate::hw::ctrl_ray_store::MAX_RAYS / p;
        let l_ic = (crate::hw::controller::LINKS / p) as f64;
        let (central_tables, accumulators) = (bytes("pm_ctrl_tile_store"), bytes("pm_ctrl_accum"));
        let (records, fg_rays) = (bytes("pm_ctrl_irr_cache"), bytes("pm_ctrl_ray_store"));
        let is_answers = bytes("pm_controller");
        RtlStorage {
            central_tables,
            accumulators,
            records,
            fg_rays,
            is_answers,
            links,
            total: central_tables + accumulators + records + fg_rays + is_answers + links,
            chapter_at_capacity: ControllerStorage::new(p as u32, l_ic, 1.0, n_fg as u32)
                .chapter_total,
            memories: mem,
        }
    }
}

impl Default for RtlStorage {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The chapter's own figures: about 9 KB of links and 33 KB of rays at its parameters
    /// (P = 256, L_IC = 4, R_FG N_FG = 12.9 from "33 KB").
    #[test]
    fn chapter_figures() {
        let s = ControllerStorage::new(256, 4.0, 0.2, 64);
        assert_eq!(s.links, 9216.0);
        assert!((s.fg_rays - 32768.0).abs() < 1.0);
        assert_eq!(s.central_tables, 2.0 * 256.0 * 37.0);
        assert_eq!(
            s.chapter_total,
            s.central_tables + s.links + s.fg_rays + 512.0
        );
    }

    /// The RTL's memories, exactly, against the chapter's formula term by term.
    #[test]
    fn rtl_memories_against_the_formula() {
        let r = RtlStorage::new();
        let kb = |m: &str| {
            r.memories
                .iter()
                .filter(|x| x.module == m)
                .map(RtlMemory::bits)
                .sum::<usize>()
        };
        assert_eq!(kb("pm_ctrl_tile_store"), 512 * 289);
        assert_eq!(kb("pm_ctrl_accum"), 2 * 512 * 144);
        // The record list and one lookup's link buffer (pixel, Q16.16 weight).
        assert_eq!(kb("pm_ctrl_irr_cache"), 256 * 120 + 256 * 25);
        assert_eq!(kb("pm_ctrl_ray_store"), 16384 * (56 + 14) + 64 * 28);
        assert_eq!(
            kb("pm_controller"),
            256 * (16 + 32 * 16) + 16384 * 72 + 256 * 14
        );
        // The link store: 9 bytes a link as the chapter's 9 P L_IC, at 64 links a pixel
        // (128 x 128 links: a tile's worst), with 448 bytes of list heads.
        let f = ControllerStorage::new(256, 64.0, 1.0, 64);
        assert_eq!(r.links, f.links + 256.0 * 14.0 / 8.0);
        // Central table: the Table 7.2 packet less its tag and offset (the address), 36.1
        // bytes a pixel, against the chapter's 27 + S_B = 37 with a 6-byte frame buffer.
        assert!(r.central_tables < f.central_tables);
        assert!(r.central_tables + 2.0 * 256.0 * 6.0 > f.central_tables);
        // Rays: 70 bits against the chapter's 10 bytes, at the ray store's capacity.
        assert!(r.fg_rays < f.fg_rays && r.fg_rays > 0.85 * f.fg_rays);
        assert_eq!(r.chapter_at_capacity, f.chapter_total);
        assert_eq!(
            r.total,
            r.central_tables + r.accumulators + r.records + r.fg_rays + r.is_answers + r.links
        );
    }
}
