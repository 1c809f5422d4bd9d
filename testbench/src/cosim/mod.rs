//! Co-simulation flows: [`frame`] (a whole frame through the controller and gatherer RTL;
//! `pmsim cosim frame`), and on a render's recorded packet streams, one per unit: [`controller`]
//! (the controller top; `pmsim cosim controller`), [`gatherer`] (the
//! photon gatherer top; `pmsim cosim gatherer`, `pmsim bench gatherer`) and
//! [`gatherer_scaling`] (its cycles per request against processors and memory bandwidth;
//! `pmsim scaling gatherer`).

pub mod controller;
pub mod frame;
pub mod gatherer;
pub mod gatherer_scaling;
pub mod recorded;
