//! The controller's bit-exact hardware datapath (seed section 7.3.3, the arithmetic of
//! "7.3.3.1 Computation"): the irradiance-cache error and weights, the combined
//! importance-sampling table and its inverse-c.d.f. pick, the irradiance weight `W_IC`, the
//! final-gather direction (square roots, the sine ROM, the hemisphere frame and a CORDIC
//! encoder into the Table 7.5 direction code), the ray origin and the frame-buffer weights.
//!
//! Integers, fixed point and binary16 only; every rounding is written here and in
//! docs/controller.md ("Hardware datapath"). The chapter imagines an embedded CPU; this is the
//! datapath of the RTL instead (`rtl/pm_ctrl_*.sv`, tables in the generated
//! `rtl/pm_ctrl_pkg.sv`, the sine ROM and Q1.14 helpers shared with `rtl/pm_pg_pkg.sv`). The
//! render in packet numerics ([`crate::render`]), the controller's cycle models
//! (`model/src/hw/ctrl_*.rs`) and the RTL all compute with these functions. `--numerics f64`
//! keeps the f64 definitions of [`super::importance`] and [`super::irradiance_cache`] as the
//! reference.

use std::sync::OnceLock;

use crate::gatherer::datapath::{
    self as gd, dir_q14, dot_q14, hemisphere_frame_q14, mul_q14, sin_q14, SIN_QUARTER_LOG2,
};
use crate::num::{Fp16, QDir, QPos};
use crate::packet::Rgb16;
use crate::params::Params;

/// Iterations of the CORDIC direction encoder (one per cycle in the RTL).
pub const CORDIC_ITERS: usize = 20;
/// CORDIC angles are integers in units of `2 pi / 2^24`.
pub const ANGLE_BITS: u32 = 24;
/// Fraction bits of the CORDIC gain correction `KINV`.
pub const KINV_FRAC: u32 = 20;
/// Index bits of the radius reciprocal LUT (the binary16 mantissa).
pub const RINV_BITS: u32 = 10;
/// Irradiance-cache errors and weights are unsigned Q16.16; the error saturates here (16.0).
pub const EPS_CAP: u32 = (1 << 20) - 1;
/// Fraction bits of the `W_IC` constant `pi / (N_FG C_J)`.
pub const KW_FRAC: u32 = 32;
/// Fraction bits of the importance-sampling floor `is_floor`.
pub const FLOOR_FRAC: u32 = 8;
/// Energy cells are block-normalised to this many bits before the table is built.
pub const CELL_BITS: u32 = 16;
/// The reciprocal of the irradiance-cache weight sum: `floor(2^INV_TOTAL_BITS / total)`.
pub const INV_TOTAL_BITS: u32 = 40;

/// `ATAN[i] = round(atan(2^-i) 2^24 / (2 pi))`, `i in 0..CORDIC_ITERS`.
pub fn atan_table() -> &'static [u32] {
    static T: OnceLock<Vec<u32>> = OnceLock::new();
    T.get_or_init(|| {
        (0..CORDIC_ITERS)
            .map(|i| {
                let a = (2f64.powi(-(i as i32))).atan() / std::f64::consts::TAU;
                (a * f64::from(1u32 << ANGLE_BITS)).round_ties_even() as u32
            })
            .collect()
    })
}

/// `round(2^KINV_FRAC / K)` with `K = prod sqrt(1 + 2^-2i)` over the iterations: the CORDIC
/// magnitude's gain correction.
pub fn kinv() -> u32 {
    let k: f64 = (0..CORDIC_ITERS)
        .map(|i| (1.0 + 4f64.powi(-(i as i32))).sqrt())
        .product();
    (f64::from(1u32 << KINV_FRAC) / k).round_ties_even() as u32
}

/// `RINV[m] = round(2^25 / (1024 + m))`, `m in 0..1024`: the reciprocal of a binary16
/// significand.
pub fn rinv_lut() -> &'static [u32] {
    static T: OnceLock<Vec<u32>> = OnceLock::new();
    T.get_or_init(|| {
        (0..1u64 << RINV_BITS)
            .map(|m| {
                let d = 1024 + m;
                (((1u64 << 25) + d / 2) / d) as u32
            })
            .collect()
    })
}

/// Floor of the square root (bit by bit, as the RTL's restoring square root computes it).
pub fn isqrt(x: u64) -> u64 {
    let mut rem = x;
    let mut root = 0u64;
    let mut bit = 1u64 << 62;
    while bit > x {
        bit >>= 2;
    }
    while bit != 0 {
        if rem >= root + bit {
            rem -= root + bit;
            root = (root >> 1) + bit;
        } else {
            root >>= 1;
        }
        bit >>= 2;
    }
    root
}

