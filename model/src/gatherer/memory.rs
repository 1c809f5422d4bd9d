//! A memory model for the photon gatherer's record port (seed section 7.3.4: the photon maps in
//! external memory behind the gatherer's cache): the unified memory image (global map at byte
//! 0, caustic map at a configured base), 16-byte reads, responses in order after a seeded random
//! latency, a seeded random `ready`. Plain struct, usable by any requester's testbench.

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
}

impl Default for Latency {
    fn default() -> Self {
        Latency {
            ready_p: 0.8,
            min: 1,
            max: 6,
            long_p: 0.03,
            long_max: 300,
        }
    }
}

impl Latency {
    /// Always ready, fixed one-cycle latency (for throughput figures).
    pub const FAST: Latency = Latency {
        ready_p: 1.0,
        min: 1,
        max: 1,
        long_p: 0.0,
        long_max: 1,
    };
}

/// What the memory drives in one cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct MemDrive {
    pub req_ready: bool,
    /// A response: the 16 bytes as four little-endian 32-bit words (byte 0 in bits 7:0).
    pub rsp: Option<[u32; 4]>,
}

/// The memory.
#[derive(Clone, Debug)]
pub struct RecordMemory {
    bytes: Vec<u8>,
    rng: Pcg64,
    lat: Latency,
    /// Accepted reads: (byte address, first cycle the response may be driven).
    pending: VecDeque<(u32, u64)>,
    ready_now: bool,
    /// Reads accepted so far.
    pub reads: u64,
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
            reads: 0,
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

    /// The inputs for `cycle`: `ready` drawn now, and the oldest due response (removed).
    pub fn drive(&mut self, cycle: u64) -> MemDrive {
        self.ready_now = self.rng.random_bool(self.lat.ready_p);
        let rsp = match self.pending.front() {
            Some(&(addr, due)) if due <= cycle => {
                self.pending.pop_front();
                Some(self.read16(addr))
            }
            _ => None,
        };
        MemDrive {
            req_ready: self.ready_now,
            rsp,
        }
    }

    /// The requester's outputs of `cycle` (after [`RecordMemory::drive`] for the same cycle):
    /// a read offered while `ready` was high is accepted at that cycle's edge.
    pub fn observe(&mut self, cycle: u64, req_valid: bool, addr: u32) {
        if req_valid && self.ready_now {
            let l = if self.rng.random_bool(self.lat.long_p) {
                self.rng.random_range(self.lat.max..=self.lat.long_max)
            } else {
                self.rng.random_range(self.lat.min..=self.lat.max)
            };
            let prev = self.pending.back().map_or(0, |p| p.1);
            self.pending.push_back((addr, (cycle + l.max(1)).max(prev)));
            self.reads += 1;
        }
    }

    /// Reads accepted but not yet answered.
    pub fn outstanding(&self) -> usize {
        self.pending.len()
    }
}
