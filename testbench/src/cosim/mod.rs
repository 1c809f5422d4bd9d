//! Co-simulation flows on a render's recorded packet streams, one per unit: [`gatherer`] (the
//! photon gatherer top; `pmsim cosim gatherer`, `pmsim bench gatherer`) and
//! [`gatherer_scaling`] (its cycles per request against processors and memory bandwidth;
//! `pmsim scaling gatherer`).

pub mod gatherer;
pub mod gatherer_scaling;
