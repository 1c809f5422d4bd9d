//! `pmsim sweep`: error against cost over a grid of `[run]` parameters and numeric modes
//! (docs/sweep.md). The architecture's knobs (seed section 7.3: photons, k, N_FG, C_J, the
//! controller's irradiance cache and importance sampling, section 7.3.3) trade image error for
//! work; each grid point is a full render (`pm_model::render::driver::run`) measured against a
//! converged path-traced reference (`pm_model::reference`), and the Pareto front of error
//! against photons examined is marked.
//!
//! Every point re-loads the scene text with its `[run]` keys overridden through the normal
//! loader, so a bad key or value is reported as the loader reports it, with the grid point.

use crate::study::metrics::{clamp01, downsample};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use pm_model::image_io::{self, Image};
use pm_model::render::driver::{self, Progress, RunFigures};
use pm_model::render::Numerics;
use pm_model::scene::{self, Scene};
use serde::Serialize;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The grid used when `--grid` is omitted: 144 points (docs/sweep.md gives its run time at the
/// default 64 x 64).
pub const DEFAULT_GRID: &str = "global_photons=5000,20000,80000;final_gather_rays=4,16,64;k=20,50;\
numerics=packet,f64;irradiance_cache=true,false;importance_sampling=true,false";

/// Most points a grid may have: every point is a render, and all are loaded before the first.
pub const MAX_POINTS: usize = 100_000;

/// Default reference samples per pixel.
pub const DEFAULT_REF_SPP: u32 = 256;

mod csv;
mod grid;
mod plot;

pub use csv::{csv, read_rows, CSV_COLUMNS};
use csv::{csv_header, csv_line, row_fields};
pub use grid::*;
pub(crate) use plot::font;
pub use plot::plot;

/// The figures of one point.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub index: usize,
    pub label: String,
    pub method: String,
    /// The grid's values, in axis order.
    pub values: Vec<String>,
    pub rmse: f64,
    pub relative_rmse: f64,
    pub psnr_db: f64,
    /// Relative RMSE with both images clamped to [0, 1] (the plotted error).
    pub relative_rmse_clamped: f64,
    /// The same after averaging 4 x 4 blocks: noise shrinks, bias stays.
    pub relative_rmse_4x4_clamped: f64,
    pub rays: u64,
    pub photons_examined: u64,
    pub photon_map_bytes_read: u64,
    pub fg_gathers: u64,
    pub time_s: f64,
    /// On the Pareto front of (photons examined, clamped relative RMSE).
    pub pareto: bool,
}

/// Which points are on the Pareto front of minimising both coordinates: no other point is at
/// least as good in both and better in one. Non-finite points are never on it; duplicates of
/// a front point are all on it.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<bool> {
    points
        .iter()
        .map(|&(c, e)| {
            c.is_finite()
                && e.is_finite()
                && !points.iter().any(|&(c2, e2)| {
                    c2.is_finite() && e2.is_finite() && c2 <= c && e2 <= e && (c2 < c || e2 < e)
                })
        })
        .collect()
}

/// The reference: `file` if given, else `dir/reference.exr` if it was made for the same scene
/// (path and a hash of its text), size, spp and seed (`dir/reference.json`), else rendered now
/// and cached there (both files written atomically).
pub fn reference(
    base: &Scene,
    scene_path: &Path,
    file: Option<&Path>,
    dir: &Path,
    spp: u32,
) -> Result<(Image, PathBuf)> {
    let cam = base.camera();
    let check = |img: Image, p: PathBuf| -> Result<(Image, PathBuf)> {
        if (img.width, img.height) != (cam.width, cam.height) {
            bail!(
                "reference {} is {}x{}, the sweep renders {}x{} (use --size or another reference)",
                p.display(),
                img.width,
                img.height,
                cam.width,
                cam.height
            );
        }
        Ok((img, p))
    };
    if let Some(f) = file {
        let img = image_io::read_exr(f).map_err(pm_model::Error::from)?;
        return check(img, f.to_path_buf());
    }
    if spp == 0 {
        bail!("--ref-spp must be at least 1");
    }
    let exr = dir.join("reference.exr");
    let meta_path = dir.join("reference.json");
    let seed = base.run().render_seed;
    let text =
        std::fs::read(scene_path).with_context(|| format!("reading {}", scene_path.display()))?;
    let meta = serde_json::json!({
        "scene": scene_path.display().to_string(),
        "scene_fnv1a64": format!("{:016x}", pm_model::render::streams::fnv1a64(&text)),
        "width": cam.width,
        "height": cam.height,
        "spp": spp,
        "seed": seed,
    });
    if let (Ok(old), true) = (std::fs::read_to_string(&meta_path), exr.exists()) {
        if serde_json::from_str::<serde_json::Value>(&old)
            .ok()
            .as_ref()
            == Some(&meta)
        {
            let img = image_io::read_exr(&exr).map_err(pm_model::Error::from)?;
            eprintln!("sweep: reusing {}", exr.display());
            return check(img, exr);
        }
    }
    let total = u64::from(cam.width) * u64::from(cam.height) * u64::from(spp);
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("reference [{bar:40}] {percent}% ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let cb = |done: u64, _total: u64| bar.set_position(done);
    let img = pm_model::reference::render_reference(base, spp, seed, Some(&cb));
    bar.finish_and_clear();
    // The key is removed first and written last: a crash in between leaves no stale pair.
    match std::fs::remove_file(&meta_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("removing {}", meta_path.display()))
        }
        _ => {}
    }
    let tmp = pm_model::render::streams::tmp_path(&exr);
    image_io::write_exr(&img, &tmp).map_err(pm_model::Error::from)?;
    std::fs::rename(&tmp, &exr).with_context(|| format!("writing {}", exr.display()))?;
    pm_model::render::streams::write_atomic(
        &meta_path,
        serde_json::to_string_pretty(&meta)?.as_bytes(),
    )
    .with_context(|| format!("writing {}", meta_path.display()))?;
    Ok((img, exr))
}

