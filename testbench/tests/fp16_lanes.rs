//! The RTL fp16 units (`pm_fp16_add`, `pm_fp16_mul` in `pm_fp16_lanes`) against Berkeley
//! SoftFloat and the model: 10^7 random pairs per unit, every special-class pair, the
//! testfloat_gen vector runner, and (ignored) all 2^32 pairs. Seeds from `PM_SEED`.
// The RTL exists only when build.rs found Verilator.
#![cfg(pm_rtl)]

use pm_testbench::stim::fp16_lanes::{self, check, generate, parse, same, LaneRunner, Op};
use pm_testbench::stim::selftest_top::FP16_SPECIALS;
use rand::{Rng, SeedableRng};

fn seed() -> u64 {
    pm_model::sampling::seed_from_env(module_path!(), 1)
}

fn check_pairs(op: Op, pairs: &[(u16, u16)]) -> u64 {
    let mut lanes = LaneRunner::new();
    let mut res = [0u16; 8];
    let mut bad = 0;
    for chunk in pairs.chunks(8) {
        lanes.run(op, chunk, &mut res);
        for (&(a, b), &r) in chunk.iter().zip(&res) {
            let sf = op.softfloat(a, b);
            let nan_ok = r & 0x7c00 != 0x7c00 || r & 0x3ff == 0 || r == 0x7e00;
            if !(same(sf, r) && r == op.model(a, b) && nan_ok) {
                if bad < 10 {
                    eprintln!("{op:?} {a:04x} {b:04x}: softfloat {sf:04x}, RTL {r:04x}");
                }
                bad += 1;
            }
        }
    }
    bad
}

fn random_pairs(seed: u64, n: usize) -> Vec<(u16, u16)> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|i| match i % 4 {
            // Uniform bits, specials against anything, and same-exponent pairs (cancellation).
            0 | 1 => (rng.random(), rng.random()),
            2 => (
                pm_testbench::stim::selftest_top::fp16_operand(&mut rng),
                rng.random(),
            ),
            _ => {
                let a: u16 = rng.random();
                (a, (a & 0xfc00) | (rng.random::<u16>() & 0x83ff))
            }
        })
        .collect()
}

#[test]
fn rtl_add_matches_softfloat_on_10m_random_pairs() {
    let pairs = random_pairs(seed(), 10_000_000);
    assert_eq!(check_pairs(Op::Add, &pairs), 0);
}

#[test]
fn rtl_mul_matches_softfloat_on_10m_random_pairs() {
    let pairs = random_pairs(seed() ^ 0x5eed, 10_000_000);
    assert_eq!(check_pairs(Op::Mul, &pairs), 0);
}

/// Every pair of values from each class: zeros, subnormals (smallest, largest, middle),
/// normals at the edges, one, MAX, infinities and NaNs of several payloads, both signs.
#[test]
fn rtl_special_class_pairs_match_softfloat() {
    let mut vals: Vec<u16> = FP16_SPECIALS.to_vec();
    for e in 0..32u16 {
        for f in [0u16, 1, 0x155, 0x200, 0x3fe, 0x3ff] {
            vals.push(e << 10 | f);
            vals.push(0x8000 | e << 10 | f);
        }
    }
    let pairs: Vec<(u16, u16)> = vals
        .iter()
        .flat_map(|&a| vals.iter().map(move |&b| (a, b)))
        .collect();
    assert!(pairs.len() > 100_000);
    assert_eq!(check_pairs(Op::Add, &pairs), 0);
    assert_eq!(check_pairs(Op::Mul, &pairs), 0);
}

#[test]
fn testfloat_vectors_pass_and_wrong_ones_fail() {
    for op in [Op::Add, Op::Mul] {
        let text = generate(op, 20_000, seed());
        let v = parse(&text, "generated").unwrap();
        let t = check(op, &v);
        assert_eq!((t.passed, t.failed), (20_000, 0));
        // Corrupt one expected result (not into another NaN): that vector must fail.
        let mut bad = v.clone();
        bad[7].expected ^= 0x0001;
        if bad[7].expected & 0x7c00 == 0x7c00 {
            bad[7].expected ^= 0x0400;
        }
        let t = check(op, &bad);
        assert_eq!((t.passed, t.failed), (19_999, 1));
        assert_eq!(t.failures[0].line, 8);
    }
}

#[test]
fn testfloat_parse_errors_name_file_and_line() {
    let e = parse("3C00 3C00 4000 00\n3C00 zz 4000 00\n", "v.txt").unwrap_err();
    assert!(e.to_string().contains("v.txt:2"), "{e}");
    let e = parse("3C00 3C00\n", "v.txt").unwrap_err();
    assert!(e.to_string().contains("v.txt:1"), "{e}");
    let e = parse("13C00 3C00 4000\n", "v.txt").unwrap_err();
    assert!(e.to_string().contains("more than 16 bits"), "{e}");
    // Flags are optional; comments and blank lines are skipped.
    let v = parse("# f16_add\n\n3C00 3C00 4000\n", "v.txt").unwrap();
    assert_eq!(v.len(), 1);
    assert_eq!(v[0].line, 3);
}

#[test]
fn testfloat_known_vectors() {
    // Hand-checked: 1+1=2, 1*1=1, max+max=inf (overflow), smallest subnormal halves to 0
    // (ties to even), inf-inf = NaN (any NaN matches).
    let add = "3C00 3C00 4000 00\n7BFF 7BFF 7C00 05\n7C00 FC00 7FFF 10\n0001 8001 0000 00\n";
    let t = check(Op::Add, &parse(add, "add").unwrap());
    assert_eq!((t.passed, t.failed), (4, 0));
    let mul = "3C00 3C00 3C00 00\n0001 3800 0000 03\n0000 7C00 7E00 10\n";
    let t = check(Op::Mul, &parse(mul, "mul").unwrap());
    assert_eq!((t.passed, t.failed), (3, 0));
}

#[test]
#[ignore = "all 2^32 pairs: about a minute per unit on 2 threads; run with --ignored"]
fn rtl_add_exhaustive() {
    let t = fp16_lanes::exhaustive(Op::Add, 2);
    assert_eq!((t.passed, t.failed), (1 << 32, 0), "{:?}", t.failures);
}

#[test]
#[ignore = "all 2^32 pairs: about a minute per unit on 2 threads; run with --ignored"]
fn rtl_mul_exhaustive() {
    let t = fp16_lanes::exhaustive(Op::Mul, 2);
    assert_eq!((t.passed, t.failed), (1 << 32, 0), "{:?}", t.failures);
}
