//! `pmsim cosim gatherer` and `pmsim bench gatherer`: the photon gatherer top
//! (`pm_photon_gatherer`, seed section 7.3.4) in lockstep with its cycle model on the recorded
//! per-tile request streams of a render (docs/streams.md: `rc_to_pg` and `ctrl_to_pg` are the
//! inputs, a tile-end marker after each tile), with the scoreboard, per-tile figures, the
//! watchdog, and the reordering-against-one-FIFO figures. The memory behind the cache is the
//! `Dram` model (default latency and bandwidth, docs/gatherer.md "Memory").
//!
//! By default the top runs the photon processors (`pm_pg_processor`, results checked against
//! the functional gatherer); `--double` runs its TEST DOUBLE (`pm_pg_proc_double`: a few records
//! per request at addresses derived from the request's position cell, served from a synthetic
//! image), and every figure printed says which.

use crate::cosim::recorded::Recorded;
use crate::error::Error;
use crate::harness::lockstep::{self, Options, Stimulus, VcdMode};
use crate::harness::repro::CommandLine;
use crate::stim::common::ReadyPattern;
use crate::stim::photon_gatherer::{
    double_oracle, job_word, real_setup, synthetic_image, GathererCfg, GathererStim, Image, Oracle,
    RealSetup, Scoreboard, Tile,
};
use crate::verilated::{TopFns, PM_PHOTON_GATHERER, PM_PHOTON_GATHERER_DOUBLE};
use anyhow::{bail, Context, Result};
use pm_model::hw::pg_processor::{PgProcessor, ProcessorPorts};
use pm_model::hw::pg_queues::JobKind;
use pm_model::hw::photon_gatherer::PhotonGatherer;
use pm_model::hw::photon_gatherer_double::photon_gatherer_double;
use pm_model::packet::PacketBits;
use pm_model::params::Params;
use pm_model::params::PG_PROCESSORS;
use pm_model::render::streams::{self, Recording, Stream};
use pm_model::sim::{CycleModel, PortKind};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::rc::Rc;

/// The processors of a run, as printed.
pub const PROCESSOR_DOUBLE: &str = "TEST DOUBLE pm_pg_proc_double (not the photon processor)";
pub const PROCESSOR_REAL: &str = "pm_pg_processor (photon processors)";

/// Words of a hex word of `width` bits, little-endian.
pub fn hex_words(hex: &str, width: usize) -> Result<Vec<u32>> {
    let bits = pm_model::render::streams::from_hex(hex, width)
        .with_context(|| format!("bad hex word of {width} bits"))?;
    Ok(bits_words(&bits, width))
}

/// `n` bits of a word as little-endian 32-bit words.
fn bits_words(bits: &PacketBits, n: usize) -> Vec<u32> {
    let mut w = vec![0u32; n.div_ceil(32)];
    for (i, b) in bits.iter().by_vals().enumerate().take(n) {
        if b {
            w[i / 32] |= 1 << (i % 32);
        }
    }
    w
}

/// The gatherer's inputs per tile of a checked recording (all `manifest.tiles` tiles; a tile
/// with no gatherer traffic is kept, empty).
pub fn tiles_of(rec: &Recording) -> Vec<Tile> {
    let words = |s: Stream| -> Vec<Vec<Vec<u32>>> {
        rec.per_tile(s)
            .into_iter()
            .map(|t| {
                t.into_iter()
                    .map(|b| job_word(bits_words(b, b.len())))
                    .collect()
            })
            .collect()
    };
    words(Stream::RcPg)
        .into_iter()
        .zip(words(Stream::CtrlPg))
        .map(|(fg, req)| Tile { fg, req })
        .collect()
}

