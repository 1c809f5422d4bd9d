//! Builds every RTL top with Verilator and generates the whole Rust binding to them, so adding
//! a block to the harness is adding its `.sv` file to `rtl/` and nothing else here.
//!
//! - The tops are derived from `rtl/`: every `rtl/pm_*.sv` that is not a `_pkg.sv` package is a
//!   top of the same name, Verilated with its default parameters. A module that cannot be a top
//!   opts out with a line comment `// pmsim: not-a-top: <reason>` in its file (the reason is
//!   required).
//! - For each top: `verilator --cc` on the files its hierarchy names (the packages first), then
//!   the generated makefile builds `V<top>__ALL.a`. Object directories are kept between builds
//!   and make compares timestamps, so editing one block rebuilds only the tops that contain it;
//!   the shims and the runtime are recompiled only when their inputs changed. One generated makefile runs all of
//!   these under cargo's jobserver (or `-j NUM_JOBS`), so the frontends and the C++ compiles of
//!   all tops share the cores without oversubscribing them.
//! - From each Verilated header: the port table, the C++ port copy code (`pmsim_ports.h`) for
//!   the shim `csrc/shim.cpp` (compiled once per top, with `PMSIM_HAS_CLK` set when the top has
//!   a `clk_i`), and `verilated_tops.rs`: the `extern "C"` declarations, one `TopFns` static per
//!   top named after the module (`pm_pg_queues` -> `PM_PG_QUEUES`) and the table `TOPS`;
//!   `src/verilated.rs` includes it.
//! - Between the frontends and the C++ compiles, the generated trigger of the input
//!   combinational region is patched so that the shim can skip that region when it evaluates a
//!   clock edge (`skip_edge_ico`: exact, and 8 % of the photon gatherer's time).
//! - The Verilator runtime objects named by the generated `_classes.mk` files, once.
//! - Under `cargo clippy` (which links nothing) only the frontends run: the bindings need the
//!   headers, not the compiled models.
//!
//! Without `verilator` on `PATH` nothing of this is built and the `pm_rtl` cfg is not set: the
//! crate is then the model-only `pmsim` (render, reference, sweep, packets, bench knn, gen-rtl),
//! whose RTL commands exit with a line saying they need Verilator. `PMSIM_REQUIRE_VERILATOR=1`
//! (set by `.ci/run`) makes a missing Verilator a build error instead, so CI cannot silently
//! skip the RTL tests.
//!
//! No Verilator crate is used: the published ones do not work with Verilator 5 as Debian ships
//! it (5.006); this script and the shim are the whole glue.

use std::env;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `PMSIM_REQUIRE_VERILATOR=1`: a missing Verilator is a build error, not a model-only build.
const REQUIRE: &str = "PMSIM_REQUIRE_VERILATOR";

/// The marker comment with which a module in `rtl/` opts out of being a Verilated top.
const NOT_A_TOP: &str = "// pmsim: not-a-top:";

/// Verilator's frontend flags (unchanged since the first harness: speed depends on them).
const VERILATOR_FLAGS: &[&str] = &[
    "--cc",
    "--trace",
    "--assert",
    "-O3",
    "--x-assign",
    "0",
    "--x-initial",
    "0",
    "-CFLAGS",
    "-fPIC",
];

/// The optimisation of the generated C++ (Verilator's default is -Os).
const MAKE_OPT: &str = "OPT_FAST=-O2 OPT_SLOW=-O1 OPT_GLOBAL=-O2";

