//! `pmsim render`'s defaults (issue 14; docs/render.md "Defaults"): the render defaults are in
//! force unless a `--set` gives their key, `--chapter` renders the scene's own `[run]`, and
//! `--record` and `--bandwidth` imply it. Checked through the rays the run counts in
//! `stats.json` (eye rays = pixels x eye samples x pixel samples) and its `set` list.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Render `tiny.toml` at 8 x 6 with `extra` flags; its stats.json.
fn render(name: &str, extra: &[&str]) -> serde_json::Value {
    let d = std::env::temp_dir().join(format!("pmsim-render-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let scene = root().join("scenes/tiny.toml");
    let out = d.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_pmsim"))
        .args(["render", scene.to_str().unwrap(), "--size", "8x6"])
        .args(["--out", out.to_str().unwrap()])
        .args(extra)
        .output()
        .expect("pmsim runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let first = err.lines().find(|l| l.starts_with("render:")).unwrap_or("");
    if extra.contains(&"--chapter") || extra.contains(&"--record") {
        assert!(first.contains("scene's own [run]"), "{err}");
    } else {
        assert!(first.contains("the render defaults"), "{err}");
    }
    let text = std::fs::read_to_string(out.join("stats.json")).unwrap();
    let _ = std::fs::remove_dir_all(&d);
    serde_json::from_str(&text).unwrap()
}

fn eye_rays(s: &serde_json::Value) -> u64 {
    s["render"]["rays"]["eye"].as_u64().unwrap()
}

/// The `--set`s a render's stats.json lists as in force.
fn sets(stats: &serde_json::Value) -> Vec<&str> {
    stats["set"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect()
}

#[test]
fn the_render_defaults_are_in_force_unless_set_or_chapter() {
    let pixels = 8 * 6;
    let d = render("defaults", &[]);
    assert_eq!(eye_rays(&d), pixels * 16 * 8, "16 eye samples, 8 passes");
    assert_eq!(d["irradiance_cache"]["enabled"], serde_json::json!(false));
    let sets = sets(&d);
    assert!(sets.contains(&"shadow_strata=true"), "{sets:?}");

    let u = render("user", &["--set", "pixel_samples=2"]);
    assert_eq!(
        eye_rays(&u),
        pixels * 16 * 2,
        "the user's key replaces the default"
    );

    let c = render("chapter", &["--chapter"]);
    assert_eq!(
        eye_rays(&c),
        pixels,
        "the scene's own [run]: one eye ray, one pass"
    );
    assert_eq!(c["set"], serde_json::json!([]));

    let rec = std::env::temp_dir().join(format!("pmsim-render-cli-rec-{}", std::process::id()));
    let r = render("record", &["--record", rec.to_str().unwrap()]);
    let _ = std::fs::remove_dir_all(&rec);
    assert_eq!(
        eye_rays(&r),
        eye_rays(&c),
        "--record records the chapter's operating point"
    );
}

/// The render defaults sum the k - 1 nearest photons (`density_estimate = "k_minus_1"`, docs/render.md
/// "The k-nearest estimate's bias"); the chapter's operating point keeps the hardware's k, and a
/// recording refuses the model-only estimate, naming the key.
#[test]
fn the_render_defaults_leave_out_the_k_th_photon_and_recordings_refuse_it() {
    let d = render("estimate", &[]);
    let sets = sets(&d);
    assert!(sets.contains(&"density_estimate=\"k_minus_1\""), "{sets:?}");

    let dir = std::env::temp_dir().join(format!("pmsim-render-cli-km1-{}", std::process::id()));
    let rec = dir.join("rec");
    let o = Command::new(env!("CARGO_BIN_EXE_pmsim"))
        .args(["render", root().join("scenes/tiny.toml").to_str().unwrap()])
        .args(["--size", "8x6", "--out", dir.join("out").to_str().unwrap()])
        .args(["--record", rec.to_str().unwrap()])
        .args(["--set", "density_estimate=\"k_minus_1\""])
        .output()
        .expect("pmsim runs");
    let _ = std::fs::remove_dir_all(&dir);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("density_estimate"), "{err}");
}