/// The gatherer's inputs per tile from a recording, read and checked by
/// `pm_model::render::streams::read` (docs/streams.md).
pub fn read_tiles(dir: &Path) -> Result<Vec<Tile>> {
    let rec = streams::read(dir).map_err(Error::from)?;
    if rec.words[&Stream::RcPg].is_empty() && rec.words[&Stream::CtrlPg].is_empty() {
        bail!("{}: no photon-gatherer requests recorded", dir.display());
    }
    Ok(tiles_of(&rec))
}

fn real_model() -> PhotonGatherer<PgProcessor> {
    real_model_n(PG_PROCESSORS)
}

/// The gatherer's model with `n` photon processors (the RTL's `NumProc`; only
/// `PG_PROCESSORS` is Verilated).
pub fn real_model_n(n: usize) -> PhotonGatherer<PgProcessor> {
    PhotonGatherer::new(
        "pm_photon_gatherer",
        (0..n)
            .map(|_| PgProcessor::new(&Params::HARDWARE))
            .collect(),
        PortKind::Packet("pg_res"),
    )
}

/// Figures of one run of the gatherer's cycle model alone.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ModelRun {
    pub processors: usize,
    pub bytes_per_cycle: u64,
    pub requests: u64,
    pub cycles: u64,
    /// Records the functional gatherer examined for these requests.
    pub examined: u64,
    /// Line bytes the cache fetched.
    pub bytes: u64,
    pub hits: u64,
    pub misses: u64,
    pub secs: f64,
}

impl ModelRun {
    pub fn cycles_per_request(&self) -> f64 {
        self.cycles as f64 / self.requests.max(1) as f64
    }
    /// Cycles per request if memory bandwidth were the only limit: bytes fetched / bandwidth.
    pub fn memory_floor(&self) -> f64 {
        self.bytes as f64 / self.bytes_per_cycle as f64 / self.requests.max(1) as f64
    }
    /// Cycles per request if every processor examined one record per cycle.
    pub fn compute_floor(&self) -> f64 {
        self.examined as f64 / self.processors as f64 / self.requests.max(1) as f64
    }
}

/// Run `tiles` through the gatherer's cycle model alone with `n` processors and memory `cfg.mem`
/// (no RTL: any `NumProc`); every result is still checked by the scoreboard.
pub fn run_model_only(
    n: usize,
    setup: &RealSetup,
    tiles: Rc<Vec<Tile>>,
    mut cfg: GathererCfg,
) -> Result<ModelRun> {
    cfg.pg_cfg = setup.pg_cfg.clone();
    let bpc = cfg.mem.bytes_per_cycle;
    let mut m = real_model_n(n);
    let ports = m.ports().clone();
    let mut stim = GathererStim::new(
        &ports,
        cfg,
        tiles.clone(),
        setup.oracle.clone(),
        setup.image.clone(),
    );
    let board = stim.board.clone();
    let before = *setup.work.borrow();
    let (mut inp, mut out, mut prev) = (
        vec![0u32; ports.in_words()],
        vec![0u32; ports.out_words()],
        vec![0u32; ports.out_words()],
    );
    let t = std::time::Instant::now();
    let mut cycles = 0u64;
    loop {
        stim.drive(cycles, &prev, &mut inp);
        m.eval(&inp, &mut out);
        m.tick(&inp);
        std::mem::swap(&mut prev, &mut out);
        cycles += 1;
        if let Some(why) = stim.finished() {
            if why != "done" {
                bail!("model-only run with {n} processors stopped: {why}");
            }
            break;
        }
    }
    let secs = t.elapsed().as_secs_f64();
    let b = board.borrow();
    let after = *setup.work.borrow();
    Ok(ModelRun {
        processors: n,
        bytes_per_cycle: bpc,
        requests: b.accepted,
        cycles,
        examined: after.photons_examined - before.photons_examined,
        bytes: b.mem.bytes,
        hits: b.tiles.iter().map(|t| t.hits).sum(),
        misses: b.tiles.iter().map(|t| t.misses).sum(),
        secs,
    })
}

