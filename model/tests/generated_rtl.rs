//! The committed SystemVerilog generated from the Rust definitions must be fresh: one source of
//! truth for packet layouts and parameters.

use pm_model::params::Params;
use pm_model::svgen::generated_files;
use std::path::PathBuf;

#[test]
fn generated_rtl_is_fresh() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    for (rel, text) in generated_files(&Params::HARDWARE).unwrap() {
        let on_disk = std::fs::read_to_string(root.join(rel)).unwrap_or_default();
        assert!(
            on_disk == text,
            "{rel} is stale: regenerate it with `cargo run -p pm-model --bin pm-gen-rtl` \
             (or `pmsim gen-rtl`) and commit the result"
        );
    }
}

#[test]
fn package_carries_the_single_sourced_parameters() {
    let text = pm_model::svgen::package(&Params::HARDWARE).unwrap();
    for needle in [
        "localparam int unsigned FG_QUEUES        = 17;",
        "localparam int unsigned QUEUE_SLOTS      = 128;",
        "localparam int unsigned S_B              = 10;",
        "localparam int unsigned C_J              = 32;",
        "localparam int unsigned PG_RES_IS_RAVG_W = 539;",
        "fp16_t [31:0] p_li;",
    ] {
        assert!(text.contains(needle), "missing `{needle}`");
    }
    // Other parameters give other packages: the generator follows Params.
    let p = Params {
        c_j_theta: 2,
        c_j_phi: 4,
    };
    let small = pm_model::svgen::package(&p).unwrap();
    assert!(small.contains("localparam int unsigned PG_RES_IS_RAVG_W = 155;"));
}

/// The photon processor's package carries the Rust constants and tables.
#[test]
fn pg_package_carries_the_processor_constants() {
    use pm_model::gatherer::config::{job_width, CFG_W, MAP_CFG_W};
    use pm_model::gatherer::config::{K_MAX, STACK_DEPTH};
    use pm_model::gatherer::datapath::{recip_lut, sin_rom};
    let p = Params::HARDWARE;
    let text = pm_model::gatherer::config::sv_package(&p);
    for needle in [
        format!("localparam int unsigned K_MAX        = {K_MAX};"),
        format!("localparam int unsigned STACK_DEPTH  = {STACK_DEPTH};"),
        format!("localparam int unsigned JOB_W        = {};", job_width(&p)),
        format!("localparam int unsigned PG_MAP_CFG_W = {MAP_CFG_W};"),
        format!("localparam int unsigned PG_CFG_W     = {CFG_W};"),
        format!("15'd{}, 15'd{}", sin_rom()[0], sin_rom()[1]),
        format!(
            "16'h{:04x}, 16'h{:04x}",
            recip_lut()[0].to_bits(),
            recip_lut()[1].to_bits()
        ),
    ] {
        assert!(text.contains(&needle), "missing `{needle}`");
    }
    assert_eq!(K_MAX, 64);
    assert_eq!(job_width(&p), 218);
}