/// `v * 2^-frac` rounded once to binary16 (nearest, ties to even; subnormals kept; `+inf`
/// above the range). Integer only: the RTL's `fix_to_fp16`.
pub fn fp16_from_fixed(v: u64, frac: u32) -> Fp16 {
    if v == 0 {
        return Fp16::ZERO;
    }
    let msb = 63 - v.leading_zeros() as i32;
    // Exponent of the leading one, clamped to the subnormal range's -14.
    let e = (msb - frac as i32).max(-14);
    if e > 15 {
        return Fp16::INFINITY;
    }
    // Units of 2^(e - 10): the significand (with its leading one if normal).
    let shift = frac as i32 + e - 10;
    let mut sig = if shift > 0 {
        let q = v >> shift;
        let rem = v & ((1u64 << shift) - 1);
        let half = 1u64 << (shift - 1);
        if rem > half || (rem == half && q & 1 == 1) {
            q + 1
        } else {
            q
        }
    } else {
        v << (-shift)
    };
    let mut e = e;
    if sig >= 2048 {
        sig >>= 1;
        e += 1;
        if e > 15 {
            return Fp16::INFINITY;
        }
    }
    if sig < 1024 {
        // Subnormal (e == -14); a carry into 1024 is the smallest normal, encoded alike.
        return Fp16::from_bits(sig as u16);
    }
    Fp16::from_bits((((e + 15) as u16) << 10) | (sig as u16 & 0x3ff))
}

/// The controller's configuration, computed in Rust from the run's parameters and given to
/// the RTL (`ctrl_cfg_t`). Every field is an integer or a binary16 code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct CtrlConfig {
    /// `round(eps_max 2^16)`, in `1..=EPS_CAP`.
    pub eps_max_q16: u32,
    /// `round(2^32 / eps_max_q16)`.
    pub eps_kinv: u64,
    /// The record radius used when `R_avg` is unknown: `max_radius / extent` as binary16
    /// (normal).
    pub r_fallback: Fp16,
    /// `round(is_floor 2^8)`, at most 4095.
    pub floor_q8: u32,
    /// `round(pi / (N_FG C_J) 2^32)`.
    pub kw: u64,
    pub n_fg: u32,
    pub c_theta: u32,
    pub c_phi: u32,
}

/// Errors of the controller's configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CtrlConfigError {
    #[error("run.eps_max = {0} is outside the hardware's range (2^-16 ..= 16)")]
    EpsMax(f64),
    #[error("run.max_radius / extent = {0} is not a normal binary16")]
    Radius(f64),
    #[error("run.is_floor = {0} is outside the hardware's range (0 ..= 15.99)")]
    Floor(f64),
    #[error("run.final_gather_rays = {0} is outside the hardware's range (1 ..= 65535)")]
    Rays(u32),
}

