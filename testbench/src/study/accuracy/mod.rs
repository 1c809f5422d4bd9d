//! `pmsim chart`: the error-against-cost chart of issue 14 (docs/sweep.md, "The accuracy
//! chart"). Photon-mapping renders over a grid of `[run]` keys, the project's path tracer
//! (`pm_model::reference`) at several samples per pixel and the chapter's Table 7.1 operating
//! point, each measured against one converged path tracing on the whole image and on its
//! indirect part alone (per pixel and on 8 x 8 blocks, emitter pixels left out: the metric of
//! `pmsim compare`), against five costs: rays cast, photons examined, photon-map bytes read,
//! hardware cycles per frame (derived: gatherer requests times the cycle-accurate gatherer's
//! measured cycles per request) and the model's wall time.
//!
//! The direct/indirect split: the photon-mapped render's direct part is the ray caster's
//! `l_direct` (`RenderOutput::direct`), the path tracer's is what a path gathers before it
//! leaves its first diffuse vertex (`ReferenceSplit::direct`); indirect = image - direct.

use super::metrics::{masked_errors_by, MaskedErrors};
use super::sweep::{load_points, Grid};
use anyhow::{bail, Context, Result};
use pm_model::image_io::{self, Image};
use pm_model::reference::{render_reference_split, ReferenceSplit};
use pm_model::render::driver::{self, Quiet};
use pm_model::render::streams::{fnv1a64, tmp_path, write_atomic};
use pm_model::render::{Numerics, RenderOptions};
use pm_model::scene::{self, Scene};
use std::path::{Path, PathBuf};
use std::time::Instant;

mod plot;

/// Photon-mapping points when `--grid` is omitted: passes (the curve) times N_FG times
/// irradiance caching.
pub const DEFAULT_GRID: &str =
    "pixel_samples=1,2,4,8;final_gather_rays=16,64;irradiance_cache=true,false";
/// Settings of every photon-mapping point when `--base` is omitted: enough stratified eye
/// samples that the direct light's noise does not hide the indirect methods.
pub const DEFAULT_BASE: &str = "eye_samples=16;shadow_strata=true";
/// The grid key whose values make one series' curve.
pub const DEFAULT_CURVE: &str = "pixel_samples";
/// The chapter's operating point as far as the seed text gives it (Table 7.1 through its
/// formulas, docs/controller.md "Storage": P = 256, N_FG = 64, R_FG = 0.2 by irradiance
/// caching, L_IC = 4), one eye ray per pixel and one pass as the chapter's controller runs;
/// photons, k and N_S are the scene's.
pub const TABLE_7_1: &str = "eye_samples=1;pixel_samples=1;shadow_strata=false;\
final_gather_rays=64;irradiance_cache=true;importance_sampling=true;ic_scope=tile;tile_size=[16,16]";
/// Path-tracer samples per pixel when `--pt-spp` is omitted.
pub const DEFAULT_PT_SPP: &str = "1,4,16,64,256,1024";
/// Samples per pixel of the converged reference when `--ref-spp` is omitted.
pub const DEFAULT_REF_SPP: u32 = 1024;
/// The block side of the block errors.
pub const BLOCK: u32 = 8;
/// Cycles per gatherer request of the cycle-accurate photon gatherer, measured in lockstep
/// with its RTL on one Cornell tile at the render's defaults (docs/gatherer.md,
/// "Co-simulation": 14 827 requests, 1 391 445 cycles, 4 processors, 64 B/cycle DRAM).
pub const CYCLES_PER_REQUEST: f64 = 93.8;
/// The error level of issue 14's target (relative RMSE per pixel).
pub const TARGET_ERROR: f64 = 0.15;

/// What a point is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A photon-mapped render of the grid.
    PhotonMapping,
    /// The project's path tracer (`pmsim reference`) at some samples per pixel.
    PathTracing,
    /// The photon-mapped render at Table 7.1's settings.
    Table71,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::PhotonMapping => "photon_mapping",
            Kind::PathTracing => "path_tracing",
            Kind::Table71 => "table_7_1",
        }
    }
}

