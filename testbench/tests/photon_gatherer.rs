//! The photon gatherer top with its photon processors (`pm_photon_gatherer`, seed section
//! 7.3.4) in lockstep with `PhotonGatherer<PgProcPort>` on the recorded request streams of a
//! small Cornell-box render (`render --record`, docs/streams.md), a tile end after each tile.
//! Every result must equal the functional gatherer's answer for its request (scoreboard:
//! conservation and values) and the render's own recorded results (`pg_to_ctrl`); hashed
//! reordering and one FIFO must give the same results. Requests per tile are capped to keep the
//! run short. Seeds from `PM_SEED` (printed).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::render::driver::{self, Quiet};
use pm_model::render::Numerics;
use pm_testbench::cosim::gatherer::{hex_words, read_tiles, real_setup_of, run_tiles, Procs};
use pm_testbench::harness::lockstep::VcdMode;
use pm_testbench::stim::photon_gatherer::GathererCfg;
use std::path::{Path, PathBuf};
use std::rc::Rc;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn record(name: &str, size: u32) -> (PathBuf, PathBuf) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    let mut s = pm_model::scene::load(&scene).unwrap();
    s.set_image_size(size, size);
    let dir = std::env::temp_dir().join(format!("pm_g2_pg_cosim_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    driver::run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap();
    (dir, scene)
}

/// The Cornell box has no caustic map: its req port carries the controller's IS/Ravg
/// requests (Table 7.4 type 1), one per hit pixel.
#[test]
fn gatherer_with_processors_on_recorded_cornell_streams() {
    recorded_scene("cornell_box.toml", 120, 40);
}

/// The caustics scene adds caustic requests (Table 7.4 type 0, the caustic map after the
/// global one in memory) on the req port.
#[test]
fn gatherer_with_processors_on_recorded_caustic_streams() {
    recorded_scene("cornell_caustics.toml", 60, 40);
}

fn recorded_scene(name: &str, fg_cap: usize, req_cap: usize) {
    let s = seed();
    let (dir, scene) = record(name, 16);
    let mut tiles = read_tiles(&dir).unwrap();
    assert_eq!(tiles.len(), 1);
    for t in &mut tiles {
        t.fg.truncate(fg_cap);
        t.req.truncate(req_cap);
    }
    let n: u64 = tiles
        .iter()
        .map(|t| (t.fg.len() + t.req.len()) as u64)
        .sum();
    assert_eq!(
        n,
        (fg_cap + req_cap) as u64,
        "the recording has enough requests"
    );
    // The render's own answers for the first final gathers of the tile, in order: each must be
    // among the results (the scoreboard checks all of them against the functional gatherer).
    let recorded: Vec<Vec<u32>> = std::fs::read_to_string(dir.join("pg_to_ctrl.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let v: pm_model::render::streams::Line = serde_json::from_str(l).unwrap();
            hex_words(&v.hex, v.width).unwrap()
        })
        .collect();
    let procs = Procs::Real(Rc::new(real_setup_of(&dir, &scene).unwrap()));
    let mut seen = Vec::new();
    for reorder in [true, false] {
        let mut cfg = GathererCfg::new(s);
        cfg.reorder = reorder;
        cfg.long_every = 50;
        cfg.long_max = 2000;
        let r = run_tiles(Rc::new(tiles.clone()), cfg, VcdMode::Off, &procs).unwrap();
        if let Some(mm) = &r.outcome.mismatch {
            panic!("{mm}");
        }
        let b = r.board.borrow();
        assert!(b.errors.is_empty(), "{:?}", b.errors);
        assert_eq!(r.outcome.stopped.as_deref(), Some("done"), "{:?}", b.stuck);
        assert_eq!((b.accepted, b.results, b.outstanding), (n, n, 0));
        let mut v = b.seen.clone();
        v.sort();
        seen.push(v);
        println!(
            "reorder {reorder}: {} cycles, misses {}",
            r.outcome.cycles,
            b.tiles.iter().map(|t| t.misses).sum::<u64>()
        );
    }
    assert_eq!(seen[0], seen[1], "reordering must not change the results");
    // The first final gathers' recorded results (pg_to_ctrl, in flow order, type 0) are all
    // among the results.
    let fg_recorded: Vec<&Vec<u32>> = recorded.iter().filter(|w| (w[0] >> 1) & 3 == 0).collect();
    let mut pool = seen[0].clone();
    for want in fg_recorded.iter().take(fg_cap) {
        let i = pool
            .iter()
            .position(|g| g == *want)
            .expect("a recorded result is missing from the gatherer's results");
        pool.swap_remove(i);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
