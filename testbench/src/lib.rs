//! Lockstep co-simulation of the RTL (Verilated by `build.rs`) against the golden model's cycle
//! models, and the pieces of the `pmsim` command-line tool.

pub mod blockstim;
pub mod cosim;
pub mod fp16vec;
pub mod gstim;
pub mod knnbench;
pub mod lockstep;
pub mod metrics;
pub mod pgstim;
pub mod report;
pub mod rtl;
pub mod selftest;
pub mod sweep;
pub mod threaded;
pub mod vcdout;