/// One point of the chart.
#[derive(Clone, Debug)]
pub struct ChartRow {
    pub index: usize,
    pub kind: Kind,
    /// The curve the point belongs to: the grid settings other than the curve key
    /// (`path tracing`, `Table 7.1` for the others).
    pub series: String,
    /// The point's settings (`spp=N` for the path tracer).
    pub label: String,
    /// The curve key's value (samples per pixel for the path tracer).
    pub step: String,
    /// All rays cast: the render's (eye, specular, shadow, final-gather) plus photon
    /// tracing's path segments; the path tracer's path segments and shadow rays.
    pub rays: u64,
    /// Photon tracing's share of `rays` (0 for the path tracer).
    pub photon_rays: u64,
    /// Records examined by all gathers (final-gather, caustic, IS/Ravg); photon mapping only.
    pub photons_examined: Option<u64>,
    /// Bytes read from the photon-map images by all gathers; photon mapping, packet numerics.
    pub photon_map_bytes: Option<u64>,
    /// Requests to the photon gatherer (final-gather, caustic, IS/Ravg gathers).
    pub gather_requests: Option<u64>,
    /// Derived: `gather_requests * CYCLES_PER_REQUEST`.
    pub hw_cycles: Option<f64>,
    /// The model's wall time for the point (photon tracing, maps and render; the path
    /// tracer's render).
    pub time_s: f64,
    /// Errors of the whole image and of its indirect part against the reference's.
    pub whole: MaskedErrors,
    pub indirect: MaskedErrors,
}

