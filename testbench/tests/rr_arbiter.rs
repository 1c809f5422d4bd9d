//! `rtl/pm_rr_arbiter.sv` (default N) in lockstep with `pm_model::hw::rr_arbiter::RrArbiter`
//! (stimulus `pm_testbench::stim::rr_arbiter`): grants, lock-in under unacknowledged grants, the
//! pointer's rotation, every output every cycle.
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::rr_arbiter::RrArbiter;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Options, Stimulus};
use pm_testbench::stim::rr_arbiter::RrArbiterStim;
use pm_testbench::verilated::{Rtl, PM_RR_ARBITER};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

#[test]
fn rr_arbiter_in_lockstep() {
    let seed = seed();
    let mut m = RrArbiter::new(RrArbiter::DEFAULT_N);
    let make = move || Box::new(RrArbiterStim::with_defaults(seed)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles: 100_000,
        repro: format!("PM_SEED={seed} cargo test --release --test rr_arbiter"),
        ..Options::default()
    };
    let o = run(&mut m, &PM_RR_ARBITER, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, 100_000);

    // Coverage, from a replay through the model alone: every requester won, and grants were
    // held (locked) while a higher-priority request was up.
    let mut m = RrArbiter::new(RrArbiter::DEFAULT_N);
    let mut stim = RrArbiterStim::with_defaults(seed);
    let (mut inp, mut out) = (
        vec![0; m.ports().in_words()],
        vec![0; m.ports().out_words()],
    );
    let (mut winners, mut locked) = ([0u64; RrArbiter::DEFAULT_N], 0u64);
    for c in 0..100_000 {
        let prev = out.clone();
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        if m.p.valid_o.bit(&out) {
            winners[m.p.idx_o.get(&out) as usize] += 1;
            if m.regs().1 {
                locked += 1;
            }
        }
        m.tick(&inp);
    }
    assert!(locked > 1000, "lock-in exercised in {locked} cycles");
    assert!(winners.iter().all(|&w| w > 1000), "winners {winners:?}");
}

#[test]
fn rr_arbiter_ports_match_the_rtl() {
    Rtl::check_ports(&PM_RR_ARBITER, RrArbiter::new(RrArbiter::DEFAULT_N).ports()).unwrap();
}
