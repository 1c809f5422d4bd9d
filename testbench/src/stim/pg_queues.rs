//! Stimulus of `rtl/pm_pg_queues.sv` and `rtl/pm_pg_queues_legacy.sv` (cycle models
//! `pm_model::hw::pg_queues`, `pm_model::hw::pg_queues_legacy`; tests `tests/pg_queues.rs`,
//! `tests/pg_queues_legacy.rs`), driven through the model's port struct [`PgQueuesPorts`]:
//! random and adversarial final-gather and controller requests, or recorded request streams
//! (`render --record`) tile by tile, tile-end markers, and a job consumer with free / slow /
//! stalled phases. [`RefCheck`] checks a run's service order against the untimed reference of
//! the chapter's policy, `pm_model::gatherer::queues::HashedQueues` (docs/gatherer.md,
//! "Selector"); [`replay`] runs the model alone with both.

use super::common::{random_fg, random_req, HitPattern, Producer, ReadyPattern, RESET_CYCLES};
use super::photon_gatherer::Tile;
use crate::cosim::gatherer::read_tiles;
use crate::error::Error;
use crate::harness::lockstep::Stimulus;
use pm_model::catalog;
use pm_model::gatherer::hash::queue_of;
use pm_model::gatherer::queues::{HashedQueues, QueuePolicy, CAUSTIC_QUEUE, IS_RAVG_QUEUE};
use pm_model::hw::pg_queues::{mask_to, PgQueues, PgQueuesPorts, COUNT_W, PG_REQ_W, RC_FG_HIT_W};
use pm_model::num::QPos;
use pm_model::params::{Params, CIS_QUEUE_SLOTS, FG_QUEUES, QUEUE_SLOTS};
use pm_model::render::driver::{self, Quiet};
use pm_model::render::Numerics;
use pm_model::sim::{get_bits, CycleModel};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// Configuration of [`QueuesStim`].
#[derive(Clone, Debug)]
pub struct QueuesStimCfg {
    pub seed: u64,
    pub reorder: bool,
    pub pattern: HitPattern,
    /// Per-cycle chance (in 1/256) of offering a new final gather / controller request.
    pub fg_rate: u32,
    pub req_rate: u32,
    /// Mean final gathers between tile-end markers (0: none).
    pub tile_len: u32,
    /// Longest pause of the final-gather stream after a tile end (cycles, uniform).
    pub tile_gap: u64,
    pub drain: ReadyPattern,
    /// Recorded streams instead of random words: each tile's final gathers in order followed
    /// by a tile-end marker (`tile_len` is then ignored), and every tile's controller requests
    /// in order on the req port.
    pub recorded: Option<Arc<Vec<Tile>>>,
    /// From this cycle on, change the first refused final-gather word while it is on offer
    /// (a protocol violation the RTL's SVA must catch).
    pub violate_from: Option<u64>,
}

impl QueuesStimCfg {
    pub fn new(seed: u64) -> Self {
        QueuesStimCfg {
            seed,
            reorder: true,
            pattern: HitPattern::FewCells,
            fg_rate: 200,
            req_rate: 40,
            tile_len: 600,
            tile_gap: 800,
            drain: ReadyPattern::new(3000, 2),
            recorded: None,
            violate_from: None,
        }
    }
}

impl QueuesStimCfg {
    /// Long output stalls: the consumer stalls for up to 20 000 cycles at a time, so every
    /// queue fills to the brim and offers are held for thousands of cycles; long pauses of the
    /// final-gather stream after tile ends let the hash queues empty now and then, so that the
    /// controller's queues (served only then) are drained too.
    pub fn backpressure(seed: u64) -> Self {
        let mut cfg = QueuesStimCfg::new(seed);
        cfg.pattern = HitPattern::Spread;
        cfg.req_rate = 120;
        cfg.drain = ReadyPattern::new(20_000, 10);
        cfg.tile_len = 400;
        cfg.tile_gap = 60_000;
        cfg
    }

