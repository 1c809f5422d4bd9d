//! The 16-byte photon record (see `docs/photon_map.md`, "Photon record").
//!
//! One record is 128 bits, stored as 16 little-endian bytes (bit `b` of the record is bit `b % 8`
//! of byte `b / 8`). The field offsets are defined once, in [`RECORD_FIELDS`] and the `*_OFFSET`
//! constants; encoder and decoder both use them.
//!
//! | bits | field | format |
//! |---|---|---|
//! | 15:0, 31:16, 47:32 | `pos.x`, `pos.y`, `pos.z` | [`QPos`] codes |
//! | 63:48, 79:64, 95:80 | `power.r`, `power.g`, `power.b` | binary16, sign 0, finite |
//! | 111:96 | `ravg` | binary16 `R_avg / extent`; `0x7C00` (+inf) = no Ravg |
//! | 113:112 | `axis` | kd-tree split axis: 0 = x, 1 = y, 2 = z, 3 = leaf |
//! | 120:114 | `dir.theta` | 7-bit polar angle of the direction of travel |
//! | 127:121 | `dir.phi` | 7-bit azimuth of the direction of travel |

use std::f64::consts::{PI, TAU};

use glam::DVec3;

use super::PhotonError;
use crate::num::{Fp16, PositionFrame, QPos};

/// Size of one photon record in bytes.
pub const RECORD_BYTES: usize = 16;

/// Bits of the quantised photon direction's polar angle.
pub const DIR_THETA_BITS: u32 = 7;
/// Bits of the quantised photon direction's azimuth.
pub const DIR_PHI_BITS: u32 = 7;

/// Bit offset of `pos.x`, `pos.y`, `pos.z` (16 bits each).
pub const POS_OFFSET: [u32; 3] = [0, 16, 32];
/// Bit offset of `power.r`, `power.g`, `power.b` (binary16 each).
pub const POWER_OFFSET: [u32; 3] = [48, 64, 80];
/// Bit offset of `ravg` (binary16).
pub const RAVG_OFFSET: u32 = 96;
/// Bit offset of the 2-bit split axis.
pub const AXIS_OFFSET: u32 = 112;
/// Bit offset of the 7-bit `dir.theta`.
pub const DIR_THETA_OFFSET: u32 = 114;
/// Bit offset of the 7-bit `dir.phi`.
pub const DIR_PHI_OFFSET: u32 = 121;

/// The `ravg` bits meaning "this photon carries no Ravg" (+inf).
pub const NO_RAVG_BITS: u16 = 0x7C00;

/// One field of the record layout: name, bit offset (LSB first) and width.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RecordField {
    /// Field name as used in errors and in `docs/photon_map.md`.
    pub name: &'static str,
    /// Offset of the field's least significant bit within the 128-bit record.
    pub offset: u32,
    /// Width in bits.
    pub width: u32,
}

/// The record layout, LSB first; contiguous, covering all 128 bits.
pub const RECORD_FIELDS: [RecordField; 10] = [
    field("pos.x", POS_OFFSET[0], 16),
    field("pos.y", POS_OFFSET[1], 16),
    field("pos.z", POS_OFFSET[2], 16),
    field("power.r", POWER_OFFSET[0], 16),
    field("power.g", POWER_OFFSET[1], 16),
    field("power.b", POWER_OFFSET[2], 16),
    field("ravg", RAVG_OFFSET, 16),
    field("axis", AXIS_OFFSET, 2),
    field("dir.theta", DIR_THETA_OFFSET, DIR_THETA_BITS),
    field("dir.phi", DIR_PHI_OFFSET, DIR_PHI_BITS),
];

const fn field(name: &'static str, offset: u32, width: u32) -> RecordField {
    RecordField {
        name,
        offset,
        width,
    }
}

const POWER_NAMES: [&str; 3] = ["power.r", "power.g", "power.b"];

/// The kd-tree split axis stored in a record (2 bits).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, serde::Serialize, serde::Deserialize)]
pub enum Axis {
    /// Split on x (code 0).
    X = 0,
    /// Split on y (code 1).
    Y = 1,
    /// Split on z (code 2).
    Z = 2,
    /// The node has no children (code 3).
    Leaf = 3,
}

impl Axis {
    /// The axis from its 2-bit code (only the low two bits are used).
    pub fn from_code(code: u8) -> Axis {
        match code & 3 {
            0 => Axis::X,
            1 => Axis::Y,
            2 => Axis::Z,
            _ => Axis::Leaf,
        }
    }

