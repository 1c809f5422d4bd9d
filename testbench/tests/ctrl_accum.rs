//! Lockstep of `pm_ctrl_accum` (the controller's result accumulation and linked lists, seed
//! section 7.3.3) against `pm_model::hw::ctrl_accum::CtrlAccum`, every output every cycle,
//! with a scoreboard of every finished pixel against the golden tile loop's accumulators:
//! results in random and reverse order, all on one pixel back to back, every pixel linked,
//! reader stalls; the port list against the Verilated header, a flipped output bit caught at
//! its cycle, and a dropped link and a flipped weight bit in the model caught at the first
//! cycle they show. Seeds from `PM_SEED` (printed).
#![cfg(pm_rtl)]

#[path = "common/ctrl.rs"]
mod ctrl;

use pm_model::hw::ctrl_accum::{AccumMutation, AccumPorts, CtrlAccum};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{Injection, Outcome};
use pm_testbench::stim::common::ReadyPattern;
use pm_testbench::stim::ctrl_accum::{AccumStim, AccumStimCfg, ResultOrder, TileCmds};
use pm_testbench::verilated::{Rtl, PM_CTRL_ACCUM};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

/// (commands, links, pixels read, wrong results).
type Counts = (u64, u64, u64, Vec<String>);

fn lockstep(
    c: AccumStimCfg,
    inject: Option<Injection>,
    mutation: Option<AccumMutation>,
) -> (Outcome, Counts) {
    lockstep_with(c, inject, mutation, None)
}

/// Prepared tiles to replay instead of random ones.
type Replay = Option<Vec<TileCmds>>;

fn lockstep_with(
    c: AccumStimCfg,
    inject: Option<Injection>,
    mutation: Option<AccumMutation>,
    replay: Replay,
) -> (Outcome, Counts) {
    let mut m = CtrlAccum::new();
    m.mutation = mutation;
    let ports = m.ports().clone();
    ctrl::lockstep(
        &mut m,
        &PM_CTRL_ACCUM,
        &ctrl::options("ctrl_accum", 2_000_000, inject),
        move || match &replay {
            Some(t) => AccumStim::replay(&ports, c.clone(), t.clone()),
            None => AccumStim::new(&ports, c.clone()),
        },
        |s: &AccumStim| (s.commands, s.links, s.reads, s.wrong.clone()),
    )
}

fn must_pass(o: &Outcome, c: &Counts, reads: u64) {
    ctrl::no_mismatch(o, &c.3, "pixels differ from the golden accumulators");
    assert_eq!(c.2, reads, "stopped: {:?}", o.stopped);
}

#[test]
fn ports_match_the_verilated_header() {
    Rtl::check_ports(&PM_CTRL_ACCUM, &AccumPorts::new().map).unwrap();
}

#[test]
fn results_in_random_and_reverse_order_in_lockstep() {
    let s = seed();
    println!("seed {s}");
    for order in [ResultOrder::Random, ResultOrder::Reverse] {
        let mut cfg = AccumStimCfg::new(s, 3);
        cfg.order = order;
        let (o, c) = lockstep(cfg, None, None);
        must_pass(&o, &c, 3 * 256);
        assert!(c.1 > 100, "{order:?}: {} links", c.1);
    }
}

#[test]
fn one_pixel_back_to_back_and_every_pixel_linked_under_stalls() {
    let mut cfg = AccumStimCfg::new(seed() ^ 0x0e, 2);
    cfg.order = ResultOrder::OnePixel;
    cfg.drain = ReadyPattern::new(2000, 6);
    let (o, c) = lockstep(cfg, None, None);
    must_pass(&o, &c, 512);
    let mut cfg = AccumStimCfg::new(seed() ^ 0xa1, 2);
    cfg.all_linked = true;
    cfg.pixels = 100;
    let (o, c) = lockstep(cfg, None, None);
    must_pass(&o, &c, 200);
    // About 3/4 of the pixels are not records, each with one to four links.
    assert!(c.1 > 200, "{} links", c.1);
}

#[test]
fn a_flipped_output_bit_is_caught_at_its_cycle() {
    ctrl::flips_are_caught_at_their_cycles(
        &[
            (3500, "out_rgb_o", 20),
            (800, "cmd_ready_o", 0),
            (3600, "out_pixel_o", 1),
        ],
        |inject| {
            let mut cfg = AccumStimCfg::new(seed(), 2);
            cfg.results = 500;
            let (o, _) = lockstep(cfg, Some(inject), None);
            o
        },
    );
}

/// The first cycle at which the mutated model's outputs differ from the clean model's.
fn first_difference(c: &AccumStimCfg, mutation: AccumMutation) -> u64 {
    let (mut a, mut b) = (CtrlAccum::new(), CtrlAccum::new());
    b.mutation = Some(mutation);
    let mut stim = AccumStim::new(&a.ports().clone(), c.clone());
    ctrl::first_difference(&mut a, &mut b, &mut stim, 1_000_000)
}

/// A dropped link and a flipped weight bit show at the read-out of the dependent pixel (one
/// link per pixel, no other light: the pixel is the link's product).
#[test]
fn a_dropped_link_and_a_flipped_weight_bit_are_caught_where_they_show() {
    for m in [AccumMutation::DropLink, AccumMutation::FlipWeightBit(10)] {
        let mut c = AccumStimCfg::new(seed() ^ 9, 1);
        c.all_linked = true;
        c.max_links = 1;
        c.dark = true;
        c.results = 400;
        let want = first_difference(&c, m);
        let (o, _) = lockstep(c, None, Some(m));
        ctrl::caught_where_it_shows(&o, want, &format!("{m:?}"));
    }
}

/// Whole recorded tiles of both scenes (a small render of each, irradiance caching off so that
/// every pixel is its own results; importance sampling on): the recorded Table 7.2 packets and
/// Table 7.6 results, the results shuffled or reversed, give finished pixels bit-identical to
/// the golden render's image.
#[test]
fn recorded_tiles_of_both_scenes_finish_bit_identical_to_the_golden_render() {
    use pm_testbench::stim::ctrl_accum::recorded_tile_commands;
    use pm_testbench::stim::ctrl_tile_store::record_scene;
    use rand::SeedableRng;
    for scene in ["cornell_box.toml", "cornell_caustics.toml"] {
        let (sc, img, rec) = record_scene(
            scene,
            &[
                "global_photons=4000",
                "caustic_photons=4000",
                "final_gather_rays=4",
                "irradiance_cache=false",
            ],
            32,
            32,
        )
        .unwrap();
        let run = sc.run();
        let geo = (run.tile_width, run.tile_height, 32 / run.tile_width);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed());
        for reverse in [false, true] {
            let tiles: Vec<_> = rec
                .tiles
                .keys()
                .map(|&t| recorded_tile_commands(&rec, t, &img, geo, &mut rng, reverse))
                .collect();
            let reads: u64 = tiles.iter().map(|t| t.1.len() as u64).sum();
            assert_eq!(reads, 32 * 32, "{scene}");
            let (o, c) = lockstep_with(AccumStimCfg::new(seed(), 0), None, None, Some(tiles));
            must_pass(&o, &c, reads);
            println!(
                "{scene} reverse={reverse}: 4 tiles, {} commands, {} cycles, 0 mismatches",
                c.0, o.cycles
            );
            // Every pixel final-gathers: results outnumber pixels by about N_FG.
            assert!(c.0 > 4 * reads, "{scene}: {} commands", c.0);
        }
    }
}
