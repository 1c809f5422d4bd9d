//! The controller (seed section 7.3.3): tiles, the central table, irradiance caching with
//! linked lists ([`irradiance_cache`]), combined importance sampling ([`importance`]) with a
//! counter-based random source ([`rng`]), final-gather reordering ([`reorder`]) and the
//! storage it needs ([`storage`]). Its output packets (Tables 7.4 and 7.5) are in [`packets`].

pub mod datapath;
pub mod importance;
pub mod irradiance_cache;
pub mod packets;
pub mod reorder;
pub mod rng;
pub mod rtl_pkg;
pub mod storage;
