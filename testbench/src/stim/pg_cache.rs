//! Stimulus of `rtl/pm_pg_cache.sv` (cycle model `pm_model::hw::pg_cache::PgCache`, test
//! `tests/pg_cache.rs`): processors with several outstanding tagged record reads each (ids
//! reused only once answered), address patterns from all-hits to one-set thrashing and streams
//! of shared new lines (merges), and the photon-map DRAM model
//! (`pm_model::gatherer::memory::Dram`, with stalls if configured). Every answer is checked: its
//! id was outstanding on that port and its record equals the memory's (a panic names the cycle).

use super::common::{mem_word, RESET_CYCLES};
use crate::harness::lockstep::Stimulus;
use pm_model::gatherer::memory::{Dram, DramConfig};
use pm_model::hw::pg_cache::{CacheGeometry, PgCachePorts};
use pm_model::sim::{get_bits, set_bits};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::cell::RefCell;
use std::rc::Rc;

/// Where the cache test's record addresses fall.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AddrPattern {
    /// A working set of 64 lines (a quarter of the cache): all hits once warm.
    Small,
    /// Uniform over 16 K lines (1 MiB): mostly misses.
    Large,
    /// 2 x ways lines that all map to set 0: thrashing one set (PLRU exercised).
    OneSet,
    /// Every port reads the same few new lines: most misses merge.
    Stream,
    /// The four above in turn, every 5000 cycles.
    Mixed,
}

/// Configuration of [`CacheStim`].
#[derive(Clone, Debug)]
pub struct CacheStimCfg {
    pub seed: u64,
    pub pattern: AddrPattern,
    /// Per-cycle chance (in 256ths) that a port with a free id offers a read.
    pub rate: u32,
    /// Ids a port uses (at most `2^id_w`).
    pub ids: usize,
    pub mem: DramConfig,
}

impl CacheStimCfg {
    pub fn new(seed: u64) -> Self {
        CacheStimCfg {
            seed,
            pattern: AddrPattern::Mixed,
            rate: 160,
            ids: 1 << CacheGeometry::HARDWARE.id_w,
            mem: DramConfig {
                seed: seed ^ 0x0d7a_3c11,
                ..DramConfig::default()
            },
        }
    }
}

/// What the stimulus saw (shared with the caller: the harness owns the stimulus).
#[derive(Clone, Debug, Default)]
pub struct CacheTally {
    /// Reads taken by the cache.
    pub accepted: u64,
    /// Reads answered (and checked).
    pub answered: u64,
    /// Answers exactly 2 cycles after their request was taken.
    pub fast: u64,
    /// Longest wait from acceptance to answer.
    pub longest: u64,
    /// Most reads outstanding at once over all ports.
    pub max_outstanding: usize,
    /// The DRAM's counters at the end.
    pub mem: pm_model::gatherer::memory::DramStats,
}

#[derive(Clone, Debug, Default)]
struct PortState {
    /// (address, id) offered and not yet taken.
    offer: Option<(u32, usize)>,
    /// Per id: (address, cycle taken) of the read outstanding.
    out: Vec<Option<(u32, u64)>>,
}

/// Traffic for `pm_pg_cache`.
pub struct CacheStim {
    cfg: CacheStimCfg,
    g: CacheGeometry,
    p: PgCachePorts,
    rng: Pcg64,
    ports: Vec<PortState>,
    mem: Dram,
    stream_base: u32,
    stream_n: u32,
    phase_base: u32,
    pub tally: Rc<RefCell<CacheTally>>,
}

impl CacheStim {
    pub fn new(g: CacheGeometry, cfg: CacheStimCfg) -> Self {
        assert!(cfg.ids >= 1 && cfg.ids <= 1 << g.id_w);
        let mem = Dram::new(DramConfig {
            line: g.line,
            ..cfg.mem
        })
        .expect("memory configuration");
        CacheStim {
            rng: Pcg64::seed_from_u64(cfg.seed),
            p: PgCachePorts::new(g),
            ports: (0..g.ports)
                .map(|_| PortState {
                    offer: None,
                    out: vec![None; 1 << g.id_w],
                })
                .collect(),
            mem,
            stream_base: 0,
            stream_n: 0,
            phase_base: 0,
            tally: Rc::new(RefCell::new(CacheTally::default())),
            g,
            cfg,
        }
    }

