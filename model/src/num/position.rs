//! Positions as 3 x 16-bit unsigned fixed-point codes relative to the scene's bounding box.
//!
//! The seed chapter's packets carry the intersection location `x` (Tables 7.2, 7.4) and the final
//! gather ray origin (Table 7.5) as "3 x 16 bits". This module defines those bits: a
//! [`PositionFrame`] fitted to the scene's bounding box maps world coordinates to [`QPos`] codes
//! with one *uniform* step on all three axes, so integer differences of codes are isotropic
//! distances (the photon processors' kd-tree arithmetic works on the codes directly).
//!
//! Mapping (see `docs/formats.md`, "Positions"): `code = round_ties_even((p - origin) / step)`
//! saturated to `0..=65535`, and back `p' = code * step + origin`, where `origin` is the box's
//! minimum corner and `step = longest extent / 65535`.

use fixed::types::U16F0;
use glam::DVec3;

use super::FormatError;

/// Number of steps across the longest axis of the box (codes 0 and 65535 are its two faces).
const STEPS: f64 = 65535.0;

/// A box may reach at most this many steps from the world origin, so that f64 keeps about 2^-13
/// of a step of precision in its coordinates and every code round-trips (see [`PositionFrame::fit`]).
const MAX_STEPS_FROM_ORIGIN: f64 = (1u64 << 40) as f64;

/// A quantised position: three unsigned 16-bit codes, in units of the frame's step from its origin.
#[derive(
    Clone, Copy, PartialEq, Eq, Hash, Debug, Default, serde::Serialize, serde::Deserialize,
)]
pub struct QPos {
    /// Code along x.
    pub x: u16,
    /// Code along y.
    pub y: u16,
    /// Code along z.
    pub z: u16,
}

/// The mapping between world coordinates and [`QPos`] codes for one scene.
///
/// Only constructible through [`PositionFrame::fit`] or [`PositionFrame::from_origin_step`] (also
/// when deserialised), so a frame always has a finite origin and a positive normal step.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "RawFrame")]
pub struct PositionFrame {
    origin: DVec3,
    step: f64,
}

/// Unvalidated serde form of [`PositionFrame`].
#[derive(serde::Deserialize)]
struct RawFrame {
    origin: DVec3,
    step: f64,
}

impl TryFrom<RawFrame> for PositionFrame {
    type Error = FormatError;
    fn try_from(raw: RawFrame) -> Result<Self, FormatError> {
        PositionFrame::from_origin_step(raw.origin, raw.step)
    }
}

const AXES: [char; 3] = ['x', 'y', 'z'];
const MIN_NAMES: [&str; 3] = [
    "bounding box min.x",
    "bounding box min.y",
    "bounding box min.z",
];
const MAX_NAMES: [&str; 3] = [
    "bounding box max.x",
    "bounding box max.y",
    "bounding box max.z",
];
const POS_NAMES: [&str; 3] = ["position.x", "position.y", "position.z"];

