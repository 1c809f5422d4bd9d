//! Lockstep of `pm_sram_1rw` (the single-port SRAM primitive) against
//! `pm_model::hw::sram_1rw`: random traffic over every address with reads right after writes,
//! back-to-back reads and writes, writes right after reads and idle garbage; a model whose
//! writes show on `rdata_o` caught at the first cycle where it differs; an out-of-range request
//! stopped by the RTL's assertion exactly at the address `Depth`. Seeds from `PM_SEED`
//! (default 1).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_model::hw::sram_1rw::{Sram1rw, Sram1rwMutation};
use pm_model::sim::CycleModel;
use pm_testbench::harness::lockstep::{run, Options, Stimulus};
use pm_testbench::stim::sram_1rw::Sram1rwStim;
use pm_testbench::verilated::PM_SRAM_1RW;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn repro(seed: u64) -> String {
    format!("PM_SEED={seed} cargo test --release -p pm-testbench --test sram_1rw")
}

const CYCLES: u64 = 200_000;

#[test]
fn sram_1rw_passes_in_lockstep_over_every_corner() {
    let seed = seed();
    let mut m = Sram1rw::with_defaults();
    let ports = m.p.clone();
    let make = {
        let ports = ports.clone();
        move || Box::new(Sram1rwStim::new(&ports, seed)) as Box<dyn Stimulus>
    };
    let opts = Options {
        cycles: CYCLES,
        repro: repro(seed),
        ..Options::default()
    };
    let o = run(&mut m, &PM_SRAM_1RW, &make, &opts).unwrap();
    if let Some(mm) = &o.mismatch {
        panic!("{mm}");
    }
    assert_eq!(o.cycles, CYCLES);

    // The same stimulus replayed alone: it must have reached the corners that make the
    // comparison meaningful.
    let mut stim = Sram1rwStim::new(&ports, seed);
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
        (
            "reads of the word written the cycle before",
            cov.read_after_write,
        ),
        ("back-to-back reads", cov.back_to_back_reads),
        ("back-to-back writes", cov.back_to_back_writes),
        ("writes right after a read", stim.write_after_read),
    ] {
        assert!(n > 5_000, "too few {what}: {n}");
    }
}

/// A model whose writes also drive `rdata_o` (write-through instead of holding the last read
/// word) is caught at the first cycle where its outputs differ from the faithful model's.
#[test]
fn sram_1rw_write_through_model_is_caught_at_its_cycle() {
    let seed = seed() ^ 0x77;
    let mut good = Sram1rw::with_defaults();
    let mut bad = Sram1rw::with_defaults();
    bad.mutation = Some(Sram1rwMutation::WriteThrough);
    let p = good.p.clone();
    let mut stim = Sram1rwStim::new(&p, seed);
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
    let first = first.expect("the stimulus must write");

    let mut m = Sram1rw::with_defaults();
    m.mutation = Some(Sram1rwMutation::WriteThrough);
    let ports = m.p.clone();
    let make = move || Box::new(Sram1rwStim::new(&ports, seed)) as Box<dyn Stimulus>;
    let opts = Options {
        cycles: CYCLES,
        repro: repro(seed),
        ..Options::default()
    };
    let o = run(&mut m, &PM_SRAM_1RW, &make, &opts).unwrap();
    let mm = o.mismatch.expect("the mutation must be caught");
    assert_eq!(mm.cycle, first, "{mm}");
    assert!(!mm.sva, "{mm}");
    assert_eq!(mm.ports.len(), 1, "{mm}");
    assert_eq!(mm.ports[0].port, "rdata_o");
}

/// A request to address `Depth` stops the run by the RTL's range assertion in that very cycle
/// (the random traffic reaches `Depth - 1` without one), so both sides agree on the depth.
#[test]
fn sram_1rw_out_of_range_request_trips_the_assertion() {
    let seed = seed() ^ 0x99;
    let cycle = 1500;
    let mut m = Sram1rw::with_defaults();
    let ports = m.p.clone();
    let make = move || {
        let mut s = Sram1rwStim::new(&ports, seed);
        s.violate_at = Some(cycle);
        Box::new(s) as Box<dyn Stimulus>
    };
    let o = run(&mut m, &PM_SRAM_1RW, &make, &Options::default()).unwrap();
    let mm = o.mismatch.expect("the assertion must fire");
    assert!(mm.sva, "{mm}");
    assert_eq!(mm.cycle, cycle, "{mm}");
    assert!(mm.ports.is_empty(), "outputs agree: {mm}");
}
