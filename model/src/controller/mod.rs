//! The controller (seed section 7.3.3): tiles, the central table, irradiance caching and
//! final-gather generation. Its output packets (Tables 7.4 and 7.5) are in [`packets`].

pub mod packets;
pub mod reorder;
