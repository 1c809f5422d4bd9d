//! The photon gatherer's bit-exact datapath (seed section 7.3.4, Figure 7.3; results of
//! Table 7.6): query normals and photon directions from a sine ROM, the hemisphere frame and
//! energy-table cell of an arriving photon, the fp16 radiance finish (power sum, reciprocal of
//! `r^2`, per-map scale), luminance and Ravg.
//!
//! Hand-written and bit-exact to the RTL (`rtl/pm_pg_processor.sv` and its submodules, tables
//! in the generated `rtl/pm_pg_pkg.sv`): the functional gatherer
//! ([`crate::gatherer::functional`]), the cycle model ([`crate::hw::pg_processor`]) and the
//! RTL all compute with these functions' rules. Every fp16 operation is [`Fp16::add`] /
//! [`Fp16::mul`] (= `pm_fp16_add` / `pm_fp16_mul`) followed by [`clamp_nonneg`]. The decisions
//! are written out in `docs/gatherer.md`, section "Datapath".

use std::f64::consts::{PI, TAU};
use std::sync::OnceLock;

use glam::DVec3;

use crate::num::{Fp16, QDir};
use crate::params::Params;
use crate::photon_map::knn::Neighbour;

/// log2 of the ROM's steps per quarter wave: angles are integers in units of `pi / 4096`.
pub const SIN_QUARTER_LOG2: u32 = 11;
/// Entries of the quarter-wave sine ROM (`0..=2^11`).
pub const SIN_ROM_LEN: usize = (1 << SIN_QUARTER_LOG2) + 1;
/// Angle units in a full circle (`2 pi`).
pub const ANGLE_FULL: u32 = 1 << (SIN_QUARTER_LOG2 + 2);
/// Index bits of the reciprocal LUT (the mantissa bits of `r^2` below its leading one).
pub const RECIP_BITS: u32 = 10;
/// Rec. 709 luminance weights, rounded to fp16 once (RNE).
pub const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// `ROM[i] = round_ties_even(sin(i pi / 4096) * 16384)` for `i in 0..=2048` (Q1.14, `ROM[2048]
/// = 16384`).
pub fn sin_rom() -> &'static [i32] {
    static ROM: OnceLock<Vec<i32>> = OnceLock::new();
    ROM.get_or_init(|| {
        (0..SIN_ROM_LEN)
            .map(|i| (((i as f64) * PI / 4096.0).sin() * 16384.0).round_ties_even() as i32)
            .collect()
    })
}

/// `sin(a pi / 4096)` in Q1.14 from the quarter-wave ROM (`a` taken modulo 8192).
pub fn sin_q14(a: u32) -> i32 {
    let a = a % ANGLE_FULL;
    let q = a >> SIN_QUARTER_LOG2;
    let r = (a & ((1 << SIN_QUARTER_LOG2) - 1)) as usize;
    let rom = sin_rom();
    match q {
        0 => rom[r],
        1 => rom[(1 << SIN_QUARTER_LOG2) - r],
        2 => -rom[r],
        _ => -rom[(1 << SIN_QUARTER_LOG2) - r],
    }
}

/// `cos(a pi / 4096) = sin((a + 2048) pi / 4096)`.
pub fn cos_q14(a: u32) -> i32 {
    sin_q14(a + (1 << SIN_QUARTER_LOG2))
}

/// The one fixed-point rounding: `(x + 2^13) >> 14` with an arithmetic shift (nearest, ties
/// towards +inf). Used for every Q1.14 x Q1.14 product and dot product.
pub fn round_q14(x: i64) -> i64 {
    (x + (1 << 13)) >> 14
}

/// `round_q14(a * b)`.
pub fn mul_q14(a: i32, b: i32) -> i32 {
    round_q14(i64::from(a) * i64::from(b)) as i32
}

/// Q1.14 integer dot product, rounded once: `round_q14(sum a_i b_i)`.
pub fn dot_q14(a: [i32; 3], b: [i32; 3]) -> i64 {
    round_q14((0..3).map(|i| i64::from(a[i]) * i64::from(b[i])).sum())
}

