//! fp16 vectors through the RTL units (`pm_fp16_lanes`) and the model: files in Berkeley
//! TestFloat's `testfloat_gen` format, random pairs and the exhaustive 2^32 sweep, checked
//! against SoftFloat (an independent reference, through `softfloat-wrapper`).

use crate::verilated::{Rtl, PM_FP16_LANES};
use pm_model::hw::fp16_lanes::{lane, set_lane, LANES};
use pm_model::num::Fp16;
use softfloat_wrapper::{Float, RoundingMode, F16};
use std::path::Path;

/// The binary operation under test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Op {
    Add,
    Mul,
}

impl Op {
    pub fn model(self, a: u16, b: u16) -> u16 {
        let (a, b) = (Fp16::from_bits(a), Fp16::from_bits(b));
        match self {
            Op::Add => a.add(b),
            Op::Mul => a.mul(b),
        }
        .to_bits()
    }

    /// Berkeley SoftFloat's result (round to nearest even).
    pub fn softfloat(self, a: u16, b: u16) -> u16 {
        let (a, b) = (F16::from_bits(a), F16::from_bits(b));
        match self {
            Op::Add => a.add(b, RoundingMode::TiesToEven),
            Op::Mul => a.mul(b, RoundingMode::TiesToEven),
        }
        .to_bits()
    }
}

fn is_nan(x: u16) -> bool {
    x & 0x7c00 == 0x7c00 && x & 0x03ff != 0
}

/// Results agree: any NaN matches any NaN, everything else bit for bit.
pub fn same(expected: u16, got: u16) -> bool {
    expected == got || (is_nan(expected) && is_nan(got))
}

/// One vector: operands, expected result, flags (read but not checked).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Vector {
    pub a: u16,
    pub b: u16,
    pub expected: u16,
    pub flags: Option<u8>,
    pub line: usize,
}

/// Parse `testfloat_gen f16_add` / `f16_mul` output: `AAAA BBBB RRRR FF` in hex per line.
/// Blank lines and lines starting with `#` are skipped.
pub fn parse(text: &str, file: &str) -> anyhow::Result<Vec<Vector>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        let bad = |what: &str| anyhow::anyhow!("{file}:{}: {what}: `{l}`", i + 1);
        if t.len() < 3 || t.len() > 4 {
            return Err(bad(
                "expected `a b result [flags]` (hex operands, as testfloat_gen writes them)",
            ));
        }
        let h16 = |s: &str, name: &str| {
            if s.len() > 4 {
                return Err(bad(&format!("{name} has more than 16 bits")));
            }
            u16::from_str_radix(s, 16).map_err(|_| bad(&format!("{name} is not hex")))
        };
        let flags = match t.get(3) {
            Some(f) => Some(u8::from_str_radix(f, 16).map_err(|_| bad("flags are not hex"))?),
            None => None,
        };
        out.push(Vector {
            a: h16(t[0], "operand a")?,
            b: h16(t[1], "operand b")?,
            expected: h16(t[2], "result")?,
            flags,
            line: i + 1,
        });
    }
    Ok(out)
}

/// A failure of one unit on one vector.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Failure {
    pub line: usize,
    pub a: u16,
    pub b: u16,
    pub expected: u16,
    pub rtl: u16,
    pub model: u16,
}

/// Totals of a vector run.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    pub passed: u64,
    pub failed: u64,
    /// The first failures (at most 20 kept).
    pub failures: Vec<Failure>,
}

/// Runs operand pairs through the Verilated lanes, `LANES` pairs per eval.
pub struct LaneRunner {
    rtl: Rtl,
    inp: Vec<u32>,
    out: Vec<u32>,
}

impl Default for LaneRunner {
    fn default() -> Self {
        Self::new()
    }
}

impl LaneRunner {
    pub fn new() -> Self {
        let rtl = Rtl::new(&PM_FP16_LANES, false);
        let (i, o) = (rtl.in_words(), rtl.out_words());
        LaneRunner {
            rtl,
            inp: vec![0; i],
            out: vec![0; o],
        }
    }

