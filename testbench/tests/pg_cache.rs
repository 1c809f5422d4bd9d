//! Lockstep of `pm_pg_cache` (the photon gatherer's shared cache, seed section 7.3.4) against
//! `pm_model::hw::pg_cache::PgCache`: four processors with one outstanding record read
//! each, address patterns from all-hits to one-set thrashing, memory latencies with stalls of
//! thousands of cycles; every answered record checked against the memory's contents, and every
//! request's hit or miss and the hit and miss counts against an independent tree-PLRU
//! reference (`tests/oracle/plru.rs`; the cycle model decides through `SetAssocCache`).
//! Seeds from `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

mod oracle;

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

/// Model alone, drained: (records answered, hits, misses). Each accepted request's hit or miss
/// on the ports is checked against the independent tree-PLRU reference (`tests/oracle/plru.rs`),
/// and the model's hit and miss counts, and its `hits_o`/`misses_o`, must equal the
/// reference's exactly, each on its own.
fn replay(cfg: CacheStimCfg, cycles: u64) -> (u64, u64, u64) {
    let p = PgCache::new().ports().clone();
    let mut dut = oracle::ModelDut(PgCache::new());
    let mon = oracle::plru::monitored(&mut dut, &p, cfg, cycles);
    assert!(mon.errors.is_empty(), "{}", mon.errors.join("\n"));
    let s = dut.0.core().stats();
    assert_eq!(s.hits, mon.plru.hits, "hits: model {s:?}");
    assert_eq!(s.misses, mon.plru.misses, "misses: model {s:?}");
    assert_eq!(s.evictions, mon.evictions, "evictions: model {s:?}");
    (mon.hits + mon.misses, mon.hits, mon.misses)
}

/// The longest memory latency the stimulus produced (model alone).
fn longest_latency(cfg: CacheStimCfg, cycles: u64) -> u64 {
    let mut m = PgCache::new();
    let p = m.ports().clone();
    let mut stim = CacheStim::new(&p, PG_PROCESSORS, CACHE_LINE_BYTES, cfg);
    let (mut inp, mut out, mut prev) = (
        vec![0; p.in_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
    );
    for c in 0..cycles {
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
    }
    stim.longest_latency()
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
    let longest = longest_latency(cfg.clone(), 300_000);
    let (answered, hits, misses) = replay(cfg, 300_000);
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
        let (_, hits, misses) = replay(cfg, 60_000);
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
