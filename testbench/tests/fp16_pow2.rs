//! `rtl/pm_fp16_pow2.sv` (the photon gatherer's exact power-of-two scaling, docs/gatherer.md
//! "Datapath") against its cycle model `pm_model::hw::fp16_pow2::Fp16Pow2` (whose definition
//! is `datapath::pow2`): every one of the 2^16 inputs (NaNs, infinities, negatives, subnormals
//! included) for every shift the finish can produce and the ends of the port's range, through
//! the model's own port map.

use pm_model::hw::fp16_pow2::Fp16Pow2;
use pm_model::sim::CycleModel;
use pm_testbench::verilated::{Rtl, FP16_POW2};

#[test]
fn rtl_pow2_equals_the_datapath_on_every_input() {
    let mut m = Fp16Pow2::new();
    let ports = m.ports().clone();
    Rtl::check_ports(&FP16_POW2, &ports).unwrap();
    let p = m.p.clone();
    let mut rtl = Rtl::new(&FP16_POW2, false);
    let mut inp = vec![0u32; ports.in_words()];
    let mut out_r = vec![0u32; ports.out_words()];
    let mut out_m = vec![0u32; ports.out_words()];
    let shifts: Vec<i32> = (-70..=40)
        .chain([-512, -300, -100, 100, 300, 511])
        .collect();
    let mut bad = 0u64;
    for &sh in &shifts {
        p.s_i.set(&mut inp, (sh as u64) & 0x3ff);
        for bits in 0..=u16::MAX {
            p.x_i.set(&mut inp, bits.into());
            rtl.eval(&inp, &mut out_r);
            m.eval(&inp, &mut out_m);
            if out_r != out_m {
                if bad < 10 {
                    eprintln!(
                        "pow2({bits:04x}, {sh}): RTL {:04x}, model {:04x}",
                        p.y_o.get(&out_r),
                        p.y_o.get(&out_m)
                    );
                }
                bad += 1;
            }
        }
    }
    assert_eq!(bad, 0, "{bad} differences");
}
