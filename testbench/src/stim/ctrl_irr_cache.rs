//! Stimulus of `rtl/pm_ctrl_irr_cache.sv` (cycle model `pm_model::hw::ctrl_irr_cache`, test
//! `tests/ctrl_irr_cache.rs`): tiles of pixel queries in arrival order with a clear between
//! tiles. Patterns: clustered surfaces (a mix of links and records), every pixel at one point
//! (every pixel after the first linked), pixels far apart (every pixel a record, the list
//! filled to its 256 records), tilted normals, caching switched off; a consumer with free /
//! slow / stalled phases; and a scoreboard against `controller::datapath::ic_lookup` over the
//! same record list.

use super::common::{ReadyPattern, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use pm_model::controller::datapath::{ic_lookup, CtrlConfig, HwRecord};
use pm_model::hw::ctrl_irr_cache::{pack_dir, pack_pos, IrrCachePorts};
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::sim::PortMap;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;

/// Where a tile's pixels lie.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pattern {
    /// Random spreads and tilts per tile.
    Mixed,
    /// Every pixel at the same point with the same normal.
    AllLinked,
    /// Pixels thousands of steps apart: every pixel a record.
    AllRecords,
}

/// Configuration of [`IrrCacheStim`].
#[derive(Clone, Debug)]
pub struct IrrCacheStimCfg {
    pub seed: u64,
    pub tiles: u32,
    pub pixels: u32,
    pub pattern: Pattern,
    pub enable: bool,
    pub cfg: CtrlConfig,
    pub drain: ReadyPattern,
}

impl IrrCacheStimCfg {
    pub fn new(seed: u64, tiles: u32, cfg: CtrlConfig) -> Self {
        IrrCacheStimCfg {
            seed,
            tiles,
            pixels: 256,
            pattern: Pattern::Mixed,
            enable: true,
            cfg,
            drain: ReadyPattern::new(300, 2),
        }
    }
}

/// Tiles of queries for `pm_ctrl_irr_cache`, with the check of its links and end markers.
pub struct IrrCacheStim {
    c: IrrCacheStimCfg,
    rng: Pcg64,
    h: IrrCachePorts,
    tile: u32,
    pixel: u32,
    spread: u32,
    tilt: u16,
    clear_pending: bool,
    held: Option<(u8, QPos, QDir, Fp16)>,
    records: Vec<HwRecord>,
    expect: VecDeque<(bool, bool, u8, u16)>,
    drove: (bool, bool),
    idle_cycles: u64,
    pub queries: u64,
    pub links: u64,
    pub fg: u64,
    pub outputs: u64,
    pub wrong: Vec<String>,
}

impl IrrCacheStim {
    pub fn new(ports: &PortMap, c: IrrCacheStimCfg) -> Self {
        IrrCacheStim {
            rng: Pcg64::seed_from_u64(c.seed),
            h: IrrCachePorts::bind(ports),
            tile: 0,
            pixel: 0,
            spread: 100,
            tilt: 0x400,
            clear_pending: true,
            held: None,
            records: Vec::new(),
            expect: VecDeque::new(),
            drove: (false, false),
            idle_cycles: 0,
            queries: 0,
            links: 0,
            fg: 0,
            outputs: 0,
            wrong: Vec::new(),
            c,
        }
    }

    fn query(&mut self) -> (u8, QPos, QDir, Fp16) {
        let r = &mut self.rng;
        let p = self.pixel as u8;
        let base = 20000u16;
        let (x, n) = match self.c.pattern {
            Pattern::AllLinked => (
                QPos {
                    x: base,
                    y: base,
                    z: base,
                },
                QDir {
                    theta: 0x4000,
                    phi: 0x1000,
                },
            ),
            Pattern::AllRecords => (
                QPos {
                    x: (u32::from(p % 16) * 4000) as u16,
                    y: (u32::from(p / 16) * 4000) as u16,
                    z: r.random(),
                },
                QDir {
                    theta: r.random(),
                    phi: r.random(),
                },
            ),
            Pattern::Mixed => (
                QPos {
                    x: base + r.random_range(0..self.spread) as u16,
                    y: base + r.random_range(0..self.spread) as u16,
                    z: base + r.random_range(0..4) as u16,
                },
                QDir {
                    theta: 0x2000 + r.random_range(0..self.tilt),
                    phi: r.random_range(0..self.tilt),
                },
            ),
        };
        // A normal binary16 radius (the fallback is applied before the unit).
        let rad = Fp16::from_bits(r.random_range(0x1400..0x2c00));
        (p, x, n, rad)
    }
}

