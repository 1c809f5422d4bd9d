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

use super::ctrl_accum::{op, AccumPorts, CtrlAccum};
use super::ctrl_fg_dir::CtrlFgDir;
use super::ctrl_irr_cache::{IrrCache, IrrCacheIn};
use super::ctrl_is_table::CtrlIsTable;
use super::ctrl_ray_store::{CtrlRayStore, RayStorePorts};
use super::ctrl_req_issue::{req_w, CtrlReqIssue, ReqIssuePorts};
use super::ctrl_tile_store::{eye_w, pack_pixels, CtrlTileStore, TileStorePorts};
use super::sram_1r1w::{Sram1r1w, Sram1r1wPorts};
use super::sram_1rw::Sram1rw;
use crate::controller::datapath as cdp;
use crate::controller::packets::FgRay;
use crate::gatherer::packets::GatherResult;
use crate::num::{Fp16, QDir, QPos};
use crate::packet::{layout, Family, Rgb16};
use crate::params::Params;
use crate::sim::{get_bits, set_bits, CycleModel, Instance, PortMap, TraceSignal};
use std::sync::Arc;

/// Width of a Table 7.5 packet (`CTRL_FG_RAY_W`).
pub fn ray_w() -> usize {
    static W: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *W.get_or_init(|| layout::<FgRay>(&Params::HARDWARE).bits)
}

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

const MIX_C1: u64 = 0xbf58_476d_1ce4_e5b9;
const MIX_C2: u64 = 0x94d0_49bb_1331_11eb;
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

/// Combinational signals of the top for one cycle's inputs.
#[derive(Clone, Copy, Debug, Default)]
struct Glue {
    hit: bool,
    own_valid: bool,
    advance: bool,
    gadvance: bool,
    hash_en: bool,
    res_fire: bool,
    send_done: bool,
    read_done: bool,
    end_valid: bool,
    end_fire: bool,
    res_is: bool,
    is_in: bool,
    it_load_fire: bool,
    it_smp_fire: bool,
    it_w_ic: u16,
    ts_rd_valid: bool,
    ts_rd_ready: bool,
    ts_out_valid: bool,
    ac_fire_own: bool,
    rq_px_fire: bool,
    fg_in_fire: bool,
    fg_in_ready: bool,
    rs_in_fire: bool,
    rs_out_dir: u32,
    rs_out_w_ic: u16,
    rs_sending: bool,
    full: u64,
    prod: u64,
    fin: u64,
    ic: bool,
    ic_q_valid: bool,
    ic_link: bool,
    ic_end: bool,
    icadv: bool,
    ic_r: u16,
    ac_ready: bool,
    /// The central table's word on its output (the pixel of the lookup).
    ts_out: [u32; 10],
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

/// Fields of the central table's Table 7.2 word (`rc_eye_result_t`).
mod eye {
    pub const TAG: usize = 0;
    pub const OFS: usize = 1;
    pub const HIT: usize = 9;
    pub const X: usize = 17;
    pub const N: usize = 65;
    pub const W_ACC: usize = 129;
    pub const L_DIRECT: usize = 177;
    pub const F_D: usize = 257;
}

/// Fields of the Table 7.5 word (`ctrl_fg_ray_t`).
mod ray {
    pub const TAG: usize = 0;
    pub const OFS: usize = 1;
    pub const X: usize = 9;
    pub const OMEGA_I: usize = 57;
    pub const W_ACC: usize = 89;
    pub const W_IC: usize = 137;
}

fn rgb_at(w: &[u32], at: usize) -> Rgb16 {
    let v = get_bits(w, at, 48);
    Rgb16 {
        r: Fp16::from_bits(v as u16),
        g: Fp16::from_bits((v >> 16) as u16),
        b: Fp16::from_bits((v >> 32) as u16),
    }
}

fn rgb_bits(c: Rgb16) -> u64 {
    u64::from(c.r.to_bits()) | u64::from(c.g.to_bits()) << 16 | u64::from(c.b.to_bits()) << 32
}

/// The binary16 as the golden model's saturating encoder gives it back (`link::fp16_sat`):
/// +inf and every NaN become 65504.
pub fn sat16(x: Fp16) -> Fp16 {
    let b = x.to_bits();
    if b >> 10 & 0x1f == 0x1f && !(b & 0x8000 != 0 && b & 0x3ff == 0) {
        Fp16::MAX
    } else {
        x
    }
}

/// The Table 7.5 word of a ray of the pixel whose Table 7.2 word is `px`, with direction code
/// `dir` (`{phi, theta}`) and `W_IC` `w_ic`: the RTL's send-time assembly.
pub fn assemble_ray(px: &[u32], dir: u32, w_ic: u16, out: &mut [u32]) {
    let x = QPos {
        x: get_bits(px, eye::X, 16) as u16,
        y: get_bits(px, eye::X + 16, 16) as u16,
        z: get_bits(px, eye::X + 32, 16) as u16,
    };
    let n = QDir {
        theta: get_bits(px, eye::N, 16) as u16,
        phi: get_bits(px, eye::N + 16, 16) as u16,
    };
    let w = rgb_at(px, eye::W_ACC);
    let w = Rgb16 {
        r: sat16(w.r),
        g: sat16(w.g),
        b: sat16(w.b),
    };
    let wacc = cdp::rgb_scale(
        cdp::pixel_weight(w, rgb_at(px, eye::F_D)),
        Fp16::from_bits(w_ic),
    );
    let o = cdp::fg_origin(x, n);
    out.iter_mut().for_each(|v| *v = 0);
    set_bits(out, ray::TAG, 1, get_bits(px, eye::TAG, 1));
    set_bits(out, ray::OFS, 8, get_bits(px, eye::OFS, 8));
    set_bits(out, ray::X, 16, o.x.into());
    set_bits(out, ray::X + 16, 16, o.y.into());
    set_bits(out, ray::X + 32, 16, o.z.into());
    set_bits(out, ray::OMEGA_I, 32, dir.into());
    set_bits(out, ray::W_ACC, 48, rgb_bits(wacc));
    set_bits(out, ray::W_IC, 16, w_ic.into());
}

/// `rgb_scale(pixel_weight(sat(W_acc), f_d), w)` of the pixel whose Table 7.2 word is `px`:
/// a link's RGB weight for normalised weight `w` (the ray's `W_acc` for `w = W_IC`).
pub fn link_weight_rgb(px: &[u32], w: u16) -> Rgb16 {
    let a = rgb_at(px, eye::W_ACC);
    let a = Rgb16 {
        r: sat16(a.r),
        g: sat16(a.g),
        b: sat16(a.b),
    };
    cdp::rgb_scale(
        cdp::pixel_weight(a, rgb_at(px, eye::F_D)),
        Fp16::from_bits(w),
    )
}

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

