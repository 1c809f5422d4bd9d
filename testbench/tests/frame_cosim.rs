//! `pmsim cosim frame` (testbench/src/cosim/frame/): a small frame of the Cornell box through
//! the controller and gatherer RTL in lockstep with their models, bit-identical to the golden
//! render; the same bits and per-tile cycles on one thread, on two, and from two shards merged;
//! a fault in a model is caught; impossible flags are refused with the flag named.

use pm_model::hw::controller::ControllerMutation;
use pm_testbench::cosim::frame::{cosim_frame, FrameArgs};
use std::path::PathBuf;
use std::process::ExitCode;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// 32 x 32 (4 tiles in 2 groups), 2 final-gather rays, 2000 photons per map; irradiance caching
/// and importance sampling on (the scene's own).
fn args(out: &str, jobs: usize) -> FrameArgs {
    FrameArgs {
        scene: root().join("scenes/cornell_box.toml"),
        set: [
            "final_gather_rays=2",
            "global_photons=2000",
            "caustic_photons=2000",
        ]
        .map(String::from)
        .to_vec(),
        size: Some("32x32".into()),
        out: std::env::temp_dir().join(format!("pm_frame_cosim_{}_{out}", std::process::id())),
        jobs: Some(jobs),
        group: Some(2),
        seed: 1,
        waves: Default::default(),
        watchdog: 50_000,
        group_only: None,
        shard: None,
        ctrl_mutation: None,
    }
}

fn stats(a: &FrameArgs) -> serde_json::Value {
    let s = std::fs::read_to_string(a.out.join("stats.json")).unwrap();
    serde_json::from_str(&s).unwrap()
}

/// (tile, cycle of its last pixel) of a run, by tile.
fn tile_cycles(s: &serde_json::Value) -> Vec<(u64, u64)> {
    let mut v: Vec<(u64, u64)> = s["tile_stats"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["tile"].as_u64().unwrap(),
                t["done_cycle"].as_u64().unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

fn same_image(a: &std::path::Path, b: &std::path::Path) -> bool {
    let (a, b) = (
        pm_model::image_io::read_exr(a).unwrap(),
        pm_model::image_io::read_exr(b).unwrap(),
    );
    (a.width, a.height) == (b.width, b.height)
        && (0..a.height).all(|y| {
            (0..a.width).all(|x| {
                let (p, q) = (a.get(x, y), b.get(x, y));
                p.iter().zip(&q).all(|(u, v)| u.to_bits() == v.to_bits())
            })
        })
}

/// Runs `a`, whose frame must be the golden one bit for bit (the image files too), with `tiles`
/// tiles and no mismatch; returns its stats.
fn identical_frame(a: &FrameArgs, tiles: u64) -> serde_json::Value {
    assert_eq!(cosim_frame(a).unwrap(), ExitCode::SUCCESS);
    let s = stats(a);
    assert_eq!(s["image_identical"], true);
    assert_eq!(s["mismatches"], 0);
    assert_eq!(s["tiles"], tiles);
    assert_eq!(s["differing_pixels"], 0);
    assert!(same_image(
        &a.out.join("image.exr"),
        &a.out.join("golden.exr")
    ));
    s
}

/// One thread, two threads, and two shards merged: the golden frame's bits and the same cycles
/// per tile every time.
#[test]
fn a_frame_is_bit_identical_on_one_thread_two_threads_and_two_merged_shards() {
    let one = args("one", 1);
    assert_eq!(cosim_frame(&one).unwrap(), ExitCode::SUCCESS);
    let two = args("two", 2);
    assert_eq!(cosim_frame(&two).unwrap(), ExitCode::SUCCESS);
    let mut shards = Vec::new();
    for i in 0..2 {
        let mut a = args(&format!("shard{i}"), 1);
        a.shard = Some((i, 2));
        // A shard alone is a partial frame: its own tiles match, the run passes.
        assert_eq!(cosim_frame(&a).unwrap(), ExitCode::SUCCESS);
        assert_eq!(stats(&a)["tiles_rendered"], 2);
        shards.push(a.out);
    }
    let merged = std::env::temp_dir().join(format!("pm_frame_cosim_{}_merged", std::process::id()));
    assert_eq!(
        pm_testbench::cosim::frame::part::merge(&shards, &merged).unwrap(),
        ExitCode::SUCCESS
    );
    let sm: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("stats.json")).unwrap()).unwrap();
    let (s1, s2) = (stats(&one), stats(&two));
    for s in [&s1, &s2, &sm] {
        assert_eq!(s["image_identical"], true);
        assert_eq!(s["mismatches"], 0);
        assert_eq!(s["tiles"], 4);
        assert_eq!(s["tiles_rendered"], 4);
        assert_eq!(s["differing_pixels"], 0);
        assert_eq!(s["cycles"], s1["cycles"]);
        assert_eq!(s["dram"], s1["dram"]);
        assert_eq!(tile_cycles(s), tile_cycles(&s1));
    }
    assert_eq!(tile_cycles(&s1).len(), 4);
    assert!(s1["cycles"].as_u64().unwrap() > 0);
    // The frames the RTL wrote are the golden render's, bit for bit.
    for d in [&one.out, &two.out, &merged] {
        assert!(same_image(
            &d.join("image.exr"),
            &one.out.join("golden.exr")
        ));
    }
    // A tile missing or twice is refused.
    let e = pm_testbench::cosim::frame::part::merge(&shards[..1], &merged).unwrap_err();
    assert!(format!("{e:#}").contains("missing"), "{e:#}");
    let e =
        pm_testbench::cosim::frame::part::merge(&[shards[0].clone(), shards[0].clone()], &merged)
            .unwrap_err();
    assert!(format!("{e:#}").contains("more than one part"), "{e:#}");
}

