//! `pmsim`'s subcommands that live outside `main.rs`.

pub mod render;
