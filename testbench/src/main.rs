//! `pmsim`: the one command-line tool of the photon-mapping accelerator model.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use pm_model::catalog;
use pm_model::hw::selftest_top::SelftestTop;
use pm_model::params::Params;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{self, Injection, Options, Stimulus, VcdMode};
use pm_testbench::stim::fp16_lanes::{self, Op};
use pm_testbench::stim::selftest_top::SelftestStim;
use pm_testbench::verilated::{PM_SELFTEST_TOP, VERILATOR_VERSION};
use std::path::PathBuf;
use std::process::ExitCode;

mod cli;
use cli::render;

/// What `pmsim bench` measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum BenchKind {
    Lockstep,
    Knn,
    Gatherer,
}

/// What `pmsim cosim` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum CosimUnit {
    Gatherer,
}

/// `--numerics`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum NumericsArg {
    Packet,
    F64,
}

impl From<NumericsArg> for pm_model::render::Numerics {
    fn from(n: NumericsArg) -> Self {
        match n {
            NumericsArg::Packet => pm_model::render::Numerics::Packet,
            NumericsArg::F64 => pm_model::render::Numerics::F64,
        }
    }
}

#[derive(Parser)]
#[command(
    name = "pmsim",
    version,
    about = "Bit- and cycle-accurate model of the photon-mapping accelerator, co-simulated with its RTL"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Print every packet's fields with bit offsets and widths (Tables 7.2-7.6).
    Packets {
        /// Print JSON: a list of packets with name, bits, bytes and fields (name, offset, width).
        #[arg(long)]
        json: bool,
    },
    /// Run the FIFO, fp16 units and packet loopback RTL in lockstep with their models.
    Selftest {
        /// Cycles to run.
        #[arg(long, default_value_t = 200_000)]
        cycles: u64,
        /// Seed of the random traffic.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Write DIR/rtl.vcd and DIR/model.vcd.
        #[arg(long, value_name = "DIR")]
        vcd: Option<PathBuf>,
        /// With --vcd: record only the last N cycles before a mismatch (nothing if none).
        #[arg(long, value_name = "N", requires = "vcd")]
        vcd_window: Option<u64>,
        /// Flip one bit of a model output to prove the checker: CYCLE:PORT:BIT.
        #[arg(long, value_name = "CYCLE:PORT:BIT")]
        inject_flip: Option<String>,
        /// Transactions listed in a mismatch report.
        #[arg(long, default_value_t = 16)]
        history: usize,
    },
    /// Run fp16 vectors through the RTL unit and the model.
    Fp16 {
        /// The unit: add or mul.
        #[arg(value_enum)]
        op: Op,
        /// A file in Berkeley TestFloat's testfloat_gen format (`a b result flags`, hex).
        file: Option<PathBuf>,
        /// Check all 2^32 operand pairs against SoftFloat instead of a file.
        #[arg(long, conflicts_with = "file")]
        exhaustive: bool,
        /// Threads for --exhaustive.
        #[arg(long, default_value_t = 2)]
        threads: u32,
        /// Print N vectors in testfloat_gen's format (SoftFloat as oracle) instead of checking.
        #[arg(long, value_name = "N", conflicts_with_all = ["file", "exhaustive"])]
        generate: Option<u64>,
        /// Seed for --generate.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Co-simulate a unit's RTL and model in lockstep on a render's recorded packet streams.
    /// `gatherer`: the photon gatherer top on `rc_to_pg` and `ctrl_to_pg`, a tile end after each
    /// tile; prints per-tile cycles, hit rate, bytes per gather, queue occupancy, a summary,
    /// and the reordering-vs-one-FIFO figures.
    Cosim {
        #[arg(value_enum)]
        unit: CosimUnit,
        /// The scene to render (with --record) for its streams.
        scene: PathBuf,
        /// Use an existing recording instead of rendering.
        #[arg(long, value_name = "DIR")]
        streams: Option<PathBuf>,
        /// Image size of the render (16x16 is one tile: a few minutes per queue configuration
        /// with the scene's N_FG, about 1 minute with `--set final_gather_rays=16`).
        #[arg(long, default_value = "16x16")]
        size: String,
        /// Override a [run] key of the render that records the streams (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Only the first N tiles.
        #[arg(long)]
        tiles: Option<usize>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Waveforms of the last 2000 cycles before a mismatch in DIR.
        #[arg(long, value_name = "DIR")]
        vcd: Option<PathBuf>,
        /// Cycles without progress before the watchdog stops the run.
        #[arg(long, default_value_t = 50_000)]
        watchdog: u64,
        /// Skip the second run with one FIFO instead of the hashed queues.
        #[arg(long)]
        no_fifo_compare: bool,
        /// Use the processor test double (pm_pg_proc_double) instead of pm_pg_processor.
        #[arg(long)]
        double: bool,
        /// At most N final gathers and N controller requests per tile.
        #[arg(long, value_name = "N")]
        max_requests: Option<usize>,
    },
    /// Benchmarks. `lockstep`: cycles/s of RTL alone, model alone and lockstep on the
    /// selftest; `knn`: kNN gathers/s of the photon-map image search against kiddo.
    Bench {
        #[arg(value_enum, default_value_t = BenchKind::Lockstep)]
        kind: BenchKind,
        #[arg(long, default_value_t = 2_000_000)]
        cycles: u64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Scene for `knn`.
        #[arg(long, default_value = "scenes/cornell_box.toml")]
        scene: PathBuf,
        /// Queries for `knn`.
        #[arg(long, default_value_t = 50_000)]
        queries: usize,
    },
    /// Render a scene with photon mapping: photon tracing, eye rays, direct light, caustics
    /// from the caustic map, final gathering into the indirect map. Writes DIR/image.exr
    /// (linear), DIR/image.png (sRGB) and DIR/stats.json.
    Render {
        /// Scene file (TOML, see docs/scenes.md).
        scene: PathBuf,
        /// Output directory.
        #[arg(long, default_value = "out/render")]
        out: PathBuf,
        /// packet: every unit boundary through its 16-bit packet fields and the hardware kNN;
        /// f64: no quantisation.
        #[arg(long, value_enum, default_value_t = NumericsArg::Packet)]
        numerics: NumericsArg,
        /// Override the image size: WIDTHxHEIGHT.
        #[arg(long, value_name = "WxH")]
        size: Option<String>,
        /// Compare with a reference image (EXR) and report RMSE, relative RMSE and PSNR.
        #[arg(long, value_name = "EXR")]
        compare: Option<PathBuf>,
        /// Record every unit's packet streams per tile, and the photon-map images, into DIR
        /// (docs/streams.md; needs --numerics packet).
        #[arg(long, value_name = "DIR")]
        record: Option<PathBuf>,
        /// Override a [run] key of the scene, e.g. `--set irradiance_cache=false --set k=20`
        /// (repeatable; values are TOML; docs/scenes.md lists the keys).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Also measure the photon-map traffic of the frame's final gathers in every request
        /// order through the cache model (docs/bandwidth.md) into stats.json. It re-runs the
        /// frame's gathers once per order: about 15 times the render's time on the Cornell box.
        #[arg(long)]
        bandwidth: bool,
    },
    /// Render a converged reference with an unbiased path tracer (f64, Russian roulette).
    /// Writes DIR/image.exr and DIR/image.png.
    Reference {
        scene: PathBuf,
        /// Samples per pixel.
        #[arg(long, default_value_t = 256)]
        spp: u32,
        #[arg(long, default_value = "out/reference")]
        out: PathBuf,
        /// Override the image size: WIDTHxHEIGHT.
        #[arg(long, value_name = "WxH")]
        size: Option<String>,
        /// Seed (default: the scene's render_seed).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Error against cost over a grid of [run] parameters and numeric modes: one render per
    /// point against a converged reference. Writes DIR/sweep.csv and DIR/sweep.png
    /// (docs/sweep.md).
    Sweep {
        /// Scene file (TOML, see docs/scenes.md).
        scene: PathBuf,
        /// key=v1,v2;key=v3,... over [run] keys and `numerics` (packet, f64); the cartesian
        /// product is rendered. Default: pm_testbench::study::sweep::DEFAULT_GRID.
        #[arg(long, value_name = "SPEC")]
        grid: Option<String>,
        /// Output directory (also caches the reference as DIR/reference.exr).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Image size of every point and the reference: WIDTHxHEIGHT.
        #[arg(long, value_name = "WxH", default_value = "64x64")]
        size: String,
        /// Use this reference EXR instead of rendering one.
        #[arg(long, value_name = "FILE.exr")]
        reference: Option<PathBuf>,
        /// Samples per pixel of the rendered reference.
        #[arg(long, value_name = "N", default_value_t = pm_testbench::study::sweep::DEFAULT_REF_SPP, conflicts_with = "reference")]
        ref_spp: u32,
    },
    /// Regenerate the SystemVerilog generated from the Rust definitions (rtl/pm_pkg.sv,
    /// rtl/pm_packet_loopback.sv).
    GenRtl {
        /// Repository root (default: the one this binary was built from).
        #[arg(long)]
        root: Option<PathBuf>,
        /// Only check that the committed files are fresh.
        #[arg(long)]
        check: bool,
    },
}

fn main() -> ExitCode {
    // Behave like a Unix filter when piped into `head`: die quietly on a closed pipe.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("pmsim: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.cmd {
        Cmd::Packets { json } => packets(json),
        Cmd::Selftest {
            cycles,
            seed,
            vcd,
            vcd_window,
            inject_flip,
            history,
        } => selftest(cycles, seed, vcd, vcd_window, inject_flip, history),
        Cmd::Fp16 {
            op,
            file,
            exhaustive,
            threads,
            generate,
            seed,
        } => fp16(op, file, exhaustive, threads, generate, seed),
        Cmd::Bench {
            kind: BenchKind::Lockstep,
            cycles,
            seed,
            ..
        } => bench(cycles, seed),
        Cmd::Bench {
            kind: BenchKind::Gatherer,
            cycles,
            seed,
            ..
        } => pm_testbench::cosim::gatherer::bench_gatherer(cycles, seed).map(|_| ExitCode::SUCCESS),
        Cmd::Cosim {
            unit: CosimUnit::Gatherer,
            scene,
            streams,
            size,
            tiles,
            seed,
            vcd,
            watchdog,
            no_fifo_compare,
            double,
            max_requests,
            set,
        } => pm_testbench::cosim::gatherer::cosim_gatherer(
            &pm_testbench::cosim::gatherer::CosimArgs {
                set,
                double,
                max_requests,
                scene,
                streams,
                size,
                tiles,
                seed,
                vcd,
                watchdog,
                compare_fifo: !no_fifo_compare,
            },
        ),
        Cmd::Bench {
            kind: BenchKind::Knn,
            scene,
            queries,
            ..
        } => {
            let b = pm_testbench::study::knn_bench::run(&scene, queries)?;
            println!(
                "bench knn: {} ({} photons, k = {}, {} queries, single thread)",
                scene.display(),
                b.photons,
                b.k,
                b.queries
            );
            println!(
                "  image search (16-bit integer, hardware order): {:>10.0} gathers/s, {:.0} photons examined each",
                b.ours_per_s, b.examined_per_gather
            );
            println!(
                "  kiddo ImmutableKdTree (f64):                  {:>10.0} gathers/s",
                b.kiddo_per_s
            );
            println!(
                "  ratio image/kiddo {:.2}; same photon count in {} of {} queries",
                b.ours_per_s / b.kiddo_per_s,
                b.same_count,
                b.queries
            );
            Ok(ExitCode::SUCCESS)
        }
        Cmd::GenRtl { root, check } => gen_rtl(root, check),
        Cmd::Render {
            scene,
            out,
            numerics,
            size,
            compare,
            record,
            set,
            bandwidth,
        } => render::render(
            &scene,
            &out,
            numerics.into(),
            size.as_deref(),
            compare.as_deref(),
            record.as_deref(),
            &set,
            bandwidth,
        ),
        Cmd::Reference {
            scene,
            spp,
            out,
            size,
            seed,
        } => render::reference(&scene, spp, &out, size.as_deref(), seed),
        Cmd::Sweep {
            scene,
            grid,
            out,
            size,
            reference,
            ref_spp,
        } => sweep(
            &scene,
            grid.as_deref(),
            &out,
            &size,
            reference.as_deref(),
            ref_spp,
        ),
    }
}

