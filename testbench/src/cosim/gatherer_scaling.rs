//! `pmsim scaling gatherer SCENE`: cycles per request of the photon gatherer (seed section 7.3.4)
//! against the number of photon processors and the memory's bandwidth, on one recorded tile,
//! with the memory floor (bytes the cache fetched / bandwidth) and the compute floor (records
//! the functional gatherer examined / processors, at one record per processor per cycle) beside
//! each point. The gatherer's cycle model runs alone (any `NumProc`; the RTL is Verilated with
//! `PG_PROCESSORS` and shown equal to the model by `pmsim cosim gatherer`); every result is
//! checked by the scoreboard. Writes `scaling.csv`, `scaling.png` and prints a markdown table
//! (docs/gatherer.md, "Scaling").

use crate::cosim::gatherer::{real_setup_of, recording, run_model_only, tiles_of, ModelRun};
use crate::stim::photon_gatherer::GathererCfg;
use anyhow::{bail, Context, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// Arguments of `pmsim scaling gatherer`.
pub struct ScalingArgs {
    pub scene: PathBuf,
    pub streams: Option<PathBuf>,
    pub size: String,
    pub set: Vec<String>,
    pub out: PathBuf,
    pub processors: Vec<usize>,
    pub bandwidths: Vec<u64>,
    pub max_requests: Option<usize>,
    pub seed: u64,
}

/// Parse a comma-separated list of positive integers (`--processors 1,2,4`).
pub fn parse_list(s: &str, what: &str) -> Result<Vec<u64>> {
    s.split(',')
        .map(|t| {
            t.trim()
                .parse::<u64>()
                .ok()
                .filter(|&v| v > 0)
                .with_context(|| format!("{what}: `{t}` is not a positive integer"))
        })
        .collect()
}

pub fn scaling(a: &ScalingArgs) -> Result<Vec<ModelRun>> {
    if let Some(&p) = a.processors.iter().find(|&&p| !(1..=16).contains(&p)) {
        bail!("--processors: {p} is outside 1..=16");
    }
    if a.max_requests == Some(0) {
        bail!("--max-requests 0 is no work: give at least 1");
    }
    let dir = recording(&a.scene, a.streams.as_deref(), &a.size, &a.set)?;
    let rec = pm_model::render::streams::read(&dir).map_err(crate::error::Error::from)?;
    let mut tiles = tiles_of(&rec);
    tiles.truncate(1);
    if let Some(n) = a.max_requests {
        for t in &mut tiles {
            t.fg.truncate(n);
            t.req.truncate(n);
        }
    }
    let setup = real_setup_of(&rec)?;
    drop(rec);
    let tiles = Rc::new(tiles);
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    // Every processor count at the default bandwidth, every bandwidth at 4 processors... and
    // the whole grid, so each curve has all its points.
    let mut runs = Vec::new();
    for &bw in &a.bandwidths {
        for &n in &a.processors {
            let mut cfg = GathererCfg::new(a.seed);
            cfg.mem.bytes_per_cycle = bw;
            let r = run_model_only(n, &setup, tiles.clone(), cfg)?;
            eprintln!(
                "scaling: {n:>2} processors, {bw:>3} B/cycle: {:.1} cycles/request ({:.1} s)",
                r.cycles_per_request(),
                r.secs
            );
            runs.push(r);
        }
    }
    let csv = a.out.join("scaling.csv");
    let mut t = String::from(
        "processors,bytes_per_cycle,requests,cycles,cycles_per_request,memory_floor,compute_floor,\
         bytes,examined,hit_rate\n",
    );
    for r in &runs {
        let _ = writeln!(
            t,
            "{},{},{},{},{:.2},{:.2},{:.2},{},{},{:.4}",
            r.processors,
            r.bytes_per_cycle,
            r.requests,
            r.cycles,
            r.cycles_per_request(),
            r.memory_floor(),
            r.compute_floor(),
            r.bytes,
            r.examined,
            r.hits as f64 / (r.hits + r.misses).max(1) as f64
        );
    }
    std::fs::write(&csv, t).with_context(|| format!("writing {}", csv.display()))?;
    let png = a.out.join("scaling.png");
    plot(&runs, &png, &a.scene)?;
    println!(
        "| processors | memory B/cycle | cycles/request | memory floor | compute floor | hit rate |"
    );
    println!("|---:|---:|---:|---:|---:|---:|");
    for r in &runs {
        println!(
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.3} |",
            r.processors,
            r.bytes_per_cycle,
            r.cycles_per_request(),
            r.memory_floor(),
            r.compute_floor(),
            r.hits as f64 / (r.hits + r.misses).max(1) as f64
        );
    }
    println!("wrote {} and {}", csv.display(), png.display());
    Ok(runs)
}

