//! `pmsim compare`: the error figures `pmsim render --compare` reports (`cli/render.rs`), for
//! two images already written, without rendering.

use anyhow::Result;
use pm_model::image_io;
use std::path::PathBuf;
use std::process::ExitCode;

/// Compare an image with a reference (both EXR, same size): RMSE, relative RMSE, PSNR, the
/// 4x4-block figures and the emitter-masked per-pixel, 8x8-block and tile-border errors
/// (docs/render.md, "Accuracy"), printed as JSON.
#[derive(clap::Args)]
pub struct Args {
    /// The image (EXR).
    pub image: PathBuf,
    /// The reference (EXR).
    pub reference: PathBuf,
    /// Also write the error image `|image - reference| * SCALE / mean(reference)` (per channel,
    /// sRGB PNG, clamped) here.
    #[arg(long, value_name = "PNG")]
    pub diff: Option<PathBuf>,
    /// The error image's scale.
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
}

pub fn run(a: &Args) -> Result<ExitCode> {
    let img = image_io::read_exr(&a.image).map_err(pm_model::Error::from)?;
    let r = image_io::read_exr(&a.reference).map_err(pm_model::Error::from)?;
    let e = super::render::compare(&img, &r, &a.reference)?;
    println!("{}", serde_json::to_string_pretty(&e)?);
    if let Some(p) = &a.diff {
        let k = a.scale / image_io::mean_value(&r).max(f64::MIN_POSITIVE);
        let pixels = img
            .pixels
            .iter()
            .zip(&r.pixels)
            .map(|(x, y)| [0, 1, 2].map(|c| ((f64::from(x[c]) - f64::from(y[c])).abs() * k) as f32))
            .collect();
        let d = image_io::Image::from_pixels(img.width, img.height, pixels)
            .map_err(pm_model::Error::from)?;
        image_io::write_png(&d, p).map_err(pm_model::Error::from)?;
    }
    Ok(ExitCode::SUCCESS)
}