fn sweep(
    scene: &std::path::Path,
    grid: Option<&str>,
    out: &std::path::Path,
    size: &str,
    reference: Option<&std::path::Path>,
    ref_spp: u32,
) -> Result<ExitCode> {
    use pm_testbench::study::sweep;
    let spec = grid.unwrap_or(sweep::DEFAULT_GRID);
    let grid = sweep::Grid::parse(spec)?;
    let t = std::time::Instant::now();
    let o = sweep::run(&sweep::SweepOptions {
        scene,
        grid: &grid,
        out,
        size: Some(sweep::parse_size(size)?),
        reference,
        ref_spp,
        progress: true,
    })?;
    println!(
        "sweep {}: {} points of `{spec}` at {size} against {} in {:.1} s",
        scene.display(),
        o.rows.len(),
        o.reference.display(),
        t.elapsed().as_secs_f64()
    );
    for r in &o.rows {
        println!(
            "  {:>3} {:<48} {:<18} rel. RMSE {:.4} (clamped {:.4})  PSNR {:6.2} dB  {:>12} photons examined  {:>7.2} s{}",
            r.index,
            r.label,
            r.method,
            r.relative_rmse,
            r.relative_rmse_clamped,
            r.psnr_db,
            r.photons_examined,
            r.time_s,
            if r.pareto { "  pareto" } else { "" }
        );
    }
    println!("wrote {}, {}", o.csv.display(), o.png.display());
    Ok(ExitCode::SUCCESS)
}

