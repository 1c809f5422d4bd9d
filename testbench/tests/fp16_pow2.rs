//! `rtl/pm_fp16_pow2.sv` (the photon gatherer's exact power-of-two scaling, docs/gatherer.md
//! "Datapath") against its definition `pm_model::gatherer::datapath::pow2`: every one of the
//! 2^16 inputs (NaNs, infinities, negatives, subnormals included) for every shift the finish
//! can produce and the ends of the port's range.
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::gatherer::datapath::pow2;
use pm_model::num::Fp16;
use pm_model::sim::{Port, PortMap};
use pm_testbench::verilated::{Rtl, PM_FP16_POW2};

#[test]
fn rtl_pow2_equals_the_datapath_on_every_input() {
    let ports = PortMap::new(vec![
        Port::input("x_i", 16),
        Port::input("s_i", 10),
        Port::output("y_o", 16),
    ]);
    Rtl::check_ports(&PM_FP16_POW2, &ports).unwrap();
    let (x, s, y) = (
        ports.handle("x_i"),
        ports.handle("s_i"),
        ports.handle("y_o"),
    );
    let mut rtl = Rtl::new(&PM_FP16_POW2, false);
    let mut inp = vec![0u32; ports.in_words()];
    let mut out = vec![0u32; ports.out_words()];
    let shifts: Vec<i32> = (-70..=40)
        .chain([-512, -300, -100, 100, 300, 511])
        .collect();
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