/// An error metric of a row, with its name.
pub(crate) type Metric = (&'static str, fn(&ChartRow) -> f64);

/// The CSV's columns, in order.
pub const CSV_COLUMNS: &[&str] = &[
    "index",
    "kind",
    "series",
    "step",
    "rays",
    "photon_rays",
    "photons_examined",
    "photon_map_bytes",
    "gather_requests",
    "hw_cycles_derived",
    "time_s",
    "whole_pixel",
    "whole_blocks8",
    "indirect_pixel",
    "indirect_blocks8",
    "black_pixels",
    "label",
];

fn field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn opt<T: ToString>(v: Option<T>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// `chart.csv`: a header naming [`CSV_COLUMNS`], one row per point.
pub fn csv(rows: &[ChartRow]) -> String {
    let mut out = CSV_COLUMNS.join(",");
    out.push('\n');
    for r in rows {
        let f = [
            r.index.to_string(),
            r.kind.name().to_string(),
            field(&r.series),
            field(&r.step),
            r.rays.to_string(),
            r.photon_rays.to_string(),
            opt(r.photons_examined),
            opt(r.photon_map_bytes),
            opt(r.gather_requests),
            opt(r.hw_cycles.map(|c| format!("{c:.0}"))),
            format!("{:.3}", r.time_s),
            format!("{:.5}", r.whole.per_pixel),
            format!("{:.5}", r.whole.blocks),
            format!("{:.5}", r.indirect.per_pixel),
            format!("{:.5}", r.indirect.blocks),
            r.whole.black_pixels.to_string(),
            field(&r.label),
        ];
        out.push_str(&f.join(","));
        out.push('\n');
    }
    out
}

/// Options of a chart.
pub struct ChartOptions<'a> {
    pub scene: &'a Path,
    pub out: &'a Path,
    pub size: Option<(u32, u32)>,
    /// Photon-mapping grid (sweep syntax) and the settings every point shares.
    pub grid: &'a str,
    pub base: &'a str,
    /// The grid key along which a series' points lie.
    pub curve: &'a str,
    /// Path-tracer samples per pixel.
    pub pt_spp: &'a [u32],
    pub ref_spp: u32,
    /// Print a line per point as it completes.
    pub verbose: bool,
}

/// What a chart wrote.
pub struct ChartOutput {
    pub rows: Vec<ChartRow>,
    pub csv: PathBuf,
    pub png: PathBuf,
    pub reference: PathBuf,
    /// Issue 14's comparison at equal rays (see [`equal_rays`]).
    pub summary: String,
}

/// The reference split (image and direct part) at `spp`, the scene's render seed: cached as
/// `dir/reference.exr`, `dir/reference_direct.exr` with `dir/reference.json` (scene, a hash of
/// its text, size, spp, seed), reused when the key agrees.
fn reference(base: &Scene, scene_path: &Path, dir: &Path, spp: u32) -> Result<(Image, Image)> {
    let cam = base.camera();
    let seed = base.run().render_seed;
    let text =
        std::fs::read(scene_path).with_context(|| format!("reading {}", scene_path.display()))?;
    let key = serde_json::json!({
        "scene": scene_path.display().to_string(),
        "scene_fnv1a64": format!("{:016x}", fnv1a64(&text)),
        "width": cam.width,
        "height": cam.height,
        "spp": spp,
        "seed": seed,
        "split": "direct = before the first diffuse bounce",
    });
    let (exr, dexr, meta) = (
        dir.join("reference.exr"),
        dir.join("reference_direct.exr"),
        dir.join("reference.json"),
    );
    if let Ok(old) = std::fs::read_to_string(&meta) {
        if serde_json::from_str::<serde_json::Value>(&old)
            .ok()
            .as_ref()
            == Some(&key)
        {
            if let (Ok(a), Ok(b)) = (image_io::read_exr(&exr), image_io::read_exr(&dexr)) {
                eprintln!("chart: reusing {}", exr.display());
                return Ok((a, b));
            }
        }
    }
    eprintln!(
        "chart: rendering the reference, {}x{} at {spp} spp",
        cam.width, cam.height
    );
    let r = render_reference_split(base, spp, seed, None);
    match std::fs::remove_file(&meta) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("removing {}", meta.display()))
        }
        _ => {}
    }
    for (img, p) in [(&r.image, &exr), (&r.direct, &dexr)] {
        let tmp = tmp_path(p);
        image_io::write_exr(img, &tmp).map_err(pm_model::Error::from)?;
        std::fs::rename(&tmp, p).with_context(|| format!("writing {}", p.display()))?;
    }
    write_atomic(&meta, serde_json::to_string_pretty(&key)?.as_bytes())
        .with_context(|| format!("writing {}", meta.display()))?;
    Ok((r.image, r.direct))
}

/// `a - b` per channel.
pub fn minus(a: &Image, b: &Image) -> Image {
    let mut out = a.clone();
    for (p, q) in out.pixels.iter_mut().zip(&b.pixels) {
        for c in 0..3 {
            p[c] -= q[c];
        }
    }
    out
}

/// The errors of a render (image and direct part) against the reference's.
fn errors(img: &Image, direct: &Image, r: &Image, rd: &Image) -> (MaskedErrors, MaskedErrors) {
    (
        masked_errors_by(img, r, r, BLOCK),
        masked_errors_by(&minus(img, direct), &minus(r, rd), r, BLOCK),
    )
}

/// `--pt-spp`'s list: comma-separated positive integers.
pub fn parse_spp_list(s: &str) -> Result<Vec<u32>> {
    let v: Vec<u32> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<u32>()
                .ok()
                .filter(|&n| n >= 1)
                .with_context(|| {
                    format!("--pt-spp takes samples per pixel >= 1, comma-separated: got `{t}`")
                })
        })
        .collect::<Result<_>>()?;
    if v.len() < 2 {
        bail!("--pt-spp needs at least two values to draw the path tracer's curve, got `{s}`");
    }
    Ok(v)
}

