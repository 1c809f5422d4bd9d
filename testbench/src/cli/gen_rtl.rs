//! `pmsim gen-rtl`: regenerate, or check, the SystemVerilog generated from the Rust definitions
//! (`pm_model::svgen`, the same as the `pm-gen-rtl` binary; CI runs its `--check`).

use anyhow::Result;
use pm_model::params::Params;
use pm_model::svgen::{self, FileState};
use std::path::PathBuf;
use std::process::ExitCode;

/// Regenerate the SystemVerilog generated from the Rust definitions (rtl/pm_pkg.sv,
/// rtl/pm_packet_loopback.sv).
#[derive(clap::Args)]
pub struct Args {
    /// Repository root (default: the one this binary was built from).
    #[arg(long)]
    pub root: Option<PathBuf>,
    /// Only check that the committed files are fresh.
    #[arg(long)]
    pub check: bool,
}

pub fn run(a: &Args) -> Result<ExitCode> {
    let root = a
        .root
        .clone()
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".."));
    let states = svgen::write_generated(&root, &Params::HARDWARE, a.check)
        .map_err(|e| anyhow::anyhow!("generating SystemVerilog: {e}"))?;
    let mut stale = 0;
    for (rel, state) in states {
        println!("{rel}: {state:?}");
        stale += (state == FileState::Stale) as usize;
    }
    Ok(if stale == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
