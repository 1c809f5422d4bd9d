//! Conformance tests of the packet number formats (`pm_model::num`, `docs/formats.md`).
//!
//! fp16 is checked against Berkeley SoftFloat (softfloat-wrapper), an implementation independent
//! of the model's f32-then-round definition; positions and directions against their documented
//! error bounds. Hand-rolled random loops and the proptest properties print their seed and take
//! one from `PM_SEED` (tests/common/mod.rs).
//! The exhaustive 2^32-pair fp16 checks are `#[ignore]`d: run them with
//! `cargo test -p pm-model --test formats -- --ignored` (about 100 s in all).

mod common;

use glam::DVec3;
use pm_model::num::{FormatError, Fp16, PositionFrame, QDir, QPos};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use softfloat_wrapper::{Float, RoundingMode, F16, F32, F64};
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// `PM_SEED` (decimal or `0x` hex) or a fixed default; printed so a failure can be replayed.
fn seeded_rng(test: &str) -> Pcg64 {
    Pcg64::seed_from_u64(pm_model::sampling::seed_from_env(
        test,
        0x0F0F_5EED_2024_0716,
    ))
}

#[derive(Clone, Copy, Debug)]
enum Op {
    Add,
    Sub,
    Mul,
}

impl Op {
    fn model(self, a: u16, b: u16) -> u16 {
        let (a, b) = (Fp16::from_bits(a), Fp16::from_bits(b));
        match self {
            Op::Add => a.add(b),
            Op::Sub => a.sub(b),
            Op::Mul => a.mul(b),
        }
        .to_bits()
    }

    fn softfloat(self, a: u16, b: u16) -> u16 {
        let (a, b) = (F16::from_bits(a), F16::from_bits(b));
        let rne = RoundingMode::TiesToEven;
        match self {
            Op::Add => a.add(b, rne),
            Op::Sub => a.sub(b, rne),
            Op::Mul => a.mul(b, rne),
        }
        .to_bits()
    }

    fn symbol(self) -> &'static str {
        match self {
            Op::Add => "+",
            Op::Sub => "-",
            Op::Mul => "*",
        }
    }
}

fn is_nan_bits(b: u16) -> bool {
    b & 0x7C00 == 0x7C00 && b & 0x03FF != 0
}

/// Model matches SoftFloat: same bits, or SoftFloat NaN (any payload) and model exactly 0x7E00.
fn agrees(model: u16, reference: u16) -> bool {
    if is_nan_bits(reference) {
        model == Fp16::CANONICAL_NAN_BITS
    } else {
        model == reference
    }
}

fn check_pair(op: Op, a: u16, b: u16) {
    let got = op.model(a, b);
    let want = op.softfloat(a, b);
    assert!(
        agrees(got, want),
        "{} {} {}: model {}, softfloat {}",
        Fp16::from_bits(a).describe(),
        op.symbol(),
        Fp16::from_bits(b).describe(),
        Fp16::from_bits(got).describe(),
        Fp16::from_bits(want).describe()
    );
}

/// One operand drawn towards the interesting parts of the encoding.
fn biased_operand(rng: &mut Pcg64) -> u16 {
    let sign = if rng.random::<bool>() { 0x8000 } else { 0 };
    let frac: u16 = rng.random_range(0..0x400);
    let with_exp = |e: u16| sign | (e << 10) | frac;
    match rng.random_range(0..10u32) {
        0 => {
            const EDGES: [u16; 9] = [
                0x0000, 0x0001, 0x0002, 0x03FF, 0x0400, 0x3C00, 0x7BFE, 0x7BFF, 0x7C00,
            ];
            sign | EDGES[rng.random_range(0..EDGES.len())]
        }
        1 => sign | 0x7C00 | frac.max(1), // NaN, any payload (quiet or signalling)
        2 | 3 => with_exp(0),             // subnormal
        4 => with_exp(rng.random_range(1..=2)), // smallest normals
        5 => with_exp(rng.random_range(28..=30)), // near overflow
        6 => with_exp(rng.random_range(13..=17)), // around 1
        _ => rng.random(),
    }
}

