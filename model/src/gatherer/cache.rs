//! The photon gatherer's set-associative cache in front of the photon-map memory (seed section
//! 7.3.4: the photon processors "share a cache"; the chapter gives no geometry or policy, so these
//! are ours, documented in docs/gatherer.md, "Cache").
//!
//! This is the functional (tag-only) cache: which accesses hit, which line is replaced, and the
//! counters. The RTL cycle model (`pm_pg_cache`) makes every tag and replacement decision
//! through this struct, and the bandwidth study reuses it, so both see the same policy.
//!
//! Policy: `sets = bytes / (line * ways)` sets indexed by `(addr / line) % sets`, tag
//! `addr / line / sets`; replacement by tree pseudo-LRU (`ways - 1` bits per set, heap order:
//! node 1 is the root, node `n` has children `2n` and `2n + 1`; a bit of 0 sends the victim
//! search left, 1 right; an access sets every bit on its path to point away from the accessed
//! way). Invalid ways are filled first, lowest index first. Allocate on every miss (read-only
//! cache, nothing is written back).

/// Why a cache geometry was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum CacheError {
    /// Line size not a power of two or smaller than one 16-byte record.
    #[error("cache line of {0} bytes: need a power of two of at least 16 bytes")]
    Line(usize),
    /// Ways not a power of two in 1..=32.
    #[error("{0} cache ways: need a power of two from 1 to 32")]
    Ways(usize),
    /// Total size not a power-of-two multiple of `line * ways`.
    #[error("cache of {bytes} bytes with {line}-byte lines and {ways} ways: need a power-of-two number of sets")]
    Sets {
        /// Total bytes asked for.
        bytes: usize,
        /// Line bytes.
        line: usize,
        /// Ways.
        ways: usize,
    },
}

/// Counters of a cache since construction (or the last [`SetAssocCache::clear_stats`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CacheStats {
    /// Accesses that found their line.
    pub hits: u64,
    /// Accesses that did not (each fetches one line).
    pub misses: u64,
    /// Bytes read from memory: `misses * line`.
    pub bytes_fetched: u64,
    /// Misses that replaced a valid line.
    pub evictions: u64,
}

impl CacheStats {
    /// Hits over accesses, 0 when there were none.
    pub fn hit_rate(&self) -> f64 {
        let n = self.hits + self.misses;
        if n == 0 {
            0.0
        } else {
            self.hits as f64 / n as f64
        }
    }
}

/// A set-associative, tree-pseudo-LRU, allocate-on-miss, tag-only cache.
#[derive(Clone, Debug)]
pub struct SetAssocCache {
    line: usize,
    ways: usize,
    sets: usize,
    /// `tags[set * ways + way]`, `None` when invalid.
    tags: Vec<Option<u64>>,
    /// Tree-PLRU bits of each set, bit `n` is node `n` (bit 0 unused).
    plru: Vec<u32>,
    stats: CacheStats,
}

impl SetAssocCache {
    /// A cache of `bytes` bytes in `line`-byte lines, `ways`-way set-associative.
    pub fn new(bytes: usize, line: usize, ways: usize) -> Result<Self, CacheError> {
        if !line.is_power_of_two() || line < 16 {
            return Err(CacheError::Line(line));
        }
        if !ways.is_power_of_two() || ways > 32 {
            return Err(CacheError::Ways(ways));
        }
        let sets = bytes / (line * ways);
        if sets == 0 || !sets.is_power_of_two() || sets * line * ways != bytes {
            return Err(CacheError::Sets { bytes, line, ways });
        }
        Ok(Self {
            line,
            ways,
            sets,
            tags: vec![None; sets * ways],
            plru: vec![0; sets],
            stats: CacheStats::default(),
        })
    }

    /// The gatherer's cache as built: [`crate::params::CACHE_BYTES`] etc.
    pub fn hardware() -> Self {
        use crate::params::{CACHE_BYTES, CACHE_LINE_BYTES, CACHE_WAYS};
        Self::new(CACHE_BYTES, CACHE_LINE_BYTES, CACHE_WAYS).expect("params.rs cache geometry")
    }

