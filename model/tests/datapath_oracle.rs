//! An independent oracle of the photon gatherer's datapath (`gatherer::datapath`, docs/gatherer.md
//! "Datapath"): every function is recomputed here in f64 from the documented formula, never by
//! calling the datapath, and each datapath result is held to the bound derived in
//! docs/formats.md, "Datapath error bounds". The generated RTL tables (`rtl/pm_pg_pkg.sv`) are
//! parsed and checked against the same f64 references, so a wrong table word fails here whether
//! it comes from the Rust generator or from an edit of the package.
//!
//! binary16 values are decoded and rounded by this file's own code (`f16_value`, `f16_round`),
//! not by `pm_model::num::Fp16`, which is only used to hand bits to the datapath. Randomised
//! tests take `PM_SEED` (decimal or 0x hex) and print it.

mod common;

use common::oracle::{clamp, f16_round, f16_ulp, f16_value, rtl_file, sv_scalar, sv_table};
use pm_model::gatherer::datapath::{self, FinishScale};
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::params::Params;
use pm_model::photon_map::knn::Neighbour;
use pm_model::photon_map::record::{Photon, PhotonDir};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::f64::consts::PI;

/// binary16's unit roundoff: half an ulp of 1.0.
const U: f64 = 1.0 / 2048.0;

fn rng(test: &str, default: u64) -> Pcg64 {
    Pcg64::seed_from_u64(pm_model::sampling::seed_from_env(test, default))
}

// ---------------------------------------------------------------------------------------------
// binary16 written out (docs/formats.md, "fp16")
// ---------------------------------------------------------------------------------------------

#[test]
fn own_binary16_helpers_agree_with_the_format_page() {
    assert_eq!(f16_value(0x0001), 2f64.powi(-24));
    assert_eq!(f16_value(0x0400), 2f64.powi(-14));
    assert_eq!(f16_value(0x3C00), 1.0);
    assert_eq!(f16_value(0x7BFF), 65504.0);
    assert_eq!(f16_round(65519.99), 65504.0);
    assert_eq!(f16_round(65520.0), f64::INFINITY);
    assert_eq!(f16_round(1.0 + 2f64.powi(-11)), 1.0); // tie to even
    assert_eq!(f16_round(1.0 + 3.0 * 2f64.powi(-11)), 1.0 + 2f64.powi(-9));
    assert_eq!(f16_round(2f64.powi(-25)), 0.0); // tie to even (zero)
    assert_eq!(f16_round(1.5 * 2f64.powi(-24)), 2f64.powi(-23));
    for b in 0..0x7C00u16 {
        assert_eq!(f16_round(f16_value(b)), f16_value(b), "{b:#06x}");
    }
}

// ---------------------------------------------------------------------------------------------
// The generated tables, in Rust and in rtl/pm_pg_pkg.sv
// ---------------------------------------------------------------------------------------------

/// `ROM[i]` is `sin(i pi / 4096) x 16384` rounded to the nearest integer (docs/gatherer.md): its
/// error is at most 1/2 LSB, and none of these values is within 1e-6 of a tie, so the rounded
/// integer is unique. Checked for the Rust ROM and the package's `SIN_ROM`.
#[test]
fn sine_rom_is_the_correctly_rounded_quarter_wave() {
    let sv = sv_table(&rtl_file("pm_pg_pkg.sv"), "SIN_ROM");
    let rust = datapath::sin_rom();
    assert_eq!(sv.len(), 2049, "SIN_ROM entries");
    assert_eq!(rust.len(), 2049, "sin_rom() entries");
    let mut worst = 0f64;
    for i in 0..=2048usize {
        let x = (i as f64 * PI / 4096.0).sin() * 16384.0;
        let frac = (x - x.floor() - 0.5).abs();
        assert!(
            frac > 1e-6 || i == 0 || i == 2048,
            "entry {i} is near a tie"
        );
        let want = x.round() as i64;
        assert_eq!(i64::from(rust[i]), want, "sin_rom()[{i}]: sin {x}");
        assert_eq!(sv[i], want, "rtl/pm_pg_pkg.sv SIN_ROM[{i}]: sin {x}");
        worst = worst.max((f64::from(rust[i]) - x).abs());
    }
    println!("sine ROM: worst error {worst:.4} LSB (bound 0.5)");
    assert!(worst <= 0.5);
}

