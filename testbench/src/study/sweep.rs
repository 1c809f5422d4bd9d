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

/// One value of a grid axis: its text as written and the TOML value it stands for.
#[derive(Clone, Debug)]
pub struct GridValue {
    pub text: String,
    value: toml_edit::Value,
}

impl PartialEq for GridValue {
    /// Values are what was written.
    fn eq(&self, o: &Self) -> bool {
        self.text == o.text
    }
}

/// One axis: a `[run]` key (or `numerics`) and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<GridValue>,
}

/// A parsed grid spec: the cartesian product of its axes.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub axes: Vec<Axis>,
}

/// One grid point: its index in the product (the last axis varies fastest) and its settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub index: usize,
    /// `(key, value)` per axis, in axis order.
    pub settings: Vec<(String, GridValue)>,
}

impl Point {
    /// `key=value;key=value`.
    pub fn label(&self) -> String {
        self.settings
            .iter()
            .map(|(k, v)| format!("{k}={}", v.text))
            .collect::<Vec<_>>()
            .join(";")
    }
}

/// Split at commas outside brackets, so `tile_size=[8,8],[16,16]` has two values.
fn split_values(s: &str) -> Vec<&str> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0i32, 0);
    for (i, c) in s.char_indices() {
        match c {
            '[' | '{' => depth += 1,
            ']' | '}' => depth -= 1,
            ',' if depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&s[start..]);
    out
}

/// A value's TOML meaning: a TOML literal if it parses as one (`20000`, `0.1`, `true`,
/// `[8, 8]`, `"binned"`), otherwise the bare word as a string (`binned`).
fn toml_value(text: &str) -> toml_edit::Value {
    text.parse::<toml_edit::Value>()
        .unwrap_or_else(|_| toml_edit::Value::from(text))
}

impl Grid {
    /// Parse `key=v1,v2;key=v3,...`. Errors name the offending token.
    pub fn parse(spec: &str) -> Result<Grid> {
        let mut axes: Vec<Axis> = Vec::new();
        for (n, token) in spec.split(';').enumerate() {
            let t = token.trim();
            if t.is_empty() {
                if spec.trim().is_empty() {
                    bail!("--grid: the spec is empty; expected key=v1,v2;key=v3,...");
                }
                bail!(
                    "--grid: token {} is empty (a stray `;`?) in `{spec}`",
                    n + 1
                );
            }
            let Some((key, vals)) = t.split_once('=') else {
                bail!("--grid: token `{t}` has no `=`; expected key=v1,v2,...");
            };
            let key = key.trim();
            if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                bail!("--grid: token `{t}`: `{key}` is not a key name");
            }
            if axes.iter().any(|a| a.key == key) {
                bail!("--grid: token `{t}`: key `{key}` is given twice");
            }
            let mut values = Vec::new();
            for v in split_values(vals) {
                let v = v.trim();
                if v.is_empty() {
                    bail!("--grid: token `{t}`: empty value (a stray `,`?)");
                }
                if key == "numerics" && v != "packet" && v != "f64" {
                    bail!("--grid: token `{t}`: numerics is `packet` or `f64`, not `{v}`");
                }
                if values.iter().any(|x: &GridValue| x.text == v) {
                    bail!("--grid: token `{t}`: value `{v}` is given twice");
                }
                values.push(GridValue {
                    text: v.to_string(),
                    value: toml_value(v),
                });
            }
            axes.push(Axis {
                key: key.to_string(),
                values,
            });
        }
        let points = axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
            .filter(|&n| n <= MAX_POINTS);
        if points.is_none() {
            bail!("--grid: `{spec}` has more than {MAX_POINTS} points (one render each): split it");
        }
        Ok(Grid { axes })
    }

    /// Number of points (at most [`MAX_POINTS`] for a parsed grid).
    pub fn len(&self) -> usize {
        self.axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
            .unwrap_or(usize::MAX)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The points, the last axis varying fastest.
    pub fn points(&self) -> Vec<Point> {
        let n = self.len();
        (0..n)
            .map(|index| {
                let mut rest = index;
                let mut settings = vec![];
                for a in self.axes.iter().rev() {
                    let m = a.values.len();
                    settings.push((a.key.clone(), a.values[rest % m].clone()));
                    rest /= m;
                }
                settings.reverse();
                Point { index, settings }
            })
            .collect()
    }
}

