//! Fuzzers of the model's text inputs other than recordings (those are `tests/streams.rs`):
//! scene files with mutated bytes, and `--set` overrides with arbitrary keys and values. Each
//! asserts a clean result, never a panic, and that an error's line lies inside the file it
//! names (issue 13, finding 7's class). CI runs a fixed budget; `PM_FUZZ_CASES=N` runs more.

mod common;

use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

fn fuzz_cases(default: u32) -> u32 {
    std::env::var("PM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// The error's line, if it names one, is a line of `text`.
fn line_inside(e: &pm_model::scene::SceneError, text: &str) -> bool {
    e.line
        .is_none_or(|l| l >= 1 && l <= text.lines().count().max(1))
}

proptest! {
    #![proptest_config(common::proptest_config("fuzz_scene_bytes", fuzz_cases(64)))]

    /// A scene file with a few bytes changed, inserted or removed.
    #[test]
    fn mutated_scene_text_gives_a_clean_result(
        which in 0..2usize,
        edits in proptest::collection::vec((any::<usize>(), any::<u8>(), 0..3u8), 1..6),
    ) {
        let path = scene(["cornell_box.toml", "tiny.toml"][which]);
        let mut b = std::fs::read(&path).unwrap();
        for (at, x, op) in edits {
            let n = b.len().max(1);
            match op {
                0 => { let i = at % n; if i < b.len() { b[i] = x; } }
                1 => { let i = at % (b.len() + 1); b.insert(i, x); }
                _ => { let i = at % n; if i < b.len() { b.remove(i); } }
            }
        }
        let text = String::from_utf8_lossy(&b).into_owned();
        if let Err(e) = pm_model::scene::parse(&text, &path.display().to_string()) {
            prop_assert!(line_inside(&e, &text), "{e}");
        }
    }

    /// `--set KEY=VALUE` with arbitrary keys and values: a clean result, and an error never
    /// points past the scene file's end.
    #[test]
    fn arbitrary_overrides_give_a_clean_result(
        sets in proptest::collection::vec(
            (
                prop_oneof![
                    Just("k".to_string()),
                    Just("max_radius".to_string()),
                    Just("tile_size".to_string()),
                    Just("c_j_theta".to_string()),
                    Just("final_gather_rays".to_string()),
                    Just("reorder".to_string()),
                    "[a-z_]{1,12}",
                ],
                prop_oneof![
                    any::<i64>().prop_map(|x| x.to_string()),
                    any::<f64>().prop_map(|x| format!("{x:e}")),
                    Just("[0, 99]".to_string()),
                    Just("\"binned\"".to_string()),
                    ".{0,12}",
                ],
            ),
            1..4,
        ),
    ) {
        let path = scene("cornell_box.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let o: Vec<String> = sets.iter().map(|(k, v)| format!("{k}={v}")).collect();
        if let Err(e) = pm_model::scene::load_with_run_overrides(&path, &o) {
            prop_assert!(line_inside(&e, &text), "{e} (overrides {o:?})");
        }
    }
}
