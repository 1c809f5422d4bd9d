//! `pmsim packets`: every packet's fields with bit offsets and widths (seed Tables 7.2-7.6), as
//! text or JSON, from `pm_model::catalog` (the same catalog `pm-gen-rtl` writes into
//! `rtl/pm_pkg.sv`).

use anyhow::Result;
use pm_model::catalog;
use pm_model::packet::FieldLayout;
use pm_model::params::Params;
use std::process::ExitCode;

/// Print every packet's fields with bit offsets and widths (Tables 7.2-7.6).
#[derive(clap::Args)]
pub struct Args {
    /// Print JSON: a list of packets with name, bits, bytes and fields (name, offset, width).
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: &Args) -> Result<ExitCode> {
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
