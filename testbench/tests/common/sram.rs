//! What the lockstep tests of the two SRAM primitives share (`sram_1r1w.rs`, `sram_1rw.rs`,
//! each including this file with `#[path = "common/sram.rs"] mod sram;`): the clean run and
//! its coverage, the mutated model caught at the first cycle it differs from the faithful one,
//! and an out-of-range access stopped by the RTL's assertion in its cycle.
#![allow(dead_code)]

use pm_model::sim::{CycleModel, PortMap};
use pm_testbench::harness::diverge::first_divergence;
use pm_testbench::harness::lockstep::{run, Options, Stimulus};
use pm_testbench::stim::sram_1r1w::Coverage;
use pm_testbench::verilated::TopFns;

/// Cycles of every run.
pub const CYCLES: u64 = 200_000;

/// The repro line of test `test` with `seed`.
pub fn repro(test: &str, seed: u64) -> String {
    format!("PM_SEED={seed} cargo test --release -p pm-testbench --test {test}")
}

/// `m` runs [`CYCLES`] cycles in lockstep with `fns` under `make`'s stimulus, without a
/// mismatch.
pub fn passes_in_lockstep(
    m: &mut dyn CycleModel,
    fns: &'static TopFns,
    make: &dyn Fn() -> Box<dyn Stimulus>,
    repro: String,
) {
    let opts = Options {
        cycles: CYCLES,
        repro,
        ..Options::default()
    };
    let o = run(m, fns, make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, CYCLES);
}

/// The stimulus replayed alone for [`CYCLES`] cycles (outputs zero), for its coverage.
pub fn replay(stim: &mut dyn Stimulus, map: &PortMap) {
    let (mut inp, out) = (vec![0; map.in_words()], vec![0; map.out_words()]);
    for c in 0..CYCLES {
        stim.drive(c, &out, &mut inp);
    }
}

/// The replayed stimulus reached the corners that make the comparison meaningful: every
/// address read and written, and more than 5000 of each of `counts` (named).
pub fn covers_every_corner(cov: &Coverage, counts: &[(&str, u64)]) {
    assert!(cov.read_addr.iter().all(|&r| r), "some address never read");
    assert!(
        cov.written_addr.iter().all(|&w| w),
        "some address never written"
    );
    for &(what, n) in counts {
        assert!(n > 5_000, "too few {what}: {n}");
    }
}

/// The mutated model `bad` differs from the faithful `good` under `stim` (`never`: why it must
/// within [`CYCLES`]); the lockstep run of `mutant` (mutated alike) under `make`'s stimulus
/// (the same) stops at that very cycle, on `rdata_o` alone and not by an assertion.
#[allow(clippy::too_many_arguments)]
pub fn mutant_is_caught_at_its_cycle(
    good: &mut dyn CycleModel,
    bad: &mut dyn CycleModel,
    stim: &mut dyn Stimulus,
    never: &str,
    mutant: &mut dyn CycleModel,
    fns: &'static TopFns,
    make: &dyn Fn() -> Box<dyn Stimulus>,
    repro: String,
) {
    let first = first_divergence(good, bad, stim, CYCLES).expect(never);
    let opts = Options {
        cycles: CYCLES,
        repro,
        ..Options::default()
    };
    let o = run(mutant, fns, make, &opts).unwrap();
    let mm = o.mismatch.expect("the mutation must be caught");
    assert_eq!(mm.cycle, first, "{mm}");
    assert!(!mm.sva, "{mm}");
    assert_eq!(mm.ports.len(), 1, "{mm}");
    assert_eq!(mm.ports[0].port, "rdata_o");
}

/// The run of `m` under `make`'s stimulus (an out-of-range access at `cycle`, `what`) stops by
/// the RTL's assertion in that very cycle, the outputs agreeing.
pub fn assertion_trips_at(
    m: &mut dyn CycleModel,
    fns: &'static TopFns,
    make: &dyn Fn() -> Box<dyn Stimulus>,
    cycle: u64,
    what: &str,
) {
    let o = run(m, fns, make, &Options::default()).unwrap();
    let mm = o.mismatch.expect("the assertion must fire");
    assert!(mm.sva, "{what}: {mm}");
    assert_eq!(mm.cycle, cycle, "{what}: {mm}");
    assert!(mm.ports.is_empty(), "{what}: outputs agree: {mm}");
}
