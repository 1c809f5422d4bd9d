//! Directions as 2 x 16-bit (theta, phi) world-frame spherical coordinates.
//!
//! The seed chapter's packets carry the viewing direction `wo` (Tables 7.2, 7.4) and the final
//! gather direction `wi` (Table 7.5) as "2 x 16 bits", a (theta, phi) pair. This module defines
//! those bits (see `docs/formats.md`, "Directions"):
//!
//! - `theta = acos(d.z / |d|)` in `[0, pi]`, stored as the unsigned 0.16 fraction `theta / pi`:
//!   `theta_code = round_ties_even(theta / pi * 65536)` saturated to 65535, so `theta = pi` itself
//!   is not representable (the south pole decodes `pi / 65536` away from -z);
//! - `phi = atan2(d.y, d.x)` wrapped to `[0, 2 pi)`, stored as the fraction `phi / (2 pi)`:
//!   `phi_code = round_ties_even(phi / (2 pi) * 65536) mod 65536` (phi is periodic, so it wraps);
//! - on the z axis (`d.x = d.y = 0`) phi is undefined and encoded as 0.

use std::f64::consts::{PI, TAU};

use fixed::types::U0F16;
use glam::DVec3;

use super::FormatError;

/// A quantised direction: theta and phi as unsigned 0.16 fractions of `pi` and `2 pi`.
#[derive(
    Clone, Copy, PartialEq, Eq, Hash, Debug, Default, serde::Serialize, serde::Deserialize,
)]
pub struct QDir {
    /// `theta / pi` as a 0.16 fraction (0 = +z).
    pub theta: u16,
    /// `phi / (2 pi)` as a 0.16 fraction (0 = +x, 16384 = +y).
    pub phi: u16,
}

const DIR_NAMES: [&str; 3] = ["direction.x", "direction.y", "direction.z"];

impl QDir {
    /// Worst-case angle (radians) between a direction and `decode(encode(it))`.
    ///
    /// With half-steps `a = pi / 131072` in theta and `b = pi / 65536` in phi, the haversine
    /// formula gives `hav(gamma) = hav(dtheta) + sin(theta) sin(theta') hav(dphi)
    /// <= hav(a) + hav(b)`, so `gamma <= 2 asin(sqrt(sin^2(a/2) + sin^2(b/2)))
    /// = 5.359508309e-5` (about `sqrt(5) * a`, approached on the equator). The saturated cell at
    /// the south pole errs by at most `2a = 4.79e-5` in theta with `sin(theta) <= sin(2a)`, which
    /// stays below that. The constant rounds the bound up by 5e-10 rad, far more than the f64 and
    /// libm errors (about 1e-15 rad). Derivation in `docs/formats.md`.
    pub const MAX_ANGULAR_ERROR: f64 = 5.3596e-5;

    /// Encodes a direction (any non-zero length: the angles do not depend on it).
    ///
    /// Errors on a NaN or infinite component (naming it) and on the zero vector.
    pub fn encode(d: DVec3) -> Result<QDir, FormatError> {
        for (axis, &quantity) in DIR_NAMES.iter().enumerate() {
            let value = d[axis];
            if !value.is_finite() {
                return Err(FormatError::NonFinite { quantity, value });
            }
        }
        if d.x == 0.0 && d.y == 0.0 && d.z == 0.0 {
            return Err(FormatError::ZeroDirection);
        }
        let rho = d.x.hypot(d.y);
        // atan2(rho, z) equals acos(z / |d|) but needs no normalisation and stays well
        // conditioned at the poles, where acos loses half its digits.
        let theta = rho.atan2(d.z);
        // U0F16 from f64 rounds to nearest, ties to even; saturating maps theta/pi >= 1 - 2^-17
        // (including theta = pi) to 65535.
        let theta_code = U0F16::saturating_from_num(theta / PI).to_bits();
        let phi_code = if rho == 0.0 {
            // On the z axis phi is undefined (and atan2(+-0, +-0) would depend on zero signs).
            0
        } else {
            // atan2 gives (-pi, pi]; wrapping the fraction modulo 1 is phi mod 2 pi, including
            // the code 65536 that rounding just below 2 pi would produce.
            U0F16::wrapping_from_num(d.y.atan2(d.x) / TAU).to_bits()
        };
        Ok(QDir {
            theta: theta_code,
            phi: phi_code,
        })
    }

