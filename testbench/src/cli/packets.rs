//! `pmsim packets`: every packet's fields with bit offsets and widths (seed Tables 7.2-7.6), as
//! text or JSON, from `pm_model::catalog` (the same catalog `pm-gen-rtl` writes into
//! `rtl/pm_pkg.sv`); with `--filter NAME`, a GTKWave translate filter process that shows a
//! packet port's value field by field in the waveform (docs/waves.md).

use anyhow::Result;
use pm_model::catalog;
use pm_model::catalog::BusLayout;
use pm_model::packet::{FieldLayout, PacketLayout};
use pm_model::params::Params;
use std::process::ExitCode;

/// Print every packet's fields with bit offsets and widths (Tables 7.2-7.6).
#[derive(clap::Args)]
pub struct Args {
    /// Print JSON: a list of packets with name, bits, bytes and fields (name, offset, width).
    #[arg(long)]
    pub json: bool,
    /// Act as a GTKWave "Translate Filter Process" for packet NAME (e.g. ctrl_fg_ray): read a
    /// value per line on stdin (hex, or binary with --radix bin), write its fields by name.
    #[arg(long, value_name = "NAME")]
    pub filter: Option<String>,
    /// The radix of the values --filter reads (GTKWave's data format of the trace).
    #[arg(long, value_enum, default_value_t = Radix::Hex, requires = "filter")]
    pub radix: Radix,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Radix {
    Hex,
    Bin,
}

/// What `--filter` decodes: one packet, or a bus whose type field picks the variant.
pub enum Target {
    Packet(PacketLayout),
    Bus(BusLayout, Vec<PacketLayout>),
}

impl Target {
    /// The packet or bus called `name`.
    pub fn find(params: &Params, name: &str) -> Option<Self> {
        if let Some(l) = catalog::find(params, name) {
            return Some(Target::Packet(l));
        }
        let b = catalog::buses(params)
            .into_iter()
            .find(|b| b.name == name)?;
        let vs = b
            .variants
            .iter()
            .filter_map(|(_, _, n)| catalog::find(params, n))
            .collect();
        Some(Target::Bus(b, vs))
    }

