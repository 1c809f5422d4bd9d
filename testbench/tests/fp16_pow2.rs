//! `rtl/pm_fp16_pow2.sv` (the photon gatherer's exact power-of-two scaling, docs/gatherer.md
//! "Datapath") against its definition `pm_model::gatherer::datapath::pow2`: every one of the
//! 2^16 inputs (NaNs, infinities, negatives, subnormals included) for every shift the finish
//! can produce and the ends of the port's range.
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::gatherer::datapath::pow2;
use pm_model::hw::fp16_pow2::{Fp16Pow2, Fp16Pow2Ports};
use pm_model::num::Fp16;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Options, Stimulus};
use pm_testbench::stim::fp16_pow2::{shifts, Pow2Sweep};
use pm_testbench::verilated::{Rtl, PM_FP16_POW2};

#[test]
fn rtl_pow2_equals_the_datapath_on_every_input() {
    let p = Fp16Pow2Ports::new();
    let ports = &p.map;
    Rtl::check_ports(&PM_FP16_POW2, ports).unwrap();
    let (x, s, y) = (p.x_i, p.s_i, p.y_o);
    let mut rtl = Rtl::new(&PM_FP16_POW2, false);
    let mut inp = vec![0u32; ports.in_words()];
    let mut out = vec![0u32; ports.out_words()];
    let shifts = shifts();
    let mut bad = 0u64;
    for &sh in &shifts {
        s.set(&mut inp, (sh as u64) & 0x3ff);
        for bits in 0..=u16::MAX {
            x.set(&mut inp, bits.into());
            rtl.eval(&inp, &mut out);
            let got = y.get(&out) as u16;
            let want = pow2(Fp16::from_bits(bits), sh).to_bits();
            if got != want {
                if bad < 10 {
                    eprintln!("pow2({bits:04x}, {sh}): RTL {got:04x}, model {want:04x}");
                }
                bad += 1;
            }
        }
    }
    assert_eq!(bad, 0, "{bad} differences");
}

/// The same sweep through the lockstep harness against the cycle model.
#[test]
fn pow2_in_lockstep_with_its_cycle_model() {
    let mut m = Fp16Pow2::default();
    let cycles = Pow2Sweep::new(shifts()).cycles();
    let make = || Box::new(Pow2Sweep::new(shifts())) as Box<dyn Stimulus>;
    let opts = Options {
        cycles,
        repro: "cargo test --release --test fp16_pow2".into(),
        ..Options::default()
    };
    let o = run(&mut m, &PM_FP16_POW2, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, cycles);
    assert_eq!(m.ports().ports().len(), 3);
}
