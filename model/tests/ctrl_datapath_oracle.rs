//! An independent oracle of the controller's hardware datapath (`controller::datapath`,
//! docs/controller.md "Hardware datapath"): every step is recomputed here in f64 from the
//! documented formula, never by calling the datapath (which is only the unit under test), and
//! each result is held to the bound derived in docs/formats.md, "Controller datapath error
//! bounds". The generated tables of `rtl/pm_ctrl_pkg.sv` (`ATAN`, `KINV`, `RINV`) are parsed
//! from the package's text and checked against the exact values, so a wrong word fails here
//! whether it comes from the generator or from an edit of the package.
//!
//! Randomised tests take `PM_SEED` (decimal or 0x hex) and print it.

mod common;

use common::oracle::{f16_round, f16_ulp, f16_value, rtl_file, sv_scalar, sv_table};
use pm_model::controller::datapath::{
    self as dp, CtrlConfig, HwRecord, HwTable, CORDIC_ITERS, EPS_CAP,
};
use pm_model::num::{Fp16, QDir, QPos};
use pm_model::params::Params;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::f64::consts::PI;

fn rng(test: &str, default: u64) -> Pcg64 {
    Pcg64::seed_from_u64(pm_model::sampling::seed_from_env(test, default))
}

const Q16: f64 = 65536.0;
const Q14: f64 = 16384.0;

/// The hardware's angles of a direction code (docs/gatherer.md, "Angles"): theta truncated to
/// its top 12 bits, phi to its top 13, in units of `pi / 4096`.
fn hw_angles(d: QDir) -> (f64, f64) {
    (
        f64::from(d.theta >> 4) * PI / 4096.0,
        f64::from(d.phi >> 3) * PI / 4096.0,
    )
}