/// Sines and cosines of a direction's angles: `(sin theta, cos theta, sin phi, cos phi)` in
/// Q1.14. The ROM angles are the top 12 bits of theta (`theta_code >> 4`, units `pi/4096`) and
/// the top 13 bits of phi (`phi_code >> 3`).
pub fn angles_q14(d: QDir) -> [i32; 4] {
    let at = u32::from(d.theta >> 4);
    let ap = u32::from(d.phi >> 3);
    [sin_q14(at), cos_q14(at), sin_q14(ap), cos_q14(ap)]
}

/// A direction's unit vector in Q1.14: `(st * cp, st * sp, ct)` with [`mul_q14`].
pub fn dir_q14(d: QDir) -> [i32; 3] {
    let [st, ct, sp, cp] = angles_q14(d);
    [mul_q14(st, cp), mul_q14(st, sp), ct]
}

/// A photon record's 7 + 7-bit direction code in Q1.14: the same ROM and rounding as
/// [`dir_q14`] at `theta = t pi / 128`, `phi = p 2 pi / 128` (ROM angles `32 t`, `64 p`, exact).
///
/// Read from a table of all 2^14 codes filled from [`photon_dir_q14_computed`] (the kNN's
/// front-facing check asks for it at every record examined; computing it there was a tenth of
/// a render's time). The components lie in `-16384..=16384`, so the table holds them as `i16`.
pub fn photon_dir_q14(theta7: u8, phi7: u8) -> [i32; 3] {
    static TABLE: OnceLock<Vec<[i16; 3]>> = OnceLock::new();
    let t = TABLE.get_or_init(|| {
        (0..1u32 << 14)
            .map(|i| photon_dir_q14_computed((i >> 7) as u8, i as u8 & 0x7f).map(|c| c as i16))
            .collect()
    });
    let i = (usize::from(theta7 & 0x7f) << 7) | usize::from(phi7 & 0x7f);
    t[i].map(i32::from)
}

/// [`photon_dir_q14`] computed: the ROM's sines and cosines, products rounded once.
pub fn photon_dir_q14_computed(theta7: u8, phi7: u8) -> [i32; 3] {
    let [st, ct, sp, cp] = photon_angles_q14(theta7, phi7);
    [mul_q14(st, cp), mul_q14(st, sp), ct]
}

/// `(sin theta, cos theta, sin phi, cos phi)` of a photon direction code: [`angles_q14`] at
/// `theta = t pi / 128`, `phi = p 2 pi / 128`. The RTL reads them from four 128-entry tables
/// generated from this function (`PDIR_SIN_T` .. `PDIR_COS_P` in `rtl/pm_pg_pkg.sv`).
pub fn photon_angles_q14(theta7: u8, phi7: u8) -> [i32; 4] {
    angles_q14(QDir {
        theta: u16::from(theta7 & 0x7f) << 9,
        phi: u16::from(phi7 & 0x7f) << 9,
    })
}

/// The hemisphere frame `(t, b, n)` of a query normal in Q1.14, from the same ROM values:
/// `n = (st cp, st sp, ct)`, `t = (ct cp, ct sp, -st)`, `b = (-sp, cp, 0)`.
pub fn hemisphere_frame_q14(d: QDir) -> [[i32; 3]; 3] {
    let [st, ct, sp, cp] = angles_q14(d);
    [
        [mul_q14(ct, cp), mul_q14(ct, sp), -st],
        [-sp, cp, 0],
        [mul_q14(st, cp), mul_q14(st, sp), ct],
    ]
}

/// The hemisphere frame `(t, b, n)` in f64 at the angles the hardware uses (theta truncated to
/// 12 bits, phi to 13): the frame the controller samples directions in (docs/gatherer.md).
pub fn hemisphere_frame_f64(n: QDir) -> (DVec3, DVec3, DVec3) {
    frame_from_angles(
        f64::from(n.theta >> 4) * PI / 4096.0,
        f64::from(n.phi >> 3) * PI / 4096.0,
    )
}

/// The frame `(t, b, n)` of polar angle `theta` and azimuth `phi`: `n = (st cp, st sp, ct)`,
/// `t = (ct cp, ct sp, -st)`, `b = (-sp, cp, 0)`.
pub fn frame_from_angles(theta: f64, phi: f64) -> (DVec3, DVec3, DVec3) {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    (
        DVec3::new(ct * cp, ct * sp, -st),
        DVec3::new(-sp, cp, 0.0),
        DVec3::new(st * cp, st * sp, ct),
    )
}