    /// Drive the children's inputs from the top's inputs, registers and the other children's
    /// outputs, evaluating each once its inputs are known (register-only outputs first).
    fn settle(&mut self, inp: &[u32]) -> Glue {
        let (p, tp, qp, sp, ap, ip) = (
            self.pp.clone(),
            self.tp.clone(),
            self.qp.clone(),
            self.sp.clone(),
            self.ap.clone(),
            self.ip.clone(),
        );
        let r = self.r;
        let rst = p.rst_ni.get(inp);
        let n_fg = p.cfg_n_fg_i.get(inp) as u32;
        let is = p.cfg_is_i.bit(inp);
        let mut g = Glue::default();

        // The IS answer store and the IS table: their outputs used below are register-only.
        let ih = self.u_is_table.model.h;
        {
            let t = &mut self.u_is_table;
            ih.rst_n.set(&mut t.inp, rst);
            ih.floor.wire(&mut t.inp, p.cfg_floor_i, inp);
            ih.kw.wire(&mut t.inp, p.cfg_kw_i, inp);
            ih.u.set(&mut t.inp, r.hc.into());
            ih.load_valid.set(&mut t.inp, 0);
            t.eval();
        }
        ip.rst_ni.set(&mut self.u_is_store.inp, rst);
        self.u_is_store.eval();
        {
            let rd = ip.rdata_o.words(&self.u_is_store.out).to_vec();
            let mut cells = vec![0u32; 16 * Params::HARDWARE.c_j() / 32];
            for (k, c) in cells.iter_mut().enumerate() {
                *c = get_bits(&rd, 16 + 32 * k, 32) as u32;
            }
            let t = &mut self.u_is_table;
            ih.cells.words_mut(&mut t.inp).copy_from_slice(&cells);
        }
        let it_res_valid = ih.res_valid.bit(&self.u_is_table.out);
        let it_cell = ih.cell.get(&self.u_is_table.out) as u32;
        g.it_w_ic = ih.w_ic.get(&self.u_is_table.out) as u16;
        let (fu, fv) = if is {
            let c = match self.mutation {
                Some(ControllerMutation::CellPick) => it_cell ^ 1,
                _ => it_cell,
            };
            let (ct, cp) = (
                Params::HARDWARE.c_j_theta as u64,
                Params::HARDWARE.c_j_phi as u64,
            );
            let (row, col) = (u64::from(c) / cp, u64::from(c) % cp);
            (
                ((row << 24 | u64::from(r.hu)) / ct) as u32 & 0xff_ffff,
                ((col << 24 | u64::from(r.hv)) / cp) as u32 & 0xff_ffff,
            )
        } else {
            (r.hu, r.hv)
        };
        let fg_in_valid = r.hdone && (!is || it_res_valid);

        // The register-only outputs: evaluate every child with its reset and static inputs.
        {
            let t = &mut self.u_tile_store;
            tp.rst_ni.set(&mut t.inp, rst);
            tp.cfg_pixels_i.set(&mut t.inp, pack_pixels([256, 256]));
            tp.eye_valid_i.wire(&mut t.inp, p.eye_valid_i, inp);
            tp.eye_i.wire(&mut t.inp, p.eye_i, inp);
            tp.rd_tag_i.set(&mut t.inp, r.cur as u64);
        }
        {
            let q = &mut self.u_req_issue;
            qp.rst_ni.set(&mut q.inp, rst);
            qp.cfg_caustic_i.wire(&mut q.inp, p.cfg_caustic_i, inp);
            qp.cfg_is_i
                .set(&mut q.inp, (is || p.cfg_ic_i.bit(inp)) as u64);
            qp.req_ready_i.wire(&mut q.inp, p.req_ready_i, inp);
        }
        {
            let f = &mut self.u_fg_dir;
            let fh = f.model.h;
            fh.rst_n.set(&mut f.inp, rst);
            fh.u.set(&mut f.inp, fu.into());
            fh.v.set(&mut f.inp, fv.into());
            fh.in_valid.set(&mut f.inp, fg_in_valid as u64);
        }
        {
            let s = &mut self.u_ray_store;
            sp.rst_ni.set(&mut s.inp, rst);
            sp.cfg_bins_i.wire(&mut s.inp, p.cfg_bins_i, inp);
            sp.in_pixel_i.set(&mut s.inp, r.fgpix.into());
            sp.in_w_ic_i.set(&mut s.inp, r.fgwic.into());
        }
        {
            let a = &mut self.u_accum;
            ap.rst_ni.set(&mut a.inp, rst);
            ap.cmd_rec_i.set(&mut a.inp, u64::from(r.pix & 0xff));
            ap.out_ready_i.wire(&mut a.inp, p.pix_ready_i, inp);
        }
        self.u_tile_store.eval();
        self.u_fg_dir.eval();
        self.u_ray_store.eval();
        self.u_accum.eval();

        let fh = self.u_fg_dir.model.h;
        let mut ts_out = [0u32; 10];
        ts_out.copy_from_slice(tp.out_o.words(&self.u_tile_store.out));
        g.ts_out_valid = tp.out_valid_o.bit(&self.u_tile_store.out);
        g.full = tp.full_o.get(&self.u_tile_store.out);
        g.hit = get_bits(&ts_out, eye::HIT, 1) == 1;
        let ac_ready = ap.cmd_ready_o.bit(&self.u_accum.out);
        let rs_out_valid = sp.out_valid_o.bit(&self.u_ray_store.out);
        let rs_out_pixel = sp.out_pixel_o.get(&self.u_ray_store.out);
        g.rs_out_dir = sp.out_dir_o.get(&self.u_ray_store.out) as u32;
        g.rs_out_w_ic = sp.out_w_ic_o.get(&self.u_ray_store.out) as u16;
        g.rs_sending = sp.sending_o.bit(&self.u_ray_store.out);
        let rs_in_ready = sp.in_ready_o.bit(&self.u_ray_store.out);
        g.fg_in_ready = fh.in_ready.bit(&self.u_fg_dir.out);
        let fg_out_valid = fh.out_valid.bit(&self.u_fg_dir.out);

        let (phase, px_ph) = (r.phase, r.phase == Phase::Px);
        g.own_valid = (px_ph && !r.init)
            || (phase == Phase::Read && r.pix != 256)
            || (phase == Phase::Link && r.lw == 2);
        g.advance = px_ph && r.init && r.px;
        let gen = phase == Phase::Gen;
        g.gadvance = gen && (!g.hit || r.rays == n_fg);
        g.hash_en = gen && g.hit && r.rays != n_fg && !r.hdone;
        let res_valid = p.res_valid_i.bit(inp);
        let res_ready = ac_ready && !g.own_valid;
        g.res_fire = res_valid && res_ready;
        g.res_is = get_bits(p.res_i.words(inp), 1, 2) == 2;
        g.is_in = r.nisr == r.nhit;
        let rays_out = phase == Phase::Send && !g.rs_sending && !g.ts_out_valid;
        g.end_valid = rays_out && !r.end;
        g.end_fire = g.end_valid && p.fg_end_ready_i.bit(inp);
        g.send_done =
            rays_out && r.nrecv == (r.ncaus + r.nrays) & CNT_MASK && (r.end || g.end_fire);
        g.read_done = phase == Phase::Read && r.pix == 256 && ac_ready;

        // The central table's read port and release.
        let ray_ready = p.ray_ready_i.bit(inp);
        g.ts_rd_valid = phase == Phase::Rd
            || (phase == Phase::GenRd && g.is_in)
            || (phase == Phase::Send && rs_out_valid);
        // Irradiance caching: the lookup's handshakes.
        g.ic = p.cfg_ic_i.bit(inp);
        {
            let u = &self.u_irr_cache;
            let icp = phase == Phase::Ic;
            g.ic_q_valid = icp && g.hit && !r.icq;
            g.ic_link = icp && u.out_valid() && !u.out_last;
            g.ic_end = icp && u.out_valid() && u.out_last;
            g.icadv = icp && (!g.hit || (g.ic_end && !u.out_fg));
            let rad = get_bits(ip.rdata_o.words(&self.u_is_store.out), 0, 16) as u16;
            let e = rad >> 10 & 0x1f;
            g.ic_r = if rad & 0x8000 == 0 && e != 0 && e != 31 {
                rad
            } else {
                p.cfg_r_fb_i.get(inp) as u16
            };
        }
        g.ac_ready = ac_ready;
        g.ts_out = ts_out;
        let rd_pixel = if phase == Phase::Send {
            rs_out_pixel
        } else {
            u64::from(r.pix & 0xff)
        };
        let ts_out_ready =
            (phase == Phase::Send && ray_ready) || g.advance || g.gadvance || g.icadv;
        let release = if g.read_done { 1u64 << r.cur as u32 } else { 0 };
        {
            let t = &mut self.u_tile_store;
            tp.rd_valid_i.set(&mut t.inp, g.ts_rd_valid as u64);
            tp.rd_pixel_i.set(&mut t.inp, rd_pixel);
            tp.out_ready_i.set(&mut t.inp, ts_out_ready as u64);
            tp.release_i.set(&mut t.inp, release);
            t.eval();
        }
        g.ts_rd_ready = tp.rd_ready_o.bit(&self.u_tile_store.out);

        // The IS answer store: written by each IS/Ravg result, read with the pixel.
        {
            let m = &mut self.u_is_store;
            let res = p.res_i.words(inp);
            let we = g.res_fire && g.res_is;
            ip.we_i.set(&mut m.inp, we as u64);
            ip.waddr_i.set(&mut m.inp, get_bits(res, 3, 8));
            let wd = ip.wdata_i.words_mut(&mut m.inp);
            for (k, w) in wd.iter_mut().enumerate() {
                let n = (is_w() - 32 * k).min(32);
                *w = get_bits(res, RES_IS_AT + 32 * k, n) as u32;
            }
            let re = phase == Phase::GenRd && g.is_in && g.ts_rd_ready;
            ip.re_i.set(&mut m.inp, re as u64);
            ip.raddr_i.set(&mut m.inp, u64::from(r.pix & 0xff));
        }

        // The IS table: load the pixel's answer, one sample per ray.
        {
            let t = &mut self.u_is_table;
            let load = gen && is && g.hit && !r.loaded;
            let smp = gen && is && r.loaded && r.hdone && !r.smp;
            ih.load_valid.set(&mut t.inp, load as u64);
            ih.smp_valid.set(&mut t.inp, smp as u64);
            ih.res_ready
                .set(&mut t.inp, (g.fg_in_ready && r.hdone) as u64);
            t.eval();
            g.it_load_fire = load && ih.load_ready.bit(&t.out);
            g.it_smp_fire = smp && ih.smp_ready.bit(&t.out);
        }

        // The ray store.
        let rs_start = phase == Phase::Start && g.fg_in_ready;
        {
            let s = &mut self.u_ray_store;
            sp.in_valid_i.set(&mut s.inp, fg_out_valid as u64);
            sp.in_dir_i.set(
                &mut s.inp,
                fh.phi.get(&self.u_fg_dir.out) << 16 | fh.theta.get(&self.u_fg_dir.out),
            );
            sp.start_i.set(&mut s.inp, rs_start as u64);
            sp.out_ready_i
                .set(&mut s.inp, (phase == Phase::Send && g.ts_rd_ready) as u64);
            s.eval();
        }
        g.rs_in_fire = fg_out_valid && rs_in_ready;

        // The direction unit.
        {
            let f = &mut self.u_fg_dir;
            fh.n_theta.set(&mut f.inp, get_bits(&ts_out, eye::N, 16));
            fh.n_phi.set(&mut f.inp, get_bits(&ts_out, eye::N + 16, 16));
            fh.out_ready.set(&mut f.inp, rs_in_ready as u64);
            f.eval();
        }
        g.fg_in_fire = fg_in_valid && g.fg_in_ready;

        // The accumulator's command port: own commands first, then results.
        {
            let a = &mut self.u_accum;
            let res = p.res_i.words(inp);
            let mut cop = op::INIT;
            let mut tag = r.cur as u64;
            let mut pixel = u64::from(r.pix & 0xff);
            let mut ca = get_bits(&ts_out, eye::L_DIRECT, 48);
            let mut cb = 0;
            let lrd = self.u_links.rdata();
            if phase == Phase::Read {
                cop = op::READ;
                ca = 0;
            } else if phase == Phase::Link {
                cop = op::LINK;
                pixel = get_bits(lrd, 0, 8);
                ca = get_bits(lrd, 8, 48);
            } else if !g.own_valid {
                let fg = get_bits(res, 1, 2) == 0;
                cop = if fg { op::FG } else { op::CAUSTIC };
                tag = get_bits(res, 0, 1);
                pixel = get_bits(res, 3, 8);
                ca = get_bits(res, 11, 48);
                cb = if fg { get_bits(res, 59, 48) } else { 0 };
            }
            ap.cmd_valid_i
                .set(&mut a.inp, (g.own_valid || (res_valid && !g.res_is)) as u64);
            ap.cmd_op_i.set(&mut a.inp, cop);
            ap.cmd_tag_i.set(&mut a.inp, tag);
            ap.cmd_pixel_i.set(&mut a.inp, pixel);
            ap.cmd_a_i.set(&mut a.inp, ca);
            ap.cmd_b_i.set(&mut a.inp, cb);
            a.eval();
        }
        g.ac_fire_own = g.own_valid && ac_ready;

        // The request issue.
        {
            let q = &mut self.u_req_issue;
            qp.px_valid_i
                .set(&mut q.inp, (px_ph && r.init && !r.px) as u64);
            qp.px_i.words_mut(&mut q.inp).copy_from_slice(&ts_out);
            q.eval();
            g.rq_px_fire = px_ph && r.init && !r.px && qp.px_ready_o.bit(&q.out);
        }

        // The hash's multiplier.
        let seed = p.cfg_seed_i.get(inp);
        let tile = (p.cfg_tile0_i.get(inp) as u32).wrapping_add(r.tile);
        let dim_v = match self.mutation {
            Some(ControllerMutation::HashDim) => 1,
            _ => 2,
        };
        g.fin = r.hz ^ (r.hz >> 31);
        g.prod = hash_product(
            r.hstep,
            r.hz,
            counter(tile, r.pix, r.rays, 1),
            counter(tile, r.pix, r.rays, dim_v),
            counter(tile, r.pix, r.rays, 0),
            seed,
        );
        g
    }

