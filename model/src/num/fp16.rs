//! IEEE 754 binary16 ("fp16"): the project's one definition of 16-bit floating-point values and
//! arithmetic.
//!
//! The seed chapter's packets (Tables 7.2-7.6) carry colours and weights (`Wacc`, `WIC`,
//! `FPpart`, `Epart`), `Ravg` and the energy table `pLi` as 16-bit floats; this type is their
//! value and [`Fp16::add`] / [`Fp16::mul`] are the bit-exact behaviour the RTL units
//! `pm_fp16_add` / `pm_fp16_mul` must reproduce (see `docs/formats.md`, section "fp16").
//!
//! Rules, all independent of the host CPU:
//! - round to nearest, ties to even; subnormals kept (no flush to zero); overflow to +-inf;
//! - every NaN the model produces is the canonical quiet NaN `0x7E00`;
//! - `add` / `mul` are the exact result rounded once: the operands are widened exactly to f32,
//!   the f32 operation rounds (f32's 24-bit significand is at least 2 x 11 + 2, so that rounding
//!   followed by the rounding to binary16 equals one correct rounding), then one RNE to binary16.

use std::fmt;

/// Sign bit of the binary16 encoding.
const SIGN: u16 = 0x8000;
/// Exponent field mask (also the bits of +inf).
const EXP_MASK: u16 = 0x7C00;
/// Fraction field mask.
const FRAC_MASK: u16 = 0x03FF;

/// An IEEE binary16 value held as its raw bits (what travels on the wires).
///
/// Equality and hashing are on the bits, as a testbench compares them: `+0 != -0` and a NaN
/// equals only the same NaN bits. `Default` is `+0`.
#[derive(
    Clone, Copy, PartialEq, Eq, Hash, Debug, Default, serde::Serialize, serde::Deserialize,
)]
pub struct Fp16(u16);

/// The IEEE class of an [`Fp16`], in number-line order (NaN last).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Fp16Class {
    /// `0xFC00`.
    NegInfinity,
    /// Negative, biased exponent 1..=30.
    NegNormal,
    /// Negative, exponent 0, fraction non-zero.
    NegSubnormal,
    /// `0x8000`.
    NegZero,
    /// `0x0000`.
    PosZero,
    /// Positive, exponent 0, fraction non-zero.
    PosSubnormal,
    /// Positive, biased exponent 1..=30.
    PosNormal,
    /// `0x7C00`.
    PosInfinity,
    /// Exponent 31, fraction non-zero (any sign and payload).
    Nan,
}

impl Fp16 {
    /// Bits of the one NaN the model ever produces (quiet, positive, payload 0).
    pub const CANONICAL_NAN_BITS: u16 = 0x7E00;
    /// The canonical NaN.
    pub const NAN: Fp16 = Fp16(Self::CANONICAL_NAN_BITS);
    /// +0.
    pub const ZERO: Fp16 = Fp16(0x0000);
    /// -0.
    pub const NEG_ZERO: Fp16 = Fp16(SIGN);
    /// 1.0.
    pub const ONE: Fp16 = Fp16(0x3C00);
    /// +inf.
    pub const INFINITY: Fp16 = Fp16(EXP_MASK);
    /// -inf.
    pub const NEG_INFINITY: Fp16 = Fp16(SIGN | EXP_MASK);
    /// Largest finite value, 65504.
    pub const MAX: Fp16 = Fp16(0x7BFF);
    /// Smallest positive subnormal, 2^-24.
    pub const MIN_POSITIVE_SUBNORMAL: Fp16 = Fp16(0x0001);
    /// Largest subnormal, 1023 x 2^-24.
    pub const MAX_SUBNORMAL: Fp16 = Fp16(0x03FF);
    /// Smallest positive normal, 2^-14.
    pub const MIN_POSITIVE_NORMAL: Fp16 = Fp16(0x0400);

    /// The value with exactly these bits (any NaN payload is kept).
    pub const fn from_bits(bits: u16) -> Fp16 {
        Fp16(bits)
    }

    /// The raw bits.
    pub const fn to_bits(self) -> u16 {
        self.0
    }

    /// Rounds an f32 to binary16 (nearest, ties to even), keeping subnormals, overflowing to
    /// +-inf; any NaN becomes the canonical NaN.
    pub fn from_f32(x: f32) -> Fp16 {
        if x.is_nan() {
            // `half` would keep (part of) the payload, and its F16C and software paths differ.
            return Self::NAN;
        }
        Fp16(half::f16::from_f32(x).to_bits())
    }

