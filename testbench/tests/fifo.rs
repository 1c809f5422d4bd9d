//! `rtl/pm_fifo.sv` (default parameters) in lockstep with `pm_model::hw::fifo::Fifo`
//! (stimulus `pm_testbench::stim::fifo`): every output every cycle, offers during reset, full
//! and empty reached.
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::fifo::Fifo;
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Options, Stimulus};
use pm_testbench::stim::fifo::FifoStim;
use pm_testbench::verilated::{Rtl, PM_FIFO};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

#[test]
fn fifo_in_lockstep_reaches_full_and_empty() {
    let seed = seed();
    let mut m = Fifo::with_defaults();
    let make = move || Box::new(FifoStim::with_defaults(seed)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles: 100_000,
        repro: format!("PM_SEED={seed} cargo test --release --test fifo"),
        ..Options::default()
    };
    let o = run(&mut m, &PM_FIFO, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, 100_000);
    assert!(
        o.transactions.iter().all(|(_, n)| *n > 1000),
        "{:?}",
        o.transactions
    );

    // The corners: replay the stimulus through the model alone and watch count_o.
    let mut m = Fifo::with_defaults();
    let mut stim = FifoStim::with_defaults(seed);
    let (mut inp, mut out) = (
        vec![0; m.ports().in_words()],
        vec![0; m.ports().out_words()],
    );
    let (mut full, mut empty_after_full) = (0, 0);
    for c in 0..100_000 {
        let prev = out.clone();
        stim.drive(c, &prev, &mut inp);
        m.eval(&inp, &mut out);
        let n = m.p.count_o.get(&out) as usize;
        if n == Fifo::DEFAULT_DEPTH {
            full += 1;
        } else if n == 0 && full > 0 {
            empty_after_full += 1;
        }
        m.tick(&inp);
    }
    assert!(
        full > 100 && empty_after_full > 100,
        "full {full}, empty {empty_after_full}"
    );
}

#[test]
fn fifo_ports_match_the_rtl() {
    Rtl::check_ports(&PM_FIFO, Fifo::with_defaults().ports()).unwrap();
}