/// A second operand related to `a` so that the operation stresses rounding: near-cancellation
/// for sums, products landing in the subnormal range or near overflow for products.
fn structured_partner(op: Op, a: u16, rng: &mut Pcg64) -> u16 {
    match op {
        Op::Add | Op::Sub => {
            let flip = if matches!(op, Op::Add) { 0x8000 } else { 0 };
            let exp_nudge: u16 = rng.random_range(0..3u16) << 10; // same exponent or 1-2 above
            let low: u16 = rng.random_range(0..64);
            let b = (a ^ flip ^ low).wrapping_add(if rng.random::<bool>() { exp_nudge } else { 0 });
            if rng.random_range(0..4u32) == 0 {
                // Far-apart exponents: sticky-bit rounding of a tiny addend.
                (b & 0x83FF) | (u16::from(rng.random_range(0..=30u8)) << 10)
            } else {
                b
            }
        }
        Op::Mul => {
            let ea = i32::from((a >> 10) & 0x1F).clamp(1, 30);
            // Unbiased result exponent: underflow region or overflow region.
            let r: i32 = if rng.random::<bool>() {
                rng.random_range(-26..=-13)
            } else {
                rng.random_range(13..=16)
            };
            let eb = (r + 30 - ea).clamp(0, 30) as u16;
            let sign = if rng.random::<bool>() { 0x8000 } else { 0 };
            sign | (eb << 10) | rng.random_range(0..0x400u16)
        }
    }
}

/// 10^7 operand pairs: 5 M uniform bits, 2 M independently biased, 3 M structured.
fn random_pairs_against_softfloat(op: Op, name: &str) {
    let mut rng = seeded_rng(name);
    for _ in 0..5_000_000 {
        check_pair(op, rng.random(), rng.random());
    }
    for _ in 0..2_000_000 {
        let (a, b) = (biased_operand(&mut rng), biased_operand(&mut rng));
        check_pair(op, a, b);
    }
    for _ in 0..3_000_000 {
        let a = biased_operand(&mut rng);
        let b = structured_partner(op, a, &mut rng);
        if rng.random::<bool>() {
            check_pair(op, a, b);
        } else {
            check_pair(op, b, a);
        }
    }
}

/// All 2^32 operand pairs, split over 2 threads by the first operand.
fn exhaustive_against_softfloat(op: Op) {
    let mismatches: Vec<(u16, u16, u16, u16)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..2u32)
            .map(|t| {
                s.spawn(move || {
                    let mut bad = Vec::new();
                    for a in (t * 0x8000)..((t + 1) * 0x8000) {
                        let a = a as u16;
                        for b in 0..=u16::MAX {
                            let got = op.model(a, b);
                            let want = op.softfloat(a, b);
                            if !agrees(got, want) && bad.len() < 16 {
                                bad.push((a, b, got, want));
                            }
                        }
                    }
                    bad
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_default())
            .collect()
    });
    for &(a, b, got, want) in &mismatches {
        eprintln!(
            "{} {} {}: model {}, softfloat {}",
            Fp16::from_bits(a).describe(),
            op.symbol(),
            Fp16::from_bits(b).describe(),
            Fp16::from_bits(got).describe(),
            Fp16::from_bits(want).describe()
        );
    }
    assert!(
        mismatches.is_empty(),
        "{} mismatches (first shown above)",
        mismatches.len()
    );
}

fn softfloat_from_f64(x: f64) -> u16 {
    F64::from_bits(x.to_bits())
        .to_f16(RoundingMode::TiesToEven)
        .to_bits()
}

fn softfloat_from_f32(x: f32) -> u16 {
    F32::from_bits(x.to_bits())
        .to_f16(RoundingMode::TiesToEven)
        .to_bits()
}

fn check_from_f64(x: f64) {
    let got = Fp16::from_f64(x).to_bits();
    let want = softfloat_from_f64(x);
    assert!(
        agrees(got, want),
        "from_f64({x:e} = {:#018x}): model {}, softfloat {}",
        x.to_bits(),
        Fp16::from_bits(got).describe(),
        Fp16::from_bits(want).describe()
    );
}

fn check_from_f32(x: f32) {
    let got = Fp16::from_f32(x).to_bits();
    let want = softfloat_from_f32(x);
    assert!(
        agrees(got, want),
        "from_f32({x:e} = {:#010x}): model {}, softfloat {}",
        x.to_bits(),
        Fp16::from_bits(got).describe(),
        Fp16::from_bits(want).describe()
    );
}

fn next_up(x: f64) -> f64 {
    if x >= 0.0 {
        f64::from_bits(x.to_bits() + 1)
    } else {
        f64::from_bits(x.to_bits() - 1)
    }
}

fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

// ---------------------------------------------------------------------------------------------
// fp16 arithmetic against SoftFloat
// ---------------------------------------------------------------------------------------------

#[test]
fn fp16_add_matches_softfloat_random() {
    random_pairs_against_softfloat(Op::Add, "fp16_add_matches_softfloat_random");
}

#[test]
fn fp16_mul_matches_softfloat_random() {
    random_pairs_against_softfloat(Op::Mul, "fp16_mul_matches_softfloat_random");
}

#[test]
fn fp16_sub_matches_softfloat_random() {
    let mut rng = seeded_rng("fp16_sub_matches_softfloat_random");
    for _ in 0..1_000_000 {
        check_pair(Op::Sub, rng.random(), rng.random());
        let a = biased_operand(&mut rng);
        let b = structured_partner(Op::Sub, a, &mut rng);
        check_pair(Op::Sub, a, b);
    }
}

/// Every NaN the model produces is 0x7E00, whatever the operands' payloads and signs.
#[test]
fn fp16_nan_results_are_canonical() {
    let nans = [
        0x7C01u16, 0x7DFF, 0x7E00, 0x7E01, 0x7FFF, 0xFC01, 0xFE00, 0xFFFF,
    ];
    for &n in &nans {
        for b in 0..=u16::MAX {
            for op in [Op::Add, Op::Sub, Op::Mul] {
                assert_eq!(op.model(n, b), 0x7E00);
                assert_eq!(op.model(b, n), 0x7E00);
            }
        }
    }
    for (a, b, op) in [
        (0x7C00, 0xFC00, Op::Add),
        (0x7C00, 0x7C00, Op::Sub),
        (0x0000, 0x7C00, Op::Mul),
        (0xFC00, 0x8000, Op::Mul),
    ] {
        assert_eq!(op.model(a, b), 0x7E00);
    }
}

#[test]
#[ignore = "all 2^32 pairs: about 30 s on 2 threads (test profile)"]
fn fp16_add_exhaustive_vs_softfloat() {
    exhaustive_against_softfloat(Op::Add);
}

#[test]
#[ignore = "all 2^32 pairs: about 30 s on 2 threads (test profile)"]
fn fp16_mul_exhaustive_vs_softfloat() {
    exhaustive_against_softfloat(Op::Mul);
}

// ---------------------------------------------------------------------------------------------
// Conversions into fp16
// ---------------------------------------------------------------------------------------------

/// Every f16 value, every midpoint between neighbours (including 0 / min subnormal and
/// MAX / 2^16, the overflow threshold) and the f64 values just either side of each midpoint.
#[test]
fn fp16_from_f64_exhaustive_values_and_midpoints() {
    for bits in 0..=u16::MAX {
        let v = Fp16::from_bits(bits);
        check_from_f64(v.to_f64());
        if v.is_nan() || !v.is_finite() {
            continue;
        }
        let mag = bits & 0x7FFF;
        // Next value up in magnitude; for MAX that is 2^16, the value "after" MAX on the grid.
        let next = if mag == 0x7BFF {
            65536.0
        } else {
            Fp16::from_bits(mag + 1).to_f64()
        };
        let here = Fp16::from_bits(mag).to_f64();
        let mid = (here + next) / 2.0; // exact: both on a 2^-25-fine grid within 53 bits
        let sign = if bits & 0x8000 != 0 { -1.0 } else { 1.0 };
        for x in [mid, next_up(mid), next_down(mid)] {
            check_from_f64(sign * x);
        }
    }
}

/// Random f64: uniform bits, values spread over the binary16 exponent range, and values a few
/// f64 ulps (or a few random low bits) away from binary16 midpoints.
#[test]
fn fp16_from_f64_matches_softfloat_random() {
    let mut rng = seeded_rng("fp16_from_f64_matches_softfloat_random");
    for _ in 0..2_000_000 {
        check_from_f64(f64::from_bits(rng.random()));
    }
    for _ in 0..4_000_000 {
        let exp: i64 = rng.random_range(-30..=17);
        let frac: u64 = rng.random::<u64>() >> 12;
        let sign: u64 = u64::from(rng.random::<bool>()) << 63;
        check_from_f64(f64::from_bits(sign | (((exp + 1023) as u64) << 52) | frac));
    }
    for _ in 0..4_000_000 {
        let mag: u16 = rng.random_range(0..0x7C00);
        let here = Fp16::from_bits(mag).to_f64();
        let next = if mag == 0x7BFF {
            65536.0
        } else {
            Fp16::from_bits(mag + 1).to_f64()
        };
        let mid = (here + next) / 2.0;
        let bits = mid.to_bits();
        let x = if rng.random::<bool>() {
            let d: i64 = rng.random_range(-4..=4);
            f64::from_bits(bits.wrapping_add_signed(d))
        } else {
            // Random low bits: stays near the midpoint at f32-invisible distances.
            f64::from_bits(bits ^ (rng.random::<u64>() & 0x1FFF_FFFF))
        };
        check_from_f64(if rng.random::<bool>() { -x } else { x });
    }
}