/// Photon-mapped point `p` of scene `s`.
fn pm_row(
    index: usize,
    kind: Kind,
    series: String,
    label: String,
    step: String,
    s: &Scene,
    (r, rd): (&Image, &Image),
) -> Result<ChartRow> {
    let (img, direct, figs) = driver::run_split(s, &RenderOptions::new(Numerics::Packet), &Quiet)
        .map_err(|e| anyhow::anyhow!("{label}: {e}"))?;
    if !img.is_finite() {
        bail!("{label}: the render produced non-finite pixels");
    }
    let (whole, indirect) = errors(&img, &direct, r, rd);
    let st = &figs.render;
    let requests = st.final_gather.gathers + st.caustic.gathers + st.is_ravg.gathers;
    Ok(ChartRow {
        index,
        kind,
        series,
        label,
        step,
        rays: st.rays.total() + figs.tracing.photon_rays,
        photon_rays: figs.tracing.photon_rays,
        photons_examined: Some(
            st.final_gather.photons_examined
                + st.caustic.photons_examined
                + st.is_ravg.photons_examined,
        ),
        photon_map_bytes: Some(figs.photon_map_bytes_read),
        gather_requests: Some(requests),
        hw_cycles: Some(requests as f64 * CYCLES_PER_REQUEST),
        time_s: figs.times.total,
        whole,
        indirect,
    })
}

