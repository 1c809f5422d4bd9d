//! RTL-style cycle models of the SystemVerilog blocks in `rtl/`, one module per RTL module,
//! each following its block's timing cycle for cycle (see each block's header comment).

pub mod fifo;
pub mod fp16_lanes;
pub mod packet_loopback;
pub mod rr_arbiter;
pub mod selftest_top;
