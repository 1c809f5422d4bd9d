//! The lockstep harness: the RTL and its cycle model driven by one stimulus, every output
//! compared every cycle ([`lockstep`], with the model on its own thread in [`threaded`]), the
//! mismatch report ([`report`]) with its repro line ([`repro`]) and the waveforms of both sides ([`vcd`]).

pub mod diverge;
pub mod fst;
pub mod fst_attr;
pub mod lockstep;
pub mod report;
pub mod repro;
pub mod threaded;
pub mod vcd;