fn main() {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let rtl = manifest.join("../rtl");
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());

    println!("cargo::rustc-check-cfg=cfg(pm_rtl)");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=csrc/shim.cpp");
    println!("cargo:rerun-if-changed={}", rtl.display());
    println!("cargo:rerun-if-env-changed={REQUIRE}");

    let version = match Command::new("verilator").arg("--version").output() {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).trim().to_string(),
        _ if env::var_os(REQUIRE).is_some_and(|v| v == "1") => fail(&format!(
            "Verilator was not found on PATH and {REQUIRE}=1: install Debian's package with \
             `sudo apt-get install -y verilator` (5.006 is supported)."
        )),
        _ => {
            // Look again once Verilator may have been installed: when PATH or one of its
            // directories changes (cheap, and only in this model-only case).
            println!("cargo:rerun-if-env-changed=PATH");
            for d in env::split_paths(&env::var_os("PATH").unwrap_or_default()) {
                if d.is_dir() {
                    println!("cargo:rerun-if-changed={}", d.display());
                }
            }
            println!(
                "cargo:warning=Verilator not found on PATH: pmsim is built without the RTL \
                 (selftest, fp16, cosim and bench lockstep/gatherer need it: \
                 sudo apt-get install -y verilator)"
            );
            return;
        }
    };
    println!("cargo:rustc-cfg=pm_rtl");
    println!("cargo:rustc-env=PMSIM_VERILATOR_VERSION={version}");
    let root = run_text(Command::new("verilator").args(["--getenv", "VERILATOR_ROOT"]));
    let include = PathBuf::from(root.trim()).join("include");

    let files = rtl_files(&rtl);
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    // Included headers (the assertion macros).
    for e in fs::read_dir(&rtl).into_iter().flatten().flatten() {
        if e.path().extension().is_some_and(|x| x == "svh") {
            println!("cargo:rerun-if-changed={}", e.path().display());
        }
    }
    let tops = tops(&files);
    if tops.is_empty() {
        fail(&format!("no RTL tops found in {}", rtl.display()));
    }

    // Under clippy nothing is linked: the headers (for the bindings) are enough, and the C++
    // compiles, most of this script's time, are skipped.
    let check_only = env::var_os("RUSTC_WORKSPACE_WRAPPER").is_some_and(|w| {
        Path::new(&w)
            .file_stem()
            .is_some_and(|s| s.to_string_lossy().starts_with("clippy-driver"))
    });
    verilate(&tops, &files, &rtl, &out, check_only);

    let mut runtime: Vec<String> = Vec::new();
    let mut built = Vec::new();
    for top in &tops {
        let mdir = mdir(&out, top);
        let header = fs::read_to_string(mdir.join(format!("V{top}.h")))
            .unwrap_or_else(|e| fail(&format!("Verilator wrote no header for {top}: {e}")));
        let mut ports = parse_ports(&header);
        // The buffer layout rule shared with pm_model::sim::PortMap (storage class, then
        // declaration order); a stable sort keeps the header's order within a class.
        ports.sort_by_key(|p| storage_class(p.width));
        if ports.is_empty() {
            fail(&format!("no ports found in the Verilated header of {top}"));
        }
        write_if_changed(&mdir.join("pmsim_ports.h"), &cpp_ports(&ports));
        let classes = fs::read_to_string(mdir.join(format!("V{top}_classes.mk")))
            .unwrap_or_else(|e| fail(&format!("{e}")));
        for g in globals(&classes) {
            if !runtime.contains(&g) {
                runtime.push(g);
            }
        }
        if !check_only {
            // Verilator names the archive V<top>__ALL.a; the linker wants lib<name>.a.
            let lib = out.join(format!("libV{top}.a"));
            fs::copy(mdir.join(format!("V{top}__ALL.a")), &lib)
                .unwrap_or_else(|e| fail(&format!("{}: {e}", lib.display())));
        }
        built.push(Top {
            name: top.clone(),
            has_clk: ports.iter().any(|p| p.name == "clk_i"),
            ports,
        });
    }
    write(&out.join("verilated_tops.rs"), &rust_bindings(&built));
    if check_only {
        return;
    }
    compile_shims(&built, &manifest, &out, &include, &runtime);
    // In dependency order (a static archive is scanned once): each shim before its model, the
    // runtime after all models.
    println!("cargo:rustc-link-search=native={}", out.display());
    for t in &built {
        println!("cargo:rustc-link-lib=static=pmsim_shim_{}", t.name);
        println!("cargo:rustc-link-lib=static=V{}", t.name);
    }
    println!("cargo:rustc-link-lib=static=pmsim_verilated_rt");
    println!("cargo:rustc-link-lib=stdc++");
    println!("cargo:rustc-link-lib=pthread");
}

/// A Verilated top as the bindings need it.
struct Top {
    name: String,
    has_clk: bool,
    ports: Vec<VPort>,
}

