//! `pmsim cosim frame`: a whole frame rendered through the controller RTL (`pm_controller`) and
//! the photon gatherer RTL (`pm_photon_gatherer`), connected by their packet interfaces, each
//! in lockstep with its Rust cycle model every cycle (seed section 7.3; docs/frame.md). The ray
//! caster, the DRAM and the links are behavioural ([`bus`]). The frame's tiles run in groups of
//! `--group` tiles, each group from reset on its own pair of Verilated models, `--jobs` groups
//! at once on threads; a group's cycles do not depend on which thread or job ran it. The
//! frame the RTL produced is compared bit for bit with the golden render of the same scene and
//! parameters.
//!
//! Partners: `bus.rs` (interconnect, ray caster), `crate::harness::lockstep::Pair`,
//! `crate::stim::controller::scene_config` (what the controller RTL takes), the CLI in
//! `src/cli/cosim.rs`.

pub mod bus;
pub mod part;

use crate::cosim::gatherer::real_model_n;
use crate::error::Error;
use crate::harness::lockstep::{Options, Pair};
use crate::harness::repro::CommandLine;
use crate::harness::vcd::{WaveArgs, WaveClock, WAVE_WINDOW};
use crate::stim::controller::{pass_seeds, scene_config_per_pass};
use crate::verilated::{PM_CONTROLLER, PM_PHOTON_GATHERER};
use anyhow::{Context, Result};
use bus::{Bus, BusCfg, CtrlSetup, RayCasterCtx};
use part::{GroupRecord, Part, PART_FORMAT};
use pm_model::hw::controller::Controller;
use pm_model::hw::ctrl_tile_store::eye_w;
use pm_model::params::PG_PROCESSORS;
use pm_model::render::streams::{self, Stream};
use pm_model::sim::CycleModel;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// What `pmsim cosim frame` was given.
#[derive(Clone, Debug)]
pub struct FrameArgs {
    pub scene: PathBuf,
    pub set: Vec<String>,
    pub size: Option<String>,
    pub out: PathBuf,
    pub jobs: Option<usize>,
    /// Tiles per group; `None`: [`default_group`] of the frame's tile count.
    pub group: Option<u32>,
    pub seed: u64,
    /// Waveforms (`--vcd`, `--wave-cycles`, `--wave-tiles`) and the clock (`--clock-mhz`: the
    /// frame time and the waveforms' times).
    pub waves: WaveArgs,
    pub watchdog: u64,
    /// Run only this group (the repro line of a failing group).
    pub group_only: Option<usize>,
    /// `(I, N)`: run only the groups `g` with `g mod N == I` (a partial frame for `pmsim merge`).
    pub shard: Option<(usize, usize)>,
    /// A deliberate fault in the controller's model (tests: the lockstep must catch it).
    pub ctrl_mutation: Option<pm_model::hw::controller::ControllerMutation>,
}

/// The default image size: 2 x 2 tiles, two groups of the default 2 tiles (one per core).
pub const DEFAULT_SIZE: &str = "32x32";
/// `cosim frame`'s `[run]` overrides of the scene, each replaced by a `--set` of its key: a
/// frame that takes a few minutes on 2 cores (docs/frame.md "Defaults").
pub const FRAME_DEFAULTS: &[(&str, &str)] = &[
    ("final_gather_rays", "16"),
    ("global_photons", "20000"),
    ("caustic_photons", "5000"),
];
/// Groups a large frame is cut into by default ([`default_group`]): enough for 16 threads or
/// shards, few enough that the groups' starts (each from reset, its first tile's ray pass not
/// overlapped by a previous tile's gathering) are counted 16 times, not once per 2 tiles.
pub const DEFAULT_GROUPS: usize = 16;

/// The default tiles per group of a frame of `tiles` tiles: the smallest even number that cuts
/// it into at most [`DEFAULT_GROUPS`] groups (2 up to 32 tiles; 16 for 256 x 256). It depends on
/// the frame alone, never on `--jobs`, so every job count gives the same cycles.
pub fn default_group(tiles: usize) -> u32 {
    let g = tiles.div_ceil(DEFAULT_GROUPS).max(2);
    (g + g % 2) as u32
}

/// The clock the frame time is given at, MHz (docs/frame.md).
pub const DEFAULT_CLOCK_MHZ: f64 = WaveClock::DEFAULT_MHZ;

