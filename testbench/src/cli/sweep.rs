//! `pmsim sweep`: error against cost over a grid of `[run]` keys and numeric modes, one render
//! per point against a cached converged reference; the work is in `pm_testbench::study::sweep`
//! (docs/sweep.md; its test: `testbench/tests/sweep.rs`).

use anyhow::Result;
use pm_testbench::study::sweep;
use std::path::PathBuf;
use std::process::ExitCode;

/// Error against cost over a grid of [run] parameters and numeric modes: one render per
/// point against a converged reference. Writes DIR/sweep.csv and DIR/sweep.png
/// (docs/sweep.md).
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML, see docs/scenes.md).
    pub scene: PathBuf,
    /// key=v1,v2;key=v3,... over [run] keys and `numerics` (packet, f64); the cartesian
    /// product is rendered. Default: pm_testbench::study::sweep::DEFAULT_GRID.
    #[arg(long, value_name = "SPEC")]
    pub grid: Option<String>,
    /// Output directory (also caches the reference as DIR/reference.exr).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Image size of every point and the reference: WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", default_value = "64x64")]
    pub size: String,
    /// Use this reference EXR instead of rendering one.
    #[arg(long, value_name = "FILE.exr")]
    pub reference: Option<PathBuf>,
    /// Samples per pixel of the rendered reference.
    #[arg(long, value_name = "N", default_value_t = sweep::DEFAULT_REF_SPP, conflicts_with = "reference")]
    pub ref_spp: u32,
    /// Keep the rows an interrupted sweep left in DIR/sweep.csv and render only the others.
    #[arg(long)]
    pub resume: bool,
}

pub fn run(a: &Args) -> Result<ExitCode> {
    let spec = a.grid.as_deref().unwrap_or(sweep::DEFAULT_GRID);
    let grid = sweep::Grid::parse(spec)?;
    let t = std::time::Instant::now();
    let o = sweep::run(&sweep::SweepOptions {
        scene: &a.scene,
        grid: &grid,
        out: &a.out,
        size: Some(sweep::parse_size(&a.size)?),
        reference: a.reference.as_deref(),
        ref_spp: a.ref_spp,
        progress: true,
        resume: a.resume,
    })?;
    println!(
        "sweep {}: {} points of `{spec}` at {} against {} in {:.1} s",
        a.scene.display(),
        o.rows.len(),
        a.size,
        o.reference.display(),
        t.elapsed().as_secs_f64()
    );
    for r in &o.rows {
        println!(
            "  {:>3} {:<48} {:<18} rel. RMSE {:.4} (clamped {:.4})  PSNR {:6.2} dB  {:>12} photons examined  {:>7.2} s{}",
            r.index,
            r.label,
            r.method,
            r.relative_rmse,
            r.relative_rmse_clamped,
            r.psnr_db,
            r.photons_examined,
            r.time_s,
            if r.pareto { "  pareto" } else { "" }
        );
    }
    println!("wrote {}, {}", o.csv.display(), o.png.display());
    Ok(ExitCode::SUCCESS)
}