fn fail(msg: &str) -> ! {
    // A build-script panic shows its message; keep it the only line that matters.
    panic!("\n\npm-testbench: {msg}\n\n");
}

fn write(path: &Path, text: &str) {
    fs::write(path, text).unwrap_or_else(|e| fail(&format!("{}: {e}", path.display())));
}

fn run_text(cmd: &mut Command) -> String {
    let o = cmd
        .output()
        .unwrap_or_else(|e| fail(&format!("cannot run {cmd:?}: {e}")));
    if !o.status.success() {
        fail(&format!(
            "{cmd:?} failed:\n{}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// Every `.sv` file of `rtl/`: the packages first, then the modules, each group by name.
fn rtl_files(rtl: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = fs::read_dir(rtl)
        .unwrap_or_else(|e| fail(&format!("cannot read {}: {e}", rtl.display())))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "sv"))
        .collect();
    files.sort_by_key(|p| {
        let n = stem(p);
        (!n.ends_with("_pkg"), n)
    });
    files
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .to_string()
}

/// The tops: every `pm_*.sv` module without the opt-out marker. The file must declare the
/// module of its name (one module per file).
fn tops(files: &[PathBuf]) -> Vec<String> {
    let mut tops = Vec::new();
    for f in files {
        let name = stem(f);
        if !name.starts_with("pm_") || name.ends_with("_pkg") {
            continue;
        }
        let text = fs::read_to_string(f)
            .unwrap_or_else(|e| fail(&format!("cannot read {}: {e}", f.display())));
        if let Some(l) = text.lines().find(|l| l.trim_start().starts_with(NOT_A_TOP)) {
            if l.trim_start()[NOT_A_TOP.len()..].trim().is_empty() {
                fail(&format!(
                    "{}: `{NOT_A_TOP}` needs a reason after it",
                    f.display()
                ));
            }
            continue;
        }
        let declares = text.lines().any(|l| {
            l.trim_start()
                .strip_prefix("module ")
                .is_some_and(|r| r.trim_start().starts_with(&name) && !is_ident_char(r, &name))
        });
        if !declares {
            fail(&format!(
                "{} does not declare `module {name}` (one module per file, named as the file; \
                 or opt out with `{NOT_A_TOP} <reason>`)",
                f.display()
            ));
        }
        tops.push(name);
    }
    tops
}

/// Whether the module name in `rest` (after `module `) continues past `name`.
fn is_ident_char(rest: &str, name: &str) -> bool {
    rest.trim_start()[name.len()..]
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn mdir(out: &Path, top: &str) -> PathBuf {
    out.join(format!("obj_{top}"))
}

/// Verilate and compile every top through one generated makefile, so that make's jobserver
/// (cargo's, when the build script runs under cargo) spreads all frontends and C++ compiles
/// over the cores the build may use.
fn verilate(tops: &[String], files: &[PathBuf], rtl: &Path, out: &Path, frontend_only: bool) {
    // A shell word in a recipe, and a make prerequisite (which make does not unquote).
    let q = |s: &str| format!("'{}'", s.replace('$', "$$").replace('\'', r"'\''"));
    let p = |s: &str| s.replace('$', "$$").replace(' ', r"\ ");
    let mut flags: Vec<String> = VERILATOR_FLAGS.iter().map(|f| q(f)).collect();
    // `include "pm_assert.svh"` and the like, from rtl/.
    flags.push(q(&format!("-I{}", rtl.display())));
    // A change of the flags rebuilds every top: they are a dependency through this stamp.
    let stamp = out.join("pmsim_verilator_flags.stamp");
    write_if_changed(&stamp, &flags.join(" "));
    let headers: Vec<String> = fs::read_dir(rtl)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "svh"))
        .map(|f| p(&f.to_string_lossy()))
        .collect();
    let deps = module_deps(files);
    let mut mk =
        String::from("# Generated by pm-testbench's build.rs: one rule pair per RTL top.\n");
    let _ = writeln!(mk, ".PHONY: all");
    let goal = if frontend_only { ".mk" } else { "__ALL.a" };
    let libs: Vec<String> = tops.iter().map(|t| format!("obj_{t}/V{t}{goal}")).collect();
    let _ = writeln!(mk, "all: {}", libs.join(" "));
    for t in tops {
        // Only the files the top's hierarchy reads: a change elsewhere in rtl/ leaves this top
        // as it is (its object directory is kept between builds; make compares timestamps).
        let sources = closure(t, files, &deps);
        let prereqs: Vec<String> = sources.iter().map(|f| p(&f.to_string_lossy())).collect();
        let words: Vec<String> = sources.iter().map(|f| q(&f.to_string_lossy())).collect();
        let _ = writeln!(
            mk,
            "obj_{t}/V{t}.mk: {} {} {}\n\tverilator {} --top-module {t} --Mdir obj_{t} {}",
            prereqs.join(" "),
            headers.join(" "),
            p(&stamp.to_string_lossy()),
            flags.join(" "),
            words.join(" ")
        );
        let _ = writeln!(
            mk,
            "obj_{t}/V{t}__ALL.a: obj_{t}/V{t}.mk obj_{t}/{ICO_STAMP}\n\t+$(MAKE) -s -C obj_{t} -f V{t}.mk {MAKE_OPT}"
        );
    }
    let path = out.join("pmsim_verilate.mk");
    write(&path, &mk);
    let make = |goals: &[String]| {
        let mut cmd = Command::new("make");
        cmd.arg("-f").arg(&path).arg("-C").arg(out).args(goals);
        match env::var("CARGO_MAKEFLAGS") {
            // cargo's jobserver: make takes its job slots from the same pool as rustc.
            Ok(f) => {
                cmd.env("MAKEFLAGS", f);
            }
            Err(_) => {
                cmd.arg(format!(
                    "-j{}",
                    env::var("NUM_JOBS").unwrap_or_else(|_| "2".into())
                ));
            }
        }
        cmd.env_remove("MFLAGS");
        run_text(&mut cmd);
    };
    // The frontends first, then the generated C++ is patched (the edge evaluation without the
    // input region, see `skip_edge_ico`), then compiled.
    let fronts: Vec<String> = tops.iter().map(|t| format!("obj_{t}/V{t}.mk")).collect();
    make(&fronts);
    for t in tops {
        skip_edge_ico(&mdir(out, t), t);
    }
    if !frontend_only {
        make(&["all".to_string()]);
    }
}

/// Written by [`skip_edge_ico`] in each object directory (what it did); a patch renews it, so
/// that the patched source is compiled even when the frontend did not run again.
const ICO_STAMP: &str = "pmsim_ico.stamp";

/// The statement of Verilator 5.006's `_eval_triggers__ico` that triggers the input
/// combinational region ("ico") on the first pass of every `eval()`.
const ICO_TRIGGER: &str = "vlSelf->__VicoTriggered.at(0U) = (0U == vlSelf->__VicoIterCount);";

/// Let the shim skip the input combinational region in the evaluation of a clock edge.
///
/// Verilator 5.006 runs that region (the logic that reads top inputs, replicated there from the
/// clocked region) at the start of every `eval()`. The shim's cycle evaluates twice: inputs with
/// the clock low (the region is needed: the inputs changed), then the rising edge, where only
/// `clk_i` changed, so the region recomputes exactly what it computed a moment before; the
/// clocked region then recomputes whatever the edge changes. For the photon gatherer the region
/// is about 16 % of the Verilated model's time, so the edge's copy costs 8 %. The trigger is made
/// `... && !pmsim_skip_ico_<top>`, a thread-local flag the shim sets around the edge (and
/// not while a VCD is written, so traced runs evaluate as before).
///
/// Applied only where it is exact and recognised: the top has a clock, no function of the input
/// region reads `clk_i` (the clock must not be data there), and the trigger statement is found
/// once, as this version generates it. Otherwise the sources are left alone (a warning says so
/// when the pattern is missing, e.g. another Verilator version) and the flag has no effect.
fn skip_edge_ico(mdir: &Path, top: &str) {
    let mut sources: Vec<(PathBuf, String)> = Vec::new();
    for e in fs::read_dir(mdir).into_iter().flatten().flatten() {
        let path = e.path();
        let name = path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        if name.starts_with(&format!("V{top}___024root__DepSet_"))
            && name.ends_with(".cpp")
            && !name.ends_with("__Slow.cpp")
        {
            let text = fs::read_to_string(&path)
                .unwrap_or_else(|e| fail(&format!("{}: {e}", path.display())));
            sources.push((path, text));
        }
    }
    let stamp = mdir.join(ICO_STAMP);
    let keep = |why: &str| write_if_changed(&stamp, why);
    let flag = format!("pmsim_skip_ico_{top}");
    let patched = format!("{} && !{flag};", ICO_TRIGGER.trim_end_matches(';'));
    if sources.iter().any(|(_, t)| t.contains(&patched)) {
        return keep("patched"); // already (the frontend did not run again)
    }
    let has_clk = fs::read_to_string(mdir.join(format!("V{top}.h")))
        .is_ok_and(|h| h.contains("VL_IN8(&clk_i,"));
    let hits: Vec<usize> = (0..sources.len())
        .filter(|&i| sources[i].1.contains(ICO_TRIGGER))
        .collect();
    let clk_in_ico = sources
        .iter()
        .any(|(_, t)| ico_bodies(t).any(|b| b.contains("vlSelf->clk_i")));
    if !has_clk {
        return keep("not patched: no clock");
    }
    if !sources
        .iter()
        .any(|(_, t)| t.contains("___eval_triggers__ico("))
    {
        return keep("not patched: no input region");
    }
    if clk_in_ico {
        return keep("not patched: the input region reads clk_i");
    }
    let [i] = hits[..] else {
        println!(
            "cargo:warning={top}: the input-region trigger of Verilator 5.006 was not found once \
             ({} times); the clock edge evaluates it as well (slower, same results)",
            hits.len()
        );
        return keep("not patched: trigger not found once");
    };
    let (path, text) = &sources[i];
    if text.matches(ICO_TRIGGER).count() != 1 {
        return keep("not patched: trigger found twice in one file");
    }
    let text = format!(
        "// Patched by pm-testbench's build.rs (skip_edge_ico).\nextern thread_local bool \
         {flag};\n{}",
        text.replace(ICO_TRIGGER, &patched)
    );
    write(path, &text);
    write(&stamp, "patched");
}

/// The bodies of the generated functions of the input region (`..._ico...(`), from their
/// definition line to the closing brace in column 0.
fn ico_bodies(text: &str) -> impl Iterator<Item = &str> {
    let mut rest = text;
    std::iter::from_fn(move || loop {
        let start = rest.find("___ico_")?;
        let line_start = rest[..start].rfind('\n').map_or(0, |p| p + 1);
        let line_end = rest[start..].find('\n').map_or(rest.len(), |p| start + p);
        let is_def = rest[line_start..line_end].trim_end().ends_with('{')
            && !rest[line_start..].starts_with(' ');
        if !is_def {
            rest = &rest[line_end..];
            continue;
        }
        let end = rest[line_end..]
            .find("\n}")
            .map_or(rest.len(), |p| line_end + p + 2);
        let body = &rest[line_start..end];
        rest = &rest[end..];
        return Some(body);
    })
}

/// For each file of `rtl/`, the other files whose module or package it names (an
/// instantiation, an import or a `pkg::` reference; a name in a comment only adds a file
/// Verilator then ignores).
fn module_deps(files: &[PathBuf]) -> Vec<Vec<usize>> {
    let names: Vec<String> = files.iter().map(|f| stem(f)).collect();
    files
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let text = fs::read_to_string(f)
                .unwrap_or_else(|e| fail(&format!("cannot read {}: {e}", f.display())));
            let idents: std::collections::HashSet<&str> = text
                .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .collect();
            (0..files.len())
                .filter(|&j| j != i && idents.contains(names[j].as_str()))
                .collect()
        })
        .collect()
}

