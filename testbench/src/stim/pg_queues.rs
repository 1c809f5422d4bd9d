//! Stimulus of `rtl/pm_pg_queues.sv` (cycle model `pm_model::hw::pg_queues`, test
//! `tests/pg_queues.rs`): random and adversarial final-gather and controller requests, tile
//! ends, and a job consumer with free / slow / stalled phases.

use super::common::{random_fg, random_req, HitPattern, Producer, ReadyPattern, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use pm_model::sim::{PortHandle, PortMap};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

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
            violate_from: None,
            drain: ReadyPattern::new(3000, 2),
        }
    }
}

/// Traffic for `pm_pg_queues`.
pub struct QueuesStim {
    cfg: QueuesStimCfg,
    rng: Pcg64,
    rst_ni: PortHandle,
    reorder: PortHandle,
    job_ready: PortHandle,
    fg: Producer,
    req: Producer,
    te: Producer,
    since_te: u32,
    pause: u64,
    /// Tile-end markers accepted.
    pub tile_ends: u64,
    /// The cycle at which the protocol violation was made, if it was.
    pub violated_at: Option<u64>,
}

impl QueuesStim {
    pub fn new(ports: &PortMap, cfg: QueuesStimCfg) -> Self {
        QueuesStim {
            rng: Pcg64::seed_from_u64(cfg.seed),
            rst_ni: ports.handle("rst_ni"),
            reorder: ports.handle("cfg_reorder_i"),
            job_ready: ports.handle("job_ready_i"),
            fg: Producer::new(ports, "fg_valid_i", "fg_ready_o", Some("fg_i")),
            req: Producer::new(ports, "req_valid_i", "req_ready_o", Some("req_i")),
            te: Producer::new(ports, "tile_end_valid_i", "tile_end_ready_o", None),
            since_te: 0,
            pause: 0,
            tile_ends: 0,
            violated_at: None,
            cfg,
        }
    }
}

impl Stimulus for QueuesStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        self.rst_ni.set(inp, (cycle >= RESET_CYCLES) as u64);
        self.reorder.set(inp, self.cfg.reorder as u64);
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
        self.fg.drive(inp);
        self.req.drive(inp);
        self.te.drive(inp);
        let r = cycle >= RESET_CYCLES && self.cfg.drain.next(&mut self.rng);
        self.job_ready.set(inp, r as u64);
    }
}