impl FrameArgs {
    /// The command that repeats this run (a failing group's repro line adds `--group-only`).
    pub fn command_line(&self) -> CommandLine {
        let c = CommandLine::pmsim(&["cosim", "frame"])
            .path(&self.scene)
            .opt_some("--size", self.size.as_deref())
            .opts("--set", &self.set)
            .opt("--out", self.out.display())
            .opt_some("--group", self.group)
            .opt("--seed", self.seed)
            .opt_ne(
                "--watchdog",
                self.watchdog,
                crate::cosim::recorded::WATCHDOG,
            )
            .opt_some("--group-only", self.group_only)
            .opt_some("--shard", self.shard.map(|(i, n)| format!("{i}/{n}")))
            .opt_some(
                "--mutate-controller",
                self.ctrl_mutation
                    .map(crate::cosim::controller::mutation_name),
            );
        self.waves.repro(c)
    }
}

/// `I/N` of `--shard`.
pub fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = |why: &str| Error::flag("--shard", format!("{s:?}: {why}"));
    let (i, n) = s.split_once('/').ok_or_else(|| bad("give I/N, e.g. 0/4"))?;
    let i: usize = i.trim().parse().map_err(|_| bad("I is not a number"))?;
    let n: usize = n.trim().parse().map_err(|_| bad("N is not a number"))?;
    if n == 0 || i >= n {
        return Err(bad("need 0 <= I < N").into());
    }
    Ok((i, n))
}

fn check_flags(a: &FrameArgs) -> Result<()> {
    if let Some(g) = a.group.filter(|&g| g == 0 || g % 2 == 1) {
        return Err(Error::flag(
            "--group",
            format!(
                "{g}: a group is an even number of tiles (two tiles are in flight, tags alternate)"
            ),
        )
        .into());
    }
    if let Some((i, n)) = a.shard {
        if n == 0 || i >= n {
            return Err(Error::flag("--shard", format!("{i}/{n}: need 0 <= I < N")).into());
        }
    }
    let w = &a.waves;
    if w.dir.is_some() && w.cycles.is_none() && w.tiles.is_none() && a.group_only.is_none() {
        return Err(Error::flag(
            if w.fst { "--fst" } else { "--vcd" },
            "a frame's waveforms would be tens of GB: choose one group with --group-only K, \
             cycles of it with --wave-cycles A..B, or tiles with --wave-tiles A..B",
        )
        .into());
    }
    if w.cycles.is_some() && a.group_only.is_none() {
        return Err(Error::flag(
            "--wave-cycles",
            "cycles count from each group's reset: choose the group with --group-only K",
        )
        .into());
    }
    w.span()?;
    if a.jobs == Some(0) {
        return Err(Error::flag("--jobs", "0 threads run nothing: give at least 1").into());
    }
    w.clock()?;
    if a.watchdog == 0 {
        return Err(Error::flag("--watchdog", "0 cycles stops every run at once").into());
    }
    Ok(())
}

/// Everything the groups share (read-only).
struct Shared<'a> {
    setup: CtrlSetup,
    pg_cfg: Vec<u32>,
    image: &'a [u8],
    rcx: RayCasterCtx<'a>,
    /// Per pixel sample (pass), per tile: the Table 7.2 packets as `eye_i` words.
    eye: Vec<Vec<Vec<Vec<u32>>>>,
    /// `render_seed`: pass `s`'s seeds are `pass_seeds(render_seed, s)`.
    render_seed: u64,
    watchdog: u64,
    /// The command's arguments, for each group's repro line.
    args: &'a FrameArgs,
    mutation: Option<pm_model::hw::controller::ControllerMutation>,
    clock: WaveClock,
}

