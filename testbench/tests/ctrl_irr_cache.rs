//! Lockstep of `pm_ctrl_irr_cache` (the controller's irradiance cache, seed section 7.3.3)
//! against `pm_model::hw::ctrl_irr_cache::CtrlIrrCache`, every output every cycle, with a
//! scoreboard against `controller::datapath::ic_lookup`: mixed tiles, every pixel linked,
//! every pixel a record (the list filled to 256), caching off, consumer stalls, the port list
//! against the Verilated header, and a flipped output bit caught at its cycle. Seeds from
//! `PM_SEED` (printed).
#![cfg(pm_rtl)]

#[path = "common/ctrl.rs"]
mod ctrl;

use pm_model::controller::datapath::CtrlConfig;
use pm_model::hw::ctrl_irr_cache::{CtrlIrrCache, IrrCachePorts, IrrMutation};
use pm_model::params::Params;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{Injection, Outcome};
use pm_testbench::stim::common::ReadyPattern;
use pm_testbench::stim::ctrl_irr_cache::{IrrCacheStim, IrrCacheStimCfg, Pattern};
use pm_testbench::verilated::{Rtl, PM_CTRL_IRR_CACHE};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn cfg() -> CtrlConfig {
    CtrlConfig::new(0.2, 0.1, 2.0, 0.1, 64, &Params::HARDWARE).unwrap()
}

/// (queries, links, final-gathering pixels, wrong results).
type Counts = (u64, u64, u64, Vec<String>);

fn lockstep(c: IrrCacheStimCfg, inject: Option<Injection>) -> (Outcome, Counts) {
    lockstep_mutated(c, inject, None)
}

fn lockstep_mutated(
    c: IrrCacheStimCfg,
    inject: Option<Injection>,
    mutation: Option<IrrMutation>,
) -> (Outcome, Counts) {
    let mut m = CtrlIrrCache::new();
    m.unit.mutation = mutation;
    let ports = m.ports().clone();
    ctrl::lockstep(
        &mut m,
        &PM_CTRL_IRR_CACHE,
        &ctrl::options("ctrl_irr_cache", 20_000_000, inject),
        move || IrrCacheStim::new(&ports, c.clone()),
        |s: &IrrCacheStim| (s.queries, s.links, s.fg, s.wrong.clone()),
    )
}

fn must_pass(o: &Outcome, c: &Counts, queries: u64) {
    ctrl::no_mismatch(o, &c.3, "results differ from the datapath");
    assert_eq!(c.0, queries, "stopped: {:?}", o.stopped);
    ctrl::stopped_by_the_stimulus(o);
}

#[test]
fn ports_match_the_verilated_header() {
    Rtl::check_ports(&PM_CTRL_IRR_CACHE, &IrrCachePorts::new().map).unwrap();
}

#[test]
fn mixed_tiles_in_lockstep() {
    let s = seed();
    println!("seed {s}");
    let (o, c) = lockstep(IrrCacheStimCfg::new(s, 6, cfg()), None);
    must_pass(&o, &c, 6 * 256);
    // Coverage, not correctness: both outcomes occur, several records per tile on average
    // (measured with seed 1: 2428 links, 33 records).
    assert!(c.1 > 500 && c.2 > 12, "{} links, {} records", c.1, c.2);
}

#[test]
fn every_pixel_linked_and_every_pixel_a_record() {
    let s = seed();
    let mut a = IrrCacheStimCfg::new(s ^ 1, 2, cfg());
    a.pattern = Pattern::AllLinked;
    a.drain = ReadyPattern::new(2000, 6);
    let (o, c) = lockstep(a, None);
    must_pass(&o, &c, 512);
    // One record per tile; every other pixel links to it alone.
    assert_eq!((c.1, c.2), (510, 2));
    let mut b = IrrCacheStimCfg::new(s ^ 2, 2, cfg());
    b.pattern = Pattern::AllRecords;
    let (o, c) = lockstep(b, None);
    must_pass(&o, &c, 512);
    assert_eq!((c.1, c.2), (0, 512));
}

#[test]
fn caching_off_makes_every_pixel_gather() {
    let mut a = IrrCacheStimCfg::new(seed() ^ 3, 1, cfg());
    a.enable = false;
    let (o, c) = lockstep(a, None);
    must_pass(&o, &c, 256);
    assert_eq!((c.1, c.2), (0, 256));
}

#[test]
fn a_flipped_output_bit_is_caught_at_its_cycle() {
    ctrl::flips_are_caught_at_their_cycles(
        &[
            (5000, "out_w_o", 4),
            (3001, "out_fg_o", 0),
            (77, "q_ready_o", 0),
        ],
        |inject| {
            let (o, _) = lockstep(IrrCacheStimCfg::new(seed(), 1, cfg()), Some(inject));
            o
        },
    );
}

/// The first cycle at which the mutated model's outputs differ from the clean model's, both
/// driven by the same stimulus (which sees the clean outputs, as it sees the RTL's in lockstep).
fn first_difference(c: &IrrCacheStimCfg, mutation: IrrMutation) -> u64 {
    let (mut a, mut b) = (CtrlIrrCache::new(), CtrlIrrCache::new());
    b.unit.mutation = Some(mutation);
    let mut stim = IrrCacheStim::new(&a.ports().clone(), c.clone());
    ctrl::first_difference(&mut a, &mut b, &mut stim, 5_000_000)
}

/// A dropped link and a flipped weight bit in the model are caught at the first cycle where
/// they show on a port.
#[test]
fn a_dropped_link_and_a_flipped_weight_bit_are_caught_where_they_show() {
    for m in [IrrMutation::DropLink, IrrMutation::FlipWeightBit(3)] {
        let c = IrrCacheStimCfg::new(seed() ^ 9, 1, cfg());
        let want = first_difference(&c, m);
        let (o, _) = lockstep_mutated(c, None, Some(m));
        ctrl::caught_where_it_shows(&o, want, &format!("{m:?}"));
    }
}
