//! The photon gatherer (seed section 7.3.4, Figure 7.3), untimed: its bit-exact datapath
//! ([`datapath`]), the functional gatherer the render uses ([`functional`]), the processor's
//! configuration `pg_cfg_t` ([`config`]), the hash of the queues ([`hash`]), the functional
//! cache ([`cache`]) and the record memory behind it ([`memory`]). Its result packets (Table
//! 7.6) are in [`packets`]. The cycle models of its RTL blocks are in [`crate::hw`]
//! (`pg_queues`, `pg_cache`, `pg_processor`, `photon_gatherer`).

pub mod cache;
pub mod config;
pub mod datapath;
pub mod functional;
pub mod hash;
pub mod memory;
pub mod packets;
pub mod queues;
