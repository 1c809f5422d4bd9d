//! The mismatch report a hardware engineer acts on: cycle, port, expected (model) and actual
//! (RTL) in hex and decoded (packet fields by name, binary16 as value, class and ulp distance),
//! the port's last transactions with the failing one marked, every port that differs in that
//! cycle, and a repro line.

use crate::harness::lockstep::{Options, Record};
use crate::verilated::VERILATOR_VERSION;
use bitvec::prelude::*;
use pm_model::catalog;
use pm_model::num::Fp16;
use pm_model::params::Params;
use pm_model::sim::{CycleModel, Port, PortDir, PortKind, PortMap};
use std::collections::VecDeque;
use std::fmt::Write;

/// One port whose values differ.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PortDiff {
    pub port: String,
    pub expected: Vec<u32>,
    pub actual: Vec<u32>,
}

/// A lockstep failure.
#[derive(Clone, Debug)]
pub struct Mismatch {
    pub cycle: u64,
    pub top: String,
    /// An SVA assertion fired in the RTL this cycle.
    pub sva: bool,
    /// Differing output ports, in declaration order.
    pub ports: Vec<PortDiff>,
    /// The full human-readable report.
    pub text: String,
}

impl std::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

/// Hex of a port value, most significant digit first, exactly `width` bits wide.
pub fn hex(words: &[u32], width: usize) -> String {
    let digits = width.div_ceil(4).max(1);
    let mut s = String::with_capacity(digits);
    for d in (0..digits).rev() {
        let bit = d * 4;
        let w = words.get(bit / 32).copied().unwrap_or(0);
        let mut nib = (w >> (bit % 32)) & 0xf;
        let left = width.saturating_sub(bit);
        if left < 4 {
            nib &= (1 << left) - 1;
        }
        let _ = write!(s, "{nib:x}");
        if d % 8 == 0 && d != 0 {
            s.push('_');
        }
    }
    format!("0x{s}")
}

fn value_bits(words: &[u32], width: usize) -> &BitSlice<u32, Lsb0> {
    &words.view_bits::<Lsb0>()[..width]
}

fn fp16_lane(words: &[u32], lane: usize) -> Fp16 {
    Fp16::from_bits((words[lane / 2] >> (16 * (lane % 2))) as u16)
}

/// Decoded lines for one value of `port`; `other` (if given) marks the fields that differ.
pub fn decode_value(port: &Port, v: &[u32], other: Option<&[u32]>) -> Vec<String> {
    let mut lines = Vec::new();
    match &port.kind {
        PortKind::Bits => {}
        PortKind::Fp16 => {
            for lane in 0..port.width / 16 {
                let a = fp16_lane(v, lane);
                let mut l = format!("lane {lane}: {}", a.describe());
                if let Some(o) = other {
                    let b = fp16_lane(o, lane);
                    if a.to_bits() != b.to_bits() {
                        let d = a
                            .ulp_distance(b)
                            .map(|d| format!("{d} ulp"))
                            .unwrap_or_else(|| "NaN involved".into());
                        let _ = write!(l, "   <-- differs ({d})");
                    }
                }
                lines.push(l);
            }
        }
        PortKind::Packet(name) => {
            let params = Params::HARDWARE;
            let Some(layout) = catalog::find(&params, name) else {
                lines.push(format!("(unknown packet {name})"));
                return lines;
            };
            let bits = value_bits(v, port.width);
            let obits = other.map(|o| value_bits(o, port.width));
            for leaf in layout.leaves() {
                let x = pm_model::packet::load(bits, leaf.offset, leaf.width);
                let hi = leaf.offset + leaf.width - 1;
                let mut l = format!(
                    "{:<18} [{hi:>3}:{:<3}] {:#0w$x}",
                    leaf.path,
                    leaf.offset,
                    x,
                    w = leaf.width.div_ceil(4) + 2
                );
                if leaf.fp16 {
                    let _ = write!(l, " ({})", Fp16::from_bits(x as u16));
                }
                if let Some(ob) = obits {
                    if pm_model::packet::load(ob, leaf.offset, leaf.width) != x {
                        l.push_str("   <-- differs");
                    }
                }
                lines.push(l);
            }
            if let Err(e) = catalog::validate(&params, name, bits) {
                lines.push(format!("not a valid {name}: {e}"));
            }
        }
    }
    lines
}

fn port_value<'a>(pm: &PortMap, idx: usize, rec_buf: &'a [u32]) -> &'a [u32] {
    &rec_buf[pm.range(idx)]
}

/// The buffer (inputs or model outputs) that holds port `idx` in `r`.
fn buf_of<'a>(pm: &PortMap, idx: usize, r: &'a Record) -> &'a [u32] {
    match pm.ports()[idx].dir {
        PortDir::In => &r.inp,
        PortDir::Out => &r.model,
    }
}

fn flag(pm: &PortMap, name: &Option<String>, r: &Record) -> Option<bool> {
    let idx = pm.index(name.as_deref()?)?;
    Some(port_value(pm, idx, buf_of(pm, idx, r))[0] & 1 == 1)
}

