//! The photon processor of the photon gatherer (seed section 7.3.4, Figure 7.3): one gather
//! job in, kd-tree traversal over a memory port, k-nearest list, result packet (Table 7.6)
//! out. [`config`] holds its configuration `pg_cfg_t` and the generated package; [`cycle`] is
//! the RTL-style cycle model of `rtl/pm_pg_processor.sv` (docs/gatherer.md, "Processor").

pub mod config;
pub mod cycle;

pub use config::{job_kind, sv_package, ConfigError, PgConfig, PgMapConfig, K_MAX, STACK_DEPTH};
pub use cycle::{PgInputs, PgOutputs, PgProcessor, State};