/// The first non-finite component of `v`, reported under `names`.
fn check_finite(v: DVec3, names: &[&'static str; 3]) -> Result<(), FormatError> {
    for (axis, &quantity) in names.iter().enumerate() {
        let value = v[axis];
        if !value.is_finite() {
            return Err(FormatError::NonFinite { quantity, value });
        }
    }
    Ok(())
}

impl PositionFrame {
    /// Fits a frame to the bounding box `min..=max`: `origin = min`,
    /// `step = max_element(max - min) / 65535`, the same step on every axis, so both faces of the
    /// longest axis are codes 0 and 65535 (shorter axes use only part of the code range).
    ///
    /// Errors: a non-finite corner component, `min > max` on an axis, a longest extent that is
    /// zero, not finite or too small for a normal f64 step, or a box farther than 2^40 steps from
    /// the world origin (f64 could not resolve its cells).
    pub fn fit(min: DVec3, max: DVec3) -> Result<Self, FormatError> {
        check_finite(min, &MIN_NAMES)?;
        check_finite(max, &MAX_NAMES)?;
        for (axis, &name) in AXES.iter().enumerate() {
            if min[axis] > max[axis] {
                return Err(FormatError::InvertedBox {
                    axis: name,
                    min: min[axis],
                    max: max[axis],
                });
            }
        }
        let extent = (max - min).max_element();
        let step = extent / STEPS;
        if !extent.is_finite() || !step.is_normal() {
            return Err(FormatError::DegenerateBox { min, max, extent });
        }
        let magnitude = min.abs().max(max.abs()).max_element();
        if magnitude > step * MAX_STEPS_FROM_ORIGIN {
            return Err(FormatError::BoxTooFarFromOrigin { magnitude, step });
        }
        Ok(Self { origin: min, step })
    }

    /// A frame with the given origin and step, validated as in [`PositionFrame::fit`] (finite
    /// origin, positive normal step, origin within 2^40 steps of the world origin).
    pub fn from_origin_step(origin: DVec3, step: f64) -> Result<Self, FormatError> {
        if !origin.is_finite() || !step.is_normal() || step < 0.0 {
            return Err(FormatError::InvalidFrame { origin, step });
        }
        let far = origin + DVec3::splat(step * STEPS);
        let magnitude = origin.abs().max(far.abs()).max_element();
        if !magnitude.is_finite() || magnitude > step * MAX_STEPS_FROM_ORIGIN {
            return Err(FormatError::BoxTooFarFromOrigin { magnitude, step });
        }
        Ok(Self { origin, step })
    }

    /// Size of one code step in scene units (the same on every axis).
    pub fn step(&self) -> f64 {
        self.step
    }

    /// World position of code (0, 0, 0): the bounding box's minimum corner.
    pub fn origin(&self) -> DVec3 {
        self.origin
    }

    /// Length covered by the code range on each axis, `65535 * step` (the longest box extent, up
    /// to f64 rounding). `Ravg` is stored divided by this.
    pub fn extent(&self) -> f64 {
        STEPS * self.step
    }

    /// The nearest code on each axis: `round_ties_even((p - origin) / step)`, saturated to
    /// `0..=65535` for points outside the box.
    ///
    /// Errors on a NaN or infinite component (naming the axis): a non-finite position is a bug
    /// upstream and must not become a valid-looking face code. Finite points however far away
    /// saturate.
    pub fn quantize(&self, p: DVec3) -> Result<QPos, FormatError> {
        check_finite(p, &POS_NAMES)?;
        let code = |axis: usize| {
            // (p - origin) can overflow to +-inf for huge finite p; the conversion saturates it.
            let t = (p[axis] - self.origin[axis]) / self.step;
            // U16F0 is exactly the unsigned 16.0 code: conversion from f64 rounds to nearest,
            // ties to even, and saturates at 0 and 65535 (t is never NaN here).
            U16F0::saturating_from_num(t).to_bits()
        };
        Ok(QPos {
            x: code(0),
            y: code(1),
            z: code(2),
        })
    }

    /// The world position a code stands for (the centre of its cell): `q * step + origin`,
    /// computed in f64 as one multiplication and one addition per axis.
    pub fn dequantize(&self, q: QPos) -> DVec3 {
        let axis =
            |code: u16, origin: f64| U16F0::from_bits(code).to_num::<f64>() * self.step + origin;
        DVec3::new(
            axis(q.x, self.origin.x),
            axis(q.y, self.origin.y),
            axis(q.z, self.origin.z),
        )
    }

    /// Largest distance on one axis between a point inside the box and its dequantised code:
    /// half a step (plus f64 rounding, below 2^-12 of a step; see `docs/formats.md`).
    pub fn max_error(&self) -> f64 {
        0.5 * self.step
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cornell() -> PositionFrame {
        PositionFrame::fit(DVec3::splat(-1.0), DVec3::splat(1.0)).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn cornell_box_step() {
        let f = cornell();
        assert_eq!(f.step(), 2.0 / 65535.0);
        assert_eq!(f.origin(), DVec3::splat(-1.0));
        assert_eq!(f.extent(), 2.0);
        assert_eq!(
            f.quantize(DVec3::splat(-1.0)),
            Ok(QPos { x: 0, y: 0, z: 0 })
        );
        assert_eq!(
            f.quantize(DVec3::splat(1.0)),
            Ok(QPos {
                x: 65535,
                y: 65535,
                z: 65535
            })
        );
        // The centre (0) lies exactly halfway between codes 32767 and 32768: ties to even.
        assert_eq!(f.quantize(DVec3::ZERO).map(|q| q.x), Ok(32768));
        assert_eq!(
            f.dequantize(QPos {
                x: 0,
                y: 65535,
                z: 0
            }),
            DVec3::new(-1.0, 1.0, -1.0)
        );
    }

    #[test]
    fn ties_go_to_even() {
        let f = PositionFrame::from_origin_step(DVec3::ZERO, 1.0).unwrap_or_else(|e| panic!("{e}"));
        let q = f
            .quantize(DVec3::new(0.5, 1.5, 2.5))
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(q, QPos { x: 0, y: 2, z: 2 });
        let q = f
            .quantize(DVec3::new(-0.5, 65534.5, 65535.5))
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            q,
            QPos {
                x: 0,
                y: 65534,
                z: 65535
            }
        );
    }

    #[test]
    fn saturation_and_errors() {
        let f = cornell();
        let q = f
            .quantize(DVec3::new(-5.0, 1e300, -f64::MAX))
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            q,
            QPos {
                x: 0,
                y: 65535,
                z: 0
            }
        );
        let q = f
            .quantize(DVec3::new(f64::MAX, 0.0, 0.0))
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(q.x, 65535);
        assert_eq!(
            f.quantize(DVec3::new(0.0, f64::NAN, 0.0))
                .err()
                .map(|e| e.to_string()),
            Some("position.y is NaN: only finite values can be encoded".to_string())
        );
        assert!(matches!(
            f.quantize(DVec3::new(0.0, 0.0, f64::NEG_INFINITY)),
            Err(FormatError::NonFinite {
                quantity: "position.z",
                ..
            })
        ));
    }

    #[test]
    fn fit_rejects_bad_boxes() {
        let one = DVec3::ONE;
        assert!(matches!(
            PositionFrame::fit(DVec3::new(0.0, f64::INFINITY, 0.0), one),
            Err(FormatError::NonFinite {
                quantity: "bounding box min.y",
                ..
            })
        ));
        assert!(matches!(
            PositionFrame::fit(DVec3::ZERO, DVec3::new(1.0, 1.0, f64::NAN)),
            Err(FormatError::NonFinite {
                quantity: "bounding box max.z",
                ..
            })
        ));
        assert!(matches!(
            PositionFrame::fit(DVec3::new(0.0, 2.0, 0.0), one),
            Err(FormatError::InvertedBox { axis: 'y', .. })
        ));
        assert!(matches!(
            PositionFrame::fit(one, one),
            Err(FormatError::DegenerateBox { .. })
        ));
        assert!(matches!(
            PositionFrame::fit(DVec3::splat(-f64::MAX), DVec3::splat(f64::MAX)),
            Err(FormatError::DegenerateBox { .. })
        ));
        assert!(matches!(
            PositionFrame::fit(DVec3::ZERO, DVec3::splat(1e-310)),
            Err(FormatError::DegenerateBox { .. })
        ));
        assert!(matches!(
            PositionFrame::fit(DVec3::splat(1e12), DVec3::splat(1e12 + 1.0)),
            Err(FormatError::BoxTooFarFromOrigin { .. })
        ));
        // A flat box (one zero extent) is fine: only the longest extent sets the step.
        assert!(PositionFrame::fit(DVec3::ZERO, DVec3::new(1.0, 0.0, 1.0)).is_ok());
        for step in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-320] {
            assert!(matches!(
                PositionFrame::from_origin_step(DVec3::ZERO, step),
                Err(FormatError::InvalidFrame { .. })
            ));
        }
    }

    #[test]
    fn serde_validates() {
        let f = cornell();
        let s = serde_json::to_string(&f).unwrap_or_default();
        let back: Result<PositionFrame, _> = serde_json::from_str(&s);
        assert_eq!(back.ok(), Some(f));
        let bad: Result<PositionFrame, _> =
            serde_json::from_str(r#"{"origin":[0.0,0.0,0.0],"step":-1.0}"#);
        assert!(bad.is_err());
    }
}