    /// The recorded request streams of a 32 x 32 packet render of `scenes/NAME` (4 tiles of
    /// 16 x 16, `render --record`), fed at full rate with short pauses at tile ends, and their
    /// number of requests.
    pub fn recorded(name: &str, seed: u64) -> (Self, usize) {
        let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenes")
            .join(name);
        let mut s = pm_model::scene::load(&scene).unwrap_or_else(|e| panic!("{e}"));
        s.set_image_size(32, 32);
        let dir = std::env::temp_dir().join(format!("pm_pgq_rec_{}_{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        driver::run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap_or_else(|e| panic!("{e}"));
        let tiles = read_tiles(&dir).unwrap_or_else(|e| panic!("{e}"));
        let _ = std::fs::remove_dir_all(&dir);
        assert!(tiles.len() >= 4, "{name}: {} tiles", tiles.len());
        let n: usize = tiles.iter().map(|t| t.fg.len() + t.req.len()).sum();
        let mut cfg = QueuesStimCfg::new(seed);
        cfg.recorded = Some(Arc::new(tiles));
        cfg.fg_rate = 256;
        cfg.req_rate = 128;
        cfg.tile_gap = 50;
        cfg.drain = ReadyPattern::new(2000, 2);
        (cfg, n)
    }
}

/// Traffic for `pm_pg_queues`.
pub struct QueuesStim {
    cfg: QueuesStimCfg,
    rng: Pcg64,
    p: PgQueuesPorts,
    fg: Producer,
    req: Producer,
    te: Producer,
    since_te: u32,
    pause: u64,
    /// Recorded mode: (tile, next fg word) and the next req word over all tiles.
    tile: usize,
    next_fg: usize,
    next_req: (usize, usize),
    /// Tile-end markers accepted.
    pub tile_ends: u64,
    /// The cycle at which the protocol violation was made, if it was.
    pub violated_at: Option<u64>,
}

impl QueuesStim {
    pub fn new(p: &PgQueuesPorts, cfg: QueuesStimCfg) -> Self {
        QueuesStim {
            rng: Pcg64::seed_from_u64(cfg.seed),
            p: p.clone(),
            fg: Producer::with_handles(p.fg_valid_i, p.fg_ready_o, Some(p.fg_i)),
            req: Producer::with_handles(p.req_valid_i, p.req_ready_o, Some(p.req_i)),
            te: Producer::with_handles(p.tile_end_valid_i, p.tile_end_ready_o, None),
            since_te: 0,
            pause: 0,
            tile: 0,
            next_fg: 0,
            next_req: (0, 0),
            tile_ends: 0,
            violated_at: None,
            cfg,
        }
    }

    /// Recorded mode: every word and marker has been offered and taken.
    pub fn recorded_done(&self) -> bool {
        self.cfg.recorded.as_ref().is_some_and(|t| {
            self.tile >= t.len()
                && self.next_req.0 >= t.len()
                && self.fg.idle()
                && self.req.idle()
                && self.te.idle()
        })
    }

    fn offer_random(&mut self) {
        let rng = &mut self.rng;
        if self.pause > 0 {
            self.pause -= 1;
        } else if self.fg.idle() && self.te.idle() {
            let end = self.cfg.tile_len > 0
                && self.since_te >= self.cfg.tile_len / 2
                && rng.random_range(0..self.cfg.tile_len) == 0;
            if end {
                self.te.offer(Vec::new());
                self.since_te = 0;
            } else if rng.random_range(0..256) < self.cfg.fg_rate {
                self.fg.offer(random_fg(rng, self.cfg.pattern));
                self.since_te += 1;
            }
        }
        if self.req.idle() && rng.random_range(0..256) < self.cfg.req_rate {
            self.req.offer(random_req(rng));
        }
    }

    fn offer_recorded(&mut self, tiles: &[Tile]) {
        let rng = &mut self.rng;
        if self.pause > 0 {
            self.pause -= 1;
        } else if self.fg.idle() && self.te.idle() && self.tile < tiles.len() {
            let t = &tiles[self.tile];
            if self.next_fg == t.fg.len() {
                self.te.offer(Vec::new());
                self.tile += 1;
                self.next_fg = 0;
            } else if rng.random_range(0..256) < self.cfg.fg_rate {
                self.fg.offer(t.fg[self.next_fg].clone());
                self.next_fg += 1;
            }
        }
        if self.req.idle() && rng.random_range(0..256) < self.cfg.req_rate {
            let (t, k) = &mut self.next_req;
            while *t < tiles.len() && *k == tiles[*t].req.len() {
                (*t, *k) = (*t + 1, 0);
            }
            if *t < tiles.len() {
                self.req.offer(tiles[*t].req[*k].clone());
                *k += 1;
            }
        }
    }
}

impl Stimulus for QueuesStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        self.p.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        self.p.cfg_reorder_i.set(inp, self.cfg.reorder as u64);
        if cycle > RESET_CYCLES {
            self.fg.observe(prev_out);
            self.req.observe(prev_out);
            let before = self.te.sent;
            self.te.observe(prev_out);
            if self.te.sent != before {
                self.tile_ends += 1;
                self.pause = self.rng.random_range(0..=self.cfg.tile_gap);
            }
        }
        if let Some(v) = self.cfg.violate_from {
            if cycle > v && self.violated_at.is_none() && self.fg.refused(prev_out) {
                self.fg.corrupt();
                self.violated_at = Some(cycle);
            }
        }
        if cycle >= RESET_CYCLES {
            match self.cfg.recorded.clone() {
                Some(t) => self.offer_recorded(&t),
                None => self.offer_random(),
            }
        }
        self.fg.drive(inp);
        self.req.drive(inp);
        self.te.drive(inp);
        let r = cycle >= RESET_CYCLES && self.cfg.drain.next(&mut self.rng);
        self.p.job_ready_i.set(inp, r as u64);
    }
}

