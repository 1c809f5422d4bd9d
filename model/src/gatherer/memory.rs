//! Memory models of the photon gatherer (seed section 7.3.4: the photon maps in external memory
//! behind the gatherer's cache). [`RecordMemory`]: the unified memory image (global map at byte
//! 0, caustic map at a configured base), tagged 16-byte reads (the processor's port), responses
//! after a seeded random latency, out of order across tags when a later read is due first (as
//! the non-blocking cache answers a hit under a miss) or strictly in order, at most one response
//! per `gap` cycles, a seeded random `ready` (the processor's own tests). [`Dram`]: the
//! photon-map DRAM behind the cache's line port (`pm_pg_cache`, `pm_photon_gatherer`): tagged
//! line reads with a latency and a bandwidth (defaults [`DRAM_LATENCY`],
//! [`DRAM_BYTES_PER_CYCLE`]) and its own counters; the stimuli
//! (`testbench/src/stim/pg_cache.rs`, `photon_gatherer.rs`) drive the RTL and the cycle model
//! from it. Plain structs, usable by any requester's testbench.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::VecDeque;

/// Latency and backpressure distribution (all draws from the memory's seed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Latency {
    /// Probability that `req_ready` is high in a cycle.
    pub ready_p: f64,
    /// Response latency in cycles after the accepting edge: uniform in `min..=max`...
    pub min: u64,
    pub max: u64,
    /// ...except with probability `long_p`, uniform in `max..=long_max` (a long stall).
    pub long_p: f64,
    pub long_max: u64,
    /// Responses may overtake earlier reads that are not yet due (else in request order).
    pub out_of_order: bool,
    /// Cycles from one response to the next (1: one per cycle; the port's bandwidth).
    pub gap: u64,
}

impl Default for Latency {
    fn default() -> Self {
        Latency {
            ready_p: 0.8,
            min: 1,
            max: 6,
            long_p: 0.03,
            long_max: 300,
            out_of_order: true,
            gap: 1,
        }
    }
}

impl Latency {
    /// Always ready, fixed one-cycle latency (for throughput figures).
    pub const FAST: Latency = Latency::fixed(1);

    /// Always ready, every read answered `cycles` after it was accepted (for figures).
    pub const fn fixed(cycles: u64) -> Latency {
        Latency {
            ready_p: 1.0,
            min: cycles,
            max: cycles,
            long_p: 0.0,
            long_max: cycles,
            out_of_order: false,
            gap: 1,
        }
    }
}

/// What the memory drives in one cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct MemDrive {
    pub req_ready: bool,
    /// A response: its read's tag and the 16 bytes as four little-endian 32-bit words (byte 0
    /// in bits 7:0).
    pub rsp: Option<(u32, [u32; 4])>,
}

/// One accepted read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Pending {
    id: u32,
    addr: u32,
    /// First cycle the response may be driven.
    due: u64,
}

/// The memory.
#[derive(Clone, Debug)]
pub struct RecordMemory {
    bytes: Vec<u8>,
    rng: Pcg64,
    lat: Latency,
    /// Accepted reads, oldest first.
    pending: VecDeque<Pending>,
    ready_now: bool,
    /// Earliest cycle of the next response (`gap` after the last).
    next_rsp: u64,
    /// Reads accepted so far.
    pub reads: u64,
    /// Responses driven before an older read's (out of order).
    pub overtakes: u64,
    /// Most reads outstanding at once.
    pub max_outstanding: usize,
}

impl RecordMemory {
    /// A memory holding `bytes` (reads beyond the end return zeros).
    pub fn new(bytes: Vec<u8>, lat: Latency, seed: u64) -> RecordMemory {
        RecordMemory {
            bytes,
            rng: Pcg64::seed_from_u64(seed),
            lat,
            pending: VecDeque::new(),
            ready_now: false,
            next_rsp: 0,
            reads: 0,
            overtakes: 0,
            max_outstanding: 0,
        }
    }