/// The scene text with `[run]` keys set ([`scene::override_run_text`]); `numerics` is not a
/// scene key and is skipped.
pub fn override_run(text: &str, settings: &[(String, GridValue)]) -> Result<String> {
    let keys: Vec<(String, toml_edit::Value)> = settings
        .iter()
        .filter(|(k, _)| k != "numerics")
        .map(|(k, v)| (k.clone(), v.value.clone()))
        .collect();
    Ok(scene::override_run_text(text, "the scene", &keys).map_err(pm_model::Error::from)?)
}

/// The numerics of a point (`packet` unless the grid says otherwise).
pub fn numerics_of(p: &Point) -> Numerics {
    match p.settings.iter().find(|(k, _)| k == "numerics") {
        Some((_, v)) if v.text == "f64" => Numerics::F64,
        _ => Numerics::Packet,
    }
}

/// The method of a point: the combination of irradiance caching, importance sampling and
/// numerics, as the loaded scene has them.
pub fn method_of(s: &Scene, numerics: Numerics) -> String {
    let r = s.run();
    let n = match numerics {
        Numerics::Packet => "packet",
        Numerics::F64 => "f64",
    };
    format!(
        "ic={}/is={}/{n}",
        if r.irradiance_cache { "on" } else { "off" },
        if r.importance_sampling { "on" } else { "off" }
    )
}

/// Load every point's scene before any render: errors name the point and the loader's key.
pub fn load_points(
    scene_path: &Path,
    grid: &Grid,
    size: Option<(u32, u32)>,
) -> Result<Vec<(Point, Scene)>> {
    let text = std::fs::read_to_string(scene_path)
        .with_context(|| format!("reading {}", scene_path.display()))?;
    let origin = scene_path.display().to_string();
    grid.points()
        .into_iter()
        .map(|p| {
            let t = override_run(&text, &p.settings)
                .with_context(|| format!("grid point {} ({})", p.index, p.label()))?;
            let mut s = scene::parse(&t, &origin).map_err(|e| {
                // A key the grid set has no line in the file: name the key alone.
                let overridden = e
                    .key
                    .strip_prefix("run.")
                    .is_some_and(|k| p.settings.iter().any(|(g, _)| g == k));
                if overridden {
                    anyhow::anyhow!(
                        "grid point {} ({}): {}: {}: {}",
                        p.index,
                        p.label(),
                        e.file,
                        e.key,
                        e.message
                    )
                } else {
                    anyhow::anyhow!("grid point {} ({}): {e}", p.index, p.label())
                }
            })?;
            if let Some((w, h)) = size {
                s.set_image_size(w, h);
            }
            Ok((p, s))
        })
        .collect()
}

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

/// The CSV columns after the grid's keys.
pub const CSV_COLUMNS: [&str; 14] = [
    "method",
    "rmse",
    "relative_rmse",
    "psnr_db",
    "relative_rmse_clamped",
    "relative_rmse_4x4_clamped",
    "rays",
    "photons_examined",
    "photon_map_bytes_read",
    "fg_gathers",
    "time_s",
    "pareto",
    "label",
    "index",
];

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The header of `sweep.csv`'s columns.
fn csv_header(grid: &Grid) -> Vec<String> {
    let mut head = vec!["index".to_string()];
    head.extend(grid.axes.iter().map(|a| a.key.clone()));
    head.extend(
        CSV_COLUMNS
            .iter()
            .filter(|c| **c != "index")
            .map(|c| c.to_string()),
    );
    head
}

