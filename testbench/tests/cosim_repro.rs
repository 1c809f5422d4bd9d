//! Repro lines that paste (`crate::harness::repro`): a failing `pmsim cosim` prints the whole
//! command that reproduces it; this test runs `pmsim` as a user would, takes the printed repro
//! line, runs it as printed (split by a POSIX shell's rules), and checks that it fails at the
//! same cycle of the same unit. The failure is a deliberate fault in the model
//! (`--mutate-controller`, `--inject-flip`), so the RTL is right and the checker must say so.
//! Also: a passing run's waveforms of a chosen cycle range (`--wave-cycles`) are written, with
//! times in the clock's period (`--clock-mhz`), and as FST (`--fst`) they hold what the VCDs hold;
//! `pmsim enums --save-file` on them writes GTKWave save files that name every state.
#![cfg(pm_rtl)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A fresh working folder (the cosim commands write `out/` relative to it).
fn workdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pm_repro_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run `pmsim` with `args` in `dir`: (success, stdout).
fn pmsim(dir: &Path, args: &[String]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_pmsim"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!err.contains("panicked"), "{err}");
    (o.status.success(), format!("{out}\n{err}"))
}

/// The (unit, cycle) of the first `LOCKSTEP MISMATCH in UNIT at cycle C` line.
fn mismatch(out: &str) -> (String, u64) {
    let l = out
        .lines()
        .find_map(|l| l.trim().strip_prefix("LOCKSTEP MISMATCH in "))
        .unwrap_or_else(|| panic!("no mismatch report in:\n{out}"));
    let (unit, cycle) = l.split_once(" at cycle ").unwrap();
    (unit.to_string(), cycle.trim().parse().unwrap())
}

/// The repro line's words after `pmsim` (the comment after `#` dropped).
fn repro(out: &str) -> Vec<String> {
    let l = out
        .lines()
        .find_map(|l| l.trim().strip_prefix("repro: "))
        .unwrap_or_else(|| panic!("no repro line in:\n{out}"));
    let cmd = l.split(" #").next().unwrap();
    let words = shlex::split(cmd).unwrap_or_else(|| panic!("does not parse: {cmd}"));
    assert_eq!(words[0], "pmsim", "{cmd}");
    words[1..].to_vec()
}

fn small(scene: &str) -> Vec<String> {
    [
        scene,
        "--size",
        "16x16",
        "--set",
        "final_gather_rays=2",
        "--set",
        "global_photons=2000",
        "--set",
        "caustic_photons=2000",
    ]
    .map(String::from)
    .to_vec()
}

