//! `pmsim reference`: a converged reference image by unbiased path tracing
//! (`pm_model::reference`; docs/reference.md), loaded and written as `pmsim render` does
//! (`cli/render.rs`).

use super::render::{load, write_images};
use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;

/// Render a converged reference with an unbiased path tracer (f64, Russian roulette).
/// Writes DIR/image.exr and DIR/image.png.
#[derive(clap::Args)]
pub struct Args {
    pub scene: PathBuf,
    /// Samples per pixel.
    #[arg(long, default_value_t = 256)]
    pub spp: u32,
    #[arg(long, default_value = "out/reference")]
    pub out: PathBuf,
    /// Override the image size: WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Seed (default: the scene's render_seed).
    #[arg(long)]
    pub seed: Option<u64>,
}

pub fn run(a: &Args) -> Result<ExitCode> {
    let (path, spp, out) = (a.scene.as_path(), a.spp, a.out.as_path());
    if spp == 0 {
        bail!("--spp must be at least 1");
    }
    let s = load(path, a.size.as_deref(), &[])?;
    let seed = a.seed.unwrap_or(s.run().render_seed);
    let cam = s.camera();
    let total = u64::from(cam.width) * u64::from(cam.height) * u64::from(spp);
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("reference [{bar:40}] {percent}% ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let t = std::time::Instant::now();
    let cb = |done: u64, _total: u64| bar.set_position(done);
    let img = pm_model::reference::render_reference(&s, spp, seed, Some(&cb));
    bar.finish_and_clear();
    write_images(&img, out)?;
    println!(
        "reference {}: {}x{}, {spp} spp, seed {seed}, {:.1} s; wrote {}/image.exr, image.png",
        path.display(),
        cam.width,
        cam.height,
        t.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