    /// Rounds an f64 to binary16 once (nearest, ties to even), with the same NaN, overflow and
    /// subnormal rules as [`Fp16::from_f32`].
    ///
    /// Written with integer operations because going through f32 rounds twice (e.g. a value just
    /// above an f16 midpoint can round down onto the midpoint in f32, then to even in f16).
    pub fn from_f64(x: f64) -> Fp16 {
        let bits = x.to_bits();
        let sign = ((bits >> 48) as u16) & SIGN;
        let biased = ((bits >> 52) & 0x7FF) as i32;
        let frac = bits & ((1u64 << 52) - 1);
        if biased == 0x7FF {
            return if frac == 0 {
                Fp16(sign | EXP_MASK)
            } else {
                Self::NAN
            };
        }
        // f64 subnormals (< 2^-1022) are far below half the smallest f16 subnormal (2^-25).
        if biased == 0 {
            return Fp16(sign);
        }
        let e = biased - 1023; // value = m * 2^(e - 52), m has 53 bits
        if e >= 16 {
            // >= 2^16, beyond MAX + half an ulp (65520).
            return Fp16(sign | EXP_MASK);
        }
        if e < -25 {
            // < 2^-25 = half the smallest subnormal: rounds to zero.
            return Fp16(sign);
        }
        let m = frac | (1u64 << 52);
        // Keep 11 significant bits for normals; fewer below 2^-14 so the result is a multiple of
        // 2^-24 (subnormal grid). shift is in 42..=53.
        let shift = 42 + (-14 - e).max(0) as u32;
        let mut q = m >> shift;
        let rem = m & ((1u64 << shift) - 1);
        let half = 1u64 << (shift - 1);
        if rem > half || (rem == half && (q & 1) == 1) {
            q += 1;
        }
        let magnitude = if e >= -14 {
            // q in 1024..=2048 includes the hidden bit; adding it to (biased exponent - 1) lets a
            // carry out of the significand bump the exponent (and reach 0x7C00 = inf).
            (((e + 14) as u64) << 10) + q
        } else {
            // Subnormal (or, with q == 1024 after rounding, the smallest normal 0x0400).
            q
        };
        Fp16(sign | magnitude as u16)
    }

    /// The exact value as f32. A NaN keeps its sign and payload (shifted into the top of the f32
    /// fraction), so no information is lost; arithmetic never depends on it.
    pub fn to_f32(self) -> f32 {
        let sign = u32::from(self.0 & SIGN) << 16;
        let exp = u32::from((self.0 & EXP_MASK) >> 10);
        let frac = u32::from(self.0 & FRAC_MASK);
        match exp {
            0 => {
                // Subnormal or zero: frac * 2^-24, exact in f32 (a normal f32).
                let mag = frac as f32 * f32::from_bits(0x3380_0000); // 2^-24
                f32::from_bits(sign | mag.to_bits())
            }
            31 => f32::from_bits(sign | 0x7F80_0000 | (frac << 13)),
            _ => f32::from_bits(sign | ((exp + 112) << 23) | (frac << 13)),
        }
    }

    /// The exact value as f64.
    pub fn to_f64(self) -> f64 {
        f64::from(self.to_f32())
    }

    /// `self + rhs`, the exact sum rounded once to binary16 (RNE). Any NaN operand and
    /// `inf + (-inf)` give the canonical NaN; `x + (-x) = +0`, `(-0) + (-0) = -0`.
    #[allow(clippy::should_implement_trait)] // `Add` is implemented too and delegates here.
    pub fn add(self, rhs: Fp16) -> Fp16 {
        // The f32 sum of two binary16 values followed by one RNE to binary16 is the correctly
        // rounded binary16 sum; f32 arithmetic is IEEE RNE on every Rust target.
        Self::from_f32(self.to_f32() + rhs.to_f32())
    }

    /// `self - rhs`, i.e. `self + (-rhs)` with the same rounding and NaN rules as [`Fp16::add`].
    #[allow(clippy::should_implement_trait)] // `Sub` is implemented too and delegates here.
    pub fn sub(self, rhs: Fp16) -> Fp16 {
        Self::from_f32(self.to_f32() - rhs.to_f32())
    }

