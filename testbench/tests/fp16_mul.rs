//! `rtl/pm_fp16_mul.sv` in lockstep with `pm_model::hw::fp16_mul` (its function
//! `Fp16::mul`; stimulus `pm_testbench::stim::fp16_mul`), every cycle a new operand pair with
//! specials. The exhaustive check against SoftFloat runs through `pm_fp16_lanes`
//! (`tests/fp16_lanes.rs`).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::fp16_mul::Fp16Mul;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Options, Stimulus};
use pm_testbench::stim::fp16_mul::fp16_mul_stim;
use pm_testbench::verilated::{Rtl, PM_FP16_MUL};

#[test]
fn fp16_mul_in_lockstep() {
    let seed = pm_model::sampling::seed_from_env(module_path!(), 1);
    let mut m = Fp16Mul::default();
    let make = move || Box::new(fp16_mul_stim(seed)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles: 200_000,
        repro: format!("PM_SEED={seed} cargo test --release --test fp16_mul"),
        ..Options::default()
    };
    let o = run(&mut m, &PM_FP16_MUL, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, 200_000);
    Rtl::check_ports(&PM_FP16_MUL, m.ports()).unwrap();
}