/// Which processors: the test double, or the photon processors with their setup.
#[derive(Clone)]
pub enum Procs {
    Double,
    Real(Rc<RealSetup>),
}

impl Procs {
    pub fn label(&self) -> &'static str {
        match self {
            Procs::Double => PROCESSOR_DOUBLE,
            Procs::Real(_) => PROCESSOR_REAL,
        }
    }
}

/// One lockstep run over `tiles`.
pub struct RunResult {
    pub outcome: lockstep::Outcome,
    pub board: Rc<RefCell<Scoreboard>>,
    pub secs: f64,
    pub model_state: String,
}

fn run_with<P: ProcessorPorts + Send + 'static>(
    fresh: &dyn Fn() -> PhotonGatherer<P>,
    fns: &'static TopFns,
    tiles: Rc<Vec<Tile>>,
    cfg: GathererCfg,
    base: Options,
    oracle: Rc<Oracle>,
    image: Rc<Image>,
) -> Result<RunResult> {
    let m = fresh();
    let ports = m.ports().clone();
    let last: Rc<RefCell<Option<Rc<RefCell<Scoreboard>>>>> = Rc::new(RefCell::new(None));
    let l2 = last.clone();
    let c2 = cfg.clone();
    let make = move || {
        let s = GathererStim::new(
            &ports,
            c2.clone(),
            tiles.clone(),
            oracle.clone(),
            image.clone(),
        );
        *l2.borrow_mut() = Some(s.board.clone());
        Box::new(s) as Box<dyn Stimulus>
    };
    let opts = Options {
        cycles: u64::MAX,
        repro: format!(
            "{}   # the {} run",
            base.repro,
            if cfg.reorder {
                "reordered (hashed queues)"
            } else {
                "one-FIFO"
            }
        ),
        ..base
    };
    let t = std::time::Instant::now();
    // The model on its own thread unless a span of waveforms is written during the run or a
    // bit is injected (a mismatch is replayed serially for its report and window either way).
    let (m, outcome) =
        if matches!(opts.vcd, VcdMode::Off | VcdMode::Window(..)) && opts.inject.is_none() {
            crate::harness::threaded::run(m, fresh, fns, &make, &opts)?
        } else {
            let mut m = m;
            let o = lockstep::run(&mut m, fns, &make, &opts)?;
            (m, o)
        };
    let secs = t.elapsed().as_secs_f64();
    let board = last.borrow().clone().context("no stimulus was built")?;
    Ok(RunResult {
        outcome,
        board,
        secs,
        model_state: m.core.describe(),
    })
}

/// Run `tiles` through the gatherer top with `procs` in lockstep.
pub fn run_tiles(
    tiles: Rc<Vec<Tile>>,
    cfg: GathererCfg,
    vcd: VcdMode,
    procs: &Procs,
) -> Result<RunResult> {
    let opts = Options {
        vcd,
        repro: format!("pmsim cosim gatherer ... --seed {}", cfg.seed),
        ..Options::default()
    };
    run_tiles_with(tiles, cfg, opts, procs)
}

/// [`run_tiles`] with the harness's options (waveforms, injection, repro line, clock).
pub fn run_tiles_with(
    tiles: Rc<Vec<Tile>>,
    mut cfg: GathererCfg,
    opts: Options,
    procs: &Procs,
) -> Result<RunResult> {
    match procs {
        Procs::Double => run_with(
            &photon_gatherer_double,
            &PM_PHOTON_GATHERER_DOUBLE,
            tiles,
            cfg,
            opts,
            double_oracle(),
            synthetic_image(),
        ),
        Procs::Real(s) => {
            cfg.pg_cfg = s.pg_cfg.clone();
            run_with(
                &real_model,
                &PM_PHOTON_GATHERER,
                tiles,
                cfg,
                opts,
                s.oracle.clone(),
                s.image.clone(),
            )
        }
    }
}

