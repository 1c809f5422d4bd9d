//! Shared by the model's integration tests (`mod common;`): the configuration of every proptest
//! property. Seeds: `PM_SEED` (decimal or 0x hex) or a fixed default, printed at the start of
//! each property (cargo test shows the output of a failing test), so a failure replays with
//! `PM_SEED=<seed> cargo test ...`. Failures are not persisted: no `proptest-regressions/`
//! files are written; a counterexample worth keeping becomes a named test.
#![allow(dead_code)] // each test crate uses part of it

pub mod oracle;
pub mod photon;

use proptest::test_runner::{Config, RngSeed};

/// `cases` cases from the seed of `test` (see the module comment).
pub fn proptest_config(test: &str, cases: u32) -> Config {
    let seed = pm_model::sampling::seed_from_env(test, 0x5EED_0000_0000_0016);
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    }
}
