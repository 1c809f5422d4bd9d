//! Lockstep of `pm_pg_queues` (the photon gatherer's queues and selector, seed section 7.3.4)
//! against `pm_model::hw::pg_queues::PgQueues` (`tests/pg_queues_legacy.rs` does the same for
//! the policy before issue 10): random and adversarial traffic (every request
//! in one queue, queues filled to the brim, long output backpressure, tile ends, the one-FIFO
//! configuration, recorded request streams), flipped output bits and a mutated selector caught
//! at their cycle, a handshake violation caught by the SVA.
//!
//! The service order is also checked against an independent statement of the chapter's
//! policy, `pm_model::gatherer::queues::HashedQueues` (plain queues of request ids, no pointers,
//! arrays or prefetch): `stim::pg_queues::RefCheck` tells it each cycle's handshakes of the
//! cycle model and requires, request by request, that every job the model offers is the one the reference
//! serves, that the input readies are the reference's "queue not full", and that a job is
//! offered exactly when the reference has one (one bubble per selection). Seeds from `PM_SEED`
//! (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::pg_queues::{PgQueues, QueuesMutation};
use pm_model::params::{CIS_QUEUE_SLOTS, QUEUE_SLOTS};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Injection, Options, Outcome, Stimulus};
use pm_testbench::stim::common::{HitPattern, ReadyPattern, RESET_CYCLES};
use pm_testbench::stim::pg_queues::{replay, Coverage, QueuesStim, QueuesStimCfg};
use pm_testbench::verilated::{TopFns, PM_PG_QUEUES};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn lockstep_with(
    mut m: PgQueues,
    top: &'static TopFns,
    cfg: QueuesStimCfg,
    cycles: u64,
    inject: Option<Injection>,
) -> Outcome {
    let ports = m.p.clone();
    let make = move || Box::new(QueuesStim::new(&ports, cfg.clone())) as Box<dyn Stimulus>;
    let opts = Options {
        cycles,
        inject,
        repro: "cargo test --release -p pm-testbench --test pg_queues".into(),
        ..Options::default()
    };
    run(&mut m, top, &make, &opts).unwrap()
}

fn lockstep(cfg: QueuesStimCfg, cycles: u64, inject: Option<Injection>) -> Outcome {
    lockstep_with(PgQueues::new(), &PM_PG_QUEUES, cfg, cycles, inject)
}

fn must_pass(o: &Outcome) {
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
}

fn transfers(o: &Outcome, label: &str) -> u64 {
    o.transactions
        .iter()
        .find(|(l, _)| l == label)
        .map_or(0, |t| t.1)
}

/// The reference agrees with the model over the whole run.
fn replay_ok(cfg: QueuesStimCfg, cycles: u64) -> Coverage {
    let cov = replay(&mut PgQueues::new(), cfg, cycles).unwrap_or_else(|e| panic!("{e}"));
    println!("{cov:?}");
    cov
}

#[test]
fn queues_random_traffic_in_lockstep_and_in_reference_order() {
    let cfg = QueuesStimCfg::new(seed());
    let o = lockstep(cfg.clone(), 400_000, None);
    must_pass(&o);
    assert!(
        transfers(&o, "fg_valid_i/fg_ready_o") > 20_000,
        "{:?}",
        o.transactions
    );
    // Controller requests are served only while every hash queue is empty (final gathers
    // first, no flush at tile ends), so the req port moves less than the fg port: 3 604 at
    // seed 1.
    assert!(
        transfers(&o, "req_valid_i/req_ready_o") > 2_000,
        "{:?}",
        o.transactions
    );
    assert!(transfers(&o, "job_valid_o/job_ready_i") > 20_000);
    let c = replay_ok(cfg, 400_000);
    assert!(c.tile_ends > 50, "tile ends: {}", c.tile_ends);
    assert_eq!(
        c.max_fill, QUEUE_SLOTS,
        "some hash queue must fill to the brim"
    );
    assert_eq!(
        c.max_cis_fill, CIS_QUEUE_SLOTS,
        "a controller queue must fill"
    );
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
    assert!(c.full_refusals > 1_000);
    assert!(c.bypass_cycles > 100, "bypass: {}", c.bypass_cycles);
    // Two tiles in flight: the next tile's final gathers enter while the last tile's wait.
    assert!(c.overlapping_pushes > 1_000, "{}", c.overlapping_pushes);
    // Drain until empty: a selected caustic or IS/Ravg queue is not left for waiting final
    // gathers.
    assert!(c.cis_jobs_with_fg_waiting > 100);
    assert_eq!(c.flush_cycles, 0);
}