/// Run one group's pass `pass` (pixel sample; 0 with one sample); `waves`: write both units'
/// waveforms of these cycles into this folder.
#[allow(clippy::too_many_arguments)]
fn run_group(
    sh: &Shared<'_>,
    group: usize,
    pass: u32,
    tile0: u32,
    n: usize,
    stop: &AtomicBool,
    waves: Option<(&Path, std::ops::Range<u64>)>,
) -> Result<GroupRecord> {
    let mut cm = Controller::new();
    cm.mutation = sh.mutation;
    let gm = real_model_n(PG_PROCESSORS);
    let mut wave_files = Vec::new();
    let (mut c, mut g) = match waves {
        Some((d, span)) => {
            let (c, fc) = Pair::traced(
                cm,
                &PM_CONTROLLER,
                &d.join("pm_controller"),
                span.clone(),
                sh.clock,
            )?;
            let (g, fg) = Pair::traced(
                gm,
                &PM_PHOTON_GATHERER,
                &d.join("pm_photon_gatherer"),
                span,
                sh.clock,
            )?;
            wave_files.extend(fc.into_iter().chain(fg));
            (c, g)
        }
        None => (
            Pair::new(cm, &PM_CONTROLLER)?,
            Pair::new(gm, &PM_PHOTON_GATHERER)?,
        ),
    };
    let eye = sh.eye[pass as usize][tile0 as usize..tile0 as usize + n].to_vec();
    // The pass's seeds (`render/tile.rs` `Pass`): the controller's and the ray caster's.
    let (ctrl_seed, fg_seed) = pass_seeds(sh.render_seed, pass);
    let setup = CtrlSetup {
        ctrl_seed,
        ..sh.setup.clone()
    };
    let rcx = RayCasterCtx {
        rc: sh.rcx.rc,
        frame: sh.rcx.frame,
        fg_seed,
    };
    let mut bus = Bus::new(
        BusCfg::default(),
        setup,
        sh.pg_cfg.clone(),
        sh.image,
        &rcx,
        g.model.ports(),
        tile0,
        eye,
        sh.watchdog,
    )
    .map_err(pm_model::Error::from)?;
    // The group alone repeats the failure (its cycles count from its own reset).
    let repro = FrameArgs {
        group_only: Some(group),
        shard: None,
        ..sh.args.clone()
    }
    .command_line();
    let opts = Options {
        repro: repro.to_string(),
        clock: sh.clock,
        ..Options::default()
    };
    let mut cprev = vec![0u32; c.out.len()];
    let mut gprev = vec![0u32; g.out.len()];
    let mut out = GroupRecord {
        group,
        pass,
        tile0,
        ..GroupRecord::default()
    };
    let mut cycle = 0u64;
    loop {
        bus.drive(cycle, &cprev, &gprev, &mut c.inp, &mut g.inp);
        // Both units step every cycle, so that both waveforms hold a failing cycle.
        let mc = c.step(cycle, &opts);
        let mg = g.step(cycle, &opts);
        cycle += 1;
        let ms: Vec<_> = [("pm_controller", mc), ("pm_photon_gatherer", mg)]
            .into_iter()
            .filter_map(|(u, m)| m.map(|m| (u, m)))
            .collect();
        if !ms.is_empty() {
            for (unit, m) in ms {
                out.failures.push(format!("{unit}:\n{m}"));
                out.mismatch_cycle = Some(m.cycle);
            }
            break;
        }
        if bus.done() || bus.stuck.is_some() || !bus.errors.is_empty() {
            break;
        }
        cprev.copy_from_slice(&c.out);
        gprev.copy_from_slice(&g.out);
        if cycle % 65_536 == 0 && stop.load(Ordering::Relaxed) {
            out.failures.push("stopped: another group failed".into());
            break;
        }
    }
    c.finish()?;
    g.finish()?;
    for f in crate::harness::fst::as_asked(wave_files, sh.args.waves.fst)? {
        if f.exists() {
            println!("waveform: {}", f.display());
        }
    }
    out.cycles = cycle;
    out.pg_bytes = bus.pg_bytes(&g.out);
    out.mem = bus.mem_stats();
    out.ctrl_transactions = c.transactions();
    out.pg_transactions = g.transactions();
    out.tile_done = std::mem::take(&mut bus.tile_done);
    out.pixels = std::mem::take(&mut bus.pixels);
    out.act = std::mem::take(&mut bus.act);
    out.failures.extend(std::mem::take(&mut bus.errors));
    out.failures.extend(bus.stuck.take());
    Ok(out)
}

