//! `pmsim render`: a photon-mapped render of a scene through the model's render driver
//! (`pm_model::render::driver`; docs/render.md), its images and `stats.json`, optionally
//! compared with a reference EXR (the figures of `pm_testbench::study::metrics`). The scene
//! loading and image writing here are shared with `pmsim reference` (`cli/reference.rs`).

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use pm_model::image_io::{self, Image};
use pm_model::render::driver::{self, Progress};
use pm_model::render::{Numerics, RenderOptions};
use pm_model::scene::{self, Scene};
use pm_testbench::study::metrics::{clamp01, downsample, masked_errors};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;

/// `--numerics`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum NumericsArg {
    Packet,
    F64,
}

impl From<NumericsArg> for Numerics {
    fn from(n: NumericsArg) -> Self {
        match n {
            NumericsArg::Packet => Numerics::Packet,
            NumericsArg::F64 => Numerics::F64,
        }
    }
}

/// Render a scene with photon mapping: photon tracing, eye rays, direct light, caustics
/// from the caustic map, final gathering into the indirect map. Writes DIR/image.exr
/// (linear), DIR/image.png (sRGB) and DIR/stats.json.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML, see docs/scenes.md).
    pub scene: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out/render")]
    pub out: PathBuf,
    /// packet: every unit boundary through its 16-bit packet fields and the hardware kNN;
    /// f64: no quantisation.
    #[arg(long, value_enum, default_value_t = NumericsArg::Packet)]
    pub numerics: NumericsArg,
    /// Override the image size: WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Compare with a reference image (EXR) and report RMSE, relative RMSE and PSNR.
    #[arg(long, value_name = "EXR")]
    pub compare: Option<PathBuf>,
    /// Record every unit's packet streams per tile, and the photon-map images, into DIR
    /// (docs/streams.md; needs --numerics packet).
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Override a [run] key of the scene, e.g. `--set irradiance_cache=false --set k=20`
    /// (repeatable; values are TOML; docs/scenes.md lists the keys).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Also measure the photon-map traffic of the frame's final gathers in every request
    /// order through the cache model (docs/bandwidth.md) into stats.json. It re-runs the
    /// frame's gathers once per order: about 15 times the render's time on the Cornell box.
    #[arg(long)]
    pub bandwidth: bool,
    /// Render the scene's own `[run]` (the chapter's operating point: one eye ray, the
    /// tile-local irradiance cache) instead of the render defaults (docs/render.md
    /// "Defaults"). Implied by --record and --bandwidth, which study the hardware.
    #[arg(long)]
    pub chapter: bool,
}

/// `pmsim render`'s `[run]` overrides of the scene (docs/render.md "Defaults"), each replaced
/// by a `--set` of its key and none with `--chapter`, `--record` or `--bandwidth`: 16
/// stratified eye samples with stratified shadow rays, 8 controller passes, final gathering
/// at every pixel, and radiance estimates over the k - 1 nearest photons (Jensen's k-photon
/// estimate, the hardware's, is k / (k - 1) too bright: +2 % of all indirect light at k = 50).
/// At 256 x 256 against a 4096-spp path tracing: the Cornell box 0.076 relative RMSE per pixel
/// and 0.0105 on 8 x 8 blocks, the caustics scene 0.139 and 0.0156 (0.078 / 0.018 and 0.141 /
/// 0.023 with the k-photon estimate), in about 3 minutes on 2 idle cores (docs/render.md). The
/// chapter's irradiance cache interpolates a bias of its own into the blocks (0.031 against
/// 0.019 without it, 4 passes).
pub const RENDER_DEFAULTS: &[(&str, &str)] = &[
    ("eye_samples", "16"),
    ("shadow_strata", "true"),
    ("pixel_samples", "8"),
    ("irradiance_cache", "false"),
    ("density_estimate", "\"k_minus_1\""),
];