/// The files `top`'s hierarchy needs, in `files`' order (packages first).
fn closure(top: &str, files: &[PathBuf], deps: &[Vec<usize>]) -> Vec<PathBuf> {
    let start = files
        .iter()
        .position(|f| stem(f) == top)
        .unwrap_or_else(|| fail(&format!("no file for top {top}")));
    let mut seen = vec![false; files.len()];
    let mut stack = vec![start];
    while let Some(i) = stack.pop() {
        if !std::mem::replace(&mut seen[i], true) {
            stack.extend(&deps[i]);
        }
    }
    files
        .iter()
        .zip(&seen)
        .filter(|(_, &s)| s)
        .map(|(f, _)| f.clone())
        .collect()
}

/// Write `text` to `path` unless it already holds exactly that (keeps the timestamp, so make and
/// the shim compiles see no change).
fn write_if_changed(path: &Path, text: &str) {
    if fs::read_to_string(path).is_ok_and(|old| old == text) {
        return;
    }
    write(path, text);
}

/// Whether `target` exists and is newer than every one of `inputs`.
fn fresh(target: &Path, inputs: &[PathBuf]) -> bool {
    let mtime = |p: &Path| fs::metadata(p).and_then(|m| m.modified()).ok();
    let Some(t) = mtime(target) else {
        return false;
    };
    inputs.iter().all(|i| mtime(i).is_some_and(|m| m <= t))
}

