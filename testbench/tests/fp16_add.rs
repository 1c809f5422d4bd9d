//! `rtl/pm_fp16_add.sv` in lockstep with `pm_model::hw::fp16_add` (its function
//! `Fp16::add`; stimulus `pm_testbench::stim::fp16_add`), every cycle a new operand pair with
//! specials. The exhaustive check against SoftFloat runs through `pm_fp16_lanes`
//! (`tests/fp16_lanes.rs`).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::fp16_add::Fp16Add;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Options, Stimulus};
use pm_testbench::stim::fp16_add::Fp16PairStim;
use pm_testbench::verilated::{Rtl, PM_FP16_ADD};

#[test]
fn fp16_add_in_lockstep() {
    let seed = pm_model::sampling::seed_from_env(module_path!(), 1);
    let mut m = Fp16Add::default();
    let make = move || Box::new(Fp16PairStim::add(seed)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles: 200_000,
        repro: format!("PM_SEED={seed} cargo test --release --test fp16_add"),
        ..Options::default()
    };
    let o = run(&mut m, &PM_FP16_ADD, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, 200_000);
    Rtl::check_ports(&PM_FP16_ADD, m.ports()).unwrap();
}
