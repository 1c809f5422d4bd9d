//! A functional set-associative cache with LRU replacement in front of the photon-map memory
//! (seed section 7.3.4, Figure 7.3: the photon processors share one cache; the chapter gives
//! no geometry, so the defaults are `params::CACHE_*`). Untimed: it says only whether each
//! byte access hits, and counts what a miss fetches from memory (one whole line).
//!
//! Mapping: line `l = addr / line_bytes`, set `l mod sets`, tag `l / sets`; each set keeps up
//! to `ways` tags in recency order and evicts the least recently used one. The same API shape
//! as the gatherer's cycle-model cache (`gatherer::cache::SetAssocCache`, branch g2); the two
//! should become one.

use crate::params::{CACHE_BYTES, CACHE_LINE_BYTES, CACHE_WAYS};
use serde::Serialize;

/// Cache geometry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct CacheConfig {
    /// Total capacity in bytes (`sets * ways * line_bytes`).
    pub bytes: usize,
    /// Line size in bytes (a power of two).
    pub line_bytes: usize,
    /// Lines per set (associativity).
    pub ways: usize,
}

impl Default for CacheConfig {
    /// `params::CACHE_BYTES`, `CACHE_LINE_BYTES`, `CACHE_WAYS` (16 KiB, 64-byte lines, 4 ways).
    fn default() -> Self {
        CacheConfig {
            bytes: CACHE_BYTES,
            line_bytes: CACHE_LINE_BYTES,
            ways: CACHE_WAYS,
        }
    }
}

/// An impossible cache geometry.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CacheError {
    #[error("cache line of {0} bytes: must be a power of two")]
    Line(usize),
    #[error("cache of {0} ways: must be at least 1")]
    Ways(usize),
    #[error("cache of {bytes} bytes is not a whole number (>= 1) of sets of {ways} ways x {line_bytes}-byte lines")]
    Size {
        bytes: usize,
        line_bytes: usize,
        ways: usize,
    },
}

impl CacheConfig {
    /// Number of sets; errors on an impossible geometry.
    pub fn sets(&self) -> Result<usize, CacheError> {
        if self.line_bytes == 0 || !self.line_bytes.is_power_of_two() {
            return Err(CacheError::Line(self.line_bytes));
        }
        if self.ways == 0 {
            return Err(CacheError::Ways(self.ways));
        }
        let set_bytes = self.line_bytes.saturating_mul(self.ways);
        if self.bytes == 0 || self.bytes % set_bytes != 0 {
            return Err(CacheError::Size {
                bytes: self.bytes,
                line_bytes: self.line_bytes,
                ways: self.ways,
            });
        }
        Ok(self.bytes / set_bytes)
    }
}

/// What a cache has seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct CacheStats {
    /// Line accesses (a byte range spanning two lines is two accesses).
    pub accesses: u64,
    pub hits: u64,
    pub misses: u64,
    /// Misses that replaced a valid line.
    pub evictions: u64,
    /// Bytes fetched from memory: `misses * line_bytes`.
    pub bytes_fetched: u64,
}

impl CacheStats {
    /// `hits / accesses` (0 without accesses).
    pub fn hit_rate(&self) -> f64 {
        if self.accesses == 0 {
            0.0
        } else {
            self.hits as f64 / self.accesses as f64
        }
    }
}

/// The cache: per set, its valid tags, most recently used first.
#[derive(Clone, Debug)]
pub struct SetAssocCache {
    config: CacheConfig,
    sets: usize,
    line_shift: u32,
    tags: Vec<Vec<u64>>,
    stats: CacheStats,
}

impl SetAssocCache {
    /// An empty cache of `bytes` total, `line_bytes` lines, `ways` ways.
    pub fn new(bytes: usize, line_bytes: usize, ways: usize) -> Result<Self, CacheError> {
        Self::with_config(CacheConfig {
            bytes,
            line_bytes,
            ways,
        })
    }