    /// Line bytes.
    pub fn line_bytes(&self) -> usize {
        self.line
    }
    /// Ways per set.
    pub fn ways(&self) -> usize {
        self.ways
    }
    /// Number of sets.
    pub fn sets(&self) -> usize {
        self.sets
    }
    /// Set index of a byte address.
    pub fn set_of(&self, byte_addr: u64) -> usize {
        ((byte_addr / self.line as u64) % self.sets as u64) as usize
    }
    /// Tag of a byte address.
    pub fn tag_of(&self, byte_addr: u64) -> u64 {
        byte_addr / self.line as u64 / self.sets as u64
    }

    /// The way holding `byte_addr`'s line, if any. Changes nothing.
    pub fn probe(&self, byte_addr: u64) -> Option<usize> {
        let (s, t) = (self.set_of(byte_addr), self.tag_of(byte_addr));
        (0..self.ways).find(|&w| self.tags[s * self.ways + w] == Some(t))
    }

    /// The way a miss in `set` would replace: the lowest invalid way, else the PLRU victim.
    pub fn victim(&self, set: usize) -> usize {
        if let Some(w) = (0..self.ways).find(|&w| self.tags[set * self.ways + w].is_none()) {
            return w;
        }
        let bits = self.plru[set];
        let mut node = 1usize;
        while node < self.ways {
            node = 2 * node + ((bits >> node) & 1) as usize;
        }
        node - self.ways
    }

    /// Mark `way` of `set` most recently used.
    pub fn touch(&mut self, set: usize, way: usize) {
        let mut bits = self.plru[set];
        let mut node = way + self.ways;
        while node > 1 {
            let parent = node / 2;
            // Point away from the child we came from.
            let came_right = node & 1 == 1;
            if came_right {
                bits &= !(1 << parent);
            } else {
                bits |= 1 << parent;
            }
            node = parent;
        }
        self.plru[set] = bits;
    }

    /// Install `byte_addr`'s line in the victim way of its set and touch it; returns the way.
    /// Counts nothing (the caller counted the miss).
    pub fn fill(&mut self, byte_addr: u64) -> usize {
        let s = self.set_of(byte_addr);
        let w = self.victim(s);
        self.tags[s * self.ways + w] = Some(self.tag_of(byte_addr));
        self.touch(s, w);
        w
    }

    /// One access: on a hit touch the way, on a miss fill the line. Counts it; true on a hit.
    pub fn access(&mut self, byte_addr: u64) -> bool {
        let s = self.set_of(byte_addr);
        match self.probe(byte_addr) {
            Some(w) => {
                self.touch(s, w);
                self.stats.hits += 1;
                true
            }
            None => {
                self.stats.misses += 1;
                self.stats.bytes_fetched += self.line as u64;
                if self.tags[s * self.ways + self.victim(s)].is_some() {
                    self.stats.evictions += 1;
                }
                self.fill(byte_addr);
                false
            }
        }
    }

    /// Count a hit or a miss without touching the tags (for a caller that drives
    /// [`Self::probe`] / [`Self::fill`] itself, like the cycle model).
    pub fn count(&mut self, hit: bool, evicts: bool) {
        if hit {
            self.stats.hits += 1;
        } else {
            self.stats.misses += 1;
            self.stats.bytes_fetched += self.line as u64;
            self.stats.evictions += u64::from(evicts);
        }
    }

    /// Whether a miss in `set` now would evict a valid line.
    pub fn would_evict(&self, set: usize) -> bool {
        self.tags[set * self.ways + self.victim(set)].is_some()
    }

    /// The counters.
    pub fn stats(&self) -> CacheStats {
        self.stats
    }

    /// Zero the counters (tags stay).
    pub fn clear_stats(&mut self) {
        self.stats = CacheStats::default();
    }

    /// Invalidate every line and reset the PLRU bits (counters stay).
    pub fn invalidate(&mut self) {
        self.tags.iter_mut().for_each(|t| *t = None);
        self.plru.iter_mut().for_each(|b| *b = 0);
    }