/// Run `pmsim cosim frame`.
pub fn cosim_frame(a: &FrameArgs) -> Result<ExitCode> {
    check_flags(a)?;
    // The frame's defaults, then the user's overrides (a key set twice: the last one wins).
    let sets = pm_model::scene::with_defaults(FRAME_DEFAULTS, &a.set);
    let mut scene = pm_model::scene::load_with_run_overrides(&a.scene, &sets)
        .map_err(|e| Error::Model(e.into()))?;
    let size = a.size.as_deref().unwrap_or(DEFAULT_SIZE);
    let (w, h) = crate::study::sweep::parse_size(size)?;
    scene.set_image_size(w, h);
    let (ctrl, ctrl_seed, bins, is, ic) = scene_config_per_pass(&scene)
        .context("the controller RTL (pm_controller) cannot run this frame")?;
    // Several pixel samples: one pass of the controller per sample over every group, each
    // with its own seeds; the frame buffer averages the passes as the golden render does.
    let passes = scene.run().pixel_samples.max(1);
    // Edge tiles are full 16 x 16 tiles padded by the ray caster (docs/frame.md).
    let (tiles_x, tiles_y) = (w.div_ceil(16), h.div_ceil(16));
    let tiles = (tiles_x * tiles_y) as usize;
    let group_tiles = a.group.unwrap_or_else(|| default_group(tiles));
    let group = group_tiles as usize;

    let all_groups = tiles.div_ceil(group);
    let groups: Vec<(usize, u32, usize)> = (0..all_groups)
        .filter(|&k| a.group_only.is_none_or(|g| g == k))
        .filter(|&k| a.shard.is_none_or(|(i, n)| k % n == i))
        .map(|k| (k, (k * group) as u32, group.min(tiles - k * group)))
        .collect();
    if groups.is_empty() {
        return Err(Error::flag(
            "--group-only/--shard",
            format!("no group selected: the frame has groups 0..{all_groups}"),
        )
        .into());
    }
    // The golden render, recorded: its image, its photon maps and its Table 7.2 packets.
    std::fs::create_dir_all(&a.out).map_err(Error::path("creating", &a.out))?;
    let sdir = a.out.join("golden");
    std::fs::create_dir_all(&sdir).map_err(Error::path("creating", &sdir))?;
    println!(
        "cosim frame: {} at {w}x{h}, {tiles} tiles in groups of {group}, with --set {}; golden \
         render first",
        a.scene.display(),
        sets.join(" --set ")
    );
    let opts = pm_model::render::RenderOptions {
        record: Some(&sdir),
        ..pm_model::render::RenderOptions::new(pm_model::render::Numerics::Packet)
    };
    let (golden, _) =
        pm_model::render::driver::run_with(&scene, &opts, &pm_model::render::driver::Quiet)?;
    let rec = streams::read(&sdir).map_err(Error::from)?;
    let per_tile = rec.per_tile(Stream::RcCtrl);
    anyhow::ensure!(
        per_tile.len() == tiles,
        "{}: {} tiles recorded, the frame has {tiles}",
        sdir.display(),
        per_tile.len()
    );
    // A tile's packets are its passes' one after another (`render/tile.rs`).
    let mut eye: Vec<Vec<Vec<Vec<u32>>>> = vec![Vec::with_capacity(tiles); passes as usize];
    for (t, pk) in per_tile.into_iter().enumerate() {
        let t = t as u32;
        let (cw, ch) = (
            (w - (t % tiles_x) * 16).min(16),
            (h - (t / tiles_x) * 16).min(16),
        );
        let px = (cw * ch) as usize;
        anyhow::ensure!(
            pk.len() == px * passes as usize,
            "{}: tile {t}: {} Table 7.2 packets recorded, the tile has {px} pixels in the \
             image and {passes} pixel samples",
            sdir.display(),
            pk.len()
        );
        for (s, chunk) in pk.chunks(px).enumerate() {
            eye[s].push(
                full_tile(chunk, px as u32)
                    .with_context(|| format!("{}: tile {t} pass {s}", sdir.display()))?,
            );
        }
    }
    let (pg_cfg, image) = map_memory(&rec)?;
    let bvh = scene.bvh();
    let rc = pm_model::ray_caster::trace::RayCaster::new(&scene, &bvh);
    let run = scene.run();
    let sh = Shared {
        setup: CtrlSetup {
            ctrl,
            ctrl_seed,
            bins,
            is,
            ic,
            caustic: rec.maps.contains_key("caustic"),
        },
        pg_cfg,
        image: &image,
        rcx: RayCasterCtx {
            rc: &rc,
            frame: scene.position_frame(),
            fg_seed: run.render_seed,
        },
        eye,
        render_seed: run.render_seed,
        watchdog: a.watchdog,
        args: a,
        mutation: a.ctrl_mutation,
        clock: a.waves.clock()?,
    };
    let wave_dir = a.waves.dir.clone().unwrap_or_else(|| a.out.join("waves"));
    // The groups traced during their run, and which of their cycles.
    let traced = |gi: usize| -> Option<std::ops::Range<u64>> {
        let w = &a.waves;
        if let Some(t) = &w.tiles {
            let (lo, hi) = (gi as u64 * group as u64, (gi as u64 + 1) * group as u64);
            return (t.start < hi && lo < t.end).then_some(0..u64::MAX);
        }
        if a.group_only == Some(gi) {
            if let Some(c) = &w.cycles {
                return Some(c.clone());
            }
            if w.dir.is_some() {
                return Some(0..u64::MAX);
            }
        }
        None
    };
    if let Some(t) = &a.waves.tiles {
        if t.end > tiles as u64 {
            return Err(Error::flag(
                "--wave-tiles",
                format!("{}..{}: the frame has tiles 0..{tiles}", t.start, t.end),
            )
            .into());
        }
    }

    // The work: every selected group once per pass.
    let work: Vec<(usize, u32, u32, usize)> = (0..passes)
        .flat_map(|s| groups.iter().map(move |&(gi, t0, n)| (gi, s, t0, n)))
        .collect();
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .min(work.len())
        .max(1);
    println!(
        "{} groups{} on {jobs} thread(s); controller and gatherer RTL in lockstep with their \
         models",
        groups.len(),
        if passes > 1 {
            format!(" x {passes} pixel-sample passes")
        } else {
            String::new()
        }
    );
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let results: Mutex<Vec<Result<GroupRecord>>> = Mutex::new(Vec::new());
    let t_sim = std::time::Instant::now();
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(gi, pass, t0, n)) = work.get(k) else {
                    break;
                };
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let t = std::time::Instant::now();
                let gdir = match passes {
                    1 => wave_dir.join(format!("group-{gi}")),
                    _ => wave_dir.join(format!("group-{gi}-pass-{pass}")),
                };
                let span = traced(gi);
                let r = run_group(
                    &sh,
                    gi,
                    pass,
                    t0,
                    n,
                    &stop,
                    span.clone().map(|s| (gdir.as_path(), s)),
                );
                // The window before a mismatch, always: the group again (it is deterministic),
                // with both units traced for the last cycles (into mismatch/ if the group's
                // span was traced).
                if let Ok(Some(f)) = r.as_ref().map(|o| o.mismatch_cycle) {
                    let from = f.saturating_sub(WAVE_WINDOW - 1);
                    if span.as_ref().is_none_or(|s| s.start > from || s.end <= f) {
                        let d = match span {
                            Some(_) => gdir.join("mismatch"),
                            None => gdir.clone(),
                        };
                        let never = AtomicBool::new(false);
                        let note = match run_group(
                            &sh,
                            gi,
                            pass,
                            t0,
                            n,
                            &never,
                            Some((&d, from..f + 1)),
                        ) {
                            Ok(_) => format!(
                                "waveforms of cycles {from}..={f} of both units in {}",
                                d.display()
                            ),
                            Err(e) => format!("the mismatch window's waveforms failed: {e:#}"),
                        };
                        println!("group {gi}: {note}");
                    }
                }
                let secs = t.elapsed().as_secs_f64();
                let failed = r.as_ref().map_or(true, |o| !o.failures.is_empty());
                if failed {
                    stop.store(true, Ordering::Relaxed);
                }
                if let Ok(o) = &r {
                    println!(
                        "group {gi}{} (tiles {t0}..{}): {} cycles, {:.1} s, {:.0} cycles/s{}",
                        if passes > 1 {
                            format!(" pass {pass}")
                        } else {
                            String::new()
                        },
                        t0 as usize + n,
                        o.cycles,
                        secs,
                        o.cycles as f64 / secs.max(1e-9),
                        if failed { ", FAILED" } else { "" }
                    );
                }
                results.lock().expect("results lock").push(r);
            });
        }
    });
    let sim_secs = t_sim.elapsed().as_secs_f64();
    let mut recs = Vec::new();
    for r in results.into_inner().expect("results lock") {
        recs.push(r?);
    }
    recs.sort_by_key(|g| (g.group, g.pass));
    let cycles: u64 = recs.iter().map(|g| g.cycles).sum();
    println!(
        "lockstep: {cycles} cycles in {sim_secs:.1} s on {jobs} thread(s), {:.0} cycles/s",
        cycles as f64 / sim_secs.max(1e-9)
    );
    let part = Part {
        format: PART_FORMAT.into(),
        scene: a.scene.display().to_string(),
        width: w,
        height: h,
        set: sets.clone(),
        group_tiles,
        groups_total: all_groups,
        passes,
        shard: a.shard.map_or([0, 1], |(i, n)| [i, n]),
        clock_mhz: a.waves.clock_mhz,
        groups: recs,
    };
    part::write_part(&a.out, &part)?;
    pm_model::image_io::write_exr(&golden, &a.out.join("golden.exr"))
        .map_err(pm_model::Error::from)?;
    let whole = a.shard.is_none() && a.group_only.is_none();
    part::finish(&[part], &golden, &a.out, BusCfg::default(), whole)
}