    /// The 2-bit code.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The coordinate index (0, 1, 2) of a split axis, `None` for a leaf.
    pub fn index(self) -> Option<usize> {
        match self {
            Axis::Leaf => None,
            a => Some(a as usize),
        }
    }
}

/// A photon's direction of travel (`omega_in`, pointing into the surface it hit), quantised to
/// 7 + 7 bits of world-frame spherical coordinates with the conventions of [`crate::num::QDir`]:
/// theta from +z, `theta_code = round_even(theta / pi * 128)` saturated to 127; phi from +x
/// towards +y, `phi_code = round_even(phi / (2 pi) * 128) mod 128`; phi = 0 on the z axis.
#[derive(
    Clone, Copy, PartialEq, Eq, Hash, Debug, Default, serde::Serialize, serde::Deserialize,
)]
pub struct PhotonDir {
    theta: u8,
    phi: u8,
}

/// Unit of the integer direction and normal vectors: Q1.14 fixed point (`16384` = 1.0).
pub const Q14_ONE: i32 = 1 << 14;

const THETA_CODES: f64 = (1u32 << DIR_THETA_BITS) as f64;
const PHI_CODES: f64 = (1u32 << DIR_PHI_BITS) as f64;
const THETA_MAX: u8 = (1u8 << DIR_THETA_BITS) - 1;
const PHI_MASK: u8 = (1u8 << DIR_PHI_BITS) - 1;

impl PhotonDir {
    /// Worst-case angle (radians) between a unit direction and `decode(encode(d))`: with the
    /// half-steps `a = pi / 256` (theta) and `b = pi / 128` (phi), the haversine formula gives
    /// `gamma <= 2 asin(sqrt(sin^2(a/2) + sin^2(b/2))) = 0.027440` rad (1.572 degrees); the
    /// saturated last theta cell stays below `2a = 0.02454`. Rounded up by `1e-6`.
    pub const MAX_ANGULAR_ERROR: f64 = 0.027441;

    /// Encodes a direction (any finite non-zero length).
    pub fn encode(d: DVec3) -> Result<PhotonDir, PhotonError> {
        const NAMES: [&str; 3] = ["direction.x", "direction.y", "direction.z"];
        for (axis, &quantity) in NAMES.iter().enumerate() {
            if !d[axis].is_finite() {
                return Err(PhotonError::Value {
                    quantity,
                    value: d[axis],
                    reason: "must be finite",
                });
            }
        }
        if d == DVec3::ZERO {
            return Err(PhotonError::Value {
                quantity: "direction",
                value: 0.0,
                reason: "the zero vector has no direction",
            });
        }
        let rho = d.x.hypot(d.y);
        let theta = rho.atan2(d.z);
        let t = (theta / PI * THETA_CODES).round_ties_even();
        let theta_code = t.clamp(0.0, THETA_MAX as f64) as u8;
        let phi_code = if rho == 0.0 {
            0
        } else {
            let p = (d.y.atan2(d.x) / TAU * PHI_CODES).round_ties_even();
            // p is in [-64, 64]; modulo 128 wraps it to the code range.
            (p as i32).rem_euclid(1 << DIR_PHI_BITS) as u8
        };
        Ok(PhotonDir {
            theta: theta_code,
            phi: phi_code,
        })
    }

    /// A direction from its codes; errors if a code does not fit 7 bits.
    pub fn from_codes(theta: u8, phi: u8) -> Result<PhotonDir, PhotonError> {
        if theta > THETA_MAX {
            return Err(PhotonError::Field {
                field: "dir.theta",
                bits: theta.into(),
                reason: "does not fit 7 bits",
            });
        }
        if phi > PHI_MASK {
            return Err(PhotonError::Field {
                field: "dir.phi",
                bits: phi.into(),
                reason: "does not fit 7 bits",
            });
        }
        Ok(PhotonDir { theta, phi })
    }

    /// The 7-bit theta code.
    pub fn theta_code(self) -> u8 {
        self.theta
    }

    /// The 7-bit phi code.
    pub fn phi_code(self) -> u8 {
        self.phi
    }

    /// The unit vector at the code's angles `(theta_code pi / 128, phi_code 2 pi / 128)`.
    pub fn decode(self) -> DVec3 {
        let theta = self.theta as f64 * PI / THETA_CODES;
        let phi = self.phi as f64 * TAU / PHI_CODES;
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        DVec3::new(st * cp, st * sp, ct)
    }