    fn bits(&self) -> usize {
        match self {
            Target::Packet(l) => l.bits,
            Target::Bus(b, _) => b.bits,
        }
    }
}

type Bits = bitvec::vec::BitVec<u32, bitvec::order::Lsb0>;

/// A waveform value (most significant digit first, an optional 0x/0b) as `width` bits; `None`
/// if a digit is not of the radix (x, z) or the value is wider.
fn parse_bits(value: &str, radix: Radix, width: usize) -> Option<Bits> {
    let v = value.trim();
    let digits = v
        .strip_prefix("0x")
        .or_else(|| v.strip_prefix("0b"))
        .unwrap_or(v);
    let per = match radix {
        Radix::Hex => 4,
        Radix::Bin => 1,
    };
    let mut bits = Bits::repeat(false, width);
    for (k, c) in digits.chars().rev().enumerate() {
        let d = c.to_digit(1 << per)?;
        for b in 0..per {
            if d >> b & 1 == 1 {
                let i = k * per + b;
                if i >= width {
                    return None;
                }
                bits.set(i, true);
            }
        }
    }
    Some(bits)
}

/// The fields of `layout` in `bits`: `path=0x..` per leaf, binary16 leaves as numbers.
fn fields(layout: &PacketLayout, bits: &Bits) -> String {
    let mut out = Vec::new();
    for leaf in layout.leaves() {
        if leaf.offset + leaf.width > bits.len() {
            continue;
        }
        let x = pm_model::packet::load(bits, leaf.offset, leaf.width);
        if leaf.fp16 {
            let f = pm_model::num::Fp16::from_bits(x as u16);
            out.push(format!("{}={}", leaf.path, f.to_f32()));
        } else {
            out.push(format!("{}={x:#x}", leaf.path));
        }
    }
    out.join(" ")
}

/// One value of a waveform as the packet's fields by name (a bus: its variant's short name,
/// then that variant's fields); a value with x or z digits, or one that does not parse, is
/// returned as given (a filter must answer every line).
pub fn translate(target: &Target, radix: Radix, value: &str) -> String {
    let Some(bits) = parse_bits(value, radix, target.bits()) else {
        return value.trim_end().to_string();
    };
    match target {
        Target::Packet(l) => fields(l, &bits),
        Target::Bus(b, vs) => {
            let code = pm_model::packet::load(&bits, b.type_offset, b.type_width as usize);
            match b.variants.iter().find(|(c, _, _)| *c == code) {
                Some((_, short, name)) => match vs.iter().find(|l| l.name == *name) {
                    Some(l) => format!("{short}: {}", fields(l, &bits)),
                    None => short.to_string(),
                },
                None => format!("type={code:#x} (no such variant)"),
            }
        }
    }
}

/// The filter loop: a line in, a line out, flushed (GTKWave waits for each answer).
fn filter(name: &str, radix: Radix) -> Result<ExitCode> {
    use std::io::{BufRead, Write};
    let p = Params::HARDWARE;
    let Some(target) = Target::find(&p, name) else {
        let mut names: Vec<&str> = catalog::packets(&p).iter().map(|l| l.name).collect();
        names.extend(catalog::buses(&p).iter().map(|b| b.name));
        return Err(pm_testbench::error::Error::flag(
            "--filter",
            format!("`{name}` is not a packet; give one of {}", names.join(", ")),
        )
        .into());
    };
    let stdin = std::io::stdin();
    let mut out = std::io::stdout().lock();
    for line in stdin.lock().lines() {
        let line = line?;
        writeln!(out, "{}", translate(&target, radix, &line))?;
        out.flush()?;
    }
    Ok(ExitCode::SUCCESS)
}

pub fn run(a: &Args) -> Result<ExitCode> {
    if let Some(name) = &a.filter {
        return filter(name, a.radix);
    }
    let p = Params::HARDWARE;
    let all = catalog::packets(&p);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&all)?);
        return Ok(ExitCode::SUCCESS);
    }
    for l in &all {
        let stated = l
            .stated_bytes
            .map(|b| format!(", chapter states {b} bytes"))
            .unwrap_or_default();
        println!(
            "{} (Table {}): {} bits, {} bytes{stated}\n  {}",
            l.name, l.table, l.bits, l.bytes, l.title
        );
        println!("  {:<20} {:>6} {:>6}", "field", "offset", "width");
        for f in &l.fields {
            show(f, 0);
        }
        println!();
    }
    for b in catalog::buses(&p) {
        let v: Vec<String> = b
            .variants
            .iter()
            .map(|(c, _, n)| format!("{c} = {n}"))
            .collect();
        println!(
            "bus {}: {} bits, type at [{}:{}]: {}",
            b.name,
            b.bits,
            b.type_offset + b.type_width as usize - 1,
            b.type_offset,
            v.join(", ")
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// One field and its sub-fields, indented by depth (array elements after the first skipped).
fn show(f: &FieldLayout, depth: usize) {
    let name = format!("{}{}", "  ".repeat(depth), f.name);
    let value = f.value.map(|v| format!("  = {v}")).unwrap_or_default();
    println!("  {name:<20} {:>6} {:>6}{value}", f.offset, f.width);
    for c in &f.fields {
        if !c.name.starts_with('[') || c.offset == f.offset {
            show(c, depth + 1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The filter's fields are the catalogue's: a value built field by field reads back by name.
    #[test]
    fn a_packet_value_translates_to_its_fields() {
        let p = Params::HARDWARE;
        for layout in catalog::packets(&p) {
            let leaves = layout.leaves();
            let mut bits =
                bitvec::vec::BitVec::<u32, bitvec::order::Lsb0>::repeat(false, layout.bits);
            // Each leaf's lowest bit set: the value of every non-fp16 leaf is 1.
            for l in &leaves {
                bits.set(l.offset, true);
            }
            let hex: String = (0..layout.bits.div_ceil(4))
                .rev()
                .map(|d| {
                    let n = (0..4)
                        .filter(|b| d * 4 + b < layout.bits && bits[d * 4 + b])
                        .fold(0u32, |n, b| n | 1 << b);
                    char::from_digit(n, 16).unwrap()
                })
                .collect();
            let target = Target::Packet(layout.clone());
            let t = translate(&target, Radix::Hex, &hex);
            for l in leaves.iter().filter(|l| !l.fp16) {
                assert!(
                    t.contains(&format!("{}=0x1", l.path)),
                    "{}: {t}",
                    layout.name
                );
            }
            let bin: String = (0..layout.bits)
                .rev()
                .map(|i| if bits[i] { '1' } else { '0' })
                .collect();
            assert_eq!(translate(&target, Radix::Bin, &bin), t);
            // Unknown digits and values too wide are answered unchanged.
            assert_eq!(translate(&target, Radix::Hex, "xz\n"), "xz");
            let wide = format!("1{}", "0".repeat(layout.bits.div_ceil(4)));
            assert_eq!(translate(&target, Radix::Hex, &wide), wide);
        }
    }

    /// A bus value is shown as the variant its type field names.
    #[test]
    fn a_bus_value_translates_to_its_variant() {
        let p = Params::HARDWARE;
        for b in catalog::buses(&p) {
            let target = Target::find(&p, b.name).unwrap();
            for (code, short, _) in &b.variants {
                let mut bits = Bits::repeat(false, b.bits);
                for k in 0..b.type_width as usize {
                    bits.set(b.type_offset + k, code >> k & 1 == 1);
                }
                let bin: String = (0..b.bits)
                    .rev()
                    .map(|i| if bits[i] { '1' } else { '0' })
                    .collect();
                let t = translate(&target, Radix::Bin, &bin);
                assert!(t.starts_with(&format!("{short}:")), "{}: {t}", b.name);
            }
        }
        assert!(Target::find(&p, "no_such_packet").is_none());
    }
}
