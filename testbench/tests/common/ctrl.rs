//! What the controller blocks' lockstep tests share (`ctrl_*.rs` and `controller.rs`, each
//! including this file with `#[path = "common/ctrl.rs"] mod ctrl;`): one lockstep run with its
//! options and the stimulus's final counts, the pass checks, the flipped-output-bit check, the
//! mutated-model check and the assumption check. Each test keeps its own scoreboard figures.
#![allow(dead_code)]

use pm_model::sim::CycleModel;
use pm_testbench::harness::diverge::first_divergence;
use pm_testbench::harness::lockstep::{observe, run, Injection, Options, Outcome, Stimulus};
use pm_testbench::verilated::TopFns;

/// The options of a run of at most `cycles` cycles of test `test` (its repro line), with an
/// optional flipped bit.
pub fn options(test: &str, cycles: u64, inject: Option<Injection>) -> Options {
    Options {
        cycles,
        inject,
        repro: format!("cargo test --release -p pm-testbench --test {test}"),
        ..Options::default()
    }
}

/// `m` in lockstep with `fns` under the stimulus `make` builds ([`options`]); the outcome and
/// `snap` of the run's stimulus at its end.
pub fn lockstep<S: Stimulus + 'static, T: 'static>(
    m: &mut dyn CycleModel,
    fns: &'static TopFns,
    opts: &Options,
    make: impl Fn() -> S + 'static,
    snap: fn(&S) -> T,
) -> (Outcome, T) {
    let (make, last) = observe(make, snap);
    let o = run(m, fns, &make, opts).unwrap();
    let r = last.take().expect("the run built its stimulus");
    (o, r)
}

/// No mismatch, and the scoreboard's list of wrong results empty (`what` says against what).
pub fn no_mismatch(o: &Outcome, wrong: &[String], what: &str) {
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert!(wrong.is_empty(), "{what}: {wrong:?}");
}

/// The stimulus stopped the run (its work done), not the watchdog.
pub fn stopped_by_the_stimulus(o: &Outcome) {
    assert!(
        o.stopped
            .as_deref()
            .is_some_and(|s| !s.contains("watchdog")),
        "{:?}",
        o.stopped
    );
}

/// Every `(cycle, port, bit)` flipped in the RTL's outputs by `run` is caught at that cycle, on
/// that port alone.
pub fn flips_are_caught_at_their_cycles(
    flips: &[(u64, &str, usize)],
    run: impl Fn(Injection) -> Outcome,
) {
    for &(cycle, port, bit) in flips {
        let o = run(Injection {
            cycle,
            port: port.into(),
            bit,
        });
        let mm = o
            .mismatch
            .unwrap_or_else(|| panic!("{port} at {cycle} not caught: {:?}", o.stopped));
        assert_eq!(mm.cycle, cycle, "{mm}");
        assert_eq!(mm.ports.len(), 1, "{mm}");
        assert_eq!(mm.ports[0].port, port);
    }
}

/// The first cycle below `limit` at which the mutated model's outputs differ from the clean
/// model's, both driven by `stim` (which sees the clean outputs, as it sees the RTL's in
/// lockstep).
pub fn first_difference(
    clean: &mut dyn CycleModel,
    mutated: &mut dyn CycleModel,
    stim: &mut dyn Stimulus,
    limit: u64,
) -> u64 {
    first_divergence(clean, mutated, stim, limit).expect("the mutation never showed")
}

/// The lockstep run of a mutated model stopped at `want`, the first cycle the mutation shows
/// ([`first_difference`]); `what` names the mutation.
pub fn caught_where_it_shows(o: &Outcome, want: u64, what: &str) {
    let mm = o.mismatch.as_ref().expect("the mutation must be caught");
    assert_eq!(mm.cycle, want, "{what}: {mm}");
}

/// The run stopped by an assertion of the RTL (an assumption on its inputs) in cycle `at`, the
/// cycle the stimulus broke the protocol (`None`: it never did, which `violation` describes).
pub fn assumption_fires_at(o: &Outcome, at: Option<u64>, violation: &str) {
    let mm = o.mismatch.as_ref().expect("the assumption must fire");
    let v = at.unwrap_or_else(|| panic!("{violation}"));
    assert!(mm.sva, "{mm}");
    assert_eq!(mm.cycle, v, "{mm}");
}
