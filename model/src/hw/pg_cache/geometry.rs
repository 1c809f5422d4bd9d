//! The cache's parameters (the RTL module's `NumPorts`, `IdW`, size, line, ways, banks, MSHRs)
//! and the widths and checks derived from them. Partners: `hw/pg_cache.rs` (the cache),
//! `rtl/pm_pg_cache.sv` (the same parameters and assertions).

use crate::gatherer::config::{PG_MEM_ID_W, PG_MSHR_ID_W};
use crate::params::{
    CACHE_BANKS, CACHE_BYTES, CACHE_LINE_BYTES, CACHE_MSHRS, CACHE_WAYS, PG_PROCESSORS,
};

/// The cache's parameters (the RTL module's).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CacheGeometry {
    /// Record-read ports (`NumPorts`).
    pub ports: usize,
    /// Read-tag bits per port (`IdW`).
    pub id_w: usize,
    pub bytes: usize,
    pub line: usize,
    pub ways: usize,
    pub banks: usize,
    /// MSHRs per bank.
    pub mshrs: usize,
}

impl CacheGeometry {
    /// As built (params.rs, gatherer/config.rs).
    pub const HARDWARE: CacheGeometry = CacheGeometry {
        ports: PG_PROCESSORS,
        id_w: PG_MEM_ID_W,
        bytes: CACHE_BYTES,
        line: CACHE_LINE_BYTES,
        ways: CACHE_WAYS,
        banks: CACHE_BANKS,
        mshrs: CACHE_MSHRS,
    };

    /// The package's `PG_MSHR_ID_W` is the hardware cache's memory tag width.
    const _MEM_ID: () = assert!(
        PG_MSHR_ID_W == (CACHE_BANKS * CACHE_MSHRS).trailing_zeros() as usize
            && (CACHE_BANKS * CACHE_MSHRS).is_power_of_two()
    );

    /// The hardware cache with `ports` record ports.
    pub fn with_ports(ports: usize) -> Self {
        CacheGeometry {
            ports,
            ..Self::HARDWARE
        }
    }

    pub fn sets(&self) -> usize {
        self.bytes / (self.line * self.ways)
    }
    pub fn sets_per_bank(&self) -> usize {
        self.sets() / self.banks
    }
    /// Width of the memory port's tags (`MemIdW`).
    pub fn mem_id_w(&self) -> usize {
        clog2(self.banks * self.mshrs).max(1)
    }
    /// Width of `mshrs_o` (`CntW`).
    pub fn count_w(&self) -> usize {
        clog2(self.banks * self.mshrs + 1)
    }
    pub(super) fn check(&self) {
        let p2 = |x: usize| x.is_power_of_two();
        assert!((1..=16).contains(&self.ports), "1 to 16 ports");
        assert!((1..=5).contains(&self.id_w), "1 to 5 id bits");
        assert!(
            p2(self.line) && self.line >= 16 && self.line <= 128,
            "line bytes"
        );
        assert!(p2(self.ways) && self.ways <= 16, "ways");
        assert!(
            p2(self.banks) && p2(self.mshrs) && self.mshrs <= 32,
            "banks, MSHRs"
        );
        assert!(self.banks * self.mshrs >= 2, "at least 2 MSHRs in all");
        assert!(
            p2(self.sets()) && self.sets() >= self.banks,
            "a power-of-two number of sets, at least one per bank"
        );
    }
}

fn clog2(x: usize) -> usize {
    if x <= 1 {
        0
    } else {
        (usize::BITS - (x - 1).leading_zeros()) as usize
    }
}
