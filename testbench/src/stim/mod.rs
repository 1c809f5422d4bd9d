//! Stimuli, one per Verilated top: the stimulus of `rtl/pm_X.sv` is `stim/X.rs` (its cycle
//! model is `pm_model::hw::X`, its test `tests/X.rs`; docs/architecture.md). [`common`] holds
//! the producers, consumers and memories they share.

pub mod common;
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
pub mod pg_processor;
pub mod pg_queues;
pub mod photon_gatherer;
pub mod rr_arbiter;
pub mod selftest_top;
pub mod sram_1r1w;
pub mod sram_1rw;