/// The independent check of one run's service order: the reference queues (plain queues of
/// request ids, no pointers, arrays or prefetch), told each cycle's handshakes of the cycle
/// model, predict every ready, every fill, every offer (one bubble per selection) and every job,
/// request by request.
pub struct RefCheck {
    /// The reference queues.
    pub r: HashedQueues,
    p: PgQueuesPorts,
    reorder: bool,
    /// Bit offset of `y` in rc_fg_hit and of the type code in pg_req, from the catalogue.
    y_off: usize,
    type_off: usize,
    /// The word and tile of every request id.
    words: Vec<(Vec<u32>, u64)>,
    /// Legacy policy: a tile end is being flushed.
    flushing: bool,
    /// Requests held per tile (final gathers).
    held_per_tile: BTreeMap<u64, u64>,
    tile: u64,
    /// What the run exercised so far.
    pub cov: Coverage,
}

/// What a run exercised.
#[derive(Clone, Debug, Default)]
pub struct Coverage {
    pub cycles: u64,
    pub jobs: [u64; 3],
    /// Largest fill of any hash queue.
    pub max_fill: usize,
    /// Largest fill of the caustic / IS/Ravg queues.
    pub max_cis_fill: usize,
    pub tile_ends: u64,
    pub flush_cycles: u64,
    pub selections: u64,
    pub tied_selections: u64,
    /// Offers refused because the target queue was full.
    pub full_refusals: u64,
    /// Final gathers accepted while a request of an earlier tile was still queued.
    pub overlapping_pushes: u64,
    /// Cycles in which the bypass register supplied the offered head.
    pub bypass_cycles: u64,
    /// Caustic or IS/Ravg jobs taken while a hash queue held a request (drain until empty).
    pub cis_jobs_with_fg_waiting: u64,
    /// Longest run of cycles with a job offered and refused (output backpressure).
    pub longest_refusal: u64,
}

