//! `pmsim cosim controller`: the controller top (`pm_controller`, seed section 7.3.3; stage 3
//! of issue 12: irradiance caching and importance sampling on or off, as the scene says) in lockstep with its cycle model on the
//! recorded tiles of a render (docs/streams.md): the Table 7.2 packets (`rc_to_ctrl`) in, the
//! recorded Table 7.6 results (`pg_to_ctrl`) returned as answers out of order after random
//! delays (seeded), and every output checked three ways: against the cycle model every cycle,
//! against the golden flow's expectations (`stim::controller`), which are first checked
//! against the recording (`ctrl_to_pg`, `ctrl_to_rc`) and, when this command renders the
//! streams itself, the finished pixels against the golden render's image bit for bit.

use crate::cosim::recorded::Recorded;
use crate::error::Error;
use crate::harness::lockstep::{self, Options, Stimulus};
use crate::harness::repro::CommandLine;
use crate::stim::controller::{
    check_against_recording, recorded_tiles, scene_config, ControllerStim, ControllerStimCfg,
};
use crate::stim::ctrl_tile_store::read_recording;
use crate::verilated::PM_CONTROLLER;
use anyhow::{Context, Result};
use pm_model::hw::controller::{Controller, ControllerMutation};
use pm_model::render::streams;
use pm_model::sim::CycleModel;
use std::cell::RefCell;
use std::path::PathBuf;
use std::process::ExitCode;
use std::rc::Rc;

/// What `pmsim cosim controller` was given.
#[derive(Clone, Debug)]
pub struct CosimArgs {
    /// The scene, its recording, seed, waves, watchdog and injection.
    pub rec: Recorded,
    /// A deliberate fault in the cycle model (`--mutate-controller`), to prove the checker.
    pub mutation: Option<ControllerMutation>,
}

impl CosimArgs {
    /// The command that repeats this run (the mismatch report's repro line).
    pub fn command_line(&self) -> CommandLine {
        self.rec.command_line("controller", |c| {
            c.opt_some("--mutate-controller", self.mutation.map(mutation_name))
        })
    }
}

/// The `--mutate-controller` names of the model's faults.
pub const MUTATIONS: &[(&str, ControllerMutation)] = &[
    ("wacc-bit", ControllerMutation::WaccBit),
    ("hash-dim", ControllerMutation::HashDim),
    ("cell-pick", ControllerMutation::CellPick),
    ("drop-link", ControllerMutation::DropLink),
    ("link-weight-bit", ControllerMutation::LinkWeightBit),
];

/// The fault named `s` (`--mutate-controller`).
pub fn parse_mutation(s: &str) -> Result<ControllerMutation, Error> {
    MUTATIONS
        .iter()
        .find(|(n, _)| *n == s)
        .map(|&(_, m)| m)
        .ok_or_else(|| {
            let names: Vec<&str> = MUTATIONS.iter().map(|(n, _)| *n).collect();
            Error::flag(
                "--mutate-controller",
                format!("`{s}` is not a fault; give one of {}", names.join(", ")),
            )
        })
}

/// The `--mutate-controller` name of `m`.
pub fn mutation_name(m: ControllerMutation) -> &'static str {
    MUTATIONS
        .iter()
        .find(|(_, x)| *x == m)
        .map_or("?", |(n, _)| n)
}

fn check_flags(a: &CosimArgs) -> Result<()> {
    if a.rec.tiles == Some(0) {
        return Err(Error::flag("--tiles", "0 tiles is no work: give at least 1").into());
    }
    if a.rec.watchdog == 0 {
        return Err(Error::flag("--watchdog", "0 cycles stops every run at once").into());
    }
    if a.rec.streams.is_some() && a.rec.size.is_some() {
        return Err(Error::flag(
            "--size",
            "is the size of the render that records the streams, and --streams replays an \
             existing recording: drop one",
        )
        .into());
    }
    Ok(())
}

/// Counters the stimulus leaves behind.
#[derive(Clone, Debug, Default)]
struct Counts {
    tiles: usize,
    reqs: u64,
    rays: u64,
    results: u64,
    wrong: Vec<String>,
    tile_end: Vec<u64>,
}