    /// The unit vector at the code's exact angles: `(sin t cos p, sin t sin p, cos t)`.
    pub fn decode(self) -> DVec3 {
        let (st, ct) = self.theta().sin_cos();
        let (sp, cp) = self.phi().sin_cos();
        DVec3::new(st * cp, st * sp, ct)
    }

    /// The polar angle `theta_code / 65536 * pi`, in `[0, pi)`.
    pub fn theta(self) -> f64 {
        U0F16::from_bits(self.theta).to_num::<f64>() * PI
    }

    /// The azimuth `phi_code / 65536 * 2 pi`, in `[0, 2 pi)`.
    pub fn phi(self) -> f64 {
        U0F16::from_bits(self.phi).to_num::<f64>() * TAU
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enc(x: f64, y: f64, z: f64) -> QDir {
        QDir::encode(DVec3::new(x, y, z)).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn axes() {
        assert_eq!(enc(0.0, 0.0, 1.0), QDir { theta: 0, phi: 0 });
        assert_eq!(
            enc(0.0, 0.0, -3.0),
            QDir {
                theta: 65535,
                phi: 0
            }
        );
        assert_eq!(
            enc(-0.0, -0.0, -1.0),
            QDir {
                theta: 65535,
                phi: 0
            }
        );
        assert_eq!(
            enc(1.0, 0.0, 0.0),
            QDir {
                theta: 32768,
                phi: 0
            }
        );
        assert_eq!(
            enc(0.0, 1.0, 0.0),
            QDir {
                theta: 32768,
                phi: 16384
            }
        );
        assert_eq!(
            enc(-1.0, 0.0, 0.0),
            QDir {
                theta: 32768,
                phi: 32768
            }
        );
        assert_eq!(
            enc(-1.0, -0.0, 0.0),
            QDir {
                theta: 32768,
                phi: 32768
            }
        );
        assert_eq!(
            enc(0.0, -1.0, 0.0),
            QDir {
                theta: 32768,
                phi: 49152
            }
        );
        // Just below +x (phi slightly under 2 pi) wraps to code 0.
        assert_eq!(enc(1.0, -1e-9, 0.0).phi, 0);
        assert_eq!(
            enc(1.0, 1e-300, 1e-300),
            QDir {
                theta: 32768,
                phi: 0
            }
        );
        // Scale does not matter, down to subnormals and up to f64::MAX.
        assert_eq!(enc(1e-310, 1e-310, 0.0), enc(f64::MAX, f64::MAX, 0.0));
    }

    #[test]
    fn errors() {
        assert_eq!(QDir::encode(DVec3::ZERO), Err(FormatError::ZeroDirection));
        assert_eq!(
            QDir::encode(DVec3::new(-0.0, 0.0, -0.0)),
            Err(FormatError::ZeroDirection)
        );
        assert!(matches!(
            QDir::encode(DVec3::new(0.0, f64::NAN, 1.0)),
            Err(FormatError::NonFinite {
                quantity: "direction.y",
                ..
            })
        ));
        assert!(matches!(
            QDir::encode(DVec3::new(f64::INFINITY, 0.0, 1.0)),
            Err(FormatError::NonFinite {
                quantity: "direction.x",
                ..
            })
        ));
    }

    #[test]
    fn decode_is_unit_and_angles_exact() {
        let q = QDir {
            theta: 16384,
            phi: 8192,
        };
        assert_eq!(q.theta(), PI / 4.0);
        assert_eq!(q.phi(), PI / 4.0);
        let d = q.decode();
        assert!((d.length() - 1.0).abs() < 1e-15);
        assert!((d - DVec3::new(0.5, 0.5, 0.5f64.sqrt())).length() < 1e-15);
        // The north pole decodes to +z whatever phi (x and y may be -0, which compares equal).
        assert_eq!(
            QDir {
                theta: 0,
                phi: 40000
            }
            .decode(),
            DVec3::Z
        );
    }

    #[test]
    fn max_error_constant_matches_derivation() {
        let a = PI / 131072.0;
        let b = PI / 65536.0;
        let bound = 2.0
            * ((a / 2.0).sin().powi(2) + (b / 2.0).sin().powi(2))
                .sqrt()
                .asin();
        assert!((bound - 5.359508309e-5).abs() < 1e-13, "{bound:e}");
        assert!(QDir::MAX_ANGULAR_ERROR >= bound);
        assert!(QDir::MAX_ANGULAR_ERROR - bound < 1e-9);
        // The saturated south-pole cell stays below it.
        assert!(2.0 * a < bound);
    }
}
