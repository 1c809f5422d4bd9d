//! Lockstep of the whole photon gatherer top `pm_photon_gatherer` against
//! `pm_model::hw::photon_gatherer::PhotonGatherer`, with the processor TEST DOUBLE
//! (`pm_pg_proc_double` / `ProcDouble`: the real processor is integrated separately). Every
//! result is checked by the scoreboard against the double's answers (conservation and values);
//! long memory stalls, long result backpressure, every request in one queue, the one-FIFO
//! configuration, the watchdog, a mutated selector. Seeds from `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::pg_proc_double::ProcDouble;
use pm_model::hw::pg_processor::{PgProcessor, PgProcessorPorts};
use pm_model::hw::pg_queues::QueuesMutation;
use pm_model::hw::photon_gatherer_double::{photon_gatherer_double, PhotonGathererDouble};
use pm_model::params::Params;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Options, Outcome, Stimulus};
use pm_testbench::stim::common::{HitPattern, ReadyPattern};
use pm_testbench::stim::photon_gatherer::{
    double_oracle, synthetic_image, synthetic_tiles, GathererCfg, GathererStim, Scoreboard, Tile,
};
use pm_testbench::verilated::{Rtl, PM_PG_PROCESSOR, PM_PG_PROC_DOUBLE, PM_PHOTON_GATHERER_DOUBLE};
use std::cell::RefCell;
use std::rc::Rc;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn model() -> PhotonGathererDouble {
    photon_gatherer_double()
}

/// Run in lockstep; returns the outcome and the scoreboard of the (last) stimulus.
fn lockstep(
    m: &mut PhotonGathererDouble,
    cfg: GathererCfg,
    tiles: Vec<Tile>,
    cycles: u64,
) -> (Outcome, Rc<RefCell<Scoreboard>>) {
    let ports = m.ports().clone();
    let tiles = Rc::new(tiles);
    let last: Rc<RefCell<Option<Rc<RefCell<Scoreboard>>>>> = Rc::new(RefCell::new(None));
    let l2 = last.clone();
    let make = move || {
        let s = GathererStim::new(
            &ports,
            cfg.clone(),
            tiles.clone(),
            double_oracle(),
            synthetic_image(),
        );
        *l2.borrow_mut() = Some(s.board.clone());
        Box::new(s) as Box<dyn Stimulus>
    };
    let opts = Options {
        cycles,
        repro: "cargo test --release -p pm-testbench --test photon_gatherer_double".into(),
        ..Options::default()
    };
    let o = run(m, &PM_PHOTON_GATHERER_DOUBLE, &make, &opts).unwrap();
    let b = last.borrow().clone().unwrap();
    (o, b)
}

fn must_finish(o: &Outcome, b: &Scoreboard, total: u64) {
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(
        o.stopped.as_deref(),
        Some("done"),
        "{:?} {:?}",
        o.stopped,
        b.errors
    );
    assert!(b.errors.is_empty(), "{:?}", b.errors);
    assert_eq!((b.accepted, b.results, b.outstanding), (total, total, 0));
}

fn total(t: &[Tile]) -> u64 {
    t.iter().map(|t| (t.fg.len() + t.req.len()) as u64).sum()
}

/// The double declares the processor's ports: both Verilated headers match the one map of
/// `PgProcessorPorts`, which both models (the top's processor slots) use.
#[test]
fn the_double_declares_the_processors_ports() {
    let p = PgProcessorPorts::new(&Params::HARDWARE);
    Rtl::check_ports(&PM_PG_PROCESSOR, &p.map).unwrap();
    Rtl::check_ports(&PM_PG_PROC_DOUBLE, &p.map).unwrap();
    assert_eq!(ProcDouble::new().ports(), &*p.map);
    assert_eq!(PgProcessor::new(&Params::HARDWARE).ports(), &*p.map);
}

#[test]
fn gatherer_random_tiles_with_memory_stalls_in_lockstep() {
    let s = seed();
    let tiles = synthetic_tiles(s, 6, 700, 60, HitPattern::FewCells);
    let cfg = GathererCfg::new(s).with_stalls(0.01, 3000);
    let n = total(&tiles);
    let (o, b) = lockstep(&mut model(), cfg, tiles, 3_000_000);
    let b = b.borrow();
    must_finish(&o, &b, n);
    assert!(b.mem.max_latency >= 1000, "{:?}", b.mem);
    println!("{} cycles for {n} requests", o.cycles);
}