#[test]
fn a_fault_in_the_controller_model_stops_the_frame_at_a_mismatch() {
    let mut a = args("fault", 1);
    a.group_only = Some(1);
    // The V uniform hashed with the wrong dimension: the first ray of the send phase differs.
    a.ctrl_mutation = Some(ControllerMutation::HashDim);
    assert_eq!(cosim_frame(&a).unwrap(), ExitCode::FAILURE);
    let s = stats(&a);
    assert_eq!(s["mismatches"], 1);
    assert_eq!(s["image_identical"], false);
    assert!(s["cycles"].as_u64().unwrap() > 10_000, "{}", s["cycles"]);
    // The window before the mismatch, from both sides of both units.
    for unit in ["pm_controller", "pm_photon_gatherer"] {
        for side in ["rtl.vcd", "model.vcd"] {
            let f = a.out.join("waves/group-1").join(unit).join(side);
            let text = std::fs::read_to_string(&f).unwrap_or_default();
            assert!(text.contains("$enddefinitions"), "{}", f.display());
            assert!(
                text.lines().any(|l| l.starts_with('#')),
                "{} has no times",
                f.display()
            );
        }
    }
}

#[test]
fn impossible_flags_are_refused_by_name() {
    let mut a = args("flags", 1);
    a.group = Some(3);
    let e = format!("{:#}", cosim_frame(&a).unwrap_err());
    assert!(e.contains("--group"), "{e}");
    let mut a = args("flags", 1);
    a.jobs = Some(0);
    let e = format!("{:#}", cosim_frame(&a).unwrap_err());
    assert!(e.contains("--jobs"), "{e}");
    let mut a = args("flags", 1);
    a.group_only = Some(9);
    let e = format!("{:#}", cosim_frame(&a).unwrap_err());
    assert!(e.contains("--group-only"), "{e}");
    let mut a = args("flags", 1);
    a.shard = Some((3, 2));
    let e = format!("{:#}", cosim_frame(&a).unwrap_err());
    assert!(e.contains("--shard"), "{e}");
    assert!(pm_testbench::cosim::frame::parse_shard("2/2").is_err());
    assert!(pm_testbench::cosim::frame::parse_shard("1/x").is_err());
    assert_eq!(
        pm_testbench::cosim::frame::parse_shard("1/4").unwrap(),
        (1, 4)
    );
    let mut a = args("flags", 1);
    a.set.push("ic_scope=\"neighbours\"".into());
    let e = format!("{:#}", cosim_frame(&a).unwrap_err());
    assert!(e.contains("ic_scope"), "{e}");
}

/// `eye_samples` and `shadow_strata` change only the ray caster's Table 7.2 packets (one a
/// pixel, docs/render.md): a 16 x 16 frame with `eye_samples = 4` and `shadow_strata` is the
/// golden frame bit for bit.
#[test]
fn a_frame_with_eye_samples_and_shadow_strata_is_bit_identical() {
    let mut a = args("eye4", 1);
    a.size = Some("16x16".into());
    a.set
        .extend(["eye_samples=4", "shadow_strata=true"].map(String::from));
    identical_frame(&a, 1);
}

/// Edge tiles on both axes (docs/frame.md, "Edge tiles"): a 40 x 24 frame (3 x 2 tiles, the
/// right column 8 pixels wide, the bottom row 8 high) is the golden frame bit for bit; the
/// controller finishes 256 pixels of every tile and the frame buffer drops the padding's.
#[test]
fn a_frame_with_edge_tiles_is_bit_identical() {
    let mut a = args("edge", 2);
    a.size = Some("40x24".into());
    let s = identical_frame(&a, 6);
    assert_eq!(s["tiles_rendered"], 6);
    assert_eq!(tile_cycles(&s).len(), 6);
}

/// Several pixel samples (docs/frame.md, "Pixel samples"): a 16 x 16 frame with
/// `pixel_samples = 2` runs the controller and gatherer RTL once per pass, each with the pass's
/// seeds (`cfg_seed_i`, the ray caster's), and the frame buffer averages the passes in f64 as
/// the golden render does: bit-identical, the two passes' pixels different.
#[test]
fn a_frame_with_two_pixel_samples_is_bit_identical() {
    let mut a = args("spp2", 1);
    a.size = Some("16x16".into());
    a.set
        .extend(["pixel_samples=2", "final_gather_rays=1"].map(String::from));
    let s = identical_frame(&a, 1);
    assert_eq!(tile_cycles(&s).len(), 2, "one tile, two passes");
    let part: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.out.join("part.json")).unwrap()).unwrap();
    let g = part["groups"].as_array().unwrap();
    assert_eq!(g.len(), 2);
    assert_eq!(g[0]["pass"], 0);
    assert_eq!(g[1]["pass"], 1);
    assert_ne!(g[0]["pixels"], g[1]["pixels"], "the passes must differ");
}
