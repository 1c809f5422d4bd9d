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

/// The word at byte address `a` of the synthetic memory the cache tests read.
pub fn mem_word(a: u32) -> u32 {
    pm_model::sampling::mix64(a as u64 ^ 0x5eed) as u32
}

/// Where the cache test's record addresses fall.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AddrPattern {
    /// A working set smaller than the cache: mostly hits.
    Small,
    /// Uniform over 1 MiB: mostly misses.
    Large,
    /// Lines that all map to set 0: every access beyond the ways misses (PLRU exercised).
    OneSet,
    /// A mix that changes every few thousand requests.
    Mixed,
}

/// Configuration of [`CacheStim`].
#[derive(Clone, Debug)]
pub struct CacheStimCfg {
    pub seed: u64,
    pub pattern: AddrPattern,
    /// Per-cycle chance (1/256) that an idle port issues a request.
    pub rate: u32,
    /// Memory latency: uniform in `lat_min..=lat_max`, plus with chance 1/`long_every` a stall
    /// of up to `long_max` cycles.
    pub lat_min: u64,
    pub lat_max: u64,
    pub long_every: u32,
    pub long_max: u64,
    pub mem_ready: ReadyPattern,
}

impl CacheStimCfg {
    pub fn new(seed: u64) -> Self {
        CacheStimCfg {
            seed,
            pattern: AddrPattern::Mixed,
            rate: 128,
            lat_min: 4,
            lat_max: 60,
            long_every: 200,
            long_max: 4000,
            mem_ready: ReadyPattern::new(200, 1),
        }
    }
}

/// A line-fill memory with seeded latencies: one request in flight (the cache is blocking).
#[derive(Clone, Debug)]
pub struct LineMemory {
    /// (line address, cycles left) of the request in flight.
    pending: Option<(u32, u64)>,
    pub lat_min: u64,
    pub lat_max: u64,
    pub long_every: u32,
    pub long_max: u64,
    /// Longest latency drawn.
    pub longest: u64,
}

impl LineMemory {
    /// Latency uniform in `lat_min..=lat_max`, plus with chance 1/`long_every` (0: never) a
    /// stall of up to `long_max` cycles.
    pub fn new(lat_min: u64, lat_max: u64, long_every: u32, long_max: u64) -> Self {
        LineMemory {
            pending: None,
            lat_min,
            lat_max,
            long_every,
            long_max,
            longest: 0,
        }
    }

    pub fn from_cfg(c: &CacheStimCfg) -> Self {
        Self::new(c.lat_min, c.lat_max, c.long_every, c.long_max)
    }

    /// A request was accepted at this cycle.
    pub fn accept(&mut self, rng: &mut Pcg64, line_addr: u32) {
        let mut lat = rng.random_range(self.lat_min..=self.lat_max);
        if self.long_every > 0 && rng.random_range(0..self.long_every) == 0 {
            lat += rng.random_range(0..=self.long_max);
        }
        self.longest = self.longest.max(lat);
        self.pending = Some((line_addr, lat));
    }

    pub fn busy(&self) -> bool {
        self.pending.is_some()
    }

    /// Advance one cycle; the line address whose data is returned in this cycle, if any.
    pub fn step(&mut self) -> Option<u32> {
        match &mut self.pending {
            Some((a, 0)) => {
                let a = *a;
                self.pending = None;
                Some(a)
            }
            Some((_, left)) => {
                *left -= 1;
                None
            }
            None => None,
        }
    }
}

/// Traffic for `pm_pg_cache`: processors with one outstanding record read each, and the line
/// memory. Every record answered is checked against [`mem_word`] (a panic names the cycle).
pub struct CacheStim {
    cfg: CacheStimCfg,
    rng: Pcg64,
    n: usize,
    line: usize,
    rst_ni: PortHandle,
    req_valid: PortHandle,
    req_ready: PortHandle,
    req_addr: PortHandle,
    rsp_valid: PortHandle,
    rsp_data: PortHandle,
    mreq_valid: PortHandle,
    mreq_ready: PortHandle,
    mreq_addr: PortHandle,
    mrsp_valid: PortHandle,
    mrsp_data: PortHandle,
    /// Per port: the address offered or awaited, and whether it was accepted.
    port: Vec<Option<(u32, bool)>>,
    mem: LineMemory,
    ready_now: bool,
    phase_base: u32,
    /// Records answered and checked.
    pub answered: u64,
}

