//! Stimulus, memory and scoreboard for the whole photon gatherer (`pm_photon_gatherer`): per-tile
//! request streams (recorded or synthetic) fed through valid/ready with a tile-end marker after
//! each tile, the photon-map DRAM model (`pm_model::gatherer::memory::Dram`: latency, bandwidth,
//! optional stalls) behind the tagged line port, result backpressure, a
//! scoreboard that checks every result against an oracle (conservation: no lost or duplicated
//! request; values), per-tile figures, and a watchdog that stops a run without progress and
//! describes the stuck state from the top's observability outputs.

use crate::harness::lockstep::Stimulus;
use crate::stim::common::{Producer, ReadyPattern, RESET_CYCLES};
use pm_model::gatherer::memory::{Dram, DramConfig, DramStalls, DramStats};
use pm_model::hw::pg_queues::{JobKind, COUNT_W, JOB_WORDS};
use pm_model::hw::photon_gatherer::GathererPorts;
use pm_model::params::{CACHE_LINE_BYTES, FG_QUEUES};
use pm_model::sim::{get_bits, PortMap};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::cell::RefCell;
use std::collections::{HashMap, VecDeque};
use std::rc::Rc;

/// One tile's inputs: final-gather hits (Table 7.3) and controller requests (Table 7.4 bus),
/// each word zero-extended to [`JOB_WORDS`] words.
#[derive(Clone, Debug, Default)]
pub struct Tile {
    pub fg: Vec<Vec<u32>>,
    pub req: Vec<Vec<u32>>,
}

/// The expected result (pg_res bus words) of a job.
pub type Oracle = dyn Fn(JobKind, &[u32]) -> Vec<u32>;
/// Fills a line buffer for a line byte address.
pub type Image = dyn Fn(u32, &mut [u32]);

/// Configuration of [`GathererStim`].
#[derive(Clone, Debug)]
pub struct GathererCfg {
    pub seed: u64,
    pub reorder: bool,
    pub res_ready: ReadyPattern,
    /// The memory behind the cache (its seed is derived from `seed`).
    pub mem: DramConfig,
    /// Cycles without any handshake (and no memory access pending) before the watchdog stops.
    pub watchdog: u64,
    /// `cfg_i` words (pg_cfg_t); zeros for the test double.
    pub pg_cfg: Vec<u32>,
}

impl GathererCfg {
    /// Occasional long memory stalls: with probability `p` a read waits up to `max` extra
    /// cycles, and `ready` is low a tenth of the time.
    pub fn with_stalls(mut self, p: f64, max: u64) -> Self {
        self.mem.stalls = Some(DramStalls {
            ready_p: 0.9,
            jitter: 20,
            long_p: p,
            long_max: max,
        });
        self
    }

    pub fn new(seed: u64) -> Self {
        GathererCfg {
            seed,
            reorder: true,
            res_ready: ReadyPattern::new(500, 1),
            mem: DramConfig {
                seed: seed ^ 0x0d7a_3c11,
                ..DramConfig::default()
            },
            watchdog: 20_000,
            pg_cfg: Vec::new(),
        }
    }
}

/// Figures of one tile.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct TileFig {
    pub tile: usize,
    pub fg: usize,
    pub req: usize,
    pub first_cycle: u64,
    pub last_result: u64,
    pub hits: u64,
    pub misses: u64,
    pub bytes: u64,
    pub occupancy_sum: u64,
    pub occupancy_max: u64,
    pub cycles_sampled: u64,
}

/// What a run established (shared with the caller through `Rc<RefCell<_>>`, since the harness
/// owns the stimulus).
#[derive(Debug, Default)]
pub struct Scoreboard {
    /// Expected results not yet seen, by value, with the tile of each.
    pending: HashMap<Vec<u32>, VecDeque<usize>>,
    pub outstanding: usize,
    pub accepted: u64,
    pub results: u64,
    /// Every result in arrival order (for the reorder-vs-FIFO identity check).
    pub seen: Vec<Vec<u32>>,
    pub errors: Vec<String>,
    pub tiles: Vec<TileFig>,
    pub stuck: Option<String>,
    pub done_cycle: Option<u64>,
    /// The memory's counters at the end of the run.
    pub mem: DramStats,
}

