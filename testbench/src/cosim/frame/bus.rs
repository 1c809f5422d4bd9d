//! The frame's interconnect and its behavioural units (docs/frame.md): what sits around the
//! two RTL blocks of a `pmsim cosim frame` run and drives their inputs every cycle from their
//! outputs of the cycle before.
//! - The ray caster (seed section 7.3.2, the golden model's, not RTL): it sends each tile's
//!   recorded Table 7.2 packets to the controller, and answers every Table 7.5 ray the
//!   controller sends with the Table 7.3 hit of `render::trace_fg_ray` (the golden render's
//!   own function), after a fixed latency, one ray per cycle, at most `rc_depth` in flight, in
//!   order; the controller's end of a tile's rays (`fg_end`) travels in that order behind the
//!   tile's last ray and becomes the gatherer's `tile_end`.
//! - Two elastic links of `link_depth` words: the controller's Table 7.4 requests to the
//!   gatherer, and the gatherer's Table 7.6 results back.
//! - The photon-map DRAM behind the gatherer's cache (`gatherer::memory::Dram`), the same
//!   model as `pmsim cosim gatherer`.
//! - The frame buffer: the controller's finished pixels, taken at once.
//!
//! Partners: `mod.rs` (the run), `crate::harness::lockstep::Pair` (each RTL block beside its
//! cycle model), `crate::stim::common::Producer` (the valid/ready offers).

use crate::stim::common::{Producer, RESET_CYCLES};
use anyhow::Context as _;
use pm_model::controller::datapath::{self as cdp, CtrlConfig};
use pm_model::controller::packets::FgRay;
use pm_model::gatherer::memory::{Dram, DramConfig, DramStats};
use pm_model::hw::controller::{ray_w, ControllerPorts};
use pm_model::hw::pg_queues::{COUNT_W, RC_FG_HIT_W};
use pm_model::hw::photon_gatherer::GathererPorts;
use pm_model::num::PositionFrame;
use pm_model::packet::{decode, encode, PacketBits};
use pm_model::params::{Params, FG_QUEUES};
use pm_model::ray_caster::trace::{RayCaster, RayCounts};
use pm_model::sim::{get_bits, PortMap};
use std::collections::VecDeque;
use std::sync::Arc;

/// The interconnect's parameters (documented defaults in docs/frame.md).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct BusCfg {
    /// Cycles from the cycle the ray caster takes a ray to the first cycle its hit is offered.
    pub rc_latency: u64,
    /// Rays (and tile ends) in the ray caster at once; `ray_ready` is low while full.
    pub rc_depth: usize,
    /// Words each of the request and result links holds.
    pub link_depth: usize,
    #[serde(skip)]
    pub mem: DramConfig,
}

impl Default for BusCfg {
    fn default() -> Self {
        BusCfg {
            rc_latency: 64,
            rc_depth: 128,
            link_depth: 4,
            mem: DramConfig::default(),
        }
    }
}

/// The controller's configuration inputs for the run (static).
#[derive(Clone, Debug)]
pub struct CtrlSetup {
    pub ctrl: CtrlConfig,
    pub ctrl_seed: u64,
    pub bins: u32,
    pub is: bool,
    /// Irradiance caching (`cfg_ic_i`).
    pub ic: bool,
    pub caustic: bool,
}

/// What the ray caster needs to answer rays: the scene's tracer and position frame and the
/// pass's seed (`tile.rs` `fg_seed`).
pub struct RayCasterCtx<'a> {
    pub rc: &'a RayCaster<'a>,
    pub frame: PositionFrame,
    pub fg_seed: u64,
}

/// An item in the ray caster: a hit for the gatherer, or the end of a tile's rays.
enum RcItem {
    Hit(Vec<u32>),
    End,
}

/// Per-unit activity counters of a run (cycles in which each handshake or state held).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Activity {
    pub eye_packets: u64,
    pub requests: u64,
    pub rays: u64,
    pub tile_ends: u64,
    pub results: u64,
    pub pixels: u64,
    /// Cycles a controller output was valid but the bus could not take it.
    pub ctrl_req_stall: u64,
    pub ctrl_ray_stall: u64,
    /// Cycles a gatherer input was offered and refused.
    pub pg_fg_refused: u64,
    pub pg_req_refused: u64,
    /// Cycles the gatherer offered a result the link could not take.
    pub pg_res_stall: u64,
    /// Queue occupancy (hashed and request queues, summed) sampled every cycle.
    pub occupancy_sum: u64,
    pub occupancy_max: u64,
    /// Occupancy sampled every `OCC_EVERY` cycles, for the chart.
    pub occupancy_trace: Vec<u32>,
}