pub fn cosim_controller(a: &CosimArgs) -> Result<ExitCode> {
    check_flags(a)?;
    let opts = Options {
        cycles: u64::MAX,
        ..a.rec.options("controller", &a.command_line())?
    };
    // The scene fixes the controller's configuration (N_FG, seed, bins); with --streams its
    // [run] (and --set) must be the recording's.
    let mut scene = pm_model::scene::load_with_run_overrides(&a.rec.scene, &a.rec.set)
        .map_err(|e| Error::Model(e.into()))?;
    let size = a.rec.size.as_deref().unwrap_or("32x32");
    if a.rec.streams.is_none() {
        let (w, h) = crate::study::sweep::parse_size(size)?;
        scene.set_image_size(w, h);
    }
    // Refused before any rendering.
    scene_config(&scene).context("pm_controller (stage 3)")?;
    let (dir, img) = match &a.rec.streams {
        Some(d) => {
            let rec = streams::read(d).map_err(Error::from)?;
            if rec.params != pm_model::params::Params::HARDWARE {
                anyhow::bail!(
                    "{}: the RTL is generated for the 4 x 8 energy table",
                    d.join("manifest.json").display()
                );
            }
            (d.clone(), None)
        }
        None => {
            let d = PathBuf::from("out/cosim/controller/streams");
            std::fs::create_dir_all(&d).map_err(Error::path("creating", &d))?;
            let opts = pm_model::render::RenderOptions {
                record: Some(&d),
                ..pm_model::render::RenderOptions::new(pm_model::render::Numerics::Packet)
            };
            let (img, _) = pm_model::render::driver::run_with(
                &scene,
                &opts,
                &pm_model::render::driver::Quiet,
            )?;
            (d, Some(img))
        }
    };
    let rec = read_recording(&dir)?;
    let all = rec.tiles.keys().max().map_or(0, |&t| t as usize + 1);
    let n = match a.rec.tiles {
        Some(n) if n > all => {
            return Err(Error::flag(
                "--tiles",
                format!("{n}: {} has only {all} tiles", dir.display()),
            )
            .into())
        }
        Some(n) => n,
        None => all,
    };
    let tiles = recorded_tiles(&rec, n as u32).with_context(|| dir.display().to_string())?;
    let mut c = ControllerStimCfg::replaying(a.rec.seed, &scene, &rec)?;
    c.watchdog = a.rec.watchdog;
    let probe = ControllerStim::new(&Controller::new().ports().clone(), c.clone(), &tiles);
    let tiles_x = scene.camera().width.div_ceil(16);
    let mut bad = Vec::new();
    for (k, x) in probe.expectations().iter().enumerate() {
        let k = k as u32;
        let (x0, y0) = ((k % tiles_x) * 16, (k / tiles_x) * 16);
        let d = match &img {
            Some(img) => check_against_recording(x, &rec, k, &|xo, yo| img.get(x0 + xo, y0 + yo)),
            None => check_against_recording(x, &rec, k, &|_, _| [f32::NAN; 3])
                .into_iter()
                .filter(|s| !s.contains("golden image"))
                .collect(),
        };
        bad.extend(d);
    }
    let (reqs, rays): (usize, usize) = probe
        .expectations()
        .iter()
        .fold((0, 0), |s, x| (s.0 + x.reqs.len(), s.1 + x.rays.len()));
    println!(
        "cosim controller: {n} tiles, {reqs} requests, {rays} rays from {}; N_FG {}, {} bins, \
         caustic map {}, irradiance caching {}, importance sampling {}; golden image: {}",
        dir.display(),
        c.ctrl.n_fg,
        c.bins * c.bins,
        rec.caustic,
        c.ic,
        c.is,
        if img.is_some() {
            "checked"
        } else {
            "not available with --streams (pixels checked against the recorded results' exact sums)"
        }
    );
    if !bad.is_empty() {
        for d in &bad {
            println!("recording: {d}");
        }
        println!("{n} tiles, 0 cycles, {} mismatches", bad.len());
        return Ok(ExitCode::FAILURE);
    }
    drop(probe);
    let counts = Rc::new(RefCell::new(Counts::default()));
    struct Report(ControllerStim, Rc<RefCell<Counts>>);
    impl Stimulus for Report {
        fn drive(&mut self, cy: u64, p: &[u32], i: &mut [u32]) {
            self.0.drive(cy, p, i);
            let s = &self.0;
            let mut c = self.1.borrow_mut();
            c.tiles = s.tiles_done;
            c.reqs = s.reqs;
            c.rays = s.rays;
            c.results = s.results;
            if c.wrong.len() != s.wrong.len() {
                c.wrong = s.wrong.clone();
            }
            if c.tile_end.len() != s.tile_end.len() {
                c.tile_end = s.tile_end.clone();
            }
        }
        fn finished(&self) -> Option<String> {
            self.0.finished()
        }
        fn tile(&self) -> Option<u64> {
            self.0.tile()
        }
    }
    let ports = Controller::new().ports().clone();
    let (c2, t2, k2) = (c.clone(), tiles, counts.clone());
    let make = move || {
        Box::new(Report(
            ControllerStim::new(&ports, c2.clone(), &t2),
            k2.clone(),
        )) as Box<dyn Stimulus>
    };
    let mutation = a.mutation;
    let fresh = move || {
        let mut m = Controller::new();
        m.mutation = mutation;
        m
    };
    let t0 = std::time::Instant::now();
    // Serial lockstep: the controller's runs are short (about 10^5 cycles), and the threaded
    // runner's fast path ran on past a mismatch of a faulty model until memory ran out.
    let o = lockstep::run(&mut fresh(), &PM_CONTROLLER, &make, &opts)?;
    let secs = t0.elapsed().as_secs_f64();
    let k = counts.borrow();
    let mut prev = 0;
    for (t, &end) in k.tile_end.iter().enumerate() {
        println!("tile {t}: finished at cycle {end} ({} cycles)", end - prev);
        prev = end;
    }
    if let Some(mm) = &o.mismatch {
        println!("{mm}");
    }
    for f in &o.files {
        println!("waveform: {}", f.display());
    }
    if let Some(e) = &o.vcd_error {
        eprintln!("pmsim: error: the waveforms could not be written: {e}");
    }
    if a.rec.inject.is_some() && !o.injected && o.mismatch.is_none() {
        eprintln!("warning: --inject-flip: the run ended before the injection's cycle");
    }
    for w in &k.wrong {
        println!("scoreboard: {w}");
    }
    if let Some(s) = &o.stopped {
        println!("stopped: {s}");
    }
    println!(
        "{} requests, {} rays, {} results; {:.0} cycles/s in lockstep",
        k.reqs,
        k.rays,
        k.results,
        o.cycles as f64 / secs.max(1e-9)
    );
    let mismatches = o.mismatch.is_some() as usize + k.wrong.len();
    println!(
        "{} tiles, {} cycles, {mismatches} mismatches",
        k.tiles, o.cycles
    );
    Ok(if mismatches == 0 && k.tiles == n {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
