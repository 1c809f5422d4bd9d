//! Lockstep of `pm_ctrl_ray_store` (the controller's final-gather ray store and
//! direction-binned reordering, seed section 7.3.3) against
//! `pm_model::hw::ctrl_ray_store::CtrlRayStore`, every output every cycle, with a scoreboard
//! of the send order against `controller::reorder::send_order`: mixed tiles with every grid
//! from 1 to 8 bins per axis, empty tiles, every ray in one bin, a full 16384-ray tile under
//! stalls; the port list against the Verilated header, a flipped output bit caught at its
//! cycle, and a swapped bin in the model caught at the first cycle it shows. Seeds from
//! `PM_SEED` (printed).
#![cfg(pm_rtl)]

#[path = "common/ctrl.rs"]
mod ctrl;

use pm_model::hw::ctrl_ray_store::{CtrlRayStore, RayStoreMutation, RayStorePorts, MAX_RAYS};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{Injection, Outcome};
use pm_testbench::stim::common::ReadyPattern;
use pm_testbench::stim::ctrl_ray_store::{DirPattern, Ray, RayStoreStim, RayStoreStimCfg};
use pm_testbench::verilated::{Rtl, PM_CTRL_RAY_STORE};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

/// (tiles done, rays received, rays reordered, wrong results).
type Counts = (usize, u64, u64, Vec<String>);

fn lockstep(
    c: RayStoreStimCfg,
    inject: Option<Injection>,
    mutation: Option<RayStoreMutation>,
) -> (Outcome, Counts) {
    lockstep_with(c, inject, mutation, None)
}

/// Prepared tiles to replay instead of random ones.
type Replay = Option<Vec<(Vec<Ray>, Vec<Ray>)>>;

fn lockstep_with(
    c: RayStoreStimCfg,
    inject: Option<Injection>,
    mutation: Option<RayStoreMutation>,
    replay: Replay,
) -> (Outcome, Counts) {
    let mut m = CtrlRayStore::new();
    m.mutation = mutation;
    let ports = m.ports().clone();
    ctrl::lockstep(
        &mut m,
        &PM_CTRL_RAY_STORE,
        &ctrl::options("ctrl_ray_store", 5_000_000, inject),
        move || match &replay {
            Some(t) => RayStoreStim::replay(&ports, c.clone(), t.clone()),
            None => RayStoreStim::new(&ports, c.clone()),
        },
        |s: &RayStoreStim| (s.tiles_done, s.received, s.reordered, s.wrong.clone()),
    )
}

fn must_pass(o: &Outcome, c: &Counts, tiles: usize, rays: u64) {
    ctrl::no_mismatch(o, &c.3, "send order differs from the golden order");
    assert_eq!((c.0, c.1), (tiles, rays), "stopped: {:?}", o.stopped);
}

#[test]
fn ports_match_the_verilated_header() {
    Rtl::check_ports(&PM_CTRL_RAY_STORE, &RayStorePorts::new().map).unwrap();
}

#[test]
fn mixed_tiles_in_lockstep_on_every_grid() {
    let s = seed();
    println!("seed {s}");
    for b in 1..=8u32 {
        let tiles = vec![300, 0, 1, 777, 64];
        let mut cfg = RayStoreStimCfg::new(s ^ u64::from(b), tiles);
        cfg.bins = b;
        let (o, c) = lockstep(cfg, None, None);
        must_pass(&o, &c, 5, 1142);
        // One bin keeps the store order; more bins reorder (coverage, not correctness).
        if b == 1 {
            assert_eq!(c.2, 0);
        } else {
            assert!(c.2 > 0, "{b} bins: nothing reordered");
        }
    }
}