/// The `--set`s a render runs with: [`RENDER_DEFAULTS`] unless `chapter`, then the user's
/// (a key set twice: the last one wins, so the user's replace the defaults).
pub fn effective_sets(user: &[String], chapter: bool) -> Vec<String> {
    let defaults = if chapter { &[][..] } else { RENDER_DEFAULTS };
    scene::with_defaults(defaults, user)
}

/// The scene at `path` with its `[run]` overrides and image size applied; warnings printed.
pub fn load(path: &Path, size: Option<&str>, overrides: &[String]) -> Result<Scene> {
    let mut s = scene::load_with_run_overrides(path, overrides).map_err(pm_model::Error::from)?;
    if let Some(sz) = size {
        let (w, h) = sz
            .split_once('x')
            .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
            .filter(|&(w, h)| w > 0 && h > 0 && w <= 16384 && h <= 16384)
            .with_context(|| format!("--size takes WIDTHxHEIGHT (1 to 16384 each), got `{sz}`"))?;
        s.set_image_size(w, h);
    }
    for w in s.warnings() {
        eprintln!("warning: {}: {w}", path.display());
    }
    Ok(s)
}

/// An indicatif bar per phase; hidden when stderr is not a terminal.
struct Bars(Mutex<Option<ProgressBar>>);

impl Progress for Bars {
    fn phase(&self, name: &str, total: u64) {
        let mut g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(b) = g.take() {
            b.finish_and_clear();
        }
        let b = if total == 0 {
            let b = ProgressBar::new_spinner();
            b.set_message(name.to_string());
            b.enable_steady_tick(std::time::Duration::from_millis(200));
            b
        } else {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template("{msg:>16} [{bar:40}] {pos}/{len} ({eta})")
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            b.set_message(name.to_string());
            b
        };
        *g = Some(b);
    }
    fn advance(&self, done: u64) {
        if let Some(b) = self.0.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            b.set_position(done);
        }
    }
}

impl Bars {
    fn finish(&self) {
        if let Some(b) = self.0.lock().unwrap_or_else(|e| e.into_inner()).take() {
            b.finish_and_clear();
        }
    }
}