impl Scoreboard {
    fn expect(&mut self, r: Vec<u32>, tile: usize) {
        self.pending.entry(r).or_default().push_back(tile);
        self.outstanding += 1;
        self.accepted += 1;
    }

    fn got(&mut self, r: &[u32], cycle: u64) -> Option<usize> {
        self.results += 1;
        self.seen.push(r.to_vec());
        match self.pending.get_mut(r) {
            Some(q) if !q.is_empty() => {
                let t = q.pop_front();
                if q.is_empty() {
                    self.pending.remove(r);
                }
                self.outstanding -= 1;
                t
            }
            _ => {
                let hex: String = r.iter().rev().map(|w| format!("{w:08x}")).collect();
                self.errors.push(format!(
                    "cycle {cycle}: result not expected (lost, duplicated or wrong): {hex}"
                ));
                None
            }
        }
    }
}

/// Drives `pm_photon_gatherer` with `tiles`.
pub struct GathererStim {
    cfg: GathererCfg,
    rng: Pcg64,
    h: GathererPorts,
    tiles: Rc<Vec<Tile>>,
    oracle: Rc<Oracle>,
    image: Rc<Image>,
    pub board: Rc<RefCell<Scoreboard>>,
    fg: Producer,
    req: Producer,
    te: Producer,
    tile: usize,
    next_fg: usize,
    next_req: usize,
    mem: Dram,
    res_ready_now: bool,
    last_progress: u64,
    counters_at_tile: (u64, u64, u64),
    finished: Option<String>,
}

impl GathererStim {
    pub fn new(
        ports: &PortMap,
        cfg: GathererCfg,
        tiles: Rc<Vec<Tile>>,
        oracle: Rc<Oracle>,
        image: Rc<Image>,
    ) -> Self {
        let mem = Dram::new(cfg.mem).expect("memory configuration");
        let board = Scoreboard {
            tiles: tiles
                .iter()
                .enumerate()
                .map(|(k, t)| TileFig {
                    tile: k,
                    fg: t.fg.len(),
                    req: t.req.len(),
                    ..TileFig::default()
                })
                .collect(),
            ..Scoreboard::default()
        };
        GathererStim {
            rng: Pcg64::seed_from_u64(cfg.seed),
            h: GathererPorts::bind(ports),
            fg: Producer::new(ports, "fg_valid_i", "fg_ready_o", Some("fg_i")),
            req: Producer::new(ports, "req_valid_i", "req_ready_o", Some("req_i")),
            te: Producer::new(ports, "tile_end_valid_i", "tile_end_ready_o", None),
            tiles,
            oracle,
            image,
            board: Rc::new(RefCell::new(board)),
            tile: 0,
            next_fg: 0,
            next_req: 0,
            mem,
            res_ready_now: false,
            last_progress: 0,
            counters_at_tile: (0, 0, 0),
            finished: None,
            cfg,
        }
    }

    /// The stuck state as the outputs show it.
    fn stuck_report(&self, cycle: u64, out: &[u32]) -> String {
        let h = &self.h;
        let w = h.counts_o.words(out);
        let fills: Vec<String> = (0..FG_QUEUES + 2)
            .map(|k| get_bits(w, k * COUNT_W, COUNT_W).to_string())
            .collect();
        let b = self.board.borrow();
        format!(
            "watchdog: no progress for {} cycles at cycle {cycle}\n  queue fills [{}] (0..16 \
             hashed, 17 caustic, 18 IS/Ravg)\n  selector: valid {} queue {}, flush {}\n  \
             processors busy {:#06b}, cache MSHRs in use {}\n  memory reads pending {}, results \
             outstanding {}, tile {} (fg {}/{}, req {}/{})",
            cycle - self.last_progress,
            fills.join(" "),
            h.sel_valid_o.get(out),
            h.sel_o.get(out),
            h.flush_o.get(out),
            h.proc_busy_o.get(out),
            h.cache_mshrs_o.get(out),
            self.mem.outstanding(),
            b.outstanding,
            self.tile,
            self.next_fg,
            self.tiles.get(self.tile).map_or(0, |t| t.fg.len()),
            self.next_req,
            self.tiles.get(self.tile).map_or(0, |t| t.req.len()),
        )
    }

