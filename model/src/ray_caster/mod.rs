//! The ray caster (seed section 7.3.2, a SaarCOR-style unit): behavioural here; its output
//! packets (Tables 7.2 and 7.3) are defined in [`packets`].

pub mod bvh;
pub mod geometry;
pub mod packets;
pub mod trace;