    /// The PLRU bits of `set` (bit `n` = tree node `n`), for the cycle model and tests.
    pub fn plru_bits(&self, set: usize) -> u32 {
        self.plru[set]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_geometries_are_refused() {
        assert_eq!(
            SetAssocCache::new(1024, 48, 2).unwrap_err(),
            CacheError::Line(48)
        );
        assert_eq!(
            SetAssocCache::new(1024, 8, 2).unwrap_err(),
            CacheError::Line(8)
        );
        assert_eq!(
            SetAssocCache::new(1024, 64, 3).unwrap_err(),
            CacheError::Ways(3)
        );
        assert!(matches!(
            SetAssocCache::new(3 * 64 * 2, 64, 2),
            Err(CacheError::Sets { .. })
        ));
        assert!(matches!(
            SetAssocCache::new(32, 64, 2),
            Err(CacheError::Sets { .. })
        ));
        let c = SetAssocCache::hardware();
        assert_eq!(
            c.sets() * c.ways() * c.line_bytes(),
            crate::params::CACHE_BYTES
        );
    }

    #[test]
    fn same_line_hits_and_counts() {
        let mut c = SetAssocCache::new(1024, 64, 2).unwrap();
        assert!(!c.access(0x100));
        assert!(c.access(0x13f));
        assert!(!c.access(0x140));
        let s = c.stats();
        assert_eq!(
            (s.hits, s.misses, s.bytes_fetched, s.evictions),
            (1, 2, 128, 0)
        );
        assert!((s.hit_rate() - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn two_way_plru_is_lru() {
        // 8 sets of 2 ways, lines of 16: addresses 0, 128, 256 map to set 0.
        let mut c = SetAssocCache::new(256, 16, 2).unwrap();
        let (a, b, d) = (0u64, 128, 256);
        assert!(!c.access(a));
        assert!(!c.access(b));
        assert!(c.access(a)); // b is now LRU
        assert!(!c.access(d)); // evicts b
        assert!(c.access(a));
        assert!(!c.access(b)); // evicts d (a was touched last)
        assert!(c.access(a));
        assert_eq!(c.stats().evictions, 2);
    }

    #[test]
    fn four_way_tree_plru_victims() {
        // One set of 4 ways.
        let mut c = SetAssocCache::new(64, 16, 4).unwrap();
        let l = |i: u64| i * 16;
        for i in 0..4 {
            assert!(!c.access(l(i)));
            assert_eq!(c.probe(l(i)), Some(i as usize));
        }
        // Access order 0,1,2,3: the tree points at way 0's half then way 0.
        assert_eq!(c.victim(0), 0);
        c.access(l(0));
        // Root now points right (ways 2,3); node 3 points away from 3 -> way 2.
        assert_eq!(c.victim(0), 2);
        assert!(!c.access(l(9)));
        assert_eq!(c.probe(l(9)), Some(2));
        // Each victim differs from the way just used.
        for i in 10..200u64 {
            let s = 0;
            let v = c.victim(s);
            c.access(l(i));
            assert_eq!(c.probe(l(i)), Some(v));
            assert_ne!(c.victim(s), v);
        }
    }

    #[test]
    fn direct_mapped() {
        let mut c = SetAssocCache::new(64, 16, 1).unwrap();
        assert!(!c.access(0));
        assert!(!c.access(64));
        assert!(!c.access(0));
        assert!(c.access(4));
        assert_eq!(c.victim(0), 0);
    }

    #[test]
    fn access_equals_probe_fill_count() {
        use rand::{Rng, SeedableRng};
        let seed = crate::sampling::seed_from_env("cache::access_equals_probe_fill_count", 7);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let mut a = SetAssocCache::new(2048, 32, 4).unwrap();
        let mut b = a.clone();
        for _ in 0..5000 {
            let addr = rng.random_range(0..16384u64);
            let hit_a = a.access(addr);
            let s = b.set_of(addr);
            let hit_b = match b.probe(addr) {
                Some(w) => {
                    b.touch(s, w);
                    true
                }
                None => {
                    let ev = b.would_evict(s);
                    b.fill(addr);
                    b.count(false, ev);
                    false
                }
            };
            if hit_b {
                b.count(true, false);
            }
            assert_eq!(hit_a, hit_b);
        }
        assert_eq!(a.stats(), b.stats());
    }
}