fn check_repro(name: &str, first: Vec<String>) {
    let dir = workdir(name);
    let (ok, out) = pmsim(&dir, &first);
    assert!(!ok, "the faulty run passed:\n{out}");
    let at = mismatch(&out);
    let again = repro(&out);
    assert_ne!(
        again, first,
        "the repro line should be complete, not the input echoed"
    );
    let (ok2, out2) = pmsim(&dir, &again);
    assert!(!ok2, "the repro line passed:\n{out2}");
    assert_eq!(mismatch(&out2), at, "{out2}");
    // The repro line of the repro is the same line.
    assert_eq!(repro(&out2), again);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_controller_repro_line_reproduces_the_mismatch() {
    let scene = root().join("scenes/cornell_box.toml");
    let mut a = vec!["cosim".to_string(), "controller".to_string()];
    a.extend(small(&scene.display().to_string()));
    a.extend(["--mutate-controller", "hash-dim"].map(String::from));
    check_repro("ctrl", a);
}

#[test]
fn a_frame_repro_line_reproduces_the_mismatch() {
    let scene = root().join("scenes/cornell_box.toml");
    let mut a = vec!["cosim".to_string(), "frame".to_string()];
    a.extend(small(&scene.display().to_string()));
    a.extend(["--mutate-controller", "wacc-bit", "--jobs", "1"].map(String::from));
    check_repro("frame", a);
}

/// A passing run with `--wave-cycles` writes both sides' waves of exactly those cycles, at the
/// clock's period (5 ns at 200 MHz, 1 ns at 1000 MHz), and the window folder stays empty.
#[test]
fn a_passing_run_writes_the_waves_asked_for_in_the_clocks_time() {
    let scene = root().join("scenes/cornell_box.toml");
    let dir = workdir("waves");
    let mut a = vec!["cosim".to_string(), "controller".to_string()];
    a.extend(small(&scene.display().to_string()));
    a.extend(
        [
            "--vcd",
            "w",
            "--wave-cycles",
            "100..150",
            "--clock-mhz",
            "1000",
        ]
        .map(String::from),
    );
    let (ok, out) = pmsim(&dir, &a);
    assert!(ok, "{out}");
    for side in ["rtl.vcd", "model.vcd"] {
        let f = dir.join("w").join(side);
        let text = std::fs::read_to_string(&f).unwrap();
        let times: Vec<u64> = text
            .lines()
            .filter_map(|l| l.strip_prefix('#'))
            .map(|t| t.parse().unwrap())
            .collect();
        // Cycle c at c ns with the clock low and c ns + 500 ps at the rising edge.
        assert_eq!(times.first(), Some(&100_000), "{}", f.display());
        assert_eq!(times.last(), Some(&149_500), "{}", f.display());
        assert!(
            text.contains("1ps") || text.contains("1 ps"),
            "{}",
            f.display()
        );
    }
    assert!(!dir.join("w/mismatch").exists());
    save_files_name_the_states(&dir, &dir.join("w"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `pmsim enums --save-file` on a controller run's waves `w`: both sides' save files attach
/// the top's state filter to `phase_q` and each sub-block's own to its `state_q` (three
/// modules with a 3-bit `state_q` each), and every filter they name exists.
fn save_files_name_the_states(dir: &Path, w: &Path) {
    let a: Vec<String> = [
        "enums",
        "--filters",
        &w.join("filters").display().to_string(),
        "--save-file",
        &w.join("rtl.vcd").display().to_string(),
        &w.join("model.vcd").display().to_string(),
    ]
    .map(String::from)
    .to_vec();
    let (ok, out) = pmsim(dir, &a);
    assert!(ok, "{out}");
    for side in ["rtl", "model"] {
        let f = w.join(format!("{side}.gtkw"));
        let text = std::fs::read_to_string(&f).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        // Each filtered trace is `@2022`, `^N path`, the signal.
        let filtered: Vec<(&str, &str)> = lines
            .windows(3)
            .filter(|l| l[0] == "@2022")
            .map(|l| (l[1].split_once(' ').unwrap().1, l[2]))
            .collect();
        for (filter, _) in &filtered {
            assert!(Path::new(filter).exists(), "{side}: {filter}");
        }
        let has = |file: &str, sig: &str| {
            filtered
                .iter()
                .any(|(f, s)| f.ends_with(file) && s.ends_with(sig))
        };
        assert!(
            has("pm_controller.phase_e.txt", "pm_controller.phase_q[3:0]"),
            "{side}: {filtered:?}"
        );
        for (file, sig) in [
            ("pm_ctrl_fg_dir.state_e.txt", "u_fg_dir.state_q[2:0]"),
            ("pm_ctrl_irr_cache.state_e.txt", "u_irr_cache.state_q[2:0]"),
            ("pm_ctrl_is_table.state_e.txt", "u_is_table.state_q[2:0]"),
        ] {
            assert!(has(file, sig), "{side}: {sig} in {filtered:?}");
        }
        assert!(text.contains(&format!(
            "[dumpfile] \"{}",
            w.join(format!("{side}.vcd")).display()
        )));
    }
}

/// Every signal's changes (time, bits) as an independent reader (`wellen`) reads a VCD or FST
/// file, repeated values dropped (the FST writer keeps only changes), and a leading unknown
/// value at time 0 dropped.
fn changes(path: &Path) -> std::collections::BTreeMap<String, Vec<(u64, String)>> {
    let mut w = wellen::simple::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let vars: Vec<(String, wellen::SignalRef)> = {
        let h = w.hierarchy();
        h.iter_vars()
            .map(|v| (v.full_name(h), v.signal_ref()))
            .collect()
    };
    let mut refs: Vec<_> = vars.iter().map(|v| v.1).collect();
    refs.sort();
    refs.dedup();
    w.load_signals(&refs);
    let times = w.time_table().to_vec();
    vars.into_iter()
        .map(|(name, r)| {
            let s = w.get_signal(r).unwrap();
            let mut list: Vec<(u64, String)> = Vec::new();
            for (i, v) in s.iter_changes() {
                let b = v.to_bit_string().unwrap();
                // An FST starts at time 0: before a span's first cycle its signals are x.
                if list.is_empty() && times[i as usize] == 0 && b.bytes().all(|c| c == b'x') {
                    continue;
                }
                if list.last().map(|l| &l.1) != Some(&b) {
                    list.push((times[i as usize], b));
                }
            }
            (name, list)
        })
        .collect()
}

/// `--fst DIR` writes the waveforms `--vcd DIR` writes, as FST: read back by an independent
/// reader, both sides' files hold the same signals (names, hierarchy) with the same changes at
/// the same times, and no VCD is left behind.
#[test]
fn fst_files_hold_what_the_vcds_hold() {
    let scene = root().join("scenes/cornell_box.toml");
    let dir = workdir("fst");
    let run = |flag: &str, sub: &str| {
        let mut a = vec!["cosim".to_string(), "controller".to_string()];
        a.extend(small(&scene.display().to_string()));
        a.extend([flag, sub, "--wave-cycles", "100..900"].map(String::from));
        let (ok, out) = pmsim(&dir, &a);
        assert!(ok, "{out}");
        out
    };
    run("--vcd", "v");
    let out = run("--fst", "f");
    for side in ["rtl", "model"] {
        let fst = dir.join("f").join(format!("{side}.fst"));
        assert!(out.contains(&fst.file_name().unwrap().to_string_lossy().to_string()));
        assert!(!dir.join("f").join(format!("{side}.vcd")).exists());
        let want = changes(&dir.join("v").join(format!("{side}.vcd")));
        let got = changes(&fst);
        assert!(want.len() > 20, "{side}: {} signals", want.len());
        assert_eq!(
            want.keys().collect::<Vec<_>>(),
            got.keys().collect::<Vec<_>>(),
            "{side}"
        );
        let mut moving = 0;
        for (name, w) in &want {
            assert_eq!(w, &got[name], "{side}: {name}");
            moving += (w.len() > 1) as usize;
        }
        assert!(moving > 5, "{side}: only {moving} signals change");
        fst_names_the_states(&fst, side);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The FST's state registers carry the RTL's enum tables, read back by `wellen`: the top's
/// `phase_q` its `phase_e` (literals in declaration order, values in binary), and each
/// sub-block's 3-bit `state_q` its own module's `state_e`; a packet port none.
fn fst_names_the_states(fst: &Path, side: &str) {
    let w = wellen::simple::read(fst).unwrap_or_else(|e| panic!("{}: {e}", fst.display()));
    let h = w.hierarchy();
    let table = |suffix: &str| -> Option<(String, Vec<(String, String)>)> {
        let v = h
            .iter_vars()
            .find(|v| v.full_name(h).ends_with(suffix))
            .unwrap_or_else(|| panic!("{side}: no {suffix}"));
        v.enum_type(h).map(|(n, m)| {
            let m = m
                .iter()
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect();
            (n.to_string(), m)
        })
    };
    let (name, map) = table("pm_controller.phase_q").expect("phase_q has no enum table");
    assert_eq!(name, "pm_controller::phase_e", "{side}");
    assert_eq!(map.len(), 10, "{side}: {map:?}");
    assert_eq!(map[0], ("0000".into(), "PhWait".into()), "{side}");
    assert_eq!(map[6], ("0110".into(), "PhSend".into()), "{side}");
    for (sig, module, first) in [
        ("u_fg_dir.state_q", "pm_ctrl_fg_dir", "StIdle"),
        ("u_irr_cache.state_q", "pm_ctrl_irr_cache", ""),
        ("u_is_table.state_q", "pm_ctrl_is_table", ""),
    ] {
        let (name, map) = table(sig).unwrap_or_else(|| panic!("{side}: {sig} has no table"));
        assert_eq!(name, format!("{module}::state_e"), "{side}: {sig}");
        assert!(map.iter().all(|(v, _)| v.len() == 3), "{side}: {map:?}");
        if !first.is_empty() {
            assert_eq!(map[0].1, first, "{side}: {sig}");
        }
    }
    assert!(table("cfg_bins_i").is_none(), "{side}");
    gtkwave_reads_the_tables(fst, side);
}

/// GTKWave's own reader (`fst2vcd -e`, which prints FST attributes as `$attrbegin`) finds the
/// top's table and a reference to it right before `phase_q`. Without GTKWave the check says so
/// and is skipped, unless `PMSIM_REQUIRE_GTKWAVE=1` (CI sets it).
fn gtkwave_reads_the_tables(fst: &Path, side: &str) {
    let out = match std::process::Command::new("fst2vcd")
        .arg("-e")
        .arg(fst)
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            assert!(
                std::env::var("PMSIM_REQUIRE_GTKWAVE").as_deref() != Ok("1"),
                "PMSIM_REQUIRE_GTKWAVE=1 but fst2vcd does not run: {e}"
            );
            eprintln!("fst2vcd not found (GTKWave): the FST tables are checked by wellen only");
            return;
        }
    };
    assert!(out.status.success(), "fst2vcd {}: {:?}", fst.display(), out);
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    let table = lines
        .iter()
        .find(|l| l.starts_with("$attrbegin misc 07 pm_controller::phase_e 10 PhWait PhRd "))
        .unwrap_or_else(|| panic!("{side}: GTKWave finds no phase_e table"));
    assert!(table.contains(" 0110 0111 1000 1001 "), "{side}: {table}");
    let handle = table.split(' ').nth_back(1).unwrap();
    let var = lines
        .iter()
        .position(|l| l.starts_with("$var ") && l.contains(" phase_q "))
        .unwrap_or_else(|| panic!("{side}: no phase_q"));
    assert_eq!(
        lines[var - 1],
        format!("$attrbegin misc 07 \"\" {handle} $end"),
        "{side}: phase_q's reference"
    );
}
