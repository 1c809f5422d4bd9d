//! `pmsim cosim frame` (testbench/src/cosim/frame/): a small frame of the Cornell box through
//! the controller and gatherer RTL in lockstep with their models, bit-identical to the golden
//! render; the same bits and per-tile cycles on one thread and on two; a fault in a model is
//! caught; impossible flags are refused with the flag named.

use pm_model::hw::controller::ControllerMutation;
use pm_testbench::cosim::frame::{cosim_frame, FrameArgs};
use std::path::PathBuf;
use std::process::ExitCode;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// 32 x 32 (4 tiles in 2 groups), 2 final-gather rays, 2000 photons per map, caching off
/// (stage 2 of the controller RTL).
fn args(out: &str, jobs: usize) -> FrameArgs {
    FrameArgs {
        scene: root().join("scenes/cornell_box.toml"),
        set: [
            "irradiance_cache=false",
            "final_gather_rays=2",
            "global_photons=2000",
            "caustic_photons=2000",
        ]
        .map(String::from)
        .to_vec(),
        size: Some("32x32".into()),
        out: std::env::temp_dir().join(format!("pm_frame_cosim_{}_{out}", std::process::id())),
        jobs: Some(jobs),
        group: 2,
        seed: 1,
        clock_mhz: 200.0,
        watchdog: 50_000,
        group_only: None,
        ctrl_mutation: None,
    }
}

fn stats(a: &FrameArgs) -> serde_json::Value {
    let s = std::fs::read_to_string(a.out.join("stats.json")).unwrap();
    serde_json::from_str(&s).unwrap()
}

#[test]
fn a_frame_is_bit_identical_with_the_same_cycles_on_one_thread_and_two() {
    let one = args("one", 1);
    assert_eq!(cosim_frame(&one).unwrap(), ExitCode::SUCCESS);
    let two = args("two", 2);
    assert_eq!(cosim_frame(&two).unwrap(), ExitCode::SUCCESS);
    let (s1, s2) = (stats(&one), stats(&two));
    for s in [&s1, &s2] {
        assert_eq!(s["image_identical"], true);
        assert_eq!(s["mismatches"], 0);
        assert_eq!(s["tiles"], 4);
        assert_eq!(s["differing_pixels"], 0);
    }
    assert_eq!(s1["cycles"], s2["cycles"]);
    let done = |s: &serde_json::Value| -> Vec<(u64, u64)> {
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
    };
    assert_eq!(done(&s1), done(&s2));
    assert_eq!(done(&s1).len(), 4);
    assert!(s1["cycles"].as_u64().unwrap() > 0);
    // The frame the RTL wrote is the golden render's, bit for bit.
    assert!(one.out.join("image.exr").is_file() && one.out.join("image.png").is_file());
}

#[test]
fn a_fault_in_the_controller_model_stops_the_frame_at_a_mismatch() {
    let mut a = args("fault", 1);
    a.group_only = Some(1);
    a.ctrl_mutation = Some(ControllerMutation::WaccBit);
    assert_eq!(cosim_frame(&a).unwrap(), ExitCode::FAILURE);
    let s = stats(&a);
    assert_eq!(s["mismatches"], 1);
    assert_eq!(s["image_identical"], false);
}

#[test]
fn impossible_flags_are_refused_by_name() {
    let mut a = args("flags", 1);
    a.group = 3;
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
    a.size = Some("40x32".into());
    let e = format!("{:#}", cosim_frame(&a).unwrap_err());
    assert!(e.contains("multiple of 16"), "{e}");
}