/// The shim once per top and the Verilator runtime once, on `NUM_JOBS` threads.
fn compile_shims(tops: &[Top], manifest: &Path, out: &Path, include: &Path, runtime: &[String]) {
    let jobs: usize = env::var("NUM_JOBS")
        .ok()
        .and_then(|j| j.parse().ok())
        .unwrap_or(2)
        .max(1);
    let next = std::sync::atomic::AtomicUsize::new(0);
    // Job 0 is the runtime (the largest), then the shims.
    let n = tops.len() + 1;
    std::thread::scope(|s| {
        for _ in 0..jobs.min(n) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if i >= n {
                    break;
                }
                if i == 0 {
                    compile_runtime(include, runtime, out);
                } else {
                    compile_shim(&tops[i - 1], manifest, out, include);
                }
            });
        }
    });
}

fn compile_shim(top: &Top, manifest: &Path, out: &Path, include: &Path) {
    let t = &top.name;
    let a = format!("libpmsim_shim_{t}.a");
    let inputs = [
        manifest.join("csrc/shim.cpp"),
        mdir(out, t).join(format!("V{t}.h")),
        mdir(out, t).join("pmsim_ports.h"),
    ];
    if fresh(&out.join(&a), &inputs) {
        return;
    }
    let mut b = cc::Build::new();
    b.cpp(true)
        .file(manifest.join("csrc/shim.cpp"))
        .include(mdir(out, t))
        .include(include)
        .include(include.join("vltstd"))
        .define("PMSIM_TOP", format!("V{t}").as_str())
        .define("PMSIM_HEADER", format!("\"V{t}.h\"").as_str())
        .define("PMSIM_PREFIX", t.as_str())
        .define("PMSIM_HAS_CLK", if top.has_clk { "1" } else { "0" })
        .define("VM_TRACE", "1")
        .flag("-std=gnu++17")
        .flag("-faligned-new")
        .flag("-Wno-unused-parameter")
        .opt_level(2)
        .cargo_metadata(false)
        // Its own directory: cc names the object after the source, the same for every top.
        .out_dir(mdir(out, t).join("shim"));
    let lib = format!("pmsim_shim_{t}");
    b.try_compile(&lib)
        .unwrap_or_else(|e| fail(&format!("compiling the shim of {t}: {e}")));
    fs::copy(mdir(out, t).join("shim").join(&a), out.join(&a))
        .unwrap_or_else(|e| fail(&format!("{a}: {e}")));
}