/// The RTL's words are laid out for `Params::HARDWARE`: a recording of another energy table
/// cannot be replayed.
fn hardware_params(rec: &Recording) -> Result<()> {
    if rec.params != Params::HARDWARE {
        return Err(Error::Recording {
            path: rec.dir.join("manifest.json"),
            msg: format!(
                "c_j_theta x c_j_phi = {} x {}: the RTL is generated for {} x {}",
                rec.params.c_j_theta,
                rec.params.c_j_phi,
                Params::HARDWARE.c_j_theta,
                Params::HARDWARE.c_j_phi
            ),
        }
        .into());
    }
    Ok(())
}

/// The real-processor setup of a checked recording: its map images and the k and radius its
/// manifest names (a recording made with `--set k=...` keeps its own).
pub fn real_setup_of(rec: &Recording) -> Result<RealSetup> {
    hardware_params(rec)?;
    let global = rec.maps["global"].clone();
    let caustic = rec.maps.get("caustic").cloned();
    real_setup(
        global,
        caustic,
        rec.manifest.k as usize,
        rec.manifest.max_radius,
    )
    .with_context(|| format!("the photon maps of {}", rec.dir.display()))
}

/// Check the recorded results (`pg_to_ctrl`) against `oracle`: in each tile, the final-gather
/// results in order answer the final gathers (`rc_to_pg`) in order, the other results the
/// controller's requests (`ctrl_to_pg`) in order. With the functional gatherer as the oracle
/// this proves the recording's maps and requests reproduce the render's answers. Only the
/// first `tiles` tiles (those a run replays) are checked.
pub fn check_results(rec: &Recording, oracle: &Oracle, tiles: usize) -> Result<()> {
    let path = rec.dir.join("pg_to_ctrl.jsonl");
    let res_w = pm_model::hw::pg_processor::PG_RES_W;
    let (fg, req, res) = (
        rec.per_tile(Stream::RcPg),
        rec.per_tile(Stream::CtrlPg),
        rec.per_tile(Stream::PgCtrl),
    );
    for (t, res) in res.iter().enumerate().take(tiles) {
        let (mut f, mut q) = (fg[t].iter(), req[t].iter());
        for (i, r) in res.iter().enumerate() {
            let is_fg = pm_model::packet::load(r, 1, 2) == 0;
            let (kind, w) = if is_fg {
                (JobKind::FinalGather, f.next())
            } else {
                let w = q.next();
                let k = match w.map(|b| b[1]) {
                    Some(true) => JobKind::IsRavg,
                    _ => JobKind::Caustic,
                };
                (k, w)
            };
            let Some(w) = w else {
                return Err(Error::Recording {
                    path,
                    msg: format!("tile {t}: result {i} answers no request"),
                }
                .into());
            };
            let want = oracle(kind, &job_word(bits_words(w, w.len())));
            let got = bits_words(r, res_w);
            if want != got {
                let hex =
                    |v: &[u32]| -> String { v.iter().rev().map(|x| format!("{x:08x}")).collect() };
                return Err(Error::Recording {
                    path,
                    msg: format!(
                        "tile {t}: result {i} ({kind:?}) is {}, the functional gatherer over \
                         the recorded maps answers {}",
                        hex(&got),
                        hex(&want)
                    ),
                }
                .into());
            }
        }
    }
    Ok(())
}

/// Arguments of `pmsim cosim gatherer`.
pub struct CosimArgs {
    /// The scene (recording's size default 16x16), seed, waves, watchdog and injection.
    pub rec: Recorded,
    pub compare_fifo: bool,
    /// Use the processor test double instead of the photon processors.
    pub double: bool,
    /// At most this many final gathers and this many controller requests per tile.
    pub max_requests: Option<usize>,
}

impl CosimArgs {
    /// The command that repeats this run (the mismatch report's repro line).
    pub fn command_line(&self) -> CommandLine {
        self.rec.command_line("gatherer", |c| {
            c.switch("--no-fifo-compare", !self.compare_fifo)
                .switch("--double", self.double)
                .opt_some("--max-requests", self.max_requests)
        })
    }
}