impl Stimulus for IrrCacheStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let h = self.h.clone();
        let cfg = self.c.cfg;
        h.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        h.cfg_enable_i.set(inp, self.c.enable as u64);
        h.cfg_eps_max_i.set(inp, cfg.eps_max_q16.into());
        h.cfg_kinv_i.set(inp, cfg.eps_kinv);
        self.idle_cycles += 1;
        let mut cleared = false;
        if cycle > RESET_CYCLES {
            let (qv, rr) = self.drove;
            if qv && h.q_ready_o.get(prev_out) == 1 {
                let (p, x, n, rad) = self.held.take().expect("a query was on offer");
                let uses = if self.c.enable {
                    ic_lookup(x, n, &self.records, &cfg)
                } else {
                    Vec::new()
                };
                for &(k, w) in &uses {
                    self.expect
                        .push_back((false, false, self.records[k].pixel, w.to_bits()));
                }
                self.expect.push_back((true, uses.is_empty(), 0, 0));
                if uses.is_empty() && self.c.enable && self.records.len() < 256 {
                    self.records.push(HwRecord {
                        pixel: p,
                        x,
                        n,
                        r: rad,
                    });
                }
                self.queries += 1;
                self.idle_cycles = 0;
            }
            if rr && h.out_valid_o.get(prev_out) == 1 {
                let last = h.out_last_o.get(prev_out) == 1;
                let fg = h.out_fg_o.get(prev_out) == 1;
                let got = if last {
                    (true, fg, 0, 0)
                } else {
                    (
                        false,
                        false,
                        h.out_rec_o.get(prev_out) as u8,
                        h.out_w_o.get(prev_out) as u16,
                    )
                };
                match self.expect.pop_front() {
                    Some(want) if want == got => {}
                    want => {
                        if self.wrong.len() < 8 {
                            self.wrong
                                .push(format!("cycle {cycle}: got {got:?}, expected {want:?}"));
                        }
                    }
                }
                self.outputs += 1;
                if last {
                    self.fg += u64::from(fg);
                } else {
                    self.links += 1;
                }
                self.idle_cycles = 0;
            }
        }
        // A clear is given when the unit is idle and everything of the tile has come out.
        let idle = cycle > RESET_CYCLES && h.q_ready_o.get(prev_out) == 1 && self.expect.is_empty();
        if self.clear_pending && idle && self.held.is_none() {
            h.clear_i.set(inp, 1);
            self.clear_pending = false;
            self.records.clear();
            cleared = true;
            self.spread = [8, 60, 300, 3000][self.rng.random_range(0..4)];
            self.tilt = [0x40, 0x400, 0x2000][self.rng.random_range(0..3)];
        } else {
            h.clear_i.set(inp, 0);
        }
        if cycle >= RESET_CYCLES
            && !cleared
            && !self.clear_pending
            && self.held.is_none()
            && self.tile < self.c.tiles
            && self.rng.random_range(0..4) != 0
        {
            let q = self.query();
            self.held = Some(q);
            self.pixel += 1;
            if self.pixel == self.c.pixels {
                self.pixel = 0;
                self.tile += 1;
                self.clear_pending = self.tile < self.c.tiles;
            }
        }
        let qv = cycle >= RESET_CYCLES && self.held.is_some();
        h.q_valid_i.set(inp, qv as u64);
        if let Some((p, x, n, rad)) = self.held {
            h.q_pixel_i.set(inp, p.into());
            h.q_x_i.set(inp, pack_pos(x));
            h.q_n_i.set(inp, pack_dir(n));
            h.q_r_i.set(inp, rad.to_bits().into());
        }
        let ready = cycle >= RESET_CYCLES && self.c.drain.next(&mut self.rng);
        h.out_ready_i.set(inp, ready as u64);
        self.drove = (qv, ready);
    }

    fn finished(&self) -> Option<String> {
        let total = u64::from(self.c.tiles) * u64::from(self.c.pixels);
        if self.queries == total && self.expect.is_empty() && self.held.is_none() {
            return Some(format!(
                "{} queries, {} links, {} final-gathering pixels",
                self.queries, self.links, self.fg
            ));
        }
        (self.idle_cycles > 20 * self.c.drain.max_stall + 10_000).then(|| {
            format!(
                "watchdog: no handshake for {} cycles ({} of {total} queries)",
                self.idle_cycles, self.queries
            )
        })
    }
}