impl Activity {
    /// Counters of two runs together (the trace of `o` after this one's).
    pub fn add(&mut self, o: &Activity) {
        self.eye_packets += o.eye_packets;
        self.requests += o.requests;
        self.rays += o.rays;
        self.tile_ends += o.tile_ends;
        self.results += o.results;
        self.pixels += o.pixels;
        self.ctrl_req_stall += o.ctrl_req_stall;
        self.ctrl_ray_stall += o.ctrl_ray_stall;
        self.pg_fg_refused += o.pg_fg_refused;
        self.pg_req_refused += o.pg_req_refused;
        self.pg_res_stall += o.pg_res_stall;
        self.occupancy_sum += o.occupancy_sum;
        self.occupancy_max = self.occupancy_max.max(o.occupancy_max);
        self.occupancy_trace.extend(&o.occupancy_trace);
    }
}

/// Occupancy trace sampling period, cycles.
pub const OCC_EVERY: u64 = 1024;

/// The bus of one group of tiles.
pub struct Bus<'a> {
    cfg: BusCfg,
    setup: CtrlSetup,
    pg_cfg: Vec<u32>,
    image: &'a [u8],
    rcx: &'a RayCasterCtx<'a>,
    params: Params,
    tile0: u32,
    tiles: usize,
    // Shared, not cloned: a port map holds the port names, and `drive`/`observe` run every cycle.
    ch: Arc<ControllerPorts>,
    ph: Arc<GathererPorts>,
    eye: VecDeque<Vec<u32>>,
    eye_p: Producer,
    req_q: VecDeque<Vec<u32>>,
    req_p: Producer,
    rc: VecDeque<(u64, RcItem)>,
    fg_p: Producer,
    te_p: Producer,
    res_q: VecDeque<Vec<u32>>,
    res_p: Producer,
    mem: Dram,
    /// Readies driven last cycle: controller req, ray, fg_end, pixel; gatherer result.
    drove: [bool; 5],
    /// Tiles whose rays the ray caster has seen end (the tile of the next ray).
    rc_tile: u32,
    pub counts: RayCounts,
    /// Per tile of the group: the finished pixels (address order) as binary16 RGB.
    pub pixels: Vec<Vec<[u16; 3]>>,
    /// Per tile: the cycle its last pixel left the controller.
    pub tile_done: Vec<u64>,
    pub act: Activity,
    pub errors: Vec<String>,
    last_progress: u64,
    watchdog: u64,
    pub stuck: Option<String>,
}

fn words_of(bits: &PacketBits, n: usize) -> Vec<u32> {
    let mut w = vec![0u32; n.div_ceil(32)];
    for (i, b) in bits.iter().by_vals().enumerate().take(n) {
        if b {
            w[i / 32] |= 1 << (i % 32);
        }
    }
    w
}

fn bits_of(words: &[u32], n: usize) -> PacketBits {
    let mut b = PacketBits::from_slice(words);
    b.truncate(n);
    b
}

