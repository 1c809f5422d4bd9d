//! Co-simulation flows on a render's recorded packet streams, one per unit: [`gatherer`] (the
//! photon gatherer top; `pmsim cosim gatherer`).

pub mod gatherer;
