//! Builds the RTL tops with Verilator (`--cc --build`), generates a port table for each from
//! the Verilated header, and compiles the `extern "C"` shim and the Verilator runtime with `cc`.
//! See ../shared/notes/verilator-debian-5.006.md for why no Verilator crate is used.

use std::env;
use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;
use std::process::Command;

/// The Verilated tops (each is a module of the same name in rtl/).
const TOPS: &[&str] = &[
    "pm_selftest_top",
    "pm_fp16_lanes",
    "pm_pg_queues",
    "pm_pg_cache",
    "pm_photon_gatherer",
    "pm_photon_gatherer_double",
    "pm_pg_processor",
    "pm_fp16_pow2",
    "pm_fifo",
    "pm_rr_arbiter",
    "pm_fp16_add",
    "pm_fp16_mul",
    "pm_packet_loopback",
    "pm_sram_1r1w",
    "pm_sram_1rw",
    "pm_ctrl_fg_dir",
    "pm_ctrl_is_table",
    "pm_ctrl_irr_cache",
];

fn main() {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let rtl = manifest.join("../rtl");
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());

    let version = match Command::new("verilator").arg("--version").output() {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).trim().to_string(),
        _ => fail(
            "Verilator was not found on PATH. The testbench builds the RTL with it: install \
             Debian's package with `sudo apt-get install -y verilator` (5.006 is supported), \
             or build only the golden model with `cargo build -p pm-model`.",
        ),
    };
    println!("cargo:rustc-env=PMSIM_VERILATOR_VERSION={version}");
    let root = run_text(Command::new("verilator").args(["--getenv", "VERILATOR_ROOT"]));
    let include = PathBuf::from(root.trim()).join("include");

    // The package first, then every other module (one per file).
    let mut files: Vec<PathBuf> = fs::read_dir(&rtl)
        .unwrap_or_else(|e| fail(&format!("cannot read {}: {e}", rtl.display())))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "sv"))
        .collect();
    files.sort_by_key(|p| {
        let n = p.file_name().unwrap().to_string_lossy().to_string();
        (!n.ends_with("_pkg.sv"), n)
    });
    println!("cargo:rerun-if-changed={}", rtl.display());
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    // Included headers (the assertion macros).
    for e in fs::read_dir(&rtl).into_iter().flatten().flatten() {
        if e.path().extension().is_some_and(|x| x == "svh") {
            println!("cargo:rerun-if-changed={}", e.path().display());
        }
    }
    println!("cargo:rerun-if-changed=csrc/shim.cpp");
    println!("cargo:rerun-if-changed=build.rs");

    let jobs = env::var("NUM_JOBS").unwrap_or_else(|_| "2".into());
    let mut runtime: Vec<String> = Vec::new();
    let mut rust_ports = String::new();
    for top in TOPS {
        let mdir = out.join(format!("obj_{top}"));
        let _ = fs::remove_dir_all(&mdir);
        let mut cmd = Command::new("verilator");
        cmd.args(["--cc", "--build", "-j", &jobs, "--trace", "--assert", "-O3"])
            .args(["--x-assign", "0", "--x-initial", "0"])
            .args(["-MAKEFLAGS", "OPT_FAST=-O2 OPT_SLOW=-O1 OPT_GLOBAL=-O2"])
            .args(["-CFLAGS", "-fPIC"])
            .arg(format!("-I{}", rtl.display()))
            .arg("--top-module")
            .arg(top)
            .arg("--Mdir")
            .arg(&mdir)
            .args(&files);
        run_text(&mut cmd);

        let header = fs::read_to_string(mdir.join(format!("V{top}.h")))
            .unwrap_or_else(|e| fail(&format!("Verilator wrote no header for {top}: {e}")));
        let mut ports = parse_ports(&header);
        // The buffer layout rule shared with pm_model::sim::PortMap (storage class, then
        // declaration order); a stable sort keeps the header's order within a class.
        ports.sort_by_key(|p| storage_class(p.width));
        if ports.is_empty() {
            fail(&format!("no ports found in the Verilated header of {top}"));
        }
        fs::write(mdir.join("pmsim_ports.h"), cpp_ports(&ports))
            .unwrap_or_else(|e| fail(&format!("{e}")));
        rust_ports.push_str(&rust_port_table(top, &ports));

        let classes = fs::read_to_string(mdir.join(format!("V{top}_classes.mk")))
            .unwrap_or_else(|e| fail(&format!("{e}")));
        for g in globals(&classes) {
            if !runtime.contains(&g) {
                runtime.push(g);
            }
        }

        let has_clk = ports.iter().any(|p| p.name == "clk_i");
        let mut b = cc::Build::new();
        b.cpp(true)
            .file(manifest.join("csrc/shim.cpp"))
            .include(&mdir)
            .include(&include)
            .include(include.join("vltstd"))
            .define("PMSIM_TOP", format!("V{top}").as_str())
            .define("PMSIM_HEADER", format!("\"V{top}.h\"").as_str())
            .define("PMSIM_PREFIX", *top)
            .define("PMSIM_HAS_CLK", if has_clk { "1" } else { "0" })
            .define("VM_TRACE", "1")
            .flag("-std=gnu++17")
            .flag("-faligned-new")
            .flag("-Wno-unused-parameter")
            .opt_level(2)
            .compile(&format!("pmsim_shim_{top}"));

        // Verilator names the archive V<top>__ALL.a; the linker wants lib<name>.a.
        let lib = out.join(format!("libV{top}.a"));
        fs::copy(mdir.join(format!("V{top}__ALL.a")), &lib)
            .unwrap_or_else(|e| fail(&format!("{e}")));
        println!("cargo:rustc-link-search=native={}", out.display());
        println!("cargo:rustc-link-lib=static=V{top}");
    }

    let mut rt = cc::Build::new();
    rt.cpp(true)
        .include(&include)
        .include(include.join("vltstd"))
        .define("VM_TRACE", "1")
        .define("VM_TRACE_VCD", "1")
        .flag("-std=gnu++17")
        .flag("-faligned-new")
        .flag("-w")
        .opt_level(2);
    for g in &runtime {
        rt.file(include.join(format!("{g}.cpp")));
    }
    rt.compile("pmsim_verilated_rt");
    println!("cargo:rustc-link-lib=pthread");

    fs::write(out.join("rtl_ports.rs"), rust_ports).unwrap_or_else(|e| fail(&format!("{e}")));
}

fn fail(msg: &str) -> ! {
    // A build-script panic shows its message; keep it the only line that matters.
    panic!("\n\npm-testbench: {msg}\n\n");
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

fn rust_port_table(top: &str, ports: &[VPort]) -> String {
    let mut s = format!(
        "/// Ports of the Verilated `{top}` (from its header), clock included.\npub const {}: &[RtlPort] = &[\n",
        top.to_ascii_uppercase()
    );
    for p in ports {
        let _ = writeln!(
            s,
            "    RtlPort {{ name: {:?}, width: {}, input: {} }},",
            p.name, p.width, p.input
        );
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
