//! Cycle model of `rtl/pm_controller.sv`, the controller top (seed section 7.3.3;
//! docs/controller.md, "Tile flow" and "RTL"), stage 3 of issue 12: irradiance caching and
//! importance sampling on or off. The children are [`Instance`]s of their blocks' models
//! ([`CtrlTileStore`], [`CtrlReqIssue`], [`CtrlFgDir`], [`CtrlRayStore`], [`CtrlAccum`], the
//! IS/Ravg answer store [`Sram1r1w`] and [`CtrlIsTable`]) wired as the RTL wires them, and,
//! clocked directly, the irradiance cache's unit [`IrrCache`] and the list heads and link
//! store ([`Sram1rw`]); the top's own registers are the tile sequencer (with caching the
//! lookup's handshake state, the records with a list, the link count and the walk's step), the counter hash
//! ([`crate::controller::rng::hash24`] stepped as the RTL steps it, one 64-bit multiply a
//! cycle, dims U, V and with importance sampling Cell), the sample's handshake state
//! ([`cdp::cell_uv`] before the direction unit) and the send latch; the Table 7.5 packet is assembled from the central table's word
//! at send time ([`cdp::fg_origin`], [`cdp::pixel_weight`], [`cdp::rgb_scale`]). Stimulus
//! `testbench/src/stim/controller.rs`, test `testbench/tests/controller.rs`.
//!
//! The model is split by concept: this file (ports, phases, mutations, the top's registers and
//! its children) and, in `hw/controller/`, `words.rs` (the Table 7.2 and 7.5 words: field
//! offsets, the send-time assembly, link weights), `hash.rs` (the stepped counter hash),
//! `settle.rs` (the combinational glue between the children) and `cycle.rs` (the outputs, the
//! clock edge with the lookup and link store, traces).

mod cycle;
mod hash;
mod settle;
mod words;

pub use hash::{counter, hash_product};
pub use words::{assemble_ray, link_weight_rgb, ray_w, sat16};

use super::ctrl_accum::{AccumPorts, CtrlAccum};
use super::ctrl_fg_dir::CtrlFgDir;
use super::ctrl_irr_cache::IrrCache;
use super::ctrl_is_table::CtrlIsTable;
use super::ctrl_ray_store::{CtrlRayStore, RayStorePorts};
use super::ctrl_req_issue::{req_w, CtrlReqIssue, ReqIssuePorts};
use super::ctrl_tile_store::{eye_w, CtrlTileStore, TileStorePorts};
use super::sram_1r1w::{Sram1r1w, Sram1r1wPorts};
use super::sram_1rw::Sram1rw;
use crate::gatherer::packets::GatherResult;
use crate::packet::Family;
use crate::params::Params;
use crate::sim::Instance;
use std::sync::Arc;

/// Width of the pg_res bus (Table 7.6).
pub fn res_w() -> usize {
    GatherResult::bus_width(&Params::HARDWARE)
}

crate::ports! {
    /// Ports of `pm_controller`.
    pub struct ControllerPorts {
        rst_ni: input(1),
        cfg_caustic_i: input(1),
        cfg_bins_i: input(4),
        cfg_n_fg_i: input(7),
        cfg_w_ic_i: input(16),
        // Verilator 5.006 puts res_i before cfg_seed_i and eye_i in its header (the harness
        // lays buffers out in header order within a storage class): declared here first.
        res_i: input(res_w()).handshake("res_valid_i", Some("res_ready_o")),
        cfg_seed_i: input(64),
        cfg_is_i: input(1),
        cfg_floor_i: input(12),
        cfg_kw_i: input(34),
        cfg_ic_i: input(1),
        cfg_eps_max_i: input(20),
        cfg_kinv_i: input(33),
        cfg_r_fb_i: input(16),
        cfg_tile0_i: input(32),
        eye_valid_i: input(1),
        eye_ready_o: output(1),
        eye_i: input(eye_w()).handshake("eye_valid_i", Some("eye_ready_o")),
        req_valid_o: output(1),
        req_ready_i: input(1),
        req_o: output(req_w()).handshake("req_valid_o", Some("req_ready_i")),
        ray_valid_o: output(1),
        ray_ready_i: input(1),
        ray_o: output(ray_w()).handshake("ray_valid_o", Some("ray_ready_i")),
        fg_end_valid_o: output(1),
        fg_end_ready_i: input(1),
        res_valid_i: input(1),
        res_ready_o: output(1),
        pix_valid_o: output(1),
        pix_ready_i: input(1),
        pix_tag_o: output(1).handshake("pix_valid_o", Some("pix_ready_i")),
        pix_pixel_o: output(8).handshake("pix_valid_o", Some("pix_ready_i")),
        pix_rgb_o: output(48).handshake("pix_valid_o", Some("pix_ready_i")),
        tiles_o: output(32),
    }
}

/// The sequencer's phases (the RTL's `phase_e`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Phase {
    /// The tile's slot fills.
    #[default]
    Wait = 0,
    /// Request pass: read pixel `pix`.
    Rd = 1,
    /// Request pass: init and requests of pixel `pix`.
    Px = 2,
    /// Ray pass: read pixel `pix`.
    GenRd = 3,
    /// Ray pass: the `N_FG` rays of pixel `pix` (none without a hit).
    Gen = 4,
    /// The last ray leaves the direction unit; then the ray store sends.
    Start = 5,
    /// Rays out, results in.
    Send = 6,
    /// Read-out, then release.
    Read = 7,
    /// Ray pass, caching on: pixel `pix`'s lookup, its links into the link store.
    Ic = 8,
    /// The records' lists walked into the accumulator (`OpLink`), caching on.
    Link = 9,
}

/// Width of the result counters.
const CNT_MASK: u32 = (1 << 15) - 1;