/// The ray caster's packets of a tile as words of the controller's `eye_i`: the recorded ones
/// (`pixels` of them: the tile's in-image pixels), an edge tile padded to a full tile with "no
/// hit" packets (`stim::controller::pad_tile`; a full tile's packets unchanged).
fn full_tile(pk: &[&pm_model::packet::PacketBits], pixels: u32) -> Result<Vec<Vec<u32>>> {
    use crate::stim::controller::{edge_tile_slots, padding_packet};
    use pm_model::ray_caster::packets::EyeResult;
    anyhow::ensure!(
        pk.len() == pixels as usize,
        "{} Table 7.2 packets recorded, the tile has {pixels} pixels in the image",
        pk.len()
    );
    let params = pm_model::params::Params::HARDWARE;
    let eye: Vec<EyeResult> = pk
        .iter()
        .map(|b| pm_model::packet::decode(b, &params))
        .collect::<Result<_, _>>()
        .map_err(pm_model::Error::from)?;
    let addrs: Vec<u8> = eye.iter().map(|e| e.ofs.yo << 4 | e.ofs.xo).collect();
    let tag = eye.first().is_some_and(|e| e.tag);
    edge_tile_slots(&addrs)?
        .into_iter()
        .enumerate()
        .map(|(a, s)| match s {
            Some(i) => Ok(bus_words(pk[i], eye_w())),
            None => {
                let b = pm_model::packet::encode(&padding_packet(tag, a as u8), &params)
                    .map_err(pm_model::Error::from)?;
                Ok(bus_words(&b, eye_w()))
            }
        })
        .collect()
}