fn packets(json: bool) -> Result<ExitCode> {
    let p = Params::HARDWARE;
    let all = catalog::packets(&p);
    if json {
        println!("{}", serde_json::to_string_pretty(&all)?);
        return Ok(ExitCode::SUCCESS);
    }
    for l in &all {
        let stated = l
            .stated_bytes
            .map(|b| format!(", chapter states {b} bytes"))
            .unwrap_or_default();
        println!(
            "{} (Table {}): {} bits, {} bytes{stated}\n  {}",
            l.name, l.table, l.bits, l.bytes, l.title
        );
        println!("  {:<20} {:>6} {:>6}", "field", "offset", "width");
        fn show(f: &pm_model::packet::FieldLayout, depth: usize) {
            let name = format!("{}{}", "  ".repeat(depth), f.name);
            let value = f.value.map(|v| format!("  = {v}")).unwrap_or_default();
            println!("  {name:<20} {:>6} {:>6}{value}", f.offset, f.width);
            for c in &f.fields {
                if !c.name.starts_with('[') || c.offset == f.offset {
                    show(c, depth + 1);
                }
            }
        }
        for f in &l.fields {
            show(f, 0);
        }
        println!();
    }
    for b in catalog::buses(&p) {
        let v: Vec<String> = b
            .variants
            .iter()
            .map(|(c, _, n)| format!("{c} = {n}"))
            .collect();
        println!(
            "bus {}: {} bits, type at [{}:{}]: {}",
            b.name,
            b.bits,
            b.type_offset + b.type_width as usize - 1,
            b.type_offset,
            v.join(", ")
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn parse_injection(s: &str) -> Result<Injection> {
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() != 3 {
        bail!("--inject-flip takes CYCLE:PORT:BIT, got `{s}`");
    }
    Ok(Injection {
        cycle: parts[0].parse().context("--inject-flip: CYCLE")?,
        port: parts[1].to_string(),
        bit: parts[2].parse().context("--inject-flip: BIT")?,
    })
}

fn selftest(
    cycles: u64,
    seed: u64,
    vcd: Option<PathBuf>,
    vcd_window: Option<u64>,
    inject_flip: Option<String>,
    history: usize,
) -> Result<ExitCode> {
    let params = Params::HARDWARE;
    let mut model = SelftestTop::new(&params);
    let inject = inject_flip.as_deref().map(parse_injection).transpose()?;
    if let Some(i) = &inject {
        let Some(idx) = model.ports().index(&i.port) else {
            bail!("--inject-flip: pm_selftest_top has no port `{}`", i.port);
        };
        let w = model.ports().ports()[idx].width;
        if i.bit >= w {
            bail!(
                "--inject-flip: port {} has {w} bits, bit {} does not exist",
                i.port,
                i.bit
            );
        }
    }
    let vcd_mode = match (vcd, vcd_window) {
        (None, _) => VcdMode::Off,
        (Some(d), None) => VcdMode::Full(d),
        (Some(d), Some(n)) => VcdMode::Window(d, n.max(1)),
    };
    let mut repro = format!("pmsim selftest --cycles {cycles} --seed {seed}");
    if let Some(s) = &inject_flip {
        repro.push_str(&format!(" --inject-flip {s}"));
    }
    let ports = model.ports().clone();
    let make = move || Box::new(SelftestStim::new(&ports, &params, seed)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles,
        history,
        vcd: vcd_mode,
        inject,
        repro: repro.clone(),
    };
    println!(
        "selftest: pm_selftest_top (FIFO {} slots -> fp16 add/mul, loopback of {} packets), {cycles} cycles, seed {seed}, {VERILATOR_VERSION}",
        pm_model::params::QUEUE_SLOTS,
        catalog::packets(&params).len()
    );
    let t = std::time::Instant::now();
    let o = lockstep::run(&mut model, &PM_SELFTEST_TOP, &make, &opts)?;
    let secs = t.elapsed().as_secs_f64();
    for f in &o.files {
        println!("wrote {}", f.display());
    }
    for (port, n) in &o.transactions {
        println!("  {port}: {n} transactions");
    }
    match &o.mismatch {
        None => {
            println!(
                "selftest passed: {} cycles in lockstep, 0 mismatches ({:.2} M cycles/s)",
                o.cycles,
                o.cycles as f64 / secs / 1e6
            );
            Ok(ExitCode::SUCCESS)
        }
        Some(m) => {
            println!("{m}");
            println!(
                "selftest FAILED at cycle {} (1 mismatch; the run stops at the first)",
                m.cycle
            );
            if matches!(opts.vcd, VcdMode::Off) {
                println!("  waveforms: {repro} --vcd out/selftest-vcd --vcd-window 200");
            }
            Ok(ExitCode::from(1))
        }
    }
}

fn fp16(
    op: Op,
    file: Option<PathBuf>,
    exhaustive: bool,
    threads: u32,
    generate: Option<u64>,
    seed: u64,
) -> Result<ExitCode> {
    if let Some(n) = generate {
        print!("{}", fp16_lanes::generate(op, n, seed));
        return Ok(ExitCode::SUCCESS);
    }
    let tally = if exhaustive {
        eprintln!(
            "fp16 {op:?}: all 2^32 operand pairs on {threads} threads (RTL, model, SoftFloat)..."
        );
        fp16_lanes::exhaustive(op, threads)
    } else {
        let Some(f) = file else {
            bail!("give a vector FILE (testfloat_gen format), --exhaustive or --generate N");
        };
        fp16_lanes::check_file(op, &f)?
    };
    for f in &tally.failures {
        let line = if f.line > 0 {
            format!("line {}: ", f.line)
        } else {
            String::new()
        };
        let show = |x: u16| pm_model::num::Fp16::from_bits(x).describe();
        println!(
            "{line}{} {op:?} {}: expected {}, RTL {}, model {}",
            show(f.a),
            show(f.b),
            show(f.expected),
            show(f.rtl),
            show(f.model)
        );
    }
    println!("{} passed, {} failed", tally.passed, tally.failed);
    println!("(any NaN matches any NaN, but the units' NaN must be 0x7e00; exception flags are not checked: the units have no flag outputs)");
    Ok(if tally.failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn bench(cycles: u64, seed: u64) -> Result<ExitCode> {
    let params = Params::HARDWARE;
    let ports = SelftestTop::new(&params).ports().clone();
    let make_stim = move || Box::new(SelftestStim::new(&ports, &params, seed)) as Box<dyn Stimulus>;
    let make_model = move || Box::new(SelftestTop::new(&params)) as Box<dyn CycleModel>;
    println!("bench: pm_selftest_top, {cycles} cycles per configuration, seed {seed}");
    let s = lockstep::measure(&make_model, &PM_SELFTEST_TOP, &make_stim, cycles)?;
    println!(
        "  RTL alone (Verilated, one FFI call per cycle): {:>8.2} M cycles/s",
        s.rtl / 1e6
    );
    println!(
        "  model alone:                                  {:>8.2} M cycles/s",
        s.model / 1e6
    );
    println!(
        "  lockstep (RTL + model + compare):             {:>8.2} M cycles/s",
        s.lockstep / 1e6
    );
    println!(
        "  ratios: lockstep/RTL {:.2}, model/RTL {:.2}",
        s.lockstep / s.rtl,
        s.model / s.rtl
    );
    Ok(ExitCode::SUCCESS)
}

fn gen_rtl(root: Option<PathBuf>, check: bool) -> Result<ExitCode> {
    let root = root.unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".."));
    let states = pm_model::svgen::write_generated(&root, &Params::HARDWARE, check)
        .map_err(|e| anyhow::anyhow!("generating SystemVerilog: {e}"))?;
    let mut stale = 0;
    for (rel, state) in states {
        println!("{rel}: {state:?}");
        stale += (state == pm_model::svgen::FileState::Stale) as usize;
    }
    Ok(if stale == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
