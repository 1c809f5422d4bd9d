//! `pmsim selftest`: the selftest top (`rtl/pm_selftest_top.sv`: FIFO, fp16 units, packet
//! loopback) in lockstep with its cycle model (`pm_model::hw::selftest_top`) under the random
//! traffic of `pm_testbench::stim::selftest_top`, through the harness
//! (`pm_testbench::harness::lockstep`); its test is `testbench/tests/selftest_top.rs`.

use anyhow::Result;
#[cfg(pm_rtl)]
use pm_model::{catalog, hw::selftest_top::SelftestTop, params::Params, sim::CycleModel};
#[cfg(pm_rtl)]
use pm_testbench::{
    error::Error,
    harness::lockstep::{self, Injection, Options, Stimulus, VcdMode},
    harness::repro::CommandLine,
    stim::selftest_top::SelftestStim,
    verilated::{PM_SELFTEST_TOP, VERILATOR_VERSION},
};
use std::path::PathBuf;
use std::process::ExitCode;

/// Run the FIFO, fp16 units and packet loopback RTL in lockstep with their models.
#[derive(clap::Args)]
pub struct Args {
    /// Cycles to run.
    #[arg(long, default_value_t = 200_000)]
    pub cycles: u64,
    /// Seed of the random traffic.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write DIR/rtl.vcd and DIR/model.vcd.
    #[arg(long, value_name = "DIR")]
    pub vcd: Option<PathBuf>,
    /// With --vcd: record only the last N cycles before a mismatch (nothing if none).
    #[arg(long, value_name = "N", requires = "vcd")]
    pub vcd_window: Option<u64>,
    /// Flip one bit of a model output to prove the checker: CYCLE:PORT:BIT.
    #[arg(long, value_name = "CYCLE:PORT:BIT")]
    pub inject_flip: Option<String>,
    /// Transactions listed in a mismatch report.
    #[arg(long, default_value_t = 16)]
    pub history: usize,
}

#[cfg(not(pm_rtl))]
pub fn run(_: &Args) -> Result<ExitCode> {
    Err(super::needs_verilator("selftest"))
}

#[cfg(pm_rtl)]
pub fn run(a: &Args) -> Result<ExitCode> {
    let (cycles, seed) = (a.cycles, a.seed);
    let params = Params::HARDWARE;
    let model = SelftestTop::new(&params);
    if a.vcd_window == Some(0) {
        return Err(
            Error::flag("--vcd-window", "0 cycles records nothing: give at least 1").into(),
        );
    }
    if cycles == 0 {
        return Err(Error::flag("--cycles", "0 cycles is no work: give at least 1").into());
    }
    let inject = a.inject_flip.as_deref().map(Injection::parse).transpose()?;
    if let Some(i) = &inject {
        lockstep::check_injection(model.ports(), i)?;
        if i.cycle >= cycles {
            return Err(Error::flag(
                "--inject-flip",
                format!(
                    "cycle {} is past the run's last cycle {} (--cycles {cycles})",
                    i.cycle,
                    cycles - 1
                ),
            )
            .into());
        }
    }
    // The folder is checked before the run, so that a mismatch's window can be written.
    if let Some(d) = &a.vcd {
        pm_testbench::harness::vcd::check_dir(d)?;
    }
    let vcd_mode = match (&a.vcd, a.vcd_window) {
        (None, _) => VcdMode::Off,
        (Some(d), None) => VcdMode::Full(d.clone()),
        (Some(d), Some(n)) => VcdMode::Window(d.clone(), n),
    };
    let repro = CommandLine::pmsim(&["selftest"])
        .opt("--cycles", cycles)
        .opt("--seed", seed)
        .opt_some("--inject-flip", a.inject_flip.as_deref())
        .opt_ne("--history", a.history, 16)
        .to_string();
    let make = move || Box::new(SelftestStim::new(&params, seed)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles,
        history: a.history,
        vcd: vcd_mode,
        inject,
        repro: repro.clone(),
        ..Options::default()
    };
    println!(
        "selftest: pm_selftest_top (FIFO {} slots -> fp16 add/mul, loopback of {} packets), {cycles} cycles, seed {seed}, {VERILATOR_VERSION}",
        pm_model::params::QUEUE_SLOTS,
        catalog::packets(&params).len()
    );
    let t = std::time::Instant::now();
    let mut model = model;
    let o = lockstep::run(&mut model, &PM_SELFTEST_TOP, &make, &opts)?;
    let secs = t.elapsed().as_secs_f64();
    if let Some(m) = &o.mismatch {
        // The report before anything about files, which may have failed.
        println!("{m}");
    }
    for f in &o.files {
        println!("wrote {}", f.display());
    }
    if let Some(e) = &o.vcd_error {
        eprintln!("pmsim: error: the waveforms could not be written: {e}");
    }
    for (port, n) in &o.transactions {
        println!("  {port}: {n} transactions");
    }
    if opts.inject.is_some() && !o.injected {
        eprintln!(
            "warning: --inject-flip: the run ended at cycle {} before the injection's cycle",
            o.cycles
        );
    }
    match &o.mismatch {
        None => {
            println!(
                "selftest passed: {} cycles in lockstep, 0 mismatches ({:.2} M cycles/s)",
                o.cycles,
                o.cycles as f64 / secs / 1e6
            );
            Ok(ExitCode::SUCCESS)
        }
        Some(m) => {
            println!(
                "selftest FAILED at cycle {} (1 mismatch; the run stops at the first)",
                m.cycle
            );
            if matches!(opts.vcd, VcdMode::Off) {
                println!("  waveforms: {repro} --vcd out/selftest-vcd --vcd-window 200");
            }
            Ok(ExitCode::from(1))
        }
    }
}