/// `x` mapped into the packets' non-negative fp16 domain: NaN and negative values (incl. `-0`)
/// become `+0`, `+inf` becomes 65504. Applied after every fp16 operation of the finish.
pub fn clamp_nonneg(x: Fp16) -> Fp16 {
    let b = x.to_bits();
    if x.is_nan() || b & 0x8000 != 0 {
        Fp16::ZERO
    } else if b == Fp16::INFINITY.to_bits() {
        Fp16::MAX
    } else {
        x
    }
}

/// `clamp_nonneg(a + b)`.
pub fn add(a: Fp16, b: Fp16) -> Fp16 {
    clamp_nonneg(a.add(b))
}

/// `clamp_nonneg(a * b)`.
pub fn mul(a: Fp16, b: Fp16) -> Fp16 {
    clamp_nonneg(a.mul(b))
}

/// `clamp_nonneg(x * 2^s)` rounded once (RNE, subnormals kept): the RTL's `pm_fp16_pow2`.
pub fn pow2(x: Fp16, s: i32) -> Fp16 {
    let x = clamp_nonneg(x);
    let s = s.clamp(-512, 511);
    clamp_nonneg(Fp16::from_f64(x.to_f64() * 2f64.powi(s)))
}

/// Reciprocal LUT: `LUT[i] = fp16(1 / (1 + (i + 0.5) / 1024))` (RNE), `i in 0..1024`: the
/// reciprocal of the midpoint of the mantissa interval the top 10 bits select.
pub fn recip_lut() -> &'static [Fp16] {
    static LUT: OnceLock<Vec<Fp16>> = OnceLock::new();
    LUT.get_or_init(|| {
        (0..1usize << RECIP_BITS)
            .map(|i| Fp16::from_f64(1.0 / (1.0 + (i as f64 + 0.5) / 1024.0)))
            .collect()
    })
}

/// Normalises `r2 = max(r2, 1)`: `(e, idx)` with `e = floor(log2 r2)` (0..=63) and `idx` the
/// 10 bits below the leading one (zeros shifted in for `e < 10`).
pub fn r2_normalise(r2: u64) -> (u32, usize) {
    let r2 = r2.max(1);
    let e = 63 - r2.leading_zeros();
    let norm = r2 << (63 - e);
    let idx = ((norm >> (63 - RECIP_BITS)) & ((1 << RECIP_BITS) - 1)) as usize;
    (e, idx)
}

/// The per-map constant `power_scale / (pi step^2)` as `mant * 2^exp`, `mant` an fp16 in
/// `[1, 2]`: configuration computed in Rust and given to the RTL.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
pub struct FinishScale {
    pub mant: Fp16,
    pub exp: i8,
}

/// Errors of the datapath's configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DatapathError {
    #[error("finish scale power_scale / (pi step^2) = {0} is not representable (exponent outside -128..=127)")]
    Scale(f64),
}

impl FinishScale {
    /// Splits `power_scale / (pi step^2)`.
    pub fn new(power_scale: f32, step: f64) -> Result<FinishScale, DatapathError> {
        let c = f64::from(power_scale) / (PI * step * step);
        if !(c.is_finite() && c > 0.0) {
            return Err(DatapathError::Scale(c));
        }
        let mut e = c.log2().floor() as i32;
        // log2 may be off by one near powers of two.
        while c / 2f64.powi(e) >= 2.0 {
            e += 1;
        }
        while c / 2f64.powi(e) < 1.0 {
            e -= 1;
        }
        let exp = i8::try_from(e).map_err(|_| DatapathError::Scale(c))?;
        Ok(FinishScale {
            mant: Fp16::from_f64(c / 2f64.powi(e)),
            exp,
        })
    }
}

/// The fp16 constants of the luminance (`LUMA` rounded RNE).
pub fn luma16() -> [Fp16; 3] {
    LUMA.map(Fp16::from_f64)
}

/// Sum of the k powers, per channel in list order, starting from `+0`.
pub fn power_sum(list: &[Neighbour]) -> [Fp16; 3] {
    let mut s = [Fp16::ZERO; 3];
    for n in list {
        let p = n.photon.power();
        for c in 0..3 {
            s[c] = add(s[c], p[c]);
        }
    }
    s
}

