//! Random and adversarial stimuli for the photon gatherer's blocks (`pm_pg_queues`,
//! `pm_pg_cache`): valid/ready producers that hold an offer until it is taken, consumers with
//! free / slow / stalled phases, and address patterns that aim at one hash queue or one cache set.

use crate::lockstep::Stimulus;
use pm_model::gatherer::queues::{JOB_WORDS, PG_REQ_W, RC_FG_HIT_W};
use pm_model::params::HASH_SHIFT;
use pm_model::sim::{set_bits, PortHandle, PortMap};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Cycles with the reset held at the start of a run.
pub const RESET_CYCLES: u64 = 3;

/// A valid/ready producer: holds its word until the handshake completes.
#[derive(Clone, Debug)]
pub struct Producer {
    valid: PortHandle,
    ready: PortHandle,
    data: Option<PortHandle>,
    held: Option<Vec<u32>>,
    /// Transfers completed.
    pub sent: u64,
}

impl Producer {
    pub fn new(ports: &PortMap, valid: &str, ready: &str, data: Option<&str>) -> Self {
        Producer {
            valid: ports.handle(valid),
            ready: ports.handle(ready),
            data: data.map(|d| ports.handle(d)),
            held: None,
            sent: 0,
        }
    }

    /// Account for the previous cycle's handshake.
    pub fn observe(&mut self, prev_out: &[u32]) {
        if self.held.is_some() && self.ready.get(prev_out) != 0 {
            self.held = None;
            self.sent += 1;
        }
    }

    /// Nothing is being offered (a new word may be offered).
    pub fn idle(&self) -> bool {
        self.held.is_none()
    }

    pub fn offer(&mut self, w: Vec<u32>) {
        debug_assert!(self.held.is_none());
        self.held = Some(w);
    }

    /// Drive the ports (data kept when idle, as a real producer might).
    pub fn drive(&self, inp: &mut [u32]) {
        self.valid.set(inp, self.held.is_some() as u64);
        if let (Some(d), Some(w)) = (self.data, &self.held) {
            d.words_mut(inp).copy_from_slice(w);
        }
    }
}

/// A consumer's `ready` in phases.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Free,
    Slow,
    Stall,
}

/// Phases of a ready signal: long stalls (up to `max_stall` cycles) between free and slow runs.
#[derive(Clone, Debug)]
pub struct ReadyPattern {
    phase: Phase,
    left: u64,
    pub max_stall: u64,
    pub stall_weight: u32,
}

impl ReadyPattern {
    pub fn new(max_stall: u64, stall_weight: u32) -> Self {
        ReadyPattern {
            phase: Phase::Free,
            left: 100,
            max_stall,
            stall_weight,
        }
    }

    pub fn next(&mut self, rng: &mut Pcg64) -> bool {
        if self.left == 0 {
            let r = rng.random_range(0..10 + self.stall_weight);
            (self.phase, self.left) = if r < 5 {
                (Phase::Free, rng.random_range(1..400))
            } else if r < 10 {
                (Phase::Slow, rng.random_range(1..400))
            } else {
                (Phase::Stall, rng.random_range(1..=self.max_stall.max(1)))
            };
        }
        self.left -= 1;
        match self.phase {
            Phase::Free => true,
            Phase::Slow => rng.random_range(0..4) == 0,
            Phase::Stall => false,
        }
    }
}

/// Where final-gather hit points fall.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HitPattern {
    /// Uniform over the whole position range.
    Spread,
    /// Every hit in one hash cell: every request in one queue.
    OneCell,
    /// A handful of cells (a few queues, unevenly).
    FewCells,
}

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
        }
    }
}

/// A random Table 7.3 rc_fg_hit word whose hit point `y` follows `pattern`.
pub fn random_fg(rng: &mut Pcg64, pattern: HitPattern) -> Vec<u32> {
    let mut w: Vec<u32> = (0..JOB_WORDS).map(|_| rng.random()).collect();
    let cell = |rng: &mut Pcg64, c: u16| {
        let lo: u16 = rng.random_range(0..(1u16 << HASH_SHIFT));
        (c << HASH_SHIFT) | lo
    };
    let top = 16 - HASH_SHIFT;
    let (x, y, z) = match pattern {
        HitPattern::Spread => (rng.random(), rng.random(), rng.random()),
        HitPattern::OneCell => (cell(rng, 3), cell(rng, 1), cell(rng, 2)),
        HitPattern::FewCells => {
            let k: u16 = rng.random_range(0..4);
            let k = k * k % (1 << top);
            (cell(rng, k), cell(rng, k / 2), cell(rng, 0))
        }
    };
    set_bits(&mut w, 10, 16, x as u64);
    set_bits(&mut w, 26, 16, y as u64);
    set_bits(&mut w, 42, 16, z as u64);
    pm_model::gatherer::queues::mask_to(&mut w, RC_FG_HIT_W);
    w
}

/// A random Table 7.4 bus word of either type (the queues treat it as opaque apart from type).
pub fn random_req(rng: &mut Pcg64) -> Vec<u32> {
    let mut w: Vec<u32> = (0..JOB_WORDS).map(|_| rng.random()).collect();
    pm_model::gatherer::queues::mask_to(&mut w, PG_REQ_W);
    w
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
