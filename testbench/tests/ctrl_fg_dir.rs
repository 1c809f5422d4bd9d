//! Lockstep of `pm_ctrl_fg_dir` (the controller's final-gather direction unit, seed section
//! 7.3.3) against `pm_model::hw::ctrl_fg_dir::CtrlFgDir`, every output every cycle, with a
//! scoreboard against `controller::datapath::fg_direction`: random jobs, adversarial jobs
//! (poles, axes, ROM-entry and quadrant boundaries) under long consumer stalls, the port list
//! against the Verilated header, and a flipped output bit caught at its cycle. Seeds from
//! `PM_SEED` (printed).
#![cfg(pm_rtl)]

#[path = "common/ctrl.rs"]
mod ctrl;

use pm_model::hw::ctrl_fg_dir::{CtrlFgDir, FgDirPorts, LATENCY};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{Injection, Outcome};
use pm_testbench::stim::common::ReadyPattern;
use pm_testbench::stim::ctrl_fg_dir::{FgDirStim, FgDirStimCfg};
use pm_testbench::verilated::{Rtl, PM_CTRL_FG_DIR};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

/// Runs the lockstep and returns the outcome with the stimulus's final counts
/// (sent, received, wrong results).
fn lockstep(cfg: FgDirStimCfg, inject: Option<Injection>) -> (Outcome, (u64, u64, Vec<String>)) {
    let mut m = CtrlFgDir::new();
    let ports = m.ports().clone();
    // The stimulus reports its counts when the harness drops it.
    ctrl::lockstep(
        &mut m,
        &PM_CTRL_FG_DIR,
        &ctrl::options("ctrl_fg_dir", 2_000_000, inject),
        move || FgDirStim::new(&ports, cfg.clone()),
        |s: &FgDirStim| (s.sent, s.received, s.wrong.clone()),
    )
}

fn must_pass(o: &Outcome, counts: &(u64, u64, Vec<String>), jobs: u64) {
    ctrl::no_mismatch(o, &counts.2, "results differ from the datapath");
    assert_eq!(
        (counts.0, counts.1),
        (jobs, jobs),
        "stopped: {:?}",
        o.stopped
    );
}

#[test]
fn ports_match_the_verilated_header() {
    Rtl::check_ports(&PM_CTRL_FG_DIR, &FgDirPorts::new().map).unwrap();
}

#[test]
fn random_directions_in_lockstep() {
    let s = seed();
    println!("seed {s}");
    let cfg = FgDirStimCfg::new(s, 3000);
    let (o, c) = lockstep(cfg, None);
    must_pass(&o, &c, 3000);
    // One job at a time: at least the latency per job.
    assert!(o.cycles >= 3000 * LATENCY, "{} cycles", o.cycles);
}

#[test]
fn adversarial_directions_under_stalls() {
    let s = seed();
    let mut cfg = FgDirStimCfg::new(s ^ 0xad, 2000);
    cfg.adversarial = true;
    cfg.rate = 256;
    cfg.drain = ReadyPattern::new(5000, 6);
    let (o, c) = lockstep(cfg, None);
    must_pass(&o, &c, 2000);
}

#[test]
fn a_flipped_output_bit_is_caught_at_its_cycle() {
    ctrl::flips_are_caught_at_their_cycles(
        &[
            (400, "theta_o", 3),
            (777, "phi_o", 15),
            (90, "in_ready_o", 0),
        ],
        |inject| {
            let (o, _) = lockstep(FgDirStimCfg::new(seed(), 50), Some(inject));
            o
        },
    );
}