    /// An empty cache of the given geometry.
    pub fn with_config(config: CacheConfig) -> Result<Self, CacheError> {
        let sets = config.sets()?;
        Ok(SetAssocCache {
            config,
            sets,
            line_shift: config.line_bytes.trailing_zeros(),
            tags: vec![Vec::with_capacity(config.ways); sets],
            stats: CacheStats::default(),
        })
    }

    pub fn config(&self) -> CacheConfig {
        self.config
    }

    /// Access the line holding byte `addr`; true on a hit. A miss fetches the line and makes
    /// it the most recently used of its set, evicting the least recently used if the set is
    /// full.
    pub fn access(&mut self, addr: u64) -> bool {
        let line = addr >> self.line_shift;
        let set = (line % self.sets as u64) as usize;
        let tag = line / self.sets as u64;
        let ways = self.config.ways;
        let s = &mut self.tags[set];
        self.stats.accesses += 1;
        if let Some(at) = s.iter().position(|&t| t == tag) {
            s[..=at].rotate_right(1);
            self.stats.hits += 1;
            return true;
        }
        self.stats.misses += 1;
        self.stats.bytes_fetched += self.config.line_bytes as u64;
        if s.len() == ways {
            s.pop();
            self.stats.evictions += 1;
        }
        s.insert(0, tag);
        false
    }

    /// Access every line of the byte range `addr .. addr + len` (`len >= 1`); returns the
    /// number of those line accesses that hit.
    pub fn access_range(&mut self, addr: u64, len: u64) -> u64 {
        let first = addr >> self.line_shift;
        let last = (addr + len.max(1) - 1) >> self.line_shift;
        (first..=last)
            .map(|l| u64::from(self.access(l << self.line_shift)))
            .sum()
    }

    pub fn stats(&self) -> CacheStats {
        self.stats
    }

    /// Whether the line holding `addr` is present (no state change).
    pub fn contains(&self, addr: u64) -> bool {
        let line = addr >> self.line_shift;
        let set = (line % self.sets as u64) as usize;
        self.tags[set].contains(&(line / self.sets as u64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_is_validated() {
        assert_eq!(CacheConfig::default().sets(), Ok(64));
        assert_eq!(
            SetAssocCache::new(1024, 48, 2).unwrap_err(),
            CacheError::Line(48)
        );
        assert_eq!(
            SetAssocCache::new(1024, 64, 0).unwrap_err(),
            CacheError::Ways(0)
        );
        assert!(matches!(
            SetAssocCache::new(1000, 64, 2),
            Err(CacheError::Size { .. })
        ));
        assert!(matches!(
            SetAssocCache::new(0, 64, 2),
            Err(CacheError::Size { .. })
        ));
    }

    #[test]
    fn lru_evicts_the_least_recently_used_way() {
        // One set of two ways, 16-byte lines: lines 0, 1, 2 all map to it.
        let mut c = SetAssocCache::new(32, 16, 2).unwrap();
        assert!(!c.access(0)); // miss 0
        assert!(!c.access(16)); // miss 1
        assert!(c.access(5)); // hit 0, now MRU
        assert!(!c.access(32)); // miss 2, evicts 1
        assert!(c.contains(0) && c.contains(32) && !c.contains(16));
        assert!(!c.access(16)); // miss 1, evicts 0
        assert!(!c.contains(0));
        let s = c.stats();
        assert_eq!((s.accesses, s.hits, s.misses, s.evictions), (5, 1, 4, 2));
        assert_eq!(s.bytes_fetched, 4 * 16);
        assert!((s.hit_rate() - 0.2).abs() < 1e-12);
    }

    #[test]
    fn sets_are_independent_and_ranges_span_lines() {
        // Two sets of one way, 8-byte lines.
        let mut c = SetAssocCache::new(16, 8, 1).unwrap();
        assert!(!c.access(0)); // line 0 -> set 0
        assert!(!c.access(8)); // line 1 -> set 1
        assert!(c.access(7) && c.access(15));
        // A 16-byte record at 4 spans lines 0, 1 and 2 (line 2 -> set 0, evicting line 0).
        assert_eq!(c.access_range(4, 16), 2);
        assert!(!c.contains(0) && c.contains(16) && c.contains(8));
    }
}
