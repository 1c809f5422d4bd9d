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

/// Longest line of a vector file (bytes): `AAAA BBBB RRRR FF` is 17.
pub const MAX_VECTOR_LINE: usize = 256;

/// Parse one line of a vector file (`None`: blank or a `#` comment). Operands are 1 to 4 hex
/// digits and nothing else (no sign, no `0x`).
pub fn parse_line(line: &str, file: &str, n: usize) -> anyhow::Result<Option<Vector>> {
    let l = line.trim();
    if l.is_empty() || l.starts_with('#') {
        return Ok(None);
    }
    let t: Vec<&str> = l.split_whitespace().collect();
    // The line is short (MAX_VECTOR_LINE), but quote at most 40 characters of it.
    let shown: String = l.chars().take(40).collect();
    let more = if l.chars().count() > 40 { "..." } else { "" };
    let bad = |what: &str| anyhow::anyhow!("{file}:{n}: {what}: `{shown}{more}`");
    if t.len() < 3 || t.len() > 4 {
        return Err(bad(
            "expected `a b result [flags]` (hex operands, as testfloat_gen writes them)",
        ));
    }
    let hex = |s: &str, name: &str, digits: usize| {
        if s.is_empty() || !s.bytes().all(|c| c.is_ascii_hexdigit()) {
            return Err(bad(&format!("{name} is not hex")));
        }
        if s.len() > digits {
            return Err(bad(&format!("{name} has more than {} bits", 4 * digits)));
        }
        u16::from_str_radix(s, 16).map_err(|_| bad(&format!("{name} is not hex")))
    };
    let flags = match t.get(3) {
        Some(f) => Some(hex(f, "flags", 2).map_err(|_| bad("flags are not 2 hex digits"))? as u8),
        None => None,
    };
    Ok(Some(Vector {
        a: hex(t[0], "operand a", 4)?,
        b: hex(t[1], "operand b", 4)?,
        expected: hex(t[2], "result", 4)?,
        flags,
        line: n,
    }))
}

/// Parse `testfloat_gen f16_add` / `f16_mul` output: `AAAA BBBB RRRR FF` in hex per line.
/// Blank lines and lines starting with `#` are skipped.
pub fn parse(text: &str, file: &str) -> anyhow::Result<Vec<Vector>> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if let Some(v) = parse_line(line, file, i + 1)? {
            out.push(v);
        }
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

/// Vectors checked per batch by [`check_file`] (its memory does not grow with the file).
const FILE_BATCH: usize = 1 << 16;

/// Read and check a vector file, line by line (lines of at most [`MAX_VECTOR_LINE`] bytes),
/// in batches. A file without a vector is an error: it would check nothing.
pub fn check_file(op: Op, path: &Path) -> anyhow::Result<Tally> {
    use pm_model::render::streams::bounded_lines;
    let f = std::fs::File::open(path).map_err(crate::error::Error::path("reading", path))?;
    let file = path.display().to_string();
    let mut total = Tally::default();
    let mut batch = Vec::with_capacity(FILE_BATCH);
    let flush = |batch: &mut Vec<Vector>, total: &mut Tally| {
        let t = check(op, batch);
        total.passed += t.passed;
        total.failed += t.failed;
        let room = 20usize.saturating_sub(total.failures.len());
        total.failures.extend(t.failures.into_iter().take(room));
        batch.clear();
    };
    for l in bounded_lines(std::io::BufReader::new(f), path, MAX_VECTOR_LINE) {
        let (n, text) = l.map_err(crate::error::Error::from)?;
        if let Some(v) = parse_line(&text, &file, n)? {
            batch.push(v);
            if batch.len() == FILE_BATCH {
                flush(&mut batch, &mut total);
            }
        }
    }
    if !batch.is_empty() {
        flush(&mut batch, &mut total);
    }
    if total.passed + total.failed == 0 {
        anyhow::bail!(
            "{file}: no vectors (only blank or `#` lines): nothing to check; `pmsim fp16 add \
             --generate N` writes some"
        );
    }
    Ok(total)
}

/// Write `count` vectors in testfloat_gen's format with SoftFloat as the oracle to `out`,
/// one line at a time.
pub fn generate_to(
    op: Op,
    count: u64,
    seed: u64,
    out: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    for _ in 0..count {
        let a = crate::stim::selftest_top::fp16_operand(&mut rng);
        let b: u16 = if rng.random_bool(0.5) {
            crate::stim::selftest_top::fp16_operand(&mut rng)
        } else {
            rng.random()
        };
        writeln!(out, "{a:04X} {b:04X} {:04X} 00", op.softfloat(a, b))?;
    }
    Ok(())
}

/// [`generate_to`] into a string.
pub fn generate(op: Op, count: u64, seed: u64) -> String {
    let mut v = Vec::new();
    // Writing into a Vec cannot fail.
    let _ = generate_to(op, count, seed, &mut v);
    String::from_utf8(v).unwrap_or_default()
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
            // A panicking thread must not count as an empty, passing share.
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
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
