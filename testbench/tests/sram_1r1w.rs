//! Lockstep of `pm_sram_1r1w` (the two-port SRAM primitive) against
//! `pm_model::hw::sram_1r1w`: random traffic over every address with same-address reads and
//! writes, back-to-back streams and idle garbage; a model with the opposite read-during-write
//! rule caught at the first cycle where it differs; out-of-range accesses stopped by the RTL's
//! assertions exactly at the address `Depth`. Seeds from `PM_SEED` (default 1).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

#[path = "common/sram.rs"]
mod sram;

use pm_model::hw::sram_1r1w::{Sram1r1w, Sram1r1wMutation};
use pm_testbench::harness::lockstep::Stimulus;
use pm_testbench::stim::sram_1r1w::{Sram1r1wStim, Violation};
use pm_testbench::verilated::PM_SRAM_1R1W;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

#[test]
fn sram_1r1w_passes_in_lockstep_over_every_corner() {
    let seed = seed();
    let mut m = Sram1r1w::with_defaults();
    let ports = m.p.clone();
    let make = {
        let ports = ports.clone();
        move || Box::new(Sram1r1wStim::new(&ports, seed)) as Box<dyn Stimulus>
    };
    sram::passes_in_lockstep(&mut m, &PM_SRAM_1R1W, &make, sram::repro("sram_1r1w", seed));

    // The same stimulus replayed alone: it must have reached the corners that make the
    // comparison meaningful.
    let mut stim = Sram1r1wStim::new(&ports, seed);
    sram::replay(&mut stim, &ports.map);
    let cov = &stim.cov;
    sram::covers_every_corner(
        cov,
        &[
            ("reads", cov.reads),
            ("writes", cov.writes),
            ("same-address read and write", cov.same_address),
            (
                "reads of the word written the cycle before",
                cov.read_after_write,
            ),
            ("back-to-back reads", cov.back_to_back_reads),
            ("back-to-back writes", cov.back_to_back_writes),
        ],
    );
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
    let mut stim = Sram1r1wStim::new(&good.p.clone(), seed);
    let mut m = Sram1r1w::with_defaults();
    m.mutation = Some(Sram1r1wMutation::WriteFirst);
    let ports = m.p.clone();
    let make = move || Box::new(Sram1r1wStim::new(&ports, seed)) as Box<dyn Stimulus>;
    sram::mutant_is_caught_at_its_cycle(
        &mut good,
        &mut bad,
        &mut stim,
        "the stimulus must read and write one address in one cycle",
        &mut m,
        &PM_SRAM_1R1W,
        &make,
        sram::repro("sram_1r1w", seed),
    );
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
        sram::assertion_trips_at(&mut m, &PM_SRAM_1R1W, &make, cycle, &format!("{v:?}"));
    }
}
