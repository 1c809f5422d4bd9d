//! Stimulus of `rtl/pm_pg_queues.sv` and `rtl/pm_pg_queues_legacy.sv` (cycle model
//! `pm_model::hw::pg_queues`, test `tests/pg_queues.rs`), driven through the model's port
//! struct [`PgQueuesPorts`]: random and adversarial final-gather and controller requests, or
//! recorded request streams (`render --record`) tile by tile, tile-end markers, and a job
//! consumer with free / slow / stalled phases.

use super::common::{random_fg, random_req, HitPattern, Producer, ReadyPattern, RESET_CYCLES};
use super::photon_gatherer::Tile;
use crate::harness::lockstep::Stimulus;
use pm_model::hw::pg_queues::PgQueuesPorts;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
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
