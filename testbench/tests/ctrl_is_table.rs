//! Lockstep of `pm_ctrl_is_table` (the controller's combined importance-sampling table, seed
//! section 7.3.3) against `pm_model::hw::ctrl_is_table::CtrlIsTable`, every output every
//! cycle, with a scoreboard against `controller::datapath::{HwTable, w_ic}`: random tables,
//! adversarial tables (empty, one hot, NaN / inf / negative / subnormal / 65504 cells, loads
//! racing samples) under consumer stalls, the port list against the Verilated header, and a
//! flipped output bit caught at its cycle. Seeds from `PM_SEED` (printed).
#![cfg(pm_rtl)]

#[path = "common/ctrl.rs"]
mod ctrl;

use pm_model::controller::datapath::CtrlConfig;
use pm_model::hw::ctrl_is_table::{CtrlIsTable, IsTablePorts};
use pm_model::params::Params;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{Injection, Outcome};
use pm_testbench::stim::common::ReadyPattern;
use pm_testbench::stim::ctrl_is_table::{IsTableStim, IsTableStimCfg};
use pm_testbench::verilated::{Rtl, PM_CTRL_IS_TABLE};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn cfg() -> CtrlConfig {
    CtrlConfig::new(0.05, 0.1, 2.0, 0.1, 64, &Params::HARDWARE).unwrap()
}

type Counts = (u64, u64, Vec<String>);

fn lockstep(c: IsTableStimCfg, inject: Option<Injection>) -> (Outcome, Counts) {
    let p = Params::HARDWARE;
    let mut m = CtrlIsTable::new(&p);
    let ports = m.ports().clone();
    ctrl::lockstep(
        &mut m,
        &PM_CTRL_IS_TABLE,
        &ctrl::options("ctrl_is_table", 2_000_000, inject),
        move || IsTableStim::new(&ports, p.c_j(), c.clone()),
        |s: &IsTableStim| (s.samples_sent, s.received, s.wrong.clone()),
    )
}

fn must_pass(o: &Outcome, c: &Counts, min_samples: u64) {
    ctrl::no_mismatch(o, &c.2, "answers differ from the datapath");
    assert_eq!(c.0, c.1, "stopped: {:?}", o.stopped);
    assert!(c.1 >= min_samples, "{} samples", c.1);
    assert!(o
        .stopped
        .as_deref()
        .is_some_and(|s| s.contains("answered") && !s.contains("watchdog")));
}

#[test]
fn ports_match_the_verilated_header() {
    Rtl::check_ports(&PM_CTRL_IS_TABLE, &IsTablePorts::new(&Params::HARDWARE).map).unwrap();
}

#[test]
fn random_tables_in_lockstep() {
    let s = seed();
    println!("seed {s}");
    let (o, c) = lockstep(IsTableStimCfg::new(s, 400, cfg()), None);
    must_pass(&o, &c, 400 * 6);
}

#[test]
fn adversarial_tables_under_stalls() {
    let s = seed();
    let mut c = IsTableStimCfg::new(s ^ 0x15, 600, cfg());
    c.adversarial = true;
    c.drain = ReadyPattern::new(3000, 6);
    let (o, n) = lockstep(c, None);
    must_pass(&o, &n, 600);
}

#[test]
fn a_flipped_output_bit_is_caught_at_its_cycle() {
    ctrl::flips_are_caught_at_their_cycles(
        &[
            (700, "w_ic_o", 9),
            (901, "cell_o", 2),
            (50, "load_ready_o", 0),
        ],
        |inject| {
            let (o, _) = lockstep(IsTableStimCfg::new(seed(), 20, cfg()), Some(inject));
            o
        },
    );
}