fn compile_runtime(include: &Path, runtime: &[String], out: &Path) {
    // The runtime depends only on the list of its sources and Verilator's version.
    let stamp = out.join("pmsim_verilated_rt.stamp");
    let list = runtime.join(" ");
    if out.join("libpmsim_verilated_rt.a").exists()
        && fs::read_to_string(&stamp).is_ok_and(|s| s == list)
    {
        return;
    }
    let mut rt = cc::Build::new();
    rt.cpp(true)
        .include(include)
        .include(include.join("vltstd"))
        .define("VM_TRACE", "1")
        .define("VM_TRACE_VCD", "1")
        .flag("-std=gnu++17")
        .flag("-faligned-new")
        .flag("-w")
        .opt_level(2)
        .cargo_metadata(false);
    for g in runtime {
        rt.file(include.join(format!("{g}.cpp")));
    }
    rt.out_dir(out)
        .try_compile("pmsim_verilated_rt")
        .unwrap_or_else(|e| fail(&format!("compiling the Verilator runtime: {e}")));
    write(&stamp, &list);
}

/// Copy of `pm_model::sim::storage_class` (a build script cannot use the crate it builds for).
fn storage_class(width: usize) -> u8 {
    match width {
        0..=8 => 0,
        9..=16 => 1,
        17..=32 => 2,
        _ => 3,
    }
}