    fn reset(&mut self) {
        self.r = Regs::default();
        self.u_irr_cache.reset();
    }

    /// The clock edge of the lookup, the list heads and the link store (the RTL's u_irr_cache,
    /// u_heads, u_links), from this cycle's registers and glue.
    fn tick_ic(&mut self, inp: &[u32], g: &Glue, drop: bool, flip: bool) {
        let p = self.pp.clone();
        let r = self.r;
        let link_wr = g.ic_link && r.lk;
        let hd_rdata = get_bits(self.u_heads.rdata(), 0, HEAD_W) as u32;
        let lrd = self.u_links.rdata().to_vec();
        let rec = u32::from(self.u_irr_cache.out_rec);
        // The heads: read then written by a link, read by the walk.
        let (hd_req, hd_we, hd_addr) = if g.ic_link {
            (true, r.lk && !drop, rec)
        } else if r.phase == Phase::Link {
            (
                r.lw == 0 && r.pix != 256 && r.rl_bit(r.pix),
                false,
                r.pix & 0xff,
            )
        } else {
            (false, false, rec)
        };
        self.u_heads
            .clock(hd_req, hd_we, hd_addr as usize, &[r.nlinks & 0x3fff]);
        // The link store: written by a link, read by the walk.
        let next = if r.rl_bit(rec) {
            1u64 << 15 | u64::from(hd_rdata)
        } else {
            0
        };
        let w = link_weight_rgb(&g.ts_out, self.u_irr_cache.out_w);
        let mut wb = rgb_bits(w);
        if flip {
            wb ^= 1 << 10 | 1 << 26 | 1 << 42;
        }
        let mut wd = [0u32; 3];
        set_bits(&mut wd, 0, 8, u64::from(r.pix & 0xff));
        set_bits(&mut wd, 8, 48, wb);
        set_bits(&mut wd, 56, 16, next);
        let link = r.phase == Phase::Link;
        if link_wr {
            self.u_links
                .clock(!drop, true, (r.nlinks & 0x3fff) as usize, &wd);
        } else if link && r.lw == 1 {
            self.u_links.clock(true, false, hd_rdata as usize, &wd);
        } else if link && r.lw == 2 && g.ac_ready && get_bits(&lrd, 71, 1) == 1 {
            self.u_links
                .clock(true, false, get_bits(&lrd, 56, 14) as usize, &wd);
        }
        // The lookup.
        let x = get_bits(&g.ts_out, eye::X, 48);
        let n = get_bits(&g.ts_out, eye::N, 32);
        let i = IrrCacheIn {
            enable: g.ic,
            eps_max: p.cfg_eps_max_i.get(inp) as u32,
            kinv: p.cfg_kinv_i.get(inp),
            clear: r.phase == Phase::Wait,
            q_valid: g.ic_q_valid,
            q_pixel: (r.pix & 0xff) as u8,
            q_x: QPos {
                x: x as u16,
                y: (x >> 16) as u16,
                z: (x >> 32) as u16,
            },
            q_n: QDir {
                theta: n as u16,
                phi: (n >> 16) as u16,
            },
            q_r: g.ic_r,
            out_ready: g.ic_end || (g.ic_link && r.lk),
        };
        if p.rst_ni.get(inp) == 1 {
            self.u_irr_cache.tick(&i);
        }
    }
}

