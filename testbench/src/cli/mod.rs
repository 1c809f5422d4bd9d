//! `pmsim`'s subcommands, one file each: its clap `Args` (help texts and defaults) and its
//! `run`. `src/main.rs` only lists them. RTL commands: [`selftest`], [`fp16`], [`cosim`],
//! [`bench`] (`lockstep`, `gatherer`); model commands: [`render`], [`reference`], [`sweep`],
//! [`packets`], [`gen_rtl`], [`bench`] (`knn`).

pub mod bench;
pub mod cosim;
pub mod fp16;
pub mod gen_rtl;
pub mod packets;
pub mod reference;
pub mod render;
pub mod selftest;
pub mod sweep;
