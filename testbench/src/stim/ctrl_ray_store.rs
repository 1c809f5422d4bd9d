//! Stimulus of `rtl/pm_ctrl_ray_store.sv` (cycle model `pm_model::hw::ctrl_ray_store`, test
//! `tests/ctrl_ray_store.rs`): tiles of final-gather rays (empty tiles, a few rays, a full
//! 16384-ray tile), directions spread over the sphere, clustered in a few bins or all in one,
//! grids of 1 to 8 bins per axis (1 is `reorder = "none"`), offered with gaps, then sent under
//! a stalling ray caster. The scoreboard expects the rays in the golden model's order,
//! `controller::reorder::send_order`.

use super::common::{ReadyPattern, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use pm_model::controller::reorder::send_order;
use pm_model::hw::ctrl_ray_store::{RayStorePorts, MAX_RAYS};
use pm_model::num::QDir;
use pm_model::scene::Reorder;
use pm_model::sim::PortMap;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;

/// Where a tile's ray directions fall.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DirPattern {
    /// Per tile at random: spread, a few bins, or one bin.
    Mixed,
    /// Every ray in one direction.
    OneBin,
    /// Uniform over the codes: every bin used.
    Spread,
}

/// Configuration of [`RayStoreStim`].
#[derive(Clone, Debug)]
pub struct RayStoreStimCfg {
    pub seed: u64,
    /// Rays per tile, in tile order.
    pub tiles: Vec<usize>,
    /// Bins per axis per tile (cycled); 0: random 1..=8.
    pub bins: u32,
    pub pattern: DirPattern,
    pub drain: ReadyPattern,
}

impl RayStoreStimCfg {
    pub fn new(seed: u64, tiles: Vec<usize>) -> Self {
        RayStoreStimCfg {
            seed,
            tiles,
            bins: 0,
            pattern: DirPattern::Mixed,
            drain: ReadyPattern::new(300, 2),
        }
    }
}

/// A ray as the store holds it: pixel, `{phi, theta}` code, `W_IC` bits.
pub type Ray = (u8, u32, u16);

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Fill,
    Start,
    Send { seen: bool },
}

/// Tiles of rays into `pm_ctrl_ray_store`, the reordered rays out and checked.
pub struct RayStoreStim {
    c: RayStoreStimCfg,
    rng: Pcg64,
    h: RayStorePorts,
    tile: usize,
    bins: u32,
    phase: Phase,
    rays: VecDeque<Ray>,
    held: Option<Ray>,
    expect: VecDeque<Ray>,
    drove: (bool, bool),
    /// Replaying a recording: the tiles still to come.
    replay: Option<VecDeque<(Vec<Ray>, Vec<Ray>)>>,
    idle_cycles: u64,
    pub sent: u64,
    pub received: u64,
    pub tiles_done: usize,
    /// Rays that left in a different position than they were stored in.
    pub reordered: u64,
    pub wrong: Vec<String>,
}

impl RayStoreStim {
    pub fn new(ports: &PortMap, c: RayStoreStimCfg) -> Self {
        let h = RayStorePorts::new();
        debug_assert_eq!(&*h.map, ports);
        let mut s = RayStoreStim {
            rng: Pcg64::seed_from_u64(c.seed),
            h,
            tile: 0,
            bins: 1,
            phase: Phase::Fill,
            rays: VecDeque::new(),
            held: None,
            expect: VecDeque::new(),
            drove: (false, false),
            replay: None,
            idle_cycles: 0,
            sent: 0,
            received: 0,
            tiles_done: 0,
            reordered: 0,
            wrong: Vec::new(),
            c,
        };
        s.new_tile();
        s
    }

