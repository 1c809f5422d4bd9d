//! `pmsim` against bad input (issue 13): corrupted recordings, flags that would do no work or
//! be ignored, unwritable waveform folders, bad vector files, `--compare` references. Each test
//! runs the built binary and asserts a clear error (exit 2, naming the file, line, field or
//! flag; never a panic, exit 101, or an abort) or the documented behaviour. The reader's own
//! fixtures and fuzzers are `model/tests/streams.rs`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scene(name: &str) -> PathBuf {
    root().join("scenes").join(name)
}

/// A fresh empty folder for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmsim-harden-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run pmsim in `cwd`: this build's, or `PMSIM_BIN` (to show that another build, e.g. an
/// older main, fails these tests).
fn pmsim_in(cwd: &Path, args: &[&str]) -> Output {
    let exe = std::env::var_os("PMSIM_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_pmsim")));
    Command::new(exe)
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("pmsim runs")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A clean error: exit 2 and every needle in stderr.
fn refused(o: &Output, needles: &[&str]) -> String {
    let (out, err) = text(o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "expected a clean error\nstdout: {out}\nstderr: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "stderr does not name `{n}`: {err}");
    }
    err
}

/// A refused flag (exit 2) named in the error.
#[cfg(pm_rtl)]
fn refused_flag(o: &Output, flag: &str) {
    let (_, err) = text(o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(flag), "{err}");
}

fn succeeded(o: &Output) -> String {
    let (out, err) = text(o);
    assert!(o.status.success(), "stdout: {out}\nstderr: {err}");
    out
}

/// A recording of one 16 x 16 tile of the Cornell box with 2 final-gather rays, made once with
/// `pmsim render --record`.
fn recording() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = tmp("recording");
        let rec = d.join("streams");
        let o = pmsim_in(
            &d,
            &[
                "render",
                scene("cornell_box.toml").to_str().unwrap(),
                "--size",
                "16x16",
                "--set",
                "final_gather_rays=2",
                "--set",
                "global_photons=3000",
                "--record",
                rec.to_str().unwrap(),
                "--out",
                d.join("render").to_str().unwrap(),
            ],
        );
        succeeded(&o);
        rec
    })
}

/// A copy of the recording to corrupt.
#[cfg(pm_rtl)]
fn copy(name: &str) -> PathBuf {
    let d = tmp(name);
    for e in std::fs::read_dir(recording()).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), d.join(e.file_name())).unwrap();
    }
    d
}

#[cfg(pm_rtl)]
fn edit_json_line(dir: &Path, file: &str, n: usize, f: impl FnOnce(&mut serde_json::Value)) {
    let t = std::fs::read_to_string(dir.join(file)).unwrap();
    let mut lines: Vec<String> = t.lines().map(String::from).collect();
    let mut v: serde_json::Value = serde_json::from_str(&lines[n]).unwrap();
    f(&mut v);
    lines[n] = v.to_string();
    std::fs::write(dir.join(file), lines.join("\n") + "\n").unwrap();
}

#[test]
fn a_recording_is_written_atomically_with_map_checksums() {
    let d = recording();
    let names: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        !names.iter().any(|n| n.starts_with(".pmsim-tmp")),
        "{names:?}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["format"], "pmsim-streams-2");
    let img = std::fs::read(d.join("global.pmkd")).unwrap();
    assert_eq!(m["maps"][0]["bytes"], img.len());
    assert_eq!(
        m["maps"][0]["fnv1a64"],
        format!("{:016x}", pm_model::render::streams::fnv1a64(&img))
    );
}