impl CycleModel for Controller {
    fn top(&self) -> &str {
        "pm_controller"
    }

    fn ports(&self) -> &PortMap {
        &self.p.map
    }

    fn eval(&mut self, inp: &[u32], out: &mut [u32]) {
        let p = self.pp.clone();
        if p.rst_ni.get(inp) == 0 {
            self.reset();
        }
        let g = self.settle(inp);
        let r = self.r;
        let t = &self.u_tile_store;
        let tp = &t.model.p;
        p.eye_ready_o.wire(out, tp.eye_ready_o, &t.out);
        let q = &self.u_req_issue;
        let qp = &q.model.p;
        p.req_valid_o.wire(out, qp.req_valid_o, &q.out);
        p.req_o.wire(out, qp.req_o, &q.out);
        p.ray_valid_o
            .set(out, (r.phase == Phase::Send && g.ts_out_valid) as u64);
        let mut ray = [0u32; 5];
        assemble_ray(tp.out_o.words(&t.out), r.sr_dir, r.sr_wic, &mut ray);
        if r.phase == Phase::Ic {
            // The second multipliers compute the link's weight in a lookup.
            let w = link_weight_rgb(tp.out_o.words(&t.out), self.u_irr_cache.out_w);
            set_bits(&mut ray, ray::W_ACC, 48, rgb_bits(w));
        }
        if self.mutation == Some(ControllerMutation::WaccBit) {
            ray[ray::W_ACC / 32] ^= 1 << (ray::W_ACC % 32);
        }
        p.ray_o.words_mut(out).copy_from_slice(&ray);
        let a = &self.u_accum;
        let ap = &a.model.p;
        p.res_ready_o
            .set(out, (ap.cmd_ready_o.bit(&a.out) && !g.own_valid) as u64);
        p.pix_valid_o.wire(out, ap.out_valid_o, &a.out);
        p.pix_tag_o.wire(out, ap.out_tag_o, &a.out);
        p.pix_pixel_o.wire(out, ap.out_pixel_o, &a.out);
        p.pix_rgb_o.wire(out, ap.out_rgb_o, &a.out);
        p.tiles_o.set(out, r.tile.into());
        p.fg_end_valid_o.set(out, g.end_valid as u64);
    }

