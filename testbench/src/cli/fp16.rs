//! `pmsim fp16`: binary16 vectors through the RTL unit (`rtl/pm_fp16_lanes.sv`) and the model,
//! from a Berkeley TestFloat file, exhaustively, or generated; the work is in
//! `pm_testbench::stim::fp16_lanes` (its test: `testbench/tests/fp16_lanes.rs`).

#[cfg(pm_rtl)]
use anyhow::bail;
use anyhow::Result;
#[cfg(pm_rtl)]
use pm_testbench::stim::fp16_lanes::{self, Op};
use std::path::PathBuf;
use std::process::ExitCode;

/// The unit (`pm_testbench::stim::fp16_lanes::Op`, which exists only with the RTL).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Unit {
    Add,
    Mul,
}

#[cfg(pm_rtl)]
impl From<Unit> for Op {
    fn from(u: Unit) -> Op {
        match u {
            Unit::Add => Op::Add,
            Unit::Mul => Op::Mul,
        }
    }
}

/// Run fp16 vectors through the RTL unit and the model.
#[derive(clap::Args)]
pub struct Args {
    /// The unit: add or mul.
    #[arg(value_enum)]
    pub op: Unit,
    /// A file in Berkeley TestFloat's testfloat_gen format (`a b result flags`, hex).
    pub file: Option<PathBuf>,
    /// Check all 2^32 operand pairs against SoftFloat instead of a file.
    #[arg(long, conflicts_with = "file")]
    pub exhaustive: bool,
    /// Threads for --exhaustive, 1 to 64 (default 2; refused without --exhaustive).
    #[arg(long)]
    pub threads: Option<u32>,
    /// Print N vectors in testfloat_gen's format (SoftFloat as oracle) instead of checking.
    #[arg(long, value_name = "N", conflicts_with_all = ["file", "exhaustive"])]
    pub generate: Option<u64>,
    /// Seed for --generate (default 1; refused without --generate).
    #[arg(long)]
    pub seed: Option<u64>,
}

#[cfg(not(pm_rtl))]
pub fn run(_: &Args) -> Result<ExitCode> {
    Err(super::needs_verilator("fp16"))
}

#[cfg(pm_rtl)]
pub fn run(a: &Args) -> Result<ExitCode> {
    let op = Op::from(a.op);
    if a.threads.is_some() && !a.exhaustive {
        bail!("--threads applies to --exhaustive only: drop it or add --exhaustive");
    }
    if a.seed.is_some() && a.generate.is_none() {
        bail!("--seed applies to --generate only: drop it or add --generate N");
    }
    let threads = a.threads.unwrap_or(2);
    if let Some(n) = a.generate {
        if n == 0 {
            bail!("--generate 0 writes nothing: give a count of at least 1");
        }
        let stdout = std::io::stdout();
        let mut out = std::io::BufWriter::new(stdout.lock());
        fp16_lanes::generate_to(op, n, a.seed.unwrap_or(1), &mut out)
            .and_then(|()| std::io::Write::flush(&mut out))
            .map_err(|e| anyhow::anyhow!("writing the vectors: {e}"))?;
        return Ok(ExitCode::SUCCESS);
    }
    if !(1..=64).contains(&threads) {
        bail!("--threads {threads}: give 1 to 64");
    }
    let tally = if a.exhaustive {
        eprintln!(
            "fp16 {op:?}: all 2^32 operand pairs on {} threads (RTL, model, SoftFloat)...",
            threads
        );
        fp16_lanes::exhaustive(op, threads)
    } else {
        let Some(f) = &a.file else {
            bail!("give a vector FILE (testfloat_gen format), --exhaustive or --generate N");
        };
        fp16_lanes::check_file(op, f)?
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
