//! Lockstep of `pm_pg_queues_legacy` (the photon gatherer's queues and selector, seed section
//! 7.3.4, with the policy before issue 10: caustic and IS/Ravg jobs pre-empted by waiting final
//! gathers, a flush at every tile end) against `pm_model::hw::pg_queues_legacy`, and its service
//! order against the reference `HashedQueues` under `QueuePolicy::LEGACY`
//! (`stim::pg_queues::RefCheck`): random traffic with tile ends, long output backpressure,
//! recorded request streams. `tests/pg_queues.rs` tests the chapter's policy. Seeds from
//! `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::gatherer::queues::QueuePolicy;
use pm_model::hw::pg_queues_legacy::pg_queues_legacy;
use pm_model::params::{CIS_QUEUE_SLOTS, QUEUE_SLOTS};
use pm_testbench::harness::lockstep::{run, Options, Outcome, Stimulus};
use pm_testbench::stim::common::RESET_CYCLES;
use pm_testbench::stim::pg_queues::{replay, Coverage, QueuesStim, QueuesStimCfg};
use pm_testbench::verilated::PM_PG_QUEUES_LEGACY;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn lockstep(cfg: QueuesStimCfg, cycles: u64) -> Outcome {
    let mut m = pg_queues_legacy();
    assert_eq!(m.policy(), QueuePolicy::LEGACY);
    let ports = m.p.clone();
    let make = move || Box::new(QueuesStim::new(&ports, cfg.clone())) as Box<dyn Stimulus>;
    let opts = Options {
        cycles,
        repro: "cargo test --release -p pm-testbench --test pg_queues_legacy".into(),
        ..Options::default()
    };
    let o = run(&mut m, &PM_PG_QUEUES_LEGACY, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    o
}

/// The reference (legacy policy) agrees with the model over the whole run.
fn replay_ok(cfg: QueuesStimCfg, cycles: u64) -> Coverage {
    let cov = replay(&mut pg_queues_legacy(), cfg, cycles).unwrap_or_else(|e| panic!("{e}"));
    println!("{cov:?}");
    cov
}

#[test]
fn legacy_queues_random_traffic_in_lockstep_and_in_reference_order() {
    let cfg = QueuesStimCfg::new(seed() ^ 0x55);
    lockstep(cfg.clone(), 300_000);
    let c = replay_ok(cfg, 300_000);
    assert!(c.tile_ends > 50, "tile ends: {}", c.tile_ends);
    assert!(
        c.flush_cycles > 1_000,
        "tile-end flushes: {} cycles",
        c.flush_cycles
    );
    assert_eq!(c.overlapping_pushes, 0, "the flush keeps tiles apart");
    assert_eq!(c.max_fill, QUEUE_SLOTS);
    assert!(
        c.jobs.iter().all(|&k| k > 1_000),
        "jobs per kind {:?}",
        c.jobs
    );
    assert!(
        c.tied_selections > 100,
        "ties decided: {}",
        c.tied_selections
    );
    assert!(c.bypass_cycles > 100, "bypass: {}", c.bypass_cycles);
}

/// Stalled flushes: the fg input stays closed while the consumer stalls.
#[test]
fn legacy_queues_under_long_output_backpressure() {
    let cfg = QueuesStimCfg::backpressure(seed() ^ 0x66);
    lockstep(cfg.clone(), 500_000);
    let c = replay_ok(cfg, 500_000);
    assert!(c.longest_refusal > 5_000, "{}", c.longest_refusal);
    assert_eq!(c.max_cis_fill, CIS_QUEUE_SLOTS);
    assert!(c.flush_cycles > 100_000, "{}", c.flush_cycles);
    assert!(
        c.jobs.iter().all(|&k| k > 300),
        "jobs per kind {:?}",
        c.jobs
    );
}

#[test]
fn legacy_queues_on_recorded_streams() {
    for name in ["cornell_box.toml", "cornell_caustics.toml"] {
        let (cfg, n) = QueuesStimCfg::recorded(name, seed() ^ 0x77);
        let c = replay_ok(cfg.clone(), 40 * n as u64 + 100_000);
        assert_eq!(
            c.jobs.iter().sum::<u64>() as usize,
            n,
            "{name}: every request served"
        );
        assert!(c.tile_ends >= 4 && c.flush_cycles > 0, "{name}");
        assert_eq!(c.overlapping_pushes, 0, "{name}");
        lockstep(cfg, c.cycles + RESET_CYCLES + 10);
    }
}
