//! `pmsim sweep` end to end (docs/sweep.md): a tiny real sweep writes a CSV with one row per
//! point under a header naming every column and a PNG the `image` crate decodes; the reference
//! is cached and reused; bad grid keys and values are reported with the grid point.

use pm_testbench::study::sweep::{self, Grid, SweepOptions};
use std::path::{Path, PathBuf};

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

fn out_dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmsim-sweep-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn a_tiny_sweep_writes_a_csv_and_a_png_and_caches_the_reference() {
    let out = out_dir("tiny");
    let grid = Grid::parse("final_gather_rays=2,6;global_photons=1500")
        .unwrap_or_else(|e| panic!("{e:#}"));
    let opts = SweepOptions {
        scene: &scene("tiny.toml"),
        grid: &grid,
        out: &out,
        size: Some((8, 6)),
        reference: None,
        ref_spp: 4,
        progress: false,
        resume: false,
    };
    let o = sweep::run(&opts).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(o.rows.len(), 2);
    for r in &o.rows {
        assert!(r.rmse.is_finite() && r.rmse > 0.0, "{r:?}");
        assert!(r.photons_examined > 0 && r.rays > 0, "{r:?}");
    }
    // More final-gather rays: more gathers and more photons examined.
    assert!(o.rows[1].fg_gathers > o.rows[0].fg_gathers);
    assert!(o.rows[1].photons_examined > o.rows[0].photons_examined);
    // The front recomputed from its definition (docs/sweep.md): a row is on it iff no other
    // row is at least as good in photons examined and clamped relative RMSE and better in one.
    for r in &o.rows {
        let (c, e) = (r.photons_examined, r.relative_rmse_clamped);
        let dominated = o.rows.iter().any(|s| {
            let (c2, e2) = (s.photons_examined, s.relative_rmse_clamped);
            c2 <= c && e2 <= e && (c2 < c || e2 < e)
        });
        assert_eq!(r.pareto, !dominated, "row {}: {r:?}", r.index);
    }

    let text = std::fs::read_to_string(&o.csv).unwrap_or_else(|e| panic!("{e}"));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    let head: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(
        &head[..3],
        &["index", "final_gather_rays", "global_photons"]
    );
    for c in [
        "method",
        "rmse",
        "relative_rmse",
        "psnr_db",
        "photons_examined",
        "time_s",
        "pareto",
    ] {
        assert!(head.contains(&c), "no column {c} in {}", lines[0]);
    }
    for l in &lines[1..] {
        assert_eq!(l.split(',').count(), head.len(), "{l}");
    }
    assert!(
        lines[1].starts_with("0,2,1500,ic=on/is=on/packet,"),
        "{}",
        lines[1]
    );

    let png = image::open(&o.png).unwrap_or_else(|e| panic!("{}: {e}", o.png.display()));
    assert_eq!((png.width(), png.height()), (960, 640));
    assert_eq!(o.reference, out.join("reference.exr"));
    let first = std::fs::read(&o.reference).unwrap_or_else(|e| panic!("{e}"));

    // A second run with one point reuses the cached reference and gives the same error.
    let one =
        Grid::parse("final_gather_rays=2;global_photons=1500").unwrap_or_else(|e| panic!("{e:#}"));
    let again =
        sweep::run(&SweepOptions { grid: &one, ..opts }).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(std::fs::read(&again.reference).ok(), Some(first));
    assert_eq!(again.rows[0].rmse, o.rows[0].rmse);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_keys_and_values_name_the_grid_point_and_the_key() {
    let out = out_dir("bad");
    let run = |spec: &str| {
        let grid = Grid::parse(spec).unwrap_or_else(|e| panic!("{e:#}"));
        let r = sweep::run(&SweepOptions {
            scene: &scene("tiny.toml"),
            grid: &grid,
            out: &out,
            size: Some((4, 4)),
            reference: None,
            ref_spp: 1,
            progress: false,
            resume: false,
        });
        format!(
            "{:#}",
            r.err().unwrap_or_else(|| panic!("`{spec}` must fail"))
        )
    };
    let e = run("k=5,6;bogus_key=1");
    assert!(
        e.contains("grid point 0 (k=5;bogus_key=1)") && e.contains("bogus_key"),
        "{e}"
    );
    let e = run("k=5,0");
    assert!(
        e.contains("grid point 1 (k=0)") && e.contains("run.k"),
        "{e}"
    );
    let e = run("eps_max=fast");
    assert!(
        e.contains("grid point 0") && e.contains("run.eps_max"),
        "{e}"
    );
    // Nothing was rendered: the points are checked before the reference.
    assert!(!out.join("reference.exr").exists());
}

/// Issue 13, finding 16: the cached reference is keyed on a hash of the scene's text too, so
/// an edited scene renders a new reference instead of reusing a stale one.
#[test]
fn an_edited_scene_renders_a_new_reference() {
    let out = out_dir("edited");
    std::fs::create_dir_all(&out).unwrap();
    let copy = out.join("scene.toml");
    let text = std::fs::read_to_string(scene("tiny.toml")).unwrap();
    // The copy's OBJ paths resolve beside it.
    std::fs::write(&copy, &text).unwrap();
    std::fs::create_dir_all(out.join("meshes")).unwrap();
    for e in std::fs::read_dir(scene("meshes")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), out.join("meshes").join(e.file_name())).unwrap();
    }
    let grid = Grid::parse("final_gather_rays=2;global_photons=1500").unwrap();
    let opts = SweepOptions {
        scene: &copy,
        grid: &grid,
        out: &out,
        size: Some((8, 6)),
        reference: None,
        ref_spp: 2,
        progress: false,
        resume: false,
    };
    let a = sweep::run(&opts).unwrap_or_else(|e| panic!("{e:#}"));
    let key_a = std::fs::read_to_string(out.join("reference.json")).unwrap();
    let ref_a = std::fs::read(&a.reference).unwrap();
    // Brighter light: a different scene under the same path, size, spp and seed.
    let edited = text.replace(
        "radiance = [10.0, 10.0, 10.0]",
        "radiance = [12.0, 12.0, 12.0]",
    );
    assert_ne!(edited, text);
    std::fs::write(&copy, &edited).unwrap();
    sweep::run(&opts).unwrap_or_else(|e| panic!("{e:#}"));
    let key_b = std::fs::read_to_string(out.join("reference.json")).unwrap();
    assert_ne!(key_a, key_b, "the key must change with the scene's text");
    let v: serde_json::Value = serde_json::from_str(&key_b).unwrap();
    assert_eq!(
        v["scene_fnv1a64"],
        format!(
            "{:016x}",
            pm_model::render::streams::fnv1a64(edited.as_bytes())
        )
    );
    assert_ne!(
        std::fs::read(out.join("reference.exr")).unwrap(),
        ref_a,
        "re-rendered"
    );
    // Same text again: the reference is rendered for it again, and equals the first.
    std::fs::write(&copy, &text).unwrap();
    let c = sweep::run(&opts).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(std::fs::read(&c.reference).unwrap(), ref_a);
    let _ = std::fs::remove_dir_all(&out);
}