    /// RTL results of `op` for up to `LANES` pairs.
    pub fn run(&mut self, op: Op, pairs: &[(u16, u16)], results: &mut [u16]) {
        let half = self.inp.len() / 2;
        for l in 0..LANES {
            let (a, b) = pairs.get(l).copied().unwrap_or((0, 0));
            set_lane(&mut self.inp[..half], l, a);
            set_lane(&mut self.inp[half..], l, b);
        }
        self.rtl.eval(&self.inp, &mut self.out);
        let half_o = self.out.len() / 2;
        let res = match op {
            Op::Add => &self.out[..half_o],
            Op::Mul => &self.out[half_o..],
        };
        for (l, r) in results.iter_mut().enumerate().take(pairs.len()) {
            *r = lane(res, l);
        }
    }
}

/// Check `vectors` on the RTL and on the model: a vector passes when both match its expected
/// result. Flags are not checked (the units have no flag outputs).
pub fn check(op: Op, vectors: &[Vector]) -> Tally {
    let mut t = Tally::default();
    let mut lanes = LaneRunner::new();
    let mut res = [0u16; LANES];
    for chunk in vectors.chunks(LANES) {
        let pairs: Vec<(u16, u16)> = chunk.iter().map(|v| (v.a, v.b)).collect();
        lanes.run(op, &pairs, &mut res);
        for (v, &rtl) in chunk.iter().zip(&res) {
            let model = op.model(v.a, v.b);
            if same(v.expected, rtl) && same(v.expected, model) && !(is_nan(rtl) && rtl != 0x7e00) {
                t.passed += 1;
            } else {
                t.failed += 1;
                if t.failures.len() < 20 {
                    t.failures.push(Failure {
                        line: v.line,
                        a: v.a,
                        b: v.b,
                        expected: v.expected,
                        rtl,
                        model,
                    });
                }
            }
        }
    }
    t
}

/// Read and check a vector file.
pub fn check_file(op: Op, path: &Path) -> anyhow::Result<Tally> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
    let v = parse(&text, &path.display().to_string())?;
    Ok(check(op, &v))
}

/// Generate `count` vectors in testfloat_gen's format with SoftFloat as the oracle.
pub fn generate(op: Op, count: u64, seed: u64) -> String {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut s = String::new();
    for _ in 0..count {
        let a = crate::stim::selftest_top::fp16_operand(&mut rng);
        let b: u16 = if rng.random_bool(0.5) {
            crate::stim::selftest_top::fp16_operand(&mut rng)
        } else {
            rng.random()
        };
        s.push_str(&format!("{a:04X} {b:04X} {:04X} 00\n", op.softfloat(a, b)));
    }
    s
}

/// Every operand pair `a` in `a_range` x all `b`: RTL, model and SoftFloat must agree.
/// Returns the tally; the caller splits `a_range` across threads.
pub fn sweep(op: Op, a_range: std::ops::Range<u32>) -> Tally {
    let mut t = Tally::default();
    let mut lanes = LaneRunner::new();
    let mut res = [0u16; LANES];
    let mut pairs = [(0u16, 0u16); LANES];
    for a in a_range {
        for b0 in (0..=0xffffu32).step_by(LANES) {
            for (l, p) in pairs.iter_mut().enumerate() {
                *p = (a as u16, (b0 + l as u32) as u16);
            }
            lanes.run(op, &pairs, &mut res);
            for (&(a, b), &rtl) in pairs.iter().zip(&res) {
                let reference = op.softfloat(a, b);
                let model = op.model(a, b);
                let ok = rtl == model && same(reference, rtl) && !(is_nan(rtl) && rtl != 0x7e00);
                if ok {
                    t.passed += 1;
                } else {
                    t.failed += 1;
                    if t.failures.len() < 20 {
                        t.failures.push(Failure {
                            line: 0,
                            a,
                            b,
                            expected: reference,
                            rtl,
                            model,
                        });
                    }
                }
            }
        }
    }
    t
}

/// [`sweep`] over all 2^32 pairs on `threads` threads.
pub fn exhaustive(op: Op, threads: u32) -> Tally {
    let threads = threads.clamp(1, 64);
    let per = 0x1_0000u32.div_ceil(threads);
    let parts: Vec<Tally> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..threads)
            .map(|i| {
                let lo = (i * per).min(0x1_0000);
                let hi = ((i + 1) * per).min(0x1_0000);
                s.spawn(move || sweep(op, lo..hi))
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().unwrap_or_default())
            .collect()
    });
    let mut t = Tally::default();
    for p in parts {
        t.passed += p.passed;
        t.failed += p.failed;
        t.failures.extend(p.failures);
    }
    t.failures.truncate(20);
    t
}
