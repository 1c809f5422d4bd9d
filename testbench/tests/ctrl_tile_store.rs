//! Lockstep of `pm_ctrl_tile_store` (the controller's central table, seed section 7.3.3.2)
//! against `pm_model::hw::ctrl_tile_store::CtrlTileStore`, every output every cycle, with a
//! scoreboard of every pixel read against the Table 7.2 packet sent for it: tiles in pixel
//! order and shuffled, edge tiles, a third tile held back until the first one's slot is
//! released, consumer stalls; the port list against the Verilated header, a flipped output bit
//! caught at its cycle, and a swapped tag in the model caught at the first cycle it shows.
//! Seeds from `PM_SEED` (printed).
#![cfg(pm_rtl)]

#[path = "common/ctrl.rs"]
mod ctrl;

use pm_model::hw::ctrl_tile_store::{CtrlTileStore, TileStoreMutation, TileStorePorts};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{Injection, Options, Outcome};
use pm_testbench::stim::common::ReadyPattern;
use pm_testbench::stim::ctrl_tile_store::{TileStoreStim, TileStoreStimCfg};
use pm_testbench::verilated::{Rtl, PM_CTRL_TILE_STORE};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

/// (tiles done, packets sent, reads, cycles refused, wrong results).
type Counts = (u32, u64, u64, u64, Vec<String>);

fn lockstep(
    c: TileStoreStimCfg,
    inject: Option<Injection>,
    mutation: Option<TileStoreMutation>,
) -> (Outcome, Counts) {
    lockstep_with(c, inject, mutation, None)
}

fn lockstep_with(
    c: TileStoreStimCfg,
    inject: Option<Injection>,
    mutation: Option<TileStoreMutation>,
    replay: Option<Vec<Vec<Vec<u32>>>>,
) -> (Outcome, Counts) {
    let mut m = CtrlTileStore::new();
    m.mutation = mutation;
    let ports = m.ports().clone();
    ctrl::lockstep(
        &mut m,
        &PM_CTRL_TILE_STORE,
        &ctrl::options("ctrl_tile_store", 2_000_000, inject),
        move || match &replay {
            Some(t) => TileStoreStim::replay(&ports, c.clone(), t.clone()),
            None => TileStoreStim::new(&ports, c.clone()),
        },
        |s: &TileStoreStim| (s.tiles_done, s.sent, s.reads, s.refused, s.wrong.clone()),
    )
}

fn must_pass(o: &Outcome, c: &Counts, tiles: u32) {
    ctrl::no_mismatch(o, &c.4, "reads differ from the packets sent");
    assert_eq!(c.0, tiles, "stopped: {:?}", o.stopped);
}

#[test]
fn ports_match_the_verilated_header() {
    Rtl::check_ports(&PM_CTRL_TILE_STORE, &TileStorePorts::new().map).unwrap();
}

#[test]
fn tiles_in_pixel_order_in_lockstep() {
    let s = seed();
    println!("seed {s}");
    let (o, c) = lockstep(TileStoreStimCfg::new(s, 5), None, None);
    must_pass(&o, &c, 5);
    assert_eq!((c.1, c.2), (5 * 256, 5 * (256 + 64)));
    // The third tile waits for the first one's slot: the backpressure is exercised.
    assert!(c.3 > 0, "no packet was ever refused");
}

#[test]
fn shuffled_edge_tiles_under_stalls() {
    let s = seed();
    // Edge tiles in both slots, and an edge tile in flight beside a full one (the last tile of
    // a row, then the first of the next).
    for (even, odd) in [(48, 48), (7, 7), (1, 1), (256, 40), (13, 256)] {
        let mut cfg = TileStoreStimCfg::new(s ^ u64::from(even * 1000 + odd), 4);
        cfg.pixels = even;
        cfg.pixels_odd = odd;
        cfg.shuffle = true;
        cfg.extra_reads = 2 * even.min(odd);
        cfg.drain = ReadyPattern::new(2000, 6);
        let (o, c) = lockstep(cfg, None, None);
        must_pass(&o, &c, 4);
        let reads = 2 * (even + 2 * even.min(odd)) + 2 * (odd + 2 * even.min(odd));
        assert_eq!(c.2, u64::from(reads), "{even} {odd}");
    }
}

#[test]
fn a_flipped_output_bit_is_caught_at_its_cycle() {
    ctrl::flips_are_caught_at_their_cycles(
        &[
            (900, "out_o", 200),
            (1500, "full_o", 1),
            (40, "eye_ready_o", 0),
        ],
        |inject| lockstep(TileStoreStimCfg::new(seed(), 3), Some(inject), None).0,
    );
}

/// The first cycle at which the mutated model's outputs differ from the clean model's.
fn first_difference(c: &TileStoreStimCfg, mutation: TileStoreMutation) -> u64 {
    let (mut a, mut b) = (CtrlTileStore::new(), CtrlTileStore::new());
    b.mutation = Some(mutation);
    let mut stim = TileStoreStim::new(&a.ports().clone(), c.clone());
    ctrl::first_difference(&mut a, &mut b, &mut stim, 2_000_000)
}

/// A model that reads the other tile's slot is caught at the first cycle it shows on a port.
#[test]
fn a_swapped_tag_is_caught_where_it_shows() {
    let c = TileStoreStimCfg::new(seed() ^ 7, 3);
    let want = first_difference(&c, TileStoreMutation::SwapTag);
    let (o, _) = lockstep(c, None, Some(TileStoreMutation::SwapTag));
    ctrl::caught_where_it_shows(&o, want, "SwapTag");
}

/// Whole recorded tiles of both scenes (small renders, the scenes' defaults): every tile's
/// Table 7.2 packets in their recorded order, read back in random order, come out exactly as
/// recorded.
#[test]
fn recorded_tiles_of_both_scenes_read_back_as_recorded() {
    use pm_testbench::stim::ctrl_tile_store::record_scene;
    for scene in ["cornell_box.toml", "cornell_caustics.toml"] {
        let (_, _, rec) = record_scene(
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
        let tiles: Vec<Vec<Vec<u32>>> = rec
            .tiles
            .keys()
            .map(|&t| rec.stream(t, "rc_to_ctrl").to_vec())
            .collect();
        assert!(tiles.iter().all(|t| t.len() == 256), "{scene}");
        let (o, c) = lockstep_with(TileStoreStimCfg::new(seed(), 0), None, None, Some(tiles));
        must_pass(&o, &c, 4);
        println!("{scene}: {} tiles, {} cycles, 0 mismatches", c.0, o.cycles);
        assert_eq!((c.1, c.2), (4 * 256, 4 * (256 + 64)), "{scene}");
    }
}

/// A packet changed while it waits for its slot (a protocol violation) stops the run by the
/// RTL's stability assumption in that very cycle.
#[test]
fn a_packet_changed_while_refused_trips_the_assumption() {
    let mut c = TileStoreStimCfg::new(seed() ^ 0x5a, 4);
    c.violate_from = Some(500);
    let mut m = CtrlTileStore::new();
    let ports = m.ports().clone();
    let (o, at) = ctrl::lockstep(
        &mut m,
        &PM_CTRL_TILE_STORE,
        &Options::default(),
        move || TileStoreStim::new(&ports, c.clone()),
        |s: &TileStoreStim| s.violated,
    );
    ctrl::assumption_fires_at(&o, at, "a packet was refused after cycle 500");
}