    /// The unit vector in Q1.14 integers as the hardware computes it: sines and cosines from
    /// the gatherer's quarter-wave ROM, products rounded once
    /// ([`crate::gatherer::datapath::photon_dir_q14`]; docs/gatherer.md, "Datapath"). Used by
    /// the integer front-facing check and the energy table.
    pub fn to_q14(self) -> [i32; 3] {
        crate::gatherer::datapath::photon_dir_q14(self.theta, self.phi)
    }
}

/// `round_even(x * 16384)` for `|x| <= 1`.
pub(crate) fn q14(x: f64) -> i32 {
    (x * Q14_ONE as f64).round_ties_even() as i32
}

/// A photon as stored in the map: position, power, direction of travel, optional Ravg.
///
/// Fields are private so that every `Photon` is encodable: power channels are non-negative
/// finite binary16 (`+0` allowed, `-0` normalised to `+0`), and `ravg`, when present, is finite
/// and non-negative.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, serde::Serialize, serde::Deserialize)]
pub struct Photon {
    pos: QPos,
    power: [Fp16; 3],
    dir: PhotonDir,
    ravg: Option<Fp16>,
}

/// Checks a non-negative finite binary16 (after mapping `-0` to `+0`).
fn check_nonneg(field: &'static str, v: Fp16) -> Result<Fp16, PhotonError> {
    let bits = v.to_bits();
    if bits == 0x8000 {
        return Ok(Fp16::ZERO);
    }
    if bits & 0x8000 != 0 {
        return Err(PhotonError::Field {
            field,
            bits: bits.into(),
            reason: "must be non-negative",
        });
    }
    if !v.is_finite() {
        return Err(PhotonError::Field {
            field,
            bits: bits.into(),
            reason: "must be finite",
        });
    }
    Ok(v)
}

impl Photon {
    /// A photon from already quantised fields. Errors (naming the field) on a negative, NaN or
    /// infinite power channel or Ravg.
    pub fn new(
        pos: QPos,
        power: [Fp16; 3],
        dir: PhotonDir,
        ravg: Option<Fp16>,
    ) -> Result<Photon, PhotonError> {
        let mut p = [Fp16::ZERO; 3];
        for c in 0..3 {
            p[c] = check_nonneg(POWER_NAMES[c], power[c])?;
        }
        let ravg = match ravg {
            Some(r) => Some(check_nonneg("ravg", r)?),
            None => None,
        };
        Ok(Photon {
            pos,
            power: p,
            dir,
            ravg,
        })
    }

    /// A photon from world quantities: position (quantised in `frame`), RGB power (each
    /// `Fp16::from_f32`), direction of travel and the harmonic-mean distance `R_avg` in scene
    /// units (stored as `Fp16::from_f64(r / frame.extent())`, as `docs/formats.md` defines).
    pub fn from_world(
        frame: &PositionFrame,
        position: DVec3,
        power: [f32; 3],
        omega_in: DVec3,
        r_avg: Option<f64>,
    ) -> Result<Photon, PhotonError> {
        let pos = frame.quantize(position)?;
        let mut p = [Fp16::ZERO; 3];
        for c in 0..3 {
            if !(power[c].is_finite() && power[c] >= 0.0) {
                return Err(PhotonError::Value {
                    quantity: POWER_NAMES[c],
                    value: power[c].into(),
                    reason: "must be finite and non-negative",
                });
            }
            p[c] = Fp16::from_f32(power[c]);
            if !p[c].is_finite() {
                return Err(PhotonError::Value {
                    quantity: POWER_NAMES[c],
                    value: power[c].into(),
                    reason: "overflows binary16",
                });
            }
        }
        let ravg = match r_avg {
            None => None,
            Some(r) => {
                if !(r.is_finite() && r >= 0.0) {
                    return Err(PhotonError::Value {
                        quantity: "ravg",
                        value: r,
                        reason: "must be finite and non-negative",
                    });
                }
                let v = Fp16::from_f64(r / frame.extent());
                if !v.is_finite() {
                    return Err(PhotonError::Value {
                        quantity: "ravg",
                        value: r,
                        reason: "overflows binary16 after division by the frame's extent",
                    });
                }
                Some(v)
            }
        };
        Photon::new(pos, p, PhotonDir::encode(omega_in)?, ravg)
    }

