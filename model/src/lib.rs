//! Golden model of the photon-mapping accelerator of the seed chapter (ray caster, controller,
//! photon gatherer; section 7.3, Tables 7.2-7.6).
//!
//! The crate mirrors the hardware: one module per unit with its functional (untimed) model and
//! its packets beside it (`ray_caster`, `controller`, `gatherer`, `photon_map`), the number
//! formats every packet field uses ([`num`]), the single source of every architectural parameter
//! ([`params`]), and the cycle models of the SystemVerilog blocks ([`hw`]: `rtl/pm_X.sv` has its
//! model in `hw/X.rs`; docs/architecture.md). Every module's error converts into [`Error`].

pub mod bandwidth;
pub mod catalog;
pub mod controller;
pub mod error;
pub mod gatherer;
pub mod hw;
pub mod image_io;
pub mod num;
pub mod packet;
pub mod params;
pub mod photon_map;
pub mod ray_caster;
pub mod reference;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod sim;
pub mod svgen;

pub use error::{Error, Result};