/// Refuse flags that would do no work or be ignored (docs/streams.md "cosim").
fn check_flags(a: &CosimArgs) -> Result<()> {
    if a.rec.tiles == Some(0) {
        return Err(Error::flag("--tiles", "0 tiles is no work: give at least 1").into());
    }
    if a.max_requests == Some(0) {
        return Err(Error::flag("--max-requests", "0 requests is no work: give at least 1").into());
    }
    if a.rec.watchdog == 0 {
        return Err(Error::flag("--watchdog", "0 cycles stops every run at once").into());
    }
    if a.rec.streams.is_some() {
        if !a.rec.set.is_empty() {
            return Err(Error::flag(
                "--set",
                "changes the render that records the streams, and --streams replays an \
                 existing recording (its manifest fixes k and the radius): drop one",
            )
            .into());
        }
        if a.rec.size.is_some() {
            return Err(Error::flag(
                "--size",
                "is the size of the render that records the streams, and --streams replays \
                 an existing recording: drop one",
            )
            .into());
        }
    }
    Ok(())
}

/// The recording to co-simulate: `streams` if given, else a fresh `pmsim render SCENE --size
/// SIZE --record out/cosim/streams` (with `--set` overrides; the scene and overrides are
/// checked before the render starts).
pub fn recording(
    scene: &Path,
    streams: Option<&Path>,
    size: &str,
    set: &[String],
) -> Result<PathBuf> {
    if let Some(d) = streams {
        return Ok(d.to_path_buf());
    }
    pm_model::scene::load_with_run_overrides(scene, set).map_err(|e| Error::Model(e.into()))?;
    let d = PathBuf::from("out/cosim/streams");
    let out = PathBuf::from("out/cosim/render");
    std::fs::create_dir_all(&d).map_err(Error::path("creating", &d))?;
    let exe = std::env::current_exe().context("finding the pmsim executable")?;
    let st = std::process::Command::new(exe)
        .arg("render")
        .arg(scene)
        .args(["--size", size, "--record"])
        .arg(&d)
        .args(set.iter().flat_map(|kv| ["--set", kv.as_str()]))
        .arg("--out")
        .arg(&out)
        .status()
        .context("running pmsim render --record")?;
    if !st.success() {
        bail!("pmsim render --record failed");
    }
    Ok(d)
}

