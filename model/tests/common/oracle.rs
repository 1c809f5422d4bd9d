//! Independent oracles' shared helpers (`model/tests/datapath_oracle.rs`,
//! `ctrl_datapath_oracle.rs`): binary16 decoded and rounded by this code, not by
//! `pm_model::num::Fp16` (docs/formats.md, "fp16"), and the integer tables of the generated
//! SystemVerilog packages parsed from their text, so a wrong table word fails whether it comes
//! from the Rust generator or from an edit of the package.

use std::path::Path;

/// The value of binary16 bits: sign bit 15, exponent 14:10 (bias 15), fraction 9:0.
pub fn f16_value(bits: u16) -> f64 {
    let s = if bits & 0x8000 != 0 { -1.0 } else { 1.0 };
    let e = i32::from((bits >> 10) & 0x1f);
    let f = f64::from(bits & 0x3ff);
    match e {
        0 => s * f * 2f64.powi(-24),
        31 if f == 0.0 => s * f64::INFINITY,
        31 => f64::NAN,
        _ => s * (1.0 + f / 1024.0) * 2f64.powi(e - 15),
    }
}

/// `v` (finite, >= 0) rounded to the nearest binary16 value, ties to even, subnormals kept;
/// `+inf` from 65520 on.
pub fn f16_round(v: f64) -> f64 {
    assert!(v >= 0.0 && v.is_finite(), "{v}");
    if v == 0.0 {
        return 0.0;
    }
    // Spacing of binary16 values at v: 2^(e - 10), e = max(floor(log2 v), -14).
    let e = (v.log2().floor() as i32).max(-14);
    // log2 may be off by one at a power of two: fix the exponent exactly.
    let e = if v < 2f64.powi(e) && e > -14 {
        e - 1
    } else if v >= 2f64.powi(e + 1) {
        e + 1
    } else {
        e
    };
    let q = 2f64.powi(e - 10);
    let r = (v / q).round_ties_even() * q; // v / q is exact (a power-of-two scaling)
    if r >= 65520.0 {
        f64::INFINITY
    } else {
        r
    }
}

/// The packets' clamp (docs/gatherer.md, "fp16 operations"): NaN and negative -> 0, inf -> 65504.
pub fn clamp(v: f64) -> f64 {
    if v.is_nan() || v <= 0.0 {
        0.0
    } else if v.is_infinite() {
        65504.0
    } else {
        v
    }
}

/// One binary16 ulp at `v` (> 0, finite).
pub fn f16_ulp(v: f64) -> f64 {
    2f64.powi((v.log2().floor() as i32).max(-14) - 10)
}

/// The integers of the SystemVerilog array literal `NAME [...] = '{ ... };` in the package.
pub fn sv_table(pkg: &str, name: &str) -> Vec<i64> {
    let start = pkg
        .find(&format!(" {name} ["))
        .unwrap_or_else(|| panic!("the package has no table {name}"));
    let body = &pkg[start..];
    let open = body.find("'{").expect("array literal") + 2;
    let close = body[open..].find('}').expect("end of literal") + open;
    body[open..close]
        .split(',')
        .map(|t| {
            let t = t.trim();
            let (neg, t) = match t.strip_prefix('-') {
                Some(r) => (true, r),
                None => (false, t),
            };
            let (_, lit) = t.split_once('\'').unwrap_or_else(|| panic!("literal {t}"));
            let lit = lit.trim_start_matches('s');
            let v = match lit.split_at(1) {
                ("d", d) => d.parse::<i64>().unwrap(),
                ("h", h) => i64::from_str_radix(h, 16).unwrap(),
                _ => panic!("literal {t}"),
            };
            if neg {
                -v
            } else {
                v
            }
        })
        .collect()
}

/// The integer of `localparam ... NAME = <literal>;` (decimal or `'h` hex).
pub fn sv_scalar(pkg: &str, name: &str) -> i64 {
    let lit = pkg
        .lines()
        .find_map(|l| {
            let (lhs, rhs) = l.split_once('=')?;
            (lhs.split_whitespace().last() == Some(name)).then_some(rhs)
        })
        .unwrap_or_else(|| panic!("the package has no {name}"));
    let lit = lit.split(';').next().unwrap().trim();
    match lit.split_once("'h") {
        Some((_, h)) => i64::from_str_radix(h, 16).unwrap(),
        None => lit
            .parse()
            .unwrap_or_else(|_| panic!("{name} = {lit}: not an integer")),
    }
}

/// The text of `rtl/<file>`.
pub fn rtl_file(file: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../rtl")
        .join(file);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}
