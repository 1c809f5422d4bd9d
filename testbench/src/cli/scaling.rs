//! `pmsim scaling`: cycles per request of a unit against its parallelism. `gatherer`: the photon
//! gatherer's cycle model alone (`pm_model::hw::photon_gatherer`) on one recorded tile, for each
//! number of processors and memory bandwidth, run by `pm_testbench::cosim::gatherer_scaling`
//! (docs/gatherer.md, "Scaling").

use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// The unit whose scaling is measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Unit {
    Gatherer,
}

/// Cycles per request of a unit against its parallelism. `gatherer`: the photon gatherer's
/// cycle model alone on one recorded tile, for each number of processors and memory
/// bandwidth, with the memory and compute floors; writes DIR/scaling.csv and
/// DIR/scaling.png and prints a markdown table.
#[derive(clap::Args)]
pub struct Args {
    #[arg(value_enum)]
    pub unit: Unit,
    /// The scene to render (with --record) for its streams.
    pub scene: PathBuf,
    /// Use an existing recording instead of rendering.
    #[arg(long, value_name = "DIR")]
    pub streams: Option<PathBuf>,
    /// Image size of the render (16x16 is one tile).
    #[arg(long, default_value = "16x16")]
    pub size: String,
    /// Override a [run] key of the render that records the streams (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output directory.
    #[arg(long, default_value = "out/scaling")]
    pub out: PathBuf,
    /// Numbers of photon processors (1 to 16).
    #[arg(long, default_value = "1,2,4,8,16")]
    pub processors: String,
    /// Memory bandwidths in bytes per cycle.
    #[arg(long, default_value = "16,32,64")]
    pub bandwidths: String,
    /// At most N final gathers and N controller requests of the tile.
    #[arg(long, value_name = "N")]
    pub max_requests: Option<usize>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

#[cfg(not(pm_rtl))]
pub fn run(_: &Args) -> Result<ExitCode> {
    Err(super::needs_verilator("scaling"))
}

#[cfg(pm_rtl)]
pub fn run(a: &Args) -> Result<ExitCode> {
    use pm_testbench::cosim::gatherer_scaling::{parse_list, scaling, ScalingArgs};
    match a.unit {
        Unit::Gatherer => scaling(&ScalingArgs {
            scene: a.scene.clone(),
            streams: a.streams.clone(),
            size: a.size.clone(),
            set: a.set.clone(),
            out: a.out.clone(),
            processors: parse_list(&a.processors, "--processors")?
                .into_iter()
                .map(|v| v as usize)
                .collect(),
            bandwidths: parse_list(&a.bandwidths, "--bandwidths")?,
            max_requests: a.max_requests,
            seed: a.seed,
        })
        .map(|_| ExitCode::SUCCESS),
    }
}