pub fn cosim_gatherer(a: &CosimArgs) -> Result<ExitCode> {
    check_flags(a)?;
    let opts = a.rec.options("gatherer", &a.command_line())?;
    let dir = recording(
        &a.rec.scene,
        a.rec.streams.as_deref(),
        a.rec.size.as_deref().unwrap_or("16x16"),
        &a.rec.set,
    )?;
    let rec = streams::read(&dir).map_err(Error::from)?;
    if a.rec.streams.is_some() {
        let named = Path::new(&rec.manifest.scene);
        if named != a.rec.scene {
            eprintln!(
                "warning: {} was recorded from {}, not {} (the recording decides; the scene \
                 argument is not read with --streams)",
                dir.display(),
                rec.manifest.scene,
                a.rec.scene.display()
            );
        }
    }
    hardware_params(&rec)?;
    let mut tiles = tiles_of(&rec);
    if tiles.iter().all(|t| t.fg.is_empty() && t.req.is_empty()) {
        bail!("{}: no photon-gatherer requests recorded", dir.display());
    }
    if let Some(n) = a.rec.tiles {
        if n > tiles.len() {
            return Err(Error::flag(
                "--tiles",
                format!("{n}: {} has only {} tiles", dir.display(), tiles.len()),
            )
            .into());
        }
        tiles.truncate(n);
    }
    if let Some(n) = a.max_requests {
        for t in &mut tiles {
            t.fg.truncate(n);
            t.req.truncate(n);
        }
    }
    let procs = if a.double {
        Procs::Double
    } else {
        let setup = real_setup_of(&rec)?;
        check_results(&rec, &*setup.oracle, tiles.len())?;
        Procs::Real(Rc::new(setup))
    };
    drop(rec);
    let total: usize = tiles.iter().map(|t| t.fg.len() + t.req.len()).sum();
    println!(
        "cosim gatherer: {} tiles, {total} requests from {}; processors: {}",
        tiles.len(),
        dir.display(),
        procs.label()
    );
    let tiles = Rc::new(tiles);
    let mut cfg = GathererCfg::new(a.rec.seed);
    cfg.watchdog = a.rec.watchdog;
    cfg.res_ready = ReadyPattern::new(200, 1);
    let r = run_tiles_with(tiles.clone(), cfg.clone(), opts.clone(), &procs)?;
    let ok = report(&r, "reordered (17 hashed queues)");
    // The last line: the reordered run's figures.
    let last = {
        let b = r.board.borrow();
        let n = b.accepted;
        format!(
            "{n} requests, {} cycles, {:.1} cycles/request, {} mismatches",
            r.outcome.cycles,
            r.outcome.cycles as f64 / n.max(1) as f64,
            r.outcome.mismatch.is_some() as u32
        )
    };
    if !ok {
        println!("{last}");
        return Ok(ExitCode::FAILURE);
    }
    if a.compare_fifo {
        let mut c2 = cfg;
        c2.reorder = false;
        // The one-FIFO run: the window before a mismatch into its own folder; no span, no
        // injection (they are the reordered run's).
        let fifo = Options {
            vcd: match &opts.vcd {
                VcdMode::Window(d, n)
                | VcdMode::Span {
                    dir: d, window: n, ..
                } => VcdMode::Window(d.join("fifo"), *n),
                v => v.clone(),
            },
            inject: None,
            ..opts
        };
        let f = run_tiles_with(tiles, c2, fifo, &procs)?;
        let ok2 = report(&f, "one FIFO (cfg_reorder_i = 0)");
        let (b1, b2) = (r.board.borrow(), f.board.borrow());
        let mut s1 = b1.seen.clone();
        let mut s2 = b2.seen.clone();
        s1.sort();
        s2.sort();
        let bytes = |b: &Scoreboard| b.tiles.iter().map(|t| t.bytes).sum::<u64>();
        println!(
            "reordering vs one FIFO ({}): memory bytes {} vs {} (ratio {:.3}), cycles \
             {} vs {} (ratio {:.3}), results identical: {}",
            procs.label(),
            bytes(&b1),
            bytes(&b2),
            bytes(&b1) as f64 / bytes(&b2).max(1) as f64,
            r.outcome.cycles,
            f.outcome.cycles,
            r.outcome.cycles as f64 / f.outcome.cycles.max(1) as f64,
            s1 == s2
        );
        if !ok2 || s1 != s2 {
            println!("{last}");
            return Ok(ExitCode::FAILURE);
        }
    }
    println!("{last}");
    Ok(ExitCode::SUCCESS)
}