/// Issue 13, finding 19: rows are appended as they complete and `--resume` keeps them.
#[test]
fn an_interrupted_sweep_resumes_from_its_rows() {
    let out = out_dir("resume");
    let grid = Grid::parse("final_gather_rays=2,6;global_photons=1500").unwrap();
    let opts = SweepOptions {
        scene: &scene("tiny.toml"),
        grid: &grid,
        out: &out,
        size: Some((8, 6)),
        reference: None,
        ref_spp: 2,
        progress: false,
        resume: false,
    };
    let full = sweep::run(&opts).unwrap_or_else(|e| panic!("{e:#}"));
    let text = std::fs::read_to_string(&full.csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    // As an interrupted sweep leaves it: the header and the first row, its Pareto column
    // still empty; with a time no render would measure, so a re-render would show.
    let mut f: Vec<String> = lines[1].split(',').map(String::from).collect();
    let n = f.len();
    f[n - 3] = "1234.5000".into();
    f[n - 2] = String::new();
    std::fs::write(&full.csv, format!("{}\n{}\n", lines[0], f.join(","))).unwrap();
    let r = sweep::run(&SweepOptions {
        resume: true,
        ..opts
    })
    .unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(r.rows.len(), 2);
    assert_eq!(
        r.rows[0].time_s, 1234.5,
        "row 0 was kept, not rendered again"
    );
    assert_eq!(r.rows[1].rmse, full.rows[1].rmse, "row 1 was rendered");
    assert_eq!(std::fs::read_to_string(&r.csv).unwrap().lines().count(), 3);
    // A CSV of another grid is refused.
    let other = Grid::parse("k=5;global_photons=1500").unwrap();
    let e = sweep::run(&SweepOptions {
        grid: &other,
        resume: true,
        ..opts
    })
    .err()
    .expect("another grid's rows are refused");
    assert!(format!("{e:#}").contains("sweep.csv"), "{e:#}");
    let _ = std::fs::remove_dir_all(&out);
}

/// A grid whose product of values overflows or is absurdly large is refused at parse time (no
/// overflow panic, no allocation of its points).
#[test]
fn a_huge_grid_is_refused() {
    let axis = |k: &str| {
        format!(
            "{k}={}",
            (1..=40)
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        )
    };
    let keys = [
        "k",
        "final_gather_rays",
        "global_photons",
        "shadow_rays",
        "pixel_samples",
    ];
    let spec: Vec<String> = keys.iter().map(|k| axis(k)).collect();
    let e = Grid::parse(&spec.join(";")).expect_err("refused");
    assert!(format!("{e:#}").contains("more than"), "{e:#}");
    let many: Vec<String> = (0..70).map(|i| format!("key{i}=1,2")).collect();
    assert!(Grid::parse(&many.join(";")).is_err());
}