    fn tick(&mut self, inp: &[u32]) {
        let p = self.pp.clone();
        if p.rst_ni.get(inp) == 0 {
            self.reset();
        }
        let g = self.settle(inp);
        let r = self.r;
        let caustic = p.cfg_caustic_i.bit(inp);
        let is = p.cfg_is_i.bit(inp);
        let need_is = is || g.ic;
        // The link mutations, on the run's first link write.
        let first_write = r.phase == Phase::Ic && g.ic_link && r.lk && !self.mutated;
        let drop = first_write && self.mutation == Some(ControllerMutation::DropLink);
        let flip = first_write && self.mutation == Some(ControllerMutation::LinkWeightBit);
        if drop || flip {
            self.mutated = true;
        }
        let mut d = r;
        d.end = r.end || g.end_fire;
        if g.hash_en {
            if r.hstep == 8 && !is {
                d.hv = (g.fin >> 40) as u32;
                d.hdone = true;
                d.hstep = 0;
            } else if r.hstep == 12 {
                d.hc = (g.fin >> 40) as u32;
                d.hdone = true;
                d.hstep = 0;
            } else {
                d.hz = g.prod;
                d.hstep = r.hstep + 1;
                if r.hstep == 4 {
                    d.hu = (g.fin >> 40) as u32;
                }
                if r.hstep == 8 {
                    d.hv = (g.fin >> 40) as u32;
                }
            }
        }
        if g.fg_in_fire {
            d.hdone = false;
            d.smp = false;
            d.rays = r.rays + 1;
            d.fgpix = r.pix & 0xff;
            d.fgwic = if is {
                g.it_w_ic
            } else {
                p.cfg_w_ic_i.get(inp) as u16
            };
        }
        if g.it_load_fire {
            d.loaded = true;
        }
        if g.it_smp_fire {
            d.smp = true;
        }
        if g.res_fire && g.res_is {
            d.nisr = (r.nisr + 1) & 0x1ff;
        }
        if g.rs_in_fire {
            d.nrays = (r.nrays + 1) & CNT_MASK;
        }
        if g.res_fire && !g.res_is {
            d.nrecv = (r.nrecv + 1) & CNT_MASK;
        }
        if g.ts_rd_valid && g.ts_rd_ready && r.phase == Phase::Send {
            d.sr_dir = g.rs_out_dir;
            d.sr_wic = g.rs_out_w_ic;
        }
        match r.phase {
            Phase::Wait => {
                if g.full >> r.cur as u32 & 1 == 1 {
                    d.phase = Phase::Rd;
                }
            }
            Phase::Rd => {
                if g.ts_rd_ready {
                    d.phase = Phase::Px;
                }
            }
            Phase::Px => {
                if g.ac_fire_own {
                    d.init = true;
                }
                if g.rq_px_fire {
                    d.px = true;
                    if g.hit && caustic {
                        d.ncaus = (r.ncaus + 1) & CNT_MASK;
                    }
                    if g.hit && need_is {
                        d.nhit = (r.nhit + 1) & 0x1ff;
                    }
                }
                if g.advance {
                    d.init = false;
                    d.px = false;
                    (d.pix, d.phase) = if r.pix == 255 {
                        (0, Phase::GenRd)
                    } else {
                        (r.pix + 1, Phase::Rd)
                    };
                }
            }
            Phase::GenRd => {
                if g.ts_rd_valid && g.ts_rd_ready {
                    d.phase = if g.ic { Phase::Ic } else { Phase::Gen };
                }
            }
            Phase::Ic => {
                if g.ic_q_valid && self.u_irr_cache.q_ready() {
                    d.icq = true;
                }
                if g.ic_link {
                    d.lk = !r.lk;
                    if r.lk && !drop {
                        let rec = u32::from(self.u_irr_cache.out_rec);
                        d.rl[rec as usize / 64] |= 1 << (rec % 64);
                        d.nlinks = (r.nlinks + 1) & 0x7fff;
                    }
                }
                if g.ic_end {
                    d.icq = false;
                    if self.u_irr_cache.out_fg {
                        d.phase = Phase::Gen;
                    }
                }
                if g.icadv {
                    d.pix = r.pix + 1;
                    d.phase = if r.pix == 255 {
                        Phase::Start
                    } else {
                        Phase::GenRd
                    };
                }
            }
            Phase::Gen => {
                if g.gadvance {
                    d.rays = 0;
                    d.loaded = false;
                    d.pix = r.pix + 1;
                    d.phase = if r.pix == 255 {
                        Phase::Start
                    } else {
                        Phase::GenRd
                    };
                }
            }
            Phase::Start => {
                if g.fg_in_ready {
                    d.phase = Phase::Send;
                }
            }
            Phase::Send => {
                if g.send_done {
                    d.phase = if g.ic { Phase::Link } else { Phase::Read };
                    d.pix = 0;
                    d.end = false;
                }
            }
            Phase::Link => match r.lw {
                0 => {
                    if r.pix == 256 {
                        d.phase = Phase::Read;
                        d.pix = 0;
                    } else if r.rl_bit(r.pix) {
                        d.lw = 1;
                    } else {
                        d.pix = r.pix + 1;
                    }
                }
                1 => d.lw = 2,
                _ => {
                    if g.ac_fire_own && get_bits(self.u_links.rdata(), 71, 1) == 0 {
                        d.lw = 0;
                        d.pix = r.pix + 1;
                    }
                }
            },
            Phase::Read => {
                if g.ac_fire_own {
                    d.pix = r.pix + 1;
                }
                if g.read_done {
                    d.phase = Phase::Wait;
                    d.pix = 0;
                    d.cur = !r.cur;
                    d.tile = r.tile.wrapping_add(1);
                    d.ncaus = 0;
                    d.nrays = 0;
                    d.nrecv = 0;
                    d.nhit = 0;
                    d.nisr = 0;
                    d.rl = [0; 4];
                    d.nlinks = 0;
                }
            }
        }
        self.tick_ic(inp, &g, drop, flip);
        self.u_tile_store.tick();
        self.u_req_issue.tick();
        self.u_fg_dir.tick();
        self.u_ray_store.tick();
        self.u_accum.tick();
        self.u_is_store.tick();
        self.u_is_table.tick();
        if p.rst_ni.get(inp) == 1 {
            self.r = d;
        }
    }

