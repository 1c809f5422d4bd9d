//! Where a deliberate fault first shows: a clean and a faulty copy of a cycle model, driven by
//! one stimulus that sees the clean copy's outputs (as in lockstep it sees the RTL's). The
//! mutation tests (`testbench/tests/<unit>.rs`) compare the cycle this finds with the cycle the
//! lockstep run against the RTL stops at, so a checker that reports late or early fails them.
//! Not a seed concept; partners: `harness/lockstep.rs` (the run it is compared with).

use crate::harness::lockstep::Stimulus;
use pm_model::sim::CycleModel;

/// The first cycle below `limit` at which `faulty`'s outputs differ from `clean`'s, both
/// from reset under `stim`; `None` if they never do.
pub fn first_divergence(
    clean: &mut dyn CycleModel,
    faulty: &mut dyn CycleModel,
    stim: &mut dyn Stimulus,
    limit: u64,
) -> Option<u64> {
    let p = clean.ports().clone();
    let mut inp = vec![0; p.in_words()];
    let (mut oc, mut of, mut prev) = (
        vec![0; p.out_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
    );
    for cycle in 0..limit {
        stim.drive(cycle, &prev, &mut inp);
        clean.eval(&inp, &mut oc);
        faulty.eval(&inp, &mut of);
        if oc != of {
            return Some(cycle);
        }
        clean.tick(&inp);
        faulty.tick(&inp);
        std::mem::swap(&mut prev, &mut oc);
    }
    None
}
