//! Lockstep of `pm_pg_cache` (the photon gatherer's shared cache, seed section 7.3.4) against
//! `pm_model::hw::pg_cache::PgCache`: four processors with one outstanding record read
//! each, address patterns from all-hits to one-set thrashing, memory latencies with stalls of
//! thousands of cycles; every answered record checked against the memory's contents, and the
//! counters against the functional `SetAssocCache` replaying the accepted addresses.
//! Seeds from `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::gatherer::cache::SetAssocCache;
use pm_model::hw::pg_cache::PgCache;
use pm_model::params::{CACHE_LINE_BYTES, PG_PROCESSORS};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Injection, Options, Outcome, Stimulus};
use pm_testbench::stim::pg_cache::{AddrPattern, CacheStim, CacheStimCfg};
use pm_testbench::verilated::PM_PG_CACHE;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn lockstep(cfg: CacheStimCfg, cycles: u64, inject: Option<Injection>) -> Outcome {
    let mut m = PgCache::new();
    let ports = m.ports().clone();
    let make = move || {
        Box::new(CacheStim::new(
            &ports,
            PG_PROCESSORS,
            CACHE_LINE_BYTES,
            cfg.clone(),
        )) as Box<dyn Stimulus>
    };
    let opts = Options {
        cycles,
        inject,
        repro: "cargo test --release -p pm-testbench --test pg_cache".into(),
        ..Options::default()
    };
    run(&mut m, &PM_PG_CACHE, &make, &opts).unwrap()
}

/// Model alone: (records answered, longest memory latency, hits, misses), and the functional
/// cache fed the accepted addresses in acceptance order must agree on hits and misses.
fn replay(cfg: CacheStimCfg, cycles: u64) -> (u64, u64, u64, u64) {
    let mut m = PgCache::new();
    let p = m.ports().clone();
    let mut stim = CacheStim::new(&p, PG_PROCESSORS, CACHE_LINE_BYTES, cfg);
    let (mut inp, mut out, mut prev) = (
        vec![0; p.in_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
    );
    let (rv, rr, ra) = (
        p.handle("req_valid_i"),
        p.handle("req_ready_o"),
        p.handle("req_addr_i"),
    );
    let mut f = SetAssocCache::hardware();
    for c in 0..cycles {
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        let acc = rv.get(&inp) & rr.get(&out);
        for q in 0..PG_PROCESSORS {
            if acc >> q & 1 == 1 {
                f.access(ra.words(&inp)[q] as u64);
            }
        }
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
    }
    let s = m.core().stats();
    let fs = f.stats();
    // The last accepted request may still be in flight.
    assert!(
        fs.hits + fs.misses - (s.hits + s.misses) <= 1,
        "{fs:?} vs {s:?}"
    );
    (stim.answered, stim.longest_latency(), s.hits, s.misses)
}

fn must_pass(o: &Outcome) {
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
}

#[test]
fn cache_mixed_traffic_with_long_memory_stalls() {
    let cfg = CacheStimCfg::new(seed());
    let o = lockstep(cfg.clone(), 300_000, None);
    must_pass(&o);
    let (answered, longest, hits, misses) = replay(cfg, 300_000);
    println!("answered {answered}, longest latency {longest}, hits {hits}, misses {misses}");
    assert!(answered > 10_000, "answered {answered}");
    assert!(longest >= 1000, "longest memory latency {longest}");
    assert!(hits > 1000 && misses > 1000, "hits {hits} misses {misses}");
}

#[test]
fn cache_patterns_in_lockstep() {
    for (k, pat) in [AddrPattern::Small, AddrPattern::Large, AddrPattern::OneSet]
        .into_iter()
        .enumerate()
    {
        let mut cfg = CacheStimCfg::new(seed() ^ ((k as u64 + 1) * 0x100));
        cfg.pattern = pat;
        cfg.rate = 256;
        cfg.long_every = 0;
        let o = lockstep(cfg.clone(), 60_000, None);
        must_pass(&o);
        let (_, _, hits, misses) = replay(cfg, 60_000);
        match pat {
            AddrPattern::Small => assert!(hits > 10 * misses, "{hits} {misses}"),
            AddrPattern::Large => assert!(misses > 10 * hits, "{hits} {misses}"),
            _ => assert!(hits > 0 && misses > 0),
        }
    }
}

#[test]
fn cache_flipped_data_bit_is_caught() {
    for (cycle, port, bit) in [
        (3_000u64, "rsp_data_o", 77usize),
        (4_500, "mem_req_addr_o", 6),
    ] {
        // Find a cycle at or after `cycle` where the port is live: run the model alone.
        let cfg = CacheStimCfg::new(seed());
        let o = lockstep(
            cfg,
            20_000,
            Some(Injection {
                cycle,
                port: port.into(),
                bit,
            }),
        );
        let mm = o.mismatch.expect("caught");
        assert_eq!(mm.cycle, cycle, "{mm}");
        assert_eq!(mm.ports[0].port, port, "{mm}");
    }
}
