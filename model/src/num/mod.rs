//! Number formats of the accelerator's packet fields.
//!
//! The packets of the seed chapter (section 7.3, Tables 7.2-7.6) carry every quantity in a fixed
//! width: intersection points and ray origins as 3 x 16 bits ([`QPos`], relative to the scene's
//! bounding box through a [`PositionFrame`]), directions as 2 x 16 bits ([`QDir`], a (theta, phi)
//! pair), and colours, weights, `Ravg` and the energy table as 16-bit floating point ([`Fp16`],
//! IEEE binary16). `docs/formats.md` is the written definition shared with the RTL; this module is
//! its executable form, and the two must agree bit for bit.

pub mod direction;
pub mod fp16;
pub mod position;

pub use direction::QDir;
pub use fp16::{Fp16, Fp16Class};
pub use position::{PositionFrame, QPos};

use glam::DVec3;

/// Why a value could not be put into (or a frame could not be built for) a packet format.
///
/// Every encoder returns one of these instead of panicking, so a bad scene or a model bug shows up
/// as a readable error rather than as a silently wrong code on a bus.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum FormatError {
    /// A NaN or infinity reached an encoder; `quantity` names the field and axis.
    #[error("{quantity} is {value}: only finite values can be encoded")]
    NonFinite {
        /// Field and component, e.g. `"position.y"` or `"bounding box max.z"`.
        quantity: &'static str,
        /// The offending value (NaN or +-inf).
        value: f64,
    },
    /// The bounding box has `min > max` on some axis.
    #[error(
        "bounding box is inverted on {axis}: min.{axis} = {min} is greater than max.{axis} = {max}"
    )]
    InvertedBox {
        /// `'x'`, `'y'` or `'z'`.
        axis: char,
        /// The box's minimum on that axis.
        min: f64,
        /// The box's maximum on that axis.
        max: f64,
    },
    /// The bounding box's longest extent is zero, too small to split into 65535 steps, or not
    /// finite (`max - min` overflowed f64).
    #[error(
        "degenerate bounding box {min} .. {max}: longest extent {extent} must be finite and \
         at least 65535 times the smallest normal f64"
    )]
    DegenerateBox {
        /// The box's minimum corner.
        min: DVec3,
        /// The box's maximum corner.
        max: DVec3,
        /// `max_element(max - min)`.
        extent: f64,
    },
    /// The box lies so far from the world origin, relative to its size, that f64 coordinates
    /// cannot resolve one quantisation step (positions would not round-trip).
    #[error(
        "bounding box reaches {magnitude} from the world origin with a step of only {step}: \
         f64 cannot resolve its cells (at most 2^40 steps from the origin are allowed)"
    )]
    BoxTooFarFromOrigin {
        /// Largest absolute coordinate of the box's corners.
        magnitude: f64,
        /// The quantisation step the box would have.
        step: f64,
    },
    /// A frame given by origin and step (e.g. deserialised) is not usable.
    #[error("invalid position frame: origin {origin} must be finite and step {step} a positive normal f64")]
    InvalidFrame {
        /// The frame's origin.
        origin: DVec3,
        /// The frame's step.
        step: f64,
    },
    /// A direction vector with all components zero has no angle to encode.
    #[error("zero-length direction: cannot encode (theta, phi) of the vector (0, 0, 0)")]
    ZeroDirection,
    /// An integer does not fit the bit width of its packet field (e.g. a 4-bit pixel offset).
    #[error("{field} = {value} does not fit its {bits}-bit field (maximum {})", max_for_bits(*bits))]
    FieldOverflow {
        /// Name of the packet field, e.g. `"xo"`.
        field: &'static str,
        /// The value that was to be stored.
        value: u64,
        /// Width of the field in bits.
        bits: u32,
    },
}

/// Largest value of an unsigned `bits`-wide field (for messages; saturates at 64 bits).
fn max_for_bits(bits: u32) -> u64 {
    if bits >= 64 {
        u64::MAX
    } else {
        (1u64 << bits) - 1
    }
}

/// Seed for hand-rolled randomised unit tests: `PM_SEED` (decimal or `0x` hex) or a fixed default,
/// printed so that a failure can be replayed.
#[cfg(test)]
pub(crate) fn test_seed(test: &str) -> u64 {
    crate::sampling::seed_from_env(test, 0x5EED_F0F0_1234_5678)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_problem() {
        let e = FormatError::NonFinite {
            quantity: "position.y",
            value: f64::NAN,
        };
        assert_eq!(
            e.to_string(),
            "position.y is NaN: only finite values can be encoded"
        );
        let e = FormatError::FieldOverflow {
            field: "xo",
            value: 16,
            bits: 4,
        };
        assert_eq!(
            e.to_string(),
            "xo = 16 does not fit its 4-bit field (maximum 15)"
        );
        let e = FormatError::InvertedBox {
            axis: 'z',
            min: 1.0,
            max: -1.0,
        };
        assert!(e
            .to_string()
            .contains("min.z = 1 is greater than max.z = -1"));
        assert_eq!(max_for_bits(64), u64::MAX);
    }
}