    fn sample_counters(&self, out: &[u32]) -> (u64, u64, u64) {
        (
            self.h.hits_o.get(out),
            self.h.misses_o.get(out),
            self.h.bytes_o.get(out),
        )
    }
}

fn kind_of_req(w: &[u32]) -> JobKind {
    if w[0] >> 1 & 1 == 1 {
        JobKind::IsRavg
    } else {
        JobKind::Caustic
    }
}

impl Stimulus for GathererStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let live = cycle >= RESET_CYCLES;
        self.h.rst_ni.set(inp, live as u64);
        self.h.cfg_reorder_i.set(inp, self.cfg.reorder as u64);
        let cw = self.h.cfg_i.words_mut(inp);
        let n = cw.len().min(self.cfg.pg_cfg.len());
        cw[..n].copy_from_slice(&self.cfg.pg_cfg[..n]);
        if cycle > RESET_CYCLES {
            let mut progress = false;
            // Handshakes of the previous cycle.
            let (fs, rs, ts) = (self.fg.sent, self.req.sent, self.te.sent);
            self.fg.observe(prev_out);
            self.req.observe(prev_out);
            self.te.observe(prev_out);
            if self.fg.sent != fs {
                let t = &self.tiles[self.tile];
                let w = &t.fg[self.next_fg - 1];
                let r = (self.oracle)(JobKind::FinalGather, w);
                self.board.borrow_mut().expect(r, self.tile);
                progress = true;
            }
            if self.req.sent != rs {
                let t = &self.tiles[self.tile];
                let w = &t.req[self.next_req - 1];
                let r = (self.oracle)(kind_of_req(w), w);
                self.board.borrow_mut().expect(r, self.tile);
                progress = true;
            }
            if self.te.sent != ts {
                progress = true;
                let c = self.sample_counters(prev_out);
                let mut b = self.board.borrow_mut();
                let f = &mut b.tiles[self.tile];
                f.hits = c.0.wrapping_sub(self.counters_at_tile.0) & 0xffff_ffff;
                f.misses = c.1.wrapping_sub(self.counters_at_tile.1) & 0xffff_ffff;
                f.bytes = c.2.wrapping_sub(self.counters_at_tile.2) & 0xffff_ffff;
                drop(b);
                self.counters_at_tile = c;
                self.tile += 1;
                self.next_fg = 0;
                self.next_req = 0;
                if self.tile < self.tiles.len() {
                    self.board.borrow_mut().tiles[self.tile].first_cycle = cycle;
                }
            }
            if self.h.res_valid_o.get(prev_out) != 0 && self.res_ready_now {
                let r = self.h.res_o.words(prev_out).to_vec();
                let mut b = self.board.borrow_mut();
                if let Some(t) = b.got(&r, cycle - 1) {
                    b.tiles[t].last_result = cycle - 1;
                }
                progress = true;
            }
            let before = self.mem.stats().requests;
            self.mem.observe(
                cycle - 1,
                self.h.mem_req_valid_o.bit(prev_out),
                self.h.mem_req_addr_o.get(prev_out) as u32,
                self.h.mem_req_id_o.get(prev_out) as u32,
            );
            if self.mem.stats().requests != before || self.mem.outstanding() > 0 {
                progress = true;
            }
            // Occupancy.
            if self.tile < self.tiles.len() {
                let w = self.h.counts_o.words(prev_out);
                let occ: u64 = (0..FG_QUEUES + 2)
                    .map(|k| get_bits(w, k * COUNT_W, COUNT_W))
                    .sum();
                let mut b = self.board.borrow_mut();
                let f = &mut b.tiles[self.tile];
                f.occupancy_sum += occ;
                f.occupancy_max = f.occupancy_max.max(occ);
                f.cycles_sampled += 1;
            }
            if progress {
                self.last_progress = cycle;
            }
            let (err, all_done) = {
                let b = self.board.borrow();
                (
                    b.errors.first().cloned(),
                    self.tile >= self.tiles.len() && b.outstanding == 0,
                )
            };
            if let Some(e) = err {
                self.finished = Some(format!("scoreboard: {e}"));
            } else if all_done {
                self.finished = Some("done".into());
                let mut b = self.board.borrow_mut();
                b.done_cycle = Some(cycle);
                b.mem = self.mem.stats();
            } else if cycle - self.last_progress > self.cfg.watchdog {
                let s = self.stuck_report(cycle, prev_out);
                self.board.borrow_mut().stuck = Some(s.clone());
                self.finished = Some(s);
            }
        }
        // New offers: this tile's final gathers in order, its requests in order, then the
        // tile-end marker once both streams are in.
        if live && self.tile < self.tiles.len() {
            let t = &self.tiles[self.tile];
            if self.fg.idle() && self.te.idle() && self.next_fg < t.fg.len() {
                self.fg.offer(t.fg[self.next_fg].clone());
                self.next_fg += 1;
            }
            if self.req.idle() && self.next_req < t.req.len() {
                self.req.offer(t.req[self.next_req].clone());
                self.next_req += 1;
            }
            if self.fg.idle()
                && self.req.idle()
                && self.te.idle()
                && self.next_fg == t.fg.len()
                && self.next_req == t.req.len()
            {
                self.te.offer(Vec::new());
            }
        }
        self.fg.drive(inp);
        self.req.drive(inp);
        self.te.drive(inp);
        // Memory.
        let d = if live {
            self.mem.drive(cycle)
        } else {
            Default::default()
        };
        self.h.mem_req_ready_i.set(inp, d.req_ready as u64);
        self.h.mem_rsp_valid_i.set(inp, d.rsp.is_some() as u64);
        self.h
            .mem_rsp_id_i
            .set(inp, d.rsp.map_or(0, |r| r.0) as u64);
        let words = self.h.mem_rsp_data_i.words_mut(inp);
        match d.rsp {
            Some((_, a)) => (self.image)(a, words),
            None => words.iter_mut().for_each(|w| *w = 0),
        }
        self.res_ready_now = live && self.cfg.res_ready.next(&mut self.rng);
        self.h.res_ready_i.set(inp, self.res_ready_now as u64);
    }

    /// The tile whose requests are being sent.
    fn tile(&self) -> Option<u64> {
        Some(self.tile as u64)
    }

    fn finished(&self) -> Option<String> {
        self.finished.clone()
    }
}