#[test]
fn fp16_from_f32_matches_softfloat_random() {
    let mut rng = seeded_rng("fp16_from_f32_matches_softfloat_random");
    for _ in 0..3_000_000 {
        check_from_f32(f32::from_bits(rng.random()));
        // Exponents around the binary16 range, random fractions.
        let exp: u32 = rng.random_range(127 - 30..=127 + 17);
        let x = f32::from_bits(
            (u32::from(rng.random::<bool>()) << 31) | (exp << 23) | (rng.random::<u32>() >> 9),
        );
        check_from_f32(x);
    }
}

#[test]
#[ignore = "all 2^32 f32 values: about 40 s on 2 threads (test profile)"]
fn fp16_from_f32_exhaustive_vs_softfloat() {
    std::thread::scope(|s| {
        for t in 0..2u64 {
            s.spawn(move || {
                for bits in (t << 31)..((t + 1) << 31) {
                    check_from_f32(f32::from_bits(bits as u32));
                }
            });
        }
    });
}

// ---------------------------------------------------------------------------------------------
// Positions
// ---------------------------------------------------------------------------------------------

/// Documented worst-case f64 error on top of half a step, for a point inside `frame`'s box:
/// `2^-53 (3 extent + M)`, `M` the largest |coordinate| of the box (docs/formats.md); checked
/// here with a factor-2 margin (`f64::EPSILON = 2^-52`).
fn position_epsilon(frame: &PositionFrame) -> f64 {
    let far = frame.origin() + DVec3::splat(frame.extent());
    let m = frame.origin().abs().max(far.abs()).max_element();
    f64::EPSILON * (3.0 * frame.extent() + m)
}

fn frame_strategy() -> impl Strategy<Value = PositionFrame> {
    (
        prop::array::uniform3(-1e4f64..1e4),
        prop::array::uniform3(0.0f64..1.0),
        -6i32..6,
    )
        .prop_filter_map("box must fit", |(min, shape, scale)| {
            let size = 10f64.powi(scale);
            let min = DVec3::from_array(min);
            // At least one axis is the longest; the others may even be flat.
            let mut ext = DVec3::from_array(shape) * size;
            ext.x = size;
            PositionFrame::fit(min, min + ext).ok()
        })
}

fn config(cases: u32) -> ProptestConfig {
    common::proptest_config("formats proptest", cases)
}

proptest! {
    #![proptest_config(config(20_000))]

    #[test]
    fn position_inside_box_round_trips_within_half_step(
        frame in frame_strategy(),
        u in prop::array::uniform3(0.0f64..=1.0),
    ) {
        let p = frame.origin() + DVec3::from_array(u) * frame.extent();
        let q = frame.quantize(p);
        prop_assert!(q.is_ok());
        let q = q.unwrap_or_default();
        let back = frame.dequantize(q);
        let limit = frame.max_error() + position_epsilon(&frame);
        let err = (back - p).abs().max_element();
        prop_assert!(err <= limit, "p {p} -> {q:?} -> {back}: error {err:e} > {limit:e}");
        // Rounds to nearest: the neighbouring codes are no closer.
        for axis in 0..3 {
            let t = (p[axis] - frame.origin()[axis]) / frame.step();
            let code = f64::from([q.x, q.y, q.z][axis]);
            prop_assert!((t - code).abs() <= 0.5 + 1e-9, "axis {axis}: t {t}, code {code}");
        }
    }

    #[test]
    fn position_outside_box_saturates(
        frame in frame_strategy(),
        u in prop::array::uniform3(-1.0f64..=1.0),
        far in 1.0f64..1e6,
    ) {
        // Push each coordinate at least one step beyond the code range, below or above.
        let mut p = DVec3::ZERO;
        let mut want = [0u16; 3];
        for axis in 0..3 {
            let o = frame.origin()[axis];
            if u[axis] < 0.0 {
                p[axis] = o - frame.step() * (1.0 + far * -u[axis]);
                want[axis] = 0;
            } else {
                p[axis] = o + frame.extent() + frame.step() * (1.0 + far * u[axis]);
                want[axis] = 65535;
            }
        }
        let q = frame.quantize(p);
        prop_assert_eq!(q, Ok(QPos { x: want[0], y: want[1], z: want[2] }));
    }
}

