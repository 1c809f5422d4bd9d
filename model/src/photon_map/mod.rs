//! Photon maps: the 16-byte photon record, the left-balanced kd-tree in its memory
//! image, and kNN gathers over that image (seed section 7.3.4). `docs/photon_map.md` is the
//! written definition of the bits and bytes; this module is its executable form.
//!
//! - [`record`]: [`Photon`], [`PhotonDir`] (7 + 7 bit direction), [`Axis`] and the 16-byte
//!   [`Record`] with `encode` / `decode`.
//! - [`kdtree`]: [`PhotonMap::build`] (Jensen's left-balanced heap order), the memory image
//!   ([`PhotonMap::to_image`]) and its reader [`MapView`].
//! - [`knn`]: [`gather`], the integer kNN search the RTL photon processors implement, with its
//!   counters, and [`gather_brute_force`], the reference it must equal.
//! - [`layout`]: where the records lie in the image ([`ImageLayout`]: the heap order the RTL
//!   reads, and cache-conscious blocked orders for the bandwidth study) and [`LaidOutView`].
//! - [`estimate`]: f32 reference helpers on a gather result (Lambertian radiance estimate,
//!   importance-sampling energy table, nearest Ravg).

pub mod estimate;
pub mod kdtree;
pub mod knn;
pub mod layout;
pub mod record;
pub mod trace;

pub use estimate::{energy_table, local_frame, luminance, nearest_ravg, radiance_lambertian};
pub use kdtree::{MapKind, MapView, PhotonMap, HEADER_BYTES, IMAGE_MAGIC, IMAGE_VERSION};
pub use knn::{
    gather, gather_brute_force, gather_with, GatherCounters, GatherResult, IntNormal, Neighbour,
    NodeReader, NormalCheck, Pruning, Query,
};
pub use layout::{ImageLayout, LaidOutView};
pub use record::{Axis, Photon, PhotonDir, Record, RECORD_BYTES};

use crate::num::FormatError;

/// Why a photon, record, memory image or query is invalid. Never a panic: every decoder and
/// builder returns one of these.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum PhotonError {
    /// A field of a record holds bits that are not a valid value.
    #[error("photon record field {field} = {bits:#x} is invalid: {reason}")]
    Field {
        /// Field name as in `docs/photon_map.md` (e.g. `"power.g"`).
        field: &'static str,
        /// The field's raw bits.
        bits: u64,
        /// What is wrong.
        reason: &'static str,
    },
    /// A world quantity cannot be put into a photon or query.
    #[error("{quantity} = {value} cannot be encoded: {reason}")]
    Value {
        /// The quantity (e.g. `"power.r"`, `"direction.z"`, `"normal"`).
        quantity: &'static str,
        /// The offending value.
        value: f64,
        /// What is wrong.
        reason: &'static str,
    },
    /// A record decoder was given the wrong number of bytes.
    #[error("a photon record is {expected} bytes, got {got}")]
    RecordLength {
        /// [`RECORD_BYTES`].
        expected: usize,
        /// Bytes given.
        got: usize,
    },
    /// The record of a heap node (1-based) failed to decode.
    #[error("kd-tree node {node}: {source}")]
    Record {
        /// 1-based heap index.
        node: u64,
        /// The record error.
        #[source]
        source: Box<PhotonError>,
    },
    /// A memory-image header field is wrong.
    #[error("photon map image header field {field} = {value:#x} is invalid: {reason}")]
    Header {
        /// Field name as in `docs/photon_map.md` (e.g. `"magic"`, `"version"`).
        field: &'static str,
        /// The field's value.
        value: u64,
        /// What is wrong.
        reason: &'static str,
    },
    /// The image's length does not match its header (truncated or with trailing bytes).
    #[error("photon map image is {got} bytes but its header requires exactly {needed}")]
    ImageLength {
        /// Bytes the header requires (header + count x record size).
        needed: u64,
        /// Bytes present.
        got: u64,
    },
    /// The image's records do not form a valid left-balanced kd-tree.
    #[error("kd-tree node {node} is invalid: {reason}")]
    Tree {
        /// 1-based heap index.
        node: u64,
        /// What is wrong.
        reason: String,
    },
    /// More photons than an image can address.
    #[error("{count} photons exceed the image's maximum of {max}")]
    TooManyPhotons {
        /// Photons given.
        count: usize,
        /// [`kdtree::MAX_PHOTONS`].
        max: usize,
    },
    /// The position frame (positions, or the image's origin/step) is invalid.
    #[error(transparent)]
    Format(#[from] FormatError),
}
