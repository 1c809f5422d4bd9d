//! RTL-style cycle models of the SystemVerilog blocks, one file per RTL module: the cycle model
//! of `rtl/pm_X.sv` is `hw/X.rs`, with a large model's concepts in files beside it in `hw/X/`
//! (docs/architecture.md states the rule and maps every block to its functional model,
//! stimulus and test). Each follows its block's timing cycle for cycle
//! (see each block's header comment); the untimed models stay with their unit
//! ([`crate::gatherer`], [`crate::photon_map`], [`crate::controller`]).

pub mod controller;
pub mod ctrl_accum;
pub mod ctrl_fg_dir;
pub mod ctrl_irr_cache;
pub mod ctrl_is_table;
pub mod ctrl_ray_store;
pub mod ctrl_req_issue;
pub mod ctrl_tile_store;
pub mod fifo;
pub mod fp16_add;
pub mod fp16_lanes;
pub mod fp16_mul;
pub mod fp16_pow2;
pub mod packet_loopback;
pub mod pg_cache;
pub mod pg_proc_double;
pub mod pg_processor;
pub mod pg_queues;
pub mod pg_queues_legacy;
pub mod photon_gatherer;
pub mod photon_gatherer_double;
pub mod rr_arbiter;
pub mod selftest_top;
pub mod sram_1r1w;
pub mod sram_1rw;
