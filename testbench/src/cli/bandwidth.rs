//! `pmsim bandwidth`: the photon-map bandwidth design-space study (issue 11, docs/bandwidth.md,
//! "Design-space study"): one render's final gathers replayed through the cache model over a
//! grid; the work is in `pm_testbench::study::bandwidth`. Model only (no Verilator).

use anyhow::Result;
use pm_model::render::driver::{self, Progress};
use pm_testbench::study::bandwidth as study;
use std::path::PathBuf;
use std::process::ExitCode;

/// Photon-map bytes fetched by one frame's final gathers over a design space: cache bytes,
/// line bytes, ways, hashed queues (COUNTxSLOTS), hash cell, direction bins, image layouts and
/// traversal bounds. Renders SCENE once (packet numerics) to collect the gathers, then replays
/// them in every order (request, tiled, binned, hashed, tiled_hashed, hilbert,
/// hilbert_window and hilbert_buckets: the queues' storage sorting by Hilbert index). Writes
/// DIR/bandwidth.csv and DIR/bandwidth.png.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML, see docs/scenes.md).
    pub scene: PathBuf,
    /// key=v1,v2;key=v3,... over cache, line, ways, queues, hash_shift, bins, layout, pruning
    /// (docs/bandwidth.md); keys not given take one default value.
    #[arg(long, value_name = "SPEC", default_value = study::DEFAULT_GRID)]
    pub grid: String,
    /// Output directory.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Override the image size: WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Override a [run] key of the scene (repeatable), e.g. `--set final_gather_rays=16`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

struct Stderr;

impl Progress for Stderr {
    fn phase(&self, name: &str, total: u64) {
        if total > 0 {
            eprintln!("bandwidth: {name} ({total})");
        } else {
            eprintln!("bandwidth: {name}");
        }
    }
}

pub fn run(a: &Args) -> Result<ExitCode> {
    // The grid first: a bad spec fails before any work.
    let grid = study::Grid::parse(&a.grid)?;
    let scene = super::render::load(&a.scene, a.size.as_deref(), &a.set)?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", a.out.display()))?;
    let t = std::time::Instant::now();
    let f = driver::frame_gathers(&scene, &Stderr).map_err(pm_model::Error::from)?;
    let hits = f.queries.iter().filter(|q| q.hit.is_some()).count();
    eprintln!(
        "bandwidth: {} final-gather rays, {hits} gathers, {} photons in the global map ({:.1} s); {} grid points",
        f.queries.len(),
        f.photons,
        t.elapsed().as_secs_f64(),
        grid.len()
    );
    let t = std::time::Instant::now();
    let rows = study::run_grid(
        &f.image,
        &f.queries,
        f.k,
        f.max_radius,
        f.layout,
        &grid,
        &|m| eprintln!("bandwidth: {m} ({:.0} s)", t.elapsed().as_secs_f64()),
    )?;
    let csv = a.out.join("bandwidth.csv");
    let png = a.out.join("bandwidth.png");
    study::write_csv(&rows, &csv)?;
    let cam = scene.camera();
    study::plot(
        &rows,
        &png,
        &format!(
            "pmsim bandwidth {} {}x{}: {hits} gathers, k {}",
            a.scene.display(),
            cam.width,
            cam.height,
            f.k
        ),
    )?;
    println!(
        "bandwidth {}: {} rows ({} points x {} orders) in {:.1} s; wrote {} and {}",
        a.scene.display(),
        rows.len(),
        grid.len(),
        pm_model::bandwidth::Order::ALL.len(),
        t.elapsed().as_secs_f64(),
        csv.display(),
        png.display()
    );
    // The best reordered order against request order at each point.
    for r in rows
        .iter()
        .filter(|r| r.order == pm_model::bandwidth::Order::Hashed)
    {
        println!(
            "  {} {} KiB/{} B/{}w queues {}x{} bins {} {:?}: hashed x{:.3} of request ({:.1}x fewer), x{:.2} of hilbert, {:.1} records/gather",
            r.layout.name(),
            r.cache.bytes / 1024,
            r.cache.line_bytes,
            r.cache.ways,
            r.queues.count,
            r.queues.slots,
            r.bins,
            r.pruning,
            r.fetched_vs_request,
            1.0 / r.fetched_vs_request.max(1e-12),
            r.fetched_vs_hilbert,
            r.records_read as f64 / r.gathers.max(1) as f64
        );
    }
    Ok(ExitCode::SUCCESS)
}
