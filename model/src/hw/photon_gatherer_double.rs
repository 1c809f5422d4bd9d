//! Cycle model of `rtl/pm_photon_gatherer_double.sv`: the photon gatherer top
//! ([`super::photon_gatherer`]) built with the processor TEST DOUBLE
//! ([`super::pg_proc_double`]) in place of the photon processors, to test the queues, dispatch,
//! cache, memory port and output arbiter on their own. Its results are never reported as gathers.
//! Stimulus `testbench/src/stim/photon_gatherer.rs`, test `testbench/tests/photon_gatherer_double.rs`.

use super::pg_proc_double::ProcDouble;
use super::photon_gatherer::PhotonGatherer;
use crate::params::PG_PROCESSORS;
use crate::sim::PortKind;

/// The top with the double.
pub type PhotonGathererDouble = PhotonGatherer<ProcDouble>;

/// `pm_photon_gatherer_double` as Verilated (`PG_PROCESSORS` doubles; results shown as bits).
pub fn photon_gatherer_double() -> PhotonGathererDouble {
    PhotonGatherer::new(
        "pm_photon_gatherer_double",
        (0..PG_PROCESSORS).map(|_| ProcDouble::new()).collect(),
        PortKind::Bits,
    )
}
