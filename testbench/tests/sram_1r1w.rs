//! Lockstep of `pm_sram_1r1w` (the two-port SRAM primitive) against
//! `pm_model::hw::sram_1r1w`: random traffic over every address with same-address reads and
//! writes, back-to-back streams and idle garbage; a model with the opposite read-during-write
//! rule caught at the first cycle where it differs; out-of-range accesses stopped by the RTL's
//! assertions exactly at the address `Depth`. Seeds from `PM_SEED` (default 1).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::sram_1r1w::{Sram1r1w, Sram1r1wMutation};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Options, Stimulus};
use pm_testbench::stim::sram_1r1w::{Sram1r1wStim, Violation};
use pm_testbench::verilated::PM_SRAM_1R1W;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn repro(seed: u64) -> String {
    format!("PM_SEED={seed} cargo test --release -p pm-testbench --test sram_1r1w")
}

const CYCLES: u64 = 200_000;

#[test]
fn sram_1r1w_passes_in_lockstep_over_every_corner() {
    let seed = seed();
    let mut m = Sram1r1w::with_defaults();
    let ports = m.p.clone();
    let make = {
        let ports = ports.clone();
        move || Box::new(Sram1r1wStim::new(&ports, seed)) as Box<dyn Stimulus>
    };
    let opts = Options {
        cycles: CYCLES,
        repro: repro(seed),
        ..Options::default()
    };
    let o = run(&mut m, &PM_SRAM_1R1W, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, CYCLES);

    // The same stimulus replayed alone: it must have reached the corners that make the
    // comparison meaningful.
    let mut stim = Sram1r1wStim::new(&ports, seed);
    let (mut inp, out) = (
        vec![0; ports.map.in_words()],
        vec![0; ports.map.out_words()],
    );
    for c in 0..CYCLES {
        stim.drive(c, &out, &mut inp);
    }
    let cov = &stim.cov;
    assert!(cov.read_addr.iter().all(|&r| r), "some address never read");
    assert!(
        cov.written_addr.iter().all(|&w| w),
        "some address never written"
    );
    for (what, n) in [
        ("reads", cov.reads),
        ("writes", cov.writes),
        ("same-address read and write", cov.same_address),
        (
            "reads of the word written the cycle before",
            cov.read_after_write,
        ),
        ("back-to-back reads", cov.back_to_back_reads),
        ("back-to-back writes", cov.back_to_back_writes),
    ] {
        assert!(n > 5_000, "too few {what}: {n}");
    }
}

/// A model that returns the new word on a read and a write of the same address (write-first)
/// is caught at the first cycle where its outputs differ from the faithful model's, on
/// `rdata_o`.
#[test]
fn sram_1r1w_write_first_model_is_caught_at_its_cycle() {
    let seed = seed() ^ 0x77;
    let mut good = Sram1r1w::with_defaults();
    let mut bad = Sram1r1w::with_defaults();
    bad.mutation = Some(Sram1r1wMutation::WriteFirst);
    let p = good.p.clone();
    let mut stim = Sram1r1wStim::new(&p, seed);
    let p = p.map;
    let (mut inp, mut og, mut ob, mut prev) = (
        vec![0; p.in_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
        vec![0; p.out_words()],
    );
    let mut first = None;
    for c in 0..CYCLES {
        stim.drive(c, &prev, &mut inp);
        good.eval(&inp, &mut og);
        bad.eval(&inp, &mut ob);
        if og != ob {
            first = Some(c);
            break;
        }
        good.tick(&inp);
        bad.tick(&inp);
        std::mem::swap(&mut prev, &mut og);
    }
    let first = first.expect("the stimulus must read and write one address in one cycle");

    let mut m = Sram1r1w::with_defaults();
    m.mutation = Some(Sram1r1wMutation::WriteFirst);
    let ports = m.p.clone();
    let make = move || Box::new(Sram1r1wStim::new(&ports, seed)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles: CYCLES,
        repro: repro(seed),
        ..Options::default()
    };
    let o = run(&mut m, &PM_SRAM_1R1W, &make, &opts).unwrap();
    let mm = o.mismatch.expect("the mutation must be caught");
    assert_eq!(mm.cycle, first, "{mm}");
    assert!(!mm.sva, "{mm}");
    assert_eq!(mm.ports.len(), 1, "{mm}");
    assert_eq!(mm.ports[0].port, "rdata_o");
}

/// An access to address `Depth` stops the run by the RTL's range assertion in that very cycle
/// (the random traffic reaches `Depth - 1` without one), so both sides agree on the depth.
#[test]
fn sram_1r1w_out_of_range_access_trips_the_assertion() {
    let seed = seed() ^ 0x99;
    for (cycle, v) in [
        (1000u64, Violation::ReadOutOfRange),
        (2345, Violation::WriteOutOfRange),
    ] {
        let mut m = Sram1r1w::with_defaults();
        let ports = m.p.clone();
        let make = move || {
            let mut s = Sram1r1wStim::new(&ports, seed);
            s.violate = Some((cycle, v));
            Box::new(s) as Box<dyn Stimulus>
        };
        let o = run(&mut m, &PM_SRAM_1R1W, &make, &Options::default()).unwrap();
        let mm = o.mismatch.expect("the assertion must fire");
        assert!(mm.sva, "{v:?}: {mm}");
        assert_eq!(mm.cycle, cycle, "{v:?}: {mm}");
        assert!(mm.ports.is_empty(), "{v:?}: outputs agree: {mm}");
    }
}