/// Lambertian radiance `L_c` from the power sum: `p = mant * LUT[idx]`, `t = sum_c * p`,
/// `u = pow2(t, exp - e)`, `L_c = u * f_d_c`, each an fp16 operation then [`clamp_nonneg`].
pub fn radiance(sum: [Fp16; 3], f_d: [Fp16; 3], radius2: u64, sc: FinishScale) -> [Fp16; 3] {
    let (e, idx) = r2_normalise(radius2);
    let p = mul(sc.mant, recip_lut()[idx]);
    let s = i32::from(sc.exp) - e as i32;
    let mut l = [Fp16::ZERO; 3];
    for c in 0..3 {
        let t = mul(sum[c], p);
        let u = pow2(t, s);
        l[c] = mul(u, f_d[c]);
    }
    l
}

/// Photon luminance `(R * 0.2126 + G * 0.7152) + B * 0.0722`.
pub fn luminance(p: [Fp16; 3]) -> Fp16 {
    let k = luma16();
    add(add(mul(p[0], k[0]), mul(p[1], k[1])), mul(p[2], k[2]))
}

/// The `c_j_phi` sector boundary vectors `(round(cos(2 pi c / cp) 16384), round(sin(..)
/// 16384))` (RNE), in the `(t, b)` plane.
pub fn phi_boundaries(cp: usize) -> Vec<[i32; 2]> {
    (0..cp)
        .map(|c| {
            let a = TAU * c as f64 / cp as f64;
            [
                (a.cos() * 16384.0).round_ties_even() as i32,
                (a.sin() * 16384.0).round_ties_even() as i32,
            ]
        })
        .collect()
}

/// The energy-table cell of an arrival direction `w` (Q1.14) in the frame `(t, b, n)`, or
/// `None` if `w_z <= 0`. `w_z = dot_q14(w, n)`, `w_x = dot_q14(w, t)`, `w_y = dot_q14(w, b)`;
/// `row = #{r in 1..ct : ct w_z^2 <= (ct - r) 2^28}`; `col` = the first sector `c` with
/// `cross(B_c, (w_x, w_y)) >= 0` and `cross(B_{c+1 mod cp}, (w_x, w_y)) < 0`, else 0.
pub fn energy_cell(
    w: [i32; 3],
    frame: &[[i32; 3]; 3],
    ct: usize,
    bounds: &[[i32; 2]],
) -> Option<usize> {
    let wz = dot_q14(w, frame[2]);
    if wz <= 0 {
        return None;
    }
    let wx = dot_q14(w, frame[0]);
    let wy = dot_q14(w, frame[1]);
    let z2 = (wz * wz) as u64 * ct as u64;
    let row = (1..ct).filter(|&r| z2 <= ((ct - r) as u64) << 28).count();
    let cp = bounds.len();
    let cross = |u: [i32; 2]| i64::from(u[0]) * wy - i64::from(u[1]) * wx;
    let col = (0..cp)
        .find(|&c| cross(bounds[c]) >= 0 && cross(bounds[(c + 1) % cp]) < 0)
        .unwrap_or(0);
    Some(row * cp + col)
}

/// The energy table of a k-nearest list at a query normal: per listed photon (in list order)
/// the luminance is added to its cell; cells start at `+0`.
pub fn energy_table(list: &[Neighbour], n: QDir, params: &Params) -> Vec<Fp16> {
    let frame = hemisphere_frame_q14(n);
    let bounds = phi_boundaries(params.c_j_phi);
    let mut acc = vec![Fp16::ZERO; params.c_j()];
    for nb in list {
        let d = nb.photon.dir();
        let v = photon_dir_q14(d.theta_code(), d.phi_code());
        let w = [-v[0], -v[1], -v[2]];
        if let Some(cell) = energy_cell(w, &frame, params.c_j_theta, &bounds) {
            acc[cell] = add(acc[cell], luminance(nb.photon.power()));
        }
    }
    acc
}