/// A deliberate model fault, for proving that the lockstep catches it where it first shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerMutation {
    /// Bit 0 of the assembled packet's `W_acc` red channel flipped.
    WaccBit,
    /// The V uniform hashed with the U dimension code.
    HashDim,
    /// The cell picked by the IS table taken as its neighbour (`cell ^ 1`) for the sample's
    /// coordinates.
    CellPick,
    /// The run's first link is not stored (its handshake with the lookup still completes).
    DropLink,
    /// Bit 10 (the exponent's lowest bit) of each channel of the run's first stored link's
    /// weight flipped (in every channel, so that a record whose irradiance is zero in one
    /// channel still shows it).
    LinkWeightBit,
}

/// Links the link store holds: a tile with `k` records has at most `k (256 - k) <= 128^2`
/// (each dependent pixel links to at most every record before it).
pub const LINKS: usize = 16384;
/// Bits of a link: the dependent pixel (8), the RGB binary16 weight (48), next (16: valid,
/// 0, the 14-bit index).
pub const LINK_W: usize = 72;
/// Bits of a list head (a link index).
pub const HEAD_W: usize = 14;

/// Width of a stored IS/Ravg answer: the record radius and the `C_J` binary16 cells.
pub fn is_w() -> usize {
    16 + 16 * Params::HARDWARE.c_j()
}

/// First bit of the IS/Ravg answer's radius on the result bus (after tag, type and offset).
const RES_IS_AT: usize = 11;

/// The top's own registers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Regs {
    pub phase: Phase,
    pub cur: bool,
    pub tile: u32,
    pub pix: u32,
    pub init: bool,
    pub px: bool,
    pub rays: u32,
    pub hstep: u32,
    pub hz: u64,
    pub hu: u32,
    pub hv: u32,
    pub hdone: bool,
    pub fgpix: u32,
    pub ncaus: u32,
    pub nrays: u32,
    pub nrecv: u32,
    pub sr_dir: u32,
    pub sr_wic: u16,
    pub fgwic: u16,
    pub hc: u32,
    pub loaded: bool,
    pub smp: bool,
    pub nhit: u32,
    pub nisr: u32,
    /// `end_q`: this tile's `fg_end` has been taken.
    pub end: bool,
    /// `icq_q`: the pixel's lookup query has been taken.
    pub icq: bool,
    /// `lk_q`: the head of the link on offer has been read.
    pub lk: bool,
    /// `rl_q`: the records with a list this tile (bit `p` of word `p / 64`).
    pub rl: [u64; 4],
    /// `nlinks_q`: links stored this tile.
    pub nlinks: u32,
    /// `lw_q`: the walk's step (0 the record's scan, 1 its head read, 2 its links).
    pub lw: u32,
}

impl Regs {
    fn rl_bit(&self, p: u32) -> bool {
        self.rl[(p as usize & 0xff) / 64] >> (p % 64) & 1 == 1
    }
}

/// The controller top.
#[derive(Clone, Debug)]
pub struct Controller {
    pub p: ControllerPorts,
    pub r: Regs,
    pub u_tile_store: Instance<CtrlTileStore>,
    pub u_req_issue: Instance<CtrlReqIssue>,
    pub u_fg_dir: Instance<CtrlFgDir>,
    pub u_ray_store: Instance<CtrlRayStore>,
    pub u_accum: Instance<CtrlAccum>,
    pub u_is_store: Instance<Sram1r1w>,
    pub u_is_table: Instance<CtrlIsTable>,
    pub u_irr_cache: IrrCache,
    pub u_heads: Sram1rw,
    pub u_links: Sram1rw,
    pub mutation: Option<ControllerMutation>,
    /// The link mutations act once a run.
    mutated: bool,
    // Shared copies of the port structs (their maps are not cloned every cycle).
    pp: Arc<ControllerPorts>,
    tp: Arc<TileStorePorts>,
    qp: Arc<ReqIssuePorts>,
    sp: Arc<RayStorePorts>,
    ap: Arc<AccumPorts>,
    ip: Arc<Sram1r1wPorts>,
}

impl Default for Controller {
    fn default() -> Self {
        Self::new()
    }
}

impl Controller {
    pub fn new() -> Self {
        // The fixed-size word buffers of settle and eval.
        debug_assert_eq!((eye_w().div_ceil(32), ray_w().div_ceil(32)), (10, 5));
        let (ts, rq, rs, ac) = (
            CtrlTileStore::new(),
            CtrlReqIssue::new(),
            CtrlRayStore::new(),
            CtrlAccum::new(),
        );
        Controller {
            p: ControllerPorts::new(),
            r: Regs::default(),
            pp: Arc::new(ControllerPorts::new()),
            tp: Arc::new(ts.p.clone()),
            qp: Arc::new(rq.p.clone()),
            sp: Arc::new(rs.p.clone()),
            ap: Arc::new(ac.p.clone()),
            ip: Arc::new(Sram1r1wPorts::new(is_w(), 256)),
            u_tile_store: Instance::new(ts),
            u_req_issue: Instance::new(rq),
            u_fg_dir: Instance::new(CtrlFgDir::new()),
            u_ray_store: Instance::new(rs),
            u_accum: Instance::new(ac),
            u_is_store: Instance::new(Sram1r1w::new(is_w(), 256)),
            u_is_table: Instance::new(CtrlIsTable::new(&Params::HARDWARE)),
            u_irr_cache: IrrCache::new(),
            u_heads: Sram1rw::new(HEAD_W, 256),
            u_links: Sram1rw::new(LINK_W, LINKS),
            mutation: None,
            mutated: false,
        }
    }

    fn reset(&mut self) {
        self.r = Regs::default();
        self.u_irr_cache.reset();
    }
}
