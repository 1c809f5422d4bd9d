//! Lockstep of `pm_ctrl_fg_dir` (the controller's final-gather direction unit, seed section
//! 7.3.3) against `pm_model::hw::ctrl_fg_dir::CtrlFgDir`, every output every cycle, with a
//! scoreboard against `controller::datapath::fg_direction`: random jobs, adversarial jobs
//! (poles, axes, ROM-entry and quadrant boundaries) under long consumer stalls, the port list
//! against the Verilated header, and a flipped output bit caught at its cycle. Seeds from
//! `PM_SEED` (printed).
#![cfg(pm_rtl)]

use pm_model::hw::ctrl_fg_dir::{port_map, CtrlFgDir, LATENCY};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{observe, run, Injection, Options, Outcome};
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
    let (make, last) = observe(
        move || FgDirStim::new(&ports, cfg.clone()),
        |s: &FgDirStim| (s.sent, s.received, s.wrong.clone()),
    );
    let opts = Options {
        cycles: 2_000_000,
        inject,
        repro: "cargo test --release -p pm-testbench --test ctrl_fg_dir".into(),
        ..Options::default()
    };
    let o = run(&mut m, &PM_CTRL_FG_DIR, &make, &opts).unwrap();
    let r = last.take().expect("the run built its stimulus");
    (o, r)
}

fn must_pass(o: &Outcome, counts: &(u64, u64, Vec<String>), jobs: u64) {
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert!(
        counts.2.is_empty(),
        "results differ from the datapath: {:?}",
        counts.2
    );
    assert_eq!(
        (counts.0, counts.1),
        (jobs, jobs),
        "stopped: {:?}",
        o.stopped
    );
}

#[test]
fn ports_match_the_verilated_header() {
    Rtl::check_ports(&PM_CTRL_FG_DIR, &port_map()).unwrap();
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
    for (cycle, port, bit) in [
        (400u64, "theta_o", 3usize),
        (777, "phi_o", 15),
        (90, "in_ready_o", 0),
    ] {
        let (o, _) = lockstep(
            FgDirStimCfg::new(seed(), 50),
            Some(Injection {
                cycle,
                port: port.into(),
                bit,
            }),
        );
        let mm = o.mismatch.expect("the flipped bit must be caught");
        assert_eq!(mm.cycle, cycle, "{mm}");
        assert_eq!(mm.ports.len(), 1, "{mm}");
        assert_eq!(mm.ports[0].port, port);
    }
}