/// One CSV line (with its newline).
fn csv_line(fields: &[String]) -> String {
    let mut l = fields
        .iter()
        .map(|x| csv_field(x))
        .collect::<Vec<_>>()
        .join(",");
    l.push('\n');
    l
}

/// Split one CSV line written by [`csv_line`] into its fields.
fn csv_split(line: &str) -> Option<Vec<String>> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (false, ',') => out.push(std::mem::take(&mut cur)),
            (false, '"') if cur.is_empty() => quoted = true,
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                cur.push('"');
            }
            (true, '"') => quoted = false,
            (_, c) => cur.push(c),
        }
    }
    if quoted {
        return None;
    }
    out.push(cur);
    Some(out)
}

/// The fields of one row (pareto left empty while the sweep runs: it needs every row).
fn row_fields(r: &Row, with_pareto: bool) -> Vec<String> {
    let mut f = vec![r.index.to_string()];
    f.extend(r.values.iter().cloned());
    f.extend([
        r.method.clone(),
        format!("{:.6e}", r.rmse),
        format!("{:.6e}", r.relative_rmse),
        format!("{:.4}", r.psnr_db),
        format!("{:.6e}", r.relative_rmse_clamped),
        format!("{:.6e}", r.relative_rmse_4x4_clamped),
        r.rays.to_string(),
        r.photons_examined.to_string(),
        r.photon_map_bytes_read.to_string(),
        r.fg_gathers.to_string(),
        format!("{:.4}", r.time_s),
        if with_pareto {
            r.pareto.to_string()
        } else {
            String::new()
        },
        r.label.clone(),
    ]);
    f
}

/// The rows of an interrupted sweep's `sweep.csv` for `--resume`: the header must be this
/// grid's, and each row's index and label a point of it.
pub fn read_rows(path: &Path, grid: &Grid) -> Result<Vec<Row>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let head = csv_header(grid);
    let got = lines.next().and_then(csv_split).unwrap_or_default();
    if got != head {
        bail!(
            "{}: its columns are not this grid's ({}), so --resume cannot use its rows",
            path.display(),
            head.join(",")
        );
    }
    let points = grid.points();
    let nk = grid.axes.len();
    let mut rows = Vec::new();
    for (n, l) in lines.enumerate() {
        let at = n + 2;
        let bad = |what: &str| anyhow::anyhow!("{}:{at}: {what}", path.display());
        let f = csv_split(l).ok_or_else(|| bad("unterminated quote"))?;
        if f.len() != head.len() {
            bail!(bad(&format!(
                "{} fields, the header has {}",
                f.len(),
                head.len()
            )));
        }
        let num = |i: usize| -> Result<f64> {
            f[i].parse::<f64>()
                .map_err(|_| bad(&format!("column {} is not a number", head[i])))
        };
        let int = |i: usize| -> Result<u64> {
            f[i].parse::<u64>()
                .map_err(|_| bad(&format!("column {} is not an integer", head[i])))
        };
        let index = int(0)? as usize;
        let c = 1 + nk;
        let label = f[c + 12].clone();
        match points.get(index) {
            Some(p) if p.label() == label => {}
            _ => bail!(bad(&format!(
                "row {index} `{label}` is not a point of this grid"
            ))),
        }
        if rows.iter().any(|r: &Row| r.index == index) {
            bail!(bad(&format!("row {index} appears twice")));
        }
        rows.push(Row {
            index,
            label,
            method: f[c].clone(),
            values: f[1..c].to_vec(),
            rmse: num(c + 1)?,
            relative_rmse: num(c + 2)?,
            psnr_db: num(c + 3)?,
            relative_rmse_clamped: num(c + 4)?,
            relative_rmse_4x4_clamped: num(c + 5)?,
            rays: int(c + 6)?,
            photons_examined: int(c + 7)?,
            photon_map_bytes_read: int(c + 8)?,
            fg_gathers: int(c + 9)?,
            time_s: num(c + 10)?,
            pareto: false,
        });
    }
    Ok(rows)
}

