//! Cycle model of `rtl/pm_pg_queues_legacy.sv`: the photon gatherer's queues and selector
//! (`rtl/pm_pg_queues.sv`, seed section 7.3.4) with the policy they had before issue 10, kept
//! for comparison: a caustic or IS/Ravg queue is left after every job while a hash queue holds
//! a request, and a tile-end marker closes the final-gather input until every hash queue is
//! empty ([`QueuePolicy::LEGACY`]; docs/gatherer.md, "Selector" and "Tile end"). The block is
//! [`PgQueues`] with that policy, register for register. Stimulus
//! `testbench/src/stim/pg_queues.rs`, test `testbench/tests/pg_queues_legacy.rs`.

use super::pg_queues::{PgQueues, QueueGeometry};
use crate::gatherer::queues::QueuePolicy;

/// `pm_pg_queues_legacy` as Verilated: params.rs geometry, the policy before issue 10.
pub fn pg_queues_legacy() -> PgQueues {
    PgQueues::with(QueueGeometry::HARDWARE, QueuePolicy::LEGACY)
}