impl RefCheck {
    pub fn new(p: &PgQueuesPorts, policy: QueuePolicy, reorder: bool) -> Self {
        let params = Params::HARDWARE;
        let hit = catalog::find(&params, "rc_fg_hit").unwrap();
        let req = catalog::buses(&params)
            .into_iter()
            .find(|b| b.name == "pg_req")
            .unwrap();
        RefCheck {
            r: HashedQueues::with_policy(QUEUE_SLOTS, CIS_QUEUE_SLOTS, policy),
            p: p.clone(),
            reorder,
            y_off: hit.field("y").unwrap().offset,
            type_off: req.type_offset,
            words: Vec::new(),
            flushing: false,
            held_per_tile: BTreeMap::new(),
            tile: 0,
            cov: Coverage::default(),
        }
    }

    fn fg_queue(&self, w: &[u32]) -> usize {
        if !self.reorder {
            return 0;
        }
        let c = |k: usize| get_bits(w, self.y_off + 16 * k, 16) as u16;
        queue_of(QPos {
            x: c(0),
            y: c(1),
            z: c(2),
        })
    }

    fn req_queue(&self, w: &[u32]) -> usize {
        if get_bits(w, self.type_off, 1) == 1 {
            IS_RAVG_QUEUE
        } else {
            CAUSTIC_QUEUE
        }
    }

    fn kind_of(q: usize) -> u64 {
        match q {
            CAUSTIC_QUEUE => 1,
            IS_RAVG_QUEUE => 2,
            _ => 0,
        }
    }

