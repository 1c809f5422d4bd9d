//! `pmsim bandwidth` (testbench/src/cli/bandwidth.rs, `pm_testbench::study::bandwidth`,
//! docs/bandwidth.md "Design-space study"): a small grid on the tiny scene writes a CSV with a
//! row per point and order, and the chart; a bad grid spec is refused naming its field before
//! any work. Model only: runs without Verilator.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn pmsim(args: &[&str]) -> Output {
    let exe = std::env::var_os("PMSIM_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pmsim")));
    Command::new(exe)
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .expect("pmsim runs")
}

#[test]
fn a_small_grid_writes_a_row_per_point_and_order_and_the_chart() {
    let dir = std::env::temp_dir().join(format!("pm-bandwidth-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_string_lossy().into_owned();
    let o = pmsim(&[
        "bandwidth",
        "scenes/tiny.toml",
        "--out",
        &out,
        "--grid",
        "cache=1k,4k;line=32,64;ways=2;queues=17x128,4x8;layout=heap,blocked;pruning=plane,best_first",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("pass 1/4"), "progress on stderr: {err}");
    let csv = std::fs::read_to_string(dir.join("bandwidth.csv")).expect("bandwidth.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 2 caches x 2 lines x 2 queue geometries x 2 layouts x 2 prunings, 8 orders each.
    assert_eq!(rows.len(), 2 * 2 * 2 * 2 * 2 * 8);
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let (order, fetched, comp, vs_h, records, pruning) = (
        col("order"),
        col("bytes_fetched"),
        col("compulsory_bytes"),
        col("fetched_vs_hilbert"),
        col("records_per_gather"),
        col("pruning"),
    );
    let num = |r: &Vec<&str>, c: usize| r[c].parse::<f64>().unwrap_or(f64::NAN);
    for r in &rows {
        assert_eq!(r.len(), header.len());
        assert!(num(r, fetched) >= num(r, comp), "{r:?}");
        if r[order] == "hilbert" {
            assert_eq!(num(r, vs_h), 1.0);
        }
    }
    let per = |p: &str| {
        rows.iter()
            .find(|r| r[pruning] == p)
            .map_or(f64::NAN, |r| num(r, records))
    };
    assert!(
        per("best_first") < per("plane"),
        "best first reads fewer records"
    );
    let png = std::fs::read(dir.join("bandwidth.png")).expect("bandwidth.png");
    assert_eq!(&png[1..4], b"PNG");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_grid_names_its_field() {
    let dir = std::env::temp_dir().join(format!("pm-bandwidth-bad-{}", std::process::id()));
    let out = dir.to_string_lossy().into_owned();
    for (grid, want) in [
        ("cache=16q", "cache"),
        ("queues=17", "COUNTxSLOTS"),
        ("layout=veb", "layout"),
        ("ways=3", "ways=3"),
        ("colour=red", "unknown key `colour`"),
    ] {
        let o = pmsim(&[
            "bandwidth",
            "scenes/tiny.toml",
            "--out",
            &out,
            "--grid",
            grid,
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{grid}: {err}");
        assert!(err.contains(want), "{grid}: {err}");
        assert!(!err.contains("panicked"), "{grid}: {err}");
    }
    assert!(!dir.exists(), "no work before the grid is checked");
}