    /// The unified image: `global` at byte 0, `caustic` (if any) at the returned base (the
    /// next 4 KiB boundary after the global image).
    pub fn unified(global: &[u8], caustic: Option<&[u8]>) -> (Vec<u8>, u32) {
        let base = global.len().div_ceil(4096) * 4096;
        let mut v = global.to_vec();
        if let Some(c) = caustic {
            v.resize(base, 0);
            v.extend_from_slice(c);
        }
        (v, base as u32)
    }

    /// The 16 bytes at `addr` as four words.
    pub fn read16(&self, addr: u32) -> [u32; 4] {
        let mut w = [0u32; 4];
        for (i, b) in (0..16).map(|i| addr as usize + i).enumerate() {
            let v = self.bytes.get(b).copied().unwrap_or(0);
            w[i / 4] |= u32::from(v) << (8 * (i % 4));
        }
        w
    }

    /// The inputs for `cycle`: `ready` drawn now, and a due response (removed): the one due
    /// first (the oldest among equals) when out of order, else the oldest if it is due.
    pub fn drive(&mut self, cycle: u64) -> MemDrive {
        self.ready_now = self.rng.random_bool(self.lat.ready_p);
        let pick = if cycle < self.next_rsp {
            None
        } else if self.lat.out_of_order {
            self.pending
                .iter()
                .enumerate()
                .filter(|(_, p)| p.due <= cycle)
                .min_by_key(|(i, p)| (p.due, *i))
                .map(|(i, _)| i)
        } else {
            self.pending.front().filter(|p| p.due <= cycle).map(|_| 0)
        };
        let rsp = pick.and_then(|i| {
            if i > 0 {
                self.overtakes += 1;
            }
            self.next_rsp = cycle + self.lat.gap.max(1);
            self.pending.remove(i).map(|p| (p.id, self.read16(p.addr)))
        });
        MemDrive {
            req_ready: self.ready_now,
            rsp,
        }
    }

    /// The requester's outputs of `cycle` (after [`RecordMemory::drive`] for the same cycle):
    /// a read offered while `ready` was high is accepted at that cycle's edge; its response
    /// comes at the earliest in the next cycle.
    pub fn observe(&mut self, cycle: u64, req_valid: bool, addr: u32, id: u32) {
        if req_valid && self.ready_now {
            let l = if self.rng.random_bool(self.lat.long_p) {
                self.rng.random_range(self.lat.max..=self.lat.long_max)
            } else {
                self.rng.random_range(self.lat.min..=self.lat.max)
            };
            let mut due = cycle + l.max(1);
            if !self.lat.out_of_order {
                due = due.max(self.pending.back().map_or(0, |p| p.due));
            }
            self.pending.push_back(Pending { id, addr, due });
            self.reads += 1;
            self.max_outstanding = self.max_outstanding.max(self.pending.len());
        }
    }

    /// Reads accepted but not yet answered.
    pub fn outstanding(&self) -> usize {
        self.pending.len()
    }
}

/// Defaults of the photon-map DRAM behind the gatherer's cache (docs/gatherer.md, "Memory"):
/// 100 cycles from the accepting edge to the first cycle the line may be answered, and one
/// 64-byte line per cycle of bandwidth. Both are assumptions of ours (the chapter gives none):
/// about 100 ns of DRAM latency and 64 GB/s at a 1 GHz gatherer clock.
pub const DRAM_LATENCY: u64 = 100;
/// Default bandwidth in bytes per cycle (see [`DRAM_LATENCY`]).
pub const DRAM_BYTES_PER_CYCLE: u64 = 64;
/// Default number of reads the memory holds at once (its request queue).
pub const DRAM_QUEUE: usize = 256;

/// Random disturbances of the DRAM for tests: `ready` low in phases and extra latency.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DramStalls {
    /// Probability that `ready` is high in a cycle.
    pub ready_p: f64,
    /// Extra latency per read, uniform in `0..=jitter`.
    pub jitter: u64,
    /// With probability `long_p` a read gets up to `long_max` extra cycles instead.
    pub long_p: f64,
    pub long_max: u64,
}

