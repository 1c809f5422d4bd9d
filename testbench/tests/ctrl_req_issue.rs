//! Lockstep of `pm_ctrl_req_issue` (the controller's caustic and IS/Ravg requests, Table 7.4)
//! against `pm_model::hw::ctrl_req_issue::CtrlReqIssue`, every output every cycle, with a
//! scoreboard of every request against the golden model's: bursts of pixels under gatherer
//! stalls, every switch combination, pixels without hits; the port list against the
//! Verilated header, a flipped output bit caught at its cycle, and swapped request order in
//! the model caught at the first cycle it shows. Seeds from `PM_SEED` (printed).
#![cfg(pm_rtl)]

#[path = "common/ctrl.rs"]
mod ctrl;

use pm_model::hw::ctrl_req_issue::{CtrlReqIssue, ReqIssueMutation, ReqIssuePorts};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{Injection, Options, Outcome};
use pm_testbench::stim::common::ReadyPattern;
use pm_testbench::stim::ctrl_req_issue::{ReqIssueStim, ReqIssueStimCfg};
use pm_testbench::verilated::{Rtl, PM_CTRL_REQ_ISSUE};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

/// (requests, caustic requests, wrong results).
type Counts = (u64, u64, Vec<String>);

fn lockstep(
    c: ReqIssueStimCfg,
    inject: Option<Injection>,
    mutation: Option<ReqIssueMutation>,
) -> (Outcome, Counts) {
    lockstep_with(c, inject, mutation, None)
}

/// Pixels and requests to replay instead of random ones.
type Replay = Option<(Vec<Vec<u32>>, Vec<Vec<u32>>)>;

fn lockstep_with(
    c: ReqIssueStimCfg,
    inject: Option<Injection>,
    mutation: Option<ReqIssueMutation>,
    replay: Replay,
) -> (Outcome, Counts) {
    let mut m = CtrlReqIssue::new();
    m.mutation = mutation;
    let ports = m.ports().clone();
    ctrl::lockstep(
        &mut m,
        &PM_CTRL_REQ_ISSUE,
        &ctrl::options("ctrl_req_issue", 2_000_000, inject),
        move || match &replay {
            Some((px, req)) => ReqIssueStim::replay(&ports, c.clone(), px.clone(), req.clone()),
            None => ReqIssueStim::new(&ports, c.clone()),
        },
        |s: &ReqIssueStim| (s.requests, s.caustic, s.wrong.clone()),
    )
}

fn must_pass(o: &Outcome, c: &Counts) {
    ctrl::no_mismatch(o, &c.2, "requests differ from the golden model's");
    ctrl::stopped_by_the_stimulus(o);
}

#[test]
fn ports_match_the_verilated_header() {
    Rtl::check_ports(&PM_CTRL_REQ_ISSUE, &ReqIssuePorts::new().map).unwrap();
}

#[test]
fn pixels_in_lockstep_with_every_switch_setting() {
    let s = seed();
    println!("seed {s}");
    for (k, (caustic, is)) in [(true, true), (true, false), (false, true), (false, false)]
        .into_iter()
        .enumerate()
    {
        let mut cfg = ReqIssueStimCfg::new(s ^ k as u64, 1500);
        cfg.caustic = caustic;
        cfg.is = is;
        let (o, c) = lockstep(cfg, None, None);
        must_pass(&o, &c);
        // About 3/4 of the pixels hit (measured with seed 1: 1110 of 1500).
        let per = u64::from(caustic) + u64::from(is);
        assert!(
            c.0 >= 1000 * per && c.0 <= 1300 * per,
            "{caustic} {is}: {c:?}"
        );
        assert_eq!(c.1 * per, c.0 * u64::from(caustic), "{caustic} {is}");
    }
}

#[test]
fn every_pixel_hits_under_long_stalls() {
    let mut cfg = ReqIssueStimCfg::new(seed() ^ 0x51, 800);
    cfg.miss_every = 0;
    cfg.drain = ReadyPattern::new(3000, 6);
    let (o, c) = lockstep(cfg, None, None);
    must_pass(&o, &c);
    assert_eq!((c.0, c.1), (1600, 800));
}