/// The exact unit normal at the hardware's angles.
fn unit_at(d: QDir) -> [f64; 3] {
    let (t, p) = hw_angles(d);
    [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
}

/// The exact hemisphere frame `(t, b, n)` at the hardware's angles (docs/gatherer.md).
fn frame_at(d: QDir) -> [[f64; 3]; 3] {
    let (t, p) = hw_angles(d);
    let (st, ct, sp, cp) = (t.sin(), t.cos(), p.sin(), p.cos());
    [
        [ct * cp, ct * sp, -st],
        [-sp, cp, 0.0],
        [st * cp, st * sp, ct],
    ]
}

/// A Table 7.5 direction code decoded (docs/formats.md, "Decode").
fn decode(d: QDir) -> [f64; 3] {
    let t = f64::from(d.theta) * PI / 65536.0;
    let p = f64::from(d.phi) * 2.0 * PI / 65536.0;
    [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
    let c = dot(a, b) / (dot(a, a) * dot(b, b)).sqrt();
    c.clamp(-1.0, 1.0).acos()
}

fn random_dir(g: &mut Pcg64) -> QDir {
    QDir {
        theta: g.random(),
        phi: g.random(),
    }
}

/// A direction within about `spread` radians of `d` (codes nearby).
fn near_dir(g: &mut Pcg64, d: QDir, spread: f64) -> QDir {
    let dt = (spread / (PI / 65536.0)) as i32;
    let dp_ = (spread / (2.0 * PI / 65536.0)) as i32;
    QDir {
        theta: (i32::from(d.theta) + g.random_range(-dt..=dt)).clamp(0, 65535) as u16,
        phi: (i32::from(d.phi) + g.random_range(-dp_..=dp_)) as u16,
    }
}

// ---------------------------------------------------------------------------------------------
// The generated tables
// ---------------------------------------------------------------------------------------------

/// `ATAN[i] = round(atan(2^-i) 2^24 / (2 pi))` and `KINV = round(2^20 / K)`: each word within
/// half an LSB of the exact value (none is within 1e-3 of a tie, so the rounding is unique),
/// in the package and in the Rust tables the generator writes from.
#[test]
fn cordic_tables_are_correctly_rounded() {
    let pkg = rtl_file("pm_ctrl_pkg.sv");
    let atan = sv_table(&pkg, "ATAN");
    assert_eq!(atan.len(), CORDIC_ITERS);
    for (i, &w) in atan.iter().enumerate() {
        let exact = 2f64.powi(-(i as i32)).atan() / (2.0 * PI) * 2f64.powi(24);
        assert!(
            (w as f64 - exact).abs() <= 0.5,
            "ATAN[{i}] = {w}, exact {exact}"
        );
        assert!(
            ((exact - exact.floor()) - 0.5).abs() > 1e-3,
            "ATAN[{i}] near a tie"
        );
        assert_eq!(
            i64::from(dp::atan_table()[i]),
            w,
            "ATAN[{i}]: Rust and package"
        );
    }
    let k: f64 = (0..CORDIC_ITERS)
        .map(|i| (1.0 + 4f64.powi(-(i as i32))).sqrt())
        .product();
    let exact = 2f64.powi(20) / k;
    let kinv = sv_scalar(&pkg, "KINV");
    assert!(
        (kinv as f64 - exact).abs() <= 0.5,
        "KINV = {kinv}, exact {exact}"
    );
    assert_eq!(i64::from(dp::kinv()), kinv);
}

/// `RINV[m] = round(2^25 / (1024 + m))`: every word within half an LSB of the exact
/// reciprocal (relative error at most `0.5 / 16384`).
#[test]
fn radius_reciprocal_lut_is_correctly_rounded() {
    let pkg = rtl_file("pm_ctrl_pkg.sv");
    let rinv = sv_table(&pkg, "RINV");
    assert_eq!(rinv.len(), 1024);
    for (m, &w) in rinv.iter().enumerate() {
        let exact = 2f64.powi(25) / (1024.0 + m as f64);
        assert!(
            (w as f64 - exact).abs() <= 0.5,
            "RINV[{m}] = {w}, exact {exact}"
        );
        assert_eq!(
            i64::from(dp::rinv_lut()[m]),
            w,
            "RINV[{m}]: Rust and package"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Integer primitives
// ---------------------------------------------------------------------------------------------

/// `isqrt` is the floor of the real square root; `fp16_from_fixed(v, f)` is `v 2^-f` rounded
/// once to binary16 (this file's own rounding).
#[test]
fn square_root_and_fixed_to_binary16() {
    let mut g = rng("ctrl_oracle_primitives", 0x15C7);
    for _ in 0..200_000 {
        let x: u64 = g.random::<u64>() >> g.random_range(0..64);
        let r = dp::isqrt(x) as u128;
        assert!(
            r * r <= u128::from(x) && (r + 1) * (r + 1) > u128::from(x),
            "isqrt({x})"
        );
        // Exact in f64 below 2^53.
        let v = x >> 11;
        let frac = g.random_range(0..48u32);
        let want = f16_round(v as f64 * 2f64.powi(-(frac as i32)));
        let got = f16_value(dp::fp16_from_fixed(v, frac).to_bits());
        assert_eq!(got, want, "fp16_from_fixed({v}, {frac})");
    }
}

// ---------------------------------------------------------------------------------------------
// Irradiance cache
// ---------------------------------------------------------------------------------------------

/// Bound of the dot product of two ROM normals against the exact one (docs/formats.md): each
/// Q1.14 component is off by at most `e = 3 2^-15` (two ROM words and one product, half an
/// LSB each), so `|n.n' - n^.n^'| <= 2 e sqrt(3) + 3 e^2`, plus half an LSB of the dot
/// product's own rounding.
fn dot_bound() -> f64 {
    let e = 3.0 / 32768.0;
    2.0 * e * 3f64.sqrt() + 3.0 * e * e + 0.5 / Q14
}

/// `|sqrt(a) - sqrt(b)|` for `|a - b| <= d`, `b >= 0`.
fn sqrt_bound(b: f64, d: f64) -> f64 {
    if b > d {
        d / (b.sqrt() + (b - d).sqrt())
    } else {
        (b + d).sqrt()
    }
}

/// `eps = |x - x_j| / R_j + sqrt(1 - n . n_j)` within its bound, saturated at 16 (Q16.16):
/// - ratio: the floor of the distance in quarter steps (`0.25 / R` steps), RINV's relative
///   error (`0.5 / 16384`), `R` taken as `r 2^16` steps instead of `r 65535` (`1.6e-5`
///   relative), the final rounding (half an LSB);
/// - normal term: [`dot_bound`] through the square root, and the floor of `isqrt`.
#[test]
fn irradiance_cache_error_within_its_bound() {
    let mut g = rng("ctrl_oracle_ic_error", 0x1CE);
    let (mut n_sat, mut n_small, mut worst) = (0, 0, 0.0f64);
    for i in 0..100_000 {
        let x = QPos {
            x: g.random(),
            y: g.random(),
            z: g.random(),
        };
        let reach = [20, 300, 4000][i % 3];
        let off = |g: &mut Pcg64, c: u16| {
            (i32::from(c) + g.random_range(-reach..=reach)).clamp(0, 65535) as u16
        };
        let xj = QPos {
            x: off(&mut g, x.x),
            y: off(&mut g, x.y),
            z: off(&mut g, x.z),
        };
        // A normal radius between 2^-12 and 2^-2 of the extent.
        let r = Fp16::from_bits(g.random_range(3u16..=13) << 10 | g.random_range(0..1024));
        let n = random_dir(&mut g);
        let nj = if i % 4 == 0 {
            random_dir(&mut g)
        } else {
            near_dir(&mut g, n, 0.05)
        };
        let rec = HwRecord {
            pixel: 0,
            x: xj,
            n: nj,
            r,
        };
        let got = f64::from(dp::ic_error_q16(x, n, &rec)) / Q16;

        let d = [x.x, x.y, x.z]
            .iter()
            .zip([xj.x, xj.y, xj.z])
            .map(|(&a, b)| (f64::from(a) - f64::from(b)).powi(2))
            .sum::<f64>()
            .sqrt();
        let r_steps = f16_value(r.to_bits()) * 65535.0;
        let ratio = d / r_steps;
        let b = (1.0 - dot(unit_at(n), unit_at(nj))).max(0.0);
        let want = ratio + b.sqrt();
        let bound = ratio * (0.5 / 16384.0 + 1.6e-5)
            + 0.25 / r_steps
            + 0.5 / Q16
            + sqrt_bound(b, dot_bound())
            + 1.0 / Q16;
        let cap = f64::from(EPS_CAP) / Q16;
        if want - bound >= cap {
            n_sat += 1;
            assert_eq!(got, cap, "saturated: {x:?} {xj:?} r {r:?}");
            continue;
        }
        if want < 1.0 {
            n_small += 1;
        }
        let err = (got - want.min(cap)).abs();
        worst = worst.max(err / bound);
        assert!(
            err <= bound,
            "eps {got} vs {want} (bound {bound}): x {x:?} x_j {xj:?} r {r:?} n {n:?} n_j {nj:?}"
        );
    }
    println!("IC error: worst {worst:.3} of its bound; {n_sat} saturated, {n_small} below 1");
    assert!(n_sat > 100 && n_small > 10_000, "both regimes exercised");
}

/// Weights `w = 1 - eps / eps_max` (Q16.16) within `eps/eps_max 0.5 / eps_kinv + 2^-16`, and
/// a lookup's normalised link weights (binary16) against the exact normalisation of the exact
/// weights of the errors the hardware computed: the usable set is the hardware's (a discrete
/// decision the error bound above covers), the sum of the weights is 1 within the roundings.
#[test]
fn irradiance_cache_weights_within_their_bounds() {
    let mut g = rng("ctrl_oracle_ic_weights", 0x3E1);
    let p = Params::HARDWARE;
    let mut lookups = 0;
    for i in 0..3000 {
        let eps_max = [0.05, 0.2, 0.5, 1.3][i % 4];
        let cfg = CtrlConfig::new(eps_max, 0.1, 2.0, 0.1, 64, &p).unwrap();
        let em = f64::from(cfg.eps_max_q16) / Q16;
        let ew = 0.5 / cfg.eps_kinv as f64 + 1.0 / Q16;
        for _ in 0..20 {
            let eps = g.random_range(0..cfg.eps_max_q16);
            let got = f64::from(dp::ic_weight_q16(eps, &cfg)) / Q16;
            let want = 1.0 - f64::from(eps) / Q16 / em;
            assert!((got - want).abs() <= ew, "w({eps}) {got} vs {want}");
        }
        // A lookup over a list of records around the query.
        let x = QPos {
            x: g.random_range(1000..64000),
            y: g.random_range(1000..64000),
            z: g.random_range(1000..64000),
        };
        let n = random_dir(&mut g);
        let recs: Vec<HwRecord> = (0..g.random_range(1..40))
            .map(|k| HwRecord {
                pixel: k as u8,
                x: QPos {
                    x: x.x + g.random_range(0..40),
                    y: x.y - g.random_range(0..40),
                    z: x.z + g.random_range(0..40),
                },
                n: near_dir(&mut g, n, 0.2),
                r: Fp16::from_f64(g.random_range(0.0005..0.003)),
            })
            .collect();
        let links = dp::ic_lookup(x, n, &recs, &cfg);
        let eps: Vec<u32> = recs.iter().map(|r| dp::ic_error_q16(x, n, r)).collect();
        let usable: Vec<usize> = (0..recs.len())
            .filter(|&k| eps[k] < cfg.eps_max_q16)
            .collect();
        let w: Vec<f64> = usable
            .iter()
            .map(|&k| 1.0 - f64::from(eps[k]) / Q16 / em)
            .collect();
        let total: f64 = w.iter().sum();
        if total * Q16 < 1.0 {
            // The hardware's weights may all round to 0: no link.
            continue;
        }
        assert_eq!(
            links.iter().map(|l| l.0).collect::<Vec<_>>(),
            usable,
            "the usable records, in list order"
        );
        lookups += 1;
        let m = usable.len() as f64;
        let mut sum = 0.0;
        for (&(_, lw), &wk) in links.iter().zip(&w) {
            let want = wk / total;
            let got = f16_value(lw.to_bits());
            // Each weight off by `ew`, the total by `m ew`; the reciprocal `floor(2^40 / T)`
            // and the product's rounding; then one binary16 rounding.
            let bound = (ew + want * m * ew) / (total - m * ew).max(ew)
                + want * 2f64.powi(-20)
                + 2f64.powi(-17)
                + f16_ulp(want.max(2f64.powi(-14))) / 2.0;
            assert!(
                (got - want).abs() <= bound,
                "link {got} vs {want} (bound {bound}), {m} records"
            );
            sum += got;
        }
        assert!(
            (sum - 1.0).abs() <= m * (2f64.powi(-11) + 2f64.powi(-16)) + 1e-3,
            "sum {sum}"
        );
    }
    assert!(lookups > 1000, "{lookups} lookups with links");
}

// ---------------------------------------------------------------------------------------------
// Combined importance sampling
// ---------------------------------------------------------------------------------------------

/// An energy cell's value for the table: a finite non-negative binary16, else 0.
fn cell_value(c: Fp16) -> f64 {
    let v = f16_value(c.to_bits());
    if v.is_finite() && v >= 0.0 {
        v
    } else {
        0.0
    }
}

/// `p_c = 1/2 (1/C) + 1/2 (e_c + f S/C) / (S (1 + f))`, `f = F / 256`; uniform without energy.
fn ref_probabilities(cells: &[Fp16], floor_q8: u32) -> Vec<f64> {
    let e: Vec<f64> = cells.iter().map(|&c| cell_value(c)).collect();
    let c = e.len() as f64;
    let s: f64 = e.iter().sum();
    if s == 0.0 {
        return vec![1.0 / c; e.len()];
    }
    let f = f64::from(floor_q8) / 256.0;
    e.iter()
        .map(|&v| 0.5 / c + 0.5 * (v + f * s / c) / (s * (1.0 + f)))
        .collect()
}

fn random_cells(g: &mut Pcg64, n: usize) -> Vec<Fp16> {
    let hi = g.random_range(1u16..31);
    (0..n)
        .map(|_| match g.random_range(0..20) {
            0 => Fp16::from_bits(0x7e00),                              // NaN
            1 => Fp16::from_bits(0x8000 | g.random::<u16>() & 0x7bff), // negative
            2..=6 => Fp16::ZERO,
            _ => Fp16::from_bits(g.random_range(0..=hi) << 10 | g.random_range(0..1024)),
        })
        .collect()
}

/// The table's probabilities `q_c / T` against [`ref_probabilities`]: the cells are truncated
/// to 16 bits of the largest (each by less than `2^s` units of `2^-24`, `s` the shift), which
/// moves `p_c` by at most `2^s (1 + C e_c / S) / (2 (1 + f) (S - C 2^s))`; the pick is the inverse c.d.f. of
/// the exact probabilities within that bound; `W_IC = pi / (N_FG C p_c)` within one binary16
/// rounding, the divider's floor and the constant's rounding.
#[test]
fn combined_table_pick_and_weight_within_their_bounds() {
    let mut g = rng("ctrl_oracle_is_table", 0x7AB);
    let p = Params::HARDWARE;
    let nc = p.c_j();
    let mut picks = 0u64;
    for i in 0..4000 {
        let floor = [0.0, 0.1, 0.5, 3.0][i % 4];
        let n_fg = [1, 16, 64, 1000][(i / 4) % 4];
        let cfg = CtrlConfig::new(0.1, 0.1, 2.0, floor, n_fg, &p).unwrap();
        let cells = random_cells(&mut g, nc);
        let t = HwTable::new(&cells, cfg.floor_q8);
        let want = ref_probabilities(&cells, cfg.floor_q8);
        let units: Vec<f64> = cells
            .iter()
            .map(|&c| cell_value(c) * 2f64.powi(24))
            .collect();
        let s_units: f64 = units.iter().sum();
        let max = units.iter().cloned().fold(0.0, f64::max) as u64;
        let shift = (64 - max.leading_zeros()).saturating_sub(16);
        let f = f64::from(cfg.floor_q8) / 256.0;
        let mut bounds = Vec::new();
        for c in 0..nc {
            let got = t.q[c] as f64 / t.total as f64;
            let bound = if s_units == 0.0 {
                1e-15
            } else {
                // p = (1 + 2f) / (2 C (1 + f)) + (e_c / S) / (2 (1 + f)) for the truncated
                // cells as for the exact ones; truncating each cell by `d_c < 2^s` and the sum by
                // `D < C 2^s` moves `e_c / S` by at most `2^s max(1, C e_c / S) / (S - D)`.
                let x = units[c] / s_units;
                let t = 2f64.powi(shift as i32);
                t * (1.0 + nc as f64 * x) / (2.0 * (1.0 + f) * (s_units - nc as f64 * t)) + 1e-12
            };
            assert!(
                (got - want[c]).abs() <= bound,
                "p[{c}] {got} vs {} (bound {bound}), cells {cells:?}",
                want[c]
            );
            bounds.push(bound);
            // W_IC of this cell.
            let w = f16_value(dp::w_ic(Some((&t, c)), &cfg).to_bits());
            let exact = PI / (f64::from(n_fg) * nc as f64 * got);
            let ratio = t.total as f64 / t.q[c] as f64 * Q16;
            let wb = exact * (1.0 / ratio + 0.5 / cfg.kw as f64 + 1e-12)
                + f16_ulp(exact.max(2f64.powi(-14))) / 2.0;
            if exact < 65504.0 {
                assert!(
                    (w - exact).abs() <= wb,
                    "W_IC[{c}] {w} vs {exact} (bound {wb})"
                );
            }
        }
        // Picks against the exact c.d.f.
        for _ in 0..16 {
            let u = g.random_range(0..1u32 << 24);
            let c = t.pick(u);
            let uf = f64::from(u) / 2f64.powi(24);
            let lo: f64 = want[..c].iter().sum::<f64>() - bounds[..c].iter().sum::<f64>();
            let hi: f64 = want[..=c].iter().sum::<f64>() + bounds[..=c].iter().sum::<f64>();
            assert!(
                uf >= lo - 1e-12 && uf < hi + 1e-12,
                "u {uf} picked cell {c}: c.d.f. [{lo}, {hi})"
            );
            picks += 1;
        }
    }
    // Without a table: pi / N_FG.
    for n_fg in [1u32, 3, 64, 65535] {
        let cfg = CtrlConfig::new(0.1, 0.1, 2.0, 0.1, n_fg, &p).unwrap();
        let w = f16_value(dp::w_ic(None, &cfg).to_bits());
        let exact = PI / f64::from(n_fg);
        let wb = exact * (0.5 / cfg.kw as f64) + f16_ulp(exact.max(2f64.powi(-14))) / 2.0;
        assert!((w - exact).abs() <= wb, "W_IC({n_fg}) {w} vs {exact}");
    }
    assert!(picks > 60_000);
}

// ---------------------------------------------------------------------------------------------
// Final-gather direction and origin
// ---------------------------------------------------------------------------------------------

/// `sin(a 2 pi / 2^24)` from the ROM with linear interpolation: the ROM's half LSB, the
/// interpolation's `h^2 / 8` (`h = pi / 4096`) and its rounding's half LSB.
const SIN_BOUND: f64 = 1.0 / 32768.0 + (PI / 4096.0) * (PI / 4096.0) / 8.0 + 1.0 / 32768.0;

/// The sample in its cell, the local direction and the world direction code:
/// - `U = (row + u1 2^-24) / C_theta` within `2^-24` (floor), `V` alike;
/// - local `l = (sqrt(U) cos 2 pi V, sqrt(U) sin 2 pi V, sqrt(1 - U))`: each component within
///   `2^-14` (the square root's floor) plus [`SIN_BOUND`] and a product's half LSB;
/// - the direction code against the exact world direction `t l_x + b l_y + n l_z` (the exact
///   frame at the hardware's angles) within the local error, the frame's (each component
///   `3 2^-15`, three of them), the Q.20 rounding, the CORDIC encoder's (residual angle
///   `atan 2^-19`, 20 iterations of shift truncation at `2^-20` each, the angle words' half
///   LSBs) and the code's half step.
#[test]
fn final_gather_direction_within_its_bound() {
    let mut g = rng("ctrl_oracle_fg_dir", 0xF6D);
    let p = Params::HARDWARE;
    let cfg = CtrlConfig::new(0.1, 0.1, 2.0, 0.1, 64, &p).unwrap();
    let (ct, cp) = (cfg.c_theta, cfg.c_phi);
    let local_bound = 1.0 / Q14 + SIN_BOUND + 0.5 / Q14;
    let frame_bound = 3.0 * 3.0 / 32768.0;
    let cordic = (2f64.powi(-19)).atan() + 20.0 * 2f64.powi(-20) + 20.0 * PI * 2f64.powi(-24);
    let code = PI / 65536.0;
    let dir_bound = 3f64.sqrt() * local_bound + frame_bound + 2f64.powi(-20) + 2.0 * cordic + code;
    let mut worst = 0.0f64;
    for i in 0..100_000 {
        let cell = if i % 3 == 0 {
            None
        } else {
            Some(g.random_range(0..(ct * cp) as usize))
        };
        let (u1, u2) = (g.random_range(0..1u32 << 24), g.random_range(0..1u32 << 24));
        let (u, v) = dp::cell_uv(cell, u1, u2, &cfg);
        let (uf, vf) = match cell {
            Some(c) => (
                ((c as u32 / cp) as f64 + f64::from(u1) / 2f64.powi(24)) / f64::from(ct),
                ((c as u32 % cp) as f64 + f64::from(u2) / 2f64.powi(24)) / f64::from(cp),
            ),
            None => (f64::from(u1) / 2f64.powi(24), f64::from(u2) / 2f64.powi(24)),
        };
        let (ug, vg) = (f64::from(u) / 2f64.powi(24), f64::from(v) / 2f64.powi(24));
        assert!(
            (ug - uf).abs() <= 2f64.powi(-24) && ug <= uf,
            "U {ug} vs {uf}"
        );
        assert!(
            (vg - vf).abs() <= 2f64.powi(-24) && vg <= vf,
            "V {vg} vs {vf}"
        );

        let l = dp::local_dir_q14(u, v);
        let lr = [
            ug.sqrt() * (2.0 * PI * vg).cos(),
            ug.sqrt() * (2.0 * PI * vg).sin(),
            (1.0 - ug).sqrt(),
        ];
        for k in 0..3 {
            let e = (f64::from(l[k]) / Q14 - lr[k]).abs();
            assert!(
                e <= local_bound,
                "l[{k}] {} vs {} (u {u}, v {v})",
                l[k],
                lr[k]
            );
        }

        let n = random_dir(&mut g);
        let f = frame_at(n);
        let w = [0, 1, 2].map(|a| f[0][a] * lr[0] + f[1][a] * lr[1] + f[2][a] * lr[2]);
        let d = dp::fg_direction(n, u, v);
        let err = angle(decode(d), w);
        worst = worst.max(err);
        assert!(
            err <= dir_bound,
            "direction {d:?} off by {err} rad (bound {dir_bound}), n {n:?}"
        );
    }
    println!("final-gather direction: worst {worst:.3e} rad, bound {dir_bound:.3e}");
}

/// The CORDIC encoder alone: random Q.20 vectors into codes, against `theta = atan2(r, z)` and
/// `phi = atan2(y, x)` (docs/formats.md). Vectoring `(x, y)` of magnitude `rho` (in LSBs) ends
/// within `atan 2^-19` of the angle (the last rotation), the 20 iterations' shift truncations
/// (at most one LSB each, `20 / rho` radians) and the angle words' half LSBs; theta's CORDIC
/// also sees the error of `r = K rho KINV` (the magnitude's truncations, `KINV`'s rounding, the
/// final rounding); each code adds half a step.
#[test]
fn direction_encoder_within_its_bound() {
    let mut g = rng("ctrl_oracle_cordic", 0xC0D);
    let cordic = |rho: f64| (2f64.powi(-19)).atan() + 20.0 / rho + 20.0 * PI * 2f64.powi(-24);
    let kinv = f64::from(dp::kinv());
    let mut n = 0;
    for i in 0..100_000 {
        let len = f64::from(1u32 << 20);
        let mut w = [0; 3].map(|_| g.random_range(-1.0..1.0f64));
        if i % 4 == 0 {
            // Near the poles, where the phi vector is short.
            w[2] = w[2].signum() * 40.0;
        }
        let m = dot(w, w).sqrt();
        if m < 0.1 {
            continue;
        }
        let d = w.map(|c| (c / m * len).round() as i64);
        let q = dp::encode_dir_q20(d);
        let (x, y, z) = (d[0] as f64, d[1] as f64, d[2] as f64);
        let (rho, mag) = (x.hypot(y), (x * x + y * y + z * z).sqrt());
        let theta = rho.atan2(z);
        let phi = y.atan2(x).rem_euclid(2.0 * PI);
        let tq = f64::from(q.theta) * PI / 65536.0;
        let pq = f64::from(q.phi) * 2.0 * PI / 65536.0;
        let r_err = 20.0 * 1.65 + rho * 0.5 / kinv + 0.5;
        let tb = cordic(mag) + r_err / mag + PI / 131072.0;
        assert!(
            (tq - theta).abs() <= tb,
            "theta {tq} vs {theta} for {d:?} (bound {tb})"
        );
        if rho >= 1.0 {
            let dphi = (pq - phi + PI).rem_euclid(2.0 * PI) - PI;
            let pb = cordic(rho) + PI / 65536.0;
            assert!(dphi.abs() <= pb, "phi {pq} vs {phi} for {d:?} (bound {pb})");
            n += 1;
        }
    }
    assert!(n > 50_000);
}

/// The ray's origin is one position step along the normal: `x_a + n_a` rounded, the ROM
/// normal's component error (`3 2^-15`) and the rounding's half step, clamped to the codes.
#[test]
fn final_gather_origin_is_one_step_along_the_normal() {
    let mut g = rng("ctrl_oracle_origin", 0x0816);
    for _ in 0..100_000 {
        let x = QPos {
            x: g.random(),
            y: g.random(),
            z: g.random(),
        };
        let n = random_dir(&mut g);
        let o = dp::fg_origin(x, n);
        let u = unit_at(n);
        for (k, (&xa, oa)) in [x.x, x.y, x.z].iter().zip([o.x, o.y, o.z]).enumerate() {
            let want = (f64::from(xa) + u[k]).clamp(0.0, 65535.0);
            assert!(
                (f64::from(oa) - want).abs() <= 0.5 + 3.0 / 32768.0,
                "origin[{k}] {oa} vs {want} for {x:?} {n:?}"
            );
        }
    }
}