// Finding 15: --compare is read before the render; identical images give PSNR +inf.
#[test]
fn render_compare_is_checked_before_rendering_and_identical_images_give_inf() {
    let d = tmp("compare");
    let tiny = scene("tiny.toml");
    let t = tiny.to_str().unwrap();
    let out = d.join("out");
    let o = pmsim_in(
        &d,
        &[
            "render",
            t,
            "--size",
            "8x6",
            "--compare",
            "missing.exr",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let e = refused(&o, &["missing.exr"]);
    assert_eq!(e.matches("os error").count(), 1, "the cause once: {e}");
    assert!(!out.exists(), "a refused --compare must not write images");
    // Output and recording folders that cannot be written are refused before the render.
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let f = file.to_str().unwrap();
    for flag in ["--out", "--record"] {
        let o = pmsim_in(&d, &["render", t, "--size", "8x6", flag, f]);
        refused(&o, &[f]);
        assert!(o.stdout.is_empty(), "nothing was rendered");
    }
    succeeded(&pmsim_in(
        &d,
        &["render", t, "--size", "8x6", "--out", out.to_str().unwrap()],
    ));
    let reference = out.join("image.exr");
    // A reference of the wrong size: refused before the render, the old output untouched.
    let before = std::fs::read(out.join("stats.json")).unwrap();
    let o = pmsim_in(
        &d,
        &[
            "render",
            t,
            "--size",
            "8x8",
            "--compare",
            reference.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    refused(&o, &["image.exr", "8x6", "8x8"]);
    assert_eq!(std::fs::read(out.join("stats.json")).unwrap(), before);
    // The same render against its own previous output: identical, PSNR +inf.
    let o = pmsim_in(
        &d,
        &[
            "render",
            t,
            "--size",
            "8x6",
            "--compare",
            reference.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let s = succeeded(&o);
    assert!(s.contains("PSNR inf dB"), "{s}");
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    assert_eq!(stats["error"]["psnr_db"], "inf");
    assert_eq!(stats["error"]["rmse"], 0.0);
}

// Findings 7 and 17: --set errors name the flag, not a line past the file's end; k above
// the gatherer's K_MAX is refused at load.
#[test]
fn set_errors_name_the_flag_and_k_is_bounded() {
    let d = tmp("set");
    let cb = scene("cornell_box.toml");
    let lines = std::fs::read_to_string(&cb).unwrap().lines().count();
    for (kv, needle) in [
        ("k=0", "--set k=0"),
        ("k=100", "--set k=100"),
        ("k=fifty", "--set k=fifty"),
    ] {
        let o = pmsim_in(
            &d,
            &["render", cb.to_str().unwrap(), "--set", kv, "--size", "4x4"],
        );
        let e = refused(&o, &["run.k", needle]);
        for (i, _) in e.match_indices("cornell_box.toml:") {
            let n: String = e[i + 17..]
                .chars()
                .take_while(|c| c.is_ascii_digit())
                .collect();
            if let Ok(n) = n.parse::<usize>() {
                assert!(n <= lines, "line {n} of a {lines}-line file: {e}");
            }
        }
    }
    assert!(!d.join("out").exists());
}

#[cfg(pm_rtl)]
mod rtl {
    use super::*;

    /// `pmsim cosim gatherer` on `rec`, with the scene it was recorded from (so that an old
    /// pmsim's fallback to the scene would work, and only the checks can refuse).
    fn cosim(rec: &Path, extra: &[&str]) -> Output {
        let sc = scene("cornell_box.toml");
        let mut a = vec![
            "cosim",
            "gatherer",
            sc.to_str().unwrap(),
            "--streams",
            rec.to_str().unwrap(),
            "--max-requests",
            "2",
            "--no-fifo-compare",
        ];
        a.extend_from_slice(extra);
        pmsim_in(&root(), &a)
    }

    /// Set bit `bit` of line `n`'s word.
    fn set_bit(dir: &Path, file: &str, n: usize, bit: usize) {
        use pm_model::render::streams::{from_hex, to_hex};
        edit_json_line(dir, file, n, |v| {
            let w = v["width"].as_u64().unwrap() as usize;
            let mut b = from_hex(v["hex"].as_str().unwrap(), w).unwrap();
            let x = b[bit];
            b.set(bit, !x);
            v["hex"] = to_hex(&b, w).into();
        });
    }

    /// `pmsim cosim controller` (stage 3) refuses what its top does not do, before any render.
    #[test]
    fn cosim_controller_refuses_what_stage_3_does_not_do() {
        let sc = scene("cornell_box.toml");
        let s = sc.to_str().unwrap();
        let run = |extra: &[&str]| {
            let mut a = vec!["cosim", "controller", s];
            a.extend_from_slice(extra);
            pmsim_in(&root(), &a)
        };
        refused(
            &run(&["--set", "pixel_samples=2"]),
            &["pixel sample", "pixel_samples"],
        );
        refused(
            &run(&["--set", "ic_scope=\"neighbours\""]),
            &["tile-local", "ic_scope"],
        );
        refused(&run(&["--tiles", "0"]), &["--tiles"]);
        refused(&run(&["--double"]), &["cosim gatherer"]);
    }

    #[test]
    fn cosim_replays_the_recording() {
        let o = cosim(recording(), &["--tiles", "1"]);
        let s = succeeded(&o);
        assert!(s.contains("mismatches 0"), "{s}");
    }

    // Findings 1-3 (panics and aborts) through the cosim loader.
    #[test]
    fn cosim_refuses_corrupted_words_with_file_line_and_field() {
        let p = pm_model::params::Params::HARDWARE;
        let l = pm_model::catalog::find(&p, "rc_fg_hit").unwrap();
        let sign = l.field("w_acc").unwrap().leaves()[0].offset + 15;
        let d = copy("c-neg");
        set_bit(&d, "rc_to_pg.jsonl", 0, sign);
        refused(&cosim(&d, &[]), &["rc_to_pg.jsonl:1", "hex"]);
        let d = copy("c-tile");
        edit_json_line(&d, "rc_to_pg.jsonl", 0, |v| {
            v["tile"] = 4294967295u64.into()
        });
        refused(&cosim(&d, &["--tiles", "1"]), &["rc_to_pg.jsonl:1", "tile"]);
        let d = copy("c-width");
        edit_json_line(&d, "rc_to_pg.jsonl", 0, |v| {
            v["width"] = serde_json::json!(1e15)
        });
        refused(&cosim(&d, &[]), &["rc_to_pg.jsonl:1", "width"]);
    }

    // Findings 9-12 through the cosim loader.
    #[test]
    fn cosim_requires_and_checks_manifest_maps_and_results() {
        let d = copy("c-nomanifest");
        std::fs::remove_file(d.join("manifest.json")).unwrap();
        refused(&cosim(&d, &[]), &["manifest.json"]);
        let d = copy("c-nomap");
        std::fs::remove_file(d.join("global.pmkd")).unwrap();
        refused(&cosim(&d, &[]), &["global.pmkd"]);
        let d = copy("c-garbage");
        edit_json_line(&d, "pg_to_ctrl.jsonl", 1, |v| v["hex"] = "zz".into());
        refused(&cosim(&d, &[]), &["pg_to_ctrl.jsonl:2"]);
    }

    /// A recorded result changed in a way the reader cannot see (a valid word: the lowest
    /// mantissa bit of a non-zero contribution) is caught by the functional gatherer's answer.
    #[test]
    fn cosim_checks_recorded_results_against_the_maps() {
        let p = pm_model::params::Params::HARDWARE;
        let l = pm_model::catalog::find(&p, "pg_res_fg").unwrap();
        let fp = l.field("fp_part").unwrap().leaves()[0].offset;
        let d = copy("c-result");
        let t = std::fs::read_to_string(d.join("pg_to_ctrl.jsonl")).unwrap();
        // A final-gather result with a non-zero first channel.
        let n = t
            .lines()
            .position(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                let w = v["width"].as_u64().unwrap() as usize;
                let b = pm_model::render::streams::from_hex(v["hex"].as_str().unwrap(), w).unwrap();
                v["packet"] == "pg_res_fg" && pm_model::packet::load(&b, fp, 15) != 0
            })
            .expect("a lit final gather");
        set_bit(&d, "pg_to_ctrl.jsonl", n, fp);
        assert!(
            pm_model::render::streams::read(&d).is_ok(),
            "the word stays valid"
        );
        refused(
            &cosim(&d, &[]),
            &["pg_to_ctrl.jsonl", "functional gatherer"],
        );
        // A corrupted map body whose checksum was updated too: the answers change.
        let d = copy("c-map");
        let mut img = std::fs::read(d.join("global.pmkd")).unwrap();
        let k = img.len() - 7;
        img[k] ^= 0x40;
        std::fs::write(d.join("global.pmkd"), &img).unwrap();
        let sum = format!("{:016x}", pm_model::render::streams::fnv1a64(&img));
        let m = d.join("manifest.json");
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&m).unwrap()).unwrap();
        v["maps"][0]["fnv1a64"] = sum.into();
        std::fs::write(&m, v.to_string()).unwrap();
        let o = cosim(&d, &[]);
        assert_eq!(o.status.code(), Some(2), "{:?}", text(&o));
    }

    // Finding 13: flags that would do no work, or be ignored.
    #[test]
    fn cosim_refuses_flags_that_do_no_work_or_are_ignored() {
        let r = recording();
        refused(&cosim(r, &["--tiles", "0"]), &["--tiles"]);
        refused(&cosim(r, &["--tiles", "100000"]), &["--tiles", "100000"]);
        refused(&cosim(r, &["--max-requests", "0"]), &["--max-requests"]);
        refused(&cosim(r, &["--set", "k=20"]), &["--set"]);
        refused(&cosim(r, &["--size", "32x32"]), &["--size"]);
    }

    // Finding 17: a bad override is refused before the render starts.
    #[test]
    fn cosim_refuses_a_bad_override_before_rendering() {
        let d = tmp("c-k100");
        let o = pmsim_in(
            &d,
            &[
                "cosim",
                "gatherer",
                scene("cornell_box.toml").to_str().unwrap(),
                "--set",
                "k=100",
            ],
        );
        refused(&o, &["run.k"]);
        assert!(!d.join("out").exists(), "nothing rendered");
    }

    // Findings 4, 5 and 8: waveform folders are checked at start and named; injections into
    // inputs or past the run are refused.
    #[test]
    fn selftest_checks_vcd_folder_injection_and_cycles() {
        let d = tmp("selftest");
        let file = d.join("a-file");
        std::fs::write(&file, "x").unwrap();
        let f = file.to_str().unwrap();
        let sub = file.join("sub");
        let s = sub.to_str().unwrap();
        for dir in [f, s] {
            let o = pmsim_in(
                &d,
                &[
                    "selftest",
                    "--cycles",
                    "3000",
                    "--inject-flip",
                    "2000:out_sum_o:0",
                    "--vcd",
                    dir,
                    "--vcd-window",
                    "50",
                ],
            );
            refused(&o, &[dir]);
        }
        let o = pmsim_in(
            &d,
            &[
                "selftest",
                "--cycles",
                "1000",
                "--inject-flip",
                "100:in_data_i:0",
            ],
        );
        refused(&o, &["--inject-flip", "in_data_i", "input"]);
        let o = pmsim_in(
            &d,
            &[
                "selftest",
                "--cycles",
                "1000",
                "--inject-flip",
                "5000:out_sum_o:0",
            ],
        );
        refused(&o, &["--inject-flip", "5000"]);
        refused(&pmsim_in(&d, &["selftest", "--cycles", "0"]), &["--cycles"]);
        // An output flip is found at its cycle, on its port, and the window is written.
        let vcd = d.join("vcd");
        let o = pmsim_in(
            &d,
            &[
                "selftest",
                "--cycles",
                "3000",
                "--inject-flip",
                "2000:out_sum_o:3",
                "--vcd",
                vcd.to_str().unwrap(),
                "--vcd-window",
                "50",
            ],
        );
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{out}{err}");
        assert!(
            out.contains("out_sum_o") && out.contains("FAILED at cycle 2000"),
            "{out}"
        );
        assert!(vcd.join("rtl.vcd").exists() && vcd.join("model.vcd").exists());
        // A waveform that cannot be written after the mismatch (its name is taken by a
        // folder): the report is still printed, the failure named after it.
        let blocked = d.join("blocked");
        std::fs::create_dir_all(blocked.join("model.vcd")).unwrap();
        let o = pmsim_in(
            &d,
            &[
                "selftest",
                "--cycles",
                "3000",
                "--inject-flip",
                "2000:out_sum_o:3",
                "--vcd",
                blocked.to_str().unwrap(),
                "--vcd-window",
                "50",
            ],
        );
        let (out, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{out}{err}");
        assert!(
            out.contains("out_sum_o") && out.contains("FAILED at cycle 2000"),
            "{out}"
        );
        assert!(
            err.contains("model.vcd") && !err.contains("panicked"),
            "{err}"
        );
    }

    // The cosim loader on mutated recordings: the reader, the tiles, the real-processor setup
    // and the results check return a clean result, never panic (the oracle meets only words
    // the reader let through, which may still differ from the render's).
    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config {
            cases: std::env::var("PM_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(24),
            failure_persistence: None,
            rng_seed: proptest::test_runner::RngSeed::Fixed(
                pm_model::sampling::seed_from_env("cosim_loader_fuzz", 0x5EED_0000_0000_0013),
            ),
            ..proptest::test_runner::Config::default()
        })]
        #[test]
        fn the_cosim_loader_never_panics_on_mutated_words(
            file in 0..3usize,
            line in proptest::prelude::any::<usize>(),
            bits in proptest::collection::vec(0..539usize, 1..4),
        ) {
            use pm_testbench::cosim::gatherer::{check_results, real_setup_of, tiles_of};
            let name = ["rc_to_pg.jsonl", "ctrl_to_pg.jsonl", "pg_to_ctrl.jsonl"][file];
            let d = copy("c-fuzz");
            let n = std::fs::read_to_string(d.join(name)).unwrap().lines().count();
            edit_json_line(&d, name, line % n, |v| {
                use pm_model::render::streams::{from_hex, to_hex};
                let w = v["width"].as_u64().unwrap() as usize;
                let mut b = from_hex(v["hex"].as_str().unwrap(), w).unwrap();
                for &k in &bits {
                    let k = k % w;
                    let x = b[k];
                    b.set(k, !x);
                }
                v["hex"] = to_hex(&b, w).into();
            });
            if let Ok(rec) = pm_model::render::streams::read(&d) {
                let tiles = tiles_of(&rec);
                proptest::prop_assert_eq!(tiles.len(), 1);
                let setup = real_setup_of(&rec).unwrap_or_else(|e| panic!("{e:#}"));
                let _ = check_results(&rec, &*setup.oracle, tiles.len());
            }
            let _ = std::fs::remove_dir_all(&d);
        }
    }

    #[test]
    fn cosim_checks_the_vcd_folder_at_start() {
        let d = tmp("c-vcd");
        let file = d.join("a-file");
        std::fs::write(&file, "x").unwrap();
        let f = file.to_str().unwrap();
        refused(&cosim(recording(), &["--vcd", f]), &[f]);
    }

    // Findings 14 and 18: vector files.
    #[test]
    fn fp16_refuses_empty_signed_and_overlong_vector_files() {
        let d = tmp("fp16");
        let w = |name: &str, body: &[u8]| {
            let p = d.join(name);
            std::fs::write(&p, body).unwrap();
            p.to_str().unwrap().to_string()
        };
        let empty = w("empty.txt", b"");
        refused(
            &pmsim_in(&d, &["fp16", "add", &empty]),
            &["empty.txt", "no vectors"],
        );
        let comments = w("comments.txt", b"# nothing\n\n# here\n");
        refused(
            &pmsim_in(&d, &["fp16", "add", &comments]),
            &["comments.txt", "no vectors"],
        );
        let signed = w("signed.txt", b"+3C0 3C00 4000 00\n");
        refused(
            &pmsim_in(&d, &["fp16", "add", &signed]),
            &["signed.txt:1", "not hex"],
        );
        let long = w("long.txt", &vec![b'A'; 8 << 20]);
        let e = refused(
            &pmsim_in(&d, &["fp16", "add", &long]),
            &["long.txt", "longer than"],
        );
        assert!(
            e.len() < 400,
            "the error quotes the line: {} bytes",
            e.len()
        );
        refused(
            &pmsim_in(&d, &["fp16", "add", "--generate", "0"]),
            &["--generate"],
        );
        // Flags of another mode are refused, not ignored.
        let ok = w("ok.txt", b"3C00 3C00 4000 00\n");
        for extra in [["--threads", "4"], ["--seed", "7"]] {
            let mut a = vec!["fp16", "add", ok.as_str()];
            a.extend_from_slice(&extra);
            refused_flag(&pmsim_in(&d, &a), extra[0]);
        }
        assert!(succeeded(&pmsim_in(&d, &["fp16", "add", &ok])).contains("1 passed, 0 failed"));
        let o = pmsim_in(&d, &["fp16", "mul", "--generate", "3"]);
        assert_eq!(succeeded(&o).lines().count(), 3);
    }
}

// Finding 13's class: a flag of another benchmark, or one that measures nothing, is refused.
#[test]
fn bench_refuses_flags_of_another_benchmark_and_no_work() {
    let d = tmp("bench");
    refused(
        &pmsim_in(&d, &["bench", "knn", "--cycles", "5"]),
        &["--cycles", "knn"],
    );
    refused(
        &pmsim_in(&d, &["bench", "knn", "--queries", "0"]),
        &["--queries"],
    );
    refused(
        &pmsim_in(&d, &["bench", "lockstep", "--queries", "3"]),
        &["--queries"],
    );
    refused(
        &pmsim_in(&d, &["bench", "gatherer", "--cycles", "0"]),
        &["--cycles"],
    );
}

/// A recording of another energy table cannot be replayed on the RTL (its words are laid out
/// for 4 x 8): refused naming the manifest, with the double too.
#[cfg(pm_rtl)]
#[test]
fn cosim_refuses_a_recording_of_another_energy_table() {
    let d = tmp("c-cj");
    let rec = d.join("streams");
    let o = pmsim_in(
        &d,
        &[
            "render",
            scene("cornell_box.toml").to_str().unwrap(),
            "--size",
            "16x16",
            "--set",
            "final_gather_rays=1",
            "--set",
            "global_photons=2000",
            "--set",
            "c_j_theta=2",
            "--record",
            rec.to_str().unwrap(),
            "--out",
            d.join("render").to_str().unwrap(),
        ],
    );
    succeeded(&o);
    for extra in [&[][..], &["--double"][..]] {
        let sc = scene("cornell_box.toml");
        let mut a = vec![
            "cosim",
            "gatherer",
            sc.to_str().unwrap(),
            "--streams",
            rec.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        refused(&pmsim_in(&d, &a), &["manifest.json", "c_j_theta"]);
    }
}