/// Run the chart: load every point first (errors before any render), the reference, the
/// Table 7.1 point, the grid's points, the path tracer's; write `chart.csv` and `chart.png`.
pub fn run(o: &ChartOptions<'_>) -> Result<ChartOutput> {
    if o.ref_spp == 0 {
        bail!("--ref-spp must be at least 1");
    }
    let grid = Grid::parse(o.grid).context("--grid")?;
    if grid.is_empty() {
        bail!("--grid has no points");
    }
    if !grid.axes.iter().any(|a| a.key == o.curve) {
        bail!(
            "--curve {}: not an axis of --grid `{}` (its axes: {})",
            o.curve,
            o.grid,
            grid.axes
                .iter()
                .map(|a| a.key.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if grid.axes.iter().any(|a| a.key == "numerics") {
        bail!("--grid: the chart renders packet numerics only (bytes and cycles are the hardware's): drop `numerics`");
    }
    let combined = if o.base.trim().is_empty() {
        grid.clone()
    } else {
        let b = Grid::parse(o.base).context("--base")?;
        if let Some(a) = b.axes.iter().find(|a| a.values.len() != 1) {
            bail!(
                "--base sets each key once: `{}` has {} values",
                a.key,
                a.values.len()
            );
        }
        Grid::parse(&format!("{};{}", o.base, o.grid)).context("--base with --grid")?
    };
    let points = load_points(o.scene, &combined, o.size)?;
    let t71 =
        load_points(o.scene, &Grid::parse(TABLE_7_1)?, o.size).context("Table 7.1's point")?;
    let mut base = scene::load(o.scene).map_err(pm_model::Error::from)?;
    if let Some((w, h)) = o.size {
        base.set_image_size(w, h);
    }
    std::fs::create_dir_all(o.out).with_context(|| format!("creating {}", o.out.display()))?;
    let (r, rd) = reference(&base, o.scene, o.out, o.ref_spp)?;
    let nb = grid.axes.len();
    let say = |row: &ChartRow| {
        if o.verbose {
            eprintln!(
                "  {:<16} {:<48} rays {:>11}  whole {:.4} / {:.4}  indirect {:.4} / {:.4}  {:.1} s",
                row.kind.name(),
                row.label,
                row.rays,
                row.whole.per_pixel,
                row.whole.blocks,
                row.indirect.per_pixel,
                row.indirect.blocks,
                row.time_s
            );
        }
    };
    let mut rows = Vec::new();
    for (p, s) in &t71 {
        let row = pm_row(
            0,
            Kind::Table71,
            "Table 7.1".into(),
            p.label(),
            "1".into(),
            s,
            (&r, &rd),
        )?;
        say(&row);
        rows.push(row);
    }
    for (p, s) in &points {
        // The grid's own settings (the base ones come first in the combined grid).
        let own = &p.settings[p.settings.len() - nb..];
        let series = own
            .iter()
            .filter(|(k, _)| k != o.curve)
            .map(|(k, v)| format!("{k}={}", v.text))
            .collect::<Vec<_>>()
            .join(";");
        let step = own
            .iter()
            .find(|(k, _)| k == o.curve)
            .map(|(_, v)| v.text.clone())
            .unwrap_or_default();
        let row = pm_row(
            rows.len(),
            Kind::PhotonMapping,
            if series.is_empty() {
                "photon mapping".into()
            } else {
                series
            },
            p.label(),
            step,
            s,
            (&r, &rd),
        )?;
        say(&row);
        rows.push(row);
    }
    // The path tracer with another seed than the reference's, so its samples are not the
    // reference's first ones.
    let pt_seed = base.run().render_seed.wrapping_add(1);
    for &spp in o.pt_spp {
        let t = Instant::now();
        let ReferenceSplit {
            image,
            direct,
            rays,
        } = render_reference_split(&base, spp, pt_seed, None);
        let time_s = t.elapsed().as_secs_f64();
        let (whole, indirect) = errors(&image, &direct, &r, &rd);
        let row = ChartRow {
            index: rows.len(),
            kind: Kind::PathTracing,
            series: "path tracing".into(),
            label: format!("spp={spp}"),
            step: spp.to_string(),
            rays,
            photon_rays: 0,
            photons_examined: None,
            photon_map_bytes: None,
            gather_requests: None,
            hw_cycles: None,
            time_s,
            whole,
            indirect,
        };
        say(&row);
        rows.push(row);
    }
    let csv_path = o.out.join("chart.csv");
    write_atomic(&csv_path, csv(&rows).as_bytes())
        .with_context(|| format!("writing {}", csv_path.display()))?;
    let png = o.out.join("chart.png");
    let tmp = tmp_path(&png);
    plot::plot(&rows, &tmp, o.scene, (r.width, r.height), o.ref_spp)?;
    std::fs::rename(&tmp, &png).with_context(|| format!("writing {}", png.display()))?;
    let summary = equal_rays(&rows);
    Ok(ChartOutput {
        rows,
        csv: csv_path,
        png,
        reference: o.out.join("reference.exr"),
        summary,
    })
}

/// The path tracer's rays at error `e` of metric `m` by log-log interpolation between its
/// points (sorted by rays), and whether it was extrapolated: below the error of its most
/// rays, along the slope of its last two points (about rays^-1/2, Monte Carlo's rate);
/// `None` above its range or with fewer than two points.
pub fn pt_rays_at(rows: &[ChartRow], m: fn(&ChartRow) -> f64, e: f64) -> Option<(f64, bool)> {
    let mut pt: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.kind == Kind::PathTracing)
        .map(|r| (r.rays as f64, m(r)))
        .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite())
        .collect();
    pt.sort_by(|a, b| a.0.total_cmp(&b.0));
    let along = |(x0, y0): (f64, f64), (x1, y1): (f64, f64)| {
        let t = (e.ln() - f64::ln(y0)) / (f64::ln(y1) - f64::ln(y0));
        (f64::ln(x0) + t * (f64::ln(x1) - f64::ln(x0))).exp()
    };
    let inside = pt.windows(2).find_map(|w| {
        let (lo, hi) = (w[0].1.min(w[1].1), w[0].1.max(w[1].1));
        (e >= lo && e <= hi && w[0].1 != w[1].1).then(|| (along(w[0], w[1]), false))
    });
    inside.or_else(|| match pt.as_slice() {
        [.., a, b] if e < b.1 && b.1 < a.1 => Some((along(*a, *b), true)),
        _ => None,
    })
}

/// Issue 14's target at equal rays: for each error metric, every photon-mapping point's rays
/// against the path tracer's rays at the same error (below 1: photon mapping is cheaper), and
/// for error levels down to [`TARGET_ERROR`] the cheapest photon-mapping point that reaches
/// the level against the path tracer's rays there.
pub fn equal_rays(rows: &[ChartRow]) -> String {
    use std::fmt::Write as _;
    let metrics: [Metric; 4] = [
        ("whole image per pixel", |r| r.whole.per_pixel),
        ("whole image 8x8 blocks", |r| r.whole.blocks),
        ("indirect per pixel", |r| r.indirect.per_pixel),
        ("indirect 8x8 blocks", |r| r.indirect.blocks),
    ];
    let mut out = String::new();
    for (name, m) in metrics {
        let _ = writeln!(out, "{name}: error level, path tracer's rays, cheapest photon mapping reaching it (rays, ratio)");
        let levels: &[f64] = if name.ends_with("per pixel") {
            &[0.6, 0.4, 0.3, 0.2, TARGET_ERROR, 0.1]
        } else {
            &[0.1, 0.05, 0.03, 0.02, 0.015, 0.01]
        };
        for &e in levels {
            let pt = pt_rays_at(rows, m, e);
            let pm = rows
                .iter()
                .filter(|r| r.kind != Kind::PathTracing && m(r) <= e)
                .min_by_key(|r| r.rays);
            let _ = writeln!(
                out,
                "  {e:<6} PT {:>16}  PM {}",
                pt.map_or("out of range".into(), |(x, ex)| if ex {
                    format!("~{x:.3e} (extr.)")
                } else {
                    format!("{x:.3e}")
                }),
                match (pm, pt.map(|p| p.0)) {
                    (Some(p), Some(x)) => format!(
                        "{:.3e} ({:.2}x, {})",
                        p.rays as f64,
                        p.rays as f64 / x,
                        p.label
                    ),
                    (Some(p), None) => format!("{:.3e} ({})", p.rays as f64, p.label),
                    (None, _) => "none reaches it".into(),
                }
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(rays: u64, e: f64) -> ChartRow {
        let m = MaskedErrors {
            per_pixel: e,
            blocks: e,
            block: BLOCK,
            tile_border_blocks: e,
            tile_interior_blocks: e,
            emitter_pixels: 0,
            black_pixels: 0,
        };
        ChartRow {
            index: 0,
            kind: Kind::PathTracing,
            series: String::new(),
            label: String::new(),
            step: String::new(),
            rays,
            photon_rays: 0,
            photons_examined: None,
            photon_map_bytes: None,
            gather_requests: None,
            hw_cycles: None,
            time_s: 0.0,
            whole: m,
            indirect: m,
        }
    }

    #[test]
    fn path_tracer_rays_at_an_error_interpolate_and_extrapolate_log_log() {
        // Error = 100 / sqrt(rays): 1e4 rays -> 1, 1e6 -> 0.1.
        let rows = [pt(10_000, 1.0), pt(1_000_000, 0.1)];
        let m: fn(&ChartRow) -> f64 = |r| r.whole.per_pixel;
        let (x, ex) = pt_rays_at(&rows, m, 0.316_227_766).unwrap();
        assert!(!ex && (x / 1e5 - 1.0).abs() < 1e-6, "{x}");
        let (x, ex) = pt_rays_at(&rows, m, 0.01).unwrap();
        assert!(ex && (x / 1e8 - 1.0).abs() < 1e-6, "{x}");
        assert_eq!(pt_rays_at(&rows, m, 2.0), None);
        assert_eq!(pt_rays_at(&rows[..1], m, 0.5), None);
    }

    #[test]
    fn csv_quotes_labels_with_commas() {
        let mut r = pt(5, 0.5);
        r.label = "tile_size=[16,16]".into();
        let text = csv(&[r]);
        let line = text.lines().nth(1).unwrap();
        assert!(line.ends_with(",\"tile_size=[16,16]\""), "{line}");
        assert!(line.starts_with("0,path_tracing,,,5,0,,,,,"), "{line}");
    }
}