#[test]
fn gatherer_one_queue_and_long_backpressure_in_lockstep() {
    let s = seed() ^ 0x44;
    let tiles = synthetic_tiles(s, 3, 600, 40, HitPattern::OneCell);
    let mut cfg = GathererCfg::new(s);
    cfg.res_ready = ReadyPattern::new(6000, 3);
    let n = total(&tiles);
    let (o, b) = lockstep(&mut model(), cfg, tiles, 3_000_000);
    must_finish(&o, &b.borrow(), n);
}

/// The one-FIFO configuration gives the same results (as a multiset) as hashed reordering.
#[test]
fn gatherer_one_fifo_gives_the_same_results() {
    let s = seed() ^ 0x55;
    let tiles = synthetic_tiles(s, 3, 500, 30, HitPattern::Spread);
    let n = total(&tiles);
    let mut seen = Vec::new();
    for reorder in [true, false] {
        let mut cfg = GathererCfg::new(s);
        cfg.reorder = reorder;
        let (o, b) = lockstep(&mut model(), cfg, tiles.clone(), 3_000_000);
        let b = b.borrow();
        must_finish(&o, &b, n);
        let mut r = b.seen.clone();
        r.sort();
        seen.push(r);
    }
    assert_eq!(seen[0], seen[1]);
}

/// Results never taken: the gatherer fills up and stops; the watchdog ends the run with a
/// description of the stuck state instead of hanging.
#[test]
fn gatherer_watchdog_reports_a_stuck_state() {
    let s = seed() ^ 0x66;
    let tiles = synthetic_tiles(s, 2, 3000, 10, HitPattern::OneCell);
    let mut cfg = GathererCfg::new(s);
    cfg.res_ready = ReadyPattern::new(u64::MAX / 4, 1_000_000);
    cfg.watchdog = 5_000;
    let (o, b) = lockstep(&mut model(), cfg, tiles, 1_000_000);
    assert!(o.mismatch.is_none());
    let why = o.stopped.expect("the watchdog must stop the run");
    assert!(why.starts_with("watchdog"), "{why}");
    assert!(
        why.contains("queue fills") && why.contains("processors busy 0b1111"),
        "{why}"
    );
    assert!(b.borrow().stuck.is_some());
    assert!(o.cycles < 100_000);
}

/// A mutated selector inside the top (ties to the highest queue) is caught at the first cycle
/// where the faithful and the mutated models part, on `sel_o`.
#[test]
fn gatherer_mutated_selector_is_caught_at_its_cycle() {
    let s = seed() ^ 0x77;
    let tiles = Rc::new(synthetic_tiles(s, 2, 400, 20, HitPattern::FewCells));
    let cfg = GathererCfg::new(s);
    let mut good = model();
    let mut bad = model();
    bad.core.queues.model.mutation = Some(QueuesMutation::TieToHighest);
    let p = good.ports().clone();
    let mut stim = GathererStim::new(
        &p,
        cfg.clone(),
        tiles.clone(),
        double_oracle(),
        synthetic_image(),
    );
    let (mut inp, mut og, mut ob, mut prev) = (
        vec![0; p.in_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
    );
    let mut first = None;
    for c in 0..500_000 {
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
    let mut m = model();
    m.core.queues.model.mutation = Some(QueuesMutation::TieToHighest);
    let (o, _) = lockstep(&mut m, cfg.clone(), (*tiles).clone(), 500_000);
    let mm = o.mismatch.expect("the mutation must be caught");
    assert_eq!(mm.cycle, first, "{mm}");
    assert!(mm.ports.iter().any(|d| d.port == "sel_o"), "{mm}");

    // The same with the model on its own thread: the fast path finds the cycle, the serial
    // replay reports it.
    let mutated = || {
        let mut m = model();
        m.core.queues.model.mutation = Some(QueuesMutation::TieToHighest);
        m
    };
    let ports = p.clone();
    let make = move || {
        Box::new(GathererStim::new(
            &ports,
            cfg.clone(),
            tiles.clone(),
            double_oracle(),
            synthetic_image(),
        )) as Box<dyn Stimulus>
    };
    let opts = Options {
        cycles: 500_000,
        ..Options::default()
    };
    let (_, o) = pm_testbench::harness::threaded::run(
        mutated(),
        &mutated,
        &PM_PHOTON_GATHERER_DOUBLE,
        &make,
        &opts,
    )
    .unwrap();
    let mm = o
        .mismatch
        .expect("the threaded run must catch the mutation");
    assert_eq!(mm.cycle, first, "{mm}");
    // And a faithful model passes on the threaded path to the end of the tiles.
    let (_, o) = pm_testbench::harness::threaded::run(
        model(),
        &model,
        &PM_PHOTON_GATHERER_DOUBLE,
        &make,
        &opts,
    )
    .unwrap();
    assert!(o.mismatch.is_none());
    assert_eq!(o.stopped.as_deref(), Some("done"));
}