/// Zero-extend a packet word to a job word.
pub fn job_word(mut w: Vec<u32>) -> Vec<u32> {
    w.resize(JOB_WORDS, 0);
    w
}

/// Line words of the gatherer's memory port.
pub const LINE_WORDS: usize = CACHE_LINE_BYTES / 4;

/// Synthetic memory contents: the word at byte address `a`.
pub use crate::stim::common::mem_word;

/// Synthetic tiles: `fg` final gathers and `req` controller requests per tile.
pub fn synthetic_tiles(
    seed: u64,
    tiles: usize,
    fg: usize,
    req: usize,
    pattern: crate::stim::common::HitPattern,
) -> Vec<Tile> {
    let mut rng = Pcg64::seed_from_u64(seed);
    (0..tiles)
        .map(|_| Tile {
            fg: (0..fg)
                .map(|_| crate::stim::common::random_fg(&mut rng, pattern))
                .collect(),
            req: (0..req)
                .map(|_| crate::stim::common::random_req(&mut rng))
                .collect(),
        })
        .collect()
}

/// The synthetic image: line `a` holds `mem_word(a + 4 k)`.
pub fn synthetic_image() -> Rc<Image> {
    Rc::new(|a: u32, w: &mut [u32]| {
        for (k, x) in w.iter_mut().enumerate() {
            *x = mem_word(a + 4 * k as u32);
        }
    })
}

/// The processor test double's answers over the synthetic image.
pub fn double_oracle() -> Rc<Oracle> {
    Rc::new(|kind: JobKind, bits: &[u32]| {
        let rec = |a: u32| [0, 1, 2, 3].map(|k| mem_word(a + 4 * k));
        pm_model::hw::pg_proc_double::double_answer(kind, bits, &rec).to_vec()
    })
}

