//! `pmsim`'s subcommands, one file each: its clap `Args` (help texts and defaults) and its
//! `run`. `src/main.rs` only lists them. RTL commands: [`selftest`], [`fp16`], [`cosim`], [`merge`],
//! [`bench`] (`lockstep`, `gatherer`); model commands: [`render`], [`reference`], [`compare`], [`sweep`], [`chart`], [`bandwidth`],
//! [`packets`], [`enums`], [`gen_rtl`], [`bench`] (`knn`). Without Verilator at build time (no `pm_rtl`
//! cfg, see `build.rs`) the RTL commands fail with [`needs_verilator`]'s one line.

pub mod bandwidth;
pub mod bench;
pub mod chart;
pub mod compare;
pub mod cosim;
pub mod enums;
pub mod fp16;
pub mod gen_rtl;
pub mod merge;
pub mod packets;
pub mod reference;
pub mod render;
pub mod scaling;
pub mod selftest;
pub mod sweep;

/// The error of an RTL command in a `pmsim` built without Verilator.
#[cfg(not(pm_rtl))]
pub fn needs_verilator(command: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "`pmsim {command}` runs the RTL, and this pmsim was built without it because Verilator \
         was not on PATH: install it (`sudo apt-get install -y verilator`) and rebuild \
         (`cargo build --release`)"
    )
}
