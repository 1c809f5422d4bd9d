//! The bandwidth study's cache: the photon gatherer's own functional cache
//! ([`crate::gatherer::cache::SetAssocCache`], tree pseudo-LRU, the replacement policy the RTL
//! and its cycle model use), with a geometry the study can vary and the counters its report
//! carries (seed section 7.3.4, Figure 7.3; the chapter gives no geometry, so the defaults are
//! `params::CACHE_*`). Untimed: it says only whether each record read hits, and counts what a
//! miss fetches from memory (one whole line).

pub use crate::gatherer::cache::{CacheError, SetAssocCache};
use crate::params::{CACHE_BYTES, CACHE_LINE_BYTES, CACHE_WAYS};
use serde::Serialize;

/// Cache geometry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct CacheConfig {
    /// Total capacity in bytes (`sets * ways * line_bytes`).
    pub bytes: usize,
    /// Line size in bytes (a power of two, at least one 16-byte record).
    pub line_bytes: usize,
    /// Lines per set (associativity, a power of two).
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

impl CacheConfig {
    /// An empty cache of this geometry; errors on one the gatherer's cache cannot have.
    pub fn build(&self) -> Result<SetAssocCache, CacheError> {
        SetAssocCache::new(self.bytes, self.line_bytes, self.ways)
    }

    /// Number of sets; errors on an impossible geometry.
    pub fn sets(&self) -> Result<usize, CacheError> {
        self.build().map(|c| c.sets())
    }
}

/// What a cache has seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct CacheStats {
    /// Record reads (a 16-byte record never spans two lines).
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

impl From<crate::gatherer::cache::CacheStats> for CacheStats {
    fn from(s: crate::gatherer::cache::CacheStats) -> Self {
        CacheStats {
            accesses: s.hits + s.misses,
            hits: s.hits,
            misses: s.misses,
            evictions: s.evictions,
            bytes_fetched: s.bytes_fetched,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_is_validated_by_the_gatherers_cache() {
        // 64 KiB, 64-byte lines, 4 ways.
        assert_eq!(CacheConfig::default().sets(), Ok(256));
        for (bytes, line, ways) in [(1024, 48, 2), (1024, 64, 0), (1000, 64, 2), (0, 64, 2)] {
            let c = CacheConfig {
                bytes,
                line_bytes: line,
                ways,
            };
            assert!(c.sets().is_err(), "{c:?}");
        }
    }

    #[test]
    fn stats_count_accesses() {
        let mut c = CacheConfig {
            bytes: 128,
            line_bytes: 64,
            ways: 2,
        }
        .build()
        .unwrap();
        assert!(!c.access(0));
        assert!(c.access(16));
        assert!(!c.access(64));
        assert!(!c.access(128));
        let s = CacheStats::from(c.stats());
        assert_eq!((s.accesses, s.hits, s.misses), (4, 1, 3));
        assert_eq!(s.bytes_fetched, 3 * 64);
        assert_eq!(s.evictions, 1);
    }
}
