//! Pieces shared by the stimuli of the photon gatherer's blocks (`stim/pg_queues.rs`,
//! `stim/pg_cache.rs`, `stim/photon_gatherer.rs`): valid/ready producers that hold an offer
//! until it is taken, consumers with free / slow / stalled phases, random request words whose
//! hit points aim at one hash queue, and the synthetic memory contents the cache tests read.

use pm_model::hw::pg_queues::{JOB_WORDS, PG_REQ_W, RC_FG_HIT_W};
use pm_model::params::HASH_SHIFT;
use pm_model::sim::{set_bits, PortHandle, PortMap};
use rand::Rng;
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
        Self::on(
            ports.handle(valid),
            ports.handle(ready),
            data.map(|d| ports.handle(d)),
        )
    }

    /// A producer on the given ports (from the block's `ports!` struct).
    pub fn on(valid: PortHandle, ready: PortHandle, data: Option<PortHandle>) -> Self {
        Producer {
            valid,
            ready,
            data,
            held: None,
            sent: 0,
        }
    }

    /// The same from a model's port handles (its `ports!` struct).
    pub fn with_handles(valid: PortHandle, ready: PortHandle, data: Option<PortHandle>) -> Self {
        Producer {
            valid,
            ready,
            data,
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

    /// Break the handshake rule: change the word on offer (a protocol violation, for proving
    /// the RTL's stability assertions).
    pub fn corrupt(&mut self) {
        if let Some(w) = &mut self.held {
            w[0] ^= 1 << 5;
        }
    }

    /// The word on offer was refused in the previous cycle.
    pub fn refused(&self, prev_out: &[u32]) -> bool {
        self.held.is_some() && self.ready.get(prev_out) == 0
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
    pm_model::hw::pg_queues::mask_to(&mut w, RC_FG_HIT_W);
    w
}

/// A random Table 7.4 bus word of either type (the queues treat it as opaque apart from type).
pub fn random_req(rng: &mut Pcg64) -> Vec<u32> {
    let mut w: Vec<u32> = (0..JOB_WORDS).map(|_| rng.random()).collect();
    pm_model::hw::pg_queues::mask_to(&mut w, PG_REQ_W);
    w
}

/// The word at byte address `a` of the synthetic memory the cache tests read.
pub fn mem_word(a: u32) -> u32 {
    pm_model::sampling::mix64(a as u64 ^ 0x5eed) as u32
}