    fn trace_signals(&self) -> Vec<TraceSignal> {
        [
            ("phase_q", 4),
            ("cur_q", 1),
            ("tile_q", 32),
            ("pix_q", 9),
            ("rays_q", 7),
            ("hstep_q", 4),
            ("hdone_q", 1),
            ("ncaus_q", 15),
            ("nrays_q", 15),
            ("nrecv_q", 15),
            ("loaded_q", 1),
            ("smp_q", 1),
            ("nhit_q", 9),
            ("nisr_q", 9),
            ("icq_q", 1),
            ("lk_q", 1),
            ("nlinks_q", 15),
            ("lw_q", 2),
        ]
        .into_iter()
        .map(|(n, w)| TraceSignal {
            path: n.to_string(),
            width: w,
        })
        .collect()
    }

    fn trace_values(&self, values: &mut Vec<u64>) {
        let r = &self.r;
        values.clear();
        values.extend([
            r.phase as u64,
            r.cur as u64,
            r.tile.into(),
            r.pix.into(),
            r.rays.into(),
            r.hstep.into(),
            r.hdone as u64,
            r.ncaus.into(),
            r.nrays.into(),
            r.nrecv.into(),
            r.loaded as u64,
            r.smp as u64,
            r.nhit.into(),
            r.nisr.into(),
            r.icq as u64,
            r.lk as u64,
            r.nlinks.into(),
            r.lw.into(),
        ]);
    }