/// `sin_q14(a)`, `cos_q14(a)` for every angle of the circle: within 1/2 LSB of
/// `16384 sin(a pi / 4096)` (the quadrant folding is exact).
#[test]
fn sine_and_cosine_over_the_whole_circle() {
    for a in 0..8192u32 {
        let x = f64::from(a) * PI / 4096.0;
        let s = f64::from(datapath::sin_q14(a));
        let c = f64::from(datapath::cos_q14(a));
        assert!((s - 16384.0 * x.sin()).abs() <= 0.5, "sin angle {a}: {s}");
        assert!((c - 16384.0 * x.cos()).abs() <= 0.5, "cos angle {a}: {c}");
    }
}

/// `LUT[i]` is the binary16 nearest to `1 / (1 + (i + 0.5) / 1024)` (RNE), in Rust and in the
/// package's `RECIP_LUT`.
#[test]
fn reciprocal_lut_is_the_correctly_rounded_midpoint_reciprocal() {
    let sv = sv_table(&rtl_file("pm_pg_pkg.sv"), "RECIP_LUT");
    let rust = datapath::recip_lut();
    assert_eq!(sv.len(), 1024);
    assert_eq!(rust.len(), 1024);
    for i in 0..1024usize {
        let y = 1.0 / (1.0 + (i as f64 + 0.5) / 1024.0);
        let want = f16_round(y);
        // The nearest binary16: no neighbour is closer.
        assert!((want - y).abs() <= f16_ulp(y) / 2.0);
        assert_eq!(
            f16_value(rust[i].to_bits()),
            want,
            "recip_lut()[{i}]: 1/{y}"
        );
        assert_eq!(
            f16_value(sv[i] as u16),
            want,
            "rtl/pm_pg_pkg.sv RECIP_LUT[{i}]: {:#06x}, want {want}",
            sv[i]
        );
    }
}

/// `LUT[idx] 2^-e` approximates `1 / r^2` within `1.5 x 2^-11` relative (docs/formats.md) for
/// every `idx` at the ends and middle of its interval, and for random `r^2` up to 2^64.
#[test]
fn reciprocal_of_r2_within_its_bound() {
    let bound = 1.5 * U;
    let mut worst = 0f64;
    let mut check = |r2: u64| {
        let (e, idx) = datapath::r2_normalise(r2);
        // The normalisation written out: e = floor(log2 r2), idx = the 10 bits below the
        // leading one.
        let e_ref = 63 - r2.leading_zeros();
        let idx_ref = if e_ref >= 10 {
            (r2 >> (e_ref - 10)) & 1023
        } else {
            (r2 << (10 - e_ref)) & 1023
        } as usize;
        assert_eq!((e, idx), (e_ref, idx_ref), "normalise {r2}");
        let approx = f16_value(datapath::recip_lut()[idx].to_bits()) * 2f64.powi(-(e as i32));
        let rel = (approx * r2 as f64 - 1.0).abs();
        assert!(rel <= bound, "r2 {r2}: relative error {rel}");
        worst = worst.max(rel);
    };
    for idx in 0..1024u64 {
        for e in [10u32, 20, 40, 53] {
            let lo = (1024 + idx) << (e - 10);
            let hi = lo + (1u64 << (e - 10)) - 1;
            check(lo);
            check(hi);
            check((lo + hi) / 2);
        }
    }
    for r2 in 1..4096u64 {
        check(r2);
    }
    let mut g = rng("datapath_oracle::reciprocal", 0xDA7A_0001);
    for _ in 0..200_000 {
        let bits = g.random_range(1..64);
        check(g.random::<u64>() >> (64 - bits) | 1);
    }
    println!(
        "reciprocal: worst relative error {:.3} x 2^-11 (bound 1.5)",
        worst / U
    );
}