/// Everything a run with the real photon processors needs: `cfg_i`, the photon-map memory as
/// lines, and the functional gatherer as the oracle (`Gatherer::fg/caustic/is_ravg`, bit for
/// bit).
pub struct RealSetup {
    pub pg_cfg: Vec<u32>,
    pub image: Rc<Image>,
    pub oracle: Rc<Oracle>,
    /// The functional gatherer's work for every request the oracle answered so far (records
    /// examined: the compute floor's numerator).
    pub work: Rc<std::cell::RefCell<pm_model::gatherer::functional::GatherStats>>,
}

fn packet_words(bits: &pm_model::packet::PacketBits, n: usize) -> Vec<u32> {
    let mut w = vec![0u32; n.div_ceil(32)];
    for (i, b) in bits.iter().by_vals().enumerate().take(n) {
        if b {
            w[i / 32] |= 1 << (i % 32);
        }
    }
    w
}

/// The real-processor setup for map images `global` and `caustic` (as recorded by `pmsim render
/// --record`) and the scene's `k` and maximum radius. The images are leaked: a setup lives for
/// the program.
pub fn real_setup(
    global: Vec<u8>,
    caustic: Option<Vec<u8>>,
    k: usize,
    max_radius: f64,
) -> anyhow::Result<RealSetup> {
    use pm_model::controller::packets::GatherRequest;
    use pm_model::gatherer::config::PgConfig;
    use pm_model::gatherer::functional::{GatherStats, Gatherer, ImageMap};
    use pm_model::gatherer::memory::RecordMemory;
    use pm_model::gatherer::packets::GatherResult;
    use pm_model::packet::{decode, Family};
    use pm_model::params::Params;
    use pm_model::photon_map::MapView;
    use pm_model::ray_caster::packets::FgHit;

    let global: &'static [u8] = Box::leak(global.into_boxed_slice());
    let caustic: Option<&'static [u8]> = caustic.map(|c| &*Box::leak(c.into_boxed_slice()));
    let (unified, cbase) = RecordMemory::unified(global, caustic);
    let parse = |b: &'static [u8]| -> anyhow::Result<ImageMap<'static>> {
        let v = MapView::parse(b).map_err(pm_model::Error::from)?;
        Ok(ImageMap::new(v, k, max_radius).map_err(pm_model::Error::from)?)
    };
    let gm = parse(global)?;
    let cm = caustic.map(parse).transpose()?;
    let cfg = PgConfig::from_maps(&gm, cm.as_ref(), cbase).map_err(pm_model::Error::from)?;
    let g = Gatherer {
        global: gm,
        caustic: cm,
        params: Params::HARDWARE,
    };
    let p = Params::HARDWARE;
    let res_w = pm_model::hw::pg_processor::PG_RES_W;
    let work = Rc::new(RefCell::new(GatherStats::default()));
    let w2 = work.clone();
    let oracle = move |kind: JobKind, bits: &[u32]| -> Vec<u32> {
        use bitvec::prelude::*;
        let mut st = GatherStats::default();
        let v = bits.view_bits::<Lsb0>();
        let r = match kind {
            JobKind::FinalGather => {
                let hit: FgHit = decode(&v[..pm_model::hw::pg_queues::RC_FG_HIT_W], &p)
                    .expect("a recorded rc_fg_hit decodes");
                GatherResult::FinalGather(g.fg(&hit, &mut st))
            }
            _ => match GatherRequest::decode(&v[..pm_model::hw::pg_queues::PG_REQ_W], &p)
                .expect("a recorded pg_req decodes")
            {
                GatherRequest::Caustic(c) => GatherResult::Caustic(g.caustic(&c, &mut st)),
                GatherRequest::IsRavg(q) => GatherResult::IsRavg(g.is_ravg(&q, &mut st)),
            },
        };
        w2.borrow_mut().add(&st);
        packet_words(&r.encode(&p).expect("results encode"), res_w)
    };
    let image = move |a: u32, w: &mut [u32]| {
        for (k, x) in w.iter_mut().enumerate() {
            let at = a as usize + 4 * k;
            *x = (0..4).fold(0u32, |acc, i| {
                acc | u32::from(unified.get(at + i).copied().unwrap_or(0)) << (8 * i)
            });
        }
    };
    Ok(RealSetup {
        pg_cfg: cfg.to_words(),
        image: Rc::new(image),
        oracle: Rc::new(oracle),
        work,
    })
}