/// Write one output file atomically: `write` fills a temporary file beside `path`, which is
/// then renamed, so an interrupted run leaves the old file or the new one.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), image_io::ImageError>,
) -> Result<()> {
    let tmp = pm_model::render::streams::tmp_path(path);
    if let Err(e) = write(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(pm_model::Error::from(e).into());
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

/// DIR/image.exr and DIR/image.png, each written atomically.
pub fn write_images(img: &Image, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_atomic(&out.join("image.exr"), |p| image_io::write_exr(img, p))?;
    write_atomic(&out.join("image.png"), |p| image_io::write_png(img, p))?;
    Ok(())
}

/// The reference of `--compare`, read before the render so that a missing or unreadable
/// reference costs no render and leaves the output folder as it was.
fn read_reference(reference: &Path) -> Result<Image> {
    Ok(image_io::read_exr(reference).map_err(pm_model::Error::from)?)
}

/// Error figures of `img` against the reference `r` read from `reference`. PSNR is `"inf"`
/// for identical images (JSON has no infinity).
pub fn compare(img: &Image, r: &Image, reference: &Path) -> Result<serde_json::Value> {
    if (r.width, r.height) != (img.width, img.height) {
        bail!(
            "{} is {}x{}, the render is {}x{}",
            reference.display(),
            r.width,
            r.height,
            img.width,
            img.height
        );
    }
    let e = |x: Result<f64, image_io::ImageError>| x.map_err(pm_model::Error::from);
    let peak = f64::from(image_io::max_value(r));
    // The same figures after averaging 4 x 4 blocks: per-pixel noise shrinks about 4x, bias
    // stays, so the pair tells noise from bias.
    let (bi, br) = (downsample(img, 4), downsample(r, 4));
    // And both clamped to [0, 1], the display range: the light (radiance 18 in the Cornell
    // box), whose edges alias at one sample per pixel, no longer dominates.
    let (ci, cr) = (clamp01(&bi), clamp01(&br));
    let psnr = e(image_io::psnr(img, r, peak))?;
    Ok(serde_json::json!({
        "reference": reference.display().to_string(),
        "rmse": e(image_io::rmse(img, r))?,
        "relative_rmse": e(image_io::relative_rmse(img, r))?,
        "psnr_db": if psnr.is_finite() { serde_json::json!(psnr) } else { serde_json::json!("inf") },
        "psnr_peak": peak,
        "rmse_4x4_blocks": e(image_io::rmse(&bi, &br))?,
        "relative_rmse_4x4_blocks": e(image_io::relative_rmse(&bi, &br))?,
        "relative_rmse_4x4_blocks_clamped": e(image_io::relative_rmse(&ci, &cr))?,
        "emitters_left_out": masked_errors(img, r, 8),
    }))
}

pub fn run(a: &Args) -> Result<ExitCode> {
    let (path, out, numerics) = (
        a.scene.as_path(),
        a.out.as_path(),
        Numerics::from(a.numerics),
    );
    let record = a.record.as_deref();
    let chapter = a.chapter || record.is_some() || a.bandwidth;
    let sets = effective_sets(&a.set, chapter);
    let defaults: Vec<&String> = sets.iter().take(sets.len() - a.set.len()).collect();
    if defaults.is_empty() {
        eprintln!("render: the scene's own [run] with the --set keys given");
    } else {
        eprintln!(
            "render: with {} (the render defaults, docs/render.md; --chapter for the scene's own [run])",
            defaults.iter().map(|d| format!("--set {d}")).collect::<Vec<_>>().join(" ")
        );
    }
    let s = load(path, a.size.as_deref(), &sets)?;
    let reference = match &a.compare {
        Some(r) => {
            let img = read_reference(r)?;
            let (w, h) = (s.camera().width, s.camera().height);
            if (img.width, img.height) != (w, h) {
                bail!(
                    "--compare: {} is {}x{}, the render will be {w}x{h}",
                    r.display(),
                    img.width,
                    img.height
                );
            }
            Some((r.clone(), img))
        }
        None => None,
    };
    if record.is_some() && numerics != Numerics::Packet {
        bail!("--record: packet streams exist only as packets: use --numerics packet");
    }
    // The folders are checked before the render, not after it.
    pm_testbench::error::writable_dir(out, "writing in the output folder")?;
    if let Some(r) = record {
        pm_testbench::error::writable_dir(r, "writing in the recording folder")?;
    }
    let bars = Bars(Mutex::new(None));
    let (img, figs) = driver::run_with(
        &s,
        &RenderOptions {
            numerics,
            record,
            bandwidth: a.bandwidth,
        },
        &bars,
    )
    .map_err(pm_model::Error::from)?;
    if let Some(r) = record {
        eprintln!("recorded packet streams in {}", r.display());
    }
    bars.finish();
    if !img.is_finite() {
        bail!("the render produced non-finite pixels (a bug: please report the scene)");
    }
    write_images(&img, out)?;
    let mut json = serde_json::to_value(&figs)?;
    json["set"] = serde_json::json!(sets);
    if let Some((path, r)) = &reference {
        json["error"] = compare(&img, r, path)?;
    }
    let stats = out.join("stats.json");
    pm_model::render::streams::write_atomic(
        &stats,
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )
    .with_context(|| format!("writing {}", stats.display()))?;
    let st = &figs.render;
    println!(
        "render {}: {}x{} ({:?}), {} tiles, maps: {}",
        path.display(),
        figs.width,
        figs.height,
        numerics,
        st.tiles,
        figs.maps
            .iter()
            .map(|m| format!("{} {} photons", m.name, m.photons))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "  rays: {} eye, {} shadow, {} final-gather, {} specular; gathers: {} final-gather ({:.0} photons examined each), {} caustic",
        st.rays.eye,
        st.rays.shadow,
        st.rays.final_gather,
        st.rays.specular,
        st.final_gather.gathers,
        figs.photons_examined_per_fg_gather,
        st.caustic.gathers
    );
    println!(
        "  controller: R_FG {:.3}, L_IC {:.3}, {} IS/Ravg gathers, {:?} reordering; storage {:.1} KB by the chapter's formula ({:.1} KB worst tile)",
        figs.r_fg,
        figs.l_ic,
        st.is_ravg.gathers,
        figs.reordering.order,
        figs.controller_storage.mean.chapter_total / 1024.0,
        figs.controller_storage.worst_tile.chapter_total / 1024.0
    );
    for b in figs.bandwidth.iter().chain(&figs.bandwidth_layouts) {
        println!(
            "  photon-map traffic, {} image ({} KB cache, {}-byte lines, {} ways; {:.1} records/gather, compulsory {:.1} MB): {}",
            b.image_layout.name(),
            b.cache.bytes / 1024,
            b.cache.line_bytes,
            b.cache.ways,
            b.orders
                .first()
                .map_or(0.0, |o| o.records_read as f64 / o.gathers.max(1) as f64),
            b.compulsory_bytes as f64 / 1e6,
            b.orders
                .iter()
                .map(|o| format!(
                    "{} {:.1} MB (x{:.3} of request, x{:.2} of hilbert)",
                    o.order.name(),
                    o.bytes_fetched as f64 / 1e6,
                    o.fetched_vs_request,
                    o.fetched_vs_hilbert
                ))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    println!(
        "  times: tracing {:.2} s, maps {:.2} s, render {:.2} s",
        figs.times.photon_tracing, figs.times.map_build, figs.times.render
    );
    if let Some(e) = json.get("error") {
        println!(
            "  against {}: RMSE {:.5}, relative RMSE {:.4}, PSNR {:.2} dB; over 4x4 blocks: RMSE {:.5}, relative {:.4}, clamped to [0,1] relative {:.4}",
            e["reference"].as_str().unwrap_or(""),
            e["rmse"].as_f64().unwrap_or(f64::NAN),
            e["relative_rmse"].as_f64().unwrap_or(f64::NAN),
            e["psnr_db"].as_f64().unwrap_or(f64::INFINITY),
            e["rmse_4x4_blocks"].as_f64().unwrap_or(f64::NAN),
            e["relative_rmse_4x4_blocks"].as_f64().unwrap_or(f64::NAN),
            e["relative_rmse_4x4_blocks_clamped"].as_f64().unwrap_or(f64::NAN)
        );
        let m = &e["emitters_left_out"];
        println!(
            "  emitter pixels left out ({}): relative RMSE {:.4} per pixel, {:.4} on 8x8 blocks (shifted 8x8 blocks: {:.4} across tile borders, {:.4} inside tiles); {} black pixels where the reference is not",
            m["emitter_pixels"].as_u64().unwrap_or(0),
            m["per_pixel"].as_f64().unwrap_or(f64::NAN),
            m["blocks"].as_f64().unwrap_or(f64::NAN),
            m["tile_border_blocks"].as_f64().unwrap_or(f64::NAN),
            m["tile_interior_blocks"].as_f64().unwrap_or(f64::NAN),
            m["black_pixels"].as_u64().unwrap_or(0)
        );
    }
    println!("wrote {}/image.exr, image.png, stats.json", out.display());
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_render_defaults_give_way_to_the_user_s_keys_and_to_chapter() {
        let all = effective_sets(&[], false);
        assert_eq!(all.len(), RENDER_DEFAULTS.len());
        assert!(all.contains(&"irradiance_cache=false".to_string()));
        let user = vec!["pixel_samples=1".to_string(), "k=20".to_string()];
        let s = effective_sets(&user, false);
        assert!(!s.contains(&"pixel_samples=8".to_string()), "{s:?}");
        assert_eq!(s.len(), RENDER_DEFAULTS.len() - 1 + 2);
        assert_eq!(&s[s.len() - 2..], &user[..], "the user's come last");
        assert_eq!(effective_sets(&user, true), user);
    }
}
