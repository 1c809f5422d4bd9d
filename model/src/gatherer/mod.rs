//! The photon gatherer (seed section 7.3.4, Figure 7.3). Its result packets (Table 7.6) are in
//! [`packets`].

pub mod cache;
pub mod datapath;
pub mod functional;
pub mod hash;
pub mod memory;
pub mod packets;
pub mod pg_cache;
pub mod proc_double;
pub mod proc_port;
pub mod processor;
pub mod queues;
pub mod top;