/// `sweep.csv`: a header (`index`, the grid's keys, then [`CSV_COLUMNS`] but `index`) and one
/// row per point (docs/sweep.md).
pub fn csv(grid: &Grid, rows: &[Row]) -> String {
    let mut out = csv_line(&csv_header(grid));
    for r in rows {
        out.push_str(&csv_line(&row_fields(r, true)));
    }
    out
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

/// Registers a system sans-serif font for the chart's text (plotters' `ab_glyph` backend
/// needs one); false if none was found, in which case the chart is drawn without text.
pub(crate) fn font() -> bool {
    static FONT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FONT.get_or_init(|| {
        const CANDIDATES: [&str; 4] = [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        ];
        for c in CANDIDATES {
            if let Ok(bytes) = std::fs::read(c) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font(
                    "sans-serif",
                    plotters::style::FontStyle::Normal,
                    bytes,
                )
                .is_ok()
                {
                    return true;
                }
            }
        }
        false
    })
}

/// `sweep.png`: relative RMSE (both images clamped to [0, 1]) against photons examined (log
/// axis); per method its points and a line through its own Pareto front; the overall Pareto
/// front as a black dashed line through ringed points.
pub fn plot(rows: &[Row], path: &Path, scene: &Path) -> Result<()> {
    use plotters::prelude::*;
    let text = font();
    if !text {
        eprintln!(
            "sweep: no system font found: {} has no text",
            path.display()
        );
    }
    let pe = |e: &dyn std::fmt::Display| anyhow::anyhow!("plotting {}: {e}", path.display());
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.photons_examined.max(1) as f64, r.relative_rmse_clamped))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let (mut xlo, mut xhi) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (ylo, mut yhi) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if pts.is_empty() {
        (xlo, xhi, yhi) = (1.0, 10.0, 1.0);
    }
    let (xlo, xhi) = (xlo / 1.5, xhi * 1.5);
    let ylo = if pts.is_empty() {
        0.0
    } else {
        (ylo * 0.9).max(0.0)
    };
    if yhi <= ylo {
        yhi = ylo + 1.0;
    }
    let yhi = yhi + (yhi - ylo) * 0.1;
    let root = BitMapBackend::new(path, (960, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| pe(&e))?;
    let mut b = ChartBuilder::on(&root);
    b.margin(16)
        .x_label_area_size(if text { 44 } else { 8 })
        .y_label_area_size(if text { 70 } else { 8 });
    if text {
        b.caption(
            format!("pmsim sweep {}: error against cost", scene.display()),
            ("sans-serif", 22),
        );
    }
    let mut chart = b
        .build_cartesian_2d((xlo..xhi).log_scale(), ylo..yhi)
        .map_err(|e| pe(&e))?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("photons examined (log)")
            .y_desc("relative RMSE against the reference, clamped to [0, 1]")
            .x_label_formatter(&|v| format!("{v:.1e}"));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
    mesh.draw().map_err(|e| pe(&e))?;
    let mut methods: Vec<&str> = rows.iter().map(|r| r.method.as_str()).collect();
    methods.sort_unstable();
    methods.dedup();
    for (i, m) in methods.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let mut s: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.method == *m)
            .map(|r| (r.photons_examined.max(1) as f64, r.relative_rmse_clamped))
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        s.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        // The method's curve: its own Pareto front, left to right (a line through all its
        // points would zigzag between settings of equal cost).
        let own = pareto_front(&s);
        let mut curve: Vec<(f64, f64)> = s
            .iter()
            .zip(&own)
            .filter(|(_, &f)| f)
            .map(|(&p, _)| p)
            .collect();
        curve.dedup();
        let series = chart
            .draw_series(LineSeries::new(curve, color.stroke_width(2)))
            .map_err(|e| pe(&e))?;
        if text {
            series.label(m.to_string()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        }
        chart
            .draw_series(s.iter().map(|&p| Circle::new(p, 4, color.filled())))
            .map_err(|e| pe(&e))?;
    }
    let mut front: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.pareto)
        .map(|r| (r.photons_examined.max(1) as f64, r.relative_rmse_clamped))
        .collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    front.dedup();
    let f = chart
        .draw_series(DashedLineSeries::new(
            front.clone(),
            8,
            5,
            BLACK.stroke_width(2),
        ))
        .map_err(|e| pe(&e))?;
    if text {
        f.label("Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    }
    chart
        .draw_series(
            front
                .iter()
                .map(|&p| Circle::new(p, 8, BLACK.stroke_width(2))),
        )
        .map_err(|e| pe(&e))?;
    if text {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| pe(&e))?;
    }
    root.present().map_err(|e| pe(&e))?;
    Ok(())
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
    fn grid_parses_into_a_cartesian_product() {
        let g = Grid::parse("k=20,50; numerics=packet,f64 ;tile_size=[8,8],[16,16]").unwrap();
        assert_eq!(g.axes.len(), 3);
        assert_eq!(g.len(), 8);
        let p = g.points();
        assert_eq!(p[0].label(), "k=20;numerics=packet;tile_size=[8,8]");
        assert_eq!(p[1].label(), "k=20;numerics=packet;tile_size=[16,16]");
        assert_eq!(p[7].label(), "k=50;numerics=f64;tile_size=[16,16]");
        assert_eq!(numerics_of(&p[2]), Numerics::F64);
        assert_eq!(numerics_of(&p[0]), Numerics::Packet);
        assert!(p.iter().enumerate().all(|(i, x)| x.index == i));
        let d = Grid::parse(DEFAULT_GRID).unwrap();
        assert_eq!(d.len(), 144);
    }

    #[test]
    fn bad_grid_specs_name_the_token() {
        let err = |s: &str| format!("{:#}", Grid::parse(s).unwrap_err());
        assert!(
            err("k=20;;k2=1").contains("token 2 is empty"),
            "{}",
            err("k=20;;k2=1")
        );
        assert!(err("k20").contains("`k20` has no `=`"));
        assert!(err("k=20,,50").contains("token `k=20,,50`: empty value"));
        assert!(err("=5").contains("`` is not a key name"));
        assert!(err("k=1;k=2").contains("key `k` is given twice"));
        assert!(err("numerics=packet,f32").contains("not `f32`"));
        assert!(err("k=3,3").contains("value `3` is given twice"));
        assert!(err("").contains("the spec is empty"));
    }

    #[test]
    fn overrides_replace_and_add_run_keys() {
        let g = Grid::parse("k=7;reorder=none;eps_max=0.3;numerics=f64").unwrap();
        let text = "[camera]\nposition = [0, 0, 1]\n\n[run]\nk = 50 # comment\n";
        let t = override_run(text, &g.points()[0].settings).unwrap();
        let v: toml_edit::DocumentMut = t.parse().unwrap();
        let run = v["run"].as_table().unwrap();
        assert_eq!(run["k"].as_integer(), Some(7));
        assert_eq!(run["reorder"].as_str(), Some("none"));
        assert_eq!(run["eps_max"].as_float(), Some(0.3));
        assert!(!run.contains_key("numerics"));
        assert_eq!(run.len(), 3);
        // No [run] table: one is added.
        let t = override_run("[camera]\nposition = [0, 0, 1]\n", &g.points()[0].settings).unwrap();
        let v: toml_edit::DocumentMut = t.parse().unwrap();
        assert_eq!(v["run"]["k"].as_integer(), Some(7));
    }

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

    #[test]
    fn csv_quotes_fields_with_commas() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
