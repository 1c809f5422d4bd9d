//! `sweep.png`: error against cost per method, with the Pareto fronts.

use super::{pareto_front, Row};
use anyhow::Result;
use std::path::Path;

pub(crate) use crate::study::chart::font;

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
    let root = crate::study::chart::canvas(path, (960, 640))?;
    let caption = format!("pmsim sweep {}: error against cost", scene.display());
    let mut chart = crate::study::chart::builder(&root, text, &caption, 22, 70)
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
