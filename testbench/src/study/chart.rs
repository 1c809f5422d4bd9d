//! What every chart of `pmsim` shares (plotters, PNG): the font, a white canvas, the builder's
//! margins and caption, and the error that names the file. The charts themselves are beside
//! their data: `sweep/plot.rs`, `bandwidth.rs`, `cosim/gatherer_scaling.rs`,
//! `cosim/frame/part.rs`.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A chart's drawing area.
pub type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Registers a system sans-serif font for the chart's text (plotters' `ab_glyph` backend
/// needs one); false if none was found, in which case charts are drawn without text.
pub fn font() -> bool {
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

/// The error of drawing into `path`.
pub fn error(path: &Path, e: &dyn std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("plotting {}: {e}", path.display())
}

/// A white canvas of `size` pixels writing `path`.
pub fn canvas(path: &Path, size: (u32, u32)) -> anyhow::Result<Root<'_>> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| error(path, &e))?;
    Ok(root)
}

/// The builder on `root`: 16 px margins, label areas for text (`y_area` px for the y labels)
/// or none without a font, and the caption when there is text.
pub fn builder<'a, 'b>(
    root: &'a Root<'b>,
    text: bool,
    caption: &str,
    caption_px: u32,
    y_area: u32,
) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut b = ChartBuilder::on(root);
    b.margin(16)
        .x_label_area_size(if text { 44 } else { 8 })
        .y_label_area_size(if text { y_area } else { 8 });
    if text {
        b.caption(caption, ("sans-serif", caption_px));
    }
    b
}