struct VPort {
    name: String,
    width: usize,
    input: bool,
}

/// Ports from lines such as `VL_INW(&a_i,127,0,4);` or `VL_OUT8(&ready_o,0,0);`.
fn parse_ports(header: &str) -> Vec<VPort> {
    let mut ports = Vec::new();
    for line in header.lines() {
        let l = line.trim();
        let Some(rest) = l.strip_prefix("VL_") else {
            continue;
        };
        let (input, rest) = if let Some(r) = rest.strip_prefix("INOUT") {
            (true, r)
        } else if let Some(r) = rest.strip_prefix("IN") {
            (true, r)
        } else if let Some(r) = rest.strip_prefix("OUT") {
            (false, r)
        } else {
            continue;
        };
        let Some(open) = rest.find("(&") else {
            continue;
        };
        let args: Vec<&str> = rest[open + 2..]
            .trim_end_matches(';')
            .trim_end_matches(')')
            .split(',')
            .collect();
        if args.len() < 3 {
            continue;
        }
        let (Ok(msb), Ok(lsb)) = (args[1].parse::<usize>(), args[2].parse::<usize>()) else {
            continue;
        };
        ports.push(VPort {
            name: args[0].to_string(),
            width: msb - lsb + 1,
            input,
        });
    }
    ports
}

/// C++ that copies the flat word buffers to and from the Verilated model's ports.
fn cpp_ports(ports: &[VPort]) -> String {
    let mut s = String::from("// Generated by build.rs from the Verilated header.\n");
    let mut body_in = String::new();
    let mut body_out = String::new();
    let (mut wi, mut wo) = (0usize, 0usize);
    for p in ports.iter().filter(|p| p.name != "clk_i") {
        let words = p.width.div_ceil(32);
        let (body, w) = if p.input {
            (&mut body_in, &mut wi)
        } else {
            (&mut body_out, &mut wo)
        };
        let n = &p.name;
        let top_mask = if p.width % 32 == 0 {
            "0xffffffffu".to_string()
        } else {
            format!("0x{:x}u", (1u64 << (p.width % 32)) - 1)
        };
        if p.input {
            if p.width <= 32 {
                let _ = writeln!(body, "  m->{n} = in[{w}] & {top_mask};");
            } else if p.width <= 64 {
                let _ = writeln!(
                    body,
                    "  m->{n} = (uint64_t)in[{w}] | ((uint64_t)(in[{}] & {top_mask}) << 32);",
                    *w + 1
                );
            } else {
                for i in 0..words {
                    let mask = if i + 1 == words {
                        top_mask.as_str()
                    } else {
                        "0xffffffffu"
                    };
                    let _ = writeln!(body, "  m->{n}[{i}] = in[{}] & {mask};", *w + i);
                }
            }
        } else if p.width <= 32 {
            let _ = writeln!(body, "  out[{w}] = (uint32_t)m->{n};");
        } else if p.width <= 64 {
            let _ = writeln!(body, "  out[{w}] = (uint32_t)m->{n};");
            let _ = writeln!(body, "  out[{}] = (uint32_t)(m->{n} >> 32);", *w + 1);
        } else {
            for i in 0..words {
                let _ = writeln!(body, "  out[{}] = m->{n}[{i}];", *w + i);
            }
        }
        *w += words;
    }
    let _ = writeln!(
        s,
        "#define PMSIM_IN_WORDS {wi}\n#define PMSIM_OUT_WORDS {wo}"
    );
    let _ = writeln!(
        s,
        "static inline void pmsim_set_inputs(PMSIM_TOP* m, const uint32_t* in) {{\n{body_in}  (void)m; (void)in;\n}}"
    );
    let _ = writeln!(
        s,
        "static inline void pmsim_get_outputs(PMSIM_TOP* m, uint32_t* out) {{\n{body_out}  (void)m; (void)out;\n}}"
    );
    s
}

