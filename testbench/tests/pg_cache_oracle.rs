//! The photon gatherer's cache (`pm_pg_cache`, its cycle model `pm_model::hw::pg_cache`, and
//! the functional `SetAssocCache` both share) against an independent tree-PLRU reference written
//! in `tests/oracle/plru.rs` from docs/gatherer.md "Cache": every access's hit or miss and the
//! way a line lands in, over random address streams (the functional cache), and every accepted
//! request's hit or miss as seen on the block's ports plus its counters (the cycle model and the
//! RTL). Seeds from `PM_SEED` (printed).
#![cfg(pm_rtl)]

mod oracle;

use oracle::plru::{monitored, CacheMonitor, TreePlru};
use oracle::{run, Dut, ModelDut, RtlDut};
use pm_model::gatherer::cache::SetAssocCache;
use pm_model::hw::pg_cache::PgCache;
use pm_model::params::{CACHE_LINE_BYTES, PG_PROCESSORS};
use pm_model::sim::{CycleModel, PortMap};
use pm_testbench::stim::pg_cache::{AddrPattern, CacheStim, CacheStimCfg};
use pm_testbench::verilated::PM_PG_CACHE;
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

fn check(dut: &mut dyn Dut, ports: &PortMap, label: &str) {
    for (k, pat) in [
        AddrPattern::Mixed,
        AddrPattern::OneSet,
        AddrPattern::Small,
        AddrPattern::Large,
    ]
    .into_iter()
    .enumerate()
    {
        let mut cfg = CacheStimCfg::new(seed() ^ (k as u64 * 0x77));
        cfg.pattern = pat;
        if pat != AddrPattern::Mixed {
            cfg.long_every = 0;
        }
        let m = monitored(dut, ports, cfg, 60_000);
        println!(
            "{label} {pat:?}: hits {}, misses {}, evictions {}",
            m.hits, m.misses, m.evictions
        );
        assert!(
            m.errors.is_empty(),
            "{label} {pat:?}:\n{}",
            m.errors.join("\n")
        );
        assert!(
            m.hits + m.misses > 1000,
            "{label} {pat:?}: requests answered"
        );
        match pat {
            AddrPattern::Small => assert!(m.hits > 10 * m.misses),
            AddrPattern::Large => assert!(m.misses > 10 * m.hits),
            _ => assert!(m.hits > 100 && m.evictions > 100, "{pat:?}"),
        }
    }
}

/// The cycle model's hits and misses, request by request, against the reference.
#[test]
fn cache_model_agrees_with_the_reference_request_by_request() {
    let ports = PgCache::new().ports().clone();
    let mut dut = ModelDut(PgCache::new());
    check(&mut dut, &ports, "model");
}

/// The RTL's, directly (not through the model).
#[test]
fn cache_rtl_agrees_with_the_reference_request_by_request() {
    let ports = PgCache::new().ports().clone();
    let mut dut = RtlDut::new(&PM_PG_CACHE, &ports);
    check(&mut dut, &ports, "RTL");
}

/// The monitor reports a block whose policy differs: the cycle model against a reference with
/// its root bit flipped.
#[test]
fn the_monitor_reports_a_different_policy() {
    let ports = PgCache::new().ports().clone();
    let mut dut = ModelDut(PgCache::new());
    let mut cfg = CacheStimCfg::new(seed());
    cfg.pattern = AddrPattern::OneSet;
    let mut stim = CacheStim::new(&ports, PG_PROCESSORS, CACHE_LINE_BYTES, cfg);
    let mut plru = TreePlru::hardware();
    plru.flip_root = true;
    let mut mon = CacheMonitor::new(&ports, PG_PROCESSORS, plru);
    run(&mut dut, &ports, &mut stim, 20_000, |c, i, o| {
        mon.observe(c, i, o);
        true
    });
    assert!(
        !mon.errors.is_empty(),
        "a flipped PLRU bit must be reported"
    );
    println!("{}", mon.errors[0]);
}