/// Tile progress of the current point shown in the points bar's message.
struct PointProgress<'a> {
    bar: &'a ProgressBar,
    label: String,
}

impl Progress for PointProgress<'_> {
    fn phase(&self, name: &str, total: u64) {
        self.bar
            .set_message(format!("{} [{name} 0/{total}]", self.label));
    }
    fn advance(&self, done: u64) {
        self.bar
            .set_message(format!("{} [tiles {done}]", self.label));
    }
}

fn row(
    p: &Point,
    s: &Scene,
    numerics: Numerics,
    img: &Image,
    figs: &RunFigures,
    r: &Image,
) -> Result<Row> {
    let e = |x: Result<f64, image_io::ImageError>| x.map_err(pm_model::Error::from);
    let peak = f64::from(image_io::max_value(r));
    let st = &figs.render;
    let (ci, cr) = (clamp01(img), clamp01(r));
    let (bi, br) = (downsample(&ci, 4), downsample(&cr, 4));
    Ok(Row {
        index: p.index,
        label: p.label(),
        method: method_of(s, numerics),
        values: p.settings.iter().map(|(_, v)| v.text.clone()).collect(),
        rmse: e(image_io::rmse(img, r))?,
        relative_rmse: e(image_io::relative_rmse(img, r))?,
        psnr_db: e(image_io::psnr(img, r, peak))?,
        relative_rmse_clamped: e(image_io::relative_rmse(&ci, &cr))?,
        relative_rmse_4x4_clamped: e(image_io::relative_rmse(&bi, &br))?,
        rays: st.rays.total(),
        photons_examined: st.final_gather.photons_examined + st.caustic.photons_examined,
        photon_map_bytes_read: figs.photon_map_bytes_read,
        fg_gathers: st.final_gather.gathers,
        time_s: figs.times.total,
        pareto: false,
    })
}

/// Options of a sweep.
pub struct SweepOptions<'a> {
    pub scene: &'a Path,
    pub grid: &'a Grid,
    pub out: &'a Path,
    pub size: Option<(u32, u32)>,
    pub reference: Option<&'a Path>,
    pub ref_spp: u32,
    /// Show progress bars (indicatif hides them anyway when stderr is not a terminal).
    pub progress: bool,
    /// Keep the rows of an interrupted sweep's `sweep.csv` and render only the others.
    pub resume: bool,
}

/// What a sweep wrote.
pub struct SweepOutput {
    pub rows: Vec<Row>,
    pub csv: PathBuf,
    pub png: PathBuf,
    pub reference: PathBuf,
}

