//! Regenerates the SystemVerilog derived from the Rust definitions (every file of
//! `pm_model::svgen::generated_files`: `rtl/pm_pkg.sv`, `rtl/pm_packet_loopback.sv`,
//! `rtl/pm_pg_pkg.sv`) without needing Verilator: `cargo run -p pm-model --bin pm-gen-rtl
//! [-- --check]`. `pmsim gen-rtl` does the same.

use pm_model::params::Params;
use pm_model::svgen::{write_generated, FileState};
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let check = std::env::args().any(|a| a == "--check");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    match write_generated(&root, &Params::HARDWARE, check) {
        Ok(states) => {
            let mut stale = false;
            for (rel, s) in states {
                println!("{rel}: {s:?}");
                stale |= s == FileState::Stale;
            }
            if stale {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("pm-gen-rtl: {e}");
            ExitCode::from(2)
        }
    }
}