#[test]
fn one_bin_and_a_full_tile_under_stalls() {
    let mut cfg = RayStoreStimCfg::new(seed() ^ 0x1b, vec![500, 200]);
    cfg.pattern = DirPattern::OneBin;
    cfg.bins = 8;
    let (o, c) = lockstep(cfg, None, None);
    must_pass(&o, &c, 2, 700);
    assert_eq!(c.2, 0, "one bin keeps the store order");
    let mut cfg = RayStoreStimCfg::new(seed() ^ 0xf0, vec![MAX_RAYS]);
    cfg.drain = ReadyPattern::new(2000, 4);
    let (o, c) = lockstep(cfg, None, None);
    must_pass(&o, &c, 1, MAX_RAYS as u64);
}

#[test]
fn a_flipped_output_bit_is_caught_at_its_cycle() {
    ctrl::flips_are_caught_at_their_cycles(
        &[
            (1200, "out_dir_o", 17),
            (300, "count_o", 2),
            (1000, "sending_o", 0),
        ],
        |inject| {
            let mut cfg = RayStoreStimCfg::new(seed(), vec![400, 400]);
            cfg.bins = 4;
            let (o, _) = lockstep(cfg, Some(inject), None);
            o
        },
    );
}

/// The first cycle at which the mutated model's outputs differ from the clean model's.
fn first_difference(c: &RayStoreStimCfg, mutation: RayStoreMutation) -> u64 {
    let (mut a, mut b) = (CtrlRayStore::new(), CtrlRayStore::new());
    b.mutation = Some(mutation);
    let mut stim = RayStoreStim::new(&a.ports().clone(), c.clone());
    ctrl::first_difference(&mut a, &mut b, &mut stim, 1_000_000)
}

#[test]
fn a_swapped_bin_is_caught_where_it_shows() {
    let mut c = RayStoreStimCfg::new(seed() ^ 5, vec![600]);
    c.bins = 2;
    c.pattern = DirPattern::Spread;
    let want = first_difference(&c, RayStoreMutation::SwapBins);
    let (o, _) = lockstep(c, None, Some(RayStoreMutation::SwapBins));
    ctrl::caught_where_it_shows(&o, want, "SwapBins");
}

/// Whole recorded tiles of both scenes (a small render of each with caching and importance
/// sampling off, direction-binned on the default 8 x 8 grid, and once in generation order):
/// the tile's rays stored in the golden tile loop's generation order leave exactly as the
/// recorded Table 7.5 packets did.
#[test]
fn recorded_tiles_of_both_scenes_leave_in_the_recorded_order() {
    use pm_testbench::stim::ctrl_ray_store::recorded_tile_rays;
    use pm_testbench::stim::ctrl_tile_store::record_scene;
    for scene in ["cornell_box.toml", "cornell_caustics.toml"] {
        for reorder in ["binned", "none"] {
            let (sc, _, rec) = record_scene(
                scene,
                &[
                    "global_photons=4000",
                    "caustic_photons=4000",
                    "final_gather_rays=8",
                    "irradiance_cache=false",
                    "importance_sampling=false",
                    &format!("reorder=\"{reorder}\""),
                ],
                32,
                32,
            )
            .unwrap();
            let tiles: Vec<_> = rec
                .tiles
                .keys()
                .map(|&t| recorded_tile_rays(&sc, &rec, t))
                .collect();
            let rays: u64 = tiles.iter().map(|t| t.0.len() as u64).sum();
            assert!(tiles.iter().all(|t| t.0.len() == t.1.len()), "{scene}");
            let mut c = RayStoreStimCfg::new(seed(), Vec::new());
            c.bins = if reorder == "binned" {
                sc.run().direction_bins
            } else {
                1
            };
            let (o, counts) = lockstep_with(c, None, None, Some(tiles.clone()));
            must_pass(&o, &counts, tiles.len(), rays);
            println!(
                "{scene} {reorder}: {} tiles, {rays} rays, {} cycles, 0 mismatches",
                tiles.len(),
                o.cycles
            );
            // Binned, most rays move; in generation order none does.
            if reorder == "binned" {
                assert!(counts.2 > rays / 2, "{scene}: {} of {rays} moved", counts.2);
            } else {
                assert_eq!(counts.2, 0, "{scene}");
            }
        }
    }
}