    /// One cycle's inputs and outputs (sampled before the edge).
    pub fn cycle(
        &mut self,
        c: u64,
        inp: &[u32],
        out: &[u32],
        refusal: &mut u64,
    ) -> Result<(), Error> {
        let p = self.p.clone();
        if !p.rst_ni.bit(inp) {
            return Ok(());
        }
        self.cov.cycles += 1;
        let err = |msg: String| Err(Error::Reference { cycle: c, msg });
        // Readies and the offer, from the state before this cycle's events.
        let (fg_v, fg_r) = (p.fg_valid_i.bit(inp), p.fg_ready_o.bit(out));
        let fg_w = p.fg_i.words(inp).to_vec();
        let fg_q = self.fg_queue(&fg_w);
        if fg_v {
            let want = !self.flushing && self.r.has_room(fg_q);
            if fg_r != want {
                return err(format!(
                    "fg_ready_o {fg_r}, reference {want} (queue {fg_q})"
                ));
            }
            if !self.r.has_room(fg_q) {
                self.cov.full_refusals += 1;
            }
        }
        let (rq_v, rq_r) = (p.req_valid_i.bit(inp), p.req_ready_o.bit(out));
        let rq_w = p.req_i.words(inp).to_vec();
        let rq_q = self.req_queue(&rq_w);
        if rq_v {
            let want = self.r.has_room(rq_q);
            if rq_r != want {
                return err(format!(
                    "req_ready_o {rq_r}, reference {want} (queue {rq_q})"
                ));
            }
            if !want {
                self.cov.full_refusals += 1;
            }
        }
        let (te_v, te_r) = (p.tile_end_valid_i.bit(inp), p.tile_end_ready_o.bit(out));
        let te_want = !self.r.policy().tile_flush || (self.flushing && !self.r.fg_held());
        if te_r != te_want {
            return err(format!("tile_end_ready_o {te_r}, reference {te_want}"));
        }
        // counts_o shows the fills before this cycle's events.
        let w = p.counts_o.words(out);
        for q in 0..FG_QUEUES + 2 {
            let n = get_bits(w, q * COUNT_W, COUNT_W) as usize;
            if n != self.r.len(q) {
                return err(format!("queue {q} holds {n}, reference {}", self.r.len(q)));
            }
            if q < FG_QUEUES {
                self.cov.max_fill = self.cov.max_fill.max(n);
            } else {
                self.cov.max_cis_fill = self.cov.max_cis_fill.max(n);
            }
        }
        let jv = p.job_valid_o.bit(out);
        if jv != self.r.offers() {
            return err(format!(
                "job_valid_o {jv}, reference {} (selected {:?})",
                self.r.offers(),
                self.r.selected()
            ));
        }
        if jv {
            // The offer is the head of the reference's selected queue, whether or not it is
            // taken in this cycle.
            let q = self.r.selected().unwrap();
            let k = p.job_kind_o.get(out);
            if k != Self::kind_of(q) {
                return err(format!("job_kind_o {k}, reference queue {q}"));
            }
            let id = self.r.front(q).unwrap();
            let got = p.job_bits_o.words(out);
            if got != &self.words[id].0[..] {
                return err(format!(
                    "job_bits_o {got:08x?} is not request {id}, the head of queue {q}: {:08x?}",
                    self.words[id].0
                ));
            }
        }
        // The job taken in this cycle.
        if jv && p.job_ready_i.bit(inp) {
            *refusal = 0;
            let fg_waiting = self.r.fg_held();
            let Some((q, id)) = self.r.serve() else {
                return err("a job was taken while the reference holds none".into());
            };
            let tile = &self.words[id].1;
            self.cov.jobs[Self::kind_of(q) as usize] += 1;
            if q < FG_QUEUES {
                *self.held_per_tile.get_mut(tile).unwrap() -= 1;
            } else if fg_waiting {
                self.cov.cis_jobs_with_fg_waiting += 1;
            }
        } else if jv {
            *refusal += 1;
            self.cov.longest_refusal = self.cov.longest_refusal.max(*refusal);
        }
        // Pushes.
        if fg_v && fg_r {
            let id = self.words.len();
            let mut w = fg_w;
            mask_to(&mut w, RC_FG_HIT_W);
            w.resize(p.job_bits_o.words(out).len(), 0);
            self.words.push((w, self.tile));
            if !self.r.try_push(id, fg_q) {
                return err(format!(
                    "the model took a final gather into full queue {fg_q}"
                ));
            }
            if self.held_per_tile.range(..self.tile).any(|(_, &n)| n > 0) {
                self.cov.overlapping_pushes += 1;
            }
            *self.held_per_tile.entry(self.tile).or_default() += 1;
        }
        if rq_v && rq_r {
            let id = self.words.len();
            let mut w = rq_w;
            mask_to(&mut w, PG_REQ_W);
            self.words.push((w, self.tile));
            if !self.r.try_push(id, rq_q) {
                return err(format!("the model took a request into full queue {rq_q}"));
            }
        }
        // Tile end (with TileFlush: the flush starts the cycle after the marker is offered
        // and ends with its handshake).
        if te_v && te_r {
            self.cov.tile_ends += 1;
            self.tile += 1;
        }
        if self.r.policy().tile_flush {
            if self.flushing {
                self.cov.flush_cycles += 1;
            }
            if !self.flushing && te_v {
                self.flushing = true;
            } else if self.flushing && te_v && te_r {
                self.flushing = false;
            }
        }
        self.r.settle();
        let s = self.r.stats();
        self.cov.selections = s.selections;
        self.cov.tied_selections = s.tied_selections;
        Ok(())
    }
}

/// Run the model alone (faithful or mutated) with the stimulus and the reference check; the
/// coverage, or the first disagreement with the reference (`cycle N: ...`).
pub fn replay(m: &mut PgQueues, cfg: QueuesStimCfg, cycles: u64) -> Result<Coverage, Error> {
    let p = m.p.clone();
    let reorder = cfg.reorder;
    let recorded = cfg.recorded.is_some();
    let mut stim = QueuesStim::new(&p, cfg);
    let mut chk = RefCheck::new(&p, m.policy(), reorder);
    let (mut inp, mut out, mut prev) = (
        vec![0; p.map.in_words()],
        vec![0; p.map.out_words()],
        vec![0; p.map.out_words()],
    );
    let mut refusal = 0;
    for c in 0..cycles {
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        if m.regs().3 || m.regs().4 {
            chk.cov.bypass_cycles += p.job_valid_o.get(&out);
        }
        chk.cycle(c, &inp, &out, &mut refusal)?;
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
        if recorded && stim.recorded_done() && chk.r.held() == 0 {
            break;
        }
    }
    if recorded && !stim.recorded_done() {
        return Err(Error::Stuck {
            what: "the recorded streams",
            cycles,
        });
    }
    Ok(chk.cov)
}