#[test]
fn queues_every_request_in_one_queue() {
    let mut cfg = QueuesStimCfg::new(seed() ^ 0x11);
    cfg.pattern = HitPattern::OneCell;
    cfg.fg_rate = 256;
    cfg.drain = ReadyPattern::new(5000, 4);
    let o = lockstep(cfg.clone(), 150_000, None);
    must_pass(&o);
    let c = replay_ok(cfg, 150_000);
    assert_eq!(c.max_fill, QUEUE_SLOTS);
    assert!(c.full_refusals > 10_000, "{}", c.full_refusals);
}

/// The consumer stalls for up to 20 000 cycles at a time: every queue fills to the brim and
/// stays there; offers are held for thousands of cycles.
#[test]
fn queues_under_long_output_backpressure() {
    let cfg = QueuesStimCfg::backpressure(seed() ^ 0x66);
    let o = lockstep(cfg.clone(), 500_000, None);
    must_pass(&o);
    let c = replay_ok(cfg, 500_000);
    assert!(c.longest_refusal > 5_000, "{}", c.longest_refusal);
    assert_eq!(c.max_cis_fill, CIS_QUEUE_SLOTS);
    assert_eq!(c.max_fill, QUEUE_SLOTS);
    assert!(
        c.jobs.iter().all(|&k| k > 300),
        "jobs per kind {:?}",
        c.jobs
    );
}

#[test]
fn queues_one_fifo_configuration_and_spread_hits() {
    for reorder in [false, true] {
        let mut cfg = QueuesStimCfg::new(seed() ^ 0x22);
        cfg.reorder = reorder;
        cfg.pattern = HitPattern::Spread;
        cfg.tile_len = 300;
        let o = lockstep(cfg.clone(), 250_000, None);
        must_pass(&o);
        let c = replay_ok(cfg, 250_000);
        assert!(c.tile_ends > 50, "tile ends: {}", c.tile_ends);
        // Controller requests are served only while every hash queue is empty: with spread
        // hits that is rare (110 and 115 jobs at seed 1).
        assert!(
            c.jobs[0] > 10_000 && c.jobs[1] > 50 && c.jobs[2] > 50,
            "jobs per kind {:?}",
            c.jobs
        );
        if !reorder {
            assert_eq!(c.max_fill, QUEUE_SLOTS, "the one FIFO fills");
        }
    }
}

/// A small render's recorded request streams (`render --record`, 4 tiles of 16 x 16), tile by
/// tile with tile ends, in lockstep and in reference order.
#[test]
fn queues_on_recorded_streams() {
    for name in ["cornell_box.toml", "cornell_caustics.toml"] {
        let (cfg, n) = QueuesStimCfg::recorded(name, seed() ^ 0x77);
        let c = replay_ok(cfg.clone(), 40 * n as u64 + 100_000);
        assert_eq!(
            c.jobs.iter().sum::<u64>() as usize,
            n,
            "{name}: every request served"
        );
        assert!(c.tile_ends >= 4 && c.max_fill == QUEUE_SLOTS, "{name}");
        assert!(c.overlapping_pushes > 0, "{name}: tiles overlap");
        let o = lockstep(cfg, c.cycles + RESET_CYCLES + 10, None);
        must_pass(&o);
    }
}

