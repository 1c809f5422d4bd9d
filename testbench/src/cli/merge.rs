//! `pmsim merge`: the shards of a `pmsim cosim frame --shard I/N` put together
//! (`pm_testbench::cosim::frame::part::merge`, docs/frame.md "Shards").

use anyhow::Result;
use std::path::PathBuf;
use std::process::ExitCode;

/// Put the partial frames of `pmsim cosim frame --shard I/N --out DIR` runs together: checks
/// that they are of one frame and that every tile group is present exactly once, then writes
/// OUT/image.exr, image.png and stats.json (the same bits and figures as one run) and ends with
/// the frame's last line.
#[derive(clap::Args)]
pub struct Args {
    /// The shards' output folders (each with part.json and golden.exr).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where the merged frame goes.
    #[arg(long, value_name = "DIR", default_value = "out/cosim/frame-merged")]
    pub out: PathBuf,
}

#[cfg(not(pm_rtl))]
pub fn run(_: &Args) -> Result<ExitCode> {
    Err(super::needs_verilator("merge"))
}

#[cfg(pm_rtl)]
pub fn run(a: &Args) -> Result<ExitCode> {
    pm_testbench::cosim::frame::part::merge(&a.dirs, &a.out)
}
