//! Stimulus of `rtl/pm_pg_cache.sv` (cycle model `pm_model::hw::pg_cache`, test
//! `tests/pg_cache.rs`): processors with one outstanding record read each, address patterns
//! that aim at one cache set, and the line memory with seeded latencies.

use super::common::{mem_word, LineMemory, ReadyPattern, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use pm_model::sim::{PortHandle, PortMap};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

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
            mem: LineMemory::new(cfg.lat_min, cfg.lat_max, cfg.long_every, cfg.long_max),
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
