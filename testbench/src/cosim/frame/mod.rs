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

use crate::cosim::gatherer::real_model_n;
use crate::error::Error;
use crate::harness::lockstep::{Options, Pair};
use crate::harness::report::Mismatch;
use crate::stim::controller::scene_config;
use crate::verilated::{PM_CONTROLLER, PM_PHOTON_GATHERER};
use anyhow::{Context, Result};
use bus::{Activity, Bus, BusCfg, CtrlSetup, RayCasterCtx};
use pm_model::gatherer::memory::DramStats;
use pm_model::hw::controller::Controller;
use pm_model::hw::ctrl_tile_store::eye_w;
use pm_model::params::PG_PROCESSORS;
use pm_model::render::streams::{self, Stream};
use pm_model::sim::CycleModel;
use std::path::PathBuf;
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
    pub group: u32,
    pub seed: u64,
    pub clock_mhz: f64,
    pub watchdog: u64,
    /// Run only this group (the repro line of a failing group).
    pub group_only: Option<usize>,
    /// A deliberate fault in the controller's model (tests: the lockstep must catch it).
    pub ctrl_mutation: Option<pm_model::hw::controller::ControllerMutation>,
}

/// The default image size: 2 x 2 tiles, one group.
pub const DEFAULT_SIZE: &str = "32x32";
/// The clock the frame time is given at, MHz (docs/frame.md).
pub const DEFAULT_CLOCK_MHZ: f64 = 200.0;

/// What one group of tiles ended with.
#[derive(Debug, Default)]
struct GroupOut {
    group: usize,
    tile0: u32,
    cycles: u64,
    /// Per tile: the cycle (from the group's reset) its last pixel left.
    tile_done: Vec<u64>,
    pixels: Vec<Vec<[u16; 3]>>,
    act: Activity,
    mem: DramStats,
    pg_bytes: u64,
    ctrl_transactions: Vec<(String, u64)>,
    pg_transactions: Vec<(String, u64)>,
    mismatch: Option<(String, Box<Mismatch>)>,
    errors: Vec<String>,
    stuck: Option<String>,
    secs: f64,
}

/// One tile's figures in stats.json.
#[derive(serde::Serialize)]
struct TileStat {
    tile: u32,
    group: usize,
    /// Cycle of the group (from reset) the tile's last pixel left.
    done_cycle: u64,
}

#[derive(serde::Serialize)]
struct FrameStats {
    scene: String,
    width: u32,
    height: u32,
    tiles: usize,
    group_tiles: u32,
    groups: usize,
    jobs: usize,
    /// Sum over groups of their cycles (each group from reset).
    cycles: u64,
    clock_mhz: f64,
    frame_ms: f64,
    dram: DramStats,
    gatherer_line_bytes: u64,
    mismatches: usize,
    image_identical: bool,
    differing_pixels: usize,
    bus: BusCfg,
    activity: Activity,
    /// Fraction of the frame's cycles each unit's handshakes were busy.
    utilisation: std::collections::BTreeMap<String, f64>,
    tile_stats: Vec<TileStat>,
    wall_seconds: f64,
    lockstep_cycles_per_second: f64,
}

fn check_flags(a: &FrameArgs) -> Result<()> {
    if a.group == 0 || a.group % 2 == 1 {
        return Err(Error::flag(
            "--group",
            format!(
                "{}: a group is an even number of tiles (two tiles are in flight, tags alternate)",
                a.group
            ),
        )
        .into());
    }
    if a.jobs == Some(0) {
        return Err(Error::flag("--jobs", "0 threads run nothing: give at least 1").into());
    }
    if !(a.clock_mhz.is_finite() && a.clock_mhz > 0.0) {
        return Err(Error::flag(
            "--clock-mhz",
            format!("{}: a clock is a positive frequency", a.clock_mhz),
        )
        .into());
    }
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
    eye: Vec<Vec<Vec<u32>>>,
    watchdog: u64,
    repro: String,
    mutation: Option<pm_model::hw::controller::ControllerMutation>,
}