    /// Quantised position.
    pub fn pos(&self) -> QPos {
        self.pos
    }

    /// Position as `[x, y, z]` codes.
    pub fn coords(&self) -> [u16; 3] {
        [self.pos.x, self.pos.y, self.pos.z]
    }

    /// RGB power (binary16, non-negative, finite).
    pub fn power(&self) -> [Fp16; 3] {
        self.power
    }

    /// Quantised direction of travel.
    pub fn dir(&self) -> PhotonDir {
        self.dir
    }

    /// `R_avg / extent` as binary16, if the photon carries it.
    pub fn ravg(&self) -> Option<Fp16> {
        self.ravg
    }
}

/// A photon together with the kd-tree split axis of its heap node: the full 16-byte record.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, serde::Serialize, serde::Deserialize)]
pub struct Record {
    /// The photon.
    pub photon: Photon,
    /// Split axis of the node (or [`Axis::Leaf`]).
    pub axis: Axis,
}

fn put(w: &mut u128, offset: u32, width: u32, value: u64) {
    let mask = (1u128 << width) - 1;
    *w |= (u128::from(value) & mask) << offset;
}

fn get(w: u128, offset: u32, width: u32) -> u64 {
    ((w >> offset) & ((1u128 << width) - 1)) as u64
}

impl Record {
    /// The 16 little-endian bytes of the record.
    pub fn encode(&self) -> [u8; RECORD_BYTES] {
        let p = &self.photon;
        let mut w = 0u128;
        for (a, c) in p.coords().into_iter().enumerate() {
            put(&mut w, POS_OFFSET[a], 16, c.into());
        }
        for (c, v) in p.power.into_iter().enumerate() {
            put(&mut w, POWER_OFFSET[c], 16, v.to_bits().into());
        }
        let ravg = p.ravg.map_or(NO_RAVG_BITS, Fp16::to_bits);
        put(&mut w, RAVG_OFFSET, 16, ravg.into());
        put(&mut w, AXIS_OFFSET, 2, self.axis.code().into());
        put(&mut w, DIR_THETA_OFFSET, DIR_THETA_BITS, p.dir.theta.into());
        put(&mut w, DIR_PHI_OFFSET, DIR_PHI_BITS, p.dir.phi.into());
        w.to_le_bytes()
    }

