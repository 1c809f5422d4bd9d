//! `rtl/pm_packet_loopback.sv` (generated from the packet definitions) in lockstep with
//! `pm_model::hw::packet_loopback` (stimulus `pm_testbench::stim::packet_loopback`): every bit
//! of every packet's fields, reached by struct member names in the RTL and by bit offsets in the
//! model, agrees.
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::packet_loopback::PacketLoopback;
use pm_model::params::Params;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Options, Stimulus};
use pm_testbench::stim::packet_loopback::PacketLoopbackStim;
use pm_testbench::verilated::{Rtl, PM_PACKET_LOOPBACK};

#[test]
fn packet_loopback_in_lockstep() {
    let seed = pm_model::sampling::seed_from_env(module_path!(), 1);
    let p = Params::HARDWARE;
    let mut m = PacketLoopback::new(&p);
    let make = move || Box::new(PacketLoopbackStim::new(&p, seed)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles: 50_000,
        repro: format!("PM_SEED={seed} cargo test --release --test packet_loopback"),
        ..Options::default()
    };
    let o = run(&mut m, &PM_PACKET_LOOPBACK, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, 50_000);
    Rtl::check_ports(&PM_PACKET_LOOPBACK, m.ports()).unwrap();
}
