//! A plain tree pseudo-LRU cache, written from docs/gatherer.md "Cache" and nothing else, and a
//! monitor that holds a cache block's ports to it access by access.
//!
//! Policy as documented: set `(addr / line) mod sets`; allocate on every miss; the lowest invalid
//! way first, else the tree's victim: a binary tree over the ways whose node bit 0 sends the
//! search to the lower half of its range and 1 to the upper half; every access (hit or fill)
//! sets the bits on its way's path to point away from that way. The tree here is kept per node
//! range `(lo, hi)`, not as a heap-indexed bit word like `SetAssocCache`.

use super::{run, Dut};
use pm_model::params::{CACHE_LINE_BYTES, PG_PROCESSORS};
use pm_model::sim::{PortHandle, PortMap};
use pm_testbench::harness::lockstep::Stimulus;
use pm_testbench::stim::pg_cache::{CacheStim, CacheStimCfg};
use std::collections::BTreeMap;

/// The reference cache. Lines are kept as whole line numbers (`addr / line`), not tags.
#[derive(Clone, Debug)]
pub struct TreePlru {
    line: u64,
    sets: u64,
    ways: usize,
    lines: Vec<Vec<Option<u64>>>,
    /// Per set: the bit of the node covering ways `lo..hi`.
    tree: Vec<BTreeMap<(usize, usize), bool>>,
    pub hits: u64,
    pub misses: u64,
    /// A deliberate reference bug (for showing that a deviating policy is caught): the victim
    /// search takes the other half at the root.
    pub flip_root: bool,
}

impl TreePlru {
    pub fn new(bytes: usize, line: usize, ways: usize) -> Self {
        assert!(ways.is_power_of_two() && line.is_power_of_two());
        let sets = bytes / line / ways;
        TreePlru {
            line: line as u64,
            sets: sets as u64,
            ways,
            lines: vec![vec![None; ways]; sets],
            tree: vec![BTreeMap::new(); sets],
            hits: 0,
            misses: 0,
            flip_root: false,
        }
    }

    /// The gatherer's cache as docs/gatherer.md states it: 16 KiB, 64-byte lines, 4 ways.
    pub fn hardware() -> Self {
        Self::new(16 * 1024, 64, 4)
    }

    pub fn set_of(&self, addr: u64) -> usize {
        ((addr / self.line) % self.sets) as usize
    }

    /// Every way of `set` holds a line.
    pub fn set_full(&self, set: usize) -> bool {
        self.lines[set].iter().all(Option::is_some)
    }

    fn bit(&self, set: usize, lo: usize, hi: usize) -> bool {
        self.tree[set].get(&(lo, hi)).copied().unwrap_or(false)
    }

    /// The way a miss in `set` fills now.
    pub fn victim(&self, set: usize) -> usize {
        if let Some(w) = self.lines[set].iter().position(Option::is_none) {
            return w;
        }
        let (mut lo, mut hi) = (0, self.ways);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            let root = lo == 0 && hi == self.ways;
            if self.bit(set, lo, hi) != (root && self.flip_root) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    fn touch(&mut self, set: usize, way: usize) {
        let (mut lo, mut hi) = (0, self.ways);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            // Point away from the accessed way's half.
            let upper = way >= mid;
            self.tree[set].insert((lo, hi), !upper);
            if upper {
                lo = mid;
            } else {
                hi = mid;
            }
        }
    }

    /// One access: `(hit, way now holding the line)`.
    pub fn access(&mut self, addr: u64) -> (bool, usize) {
        let set = self.set_of(addr);
        let ln = addr / self.line;
        if let Some(w) = self.lines[set].iter().position(|&l| l == Some(ln)) {
            self.touch(set, w);
            self.hits += 1;
            (true, w)
        } else {
            let w = self.victim(set);
            self.lines[set][w] = Some(ln);
            self.touch(set, w);
            self.misses += 1;
            (false, w)
        }
    }
}

/// One accepted request.
#[derive(Clone, Copy, Debug)]
struct Pending {
    addr: u32,
    cycle: u64,
    want_hit: bool,
    mem_reads: u32,
}

/// Watches a cache block's ports (`pm_pg_cache`'s: `req_valid_i/req_ready_o/req_addr_i`,
/// `rsp_valid_o`, `mem_req_valid_o/mem_req_ready_i/mem_req_addr_o`, `hits_o`, `misses_o`,
/// `bytes_o`) and checks each accepted request against [`TreePlru`] in acceptance order: a
/// request the reference says hits must be answered without a memory read of its line, one it
/// says misses with exactly one. `check_counters` compares the block's counters once it is
/// idle.
pub struct CacheMonitor {
    pub plru: TreePlru,
    n: usize,
    line: u32,
    pending: Vec<Option<Pending>>,
    h: [PortHandle; 10],
    /// Answered requests the reference called hits / misses.
    pub hits: u64,
    pub misses: u64,
    /// Misses that replaced a valid line (the PLRU victim decided).
    pub evictions: u64,
    pub errors: Vec<String>,
}

impl CacheMonitor {
    pub fn new(ports: &PortMap, n: usize, plru: TreePlru) -> Self {
        let g = |s: &str| ports.handle(s);
        CacheMonitor {
            line: plru.line as u32,
            plru,
            n,
            pending: vec![None; n],
            h: [
                g("rst_ni"),
                g("req_valid_i"),
                g("req_ready_o"),
                g("req_addr_i"),
                g("rsp_valid_o"),
                g("mem_req_valid_o"),
                g("mem_req_ready_i"),
                g("mem_req_addr_o"),
                g("hits_o"),
                g("misses_o"),
            ],
            hits: 0,
            misses: 0,
            evictions: 0,
            errors: Vec::new(),
        }
    }