    /// `self * rhs`, the exact product rounded once to binary16 (RNE). Any NaN operand and
    /// `0 * inf` give the canonical NaN; the sign of a zero or underflowed product is the XOR of
    /// the operand signs.
    #[allow(clippy::should_implement_trait)] // `Mul` is implemented too and delegates here.
    pub fn mul(self, rhs: Fp16) -> Fp16 {
        // 11 x 11 significand bits fit f32's 24, and exponents stay in f32's normal range:
        // the f32 product is exact, so only the final conversion rounds.
        Self::from_f32(self.to_f32() * rhs.to_f32())
    }

    /// The IEEE class.
    pub fn class(self) -> Fp16Class {
        let neg = self.0 & SIGN != 0;
        let exp = self.0 & EXP_MASK;
        let frac = self.0 & FRAC_MASK;
        match (exp, frac, neg) {
            (EXP_MASK, 0, false) => Fp16Class::PosInfinity,
            (EXP_MASK, 0, true) => Fp16Class::NegInfinity,
            (EXP_MASK, _, _) => Fp16Class::Nan,
            (0, 0, false) => Fp16Class::PosZero,
            (0, 0, true) => Fp16Class::NegZero,
            (0, _, false) => Fp16Class::PosSubnormal,
            (0, _, true) => Fp16Class::NegSubnormal,
            (_, _, false) => Fp16Class::PosNormal,
            (_, _, true) => Fp16Class::NegNormal,
        }
    }

    /// True for every NaN encoding (exponent 31, fraction non-zero).
    pub fn is_nan(self) -> bool {
        self.0 & EXP_MASK == EXP_MASK && self.0 & FRAC_MASK != 0
    }

    /// True unless this is a NaN other than `0x7E00`.
    pub fn is_canonical(self) -> bool {
        !self.is_nan() || self.0 == Self::CANONICAL_NAN_BITS
    }

    /// The same value with any NaN replaced by the canonical NaN.
    pub fn canonicalize(self) -> Fp16 {
        if self.is_nan() {
            Self::NAN
        } else {
            self
        }
    }

    /// True for zeros, subnormals and normals.
    pub fn is_finite(self) -> bool {
        self.0 & EXP_MASK != EXP_MASK
    }

    /// The sign bit (also for zeros and NaNs).
    pub fn is_sign_negative(self) -> bool {
        self.0 & SIGN != 0
    }

    /// Position on the ordered line of non-NaN values: `-0` and `+0` both map to 0, +inf is the
    /// value after MAX.
    fn ordinal(self) -> Option<i32> {
        if self.is_nan() {
            return None;
        }
        let mag = i32::from(self.0 & !SIGN);
        Some(if self.is_sign_negative() { -mag } else { mag })
    }

    /// How many representable steps separate `self` and `other` on the ordered number line.
    ///
    /// `+0` and `-0` are the same point (distance 0), so the smallest subnormals of opposite
    /// signs are 2 apart; +-inf counts as the value after +-MAX; `None` if either is NaN.
    pub fn ulp_distance(self, other: Fp16) -> Option<u32> {
        Some((self.ordinal()? - other.ordinal()?).unsigned_abs())
    }

    /// Hex bits, value and class, for mismatch reports: `0x3e00 (1.5, normal)`.
    pub fn describe(self) -> String {
        let class = match self.class() {
            Fp16Class::NegInfinity | Fp16Class::PosInfinity => "infinity",
            Fp16Class::NegNormal | Fp16Class::PosNormal => "normal",
            Fp16Class::NegSubnormal | Fp16Class::PosSubnormal => "subnormal",
            Fp16Class::NegZero | Fp16Class::PosZero => "zero",
            Fp16Class::Nan if self.is_canonical() => "canonical NaN",
            Fp16Class::Nan => "non-canonical NaN",
        };
        format!("{:#06x} ({self}, {class})", self.0)
    }
}

impl fmt::Display for Fp16 {
    /// The value as a decimal (`1.5`, `-0`, `0.0999755859375`), `inf`, `-inf` or `NaN`; width and
    /// precision flags apply as for f64.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.class() {
            Fp16Class::Nan => f.pad("NaN"),
            Fp16Class::PosInfinity => f.pad("inf"),
            Fp16Class::NegInfinity => f.pad("-inf"),
            // Every binary16 value is exact in f64; f64's shortest round-trip decimal is then
            // the exact value or within f64 precision of it (never a shorter f16 alias).
            _ => fmt::Display::fmt(&self.to_f64(), f),
        }
    }
}

