//! Lockstep of `pm_pg_cache` (the photon gatherer's shared non-blocking cache, seed section
//! 7.3.4) against `pm_model::hw::pg_cache::PgCache`: four processors with up to eight tagged
//! reads outstanding each, address patterns from all-hits to one-set thrashing and shared
//! streams (merges), the DRAM model at its defaults and with long stalls. Every answer is
//! checked against the memory's contents by the stimulus; the model's decisions are replayed
//! into the functional `SetAssocCache`: every lookup's hit or miss, and every line's way, must
//! agree (hits and misses compared separately). Seeds from `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::gatherer::cache::SetAssocCache;
use pm_model::gatherer::memory::DramStalls;
use pm_model::hw::pg_cache::{CacheEvent, CacheGeometry, PgCache};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Injection, Options, Outcome, Stimulus};
use pm_testbench::stim::pg_cache::{AddrPattern, CacheStim, CacheStimCfg, CacheTally};
use pm_testbench::verilated::PM_PG_CACHE;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

const G: CacheGeometry = CacheGeometry::HARDWARE;

fn lockstep(cfg: CacheStimCfg, cycles: u64, inject: Option<Injection>) -> Outcome {
    let mut m = PgCache::new(G);
    let make = move || Box::new(CacheStim::new(G, cfg.clone())) as Box<dyn Stimulus>;
    let opts = Options {
        cycles,
        inject,
        repro: "cargo test --release -p pm-testbench --test pg_cache".into(),
        ..Options::default()
    };
    run(&mut m, &PM_PG_CACHE, &make, &opts).unwrap()
}

/// Hits, misses of the functional replay.
#[derive(Debug, Default)]
struct Replay {
    hits: u64,
    misses: u64,
    fills: u64,
}

/// Model alone with its event log; the log replayed into `SetAssocCache` must agree lookup for
/// lookup and fill for fill.
fn replay(cfg: CacheStimCfg, cycles: u64) -> (CacheTally, Replay, (u32, u32, u32)) {
    let mut m = PgCache::new(G);
    m.enable_log();
    let mut stim = CacheStim::new(G, cfg);
    let tally = stim.tally.clone();
    let p = m.ports().clone();
    let (mut inp, mut out, mut prev) = (
        vec![0; p.in_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
    );
    let mut f = SetAssocCache::new(G.bytes, G.line, G.ways).unwrap();
    let mut r = Replay::default();
    for c in 0..cycles {
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        m.tick(&inp);
        for ev in m.take_log() {
            match ev {
                CacheEvent::Lookup { cycle, addr, hit } => {
                    let w = f.probe(addr as u64);
                    assert_eq!(w.is_some(), hit, "cycle {cycle}: lookup {addr:#x}");
                    if let Some(w) = w {
                        f.touch(f.set_of(addr as u64), w);
                        r.hits += 1;
                    } else {
                        r.misses += 1;
                    }
                }
                CacheEvent::Fill { cycle, addr, way } => {
                    assert!(
                        f.probe(addr as u64).is_none(),
                        "cycle {cycle}: {addr:#x} twice"
                    );
                    assert_eq!(f.fill(addr as u64), way, "cycle {cycle}: fill {addr:#x}");
                    r.fills += 1;
                }
            }
        }
        std::mem::swap(&mut prev, &mut out);
    }
    let t = tally.borrow().clone();
    (t, r, m.counters())
}

fn must_pass(o: &Outcome) {
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
}

fn check_replay(cfg: &CacheStimCfg, cycles: u64) -> (CacheTally, Replay, (u32, u32, u32)) {
    let (t, r, (hits, misses, merges)) = replay(cfg.clone(), cycles);
    println!(
        "{:?}: {t:?}\n  replay {r:?}, counters hits {hits} misses {misses} merges {merges}",
        cfg.pattern
    );
    assert_eq!(r.hits, hits as u64, "hits");
    assert_eq!(r.misses, (misses + merges) as u64, "misses and merges");
    // Every fetched line was written, but the last few may still be in flight.
    assert!(r.fills <= misses as u64 && misses as u64 - r.fills <= (G.banks * G.mshrs) as u64);
    assert!(t.accepted - t.answered <= (G.ports << G.id_w) as u64);
    (t, r, (hits, misses, merges))
}

#[test]
fn cache_mixed_traffic_in_lockstep() {
    let cfg = CacheStimCfg::new(seed());
    must_pass(&lockstep(cfg.clone(), 200_000, None));
    let (t, r, _) = check_replay(&cfg, 200_000);
    assert!(t.answered > 50_000, "{t:?}");
    assert!(r.hits > 10_000 && r.misses > 5_000, "{r:?}");
    assert!(
        t.max_outstanding > 16,
        "several reads outstanding per port: {t:?}"
    );
}

#[test]
fn cache_patterns_in_lockstep() {
    for (k, pat) in [
        AddrPattern::Small,
        AddrPattern::Large,
        AddrPattern::OneSet,
        AddrPattern::Stream,
    ]
    .into_iter()
    .enumerate()
    {
        let mut cfg = CacheStimCfg::new(seed() ^ ((k as u64 + 1) * 0x100));
        cfg.pattern = pat;
        cfg.rate = 256;
        must_pass(&lockstep(cfg.clone(), 40_000, None));
        let (t, r, (_, fetches, merges)) = check_replay(&cfg, 40_000);
        match pat {
            // All hits once warm: every answer but the first 64 lines' is a 2-cycle hit.
            AddrPattern::Small => {
                assert!(r.misses < 400 && t.fast > t.answered - 400, "{t:?} {r:?}")
            }
            AddrPattern::Large => assert!(r.misses > 10 * r.hits, "{r:?}"),
            // Eight lines in one 4-way set: fetched again and again.
            AddrPattern::OneSet => assert!(r.hits > 0 && fetches > 500, "{r:?}"),
            AddrPattern::Stream => assert!(merges > 1000, "merges {merges}, {r:?}"),
            AddrPattern::Mixed => unreachable!(),
        }
    }
}

#[test]
fn cache_memory_stalls_in_lockstep() {
    let mut cfg = CacheStimCfg::new(seed() ^ 0x5157);
    cfg.mem.latency = 20;
    cfg.mem.bytes_per_cycle = 16;
    cfg.mem.queue = 6;
    cfg.mem.stalls = Some(DramStalls {
        ready_p: 0.6,
        jitter: 40,
        long_p: 0.005,
        long_max: 3000,
    });
    must_pass(&lockstep(cfg.clone(), 150_000, None));
    let (t, _, _) = check_replay(&cfg, 150_000);
    assert!(t.longest > 1000, "a long memory stall was seen: {t:?}");
    assert!(t.mem.refused > 100, "{t:?}");
}

#[test]
fn cache_flipped_bits_are_caught() {
    for (cycle, port, bit) in [
        (3_000u64, "rsp_data_o", 77usize),
        (3_001, "rsp_id_o", 1),
        (4_500, "mem_req_addr_o", 6),
        (5_000, "req_ready_o", 2),
    ] {
        let cfg = CacheStimCfg::new(seed());
        let o = lockstep(
            cfg,
            10_000,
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
