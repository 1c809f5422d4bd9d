//! The frame's shards as a Slurm job array (scripts/slurm/cosim-frame.sbatch, docs/frame.md
//! "Shards"): two array tasks on the machine's one-node cluster (scripts/slurm/one-node.sh,
//! started by .ci/run), then `pmsim merge`: the whole frame, bit-identical to the golden render.
//! Without a cluster the test says so and passes, unless `PMSIM_REQUIRE_SLURM=1` (CI sets it).

use std::path::PathBuf;
use std::process::{Command, ExitCode};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn cluster_up() -> bool {
    Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("idle"))
}

#[test]
fn the_shards_run_as_a_slurm_array_and_merge_into_the_golden_frame() {
    if !cluster_up() {
        assert!(
            std::env::var("PMSIM_REQUIRE_SLURM").as_deref() != Ok("1"),
            "PMSIM_REQUIRE_SLURM=1 but no idle Slurm node: run scripts/slurm/one-node.sh"
        );
        eprintln!("no Slurm cluster here (scripts/slurm/one-node.sh starts one): not run");
        return;
    }
    let work = std::env::temp_dir().join(format!("pm_slurm_frame_{}", std::process::id()));
    let out = work.join("out");
    std::fs::create_dir_all(&work).unwrap();
    let st = Command::new("sbatch")
        .current_dir(&work)
        .env("PMSIM", env!("CARGO_BIN_EXE_pmsim"))
        .args(["--wait", "--array=0-1", "--cpus-per-task=1", "--export=ALL"])
        .arg(root().join("scripts/slurm/cosim-frame.sbatch"))
        .arg(root().join("scenes/cornell_box.toml"))
        .arg(&out)
        .args([
            "--set",
            "final_gather_rays=2",
            "--set",
            "global_photons=2000",
            "--set",
            "caustic_photons=2000",
        ])
        .status()
        .expect("sbatch runs");
    let logs: Vec<String> = std::fs::read_dir(&work)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".out"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
        .collect();
    assert!(st.success(), "the array failed:\n{}", logs.join("\n---\n"));
    assert_eq!(logs.len(), 2, "one log per array task");
    for l in &logs {
        assert!(
            l.lines()
                .last()
                .is_some_and(|x| x.ends_with("image identical: yes")),
            "{l}"
        );
    }
    let shards = vec![out.join("shard-0"), out.join("shard-1")];
    let merged = out.join("frame");
    assert_eq!(
        pm_testbench::cosim::frame::part::merge(&shards, &merged).unwrap(),
        ExitCode::SUCCESS
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("stats.json")).unwrap()).unwrap();
    assert_eq!(s["image_identical"], true);
    assert_eq!(s["tiles_rendered"], 4);
    assert_eq!(s["mismatches"], 0);
}
