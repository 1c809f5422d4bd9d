//! A memory model for the photon gatherer's record port (seed section 7.3.4: the photon maps in
//! external memory behind the gatherer's cache): the unified memory image (global map at byte
//! 0, caustic map at a configured base), tagged 16-byte reads (the processor port of
//! PG_INTERFACES.md), responses after a seeded random latency, out of order across tags when a
//! later read is due first (as a non-blocking cache answers a hit under a miss) or strictly in
//! order, at most one response per `gap` cycles, a seeded random `ready`. Plain struct, usable
//! by any requester's testbench.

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