impl CtrlConfig {
    pub fn new(
        eps_max: f64,
        max_radius: f64,
        extent: f64,
        is_floor: f64,
        n_fg: u32,
        params: &Params,
    ) -> Result<CtrlConfig, CtrlConfigError> {
        let e = (eps_max * 65536.0).round();
        if !(e >= 1.0 && e <= f64::from(EPS_CAP)) {
            return Err(CtrlConfigError::EpsMax(eps_max));
        }
        let eps_max_q16 = e as u32;
        let r = max_radius / extent;
        let r_fallback = Fp16::from_f64(r);
        let rb = r_fallback.to_bits();
        if !(r.is_finite() && rb >> 10 != 0 && rb >> 10 != 31 && rb & 0x8000 == 0) {
            return Err(CtrlConfigError::Radius(r));
        }
        let f = (is_floor * f64::from(1u32 << FLOOR_FRAC)).round();
        if !(0.0..4096.0).contains(&f) {
            return Err(CtrlConfigError::Floor(is_floor));
        }
        if n_fg == 0 || n_fg > 65535 {
            return Err(CtrlConfigError::Rays(n_fg));
        }
        let c = params.c_j() as f64;
        let kw = (std::f64::consts::PI / (f64::from(n_fg) * c) * 2f64.powi(KW_FRAC as i32))
            .round_ties_even() as u64;
        Ok(CtrlConfig {
            eps_max_q16,
            eps_kinv: ((1u64 << 32) + u64::from(eps_max_q16) / 2) / u64::from(eps_max_q16),
            r_fallback,
            floor_q8: f as u32,
            kw,
            n_fg,
            c_theta: params.c_j_theta as u32,
            c_phi: params.c_j_phi as u32,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Irradiance cache.

/// A record as the hardware holds it: the pixel's position and normal codes and its radius.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HwRecord {
    pub pixel: u8,
    pub x: QPos,
    pub n: QDir,
    /// Record radius as a fraction of the position frame's extent (normal binary16).
    pub r: Fp16,
}

/// The record radius of an IS/Ravg answer: `r_avg` itself when it is a positive normal
/// binary16, else the configured fallback. Also whether `r_avg` was known (finite).
pub fn record_radius(r_avg: Fp16, cfg: &CtrlConfig) -> (Fp16, bool) {
    let b = r_avg.to_bits();
    let exp = b >> 10 & 0x1f;
    let usable = b & 0x8000 == 0 && exp != 0 && exp != 31;
    (
        if usable { r_avg } else { cfg.r_fallback },
        r_avg.is_finite(),
    )
}

/// `|x - x_j|` in quarter position steps: `isqrt(16 sum (x_a - x_j,a)^2)` (floor).
pub fn dist_q2(a: QPos, b: QPos) -> u64 {
    let d = |p: u16, q: u16| {
        let t = i64::from(p) - i64::from(q);
        (t * t) as u64
    };
    isqrt((d(a.x, b.x) + d(a.y, b.y) + d(a.z, b.z)) << 4)
}

/// `|x - x_j| / R_j` in Q16.16, saturated at [`EPS_CAP`]. `R_j` in steps is taken as `r 2^16`
/// (the frame's extent is `65535` steps; the difference is `1.5e-5` relative):
/// `(dist_q2 RINV[mant] + 2^(s - 1)) >> s` with `s = 17 + E`, `E` the radius's unbiased
/// exponent.
pub fn ic_ratio_q16(dist_q2: u64, r: Fp16) -> u32 {
    let b = r.to_bits();
    let e = i32::from(b >> 10 & 0x1f) - 15;
    let mant = usize::from(b & 0x3ff);
    let s = (17 + e) as u32;
    let prod = dist_q2 * u64::from(rinv_lut()[mant]);
    let q = (prod + (1u64 << (s - 1))) >> s;
    q.min(u64::from(EPS_CAP)) as u32
}

/// `sqrt(1 - n . n_j)` in Q16.16: `isqrt(max(16384 - dot_q14(n, n_j), 0) 2^18)`, the normals
/// from the sine ROM ([`dir_q14`]).
pub fn ic_normal_q16(n: QDir, nj: QDir) -> u32 {
    let om = (16384 - dot_q14(dir_q14(n), dir_q14(nj))).max(0) as u64;
    isqrt(om << 18) as u32
}

/// The error `eps_j = |x - x_j| / R_j + sqrt(1 - n . n_j)` in Q16.16, saturated.
pub fn ic_error_q16(x: QPos, n: QDir, rec: &HwRecord) -> u32 {
    let a = ic_ratio_q16(dist_q2(x, rec.x), rec.r);
    (a + ic_normal_q16(n, rec.n)).min(EPS_CAP)
}

/// The weight of a usable record (`eps < eps_max`), Q16.16:
/// `65536 - min(65536, (eps eps_kinv + 2^15) >> 16)`.
pub fn ic_weight_q16(eps: u32, cfg: &CtrlConfig) -> u32 {
    let t = ((u64::from(eps) * cfg.eps_kinv + (1 << 15)) >> 16).min(65536);
    65536 - t as u32
}

/// One lookup over the record list (in list order): the usable records, each with its
/// normalised weight as binary16. Empty when no record is usable or their weights sum to 0.
/// The RTL makes two passes over the list: the sum, then the weights (recomputed).
pub fn ic_lookup(x: QPos, n: QDir, records: &[HwRecord], cfg: &CtrlConfig) -> Vec<(usize, Fp16)> {
    let mut total = 0u64;
    for r in records {
        let eps = ic_error_q16(x, n, r);
        if eps < cfg.eps_max_q16 {
            total += u64::from(ic_weight_q16(eps, cfg));
        }
    }
    if total == 0 {
        return Vec::new();
    }
    let inv = inv_total(total);
    let mut out = Vec::new();
    for (i, r) in records.iter().enumerate() {
        let eps = ic_error_q16(x, n, r);
        if eps < cfg.eps_max_q16 {
            out.push((i, link_weight(ic_weight_q16(eps, cfg), inv)));
        }
    }
    out
}

/// `floor(2^40 / total)` (the RTL's sequential divider), `total >= 1`.
pub fn inv_total(total: u64) -> u64 {
    (1u64 << INV_TOTAL_BITS) / total.max(1)
}

/// A record's normalised weight as binary16: `fp16((w inv + 2^23) >> 24 as Q16.16)`.
pub fn link_weight(w_q16: u32, inv: u64) -> Fp16 {
    fp16_from_fixed((u64::from(w_q16) * inv + (1 << 23)) >> 24, 16)
}

// ---------------------------------------------------------------------------------------------
// Frame-buffer weights.

/// `clamp_nonneg` products per channel.
pub fn rgb_mul(a: Rgb16, b: Rgb16) -> Rgb16 {
    Rgb16 {
        r: gd::mul(a.r, b.r),
        g: gd::mul(a.g, b.g),
        b: gd::mul(a.b, b.b),
    }
}

/// `a * s` per channel.
pub fn rgb_scale(a: Rgb16, s: Fp16) -> Rgb16 {
    Rgb16 {
        r: gd::mul(a.r, s),
        g: gd::mul(a.g, s),
        b: gd::mul(a.b, s),
    }
}

/// The pixel's frame-buffer weight per unit irradiance, `W_acc,eye * rho/pi`.
pub fn pixel_weight(w_acc: Rgb16, f_d: Rgb16) -> Rgb16 {
    rgb_mul(w_acc, f_d)
}

// ---------------------------------------------------------------------------------------------
// Combined importance sampling.

/// An energy cell as an integer in units of `2^-24` (its exact value); NaN, infinite and
/// negative cells count as 0.
pub fn cell_units(x: Fp16) -> u64 {
    let b = x.to_bits();
    if b & 0x8000 != 0 || b >> 10 == 31 {
        return 0;
    }
    crate::render::accum::units(x) as u64
}

/// The combined table as integer weights: `q_c = (256 + 2F) S + 256 C e_c` over the
/// block-normalised cells `e_c` (the largest has at most [`CELL_BITS`] bits, the others are
/// shifted alike and truncated), `S = sum e_c`, `F` the floor in Q8. This is
/// `p = (N_B/N) p_B + (N_P/N) p_P` with `N_B/N = 1/2`, `p_B` uniform and `p_P` the cells
/// floored by `F/256` times their mean, scaled by `2 C (1 + F/256) S 256`. With no energy
/// (`S = 0`) every `q_c = 1`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HwTable {
    pub q: Vec<u64>,
    pub total: u64,
}

impl HwTable {
    pub fn new(cells: &[Fp16], floor_q8: u32) -> HwTable {
        let e: Vec<u64> = cells.iter().map(|&c| cell_units(c)).collect();
        let max = e.iter().copied().max().unwrap_or(0);
        let s = (64 - max.leading_zeros()).saturating_sub(CELL_BITS);
        let e: Vec<u64> = e.iter().map(|&v| v >> s).collect();
        let sum: u64 = e.iter().sum();
        let c = e.len().max(1) as u64;
        let q: Vec<u64> = if sum == 0 {
            vec![1; e.len()]
        } else {
            let a = (256 + 2 * u64::from(floor_q8)) * sum;
            e.iter().map(|&v| a + 256 * c * v).collect()
        };
        let total = q.iter().sum();
        HwTable { q, total }
    }

    /// The cell a 24-bit uniform selects: the first `c` with `u T < 2^24 sum_{k <= c} q_k`.
    pub fn pick(&self, u24: u32) -> usize {
        let ut = u128::from(u24) * u128::from(self.total);
        let mut cum = 0u128;
        for (c, &q) in self.q.iter().enumerate() {
            cum += u128::from(q);
            if ut < cum << 24 {
                return c;
            }
        }
        self.q.len().saturating_sub(1)
    }
}

/// `W_IC = pi T / (N_FG C_J q_c)` (with a table) or `pi / N_FG` (without, `T / q_c = C_J`):
/// `ratio = floor(T 2^16 / q_c)` (the RTL's sequential divider), then
/// `fp16_from_fixed(ratio kw, 16 + KW_FRAC)`.
pub fn w_ic(pick: Option<(&HwTable, usize)>, cfg: &CtrlConfig) -> Fp16 {
    let ratio = match pick {
        Some((t, c)) => (t.total << 16) / t.q[c].max(1),
        None => u64::from(cfg.c_theta * cfg.c_phi) << 16,
    };
    fp16_from_fixed(ratio * cfg.kw, 16 + KW_FRAC)
}

/// The cell's sample coordinates in Q0.24: `floor((row 2^24 + u1) / C_theta)` and
/// `floor((col 2^24 + u2) / C_phi)`; without a table `(u1, u2)`.
pub fn cell_uv(cell: Option<usize>, u1: u32, u2: u32, cfg: &CtrlConfig) -> (u32, u32) {
    match cell {
        Some(c) => {
            let (row, col) = (
                c as u64 / u64::from(cfg.c_phi),
                c as u64 % u64::from(cfg.c_phi),
            );
            (
                ((row << 24 | u64::from(u1)) / u64::from(cfg.c_theta)) as u32,
                ((col << 24 | u64::from(u2)) / u64::from(cfg.c_phi)) as u32,
            )
        }
        None => (u1, u2),
    }
}

// ---------------------------------------------------------------------------------------------
// Final-gather direction.

/// `sin(a 2 pi / 2^24)` in Q1.14: the sine ROM ([`sin_q14`], angle `a >> 11`) linearly
/// interpolated with the low 11 bits, `s0 + (((s1 - s0) f + 2^10) >> 11)`.
pub fn sin_interp_q14(a: u32) -> i32 {
    let a = a & ((1 << ANGLE_BITS) - 1);
    let i = a >> (ANGLE_BITS - SIN_QUARTER_LOG2 - 2);
    let f = (a & 0x7ff) as i32;
    let s0 = sin_q14(i);
    let s1 = sin_q14(i + 1);
    s0 + (((s1 - s0) * f + (1 << 10)) >> 11)
}

/// `cos(a 2 pi / 2^24) = sin(a + 2^22)`.
pub fn cos_interp_q14(a: u32) -> i32 {
    sin_interp_q14(a.wrapping_add(1 << (ANGLE_BITS - 2)))
}

/// CORDIC vectoring of `(x, y)` with `x >= 0`: `(K |(x, y)|, atan2(y, x))`, the angle in units
/// of `2 pi / 2^24`. Each iteration `i` rotates by `-+atan(2^-i)` towards `y = 0` with
/// arithmetic shifts (`y >= 0` rotates clockwise).
pub fn cordic_vector(mut x: i64, mut y: i64) -> (i64, i64) {
    let mut z = 0i64;
    for (i, &a) in atan_table().iter().enumerate() {
        let (xs, ys) = (x >> i, y >> i);
        if y >= 0 {
            x += ys;
            y -= xs;
            z += i64::from(a);
        } else {
            x -= ys;
            y += xs;
            z -= i64::from(a);
        }
    }
    (x, z)
}

/// A Q.20 direction vector (not necessarily unit) into its Table 7.5 code:
/// - `phi`: CORDIC on `(dx, dy)`, pre-rotated by `pi` when `dx < 0`; the code is
///   `((angle mod 2^24) + 2^7) >> 8` modulo `2^16`; `0` when `dx = dy = 0`.
/// - `theta`: the magnitude `r = (K|(dx, dy)| KINV + 2^19) >> 20`, then CORDIC on `(dz, r)`,
///   pre-rotated by `pi/2` (`(r, -dz)`) when `dz < 0`; the code is `(angle + 2^6) >> 7`
///   clamped to `0..=65535`.
pub fn encode_dir_q20(d: [i64; 3]) -> QDir {
    let half = 1i64 << (ANGLE_BITS - 1);
    let quarter = 1i64 << (ANGLE_BITS - 2);
    let (r, phi) = if d[0] == 0 && d[1] == 0 {
        (0, 0)
    } else {
        let (x, y, z0) = if d[0] < 0 {
            (-d[0], -d[1], half)
        } else {
            (d[0], d[1], 0)
        };
        let (m, a) = cordic_vector(x, y);
        let r = (m * i64::from(kinv()) + (1 << (KINV_FRAC - 1))) >> KINV_FRAC;
        let a = (z0 + a) & ((1 << ANGLE_BITS) - 1);
        (r, ((a + (1 << 7)) >> 8) & 0xffff)
    };
    let (x, y, z0) = if d[2] < 0 {
        (r, -d[2], quarter)
    } else {
        (d[2], r, 0)
    };
    let (_, a) = cordic_vector(x, y);
    let theta = ((z0 + a + (1 << 6)) >> 7).clamp(0, 65535);
    QDir {
        theta: theta as u16,
        phi: phi as u16,
    }
}

/// The local direction of sample `(u, v)` (Q0.24) in the hemisphere frame's Q1.14 unit
/// vectors: `sin_t = isqrt(u 2^4)`, `cos_t = isqrt((2^24 - u) 2^4)`, `phi = v 2 pi`,
/// `l = (mul_q14(sin_t, cos phi), mul_q14(sin_t, sin phi), cos_t)`.
pub fn local_dir_q14(u: u32, v: u32) -> [i32; 3] {
    let u = u64::from(u.min((1 << 24) - 1));
    let sin_t = isqrt(u << 4) as i32;
    let cos_t = isqrt(((1u64 << 24) - u) << 4) as i32;
    [
        mul_q14(sin_t, cos_interp_q14(v)),
        mul_q14(sin_t, sin_interp_q14(v)),
        cos_t,
    ]
}

/// The world direction of a local Q1.14 direction in the frame of normal `n`
/// ([`hemisphere_frame_q14`]), Q.20: `d_i = (t_i l_x + b_i l_y + n_i l_z + 2^7) >> 8`.
pub fn world_dir_q20(n: QDir, l: [i32; 3]) -> [i64; 3] {
    let f = hemisphere_frame_q14(n);
    let mut d = [0i64; 3];
    for (i, di) in d.iter_mut().enumerate() {
        let s: i64 = (0..3).map(|k| i64::from(f[k][i]) * i64::from(l[k])).sum();
        *di = (s + (1 << 7)) >> 8;
    }
    d
}

/// The final-gather direction code of sample `(u, v)` at normal `n`.
pub fn fg_direction(n: QDir, u: u32, v: u32) -> QDir {
    encode_dir_q20(world_dir_q20(n, local_dir_q14(u, v)))
}

/// The final-gather ray's origin: one position step in front of the surface,
/// `x_a + ((n_a + 2^13) >> 14)` per axis with `n` in Q1.14 ([`dir_q14`]), clamped to the code
/// range.
pub fn fg_origin(x: QPos, n: QDir) -> QPos {
    let nq = dir_q14(n);
    let o = |p: u16, d: i32| (i32::from(p) + ((d + (1 << 13)) >> 14)).clamp(0, 65535) as u16;
    QPos {
        x: o(x.x, nq[0]),
        y: o(x.y, nq[1]),
        z: o(x.z, nq[2]),
    }
}

/// Final-gather ray `ray` of the pixel at `ofs` of tile `tile` with normal code `n`: the
/// random source ([`super::rng::hash24`]: cell, then `U`, `V`), the cell picked from `table`
/// (combined importance sampling) if given, the direction code and `W_IC`.
pub fn fg_ray(
    seed: u64,
    tile: u32,
    ofs: crate::packet::PixelOffset,
    ray: u16,
    n: QDir,
    table: Option<&HwTable>,
    cfg: &CtrlConfig,
) -> (QDir, Fp16) {
    use super::rng::{hash24, Dim};
    let cell = table.map(|t| t.pick(hash24(seed, tile, ofs, ray, Dim::Cell)));
    let u1 = hash24(seed, tile, ofs, ray, Dim::U);
    let u2 = hash24(seed, tile, ofs, ray, Dim::V);
    let (u, v) = cell_uv(cell, u1, u2, cfg);
    (fg_direction(n, u, v), w_ic(table.zip(cell), cfg))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn isqrt_is_the_floor() {
        for x in (0..100_000u64).chain([u64::MAX, 1 << 62, (1 << 38) - 1]) {
            let r = isqrt(x);
            assert!(u128::from(r) * u128::from(r) <= u128::from(x));
            assert!(u128::from(r + 1) * u128::from(r + 1) > u128::from(x), "{x}");
        }
    }

    #[test]
    fn fixed_to_fp16_rounds_once() {
        let mut s = 0x9e37_79b9_7f4a_7c15u64;
        for i in 0..200_000u64 {
            s = crate::sampling::mix64(s ^ i);
            let v = s >> (s % 60);
            let frac = (s >> 58) as u32 % 48;
            let want = Fp16::from_f64(v as f64 * 2f64.powi(-(frac as i32)));
            // Exact in f64 only below 2^53.
            if v < 1 << 53 {
                assert_eq!(fp16_from_fixed(v, frac), want, "{v} {frac}");
            }
        }
        assert_eq!(fp16_from_fixed(1, 24), Fp16::MIN_POSITIVE_SUBNORMAL);
        assert_eq!(fp16_from_fixed(1, 25), Fp16::ZERO); // tie to even
        assert_eq!(fp16_from_fixed(3, 25), Fp16::from_bits(2));
        assert_eq!(fp16_from_fixed(65520, 0), Fp16::INFINITY);
        assert_eq!(fp16_from_fixed(65519, 0), Fp16::MAX);
        assert_eq!(fp16_from_fixed(1 << 16, 16), Fp16::ONE);
    }

    #[test]
    fn cordic_encoder_is_close_to_the_f64_encoder() {
        let mut worst = 0f64;
        let mut s = 7u64;
        for i in 0..100_000u64 {
            s = crate::sampling::mix64(s ^ i);
            let v = DVec3::new(
                (s & 0xffff) as f64 / 32768.0 - 1.0,
                (s >> 16 & 0xffff) as f64 / 32768.0 - 1.0,
                (s >> 32 & 0xffff) as f64 / 32768.0 - 1.0,
            );
            if v.length() < 0.1 {
                continue;
            }
            let u = v.normalize();
            let q = [u.x, u.y, u.z].map(|c| (c * f64::from(1 << 20)).round() as i64);
            let got = encode_dir_q20(q).decode();
            worst = worst.max(got.angle_between(u));
        }
        // The f64 encoder's bound is 5.36e-5 rad; measured 5.54e-5.
        assert!(worst < 6e-5, "worst angular error {worst}");
        let e = |d: [i64; 3]| encode_dir_q20(d);
        assert_eq!(e([0, 0, 1 << 20]), QDir { theta: 0, phi: 0 });
        assert_eq!(e([0, 0, -(1 << 20)]).theta, 65535);
        assert_eq!(e([1 << 20, 0, 0]).theta, 32768);
        assert_eq!(e([-(1 << 20), 0, 0]).phi, 32768);
        assert_eq!(e([0, -(1 << 20), 0]).phi, 49152);
    }

    #[test]
    fn directions_follow_the_f64_sampler() {
        // The hardware direction of (u, v) against the f64 formula in the same frame.
        let mut worst = 0f64;
        for (k, n) in [
            QDir { theta: 0, phi: 0 },
            QDir::encode(DVec3::new(0.3, -0.8, 0.2)).unwrap(),
            QDir::encode(DVec3::new(0.0, -1.0, 0.0)).unwrap(),
            QDir::encode(DVec3::new(-0.5, 0.1, -0.9)).unwrap(),
        ]
        .into_iter()
        .enumerate()
        {
            let (t, b, nn) = gd::hemisphere_frame_f64(n);
            for r in 0..2000u32 {
                let u = crate::sampling::mix64(u64::from(r) << 8 | k as u64) as u32 >> 8;
                let v = crate::sampling::mix64(u64::from(r) << 9 | k as u64) as u32 >> 8;
                let (uf, vf) = (f64::from(u) / 16_777_216.0, f64::from(v) / 16_777_216.0);
                let st = uf.sqrt();
                let ct = (1.0 - uf).sqrt();
                let ph = std::f64::consts::TAU * vf;
                let want = t * (st * ph.cos()) + b * (st * ph.sin()) + nn * ct;
                let got = fg_direction(n, u, v).decode();
                worst = worst.max(got.angle_between(want));
                assert!(got.dot(nn) > -1e-3);
            }
        }
        // Measured 1.66e-4 rad: the Q1.14 frame and local vector.
        assert!(worst < 2.5e-4, "worst angular error {worst}");
    }

    fn cfg() -> CtrlConfig {
        CtrlConfig::new(0.2, 0.1, 2.0, 0.1, 64, &Params::HARDWARE).unwrap()
    }

    #[test]
    fn irradiance_cache_error_follows_the_formula() {
        let c = cfg();
        let up = QDir::encode(DVec3::new(0.0, 1.0, 0.0)).unwrap();
        let tilt = QDir::encode(DVec3::new(0.0, 0.96, 0.28)).unwrap();
        let rec = HwRecord {
            pixel: 0,
            x: QPos {
                x: 1000,
                y: 1000,
                z: 1000,
            },
            n: up,
            r: Fp16::from_f64(0.01), // 655 steps
        };
        for (dx, n) in [(0u16, up), (100, up), (300, tilt), (0, tilt), (600, up)] {
            let x = QPos {
                x: 1000 + dx,
                y: 1000,
                z: 1000,
            };
            let want = f64::from(dx) / (0.01f64 * 65536.0)
                + (1.0 - n.decode().dot(up.decode())).max(0.0).sqrt();
            let got = f64::from(ic_error_q16(x, n, &rec)) / 65536.0;
            assert!((got - want).abs() < 2e-3, "{dx}: {got} vs {want}");
        }
        // Weights of the usable records sum to one.
        let recs = [
            rec,
            HwRecord {
                x: QPos { x: 1050, ..rec.x },
                ..rec
            },
            HwRecord {
                x: QPos { x: 5000, ..rec.x },
                ..rec
            },
        ];
        let u = ic_lookup(QPos { x: 1020, ..rec.x }, up, &recs, &c);
        assert_eq!(u.iter().map(|x| x.0).collect::<Vec<_>>(), vec![0, 1]);
        let s: f64 = u.iter().map(|x| x.1.to_f64()).sum();
        assert!((s - 1.0).abs() < 2e-3, "{s}");
        assert!(u[0].1.to_bits() > u[1].1.to_bits());
        assert!(ic_lookup(QPos { x: 9000, ..rec.x }, up, &recs, &c).is_empty());
        // An unknown radius falls back.
        assert_eq!(record_radius(Fp16::INFINITY, &c), (c.r_fallback, false));
        assert_eq!(record_radius(Fp16::ZERO, &c), (c.r_fallback, true));
        assert_eq!(record_radius(Fp16::ONE, &c), (Fp16::ONE, true));
    }

    #[test]
    fn table_matches_the_f32_combined_table() {
        let e = [0.0f32, 4.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0];
        let cells: Vec<Fp16> = e.iter().map(|&x| Fp16::from_f32(x)).collect();
        let hw = HwTable::new(&cells, 26); // 26/256 ~ 0.1
        let f = super::super::importance::CombinedTable::new(&e, 26.0 / 256.0);
        for c in 0..8 {
            let p = hw.q[c] as f64 / hw.total as f64;
            assert!((p - f64::from(f.p[c])).abs() < 1e-6, "{c}");
        }
        assert_eq!(hw.pick(0), 0);
        assert_eq!(hw.pick((1 << 24) - 1), 7);
        let z = HwTable::new(&[Fp16::ZERO; 8], 26);
        assert_eq!((z.q.clone(), z.total), (vec![1; 8], 8));
        let g = HwTable::new(
            &[Fp16::NAN, Fp16::INFINITY, Fp16::ONE, Fp16::from_f64(-1.0)],
            0,
        );
        assert_eq!(g.q[0], g.q[1]);
        assert!(g.q[2] > g.q[0]);
        // W_IC with a uniform table is pi / N_FG.
        let c = cfg();
        let u = HwTable::new(&[Fp16::ONE; 32], 26);
        let w = w_ic(Some((&u, 3)), &c).to_f64();
        assert!((w - std::f64::consts::PI / 64.0).abs() < 1e-4, "{w}");
        assert_eq!(w_ic(None, &c), Fp16::from_f64(std::f64::consts::PI / 64.0));
    }

    /// The hardware estimator is unbiased: the mean of `W_IC L(dir)` for a known radiance
    /// field equals its irradiance, with and without a table.
    #[test]
    fn hardware_estimator_is_unbiased() {
        let c = CtrlConfig::new(0.2, 0.1, 2.0, 0.1, 1, &Params::HARDWARE).unwrap();
        let n = QDir::encode(DVec3::new(0.2, 0.9, -0.1)).unwrap();
        let nn = n.decode();
        let cells: Vec<Fp16> = (0..32)
            .map(|i| Fp16::from_f64(if i < 8 { 5.0 } else { 0.1 }))
            .collect();
        let tab = HwTable::new(&cells, c.floor_q8);
        let count = 100_000u64;
        let mut sum = [0f64; 2];
        for i in 0..count {
            let h = |d: u64| (crate::sampling::mix64(i << 2 | d) >> 40) as u32;
            for (k, t) in [None, Some(&tab)].into_iter().enumerate() {
                let cell = t.map(|t| t.pick(h(0)));
                let (u, v) = cell_uv(cell, h(1), h(2), &c);
                let d = fg_direction(n, u, v).decode();
                let w = w_ic(t.zip(cell), &c).to_f64();
                sum[k] += w * d.dot(nn).max(0.0).powi(2);
            }
        }
        for s in sum {
            let m = s / count as f64;
            assert!((m - std::f64::consts::FRAC_PI_2).abs() < 0.015, "mean {m}");
        }
    }

    #[test]
    fn origin_steps_off_the_surface() {
        let x = QPos {
            x: 10,
            y: 0,
            z: 65535,
        };
        let n = QDir::encode(DVec3::new(0.0, -0.6, 0.8)).unwrap();
        assert_eq!(
            fg_origin(x, n),
            QPos {
                x: 10,
                y: 0,
                z: 65535
            }
        );
        let n = QDir::encode(DVec3::new(-0.8, 0.6, 0.0)).unwrap();
        assert_eq!(
            fg_origin(x, n),
            QPos {
                x: 9,
                y: 1,
                z: 65535
            }
        );
    }

    #[test]
    fn configuration_is_checked() {
        let p = Params::HARDWARE;
        assert!(CtrlConfig::new(0.0, 0.1, 2.0, 0.1, 64, &p).is_err());
        assert!(CtrlConfig::new(0.2, 0.0, 2.0, 0.1, 64, &p).is_err());
        assert!(CtrlConfig::new(0.2, 0.1, 2.0, 20.0, 64, &p).is_err());
        assert!(CtrlConfig::new(0.2, 0.1, 2.0, 0.1, 0, &p).is_err());
        let c = CtrlConfig::new(0.05, 0.1, 2.0, 0.1, 64, &p).unwrap();
        assert_eq!(c.eps_max_q16, 3277);
        assert_eq!(c.floor_q8, 26);
    }
}