fn run_group(
    sh: &Shared<'_>,
    group: usize,
    tile0: u32,
    n: usize,
    stop: &AtomicBool,
) -> Result<GroupOut> {
    let t0 = std::time::Instant::now();
    let mut cm = Controller::new();
    cm.mutation = sh.mutation;
    let mut c = Pair::new(cm, &PM_CONTROLLER)?;
    let mut g = Pair::new(real_model_n(PG_PROCESSORS), &PM_PHOTON_GATHERER)?;
    let eye = sh.eye[tile0 as usize..tile0 as usize + n].to_vec();
    let mut bus = Bus::new(
        BusCfg::default(),
        sh.setup.clone(),
        sh.pg_cfg.clone(),
        sh.image,
        &sh.rcx,
        g.model.ports(),
        tile0,
        eye,
        sh.watchdog,
    )
    .map_err(pm_model::Error::from)?;
    let opts = Options {
        repro: format!("{} --group-only {group}", sh.repro),
        ..Options::default()
    };
    let mut cprev = vec![0u32; c.out.len()];
    let mut gprev = vec![0u32; g.out.len()];
    let mut out = GroupOut {
        group,
        tile0,
        ..GroupOut::default()
    };
    let mut cycle = 0u64;
    loop {
        bus.drive(cycle, &cprev, &gprev, &mut c.inp, &mut g.inp);
        if let Some(m) = c.step(cycle, &opts) {
            out.mismatch = Some(("pm_controller".into(), m));
        } else if let Some(m) = g.step(cycle, &opts) {
            out.mismatch = Some(("pm_photon_gatherer".into(), m));
        }
        cycle += 1;
        if out.mismatch.is_some() || bus.done() || bus.stuck.is_some() || !bus.errors.is_empty() {
            break;
        }
        cprev.copy_from_slice(&c.out);
        gprev.copy_from_slice(&g.out);
        if cycle % 65_536 == 0 && stop.load(Ordering::Relaxed) {
            out.errors.push("stopped: another group failed".into());
            break;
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
    out.errors.extend(std::mem::take(&mut bus.errors));
    out.stuck = bus.stuck.take();
    out.secs = t0.elapsed().as_secs_f64();
    Ok(out)
}

/// Run `pmsim cosim frame`.
pub fn cosim_frame(a: &FrameArgs) -> Result<ExitCode> {
    check_flags(a)?;
    let t_all = std::time::Instant::now();
    let mut scene = pm_model::scene::load_with_run_overrides(&a.scene, &a.set)
        .map_err(|e| Error::Model(e.into()))?;
    let size = a.size.as_deref().unwrap_or(DEFAULT_SIZE);
    let (w, h) = crate::study::sweep::parse_size(size)?;
    scene.set_image_size(w, h);
    let (ctrl, ctrl_seed, bins, is) =
        scene_config(&scene).context("the controller RTL (pm_controller) cannot run this frame")?;
    let tiles = ((w / 16) * (h / 16)) as usize;
    let group = a.group as usize;

    let all_groups = tiles.div_ceil(group);
    let groups: Vec<(usize, u32, usize)> = (0..all_groups)
        .filter(|&k| a.group_only.is_none_or(|g| g == k))
        .map(|k| (k, (k * group) as u32, group.min(tiles - k * group)))
        .collect();
    if groups.is_empty() {
        return Err(Error::flag(
            "--group-only",
            format!("the frame has groups 0..{all_groups}"),
        )
        .into());
    }
    // The tiles this run renders (all of them unless --group-only).
    let mut wanted = vec![false; tiles];
    for &(_, t0, n) in &groups {
        wanted[t0 as usize..t0 as usize + n]
            .iter_mut()
            .for_each(|x| *x = true);
    }
    // The golden render, recorded: its image, its photon maps and its Table 7.2 packets.
    std::fs::create_dir_all(&a.out).map_err(Error::path("creating", &a.out))?;
    let sdir = a.out.join("golden");
    std::fs::create_dir_all(&sdir).map_err(Error::path("creating", &sdir))?;
    println!(
        "cosim frame: {} at {w}x{h}, {tiles} tiles in groups of {group}; golden render first",
        a.scene.display()
    );
    let opts = pm_model::render::RenderOptions {
        record: Some(&sdir),
        ..pm_model::render::RenderOptions::new(pm_model::render::Numerics::Packet)
    };
    let (golden, _) =
        pm_model::render::driver::run_with(&scene, &opts, &pm_model::render::driver::Quiet)?;
    let rec = streams::read(&sdir).map_err(Error::from)?;
    let eye: Vec<Vec<Vec<u32>>> = rec
        .per_tile(Stream::RcCtrl)
        .into_iter()
        .map(|t| t.into_iter().map(|b| bus_words(b, eye_w())).collect())
        .collect();
    anyhow::ensure!(
        eye.len() == tiles,
        "{}: {} tiles recorded, the frame has {tiles}",
        sdir.display(),
        eye.len()
    );
    let (pg_cfg, image) = map_memory(&rec)?;
    let bvh = scene.bvh();
    let rc = pm_model::ray_caster::trace::RayCaster::new(&scene, &bvh);
    let run = scene.run();
    let mut repro = format!("pmsim cosim frame {} --size {w}x{h}", a.scene.display());
    for s in &a.set {
        repro.push_str(&format!(" --set {s}"));
    }
    repro.push_str(&format!(" --group {} --seed {}", a.group, a.seed));
    let sh = Shared {
        setup: CtrlSetup {
            ctrl,
            ctrl_seed,
            bins,
            is,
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
        watchdog: a.watchdog,
        repro,
        mutation: a.ctrl_mutation,
    };

    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .min(groups.len())
        .max(1);
    println!(
        "{} groups on {jobs} thread(s); controller and gatherer RTL in lockstep with their models",
        groups.len()
    );
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let results: Mutex<Vec<Result<GroupOut>>> = Mutex::new(Vec::new());
    let t_sim = std::time::Instant::now();
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(gi, t0, n)) = groups.get(k) else {
                    break;
                };
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let r = run_group(&sh, gi, t0, n, &stop);
                let failed = match &r {
                    Ok(o) => o.mismatch.is_some() || o.stuck.is_some() || !o.errors.is_empty(),
                    Err(_) => true,
                };
                if failed {
                    stop.store(true, Ordering::Relaxed);
                }
                if let Ok(o) = &r {
                    println!(
                        "group {gi} (tiles {t0}..{}): {} cycles, {:.1} s, {:.0} cycles/s{}",
                        t0 as usize + n,
                        o.cycles,
                        o.secs,
                        o.cycles as f64 / o.secs.max(1e-9),
                        if failed { ", FAILED" } else { "" }
                    );
                }
                results.lock().expect("results lock").push(r);
            });
        }
    });
    let sim_secs = t_sim.elapsed().as_secs_f64();
    let mut outs = Vec::new();
    for r in results.into_inner().expect("results lock") {
        outs.push(r?);
    }
    outs.sort_by_key(|o| o.group);

    // The RTL's frame, beside the golden one.
    let mut img = pm_model::image_io::Image::new(w, h);
    let mut done = vec![false; tiles];
    let tiles_x = w / 16;
    for o in &outs {
        for (k, px) in o.pixels.iter().enumerate() {
            if px.len() != 256 {
                continue;
            }
            let t = o.tile0 + k as u32;
            done[t as usize] = true;
            let (x0, y0) = ((t % tiles_x) * 16, (t / tiles_x) * 16);
            for (i, p) in px.iter().enumerate() {
                let f = |b: u16| pm_model::num::Fp16::from_bits(b).to_f32();
                img.set(
                    x0 + i as u32 % 16,
                    y0 + i as u32 / 16,
                    [f(p[0]), f(p[1]), f(p[2])],
                );
            }
        }
    }
    let mut differing = 0usize;
    for y in 0..h {
        for x in 0..w {
            if !wanted[((y / 16) * tiles_x + x / 16) as usize] {
                continue;
            }
            let (a, b) = (img.get(x, y), golden.get(x, y));
            if a.iter()
                .zip(b.iter())
                .any(|(p, q)| p.to_bits() != q.to_bits())
            {
                differing += 1;
            }
        }
    }
    let complete = done.iter().zip(&wanted).all(|(&d, &w)| d || !w);
    let identical = complete && differing == 0;
    pm_model::image_io::write_exr(&img, &a.out.join("image.exr")).map_err(pm_model::Error::from)?;
    pm_model::image_io::write_png(&img, &a.out.join("image.png")).map_err(pm_model::Error::from)?;

    let mut mismatches = 0usize;
    for o in &outs {
        if let Some((unit, m)) = &o.mismatch {
            println!("group {} ({unit}):\n{m}", o.group);
            mismatches += 1;
        }
        for e in &o.errors {
            println!("group {}: {e}", o.group);
            mismatches += 1;
        }
        if let Some(s) = &o.stuck {
            println!("group {}: {s}", o.group);
            mismatches += 1;
        }
    }
    let cycles: u64 = outs.iter().map(|o| o.cycles).sum();
    let mut act = Activity::default();
    let mut dram = DramStats::default();
    let mut pg_bytes = 0;
    let mut util: std::collections::BTreeMap<String, f64> = Default::default();
    for o in &outs {
        let x = &o.act;
        act.eye_packets += x.eye_packets;
        act.requests += x.requests;
        act.rays += x.rays;
        act.tile_ends += x.tile_ends;
        act.results += x.results;
        act.pixels += x.pixels;
        act.ctrl_req_stall += x.ctrl_req_stall;
        act.ctrl_ray_stall += x.ctrl_ray_stall;
        act.pg_fg_refused += x.pg_fg_refused;
        act.pg_req_refused += x.pg_req_refused;
        act.pg_res_stall += x.pg_res_stall;
        act.occupancy_sum += x.occupancy_sum;
        act.occupancy_max = act.occupancy_max.max(x.occupancy_max);
        act.occupancy_trace.extend(&x.occupancy_trace);
        dram.requests += o.mem.requests;
        dram.bytes += o.mem.bytes;
        pg_bytes += o.pg_bytes;
        for (name, n) in o
            .ctrl_transactions
            .iter()
            .map(|(k, v)| (format!("pm_controller {k}"), v))
            .chain(
                o.pg_transactions
                    .iter()
                    .map(|(k, v)| (format!("pm_photon_gatherer {k}"), v)),
            )
        {
            *util.entry(name).or_default() += *n as f64;
        }
    }
    for v in util.values_mut() {
        *v /= cycles.max(1) as f64;
    }
    let tile_stats: Vec<TileStat> = outs
        .iter()
        .flat_map(|o| {
            o.tile_done.iter().enumerate().map(move |(k, &c)| TileStat {
                tile: o.tile0 + k as u32,
                group: o.group,
                done_cycle: c,
            })
        })
        .collect();
    let frame_ms = cycles as f64 / (a.clock_mhz * 1e3);
    let stats = FrameStats {
        scene: a.scene.display().to_string(),
        width: w,
        height: h,
        tiles,
        group_tiles: a.group,
        groups: groups.len(),
        jobs,
        cycles,
        clock_mhz: a.clock_mhz,
        frame_ms,
        dram,
        gatherer_line_bytes: pg_bytes,
        mismatches,
        image_identical: identical,
        differing_pixels: differing,
        bus: BusCfg::default(),
        activity: act,
        utilisation: util,
        tile_stats,
        wall_seconds: t_all.elapsed().as_secs_f64(),
        lockstep_cycles_per_second: cycles as f64 / sim_secs.max(1e-9),
    };
    let sp = a.out.join("stats.json");
    let json = serde_json::to_string_pretty(&stats).context("stats.json")?;
    std::fs::write(&sp, json).map_err(Error::path("writing", &sp))?;
    println!(
        "{} rays, {} requests, {} results; DRAM {} bytes; frame time {frame_ms:.3} ms at {} MHz; \
         {:.0} cycles/s in lockstep over {jobs} thread(s); {} and {} in {}",
        stats.activity.rays,
        stats.activity.requests,
        stats.activity.results,
        stats.dram.bytes,
        a.clock_mhz,
        stats.lockstep_cycles_per_second,
        a.out.join("image.exr").display(),
        sp.display(),
        a.out.display()
    );
    if !complete {
        println!(
            "{} of the {} tiles asked for finished: the image is not complete",
            done.iter().filter(|&&d| d).count(),
            wanted.iter().filter(|&&w| w).count()
        );
    } else if differing > 0 {
        println!(
            "{differing} pixels differ from the golden render ({})",
            sdir.display()
        );
    }
    println!(
        "frame {w}x{h}: {tiles} tiles, {cycles} cycles, {mismatches} mismatches, image identical: {}",
        if identical { "yes" } else { "no" }
    );
    Ok(if identical && mismatches == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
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