    fn err(&mut self, e: String) {
        if self.errors.len() < 20 {
            self.errors.push(e);
        }
    }

    /// One cycle's inputs and outputs.
    pub fn observe(&mut self, cycle: u64, inp: &[u32], out: &[u32]) {
        let [rst, rv, rr, ra, sv, mv, mr, ma, _, _] = self.h;
        if rst.get(inp) == 0 {
            return;
        }
        // Answers.
        let answered = sv.get(out);
        for p in 0..self.n {
            if answered >> p & 1 == 0 {
                continue;
            }
            match self.pending[p].take() {
                None => self.err(format!("cycle {cycle}: port {p} answered with no request")),
                Some(q) => {
                    let got_hit = q.mem_reads == 0;
                    if q.mem_reads > 1 || got_hit != q.want_hit {
                        self.err(format!(
                            "cycle {cycle}: port {p} address {:#x} (set {}, accepted at cycle \
                             {}): the reference says {}, the block read memory {} times",
                            q.addr,
                            self.plru.set_of(q.addr.into()),
                            q.cycle,
                            if q.want_hit { "hit" } else { "miss" },
                            q.mem_reads
                        ));
                    }
                    if q.want_hit {
                        self.hits += 1;
                    } else {
                        self.misses += 1;
                    }
                }
            }
        }
        // Memory reads: charged to the accepted requests of that line.
        if mv.get(out) != 0 && mr.get(inp) != 0 {
            let a = ma.get(out) as u32;
            let mut any = false;
            for q in self.pending.iter_mut().flatten() {
                if q.addr & !(self.line - 1) == a {
                    q.mem_reads += 1;
                    any = true;
                }
            }
            if !any {
                self.err(format!(
                    "cycle {cycle}: memory read of line {a:#x} that no request asked for"
                ));
            }
        }
        // Acceptances, in port order within a cycle (one per cycle for the blocking cache).
        let acc = rv.get(inp) & rr.get(out);
        for p in 0..self.n {
            if acc >> p & 1 == 1 {
                let addr = ra.words(inp)[p];
                let set = self.plru.set_of(addr.into());
                let full = self.plru.set_full(set);
                let (want_hit, _) = self.plru.access(addr.into());
                self.evictions += u64::from(!want_hit && full);
                if self.pending[p].is_some() {
                    self.err(format!("cycle {cycle}: port {p} accepted twice"));
                }
                self.pending[p] = Some(Pending {
                    addr,
                    cycle,
                    want_hit,
                    mem_reads: 0,
                });
            }
        }
    }

    /// Nothing accepted is still unanswered.
    pub fn idle(&self) -> bool {
        self.pending.iter().all(Option::is_none)
    }

    /// The block's `hits_o` / `misses_o` equal the reference's counts (call when idle).
    pub fn check_counters(&mut self, out: &[u32]) {
        let (h, m) = (self.h[8].get(out), self.h[9].get(out));
        if (h, m) != (self.plru.hits, self.plru.misses) {
            self.err(format!(
                "counters: hits {h}, misses {m}; the reference {} and {}",
                self.plru.hits, self.plru.misses
            ));
        }
    }
}

/// Stops offering new requests from `stop` on, so that the block drains. A request already on
/// offer stays until it is taken (valid/ready: withdrawing it is a protocol violation).
struct Drain<S> {
    inner: S,
    stop: u64,
    req_valid: PortHandle,
    req_ready: PortHandle,
    driven: u64,
}

impl<S: Stimulus> Stimulus for Drain<S> {
    fn drive(&mut self, cycle: u64, prev: &[u32], inp: &mut [u32]) {
        self.inner.drive(cycle, prev, inp);
        let held = self.driven & !self.req_ready.get(prev);
        if cycle >= self.stop {
            self.req_valid.set(inp, self.req_valid.get(inp) & held);
        }
        self.driven = self.req_valid.get(inp);
    }
}

/// Runs `dut` under the cache stimulus with the monitor; returns the monitor (drained, counters
/// checked).
pub fn monitored(
    dut: &mut dyn Dut,
    ports: &PortMap,
    cfg: CacheStimCfg,
    cycles: u64,
) -> CacheMonitor {
    let mut stim = Drain {
        inner: CacheStim::new(ports, PG_PROCESSORS, CACHE_LINE_BYTES, cfg),
        stop: cycles,
        req_valid: ports.handle("req_valid_i"),
        req_ready: ports.handle("req_ready_o"),
        driven: 0,
    };
    let mut mon = CacheMonitor::new(ports, PG_PROCESSORS, TreePlru::hardware());
    let mut idle_for = 0;
    let mut last = vec![0; ports.out_words()];
    let ran = run(dut, ports, &mut stim, cycles + 100_000, |c, inp, out| {
        mon.observe(c, inp, out);
        idle_for = if c >= cycles && mon.idle() {
            idle_for + 1
        } else {
            0
        };
        last.copy_from_slice(out);
        idle_for < 4
    });
    assert!(ran < cycles + 100_000, "{}: did not drain", dut.name());
    mon.check_counters(&last);
    mon
}