/// Configuration of [`Dram`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DramConfig {
    /// Cycles from the edge that accepts a read to the first cycle its line may be driven
    /// (at least 1).
    pub latency: u64,
    /// Bandwidth: a line of `line` bytes occupies the data bus for `ceil(line / bytes_per_cycle)`
    /// cycles, and at most one line is answered per cycle.
    pub bytes_per_cycle: u64,
    /// Line bytes.
    pub line: usize,
    /// Reads held at once; `ready` is low while full.
    pub queue: usize,
    /// Disturbances (none by default).
    pub stalls: Option<DramStalls>,
    /// Seed of the disturbances.
    pub seed: u64,
}

impl Default for DramConfig {
    fn default() -> Self {
        DramConfig {
            latency: DRAM_LATENCY,
            bytes_per_cycle: DRAM_BYTES_PER_CYCLE,
            line: crate::params::CACHE_LINE_BYTES,
            queue: DRAM_QUEUE,
            stalls: None,
            seed: 0,
        }
    }
}

/// The memory's counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct DramStats {
    /// Reads accepted.
    pub requests: u64,
    /// Bytes returned.
    pub bytes: u64,
    /// Cycles the data bus was busy (`ceil(line / bytes_per_cycle)` per line).
    pub busy_cycles: u64,
    /// Most reads held at once.
    pub max_outstanding: usize,
    /// Cycles a read was offered while `ready` was low.
    pub refused: u64,
    /// Longest wait from the accepting edge to the answer.
    pub max_latency: u64,
}

/// What the memory drives in one cycle: `mem_req_ready_i` and, if a line is due,
/// (`mem_rsp_id_i`, the line's byte address); the caller supplies the line's data.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct DramDrive {
    pub req_ready: bool,
    pub rsp: Option<(u32, u32)>,
}

/// A [`DramConfig`] no memory can have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DramError {
    #[error("memory latency must be at least 1 cycle")]
    Latency,
    #[error("memory bandwidth must be at least 1 byte per cycle")]
    Bandwidth,
    #[error("the memory must hold at least one read")]
    Queue,
}

/// The photon-map DRAM as the cache sees it: tagged line reads, answered in request order after
/// a fixed latency plus random disturbances, no faster than the bandwidth allows; no ready on
/// the answer (the cache always takes it). The same model drives the RTL and the cycle model
/// (the stimulus owns it), so both see the same memory cycle for cycle.
#[derive(Clone, Debug)]
pub struct Dram {
    cfg: DramConfig,
    rng: Pcg64,
    /// Accepted reads: (id, line address, first cycle the answer may be driven).
    pending: VecDeque<(u32, u32, u64)>,
    /// First cycle the data bus is free.
    bus_free: u64,
    ready_now: bool,
    stats: DramStats,
}

impl Dram {
    pub fn new(cfg: DramConfig) -> Result<Dram, DramError> {
        if cfg.latency == 0 {
            return Err(DramError::Latency);
        }
        if cfg.bytes_per_cycle == 0 {
            return Err(DramError::Bandwidth);
        }
        if cfg.queue == 0 {
            return Err(DramError::Queue);
        }
        Ok(Dram {
            rng: Pcg64::seed_from_u64(cfg.seed),
            cfg,
            pending: VecDeque::new(),
            bus_free: 0,
            ready_now: false,
            stats: DramStats::default(),
        })
    }

    pub fn config(&self) -> &DramConfig {
        &self.cfg
    }

    /// Cycles one line occupies the data bus.
    pub fn line_cycles(&self) -> u64 {
        (self.cfg.line as u64)
            .div_ceil(self.cfg.bytes_per_cycle)
            .max(1)
    }

