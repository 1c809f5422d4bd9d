//! `pmsim chart`: issue 14's error-against-cost chart, photon mapping against the project's
//! path tracer; the work is in `pm_testbench::study::accuracy` (docs/sweep.md, "The accuracy
//! chart"; its test: `testbench/tests/chart.rs`).

use anyhow::Result;
use pm_testbench::study::{accuracy, sweep};
use std::path::PathBuf;
use std::process::ExitCode;

/// Error against cost where the methods differ: photon-mapped renders over a grid, the path
/// tracer at several spp and the chapter's Table 7.1 point, each against one converged path
/// tracing, on the whole image and its indirect part (per pixel and on 8x8 blocks), against
/// rays cast, photons examined, photon-map bytes, derived hardware cycles per frame and wall
/// time. Writes DIR/chart.csv and DIR/chart.png (docs/sweep.md).
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML, see docs/scenes.md).
    pub scene: PathBuf,
    /// Output directory (also caches the reference as DIR/reference.exr and
    /// DIR/reference_direct.exr).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Image size of every point and the reference: WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", default_value = "64x64")]
    pub size: String,
    /// Photon-mapping points: key=v1,v2;key=v3,... over [run] keys (sweep syntax, packet
    /// numerics only).
    #[arg(long, value_name = "SPEC", default_value = accuracy::DEFAULT_GRID)]
    pub grid: String,
    /// [run] settings every photon-mapping point shares (key=value;..., one value each; empty
    /// for the scene's own).
    #[arg(long, value_name = "SPEC", default_value = accuracy::DEFAULT_BASE)]
    pub base: String,
    /// The grid key along which a series' points lie (the others name the series).
    #[arg(long, value_name = "KEY", default_value = accuracy::DEFAULT_CURVE)]
    pub curve: String,
    /// The path tracer's samples per pixel, comma-separated (at least two).
    #[arg(long, value_name = "LIST", default_value = accuracy::DEFAULT_PT_SPP)]
    pub pt_spp: String,
    /// Samples per pixel of the converged reference.
    #[arg(long, value_name = "N", default_value_t = accuracy::DEFAULT_REF_SPP)]
    pub ref_spp: u32,
}

pub fn run(a: &Args) -> Result<ExitCode> {
    let pt_spp = accuracy::parse_spp_list(&a.pt_spp)?;
    let t = std::time::Instant::now();
    let o = accuracy::run(&accuracy::ChartOptions {
        scene: &a.scene,
        out: &a.out,
        size: Some(sweep::parse_size(&a.size)?),
        grid: &a.grid,
        base: &a.base,
        curve: &a.curve,
        pt_spp: &pt_spp,
        ref_spp: a.ref_spp,
        verbose: true,
    })?;
    println!(
        "chart {}: {} points at {} against {} ({} spp) in {:.1} s",
        a.scene.display(),
        o.rows.len(),
        a.size,
        o.reference.display(),
        a.ref_spp,
        t.elapsed().as_secs_f64()
    );
    print!("{}", o.summary);
    println!(
        "hardware cycles are derived: gatherer requests x {} cycles/request (docs/gatherer.md)",
        accuracy::CYCLES_PER_REQUEST
    );
    println!("wrote {}, {}", o.csv.display(), o.png.display());
    Ok(ExitCode::SUCCESS)
}
