//! The photon gatherer's cache policy: the functional `SetAssocCache` (whose decisions the cycle
//! model of `pm_pg_cache` makes, checked by the replay of `tests/pg_cache.rs`; the RTL equals
//! the cycle model by lockstep) against an independent tree-PLRU reference written in
//! `tests/oracle/plru.rs` from docs/gatherer.md "Cache": every access's hit or miss and the way
//! a line lands in, over random address streams. Seeds from `PM_SEED` (printed).
// `mod oracle` uses the Verilated tops.
#![cfg(pm_rtl)]

mod oracle;

use oracle::plru::TreePlru;
use pm_model::gatherer::cache::SetAssocCache;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

/// Random accesses of several kinds: a working set that fits, one set thrashed by a few more
/// lines than it has ways, and uniform addresses, in phases.
fn address(g: &mut Pcg64, line: u64, sets: u64, ways: u64, phase: u64) -> u64 {
    match phase % 3 {
        0 => g.random_range(0..sets * ways / 2) * line + g.random_range(0..line),
        1 => (g.random_range(0..ways + 3) * sets + 5 % sets) * line,
        _ => g.random_range(0..1u64 << 24),
    }
}

/// `SetAssocCache` (the functional cache the cycle model decides with) against the reference
/// on every geometry the cache accepts from 1 to 16 ways: the same hit or miss on every access,
/// and after it the line in the same way.
#[test]
fn functional_cache_equals_the_tree_plru_reference() {
    let mut g = Pcg64::seed_from_u64(seed());
    for (bytes, line, ways) in [
        (16 * 1024, 64, 4),
        (1024, 16, 1),
        (2048, 32, 2),
        (4096, 64, 8),
        (8192, 16, 16),
        (512, 16, 32),
    ] {
        let mut f = SetAssocCache::new(bytes, line, ways).unwrap();
        let mut r = TreePlru::new(bytes, line, ways);
        let sets = (bytes / line / ways) as u64;
        let mut evictions = 0;
        for i in 0..60_000u64 {
            let a = address(&mut g, line as u64, sets, ways as u64, i / 2000);
            let set = r.set_of(a);
            let full = r.set_full(set);
            let (hit, way) = r.access(a);
            assert_eq!(
                f.access(a),
                hit,
                "{ways}-way, access {i} to {a:#x} (set {set}): hit/miss differs"
            );
            assert_eq!(
                f.probe(a),
                Some(way),
                "{ways}-way, access {i} to {a:#x}: way"
            );
            evictions += u64::from(full && !hit);
        }
        let s = f.stats();
        assert_eq!((s.hits, s.misses), (r.hits, r.misses));
        assert_eq!(s.evictions, evictions, "{ways}-way evictions");
        assert!(
            r.hits > 1000 && (ways == 1 || evictions > 1000),
            "{ways}-way: hits {}, evictions {evictions}",
            r.hits
        );
    }
}

/// The reference with its root decision flipped is told apart from the functional cache within
/// a few accesses: the comparison above can fail on a wrong PLRU bit.
#[test]
fn a_flipped_plru_bit_is_caught() {
    let mut g = Pcg64::seed_from_u64(seed() ^ 0x5);
    let mut f = SetAssocCache::hardware();
    let mut r = TreePlru::hardware();
    r.flip_root = true;
    let first = (0..10_000u64).find(|_| {
        let a = address(&mut g, 64, 64, 4, 1);
        let (hit, way) = r.access(a);
        f.access(a) != hit || f.probe(a) != Some(way)
    });
    println!("flipped root bit: first difference at access {first:?}");
    assert!(first.is_some_and(|i| i < 50), "{first:?}");
}