/// Frames for the exhaustive code round trip: the Cornell box, unit and huge and tiny boxes, an
/// off-origin flat box, and one close to the 2^40-steps-from-origin limit.
fn sample_frames() -> Vec<PositionFrame> {
    let boxes = [
        (DVec3::splat(-1.0), DVec3::splat(1.0)),
        (DVec3::ZERO, DVec3::ONE),
        (DVec3::new(-0.3, 5.0, 1e3), DVec3::new(0.2, 5.0, 1e3 + 0.25)),
        (DVec3::splat(-1e300), DVec3::splat(1e300)),
        (DVec3::splat(1e-300), DVec3::splat(3e-300)),
        (DVec3::splat(1.6e7), DVec3::splat(1.6e7 + 1.0)),
        (
            DVec3::new(-123.456, 7.0, -1e-3),
            DVec3::new(654.321, 8.0, 1e-3),
        ),
    ];
    boxes
        .iter()
        .map(|&(lo, hi)| PositionFrame::fit(lo, hi).unwrap_or_else(|e| panic!("{lo} .. {hi}: {e}")))
        .collect()
}

#[test]
fn position_codes_round_trip_exhaustive() {
    for frame in sample_frames() {
        for c in 0..=u16::MAX {
            let q = QPos {
                x: c,
                y: u16::MAX - c,
                z: c ^ 0x5A5A,
            };
            let back = frame.quantize(frame.dequantize(q));
            assert_eq!(back, Ok(q), "frame {frame:?}");
        }
    }
}

