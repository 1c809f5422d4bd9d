//! Lockstep of `pm_sram_1rw` (the single-port SRAM primitive) against
//! `pm_model::hw::sram_1rw`: random traffic over every address with reads right after writes,
//! back-to-back reads and writes, writes right after reads and idle garbage; a model whose
//! writes show on `rdata_o` caught at the first cycle where it differs; an out-of-range request
//! stopped by the RTL's assertion exactly at the address `Depth`. Seeds from `PM_SEED`
//! (default 1).
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

#[path = "common/sram.rs"]
mod sram;

use pm_model::hw::sram_1rw::{Sram1rw, Sram1rwMutation};
use pm_testbench::harness::lockstep::Stimulus;
use pm_testbench::stim::sram_1rw::Sram1rwStim;
use pm_testbench::verilated::PM_SRAM_1RW;

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

#[test]
fn sram_1rw_passes_in_lockstep_over_every_corner() {
    let seed = seed();
    let mut m = Sram1rw::with_defaults();
    let ports = m.p.clone();
    let make = {
        let ports = ports.clone();
        move || Box::new(Sram1rwStim::new(&ports, seed)) as Box<dyn Stimulus>
    };
    sram::passes_in_lockstep(&mut m, &PM_SRAM_1RW, &make, sram::repro("sram_1rw", seed));

    // The same stimulus replayed alone: it must have reached the corners that make the
    // comparison meaningful.
    let mut stim = Sram1rwStim::new(&ports, seed);
    sram::replay(&mut stim, &ports.map);
    let cov = &stim.cov;
    sram::covers_every_corner(
        cov,
        &[
            ("reads", cov.reads),
            ("writes", cov.writes),
            (
                "reads of the word written the cycle before",
                cov.read_after_write,
            ),
            ("back-to-back reads", cov.back_to_back_reads),
            ("back-to-back writes", cov.back_to_back_writes),
            ("writes right after a read", stim.write_after_read),
        ],
    );
}

/// A model whose writes also drive `rdata_o` (write-through instead of holding the last read
/// word) is caught at the first cycle where its outputs differ from the faithful model's.
#[test]
fn sram_1rw_write_through_model_is_caught_at_its_cycle() {
    let seed = seed() ^ 0x77;
    let mut good = Sram1rw::with_defaults();
    let mut bad = Sram1rw::with_defaults();
    bad.mutation = Some(Sram1rwMutation::WriteThrough);
    let mut stim = Sram1rwStim::new(&good.p.clone(), seed);
    let mut m = Sram1rw::with_defaults();
    m.mutation = Some(Sram1rwMutation::WriteThrough);
    let ports = m.p.clone();
    let make = move || Box::new(Sram1rwStim::new(&ports, seed)) as Box<dyn Stimulus>;
    sram::mutant_is_caught_at_its_cycle(
        &mut good,
        &mut bad,
        &mut stim,
        "the stimulus must write",
        &mut m,
        &PM_SRAM_1RW,
        &make,
        sram::repro("sram_1rw", seed),
    );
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
    sram::assertion_trips_at(&mut m, &PM_SRAM_1RW, &make, cycle, "out of range");
}