/// Ravg of the first listed photon carrying one, `+inf` (0x7C00) if none.
pub fn ravg(list: &[Neighbour]) -> Fp16 {
    list.iter()
        .find_map(|n| n.photon.ravg())
        .unwrap_or(Fp16::INFINITY)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_photon_direction_table_is_the_computation_for_every_code() {
        for t in 0..=255u8 {
            for p in 0..=255u8 {
                assert_eq!(
                    photon_dir_q14(t, p),
                    photon_dir_q14_computed(t, p),
                    "{t} {p}"
                );
            }
        }
    }

    #[test]
    fn rom_is_a_quarter_wave() {
        let r = sin_rom();
        assert_eq!((r[0], r[1024], r[2048]), (0, 11585, 16384));
        assert!(r.windows(2).all(|w| w[0] <= w[1]));
        for a in (0..ANGLE_FULL).step_by(7) {
            let x = f64::from(a) * PI / 4096.0;
            assert!((f64::from(sin_q14(a)) - x.sin() * 16384.0).abs() <= 0.5);
            assert!((f64::from(cos_q14(a)) - x.cos() * 16384.0).abs() <= 0.5);
        }
    }

    #[test]
    fn axes_and_frames() {
        assert_eq!(photon_dir_q14(0, 0), [0, 0, 16384]);
        assert_eq!(photon_dir_q14(64, 0), [16384, 0, 0]);
        assert_eq!(photon_dir_q14(64, 32), [0, 16384, 0]);
        let f = hemisphere_frame_q14(QDir { theta: 0, phi: 0 });
        assert_eq!(f, [[16384, 0, 0], [0, 16384, 0], [0, 0, 16384]]);
        let (t, b, n) = hemisphere_frame_f64(QDir {
            theta: 12345,
            phi: 54321,
        });
        assert!((t.cross(b) - n).length() < 1e-12 && t.dot(n).abs() < 1e-12);
    }

    #[test]
    fn cells_follow_the_documented_mapping() {
        let p = Params::HARDWARE;
        let n = QDir {
            theta: 9000,
            phi: 30000,
        };
        let frame = hemisphere_frame_q14(n);
        let (t, b, nn) = hemisphere_frame_f64(n);
        let bounds = phi_boundaries(p.c_j_phi);
        // Directions well inside each cell land in it.
        for row in 0..p.c_j_theta {
            for col in 0..p.c_j_phi {
                let u = (row as f64 + 0.5) / p.c_j_theta as f64;
                let phi = TAU * (col as f64 + 0.5) / p.c_j_phi as f64;
                let (ct, st) = ((1.0 - u).sqrt(), u.sqrt());
                let w = (t * phi.cos() + b * phi.sin()) * st + nn * ct;
                let wq = [w.x, w.y, w.z].map(|c| (c * 16384.0).round() as i32);
                let cell = energy_cell(wq, &frame, p.c_j_theta, &bounds);
                assert_eq!(cell, Some(row * p.c_j_phi + col));
            }
        }
        let wq = [nn.x, nn.y, nn.z].map(|c| (-c * 16384.0).round() as i32);
        assert_eq!(energy_cell(wq, &frame, p.c_j_theta, &bounds), None);
    }

    #[test]
    fn reciprocal_and_scale_are_accurate() {
        for r2 in [1u64, 2, 3, 1000, 123_456_789, 12_884_508_675, u64::MAX] {
            let (e, idx) = r2_normalise(r2);
            let approx = recip_lut()[idx].to_f64() / 2f64.powi(e as i32);
            let rel = (approx * r2 as f64 - 1.0).abs();
            assert!(rel < 1.5 / 2048.0, "r2 {r2}: {rel}");
        }
        let s = FinishScale::new(0.37, 1.0 / 4096.0).unwrap();
        let c = 0.37f32 as f64 / (PI / 4096.0 / 4096.0);
        let got = s.mant.to_f64() * 2f64.powi(s.exp.into());
        assert!((got / c - 1.0).abs() < 1.0 / 2048.0);
        assert!((1.0..=2.0).contains(&s.mant.to_f64()));
    }

    #[test]
    fn pow2_rounds_once_and_saturates() {
        let x = Fp16::from_f64(1.5);
        assert_eq!(pow2(x, 3), Fp16::from_f64(12.0));
        assert_eq!(pow2(x, 20), Fp16::MAX);
        assert_eq!(pow2(x, -24), Fp16::from_bits(0x0002)); // 1.5 * 2^-24 -> tie to even 2
        assert_eq!(pow2(x, -26), Fp16::ZERO);
        assert_eq!(pow2(Fp16::NAN, 0), Fp16::ZERO);
        assert_eq!(clamp_nonneg(Fp16::INFINITY), Fp16::MAX);
        assert_eq!(clamp_nonneg(Fp16::NEG_ZERO), Fp16::ZERO);
    }
}
