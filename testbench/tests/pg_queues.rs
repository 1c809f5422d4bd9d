//! Lockstep of `pm_pg_queues` (the photon gatherer's queues and selector, seed section 7.3.4)
//! against `pm_model::hw::pg_queues::PgQueues`: random and adversarial traffic (every request
//! in one queue, queues filled to the brim by stalls of thousands of cycles, tile-end flushes,
//! the one-FIFO configuration), a flipped selector decision caught at its cycle and port.
//! Seeds from `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::pg_queues::{PgQueues, QueuesMutation, COUNT_W};
use pm_model::params::{FG_QUEUES, QUEUE_SLOTS};
use pm_model::sim::{get_bits, CycleModel};
use pm_testbench::harness::lockstep::{run, Injection, Options, Outcome, Stimulus};
use pm_testbench::stim::common::{HitPattern, ReadyPattern};
use pm_testbench::stim::pg_queues::{QueuesStim, QueuesStimCfg};
use pm_testbench::verilated::PM_PG_QUEUES;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn lockstep(cfg: QueuesStimCfg, cycles: u64, inject: Option<Injection>) -> Outcome {
    let mut m = PgQueues::new();
    let ports = m.ports().clone();
    let make = move || Box::new(QueuesStim::new(&ports, cfg.clone())) as Box<dyn Stimulus>;
    let opts = Options {
        cycles,
        inject,
        repro: "cargo test --release -p pm-testbench --test pg_queues".into(),
        ..Options::default()
    };
    run(&mut m, &PM_PG_QUEUES, &make, &opts).unwrap()
}

fn transfers(o: &Outcome, label: &str) -> u64 {
    o.transactions
        .iter()
        .find(|(l, _)| l == label)
        .map_or(0, |t| t.1)
}

/// Replays the stimulus on the model alone and returns (max fill of any hash queue, cycles with
/// a flush in progress, jobs per kind, tile ends).
fn coverage(cfg: QueuesStimCfg, cycles: u64) -> (usize, u64, [u64; 3], u64) {
    let mut m = PgQueues::new();
    let p = m.ports().clone();
    let mut stim = QueuesStim::new(&p, cfg);
    let (mut inp, mut out, mut prev) = (
        vec![0; p.in_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
    );
    let (counts, flush, jv, jr, jk) = (
        p.handle("counts_o"),
        p.handle("flush_o"),
        p.handle("job_valid_o"),
        p.handle("job_ready_i"),
        p.handle("job_kind_o"),
    );
    let (mut max_fill, mut flushing, mut kinds) = (0, 0, [0u64; 3]);
    for c in 0..cycles {
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        let w = counts.words(&out);
        for q in 0..FG_QUEUES {
            max_fill = max_fill.max(get_bits(w, q * COUNT_W, COUNT_W) as usize);
        }
        flushing += flush.get(&out);
        if jv.get(&out) != 0 && jr.get(&inp) != 0 {
            kinds[jk.get(&out) as usize] += 1;
        }
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
    }
    (max_fill, flushing, kinds, stim.tile_ends)
}

fn must_pass(o: &Outcome) {
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
}

#[test]
fn queues_random_traffic_in_lockstep() {
    let cfg = QueuesStimCfg::new(seed());
    let o = lockstep(cfg.clone(), 400_000, None);
    must_pass(&o);
    assert!(
        transfers(&o, "fg_valid_i/fg_ready_o") > 20_000,
        "{:?}",
        o.transactions
    );
    assert!(
        transfers(&o, "req_valid_i/req_ready_o") > 5_000,
        "{:?}",
        o.transactions
    );
    assert!(transfers(&o, "job_valid_o/job_ready_i") > 20_000);
    let (max_fill, flushing, kinds, ends) = coverage(cfg, 400_000);
    assert!(ends > 50, "tile ends: {ends}");
    assert_eq!(
        max_fill, QUEUE_SLOTS,
        "some hash queue must fill to the brim"
    );
    assert!(flushing > 1_000, "tile-end flushes: {flushing} cycles");
    assert!(kinds.iter().all(|&k| k > 1_000), "jobs per kind {kinds:?}");
}

#[test]
fn queues_every_request_in_one_queue() {
    let mut cfg = QueuesStimCfg::new(seed() ^ 0x11);
    cfg.pattern = HitPattern::OneCell;
    cfg.fg_rate = 256;
    cfg.drain = ReadyPattern::new(5000, 4);
    let o = lockstep(cfg.clone(), 150_000, None);
    must_pass(&o);
    let (max_fill, _, _, _) = coverage(cfg, 150_000);
    assert_eq!(max_fill, QUEUE_SLOTS);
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
        let (max_fill, _, kinds, ends) = coverage(cfg, 250_000);
        assert!(ends > 50, "tile ends: {ends}");
        assert!(kinds.iter().all(|&k| k > 500), "jobs per kind {kinds:?}");
        if !reorder {
            assert_eq!(max_fill, QUEUE_SLOTS, "the one FIFO fills");
        }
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

/// A mutated selector (ties to the highest index instead of the lowest) is caught at the first
/// cycle where its outputs differ from the faithful model's, on `sel_o`.
#[test]
fn queues_mutated_tie_break_is_caught_at_its_cycle() {
    let cfg = QueuesStimCfg::new(seed() ^ 0x33);
    // Where the two models first part, found by running them side by side.
    let mut good = PgQueues::new();
    let mut bad = PgQueues::new();
    bad.core_mut().mutation = Some(QueuesMutation::TieToHighest);
    let p = good.ports().clone();
    let mut stim = QueuesStim::new(&p, cfg.clone());
    let (mut inp, mut og, mut ob, mut prev) = (
        vec![0; p.in_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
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
    let mut m = PgQueues::new();
    m.core_mut().mutation = Some(QueuesMutation::TieToHighest);
    let ports = m.ports().clone();
    let make = move || Box::new(QueuesStim::new(&ports, cfg.clone())) as Box<dyn Stimulus>;
    let opts = Options {
        cycles: 100_000,
        ..Options::default()
    };
    let o = run(&mut m, &PM_PG_QUEUES, &make, &opts).unwrap();
    let mm = o.mismatch.expect("the mutation must be caught");
    assert_eq!(mm.cycle, first, "{mm}");
    assert!(mm.ports.iter().any(|d| d.port == "sel_o"), "{mm}");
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
    let p = m.ports().clone();
    let mut stim = QueuesStim::new(&p, cfg.clone());
    let (mut inp, mut out, mut prev) = (
        vec![0; p.in_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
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