/// The git revision of the working tree, for repro lines.
pub fn git_revision() -> String {
    let rev = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let dirty = std::process::Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .is_some_and(|o| !o.stdout.is_empty());
    match rev {
        Some(r) if dirty => format!("{r}+dirty"),
        Some(r) => r,
        None => "unknown".into(),
    }
}

/// Build the report for a failure at `cycle` (the last record in `ring`).
pub fn build(
    model: &dyn CycleModel,
    ring: &VecDeque<Record>,
    cycle: u64,
    sva: bool,
    opts: &Options,
) -> Mismatch {
    let pm = model.ports();
    let last = ring.back().expect("the failing cycle is recorded");
    let mut diffs = Vec::new();
    for (idx, p) in pm.ports().iter().enumerate() {
        if p.dir != PortDir::Out {
            continue;
        }
        let r = pm.range(idx);
        if last.model[r.clone()] != last.rtl[r.clone()] {
            diffs.push(PortDiff {
                port: p.name.clone(),
                expected: last.model[r.clone()].to_vec(),
                actual: last.rtl[r].to_vec(),
            });
        }
    }

    let mut t = String::new();
    let _ = writeln!(t, "LOCKSTEP MISMATCH in {} at cycle {cycle}", model.top());
    if sva {
        let _ = writeln!(
            t,
            "  an SVA assertion fired in the RTL in this cycle (Verilator printed its name and \
             line above)"
        );
    }
    if let Some(first) = diffs.first() {
        let idx = pm.index(&first.port).unwrap_or(0);
        let p = &pm.ports()[idx];
        let qual = match (&p.valid, &p.ready) {
            (Some(v), Some(r)) => format!(", transactions: {v} && {r}"),
            (Some(v), None) => format!(", transactions: {v}"),
            _ => String::new(),
        };
        let _ = writeln!(
            t,
            "  port {} [{}:0] ({}{qual})",
            p.name,
            p.width - 1,
            kind_name(&p.kind)
        );
        let _ = writeln!(t, "    expected (model): {}", hex(&first.expected, p.width));
        let _ = writeln!(t, "    actual   (RTL)  : {}", hex(&first.actual, p.width));
        let de = decode_value(p, &first.expected, Some(&first.actual));
        let da = decode_value(p, &first.actual, Some(&first.expected));
        if !de.is_empty() {
            let _ = writeln!(t, "    decoded, model:");
            for l in de {
                let _ = writeln!(t, "      {l}");
            }
            let _ = writeln!(t, "    decoded, RTL:");
            for l in da {
                let _ = writeln!(t, "      {l}");
            }
        }

        let _ = writeln!(
            t,
            "  last {} transactions on {} (model | RTL), failing one marked >>:",
            opts.history, p.name
        );
        let mut rows: Vec<String> = Vec::new();
        for r in ring.iter() {
            let is_fail = r.cycle == cycle;
            let valid = flag(pm, &p.valid, r);
            let ready = flag(pm, &p.ready, r);
            let txn = valid.unwrap_or(true) && ready.unwrap_or(true);
            if !(txn || is_fail) {
                continue;
            }
            let m = port_value(pm, idx, &r.model);
            let a = port_value(pm, idx, &r.rtl);
            let mark = if is_fail { ">>" } else { "  " };
            let same = if m == a { "" } else { "   <-- differs" };
            rows.push(format!(
                "    {mark} cycle {:>10}  {} | {}{same}",
                r.cycle,
                hex(m, p.width),
                hex(a, p.width)
            ));
        }
        let skip = rows.len().saturating_sub(opts.history);
        for r in &rows[skip..] {
            let _ = writeln!(t, "{r}");
        }
    }
    if diffs.len() > 1 {
        let _ = writeln!(t, "  every port that differs in cycle {cycle}:");
        for d in &diffs {
            let w = pm.index(&d.port).map(|i| pm.ports()[i].width).unwrap_or(32);
            let _ = writeln!(
                t,
                "    {:<20} model {} | RTL {}",
                d.port,
                hex(&d.expected, w),
                hex(&d.actual, w)
            );
        }
    }
    let _ = writeln!(t, "  inputs in cycle {cycle}:");
    for (idx, p) in pm.ports().iter().enumerate() {
        if p.dir == PortDir::In && p.width <= 64 {
            let _ = writeln!(
                t,
                "    {:<20} {}",
                p.name,
                hex(port_value(pm, idx, &last.inp), p.width)
            );
        }
    }
    let _ = writeln!(
        t,
        "  repro: {}   # git {}, {}",
        if opts.repro.is_empty() {
            "(not given)"
        } else {
            &opts.repro
        },
        git_revision(),
        VERILATOR_VERSION
    );
    Mismatch {
        cycle,
        top: model.top().to_string(),
        sva,
        ports: diffs,
        text: t,
    }
}

fn kind_name(k: &PortKind) -> String {
    match k {
        PortKind::Bits => "bits".into(),
        PortKind::Fp16 => "binary16".into(),
        PortKind::Packet(n) => format!("packet {n}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_is_width_exact() {
        assert_eq!(hex(&[0xff], 4), "0xf");
        assert_eq!(hex(&[0xffff_ffff, 0x1], 33), "0x1_ffffffff");
        assert_eq!(hex(&[0x3c00], 16), "0x3c00");
        assert_eq!(hex(&[0b101], 3), "0x5");
    }
}
