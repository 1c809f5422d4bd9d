//! Test harness of the packet conformance tests: proptest runner settings and bit-by-bit word
//! packing written independently of bitvec's `load`/`store` (as Verilator lays out wide ports).

use bitvec::prelude::*;
use pm_model::params::Params;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::fmt::Debug;

pub(crate) const HW: Params = Params::HARDWARE;

/// `cases` cases seeded from `PM_SEED` (printed; `model/tests/common`), no regression files.
pub(crate) fn config(cases: u32) -> Config {
    crate::common::proptest_config("packets", cases)
}

/// Run a property over `cases` values of `strategy`; panics with the shrunk counterexample.
pub(crate) fn check<S>(
    cases: u32,
    strategy: S,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) where
    S: Strategy,
    S::Value: Debug,
{
    let mut runner = TestRunner::new(config(cases));
    if let Err(e) = runner.run(&strategy, test) {
        panic!("{e}");
    }
}

/// Bits packed into `u32` words, least significant first, without going through bitvec's
/// `load`/`store` (an independent packing, as Verilator lays out wide ports).
pub(crate) fn to_words(bits: &BitSlice<u32, Lsb0>) -> Vec<u32> {
    let mut w = vec![0u32; bits.len().div_ceil(32)];
    for i in 0..bits.len() {
        if bits[i] {
            w[i / 32] |= 1 << (i % 32);
        }
    }
    w
}

/// `width` bits at `offset` of a word array, read bit by bit.
pub(crate) fn word_field(words: &[u32], offset: usize, width: usize) -> u64 {
    (0..width).fold(0u64, |acc, i| {
        let b = offset + i;
        acc | (u64::from((words[b / 32] >> (b % 32)) & 1) << i)
    })
}

/// `width` bits at `offset`, read bit by bit.
pub(crate) fn bits_field(bits: &BitSlice<u32, Lsb0>, offset: usize, width: usize) -> u64 {
    (0..width).fold(0u64, |acc, i| acc | (u64::from(bits[offset + i]) << i))
}

pub(crate) fn store(bits: &mut BitSlice<u32, Lsb0>, offset: usize, width: usize, value: u64) {
    for i in 0..width {
        bits.set(offset + i, (value >> i) & 1 == 1);
    }
}

/// Valid non-negative binary16: sign clear and not NaN (`0x0000..=0x7c00`, +inf included).
pub(crate) fn is_valid_nonneg(v: u16) -> bool {
    let nan = v & 0x7c00 == 0x7c00 && v & 0x03ff != 0;
    v & 0x8000 == 0 && !nan
}