/// Print a run's figures; true if it passed.
fn report(r: &RunResult, label: &str) -> bool {
    let b = r.board.borrow();
    let o = &r.outcome;
    println!("-- {label}");
    println!("  tile  requests    cycles  hit rate  bytes/gather  mean occ  max occ");
    let mut prev_end = 0;
    for t in &b.tiles {
        let n = (t.fg + t.req) as u64;
        let cyc = t.last_result.saturating_sub(prev_end.max(t.first_cycle));
        prev_end = t.last_result.max(prev_end);
        let acc = t.hits + t.misses;
        println!(
            "  {:>4}  {:>8}  {:>8}  {:>8.3}  {:>12.1}  {:>8.1}  {:>7}",
            t.tile,
            n,
            cyc,
            if acc == 0 {
                0.0
            } else {
                t.hits as f64 / acc as f64
            },
            t.bytes as f64 / n.max(1) as f64,
            t.occupancy_sum as f64 / t.cycles_sampled.max(1) as f64,
            t.occupancy_max
        );
    }
    let mism = o.mismatch.is_some() as u32;
    println!(
        "  summary: {} cycles, {:.2} s ({:.0} cycles/s lockstep), {} requests accepted, {} \
         results, {} outstanding, scoreboard errors {}, mismatches {mism}, end: {}",
        o.cycles,
        r.secs,
        o.cycles as f64 / r.secs.max(1e-9),
        b.accepted,
        b.results,
        b.outstanding,
        b.errors.len(),
        o.stopped.as_deref().unwrap_or("cycle limit")
    );
    if let Some(mm) = &o.mismatch {
        println!("{mm}");
    }
    for e in b.errors.iter().take(5) {
        println!("  {e}");
    }
    if let Some(s) = &b.stuck {
        println!("{s}\n  model state:\n{}", r.model_state);
    }
    for f in &o.files {
        println!("  wrote {}", f.display());
    }
    if let Some(e) = &o.vcd_error {
        eprintln!("pmsim: error: the waveforms could not be written: {e}");
    }
    o.mismatch.is_none() && b.errors.is_empty() && o.stopped.as_deref() == Some("done")
}

/// `pmsim bench gatherer`: cycles/s of the RTL alone, the model alone, serial lockstep and
/// threaded lockstep (the model on its own thread, as `pmsim cosim gatherer` runs) of the real
/// gatherer (photon processors) on the first tile of SCENE's recording (`streams`, else a fresh
/// 16 x 16 render), for `cycles` cycles each.
pub fn bench_gatherer(scene: &Path, streams: Option<&Path>, cycles: u64, seed: u64) -> Result<()> {
    if cycles == 0 {
        bail!("--cycles 0 measures nothing: give at least 1");
    }
    let dir = recording(scene, streams, "16x16", &[])?;
    let rec = streams::read(&dir).map_err(Error::from)?;
    let mut tiles = tiles_of(&rec);
    tiles.truncate(1);
    let setup = real_setup_of(&rec)?;
    drop(rec);
    let tiles = Rc::new(tiles);
    let mut cfg = GathererCfg::new(seed);
    cfg.watchdog = u64::MAX / 2;
    cfg.pg_cfg = setup.pg_cfg.clone();
    let m0 = real_model();
    let ports = m0.ports().clone();
    let (oracle, image) = (setup.oracle.clone(), setup.image.clone());
    let make_stim = move || {
        Box::new(GathererStim::new(
            &ports,
            cfg.clone(),
            tiles.clone(),
            oracle.clone(),
            image.clone(),
        )) as Box<dyn Stimulus>
    };
    let make_model = || Box::new(real_model()) as Box<dyn CycleModel>;
    let s = lockstep::measure(&make_model, &PM_PHOTON_GATHERER, &make_stim, cycles)?;
    let t = std::time::Instant::now();
    let (_, f) =
        crate::harness::threaded::run_fast(real_model(), &PM_PHOTON_GATHERER, &make_stim, cycles)?;
    let threaded = f.cycles as f64 / t.elapsed().as_secs_f64();
    if let Some(c) = f.first_mismatch {
        bail!("threaded lockstep mismatch at cycle {c} during the benchmark");
    }
    println!(
        "bench gatherer ({PROCESSOR_REAL}, {} from {}), {} cycles: RTL {:.0} cycles/s, model \
         {:.0} cycles/s, lockstep {:.0} cycles/s ({:.2} x RTL alone), lockstep with the model on \
         another thread {:.0} cycles/s ({:.2} x RTL alone)",
        scene.display(),
        dir.display(),
        f.cycles,
        s.rtl,
        s.model,
        s.lockstep,
        s.lockstep / s.rtl,
        threaded,
        threaded / s.rtl
    );
    Ok(())
}