#[test]
fn a_flipped_output_bit_is_caught_at_its_cycle() {
    ctrl::flips_are_caught_at_their_cycles(
        &[
            (700, "req_o", 100),
            (311, "req_valid_o", 0),
            (52, "px_ready_o", 0),
        ],
        |inject| lockstep(ReqIssueStimCfg::new(seed(), 800), Some(inject), None).0,
    );
}

/// The first cycle at which the mutated model's outputs differ from the clean model's.
fn first_difference(c: &ReqIssueStimCfg, mutation: ReqIssueMutation) -> u64 {
    let (mut a, mut b) = (CtrlReqIssue::new(), CtrlReqIssue::new());
    b.mutation = Some(mutation);
    let mut stim = ReqIssueStim::new(&a.ports().clone(), c.clone());
    ctrl::first_difference(&mut a, &mut b, &mut stim, 1_000_000)
}

#[test]
fn swapped_request_order_is_caught_where_it_shows() {
    let c = ReqIssueStimCfg::new(seed() ^ 3, 100);
    let want = first_difference(&c, ReqIssueMutation::SwapOrder);
    let (o, _) = lockstep(c, None, Some(ReqIssueMutation::SwapOrder));
    ctrl::caught_where_it_shows(&o, want, "SwapOrder");
}

/// Whole recorded tiles of both scenes (a small render of each with caching and importance
/// sampling on, the scenes' defaults otherwise): every tile's Table 7.2 packets replayed in
/// their order give exactly the recorded Table 7.4 requests, in their order.
#[test]
fn recorded_tiles_of_both_scenes_give_the_recorded_requests() {
    use pm_testbench::stim::ctrl_tile_store::record_scene;
    for scene in ["cornell_box.toml", "cornell_caustics.toml"] {
        let (sc, _, rec) = record_scene(
            scene,
            &[
                "global_photons=4000",
                "caustic_photons=4000",
                "final_gather_rays=4",
            ],
            32,
            32,
        )
        .unwrap();
        let run = sc.run();
        let mut total = 0;
        for (&t, _) in rec.tiles.iter() {
            let px = rec.stream(t, "rc_to_ctrl").to_vec();
            let req = rec.stream(t, "ctrl_to_pg").to_vec();
            let n = req.len() as u64;
            let mut cfg = ReqIssueStimCfg::new(seed() ^ u64::from(t), 0);
            cfg.caustic = rec.caustic;
            cfg.is = run.irradiance_cache || run.importance_sampling;
            let (o, c) = lockstep_with(cfg, None, None, Some((px, req)));
            must_pass(&o, &c);
            println!(
                "{scene} tile {t}: {n} requests, {} cycles, 0 mismatches",
                o.cycles
            );
            assert_eq!(c.0, n, "{scene} tile {t}");
            total += n;
        }
        assert_eq!(rec.tiles.len(), 4, "{scene}");
        // Both scenes issue IS/Ravg requests; only the caustics scene caustic ones.
        assert!(total > 500, "{scene}: {total} requests");
        assert_eq!(rec.caustic, scene == "cornell_caustics.toml");
    }
}

/// A pixel changed while it waits (a protocol violation) stops the run by the RTL's stability
/// assumption in that very cycle.
#[test]
fn a_pixel_changed_while_refused_trips_the_assumption() {
    let mut c = ReqIssueStimCfg::new(seed() ^ 0x5a, 400);
    c.violate_from = Some(300);
    let mut m = CtrlReqIssue::new();
    let ports = m.ports().clone();
    let (o, at) = ctrl::lockstep(
        &mut m,
        &PM_CTRL_REQ_ISSUE,
        &Options::default(),
        move || ReqIssueStim::new(&ports, c.clone()),
        |s: &ReqIssueStim| s.violated,
    );
    ctrl::assumption_fires_at(&o, at, "a pixel was refused after cycle 300");
}
