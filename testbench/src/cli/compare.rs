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
}

pub fn run(a: &Args) -> Result<ExitCode> {
    let img = image_io::read_exr(&a.image).map_err(pm_model::Error::from)?;
    let r = image_io::read_exr(&a.reference).map_err(pm_model::Error::from)?;
    let e = super::render::compare(&img, &r, &a.reference)?;
    println!("{}", serde_json::to_string_pretty(&e)?);
    Ok(ExitCode::SUCCESS)
}