    fn describe(&self) -> String {
        format!("{:?}", self.r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::rng::{hash24, Dim};
    use crate::packet::{encode, PixelOffset};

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

    /// One value per traced signal, however often it is asked (the harness reuses one buffer
    /// every cycle; appending made a run's memory grow with its length).
    #[test]
    fn trace_values_replace_the_buffer() {
        let m = Controller::new();
        let mut v = vec![7u64; 3];
        m.trace_values(&mut v);
        m.trace_values(&mut v);
        assert_eq!(v.len(), m.trace_signals().len());
    }

    /// The golden tile loop's `rgb16` of the decoded `W_acc` (tile.rs step 3).
    fn pm_model_rgb16(c: Rgb16) -> Rgb16 {
        crate::render::rgb16(glam::DVec3::new(c.r.to_f64(), c.g.to_f64(), c.b.to_f64()))
    }

    /// The hand-placed fields of the assembled ray are the catalogue's Table 7.5 layout.
    #[test]
    fn assembled_ray_is_the_table_7_5_packet() {
        let s = std::cell::Cell::new(11u64);
        let mut checked = 0;
        let next = |m: u64| {
            s.set(crate::sampling::mix64(s.get()));
            s.get() % m
        };
        for _ in 0..500 {
            let f16 = || match next(8) {
                0 => Fp16::from_bits(0x7c00),
                1 => Fp16::from_bits(next(0x400) as u16),
                _ => Fp16::from_bits(next(0x7c00) as u16),
            };
            let rgb = || Rgb16 {
                r: f16(),
                g: f16(),
                b: f16(),
            };
            let e = crate::ray_caster::packets::EyeResult {
                tag: next(2) == 1,
                ofs: PixelOffset {
                    xo: next(16) as u8,
                    yo: next(16) as u8,
                },
                hit: true,
                x: QPos {
                    x: next(65536) as u16,
                    y: next(65536) as u16,
                    z: next(65536) as u16,
                },
                n: QDir {
                    theta: next(65536) as u16,
                    phi: next(65536) as u16,
                },
                w_acc: rgb(),
                f_p: crate::packet::PartialBrdf {
                    n: QDir::default(),
                    f_d: rgb(),
                },
                ..Default::default()
            };
            let px = encode(&e, &Params::HARDWARE)
                .unwrap()
                .as_raw_slice()
                .to_vec();
            let w_ic = Fp16::from_bits(next(0x7c00) as u16);
            let mut out = vec![0u32; ray_w().div_ceil(32)];
            assemble_ray(&px, 0x1234_5678, w_ic.to_bits(), &mut out);
            let want = FgRay {
                tag: e.tag,
                ofs: e.ofs,
                x: cdp::fg_origin(e.x, e.n),
                omega_i: QDir {
                    theta: 0x5678,
                    phi: 0x1234,
                },
                w_acc: cdp::rgb_scale(
                    cdp::pixel_weight(
                        Rgb16 {
                            r: sat16(e.w_acc.r),
                            g: sat16(e.w_acc.g),
                            b: sat16(e.w_acc.b),
                        },
                        e.f_p.f_d,
                    ),
                    w_ic,
                ),
                w_ic,
            };
            let bits = encode(&want, &Params::HARDWARE).unwrap();
            assert_eq!(&out[..], bits.as_raw_slice());
            // A link's weight comes from the same multipliers: for w = W_IC it is the ray's
            // W_acc, and for any w the golden loop's rgb_scale(pixel_weight(W_acc, f_d), w).
            assert_eq!(link_weight_rgb(&px, w_ic.to_bits()), want.w_acc);
            let w = Fp16::from_bits(next(0x3c01) as u16);
            let golden_w = pm_model_rgb16(e.w_acc);
            assert_eq!(
                link_weight_rgb(&px, w.to_bits()),
                cdp::rgb_scale(cdp::pixel_weight(golden_w, e.f_p.f_d), w)
            );
            checked += 1;
        }
        assert_eq!(checked, 500);
    }
}
