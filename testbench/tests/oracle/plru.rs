//! A plain tree pseudo-LRU cache, written from docs/gatherer.md "Cache" and nothing else.
//! `SetAssocCache` (the functional cache the cycle model of `pm_pg_cache` decides every lookup
//! with, replayed by `tests/pg_cache.rs`) is held to it access by access in
//! `tests/pg_cache_oracle.rs`. (A port monitor of the blocking cache lived here; the
//! non-blocking cache's merges and replays make the order of its lookups its own, so the chain
//! is now RTL = cycle model (lockstep), cycle model's decisions = `SetAssocCache` (replay),
//! `SetAssocCache` = this reference.)
//!
//! Policy as documented: set `(addr / line) mod sets`; allocate on every miss; the lowest invalid
//! way first, else the tree's victim: a binary tree over the ways whose node bit 0 sends the
//! search to the lower half of its range and 1 to the upper half; every access (hit or fill)
//! sets the bits on its way's path to point away from that way. The tree here is kept per node
//! range `(lo, hi)`, not as a heap-indexed bit word like `SetAssocCache`.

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