    fn address(&mut self, cycle: u64) -> u32 {
        let g = self.g;
        let line = g.line as u32;
        let recs = line / 16;
        let pat = match self.cfg.pattern {
            AddrPattern::Mixed => match (cycle / 5000) % 4 {
                0 => AddrPattern::Small,
                1 => AddrPattern::Large,
                2 => AddrPattern::OneSet,
                _ => AddrPattern::Stream,
            },
            p => p,
        };
        if cycle % 20_000 == 0 {
            self.phase_base = self.rng.random_range(0..1u32 << 10) << 20;
        }
        let rng = &mut self.rng;
        let rec = 16 * rng.random_range(0..recs);
        let base = self.phase_base;
        base + rec
            + match pat {
                AddrPattern::Small => rng.random_range(0..64u32) * line,
                AddrPattern::Large => rng.random_range(0..1u32 << 14) * line,
                AddrPattern::OneSet => {
                    rng.random_range(0..2 * g.ways as u32) * line * g.sets() as u32
                }
                AddrPattern::Stream | AddrPattern::Mixed => {
                    // Four lines at a time, the window moving one line every 6 reads.
                    self.stream_n += 1;
                    if self.stream_n % 6 == 0 {
                        self.stream_base = self.stream_base.wrapping_add(1) % (1 << 16);
                    }
                    (self.stream_base + rng.random_range(0..4u32)) * line
                }
            }
    }
}

impl Stimulus for CacheStim {
    fn drive(&mut self, cycle: u64, prev_out: &[u32], inp: &mut [u32]) {
        let live = cycle >= RESET_CYCLES;
        let (g, p) = (self.g, self.p.clone());
        p.rst_ni.set(inp, live as u64);
        if cycle > RESET_CYCLES {
            let c = cycle - 1;
            let rr = p.req_ready_o.get(prev_out);
            let rv = p.rsp_valid_o.get(prev_out);
            let mut t = self.tally.borrow_mut();
            for k in 0..g.ports {
                let ps = &mut self.ports[k];
                if rv >> k & 1 == 1 {
                    let id = get_bits(p.rsp_id_o.words(prev_out), k * g.id_w, g.id_w) as usize;
                    let (a, at) = ps.out[id].take().unwrap_or_else(|| {
                        panic!("cycle {c}: port {k} answered id {id}, which is not outstanding")
                    });
                    let d = &p.rsp_data_o.words(prev_out)[4 * k..4 * k + 4];
                    let want: Vec<u32> = (0..4).map(|w| mem_word(a + 4 * w)).collect();
                    assert_eq!(d, &want[..], "cycle {c}: port {k} id {id} record {a:#x}");
                    t.answered += 1;
                    t.fast += (c - at == 2) as u64;
                    t.longest = t.longest.max(c - at);
                }
                if rr >> k & 1 == 1 {
                    let (a, id) = ps
                        .offer
                        .take()
                        .unwrap_or_else(|| panic!("cycle {c}: port {k} taken without a request"));
                    ps.out[id] = Some((a, c));
                    t.accepted += 1;
                }
            }
            let outstanding: usize = self
                .ports
                .iter()
                .map(|s| s.out.iter().filter(|o| o.is_some()).count())
                .sum();
            t.max_outstanding = t.max_outstanding.max(outstanding);
            self.mem.observe(
                c,
                p.mem_req_valid_o.bit(prev_out),
                p.mem_req_addr_o.get(prev_out) as u32,
                p.mem_req_id_o.get(prev_out) as u32,
            );
            t.mem = self.mem.stats();
        }
        // Processors: a free id offers a read now and then; an offer is held until taken.
        let mut valid = 0u64;
        let ids_w = p.req_id_i.words_mut(inp);
        ids_w.fill(0);
        for k in 0..g.ports {
            if live
                && self.ports[k].offer.is_none()
                && self.rng.random_range(0..256) < self.cfg.rate
            {
                let free: Vec<usize> = (0..self.cfg.ids)
                    .filter(|&i| self.ports[k].out[i].is_none())
                    .collect();
                if !free.is_empty() {
                    let id = free[self.rng.random_range(0..free.len())];
                    let a = self.address(cycle);
                    self.ports[k].offer = Some((a, id));
                }
            }
            if let Some((a, id)) = self.ports[k].offer {
                valid |= 1 << k;
                p.req_addr_i.words_mut(inp)[k] = a;
                set_bits(p.req_id_i.words_mut(inp), k * g.id_w, g.id_w, id as u64);
            }
        }
        p.req_valid_i.set(inp, valid);
        // Memory.
        let d = if live {
            self.mem.drive(cycle)
        } else {
            Default::default()
        };
        p.mem_req_ready_i.set(inp, d.req_ready as u64);
        p.mem_rsp_valid_i.set(inp, d.rsp.is_some() as u64);
        let (id, a) = d.rsp.unwrap_or((0, 0));
        p.mem_rsp_id_i.set(inp, id as u64);
        for (w, x) in p.mem_rsp_data_i.words_mut(inp).iter_mut().enumerate() {
            *x = if d.rsp.is_some() {
                mem_word(a + 4 * w as u32)
            } else {
                0
            };
        }
    }
}