/// `verilated_tops.rs`: the shim's entry points of every top, a `TopFns` per top and `TOPS`.
fn rust_bindings(tops: &[Top]) -> String {
    let mut s = String::from(
        "// Generated by pm-testbench's build.rs from rtl/ and the Verilated headers.\n\n",
    );
    s.push_str("extern \"C\" {\n");
    for t in tops {
        let n = &t.name;
        let _ = writeln!(s, "    fn {n}_new(traceable: c_int) -> *mut c_void;");
        let _ = writeln!(s, "    fn {n}_free(p: *mut c_void);");
        let _ = writeln!(
            s,
            "    fn {n}_eval(p: *mut c_void, inp: *const u32, out: *mut u32);"
        );
        if t.has_clk {
            let _ = writeln!(
                s,
                "    fn {n}_cycle(p: *mut c_void, inp: *const u32, out: *mut u32);"
            );
        }
        let _ = writeln!(
            s,
            "    fn {n}_vcd_open(p: *mut c_void, path: *const c_char, period_ps: u64) -> c_int;"
        );
        let _ = writeln!(s, "    fn {n}_vcd_close(p: *mut c_void);");
        let _ = writeln!(s, "    fn {n}_got_error(p: *mut c_void) -> c_int;");
    }
    s.push_str("}\n");
    for t in tops {
        let n = &t.name;
        let _ = writeln!(
            s,
            "\n/// The Verilated `{n}` (`rtl/{n}.sv`){}.",
            if t.has_clk {
                ""
            } else {
                ", combinational (no `clk_i`)"
            }
        );
        let _ = writeln!(
            s,
            "pub static {}: TopFns = TopFns {{",
            n.to_ascii_uppercase()
        );
        let _ = writeln!(s, "    name: {n:?},\n    ports: &[");
        for p in &t.ports {
            let _ = writeln!(
                s,
                "        RtlPort {{ name: {:?}, width: {}, input: {} }},",
                p.name, p.width, p.input
            );
        }
        let _ = writeln!(s, "    ],");
        let _ = writeln!(
            s,
            "    new: {n}_new,\n    free: {n}_free,\n    eval: {n}_eval,"
        );
        if t.has_clk {
            let _ = writeln!(s, "    cycle: Some({n}_cycle),");
        } else {
            let _ = writeln!(s, "    cycle: None,");
        }
        let _ = writeln!(
            s,
            "    vcd_open: {n}_vcd_open,\n    vcd_close: {n}_vcd_close,\n    got_error: {n}_got_error,\n}};"
        );
    }
    let _ = writeln!(
        s,
        "\n/// Every Verilated top, in the order of their file names.\npub static TOPS: &[&TopFns] = &["
    );
    for t in tops {
        let _ = writeln!(s, "    &{},", t.name.to_ascii_uppercase());
    }
    s.push_str("];\n");
    s
}

/// Runtime sources named by `VM_GLOBAL_FAST` / `VM_GLOBAL_SLOW` in `V<top>_classes.mk`.
fn globals(classes: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_global = false;
    for line in classes.lines() {
        let l = line.trim();
        if l.starts_with("VM_GLOBAL_FAST") || l.starts_with("VM_GLOBAL_SLOW") {
            in_global = true;
            continue;
        }
        if in_global {
            if l.is_empty() || l.contains("+=") {
                in_global = false;
                continue;
            }
            let name = l.trim_end_matches('\\').trim();
            if !name.is_empty() {
                out.push(name.to_string());
            }
        }
    }
    // The threads runtime is needed even when not listed (see the notes).
    if !out.iter().any(|n| n == "verilated_threads") {
        out.push("verilated_threads".to_string());
    }
    out
}
