//! `pmsim`: the one command-line tool of the photon-mapping accelerator model. Each subcommand
//! is a file of `cli/` with its arguments and its `run`; this file only dispatches.

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cli;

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

/// The subcommands; each one's help text is the doc comment of its `Args`.
#[derive(Subcommand)]
enum Cmd {
    Packets(cli::packets::Args),
    Enums(cli::enums::Args),
    Selftest(cli::selftest::Args),
    Fp16(cli::fp16::Args),
    Cosim(cli::cosim::Args),
    Merge(cli::merge::Args),
    Scaling(cli::scaling::Args),
    Bench(cli::bench::Args),
    Render(cli::render::Args),
    Reference(cli::reference::Args),
    Compare(cli::compare::Args),
    Sweep(cli::sweep::Args),
    Chart(cli::chart::Args),
    Bandwidth(cli::bandwidth::Args),
    GenRtl(cli::gen_rtl::Args),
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
    match &cli.cmd {
        Cmd::Packets(a) => cli::packets::run(a),
        Cmd::Enums(a) => cli::enums::run(a),
        Cmd::Selftest(a) => cli::selftest::run(a),
        Cmd::Fp16(a) => cli::fp16::run(a),
        Cmd::Cosim(a) => cli::cosim::run(a),
        Cmd::Merge(a) => cli::merge::run(a),
        Cmd::Scaling(a) => cli::scaling::run(a),
        Cmd::Bench(a) => cli::bench::run(a),
        Cmd::Render(a) => cli::render::run(a),
        Cmd::Reference(a) => cli::reference::run(a),
        Cmd::Compare(a) => cli::compare::run(a),
        Cmd::Sweep(a) => cli::sweep::run(a),
        Cmd::Chart(a) => cli::chart::run(a),
        Cmd::Bandwidth(a) => cli::bandwidth::run(a),
        Cmd::GenRtl(a) => cli::gen_rtl::run(a),
    }
}
