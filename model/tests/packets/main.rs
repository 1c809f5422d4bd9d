//! Conformance tests of the packet layouts (seed Tables 7.2-7.6). Partners: the machinery in
//! `model/src/packet.rs`, the packets in each unit's `packets.rs` (`controller/`, `gatherer/`,
//! `ray_caster/`), the catalogue in `model/src/catalog.rs`, the notes in `docs/packets.md`.
//!
//! - round trips of valid packets and of both multi-variant buses, with every leaf's bits
//!   checked against a hand-written list of (path, value) pairs in table order;
//! - decoding arbitrary or mutated words never panics and gives exactly the error an
//!   independent checker (written here from the layout) predicts;
//! - specific errors (`Field`, `TypeCode`, `Padding`, `Short`, `TooWide`, `Length`);
//! - layout facts against the chapter's stated sizes;
//! - exhaustive sweeps of one binary16 field, of 16-bit codes and of all pixel offsets;
//! - the JSON form of the catalogue (`pmsim packets --json`).
//!
//! Randomised parts are seeded from `PM_SEED` (printed at the start of each property; set it to
//! replay, `model/tests/common`) and write no regression files.
//!
//! One module per concern: [`oracle`] (the independent reading of a layout), [`strategies`]
//! (valid values and expected leaves), then the tests: [`round_trip`], [`decode`], [`errors`],
//! [`layout`], [`sweeps`], [`json`]; [`harness`] holds the runner and bit helpers.

#[path = "../common/mod.rs"]
mod common;

mod decode;
mod errors;
mod harness;
mod json;
mod layout;
mod oracle;
mod round_trip;
mod strategies;
mod sweeps;