/// Words of a recorded packet for a port of `n` bits.
fn bus_words(bits: &pm_model::packet::PacketBits, n: usize) -> Vec<u32> {
    let mut w = vec![0u32; n.div_ceil(32)];
    for (i, b) in bits.iter().by_vals().enumerate().take(n) {
        if b {
            w[i / 32] |= 1 << (i % 32);
        }
    }
    w
}

/// The gatherer's `cfg_i` and its memory image (global map, then caustic) of a recording.
fn map_memory(rec: &streams::Recording) -> Result<(Vec<u32>, Vec<u8>)> {
    use pm_model::gatherer::config::PgConfig;
    use pm_model::gatherer::functional::ImageMap;
    use pm_model::gatherer::memory::RecordMemory;
    use pm_model::photon_map::MapView;
    let k = rec.manifest.k as usize;
    let r = rec.manifest.max_radius;
    let global = &rec.maps["global"];
    let caustic = rec.maps.get("caustic").map(|c| c.as_slice());
    let (unified, cbase) = RecordMemory::unified(global, caustic);
    fn parse(b: &[u8], k: usize, r: f64) -> Result<ImageMap<'_>> {
        let v = MapView::parse(b).map_err(pm_model::Error::from)?;
        Ok(ImageMap::new(v, k, r).map_err(pm_model::Error::from)?)
    }
    let gm = parse(global, k, r)?;
    let cm = caustic.map(|c| parse(c, k, r)).transpose()?;
    let cfg = PgConfig::from_maps(&gm, cm.as_ref(), cbase).map_err(pm_model::Error::from)?;
    Ok((cfg.to_words(), unified))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_group_is_even_and_makes_at_most_16_groups() {
        // The 32 x 32 default frame keeps two groups of two (one per core).
        assert_eq!(default_group(4), 2);
        assert_eq!(default_group(1), 2);
        assert_eq!(default_group(32), 2);
        assert_eq!(default_group(33), 4);
        // 256 x 256: 16 groups of 16 tiles.
        assert_eq!(default_group(256), 16);
        for tiles in 1..2000 {
            let g = default_group(tiles) as usize;
            assert!(g >= 2 && g % 2 == 0, "{tiles}: {g}");
            assert!(tiles.div_ceil(g) <= DEFAULT_GROUPS, "{tiles}: {g}");
            // The smallest such: two fewer tiles a group would make too many groups.
            assert!(
                g == 2 || tiles.div_ceil(g - 2) > DEFAULT_GROUPS,
                "{tiles}: {g}"
            );
        }
    }
}