/// A one-bit change of the model's selection (`sel_o`) or of its datapath (`job_bits_o`) is
/// caught at that cycle on that port alone.
#[test]
fn queues_flipped_selector_or_data_bit_is_caught() {
    let seed = seed();
    for (cycle, port, bit) in [
        (5_000u64, "sel_o", 0usize),
        (7_777, "job_bits_o", 201),
        (900, "job_kind_o", 1),
    ] {
        let o = lockstep(
            QueuesStimCfg::new(seed),
            10_000,
            Some(Injection {
                cycle,
                port: port.into(),
                bit,
            }),
        );
        let mm = o.mismatch.expect("the flipped bit must be caught");
        assert_eq!(mm.cycle, cycle, "{mm}");
        assert_eq!(mm.ports.len(), 1, "{mm}");
        assert_eq!(mm.ports[0].port, port);
    }
}

fn mutated() -> PgQueues {
    let mut m = PgQueues::new();
    m.mutation = Some(QueuesMutation::TieToHighest);
    m
}

/// A mutated selector (ties to the highest index instead of the lowest) is caught by lockstep
/// at the first cycle where its outputs differ from the faithful model's, on `sel_o`; and the
/// reference rejects the mutated model's service order.
#[test]
fn queues_mutated_tie_break_is_caught_at_its_cycle() {
    let cfg = QueuesStimCfg::new(seed() ^ 0x33);
    // Where the two models first part, found by running them side by side.
    let mut good = PgQueues::new();
    let mut bad = mutated();
    let p = good.p.clone();
    let mut stim = QueuesStim::new(&p, cfg.clone());
    let (mut inp, mut og, mut ob, mut prev) = (
        vec![0; p.map.in_words()],
        vec![0; p.map.out_words()],
        vec![0; p.map.out_words()],
        vec![0; p.map.out_words()],
    );
    let mut first = None;
    for c in 0..100_000 {
        stim.drive(c, &prev, &mut inp);
        good.eval(&inp, &mut og);
        bad.eval(&inp, &mut ob);
        if og != ob {
            first = Some(c);
            break;
        }
        good.tick(&inp);
        bad.tick(&inp);
        std::mem::swap(&mut prev, &mut og);
    }
    let first = first.expect("the stimulus must reach a tie");
    let o = lockstep_with(mutated(), &PM_PG_QUEUES, cfg.clone(), 100_000, None);
    let mm = o.mismatch.expect("the mutation must be caught");
    assert_eq!(mm.cycle, first, "{mm}");
    assert!(mm.ports.iter().any(|d| d.port == "sel_o"), "{mm}");
    // The reference: the mutated model offers the wrong queue's head in the cycle its wrong
    // pick takes effect, the same cycle.
    let e = replay(&mut mutated(), cfg, 100_000).expect_err("the reference must reject it");
    println!("reference: {e}");
    let pm_testbench::error::Error::Reference { cycle: at, .. } = e else {
        panic!("not a reference disagreement: {e}")
    };
    assert_eq!(at, first, "{e}");
}

/// A producer that changes its word while it is refused breaks the handshake: the RTL's SVA
/// (`a_fg_stable`) stops the run within a cycle of the violation.
#[test]
fn queues_handshake_violation_trips_the_sva() {
    let mut cfg = QueuesStimCfg::new(seed() ^ 0x44);
    cfg.pattern = HitPattern::OneCell;
    cfg.fg_rate = 256;
    cfg.violate_from = Some(20_000);
    // Where the stimulus makes the violation (model alone).
    let mut m = PgQueues::new();
    let p = m.p.clone();
    let mut stim = QueuesStim::new(&p, cfg.clone());
    let (mut inp, mut out, mut prev) = (
        vec![0; p.map.in_words()],
        vec![0; p.map.out_words()],
        vec![0; p.map.out_words()],
    );
    for c in 0..200_000 {
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
        if stim.violated_at.is_some() {
            break;
        }
    }
    let at = stim
        .violated_at
        .expect("the stimulus must reach a refused word");
    let o = lockstep(cfg, 200_000, None);
    let mm = o.mismatch.expect("the SVA must stop the run");
    assert!(mm.sva, "{mm}");
    assert!(
        mm.cycle >= at && mm.cycle <= at + 1,
        "violation at {at}: {mm}"
    );
}