/// The phi sector boundaries `(cos, sin)(2 pi c / C_J_PHI) x 16384`, nearest integers, and the
/// luminance weights as the nearest binary16 values.
#[test]
fn phi_boundaries_and_luminance_weights() {
    let pkg = rtl_file("pm_pg_pkg.sv");
    let p = Params::HARDWARE;
    let bx = sv_table(&pkg, "PHI_BX");
    let by = sv_table(&pkg, "PHI_BY");
    let rust = datapath::phi_boundaries(p.c_j_phi);
    assert_eq!((bx.len(), by.len(), rust.len()), (8, 8, 8));
    for c in 0..p.c_j_phi {
        let a = 2.0 * PI * c as f64 / p.c_j_phi as f64;
        let want = [(a.cos() * 16384.0).round(), (a.sin() * 16384.0).round()];
        assert_eq!(rust[c].map(f64::from), want, "phi_boundaries[{c}]");
        assert_eq!([bx[c] as f64, by[c] as f64], want, "PHI_BX/BY[{c}]");
    }
    for (name, w, k) in [
        ("LUMA_R", 0.2126, 0),
        ("LUMA_G", 0.7152, 1),
        ("LUMA_B", 0.0722, 2),
    ] {
        let want = f16_round(w);
        assert_eq!(f16_value(sv_scalar(&pkg, name) as u16), want, "{name}");
        assert_eq!(
            f16_value(datapath::luma16()[k].to_bits()),
            want,
            "luma16 {k}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// pow2: one rounding of x 2^s
// ---------------------------------------------------------------------------------------------

/// `pow2(x, s) = clamp(round_RNE(x 2^s))` on every binary16 input (NaN, negatives and infinities
/// included) for shifts across the whole normal and subnormal range and the saturating ends:
/// exact, 0 ulps (a single correctly rounded operation).
#[test]
fn pow2_is_one_rounding_of_x_times_2_to_the_s() {
    let shifts: Vec<i32> = (-45..=45)
        .chain([-600, -512, -100, 100, 511, 600])
        .collect();
    let mut saturated = 0;
    let mut subnormal = 0;
    for s in shifts {
        for b in 0..=u16::MAX {
            let x = clamp(f16_value(b));
            let se = s.clamp(-512, 511);
            let want = clamp(f16_round(x * 2f64.powi(se)));
            let got = datapath::pow2(Fp16::from_bits(b), s);
            assert_eq!(
                f16_value(got.to_bits()),
                want,
                "pow2({b:#06x}, {s}): {:#06x}",
                got.to_bits()
            );
            saturated += usize::from(want == 65504.0 && x * 2f64.powi(se) > 65504.0);
            subnormal += usize::from(want > 0.0 && want < 2f64.powi(-14));
        }
    }
    assert!(
        saturated > 1000 && subnormal > 1000,
        "{saturated} {subnormal}"
    );
}

// ---------------------------------------------------------------------------------------------
// Radiance finish
// ---------------------------------------------------------------------------------------------

fn photon(power: [u16; 3], theta: u8, phi: u8, ravg: Option<u16>) -> Photon {
    Photon::new(
        QPos { x: 0, y: 0, z: 0 },
        power.map(Fp16::from_bits),
        PhotonDir::from_codes(theta, phi).unwrap(),
        ravg.map(Fp16::from_bits),
    )
    .unwrap()
}

/// A random non-negative finite binary16 in `[2^lo, 2^hi)` (log-uniform), as bits.
fn f16_in(g: &mut Pcg64, lo: i32, hi: i32) -> u16 {
    let e = g.random_range(lo..hi) + 15;
    ((e as u16) << 10) | g.random_range(0..1024u16)
}

/// A random k-nearest list: `n` photons in ascending `(dist2, node)` order.
fn random_list(g: &mut Pcg64, n: usize, lo: i32, hi: i32) -> Vec<Neighbour> {
    let mut d = 0u64;
    (0..n)
        .map(|i| {
            d += g.random_range(0..1000);
            let ravg = if g.random_bool(0.3) {
                None
            } else {
                Some(f16_in(g, -12, 0))
            };
            Neighbour {
                node: i as u64 + 1,
                dist2: d,
                photon: photon(
                    [f16_in(g, lo, hi), f16_in(g, lo, hi), f16_in(g, lo, hi)],
                    g.random_range(0..128),
                    g.random_range(0..128),
                    ravg,
                ),
            }
        })
        .collect()
}

/// The relative bound of docs/formats.md for a k-photon radiance in the normal range:
/// `(1 + u)^(k + 3) (1 + 1.5 u) - 1` (k - 1 rounded adds, the scale mantissa, `P`, `T`, `L`; the
/// reciprocal's 1.5 u; `pow2` exact).
fn radiance_bound(k: usize) -> f64 {
    (1.0 + U).powi(k as i32 + 3) * (1.0 + 1.5 * U) - 1.0
}

/// `L_c = S_c / max(r^2, 1) x power_scale / (pi step^2) x f_d_c` in f64, with the exact sum of the
/// listed powers: the datapath's radiance is within [`radiance_bound`] of it, on random lists
/// (1..=64 photons), radii, scales and BRDFs whose intermediates stay in binary16's normal
/// range. The saturating cases are checked to give exactly 65504.
#[test]
fn radiance_finish_within_its_bound() {
    let mut g = rng("datapath_oracle::radiance", 0xDA7A_0002);
    let (mut checked, mut worst, mut saturated) = (0, 0f64, 0);
    let mut worst_k = [0f64; 65];
    for _ in 0..40_000 {
        let k = g.random_range(1..=64usize);
        let list = random_list(&mut g, k, -6, 4);
        let power_scale: f32 = 2f32.powf(g.random_range(-12.0..0.0));
        let step = 2f64.powf(g.random_range(-18.0..-12.0));
        let sc = FinishScale::new(power_scale, step).expect("scale in range");
        let r2 = g.random::<u64>() >> g.random_range(20..64);
        let f_d = [0, 1, 2].map(|_| f16_in(&mut g, -4, 0));
        // Reference (f64, unrounded): the documented formula.
        let sum: [f64; 3] = [0, 1, 2].map(|c| {
            list.iter()
                .map(|n| f16_value(n.photon.power()[c].to_bits()))
                .sum()
        });
        let c_scale = f64::from(power_scale) / (PI * step * step);
        let r2f = r2.max(1) as f64;
        let got = datapath::radiance(datapath::power_sum(&list), f_d.map(Fp16::from_bits), r2, sc);
        let b = radiance_bound(k);
        for c in 0..3 {
            let got_c = f16_value(got[c].to_bits());
            let fd = f16_value(f_d[c]);
            // U = S C / r^2 before the BRDF; T = S P lies in [S/2, 2S] (P = mant LUT).
            let u = sum[c] * c_scale / r2f;
            let l_ref = u * fd;
            if u > 65520.0 * (1.0 + 2.0 * b) {
                // The shift overflows binary16: U saturates at 65504, L = round(65504 f_d).
                let want = f16_round(65504.0 * fd);
                assert_eq!(got_c, want, "saturated L_{c}: U {u}");
                saturated += 1;
                continue;
            }
            // Keep to binary16's normal range for every intermediate (relative bound).
            let normal = sum[c] / 2.0 > 2f64.powi(-13)
                && 2.0 * sum[c] < 30000.0
                && u > 2f64.powi(-13)
                && u < 30000.0
                && l_ref > 2f64.powi(-13);
            if !normal {
                continue;
            }
            let rel = (got_c - l_ref).abs() / l_ref;
            assert!(
                rel <= b,
                "L_{c}: datapath {got_c}, f64 {l_ref}, relative {rel:.3e} > bound {b:.3e} (k {k}, \
                 r2 {r2}, power_scale {power_scale}, step {step}, f_d {:#06x})",
                f_d[c]
            );
            worst = worst.max(rel / b);
            worst_k[k] = worst_k[k].max(rel);
            checked += 1;
        }
    }
    println!(
        "radiance: {checked} channels, worst error {worst:.3} of the bound; k = 1: {:.2} u, \
         k = 50: {:.2} u (bounds {:.2} u, {:.2} u); {saturated} saturated",
        worst_k[1] / U,
        worst_k[50] / U,
        radiance_bound(1) / U,
        radiance_bound(50) / U
    );
    assert!(checked > 20_000, "channels in the normal range: {checked}");
    assert!(saturated > 1000, "saturation reached {saturated} times");
}

/// The power sum alone: `k - 1` rounded additions of non-negative values from +0, in list order,
/// so the relative error is at most `(1 + u)^(k - 1) - 1`; sums past 65504 saturate at 65504.
#[test]
fn power_sum_within_its_bound_and_saturates() {
    let mut g = rng("datapath_oracle::power_sum", 0xDA7A_0003);
    let mut saturated = 0;
    for _ in 0..20_000 {
        let k = g.random_range(0..=64usize);
        let list = random_list(&mut g, k, -10, 16);
        let got = datapath::power_sum(&list);
        for (c, got_c) in got.iter().enumerate() {
            let got_c = f16_value(got_c.to_bits());
            let exact: f64 = list
                .iter()
                .map(|n| f16_value(n.photon.power()[c].to_bits()))
                .sum();
            let b = (1.0 + U).powi(k.max(1) as i32 - 1) - 1.0;
            if exact >= 65520.0 * (1.0 + b) {
                assert_eq!(got_c, 65504.0, "saturated sum of {exact}");
                saturated += 1;
            } else if exact <= 65504.0 * (1.0 - b) {
                assert!(
                    (got_c - exact).abs() <= b * exact,
                    "sum {got_c}, exact {exact}, k {k}"
                );
            }
        }
    }
    assert!(saturated > 100, "{saturated}");
}

// ---------------------------------------------------------------------------------------------
// Energy table and Ravg
// ---------------------------------------------------------------------------------------------

/// A unit vector from polar angle `theta` (from +z) and azimuth `phi` (from +x towards +y).
fn unit(theta: f64, phi: f64) -> [f64; 3] {
    [
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The error of a Q1.14 dot product of two ROM-built unit vectors, in units of 1
/// (docs/formats.md): each component within `3 x 2^-15` (a ROM value's 2^-15 twice and one
/// product rounding), each product within `3 x 2^-15 (|a_i| + |b_i|)`, so the sum within
/// `3 x 2^-15 (|a|_1 + |b|_1) <= 6 sqrt(3) x 2^-15`, plus the final rounding's `2^-15`.
const DOT_ERR: f64 = (6.0 * 1.732_050_807_568_877_2 + 1.0) / 32768.0 * 1.001; // + 2nd order

/// The documented cell of an arrival direction, in f64, or `None` if it is on the back side or
/// within the quantisation margin of a boundary (where either neighbour is right).
fn ref_cell(w: [f64; 3], frame: &[[f64; 3]; 3], p: &Params) -> Result<Option<usize>, ()> {
    let (wx, wy, wz) = (dot(w, frame[0]), dot(w, frame[1]), dot(w, frame[2]));
    if wz.abs() <= 2.0 * DOT_ERR {
        return Err(());
    }
    if wz < 0.0 {
        return Ok(None);
    }
    let ct = p.c_j_theta as f64;
    // row = floor((1 - w_z^2) C_J_THETA), clamped; ambiguous within the error of w_z^2.
    let x = (1.0 - wz * wz) * ct;
    let margin = ct * (2.0 * DOT_ERR + DOT_ERR * DOT_ERR) + 1e-9;
    if (x - x.round()).abs() <= margin && x.round() >= 1.0 && x.round() <= ct - 1.0 {
        return Err(());
    }
    let row = (x.floor().max(0.0) as usize).min(p.c_j_theta - 1);
    // col = the sector of atan2(w_y, w_x) in [0, 2 pi); the angle's error is at most
    // (|dw| + |dB|) / rho with |dw| <= sqrt(2) DOT_ERR and a boundary vector's 2^-15 per axis.
    let rho = (wx * wx + wy * wy).sqrt();
    let ang_err = (2f64.sqrt() * DOT_ERR + 2f64.sqrt() / 32768.0) / rho.max(1e-12) * 1.5;
    let phi = wy.atan2(wx).rem_euclid(2.0 * PI);
    let sector = 2.0 * PI / p.c_j_phi as f64;
    let s = phi / sector;
    let near = (s - s.round()).abs() * sector;
    if near <= ang_err || ang_err > 0.1 {
        return Err(());
    }
    let col = (s.floor() as usize) % p.c_j_phi;
    Ok(Some(row * p.c_j_phi + col))
}

/// The query frame written out (docs/gatherer.md): angles truncated to 12 theta and 13 phi bits,
/// `n = (st cp, st sp, ct)`, `t = (ct cp, ct sp, -st)`, `b = (-sp, cp, 0)`.
fn ref_frame(n: QDir) -> [[f64; 3]; 3] {
    let th = f64::from(n.theta >> 4) * PI / 4096.0;
    let ph = f64::from(n.phi >> 3) * PI / 4096.0;
    let (st, ct, sp, cp) = (th.sin(), th.cos(), ph.sin(), ph.cos());
    [
        [ct * cp, ct * sp, -st],
        [-sp, cp, 0.0],
        [st * cp, st * sp, ct],
    ]
}

/// A photon's arrival direction: minus its direction of travel at `theta = t pi / 128`,
/// `phi = p 2 pi / 128`.
fn ref_arrival(ph: &Photon) -> [f64; 3] {
    let d = ph.dir();
    let v = unit(
        f64::from(d.theta_code()) * PI / 128.0,
        f64::from(d.phi_code()) * 2.0 * PI / 128.0,
    );
    v.map(|c| -c)
}

/// Photon luminance with the exact Rec. 709 weights.
fn ref_luma(ph: &Photon) -> f64 {
    let p = ph.power().map(|v| f16_value(v.to_bits()));
    0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]
}

/// Energy tables of random lists at random query normals: each photon's cell is the documented
/// one wherever the f64 direction is farther from a cell boundary than the Q1.14 quantisation
/// can move it, and each cell's value is within `(1 + u)^(m + 3) - 1` (docs/formats.md) of the
/// exact sum of its `m` photons' luminances (per photon: a weight rounded to binary16, its
/// product and at most two adds, 4 roundings; then `m - 1` adds into the cell).
#[test]
fn energy_table_cells_and_values_within_their_bounds() {
    let p = Params::HARDWARE;
    let mut g = rng("datapath_oracle::energy_table", 0xDA7A_0004);
    let bounds = datapath::phi_boundaries(p.c_j_phi);
    let (mut exact_cells, mut ambiguous, mut cells_checked, mut worst) = (0, 0, 0, 0f64);
    for _ in 0..4000 {
        let n = QDir {
            theta: g.random(),
            phi: g.random(),
        };
        let n_photons = g.random_range(0..=64);
        let list = random_list(&mut g, n_photons, -8, 6);
        let frame = ref_frame(n);
        let frame_q = datapath::hemisphere_frame_q14(n);
        let got = datapath::energy_table(&list, n, &p);
        assert_eq!(got.len(), p.c_j());
        // The cell each photon went to, as the datapath decides it, checked against the
        // reference's where that is unambiguous.
        let mut sums = vec![0f64; p.c_j()];
        let mut count = vec![0usize; p.c_j()];
        for nb in &list {
            let d = nb.photon.dir();
            let v = datapath::photon_dir_q14(d.theta_code(), d.phi_code());
            let dp_cell = datapath::energy_cell(v.map(|c| -c), &frame_q, p.c_j_theta, &bounds);
            match ref_cell(ref_arrival(&nb.photon), &frame, &p) {
                Ok(want) => {
                    assert_eq!(
                        dp_cell,
                        want,
                        "photon ({}, {}) at normal {n:?}",
                        d.theta_code(),
                        d.phi_code()
                    );
                    exact_cells += 1;
                }
                Err(()) => ambiguous += 1,
            }
            if let Some(c) = dp_cell {
                sums[c] += ref_luma(&nb.photon);
                count[c] += 1;
            }
        }
        for c in 0..p.c_j() {
            let got_c = f16_value(got[c].to_bits());
            if count[c] == 0 {
                assert_eq!(got_c, 0.0, "empty cell {c}");
                continue;
            }
            let b = (1.0 + U).powi(count[c] as i32 + 3) - 1.0;
            if sums[c] * (1.0 + b) < 65504.0 && sums[c] > 2f64.powi(-10) {
                let rel = (got_c - sums[c]).abs() / sums[c];
                assert!(
                    rel <= b,
                    "cell {c} of {} photons: {got_c} vs {} ({rel:.3e} > {b:.3e})",
                    count[c],
                    sums[c]
                );
                worst = worst.max(rel / b);
                cells_checked += 1;
            }
        }
    }
    println!(
        "energy table: {exact_cells} photons placed exactly, {ambiguous} within a boundary's \
         margin; {cells_checked} cell values, worst {worst:.3} of the bound"
    );
    assert!(exact_cells > 50 * ambiguous, "{exact_cells} vs {ambiguous}");
    assert!(cells_checked > 10_000);
}

/// Ravg is the field of the first listed photon that carries one, `0x7C00` if none does.
#[test]
fn ravg_is_the_first_photon_carrying_one() {
    let mut g = rng("datapath_oracle::ravg", 0xDA7A_0005);
    let (mut none, mut later) = (0, 0);
    for _ in 0..20_000 {
        let n_photons = g.random_range(0..=8);
        let mut list = random_list(&mut g, n_photons, -4, 4);
        // Often no photon or only later photons carry one.
        for nb in list.iter_mut() {
            if g.random_bool(0.5) {
                let ph = nb.photon;
                let d = ph.dir();
                nb.photon = photon(
                    ph.power().map(|v| v.to_bits()),
                    d.theta_code(),
                    d.phi_code(),
                    None,
                );
            }
        }
        let mut want = 0x7C00u16;
        for (i, nb) in list.iter().enumerate() {
            if let Some(r) = nb.photon.ravg() {
                want = r.to_bits();
                later += usize::from(i > 0);
                break;
            }
        }
        none += usize::from(want == 0x7C00);
        assert_eq!(datapath::ravg(&list).to_bits(), want, "{list:?}");
    }
    assert!(none > 1000 && later > 1000, "{none} {later}");
}