/// Run the sweep: load every point (errors before any render), the reference, every point's
/// render and error, each row appended to `sweep.csv` as it completes (with `resume`, the rows
/// already there are kept and their points skipped), then `sweep.csv` again with the Pareto
/// column (atomically) and `sweep.png` in `out`.
pub fn run(o: &SweepOptions<'_>) -> Result<SweepOutput> {
    if o.grid.is_empty() {
        bail!("--grid has no points");
    }
    let points = load_points(o.scene, o.grid, o.size)?;
    std::fs::create_dir_all(o.out).with_context(|| format!("creating {}", o.out.display()))?;
    let mut base = scene::load(o.scene).map_err(pm_model::Error::from)?;
    if let Some((w, h)) = o.size {
        base.set_image_size(w, h);
    }
    let csv_path = o.out.join("sweep.csv");
    let mut rows = if o.resume && csv_path.exists() {
        let r = read_rows(&csv_path, o.grid)?;
        eprintln!(
            "sweep: --resume keeps {} of {} points from {}",
            r.len(),
            points.len(),
            csv_path.display()
        );
        r
    } else {
        if o.resume {
            eprintln!(
                "warning: --resume: {} does not exist, so every point is rendered",
                csv_path.display()
            );
        }
        Vec::new()
    };
    let ref_json = o.out.join("reference.json");
    let ref_key_before = std::fs::read(&ref_json).ok();
    let (reference, ref_path) = reference(&base, o.scene, o.reference, o.out, o.ref_spp)?;
    if !rows.is_empty() && o.reference.is_none() && std::fs::read(&ref_json).ok() != ref_key_before
    {
        bail!(
            "--resume: the reference was rendered again (the scene, size, spp or seed \
             changed), so the rows in {} were measured against another one: run without \
             --resume",
            csv_path.display()
        );
    }
    // The rows so far, then each new row as it completes.
    let mut text = csv_line(&csv_header(o.grid));
    for r in &rows {
        text.push_str(&csv_line(&row_fields(r, false)));
    }
    pm_model::render::streams::write_atomic(&csv_path, text.as_bytes())
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let mut append = std::fs::OpenOptions::new()
        .append(true)
        .open(&csv_path)
        .with_context(|| format!("opening {}", csv_path.display()))?;
    let bar = if o.progress {
        ProgressBar::new(points.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("sweep [{bar:30}] {pos}/{len} ({eta}) {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.inc(rows.len() as u64);
    for (p, s) in &points {
        if rows.iter().any(|r| r.index == p.index) {
            continue;
        }
        let numerics = numerics_of(p);
        let prog = PointProgress {
            bar: &bar,
            label: p.label(),
        };
        let (img, figs) = driver::run(s, numerics, None, &prog)
            .map_err(|e| anyhow::anyhow!("grid point {} ({}): {e}", p.index, p.label()))?;
        if !img.is_finite() {
            bail!(
                "grid point {} ({}): the render produced non-finite pixels",
                p.index,
                p.label()
            );
        }
        let r = row(p, s, numerics, &img, &figs, &reference)?;
        append
            .write_all(csv_line(&row_fields(&r, false)).as_bytes())
            .and_then(|()| append.flush())
            .with_context(|| format!("appending to {}", csv_path.display()))?;
        rows.push(r);
        bar.inc(1);
    }
    drop(append);
    rows.sort_by_key(|r| r.index);
    bar.finish_and_clear();
    let front = pareto_front(
        &rows
            .iter()
            .map(|r| (r.photons_examined as f64, r.relative_rmse_clamped))
            .collect::<Vec<_>>(),
    );
    for (r, f) in rows.iter_mut().zip(front) {
        r.pareto = f;
    }
    pm_model::render::streams::write_atomic(&csv_path, csv(o.grid, &rows).as_bytes())
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let png = o.out.join("sweep.png");
    let tmp = pm_model::render::streams::tmp_path(&png);
    plot(&rows, &tmp, o.scene)?;
    std::fs::rename(&tmp, &png).with_context(|| format!("writing {}", png.display()))?;
    Ok(SweepOutput {
        rows,
        csv: csv_path,
        png,
        reference: ref_path,
    })
}

/// `WxH` of `--size`.
pub fn parse_size(sz: &str) -> Result<(u32, u32)> {
    sz.split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
        .filter(|&(w, h)| w > 0 && h > 0 && w <= 16384 && h <= 16384)
        .with_context(|| format!("--size takes WIDTHxHEIGHT (1 to 16384 each), got `{sz}`"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_front_keeps_the_undominated_points() {
        let pts = [
            (1.0, 5.0), // front (cheapest)
            (2.0, 3.0), // front
            (2.0, 4.0), // dominated by (2, 3)
            (3.0, 3.0), // dominated by (2, 3): same error, more cost
            (4.0, 1.0), // front
            (5.0, 2.0), // dominated by (4, 1)
            (4.0, 1.0), // duplicate of a front point: also on it
            (f64::NAN, 0.0),
        ];
        assert_eq!(
            pareto_front(&pts),
            vec![true, true, false, false, true, false, true, false]
        );
        assert!(pareto_front(&[]).is_empty());
    }
}