impl std::ops::Add for Fp16 {
    type Output = Fp16;
    fn add(self, rhs: Fp16) -> Fp16 {
        Fp16::add(self, rhs)
    }
}

impl std::ops::Sub for Fp16 {
    type Output = Fp16;
    fn sub(self, rhs: Fp16) -> Fp16 {
        Fp16::sub(self, rhs)
    }
}

impl std::ops::Mul for Fp16 {
    type Output = Fp16;
    fn mul(self, rhs: Fp16) -> Fp16 {
        Fp16::mul(self, rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The special operands of test (b): every class boundary, both signs, NaN payloads.
    fn specials() -> Vec<Fp16> {
        let mut v = Vec::new();
        for mag in [0x0000, 0x0001, 0x03FF, 0x0400, 0x3C00, 0x7BFF, 0x7C00] {
            v.push(Fp16(mag));
            v.push(Fp16(mag | SIGN));
        }
        // Quiet and signalling NaNs, both signs, various payloads.
        v.extend(
            [
                0x7E00, 0xFE00, 0x7C01, 0xFC01, 0x7FFF, 0xFFFF, 0x7D55, 0x7E01,
            ]
            .map(Fp16),
        );
        v
    }

    /// The exact real result of `a op b` for non-NaN specials, computed in f64 (exact for these
    /// operands: products need 22 bits, sums of these values fit 53 bits), then one rounding.
    fn reference(a: Fp16, b: Fp16, mul: bool) -> Fp16 {
        if a.is_nan() || b.is_nan() {
            return Fp16::NAN;
        }
        let r = if mul {
            a.to_f64() * b.to_f64()
        } else {
            a.to_f64() + b.to_f64()
        };
        Fp16::from_f64(r)
    }

    #[test]
    fn constants() {
        assert_eq!(Fp16::NAN.to_bits(), 0x7E00);
        assert!(Fp16::NAN.is_nan() && Fp16::NAN.is_canonical());
        assert_eq!(Fp16::MAX.to_f64(), 65504.0);
        assert_eq!(Fp16::ONE.to_f64(), 1.0);
        assert_eq!(Fp16::MIN_POSITIVE_SUBNORMAL.to_f64(), 2f64.powi(-24));
        assert_eq!(Fp16::MIN_POSITIVE_NORMAL.to_f64(), 2f64.powi(-14));
        assert_eq!(Fp16::MAX_SUBNORMAL.to_f64(), 1023.0 * 2f64.powi(-24));
        assert_eq!(Fp16::INFINITY.to_f32(), f32::INFINITY);
        assert_eq!(Fp16::NEG_INFINITY.to_f32(), f32::NEG_INFINITY);
        assert_eq!(Fp16::default(), Fp16::ZERO);
        assert!(Fp16::NEG_ZERO.to_f32().is_sign_negative() && Fp16::NEG_ZERO.to_f32() == 0.0);
    }

    /// Test (b): every pair of special operands, both operations, against exact arithmetic.
    #[test]
    fn special_pairs() {
        for &a in &specials() {
            for &b in &specials() {
                for mul in [false, true] {
                    let got = if mul { a.mul(b) } else { a.add(b) };
                    let want = reference(a, b, mul);
                    let op = if mul { "*" } else { "+" };
                    assert_eq!(
                        got,
                        want,
                        "{} {op} {}: got {}, want {}",
                        a.describe(),
                        b.describe(),
                        got.describe(),
                        want.describe()
                    );
                }
            }
        }
    }

    /// Any binary16 sum or product is exact in f64 (sums span at most 2^16 / 2^-24, i.e. 40 + 11
    /// bits; products have 22 bits), so exact f64 arithmetic followed by the single rounding of
    /// `from_f64` is an independent reference for `add` / `mul` / `sub` on random bits.
    #[test]
    fn random_ops_match_exact_f64_reference() {
        use rand::{Rng, SeedableRng};
        let mut rng =
            rand_pcg::Pcg64::seed_from_u64(crate::num::test_seed("fp16 exact f64 reference"));
        for _ in 0..1_000_000 {
            let a = Fp16(rng.random());
            let b = Fp16(rng.random());
            let neg_b = Fp16(b.0 ^ SIGN);
            for (got, want, op) in [
                (a.add(b), reference(a, b, false), "+"),
                (a.mul(b), reference(a, b, true), "*"),
                (a.sub(b), reference(a, neg_b, false), "-"),
            ] {
                assert_eq!(
                    got,
                    want,
                    "{} {op} {}: got {}",
                    a.describe(),
                    b.describe(),
                    got.describe()
                );
            }
        }
    }

    #[test]
    fn signed_zeros_and_invalid() {
        let z = Fp16::ZERO;
        let nz = Fp16::NEG_ZERO;
        assert_eq!(z + nz, z);
        assert_eq!(nz + z, z);
        assert_eq!(nz + nz, nz);
        assert_eq!(Fp16::ONE + Fp16::from_bits(0xBC00), z); // 1 + (-1) = +0
        assert_eq!(Fp16::ONE - Fp16::ONE, z);
        assert_eq!(nz - z, nz);
        assert_eq!(nz * Fp16::ONE, nz);
        assert_eq!(nz * nz, z);
        // Underflowing product keeps the XOR sign.
        let tiny = Fp16::MIN_POSITIVE_SUBNORMAL;
        assert_eq!(tiny * Fp16::from_bits(tiny.to_bits() | SIGN), nz);
        assert_eq!((Fp16::INFINITY + Fp16::NEG_INFINITY).to_bits(), 0x7E00);
        assert_eq!((Fp16::INFINITY - Fp16::INFINITY).to_bits(), 0x7E00);
        assert_eq!((Fp16::ZERO * Fp16::NEG_INFINITY).to_bits(), 0x7E00);
        assert_eq!((Fp16::from_bits(0xFC01) + Fp16::ONE).to_bits(), 0x7E00);
        assert_eq!((Fp16::ONE * Fp16::from_bits(0x7D55)).to_bits(), 0x7E00);
        // Overflow and the largest sum that still rounds to MAX.
        assert_eq!(Fp16::MAX + Fp16::MAX, Fp16::INFINITY);
        assert_eq!(Fp16::MAX + Fp16::from_f32(15.0), Fp16::MAX);
        assert_eq!(Fp16::MAX + Fp16::from_f32(16.0), Fp16::INFINITY); // tie to even -> inf
    }

    #[test]
    fn from_f64_hand_cases() {
        let cases: [(f64, u16); 16] = [
            (0.0, 0x0000),
            (-0.0, 0x8000),
            (1.0, 0x3C00),
            (65504.0, 0x7BFF),
            (65519.999, 0x7BFF),
            (65520.0, 0x7C00), // tie between MAX and 2^16: to even (inf)
            (-1e300, 0xFC00),
            (f64::INFINITY, 0x7C00),
            (2f64.powi(-24), 0x0001),
            (2f64.powi(-25), 0x0000), // tie: to even (0)
            (2f64.powi(-25) * (1.0 + f64::EPSILON), 0x0001), // just above the tie
            (3.0 * 2f64.powi(-25), 0x0002), // tie between 1 and 2: to even
            (f64::MIN_POSITIVE / 2.0, 0x0000), // f64 subnormal
            (1.0 + 2f64.powi(-11), 0x3C00), // tie: to even (1.0)
            (1.0 + 3.0 * 2f64.powi(-11), 0x3C02), // tie: to even (upwards)
            (2f64.powi(-14) * (1.0 - 2f64.powi(-12)), 0x0400), // rounds up into the normals
        ];
        for (x, bits) in cases {
            assert_eq!(Fp16::from_f64(x).to_bits(), bits, "from_f64({x:e})");
        }
        // Double rounding through f32 gets this one wrong: 1 + 2^-11 + 2^-40 is above the tie.
        let x = 1.0 + 2f64.powi(-11) + 2f64.powi(-40);
        assert_eq!(Fp16::from_f64(x).to_bits(), 0x3C01);
        assert_eq!(Fp16::from_f32(x as f32).to_bits(), 0x3C00);
        assert_eq!(Fp16::from_f64(f64::NAN).to_bits(), 0x7E00);
        assert_eq!(Fp16::from_f64(-f64::NAN).to_bits(), 0x7E00);
        assert_eq!(
            Fp16::from_f32(f32::from_bits(0xFFC0_0001)).to_bits(),
            0x7E00
        );
    }

    /// Test (d): every bit pattern, exhaustively.
    #[test]
    fn exhaustive_round_trip_class_and_ulp() {
        let mut prev: Option<Fp16> = None;
        for bits in 0..=u16::MAX {
            let x = Fp16::from_bits(bits);
            assert_eq!(x.to_bits(), bits);
            let class = x.class();
            let f = x.to_f32();
            if x.is_nan() {
                assert_eq!(class, Fp16Class::Nan);
                assert!(f.is_nan());
                assert_eq!(Fp16::from_f32(f).to_bits(), 0x7E00);
                assert_eq!(Fp16::from_f64(x.to_f64()).to_bits(), 0x7E00);
                assert_eq!(x.is_canonical(), bits == 0x7E00);
                assert_eq!(x.canonicalize(), Fp16::NAN);
                assert_eq!(x.ulp_distance(Fp16::ONE), None);
                assert_eq!(Fp16::ONE.ulp_distance(x), None);
                continue;
            }
            assert!(x.is_canonical());
            assert_eq!(x.canonicalize(), x);
            // Exact widening: agrees with `half` and round-trips through f32 and f64.
            assert_eq!(f.to_bits(), half::f16::from_bits(bits).to_f32().to_bits());
            assert_eq!(x.to_f64().to_bits(), f64::from(f).to_bits());
            assert_eq!(Fp16::from_f32(f), x);
            assert_eq!(Fp16::from_f64(x.to_f64()), x);
            let want = match (f.is_sign_negative(), f.classify()) {
                (true, std::num::FpCategory::Infinite) => Fp16Class::NegInfinity,
                (false, std::num::FpCategory::Infinite) => Fp16Class::PosInfinity,
                (true, std::num::FpCategory::Zero) => Fp16Class::NegZero,
                (false, std::num::FpCategory::Zero) => Fp16Class::PosZero,
                (neg, _) if x.to_bits() & EXP_MASK == 0 => {
                    if neg {
                        Fp16Class::NegSubnormal
                    } else {
                        Fp16Class::PosSubnormal
                    }
                }
                (true, _) => Fp16Class::NegNormal,
                (false, _) => Fp16Class::PosNormal,
            };
            assert_eq!(class, want, "{}", x.describe());
            assert_eq!(x.is_finite(), f.is_finite());
            assert_eq!(x.ulp_distance(x), Some(0));
            // Positive values: consecutive bit patterns are consecutive on the line.
            if bits <= 0x7C00 {
                if let Some(p) = prev {
                    assert_eq!(p.ulp_distance(x), Some(1));
                    assert!(p.to_f64() < x.to_f64());
                }
                prev = Some(x);
                let neg = Fp16::from_bits(bits | SIGN);
                assert_eq!(neg.ulp_distance(x), Some(2 * u32::from(bits)));
            }
        }
        assert_eq!(Fp16::ZERO.ulp_distance(Fp16::NEG_ZERO), Some(0));
        assert_eq!(Fp16::MAX.ulp_distance(Fp16::INFINITY), Some(1));
        assert_eq!(
            Fp16::NEG_INFINITY.ulp_distance(Fp16::INFINITY),
            Some(2 * 0x7C00)
        );
    }

    #[test]
    fn display_and_describe() {
        assert_eq!(Fp16::from_bits(0x3E00).describe(), "0x3e00 (1.5, normal)");
        assert_eq!(Fp16::NEG_INFINITY.to_string(), "-inf");
        assert_eq!(Fp16::INFINITY.to_string(), "inf");
        assert_eq!(Fp16::NAN.to_string(), "NaN");
        assert_eq!(Fp16::MAX.to_string(), "65504");
        assert_eq!(Fp16::NEG_ZERO.to_string(), "-0");
        assert_eq!(Fp16::from_f32(0.1).to_string(), "0.0999755859375");
        assert_eq!(format!("{:.2}", Fp16::from_f32(0.1)), "0.10");
        assert_eq!(Fp16::NEG_ZERO.describe(), "0x8000 (-0, zero)");
        assert_eq!(
            Fp16::from_bits(0x7E01).describe(),
            "0x7e01 (NaN, non-canonical NaN)"
        );
        assert_eq!(Fp16::NAN.describe(), "0x7e00 (NaN, canonical NaN)");
        assert_eq!(
            Fp16::from_bits(0x0001).describe(),
            "0x0001 (0.00000005960464477539063, subnormal)"
        );
    }

    #[test]
    fn serde_is_the_raw_bits() {
        let x = Fp16::from_bits(0x3E00);
        let s = serde_json::to_string(&x).unwrap_or_default();
        assert_eq!(s, "15872");
        let back: Result<Fp16, _> = serde_json::from_str(&s);
        assert_eq!(back.ok(), Some(x));
    }
}