impl CacheStim {
    pub fn new(ports: &PortMap, n: usize, line: usize, cfg: CacheStimCfg) -> Self {
        let g = |s: &str| ports.handle(s);
        CacheStim {
            rng: Pcg64::seed_from_u64(cfg.seed),
            n,
            line,
            rst_ni: g("rst_ni"),
            req_valid: g("req_valid_i"),
            req_ready: g("req_ready_o"),
            req_addr: g("req_addr_i"),
            rsp_valid: g("rsp_valid_o"),
            rsp_data: g("rsp_data_o"),
            mreq_valid: g("mem_req_valid_o"),
            mreq_ready: g("mem_req_ready_i"),
            mreq_addr: g("mem_req_addr_o"),
            mrsp_valid: g("mem_rsp_valid_i"),
            mrsp_data: g("mem_rsp_data_i"),
            port: vec![None; n],
            mem: LineMemory::from_cfg(&cfg),
            ready_now: false,
            phase_base: 0,
            answered: 0,
            cfg,
        }
    }

    pub fn longest_latency(&self) -> u64 {
        self.mem.longest
    }

    fn address(&mut self, cycle: u64) -> u32 {
        let rng = &mut self.rng;
        let rec = |rng: &mut Pcg64, lines: u32, stride: u32| {
            let l: u32 = rng.random_range(0..lines);
            l * stride + 16 * rng.random_range(0..4u32)
        };
        let pat = match self.cfg.pattern {
            AddrPattern::Mixed => match (cycle / 5000) % 3 {
                0 => AddrPattern::Small,
                1 => AddrPattern::Large,
                _ => AddrPattern::OneSet,
            },
            p => p,
        };
        let sets = (pm_model::params::CACHE_BYTES
            / (pm_model::params::CACHE_LINE_BYTES * pm_model::params::CACHE_WAYS))
            as u32;
        if cycle % 20_000 == 0 {
            self.phase_base = rng.random_range(0..1u32 << 12) << 16;
        }
        let base = self.phase_base;
        base + match pat {
            AddrPattern::Small => rec(rng, 64, self.line as u32),
            AddrPattern::Large => rec(rng, 1 << 14, self.line as u32),
            AddrPattern::OneSet | AddrPattern::Mixed => rec(
                rng,
                2 * pm_model::params::CACHE_WAYS as u32,
                self.line as u32 * sets,
            ),
        }
    }
}

impl Stimulus for CacheStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let live = cycle >= RESET_CYCLES;
        self.rst_ni.set(inp, live as u64);
        if cycle > RESET_CYCLES {
            // Answers and acceptances of the previous cycle.
            let rv = self.rsp_valid.get(prev_out) as u32;
            let rr = self.req_ready.get(prev_out) as u32;
            for p in 0..self.n {
                if let Some((a, acc)) = self.port[p] {
                    if rv >> p & 1 == 1 {
                        assert!(
                            acc,
                            "cycle {}: port {p} answered before acceptance",
                            cycle - 1
                        );
                        let d = self.rsp_data.words(prev_out);
                        let want: Vec<u32> = (0..4).map(|k| mem_word(a + 4 * k)).collect();
                        assert_eq!(d, &want[..], "cycle {}: port {p} record {a:#x}", cycle - 1);
                        self.port[p] = None;
                        self.answered += 1;
                    } else if rr >> p & 1 == 1 {
                        self.port[p] = Some((a, true));
                    }
                } else {
                    assert_eq!(
                        rv >> p & 1,
                        0,
                        "cycle {}: unexpected answer on port {p}",
                        cycle - 1
                    );
                }
            }
            if self.mreq_valid.get(prev_out) != 0 && self.ready_now {
                let a = self.mreq_addr.get(prev_out) as u32;
                self.mem.accept(&mut self.rng, a);
            }
        }
        // Processors.
        let mut valid = 0u32;
        for p in 0..self.n {
            if live && self.port[p].is_none() && self.rng.random_range(0..256) < self.cfg.rate {
                let a = self.address(cycle);
                self.port[p] = Some((a, false));
            }
            if let Some((a, acc)) = self.port[p] {
                if !acc {
                    valid |= 1 << p;
                }
                self.req_addr.words_mut(inp)[p] = a;
            }
        }
        self.req_valid.set(inp, valid as u64);
        // Memory.
        let ret = if live { self.mem.step() } else { None };
        self.mrsp_valid.set(inp, ret.is_some() as u64);
        let words = self.mrsp_data.words_mut(inp);
        match ret {
            Some(a) => {
                for (k, w) in words.iter_mut().enumerate() {
                    *w = mem_word(a + 4 * k as u32);
                }
            }
            None => words.iter_mut().for_each(|w| *w = 0),
        }
        self.ready_now = live && !self.mem.busy() && ret.is_none() && {
            let r = &mut self.rng;
            self.cfg.mem_ready.next(r)
        };
        self.mreq_ready.set(inp, self.ready_now as u64);
    }
}
