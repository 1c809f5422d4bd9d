//! `pmsim bench`: benchmarks (measured, never asserted). `lockstep`: the selftest top
//! (`rtl/pm_selftest_top.sv`) as RTL alone, model alone and in lockstep
//! (`pm_testbench::harness::lockstep::measure`); `gatherer`: the same for the gatherer top with
//! the real processors on a recorded tile (`pm_testbench::cosim::gatherer`); `knn`: the photon-map search
//! against kiddo (`pm_testbench::study::knn_bench`).

use anyhow::Result;
#[cfg(pm_rtl)]
use pm_model::{hw::selftest_top::SelftestTop, params::Params, sim::CycleModel};
#[cfg(pm_rtl)]
use pm_testbench::{
    harness::lockstep::{self, Stimulus},
    stim::selftest_top::SelftestStim,
    verilated::PM_SELFTEST_TOP,
};
use std::path::PathBuf;
use std::process::ExitCode;

/// What `pmsim bench` measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    Lockstep,
    Knn,
    Gatherer,
}

/// Benchmarks. `lockstep`: cycles/s of RTL alone, model alone and lockstep on the
/// selftest; `knn`: kNN gathers/s of the photon-map image search against kiddo.
#[derive(clap::Args)]
pub struct Args {
    #[arg(value_enum, default_value_t = Kind::Lockstep)]
    pub kind: Kind,
    /// Cycles per configuration for `lockstep` and `gatherer` (default 2000000).
    #[arg(long)]
    pub cycles: Option<u64>,
    /// Seed of the traffic for `lockstep` and `gatherer` (default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Scene for `knn` and `gatherer` (default scenes/cornell_box.toml).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// `gatherer`: an existing recording instead of a fresh 16x16 render of the scene.
    #[arg(long, value_name = "DIR")]
    pub streams: Option<PathBuf>,
    /// Queries for `knn` (default 50000).
    #[arg(long)]
    pub queries: Option<usize>,
}

pub fn run(a: &Args) -> Result<ExitCode> {
    // A flag of another benchmark is refused, not ignored.
    use Kind::{Gatherer, Knn, Lockstep};
    for (given, flag, kinds) in [
        (a.cycles.is_some(), "--cycles", &[Lockstep, Gatherer][..]),
        (a.seed.is_some(), "--seed", &[Lockstep, Gatherer][..]),
        (a.scene.is_some(), "--scene", &[Knn, Gatherer][..]),
        (a.streams.is_some(), "--streams", &[Gatherer][..]),
        (a.queries.is_some(), "--queries", &[Knn][..]),
    ] {
        if given && !kinds.contains(&a.kind) {
            let name = |k: &Kind| format!("{k:?}").to_lowercase();
            anyhow::bail!(
                "{flag} does not apply to `bench {}`: it is for {}",
                name(&a.kind),
                kinds.iter().map(name).collect::<Vec<_>>().join(" and ")
            );
        }
    }
    let scene = a
        .scene
        .clone()
        .unwrap_or_else(|| PathBuf::from("scenes/cornell_box.toml"));
    if a.cycles == Some(0) {
        anyhow::bail!("--cycles 0 measures nothing: give at least 1");
    }
    if a.queries == Some(0) {
        anyhow::bail!("--queries 0 measures nothing: give at least 1");
    }
    #[cfg(pm_rtl)]
    let (cycles, seed) = (a.cycles.unwrap_or(2_000_000), a.seed.unwrap_or(1));
    match a.kind {
        #[cfg(pm_rtl)]
        Kind::Lockstep => lockstep_bench(cycles, seed),
        #[cfg(pm_rtl)]
        Kind::Gatherer => pm_testbench::cosim::gatherer::bench_gatherer(
            &scene,
            a.streams.as_deref(),
            cycles,
            seed,
        )
        .map(|_| ExitCode::SUCCESS),
        #[cfg(not(pm_rtl))]
        Kind::Lockstep => Err(super::needs_verilator("bench lockstep")),
        #[cfg(not(pm_rtl))]
        Kind::Gatherer => Err(super::needs_verilator("bench gatherer")),
        Kind::Knn => knn(a, &scene),
    }
}

#[cfg(pm_rtl)]
fn lockstep_bench(cycles: u64, seed: u64) -> Result<ExitCode> {
    let params = Params::HARDWARE;
    let make_stim = move || Box::new(SelftestStim::new(&params, seed)) as Box<dyn Stimulus>;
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

fn knn(a: &Args, scene: &std::path::Path) -> Result<ExitCode> {
    let b = pm_testbench::study::knn_bench::run(scene, a.queries.unwrap_or(50_000))?;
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