    /// The inputs for `cycle` (call once per cycle, before [`Dram::observe`] of that cycle):
    /// `ready`, and the oldest read whose answer is due (removed: it is driven this cycle).
    pub fn drive(&mut self, cycle: u64) -> DramDrive {
        let mut ready = self.pending.len() < self.cfg.queue;
        if let Some(s) = self.cfg.stalls {
            ready &= self.rng.random_bool(s.ready_p);
        }
        self.ready_now = ready;
        let rsp = match self.pending.front() {
            Some(&(id, addr, due)) if due <= cycle => {
                self.pending.pop_front();
                self.stats.bytes += self.cfg.line as u64;
                Some((id, addr))
            }
            _ => None,
        };
        DramDrive {
            req_ready: ready,
            rsp,
        }
    }

    /// The requester's outputs of `cycle` (after [`Dram::drive`] for the same cycle): a read
    /// offered while `ready` was high is taken at that cycle's edge.
    pub fn observe(&mut self, cycle: u64, req_valid: bool, addr: u32, id: u32) {
        if !req_valid {
            return;
        }
        if !self.ready_now {
            self.stats.refused += 1;
            return;
        }
        let mut lat = self.cfg.latency;
        if let Some(s) = self.cfg.stalls {
            lat += if self.rng.random_bool(s.long_p) {
                self.rng.random_range(0..=s.long_max)
            } else {
                self.rng.random_range(0..=s.jitter)
            };
        }
        // In request order, one line per `line_cycles` on the data bus.
        let prev = self.pending.back().map_or(0, |p| p.2 + 1);
        let due = (cycle + lat).max(prev).max(self.bus_free);
        self.bus_free = due + self.line_cycles();
        self.stats.max_latency = self.stats.max_latency.max(due - cycle);
        self.stats.busy_cycles += self.line_cycles();
        self.pending.push_back((id, addr, due));
        self.stats.requests += 1;
        self.stats.max_outstanding = self.stats.max_outstanding.max(self.pending.len());
    }

    /// Reads accepted and not yet answered.
    pub fn outstanding(&self) -> usize {
        self.pending.len()
    }

    pub fn stats(&self) -> DramStats {
        self.stats
    }
}

#[cfg(test)]
mod dram_tests {
    use super::*;

    /// Latency from the accepting edge, order kept, and the bandwidth limit.
    #[test]
    fn latency_order_and_bandwidth() {
        let mut d = Dram::new(DramConfig {
            latency: 5,
            bytes_per_cycle: 32,
            ..DramConfig::default()
        })
        .unwrap();
        assert_eq!(d.line_cycles(), 2);
        let mut got = Vec::new();
        for c in 0..30u64 {
            let dr = d.drive(c);
            assert!(dr.req_ready);
            if let Some((id, a)) = dr.rsp {
                got.push((c, id, a));
            }
            if c < 3 {
                d.observe(c, true, 0x40 * c as u32, c as u32);
            }
        }
        // Accepted at the edges of cycles 0, 1, 2: due at 5, then every 2 cycles.
        assert_eq!(got, vec![(5, 0, 0), (7, 1, 0x40), (9, 2, 0x80)]);
        let s = d.stats();
        assert_eq!((s.requests, s.bytes, s.busy_cycles), (3, 192, 6));
        for (cfg, e) in [
            (
                DramConfig {
                    latency: 0,
                    ..DramConfig::default()
                },
                DramError::Latency,
            ),
            (
                DramConfig {
                    bytes_per_cycle: 0,
                    ..DramConfig::default()
                },
                DramError::Bandwidth,
            ),
            (
                DramConfig {
                    queue: 0,
                    ..DramConfig::default()
                },
                DramError::Queue,
            ),
        ] {
            assert_eq!(Dram::new(cfg).unwrap_err(), e);
        }
    }

    /// Full speed: one line per cycle at the default bandwidth.
    #[test]
    fn default_is_one_line_per_cycle() {
        let mut d = Dram::new(DramConfig::default()).unwrap();
        let mut at = Vec::new();
        for c in 0..200u64 {
            if let Some((id, _)) = d.drive(c).rsp {
                at.push((c, id));
            }
            d.observe(c, c < 4, 0, c as u32);
        }
        assert_eq!(at, vec![(100, 0), (101, 1), (102, 2), (103, 3)]);
    }
}
