//! The render path of the architecture, untimed (seed section 7.3), run as the controller
//! runs a tile (section 7.3.3; docs/controller.md): eye rays and direct light from the ray
//! caster (Table 7.2) into the central table; caustic and importance-sampling/Ravg requests to
//! the photon gatherer (Tables 7.4, 7.6); irradiance caching over the tile's records with
//! linked lists; final-gather directions from the combined p.d.f. table, all of a tile's rays
//! stored and sent in direction-binned order (Table 7.5); their hits through the ray caster to
//! the photon gatherer (Table 7.3) and the results (Table 7.6) accumulated into the frame buffer
//! and the records' irradiance, which the linked lists then spread.
//!
//! Two numeric modes of the same code: [`Numerics::Packet`] passes every value that crosses a
//! unit boundary through its encoded packet (16-bit positions and directions, binary16
//! weights and colours) and searches the photon maps' memory images with the hardware's integer
//! kNN; [`Numerics::F64`] keeps everything in f64 and searches unquantised photons.
//!
//! Files: `tile.rs` (the tile loop: the controller's six steps per pixel sample), `link.rs`
//! (the unit boundaries and what crosses them, per packet of Tables 7.2-7.6), `stats.rs` (the
//! counters of `stats.json`), `streams.rs` (the recordable streams and their files),
//! `accum.rs` (the frame-buffer accumulators), `driver.rs` (one whole render: photon tracing,
//! maps, the tile loop, figures). Partners: the controller's jobs in `crate::controller`, the
//! gatherer's functional model in `crate::gatherer::functional`, the ray caster in
//! `crate::ray_caster::trace`. The photon gatherer's RTL and cycle model
//! (`rtl/pm_photon_gatherer.sv`, `crate::hw::photon_gatherer`) replay the streams recorded
//! here; the controller and the ray caster have no RTL yet.

pub mod accum;
pub mod driver;
mod link;
mod stats;
pub mod streams;
mod tile;

pub use link::{fg_origin, rgb16, trace_fg_ray};
pub use stats::{ControllerStats, RenderStats};
pub use streams::{Log, Recorded, Stream};
pub use tile::{render, Queries, RenderOutput};

use crate::gatherer::functional::{FloatMap, Gatherer};
use crate::num::FormatError;
use crate::packet::PacketError;
use std::path::Path;

/// How values cross unit boundaries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Numerics {
    /// Through the encoded packets: the hardware's formats.
    Packet,
    /// f64 everywhere, no quantisation.
    F64,
}

/// Errors of a render.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("packet: {0}")]
    Packet(#[from] PacketError),
    #[error("number format: {0}")]
    Format(#[from] FormatError),
    #[error("controller configuration: {0}")]
    Ctrl(#[from] crate::controller::datapath::CtrlConfigError),
}

/// What a render does besides the image.
#[derive(Clone, Copy, Debug)]
pub struct RenderOptions<'a> {
    /// How values cross unit boundaries.
    pub numerics: Numerics,
    /// Record the packet streams of every tile (packet numerics only) and, in a whole render
    /// ([`driver::run_with`]), write them and the photon-map images here (docs/streams.md).
    pub record: Option<&'a Path>,
    /// Collect the frame's final-gather rays and, in a whole render, measure their photon-map
    /// traffic in every order through the cache model (docs/bandwidth.md); packet numerics
    /// only. Costs about one more render's worth of gathers per order.
    pub bandwidth: bool,
}

impl RenderOptions<'_> {
    /// Just the image and its figures.
    pub fn new(numerics: Numerics) -> Self {
        Self {
            numerics,
            record: None,
            bandwidth: false,
        }
    }
}

/// The photon maps the gatherer searches: the hardware's gatherer on memory images, or
/// unquantised photons for `--numerics f64`.
pub enum Maps<'a> {
    Packet(Gatherer<'a>),
    F64 {
        global: FloatMap,
        caustic: Option<FloatMap>,
    },
}

impl Maps<'_> {
    fn has_caustic(&self) -> bool {
        match self {
            Maps::Packet(g) => g.caustic.is_some(),
            Maps::F64 { caustic, .. } => caustic.is_some(),
        }
    }
}