impl<'a> Bus<'a> {
    /// The bus of tiles `tile0..tile0 + eye.len()`, `eye` their Table 7.2 packets (words of the
    /// controller's `eye_i`), in tile order.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        cfg: BusCfg,
        setup: CtrlSetup,
        pg_cfg: Vec<u32>,
        image: &'a [u8],
        rcx: &'a RayCasterCtx<'a>,
        pg_ports: &PortMap,
        tile0: u32,
        eye: Vec<Vec<Vec<u32>>>,
        watchdog: u64,
    ) -> Result<Self, pm_model::gatherer::memory::DramError> {
        let tiles = eye.len();
        let n_fg = u64::from(setup.ctrl.n_fg);
        Ok(Bus {
            mem: Dram::new(cfg.mem)?,
            cfg,
            setup,
            pg_cfg,
            image,
            rcx,
            params: Params::HARDWARE,
            tile0,
            tiles,
            ch: Arc::new(ControllerPorts::new()),
            ph: Arc::new(GathererPorts::bind(pg_ports)),
            eye: eye.into_iter().flatten().collect(),
            eye_p: {
                let c = ControllerPorts::new();
                Producer::on(c.eye_valid_i, c.eye_ready_o, Some(c.eye_i))
            },
            req_q: VecDeque::new(),
            req_p: Producer::new(pg_ports, "req_valid_i", "req_ready_o", Some("req_i")),
            rc: VecDeque::new(),
            fg_p: Producer::new(pg_ports, "fg_valid_i", "fg_ready_o", Some("fg_i")),
            te_p: Producer::new(pg_ports, "tile_end_valid_i", "tile_end_ready_o", None),
            res_q: VecDeque::new(),
            res_p: {
                let c = ControllerPorts::new();
                Producer::on(c.res_valid_i, c.res_ready_o, Some(c.res_i))
            },
            drove: [false; 5],
            rc_tile: 0,
            counts: RayCounts::default(),
            pixels: vec![Vec::with_capacity(256); tiles],
            tile_done: Vec::with_capacity(tiles),
            act: Activity::default(),
            errors: Vec::new(),
            last_progress: 0,
            // The controller's ray pass hands nothing over for up to 256 N_FG ray times (with
            // importance sampling a 96-cycle table load per pixel and up to 2 x 64 a ray).
            watchdog: watchdog + 256 * (96 + 128 * n_fg),
            stuck: None,
        })
    }

    /// Every pixel of every tile is out.
    pub fn done(&self) -> bool {
        self.tile_done.len() == self.tiles
    }

    pub fn mem_stats(&self) -> DramStats {
        self.mem.stats()
    }

    /// The gatherer's line-byte counter as last sampled.
    pub fn pg_bytes(&self, pg_out: &[u32]) -> u64 {
        self.ph.bytes_o.get(pg_out)
    }

    /// The ray caster's answer to a ray of the controller.
    fn trace(&mut self, words: &[u32]) -> anyhow::Result<Vec<u32>> {
        let bits = bits_of(words, ray_w());
        let ray: FgRay = decode(&bits, &self.params).context("ray")?;
        let tile = self.tile0 + self.rc_tile;
        let hit = pm_model::render::trace_fg_ray(
            self.rcx.rc,
            &self.rcx.frame,
            tile,
            self.rcx.fg_seed,
            &ray,
            &bits,
            &mut self.counts,
        )
        .with_context(|| format!("ray of tile {tile}"))?;
        let b = encode(&hit, &self.params).with_context(|| format!("hit of tile {tile}"))?;
        Ok(words_of(&b, RC_FG_HIT_W))
    }

    /// Fill both units' inputs for `cycle` from their outputs of the cycle before.
    pub fn drive(
        &mut self,
        cycle: u64,
        c_prev: &[u32],
        p_prev: &[u32],
        c_inp: &mut [u32],
        p_inp: &mut [u32],
    ) {
        let (c, p) = (Arc::clone(&self.ch), Arc::clone(&self.ph));
        let rst = (cycle >= RESET_CYCLES) as u64;
        let s = &self.setup;
        c.rst_ni.set(c_inp, rst);
        c.cfg_caustic_i.set(c_inp, s.caustic as u64);
        c.cfg_bins_i.set(c_inp, s.bins.into());
        c.cfg_n_fg_i.set(c_inp, s.ctrl.n_fg.into());
        c.cfg_w_ic_i
            .set(c_inp, cdp::w_ic(None, &s.ctrl).to_bits().into());
        c.cfg_seed_i.set(c_inp, s.ctrl_seed);
        c.cfg_is_i.set(c_inp, s.is as u64);
        c.cfg_floor_i.set(c_inp, s.ctrl.floor_q8.into());
        c.cfg_kw_i.set(c_inp, s.ctrl.kw);
        c.cfg_tile0_i.set(c_inp, self.tile0.into());
        c.cfg_ic_i.set(c_inp, s.ic as u64);
        c.cfg_eps_max_i.set(c_inp, s.ctrl.eps_max_q16.into());
        c.cfg_kinv_i.set(c_inp, s.ctrl.eps_kinv);
        c.cfg_r_fb_i.set(c_inp, s.ctrl.r_fallback.to_bits().into());
        p.rst_ni.set(p_inp, rst);
        p.cfg_reorder_i.set(p_inp, 1);
        let cw = p.cfg_i.words_mut(p_inp);
        let n = cw.len().min(self.pg_cfg.len());
        cw[..n].copy_from_slice(&self.pg_cfg[..n]);

        let live = cycle > RESET_CYCLES;
        if live {
            self.observe(cycle, c_prev, p_prev);
        }
        if live {
            self.offer(cycle);
        }
        self.eye_p.drive(c_inp);
        self.res_p.drive(c_inp);
        self.req_p.drive(p_inp);
        self.fg_p.drive(p_inp);
        self.te_p.drive(p_inp);

        // Readies: room for what a handshake this cycle would add.
        let rc_room = self.rc.len() < self.cfg.rc_depth;
        let r = [
            live && self.req_q.len() < self.cfg.link_depth,
            live && rc_room,
            live && rc_room,
            live,
            live && self.res_q.len() < self.cfg.link_depth,
        ];
        c.req_ready_i.set(c_inp, r[0] as u64);
        c.ray_ready_i.set(c_inp, r[1] as u64);
        c.fg_end_ready_i.set(c_inp, r[2] as u64);
        c.pix_ready_i.set(c_inp, r[3] as u64);
        p.res_ready_i.set(p_inp, r[4] as u64);
        self.drove = r;

        let d = if cycle >= RESET_CYCLES {
            self.mem.drive(cycle)
        } else {
            Default::default()
        };
        p.mem_req_ready_i.set(p_inp, d.req_ready as u64);
        p.mem_rsp_valid_i.set(p_inp, d.rsp.is_some() as u64);
        p.mem_rsp_id_i.set(p_inp, d.rsp.map_or(0, |r| r.0) as u64);
        let words = p.mem_rsp_data_i.words_mut(p_inp);
        match d.rsp {
            Some((_, a)) => {
                for (k, x) in words.iter_mut().enumerate() {
                    let at = a as usize + 4 * k;
                    *x = (0..4).fold(0u32, |acc, i| {
                        acc | u32::from(self.image.get(at + i).copied().unwrap_or(0)) << (8 * i)
                    });
                }
            }
            None => words.iter_mut().for_each(|w| *w = 0),
        }
    }

    /// The handshakes of the cycle before.
    fn observe(&mut self, cycle: u64, c_prev: &[u32], p_prev: &[u32]) {
        let (c, p) = (Arc::clone(&self.ch), Arc::clone(&self.ph));
        let [dq, dr, de, dp, dres] = self.drove;
        let mut progress = false;
        let sent = (self.eye_p.sent, self.res_p.sent);
        self.eye_p.observe(c_prev);
        self.res_p.observe(c_prev);
        if self.eye_p.sent != sent.0 {
            self.act.eye_packets += 1;
            progress = true;
        }
        if self.res_p.sent != sent.1 {
            progress = true;
        }
        let sent = (self.req_p.sent, self.fg_p.sent, self.te_p.sent);
        if self.req_p.refused(p_prev) {
            self.act.pg_req_refused += 1;
        }
        if self.fg_p.refused(p_prev) {
            self.act.pg_fg_refused += 1;
        }
        self.req_p.observe(p_prev);
        self.fg_p.observe(p_prev);
        self.te_p.observe(p_prev);
        if (self.req_p.sent, self.fg_p.sent, self.te_p.sent) != sent {
            progress = true;
        }
        if c.req_valid_o.get(c_prev) == 1 {
            if dq {
                self.req_q.push_back(c.req_o.words(c_prev).to_vec());
                self.act.requests += 1;
                progress = true;
            } else {
                self.act.ctrl_req_stall += 1;
            }
        }
        if c.ray_valid_o.get(c_prev) == 1 {
            if dr {
                let w = c.ray_o.words(c_prev).to_vec();
                match self.trace(&w) {
                    Ok(h) => self
                        .rc
                        .push_back((cycle - 1 + self.cfg.rc_latency, RcItem::Hit(h))),
                    Err(e) => self.errors.push(format!("cycle {}: {e:#}", cycle - 1)),
                }
                self.act.rays += 1;
                progress = true;
            } else {
                self.act.ctrl_ray_stall += 1;
            }
        }
        if de && c.fg_end_valid_o.get(c_prev) == 1 {
            self.rc
                .push_back((cycle - 1 + self.cfg.rc_latency, RcItem::End));
            self.rc_tile += 1;
            self.act.tile_ends += 1;
            progress = true;
        }
        if dp && c.pix_valid_o.get(c_prev) == 1 {
            let k = self.tile_done.len();
            let rgb = c.pix_rgb_o.get(c_prev);
            let px = [rgb as u16, (rgb >> 16) as u16, (rgb >> 32) as u16];
            let want = (k % 2 == 1, self.pixels.get(k).map_or(0, |v| v.len()));
            let got = (
                c.pix_tag_o.get(c_prev) == 1,
                c.pix_pixel_o.get(c_prev) as usize,
            );
            if k >= self.tiles || got != want {
                self.errors.push(format!(
                    "cycle {}: pixel (tag {}, address {}) out of order: expected tile {k} \
                     (tag {}) pixel {}",
                    cycle - 1,
                    got.0 as u8,
                    got.1,
                    want.0 as u8,
                    want.1
                ));
            } else {
                self.pixels[k].push(px);
                if self.pixels[k].len() == 256 {
                    self.tile_done.push(cycle - 1);
                }
            }
            self.act.pixels += 1;
            progress = true;
        }
        if p.res_valid_o.get(p_prev) == 1 {
            if dres {
                self.res_q.push_back(p.res_o.words(p_prev).to_vec());
                self.act.results += 1;
                progress = true;
            } else {
                self.act.pg_res_stall += 1;
            }
        }
        let before = self.mem.stats().requests;
        self.mem.observe(
            cycle - 1,
            p.mem_req_valid_o.bit(p_prev),
            p.mem_req_addr_o.get(p_prev) as u32,
            p.mem_req_id_o.get(p_prev) as u32,
        );
        if self.mem.stats().requests != before || self.mem.outstanding() > 0 {
            progress = true;
        }
        let w = p.counts_o.words(p_prev);
        let occ: u64 = (0..FG_QUEUES + 2)
            .map(|k| get_bits(w, k * COUNT_W, COUNT_W))
            .sum();
        self.act.occupancy_sum += occ;
        self.act.occupancy_max = self.act.occupancy_max.max(occ);
        if (cycle - 1) % OCC_EVERY == 0 {
            self.act.occupancy_trace.push(occ as u32);
        }
        if progress {
            self.last_progress = cycle;
        } else if cycle - self.last_progress > self.watchdog && self.stuck.is_none() {
            self.stuck = Some(format!(
                "watchdog: no handshake for {} cycles at cycle {cycle}: {} of {} tiles done, \
                 {} rays and tile ends in the ray caster, {} requests and {} results in the \
                 links, {} memory reads pending, controller phase on tiles_o {}",
                cycle - self.last_progress,
                self.tile_done.len(),
                self.tiles,
                self.rc.len(),
                self.req_q.len(),
                self.res_q.len(),
                self.mem.outstanding(),
                c.tiles_o.get(c_prev),
            ));
        }
    }

    /// New offers on every link whose producer is free.
    fn offer(&mut self, cycle: u64) {
        if self.eye_p.idle() {
            if let Some(w) = self.eye.pop_front() {
                self.eye_p.offer(w);
            }
        }
        if self.req_p.idle() {
            if let Some(w) = self.req_q.pop_front() {
                self.req_p.offer(w);
            }
        }
        if self.res_p.idle() {
            if let Some(w) = self.res_q.pop_front() {
                self.res_p.offer(w);
            }
        }
        // In order: a tile end only once its tile's last hit has been taken.
        if self.fg_p.idle() && self.te_p.idle() {
            if let Some((at, _)) = self.rc.front() {
                if *at <= cycle {
                    match self.rc.pop_front().map(|x| x.1) {
                        Some(RcItem::Hit(h)) => self.fg_p.offer(h),
                        Some(RcItem::End) => self.te_p.offer(Vec::new()),
                        None => {}
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pm_model::hw::controller::res_w;
    use pm_model::hw::ctrl_req_issue::req_w;
    use pm_model::sim::CycleModel;

    /// The links copy words from one unit's port to the other's: the widths must agree, and
    /// the ray caster's hit is the gatherer's `fg_i`.
    #[test]
    fn the_links_join_ports_of_equal_width() {
        let g = crate::cosim::gatherer::real_model_n(pm_model::params::PG_PROCESSORS);
        let pm = g.ports();
        let c = ControllerPorts::new();
        assert_eq!(pm.handle("req_i").width, req_w());
        assert_eq!(c.req_o.width, req_w());
        assert_eq!(pm.handle("res_o").width, res_w());
        assert_eq!(c.res_i.width, res_w());
        assert_eq!(pm.handle("fg_i").width, RC_FG_HIT_W);
    }
}