    /// Replay prepared tiles ([`recorded_tile_rays`]): rays in store order and the order
    /// they must leave in, on a grid of `c.bins` bins per axis.
    pub fn replay(
        ports: &PortMap,
        mut c: RayStoreStimCfg,
        tiles: Vec<(Vec<Ray>, Vec<Ray>)>,
    ) -> Self {
        assert!(c.bins >= 1, "a replay names its grid");
        c.tiles = tiles.iter().map(|t| t.0.len()).collect();
        let mut s = RayStoreStim::new(ports, c);
        s.replay = Some(tiles.into());
        s.new_tile();
        s
    }

    fn new_tile(&mut self) {
        let Some(&n) = self.c.tiles.get(self.tile) else {
            return;
        };
        if let Some(r) = &mut self.replay {
            let (rays, expect) = r.pop_front().expect("tiles left to replay");
            self.bins = self.c.bins;
            self.reordered += rays.iter().zip(&expect).filter(|(a, b)| a != b).count() as u64;
            self.rays = rays.into();
            self.expect = expect.into();
            self.phase = Phase::Fill;
            return;
        }
        assert!(n <= MAX_RAYS);
        let r = &mut self.rng;
        self.bins = if self.c.bins == 0 {
            r.random_range(1..=8)
        } else {
            self.c.bins
        };
        let kind = match self.c.pattern {
            DirPattern::OneBin => 2,
            DirPattern::Spread => 0,
            DirPattern::Mixed => r.random_range(0..3),
        };
        let centres: Vec<(u16, u16)> = (0..3).map(|_| (r.random(), r.random())).collect();
        let rays: Vec<Ray> = (0..n)
            .map(|k| {
                let (t, p) = match kind {
                    0 => (r.random(), r.random()),
                    1 => {
                        let (t, p) = centres[r.random_range(0..3)];
                        (
                            t.wrapping_add(r.random_range(0..0x800)),
                            p.wrapping_add(r.random_range(0..0x800)),
                        )
                    }
                    _ => centres[0],
                };
                let px = (k / 64) as u8;
                (px, u32::from(t) | u32::from(p) << 16, r.random())
            })
            .collect();
        let codes: Vec<QDir> = rays
            .iter()
            .map(|&(_, d, _)| QDir {
                theta: d as u16,
                phi: (d >> 16) as u16,
            })
            .collect();
        let order = send_order(&codes, Reorder::Binned, self.bins);
        self.reordered += order.iter().enumerate().filter(|(k, &o)| *k != o).count() as u64;
        self.expect = order.iter().map(|&o| rays[o]).collect();
        self.rays = rays.into();
        self.phase = Phase::Fill;
    }
}

impl Stimulus for RayStoreStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let h = self.h.clone();
        h.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        h.cfg_bins_i.set(inp, self.bins.into());
        h.start_i.set(inp, 0);
        self.idle_cycles += 1;
        let live = cycle > RESET_CYCLES;
        if live {
            let (iv, rr) = self.drove;
            if iv && h.in_ready_o.get(prev_out) == 1 {
                self.held = None;
                self.sent += 1;
                self.idle_cycles = 0;
            }
            if rr && h.out_valid_o.get(prev_out) == 1 {
                let got = (
                    h.out_pixel_o.get(prev_out) as u8,
                    h.out_dir_o.get(prev_out) as u32,
                    h.out_w_ic_o.get(prev_out) as u16,
                );
                match self.expect.pop_front() {
                    Some(w) if w == got => {}
                    w => {
                        if self.wrong.len() < 8 {
                            self.wrong
                                .push(format!("cycle {cycle}: got {got:x?}, expected {w:x?}"));
                        }
                    }
                }
                self.received += 1;
                self.idle_cycles = 0;
            }
        }
        match self.phase {
            Phase::Fill if live && self.tile < self.c.tiles.len() && self.held.is_none() => {
                if self.rays.is_empty() {
                    self.phase = Phase::Start;
                } else if self.rng.random_range(0..5) != 0 {
                    self.held = self.rays.pop_front();
                }
            }
            Phase::Start => {
                h.start_i.set(inp, 1);
                self.phase = Phase::Send { seen: false };
            }
            Phase::Send { seen } => {
                let sending = h.sending_o.get(prev_out) == 1;
                if sending && !seen {
                    self.phase = Phase::Send { seen: true };
                } else if seen && !sending && self.expect.is_empty() {
                    self.tiles_done += 1;
                    self.tile += 1;
                    self.idle_cycles = 0;
                    self.new_tile();
                }
            }
            _ => {}
        }
        h.in_valid_i.set(inp, self.held.is_some() as u64);
        if let Some((px, d, w)) = self.held {
            h.in_pixel_i.set(inp, px.into());
            h.in_dir_i.set(inp, d.into());
            h.in_w_ic_i.set(inp, w.into());
        }
        let ready = live && self.c.drain.next(&mut self.rng);
        h.out_ready_i.set(inp, ready as u64);
        self.drove = (self.held.is_some(), ready);
    }

    fn finished(&self) -> Option<String> {
        if self.tiles_done == self.c.tiles.len() {
            return Some(format!(
                "{} tiles, {} rays stored, {} sent, {} reordered",
                self.tiles_done, self.sent, self.received, self.reordered
            ));
        }
        (self.idle_cycles > 20 * self.c.drain.max_stall + 10_000).then(|| {
            format!(
                "watchdog: no handshake for {} cycles ({} of {} tiles)",
                self.idle_cycles,
                self.tiles_done,
                self.c.tiles.len()
            )
        })
    }
}