#[test]
fn position_cornell_box_step_and_errors() {
    let f =
        PositionFrame::fit(DVec3::splat(-1.0), DVec3::splat(1.0)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(f.step(), 3.0518043793392844e-5);
    assert_eq!(f.max_error(), 1.5259021896696422e-5);
    // The error names the axis (NaN != NaN, so match rather than compare).
    assert!(matches!(
        f.quantize(DVec3::new(f64::NAN, 0.0, 0.0)),
        Err(FormatError::NonFinite { quantity: "position.x", value }) if value.is_nan()
    ));
    assert!(matches!(
        f.quantize(DVec3::new(0.0, 0.0, f64::INFINITY)),
        Err(FormatError::NonFinite {
            quantity: "position.z",
            ..
        })
    ));
}

// ---------------------------------------------------------------------------------------------
// Directions
// ---------------------------------------------------------------------------------------------

fn from_angles(theta: f64, phi: f64) -> DVec3 {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    DVec3::new(st * cp, st * sp, ct)
}

/// Angle between two vectors, accurate for tiny angles (atan2 of |cross| and dot).
fn angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

fn direction_error(d: DVec3) -> f64 {
    let q = QDir::encode(d).unwrap_or_else(|e| panic!("{d}: {e}"));
    angle(d.normalize(), q.decode())
}

proptest! {
    #![proptest_config(config(50_000))]

    #[test]
    fn direction_error_within_bound_random(v in prop::array::uniform3(-1.0f64..1.0)) {
        let d = DVec3::from_array(v);
        prop_assume!(d.length() > 1e-3);
        let err = direction_error(d);
        prop_assert!(err <= QDir::MAX_ANGULAR_ERROR, "{d}: {err:e}");
    }

    #[test]
    fn direction_error_within_bound_random_angles(theta in 0.0f64..=PI, phi in -7.0f64..7.0) {
        let d = from_angles(theta, phi);
        let err = direction_error(d);
        prop_assert!(err <= QDir::MAX_ANGULAR_ERROR, "theta {theta} phi {phi}: {err:e}");
    }
}

/// Poles, phi near 0 / 2 pi, theta near pi (the saturated cell) and cell corners (half-steps in
/// both angles, where the bound is approached on the equator).
#[test]
fn direction_error_within_bound_adversarial() {
    let mut rng = seeded_rng("direction_error_within_bound_adversarial");
    let a = PI / 131072.0; // half a theta step
    let b = PI / 65536.0; // half a phi step
    let mut worst = 0.0f64;
    let mut check = |d: DVec3| {
        let err = direction_error(d);
        assert!(
            err <= QDir::MAX_ANGULAR_ERROR,
            "{d}: error {err:e} > {:e}",
            QDir::MAX_ANGULAR_ERROR
        );
        worst = worst.max(err);
    };
    // Exact poles and axes.
    for d in [
        DVec3::Z,
        -DVec3::Z,
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
    ] {
        check(d);
    }
    for _ in 0..200_000 {
        let phi = rng.random_range(0.0..std::f64::consts::TAU);
        let tiny = 10f64.powf(rng.random_range(-300.0..-4.0));
        // Near either pole, including inside the saturated cell theta > pi - 3a.
        check(from_angles(tiny, phi));
        check(from_angles(PI - tiny, phi));
        check(from_angles(PI - rng.random_range(0.0..4.0) * a, phi));
        check(DVec3::new(tiny * phi.cos(), tiny * phi.sin(), -1.0));
        // phi just either side of 0 / 2 pi.
        let theta = rng.random_range(0.0..=PI);
        check(from_angles(theta, tiny));
        check(from_angles(theta, -tiny));
        check(DVec3::new(1.0, -tiny, theta.cos()));
        // Cell corners: theta and phi both half a step off a code, nudged by a few ulps.
        let k = f64::from(rng.random_range(0..65535u32));
        let j = f64::from(rng.random_range(0..65536u32));
        let theta = (2.0 * k + 1.0) * a * (1.0 + rng.random_range(-4.0..4.0) * f64::EPSILON);
        let phi = (2.0 * j + 1.0) * b * (1.0 + rng.random_range(-4.0..4.0) * f64::EPSILON);
        check(from_angles(theta, phi));
    }
    // The equator corners come within 1e-6 (relative) of the derived bound: it is tight.
    for k in [32766.0, 32767.0, 32768.0] {
        check(from_angles((2.0 * k + 1.0) * a, 12345.0 * 2.0 * b + b));
    }
    assert!(worst > 0.999 * QDir::MAX_ANGULAR_ERROR, "worst {worst:e}");
}

/// Every theta code with a few phi codes: encode(decode(q)) == q, except theta = 0 (the north
/// pole, where phi is meaningless), which encodes back to (0, 0).
#[test]
fn direction_theta_codes_round_trip_exhaustive() {
    for phi in [0u16, 1, 16383, 16384, 32767, 32768, 49152, 65535] {
        for theta in 0..=u16::MAX {
            let q = QDir { theta, phi };
            let want = if theta == 0 {
                QDir { theta: 0, phi: 0 }
            } else {
                q
            };
            assert_eq!(
                QDir::encode(q.decode()),
                Ok(want),
                "{q:?} -> {}",
                q.decode()
            );
        }
    }
}

/// Every phi code with a few theta codes (including the one nearest each pole).
#[test]
fn direction_phi_codes_round_trip_exhaustive() {
    for theta in [1u16, 2, 100, 16384, 32768, 49152, 65534, 65535] {
        for phi in 0..=u16::MAX {
            let q = QDir { theta, phi };
            assert_eq!(QDir::encode(q.decode()), Ok(q), "{q:?} -> {}", q.decode());
        }
    }
}

#[test]
fn direction_south_pole_saturates() {
    // theta = pi is not representable: -z encodes to the last theta code, pi/65536 away.
    let q = QDir::encode(-DVec3::Z).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        q,
        QDir {
            theta: 65535,
            phi: 0
        }
    );
    let err = angle(-DVec3::Z, q.decode());
    assert!((err - PI / 65536.0).abs() < 1e-15, "{err:e}");
}

// ---------------------------------------------------------------------------------------------
// The written definition
// ---------------------------------------------------------------------------------------------

/// docs/formats.md states the numbers the code uses.
#[test]
fn docs_state_the_constants() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/formats.md");
    let doc = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    for needle in [
        "0x7E00",
        "5.3596e-5",
        "5.359508309e-5",
        "3.0518043793392844e-5",
        "1.5259021896696422e-5",
        "2^40",
    ] {
        assert!(
            doc.contains(needle),
            "docs/formats.md does not mention {needle}"
        );
    }
}
