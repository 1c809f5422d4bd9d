//! Lockstep co-simulation of the RTL (Verilated by `build.rs`) against the golden model's cycle
//! models, and the pieces of the `pmsim` command-line tool, by role (docs/architecture.md):
//! the Verilated-model binding ([`verilated`]), the lockstep harness ([`harness`]), one
//! stimulus per RTL top ([`stim`]), the co-simulation flows on recorded streams ([`cosim`]) and
//! the studies that need no RTL ([`study`]); the crate's error type is [`error::Error`]. The CLI is `src/main.rs` and `src/cli/`.
//!
//! The modules that drive the RTL exist only when `build.rs` found Verilator (the `pm_rtl`
//! cfg); without it the crate is the model-only part.

#[cfg(pm_rtl)]
pub mod cosim;
pub mod enums;
pub mod error;
pub mod gtkw;
#[cfg(pm_rtl)]
pub mod harness;
#[cfg(pm_rtl)]
pub mod stim;
pub mod study;
#[cfg(pm_rtl)]
pub mod verilated;