    /// Decodes 16 bytes. Errors (naming the field) on a wrong length, a power channel with the
    /// sign bit set or exponent 31, or a `ravg` that is negative or NaN (+inf means "no Ravg").
    /// Every other bit pattern is valid, and `encode(decode(b)) == b` whenever decoding succeeds.
    pub fn decode(bytes: &[u8]) -> Result<Record, PhotonError> {
        let arr: [u8; RECORD_BYTES] = bytes.try_into().map_err(|_| PhotonError::RecordLength {
            expected: RECORD_BYTES,
            got: bytes.len(),
        })?;
        let w = u128::from_le_bytes(arr);
        let c = |a: usize| get(w, POS_OFFSET[a], 16) as u16;
        let pos = QPos {
            x: c(0),
            y: c(1),
            z: c(2),
        };
        let mut power = [Fp16::ZERO; 3];
        for (ch, slot) in power.iter_mut().enumerate() {
            let bits = get(w, POWER_OFFSET[ch], 16) as u16;
            if bits & 0x8000 != 0 {
                return Err(PhotonError::Field {
                    field: POWER_NAMES[ch],
                    bits: bits.into(),
                    reason: "sign bit set (power must be non-negative, -0 included)",
                });
            }
            let v = Fp16::from_bits(bits);
            if !v.is_finite() {
                return Err(PhotonError::Field {
                    field: POWER_NAMES[ch],
                    bits: bits.into(),
                    reason: "infinite or NaN",
                });
            }
            *slot = v;
        }
        let rbits = get(w, RAVG_OFFSET, 16) as u16;
        let ravg = if rbits == NO_RAVG_BITS {
            None
        } else if rbits & 0x8000 != 0 {
            return Err(PhotonError::Field {
                field: "ravg",
                bits: rbits.into(),
                reason: "sign bit set (Ravg must be non-negative)",
            });
        } else if !Fp16::from_bits(rbits).is_finite() {
            return Err(PhotonError::Field {
                field: "ravg",
                bits: rbits.into(),
                reason: "NaN (only +inf, meaning no Ravg, is allowed)",
            });
        } else {
            Some(Fp16::from_bits(rbits))
        };
        let axis = Axis::from_code(get(w, AXIS_OFFSET, 2) as u8);
        let dir = PhotonDir {
            theta: get(w, DIR_THETA_OFFSET, DIR_THETA_BITS) as u8,
            phi: get(w, DIR_PHI_OFFSET, DIR_PHI_BITS) as u8,
        };
        Ok(Record {
            photon: Photon {
                pos,
                power,
                dir,
                ravg,
            },
            axis,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_contiguous_and_fills_16_bytes() {
        let mut next = 0;
        for f in RECORD_FIELDS {
            assert_eq!(f.offset, next, "{}", f.name);
            next += f.width;
        }
        assert_eq!(next as usize, 8 * RECORD_BYTES);
    }

    #[test]
    fn known_bits() {
        let photon = Photon::new(
            QPos {
                x: 0x1234,
                y: 0xABCD,
                z: 0xFFFF,
            },
            [Fp16::ONE, Fp16::ZERO, Fp16::MAX],
            PhotonDir::from_codes(0x55, 0x2A).unwrap_or_default(),
            None,
        );
        let rec = Record {
            photon: photon.unwrap_or_else(|e| panic!("{e}")),
            axis: Axis::Z,
        };
        let b = rec.encode();
        assert_eq!(
            b,
            [
                0x34, 0x12, 0xCD, 0xAB, 0xFF, 0xFF, 0x00, 0x3C, 0x00, 0x00, 0xFF, 0x7B, 0x00, 0x7C,
                // bits 112..128: axis 2 | theta 0x55 << 2 | phi 0x2A << 9 = 0x5556
                0x56, 0x55,
            ]
        );
        assert_eq!(Record::decode(&b), Ok(rec));
    }

    #[test]
    fn decode_errors_name_the_field() {
        let mut b = [0u8; 16];
        b[9] = 0x80; // power.g = -0
        let e = Record::decode(&b).err().map(|e| e.to_string());
        assert!(e.unwrap_or_default().contains("power.g"));
        let mut b = [0u8; 16];
        b[12] = 0x01;
        b[13] = 0x7C; // ravg NaN
        assert!(matches!(
            Record::decode(&b),
            Err(PhotonError::Field { field: "ravg", .. })
        ));
        assert!(matches!(
            Record::decode(&b[..15]),
            Err(PhotonError::RecordLength { got: 15, .. })
        ));
    }

    #[test]
    fn direction_axes() {
        let e = |x, y, z| PhotonDir::encode(DVec3::new(x, y, z)).unwrap_or_default();
        assert_eq!((e(0.0, 0.0, 1.0).theta, e(0.0, 0.0, 1.0).phi), (0, 0));
        assert_eq!(e(0.0, 0.0, -1.0).theta, 127);
        assert_eq!((e(0.0, 1.0, 0.0).theta, e(0.0, 1.0, 0.0).phi), (64, 32));
        assert_eq!(e(1.0, -1e-9, 0.0).phi, 0);
        assert_eq!(e(0.0, -1.0, 0.0).phi, 96);
        assert_eq!(
            PhotonDir::from_codes(64, 0).map(|d| d.to_q14()),
            Ok([16384, 0, 0])
        );
        assert!(PhotonDir::encode(DVec3::ZERO).is_err());
        assert!(PhotonDir::encode(DVec3::new(f64::NAN, 0.0, 1.0)).is_err());
        assert!(PhotonDir::from_codes(128, 0).is_err());
    }

    #[test]
    fn angular_error_bound() {
        let a = PI / 256.0;
        let b = PI / 128.0;
        let g = 2.0
            * ((a / 2.0).sin().powi(2) + (b / 2.0).sin().powi(2))
                .sqrt()
                .asin();
        assert!(g <= PhotonDir::MAX_ANGULAR_ERROR && g > PhotonDir::MAX_ANGULAR_ERROR - 2e-6);
        // A cell corner on the equator approaches the bound.
        let theta = PI / 2.0 + a * (1.0 - 1e-9);
        let phi = b * (1.0 - 1e-9);
        let d = DVec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        );
        let q = PhotonDir::encode(d).unwrap_or_default().decode();
        let err = d.angle_between(q);
        assert!(
            err <= PhotonDir::MAX_ANGULAR_ERROR && err > 0.999 * g,
            "{err}"
        );
    }
}