/// `scaling.png`: cycles per request against processors (log-log), one solid line per
/// bandwidth, its memory floor dashed in the same colour, the compute floor in black.
fn plot(runs: &[ModelRun], path: &Path, scene: &Path) -> Result<()> {
    use plotters::prelude::*;
    let text = crate::study::sweep::font();
    let pe = |e: &dyn std::fmt::Display| anyhow::anyhow!("plotting {}: {e}", path.display());
    let ys: Vec<f64> = runs
        .iter()
        .flat_map(|r| [r.cycles_per_request(), r.memory_floor(), r.compute_floor()])
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let ylo = ys.iter().copied().fold(f64::MAX, f64::min).max(1e-3) / 1.5;
    let yhi = ys.iter().copied().fold(1.0, f64::max) * 1.5;
    let xhi = runs.iter().map(|r| r.processors).max().unwrap_or(16) as f64 * 1.4;
    let root = crate::study::chart::canvas(path, (960, 640))?;
    let caption = format!("pmsim scaling gatherer {}: one tile", scene.display());
    let mut chart = crate::study::chart::builder(&root, text, &caption, 22, 70)
        .build_cartesian_2d((0.7..xhi).log_scale(), (ylo..yhi).log_scale())
        .map_err(|e| pe(&e))?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("photon processors (log)")
            .y_desc("cycles per request (log)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(|e| pe(&e))?;
    let mut bws: Vec<u64> = runs.iter().map(|r| r.bytes_per_cycle).collect();
    bws.sort_unstable();
    bws.dedup();
    for (i, bw) in bws.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let mut pts: Vec<&ModelRun> = runs.iter().filter(|r| r.bytes_per_cycle == *bw).collect();
        pts.sort_by_key(|r| r.processors);
        let line: Vec<(f64, f64)> = pts
            .iter()
            .map(|r| (r.processors as f64, r.cycles_per_request()))
            .collect();
        let s = chart
            .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))
            .map_err(|e| pe(&e))?;
        if text {
            s.label(format!("{bw} B/cycle")).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        }
        chart
            .draw_series(line.iter().map(|&p| Circle::new(p, 4, color.filled())))
            .map_err(|e| pe(&e))?;
        let floor: Vec<(f64, f64)> = pts
            .iter()
            .map(|r| (r.processors as f64, r.memory_floor()))
            .collect();
        chart
            .draw_series(DashedLineSeries::new(floor, 6, 4, color.stroke_width(1)))
            .map_err(|e| pe(&e))?;
    }
    let mut cf: Vec<(f64, f64)> = runs
        .iter()
        .filter(|r| Some(&r.bytes_per_cycle) == bws.last())
        .map(|r| (r.processors as f64, r.compute_floor()))
        .collect();
    cf.sort_by(|a, b| a.0.total_cmp(&b.0));
    let s = chart
        .draw_series(DashedLineSeries::new(cf, 3, 3, BLACK.stroke_width(2)))
        .map_err(|e| pe(&e))?;
    if text {
        s.label("compute floor (1 record/processor/cycle)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| pe(&e))?;
    }
    root.present().map_err(|e| pe(&e))?;
    Ok(())
}