/// Recorded tile `t` of a render with irradiance caching and importance sampling off: the
/// tile's final-gather rays in the golden tile loop's generation order (every hit pixel in
/// arrival order, `N_FG` rays each, `controller::datapath::fg_ray` from the pixel's recorded
/// Table 7.2 normal) and, as they must leave, the recorded Table 7.5 packets' pixel, direction
/// and `W_IC`.
pub fn recorded_tile_rays(
    scene: &pm_model::scene::Scene,
    rec: &super::ctrl_tile_store::Recording,
    t: u32,
) -> (Vec<Ray>, Vec<Ray>) {
    use pm_model::controller::datapath::{fg_ray, CtrlConfig};
    use pm_model::controller::packets::FgRay;
    use pm_model::packet::{decode, PacketBits};
    use pm_model::ray_caster::packets::EyeResult;
    let run = scene.run();
    assert!(!run.irradiance_cache && !run.importance_sampling);
    let params = &run.energy_table;
    let n_fg = run.final_gather_rays.max(1);
    let cfg = CtrlConfig::new(
        run.eps_max,
        run.max_radius,
        scene.position_frame().extent(),
        run.is_floor,
        n_fg,
        params,
    )
    .expect("the scene's controller configuration");
    let seed = pm_model::sampling::mix64(run.render_seed);
    let bits = |w: &[u32], n: usize| {
        let mut b = PacketBits::from_vec(w.to_vec());
        b.truncate(n);
        b
    };
    let code = |d: QDir| u32::from(d.theta) | u32::from(d.phi) << 16;
    let eye_w = pm_model::hw::ctrl_tile_store::eye_w();
    let mut store = Vec::new();
    for w in rec.stream(t, "rc_to_ctrl") {
        let e: EyeResult = decode(&bits(w, eye_w), params).expect("recorded packets decode");
        if !e.hit {
            continue;
        }
        for r in 0..n_fg {
            let (d, w_ic) = fg_ray(seed, t, e.ofs, r as u16, e.n, None, &cfg);
            store.push((e.ofs.yo << 4 | e.ofs.xo, code(d), w_ic.to_bits()));
        }
    }
    let ray_w = pm_model::packet::layout::<FgRay>(params).bits;
    let sent = rec
        .stream(t, "ctrl_to_rc")
        .iter()
        .map(|w| {
            let f: FgRay = decode(&bits(w, ray_w), params).expect("recorded packets decode");
            (f.ofs.yo << 4 | f.ofs.xo, code(f.omega_i), f.w_ic.to_bits())
        })
        .collect();
    (store, sent)
}
