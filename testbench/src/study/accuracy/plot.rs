//! `chart.png`: four error metrics (rows) against five costs (columns), log-log; photon
//! mapping one coloured curve per series, the path tracer black (on the costs it has: rays and
//! wall time), Table 7.1's point a red cross, issue 14's 0.15 target dashed on the per-pixel
//! rows.

use super::{ChartRow, Kind, Metric, TARGET_ERROR};
use crate::study::chart::{builder, canvas, error, font};
use anyhow::Result;
use plotters::prelude::*;
use std::path::Path;

type Cost = (&'static str, fn(&ChartRow) -> Option<f64>);

const METRICS: [Metric; 4] = [
    ("whole image, per pixel", |r| r.whole.per_pixel),
    ("whole image, 8x8 blocks", |r| r.whole.blocks),
    ("indirect only, per pixel", |r| r.indirect.per_pixel),
    ("indirect only, 8x8 blocks", |r| r.indirect.blocks),
];

const COSTS: [Cost; 5] = [
    ("rays cast", |r| Some(r.rays as f64)),
    ("model wall time, s", |r| Some(r.time_s)),
    ("photons examined", |r| r.photons_examined.map(|v| v as f64)),
    ("photon-map bytes read", |r| {
        r.photon_map_bytes.map(|v| v as f64)
    }),
    ("hw cycles/frame (derived)", |r| r.hw_cycles),
];

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite() && *x > 0.0)
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    if lo > hi {
        (0.1, 10.0)
    } else {
        (lo / 1.6, hi * 1.6)
    }
}

/// Draw the chart of `rows` into `path` (PNG).
pub fn plot(
    rows: &[ChartRow],
    path: &Path,
    scene: &Path,
    size: (u32, u32),
    ref_spp: u32,
) -> Result<()> {
    let text = font();
    if !text {
        eprintln!(
            "chart: no system font found: {} has no text",
            path.display()
        );
    }
    let pe = |e: &dyn std::fmt::Display| error(path, e);
    let root = canvas(path, (2400, 1800))?;
    let root = if text {
        root.titled(
            &format!(
                "pmsim chart {} {}x{}: relative RMSE against the path tracer at {} spp (emitter pixels left out)",
                scene.display(),
                size.0,
                size.1,
                ref_spp
            ),
            ("sans-serif", 26),
        )
        .map_err(|e| pe(&e))?
    } else {
        root
    };
    let panels = root.split_evenly((METRICS.len(), COSTS.len()));
    let mut series: Vec<&str> = rows
        .iter()
        .filter(|r| r.kind == Kind::PhotonMapping)
        .map(|r| r.series.as_str())
        .collect();
    series.sort_unstable();
    series.dedup();
    for (i, (mname, m)) in METRICS.iter().enumerate() {
        let (ylo, yhi) = range(rows.iter().map(m));
        let (ylo, yhi) = if i % 2 == 0 {
            (ylo.min(TARGET_ERROR / 1.3), yhi)
        } else {
            (ylo, yhi)
        };
        for (j, (cname, c)) in COSTS.iter().enumerate() {
            let area = &panels[i * COSTS.len() + j];
            let pts = |f: &dyn Fn(&ChartRow) -> bool| -> Vec<(f64, f64)> {
                let mut v: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| f(r))
                    .filter_map(|r| Some((c(r)?, m(r))))
                    .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite())
                    .collect();
                v.sort_by(|a, b| a.0.total_cmp(&b.0));
                v
            };
            let (xlo, xhi) = range(rows.iter().filter_map(c));
            let caption = format!("{mname} vs {cname}");
            let mut chart = builder(area, text, &caption, 15, 56)
                .build_cartesian_2d((xlo..xhi).log_scale(), (ylo..yhi).log_scale())
                .map_err(|e| pe(&e))?;
            let mut mesh = chart.configure_mesh();
            mesh.light_line_style(TRANSPARENT);
            if text {
                mesh.x_desc(*cname)
                    .x_label_formatter(&|v| format!("{v:.0e}"))
                    .x_labels(6)
                    .y_labels(8)
                    .y_label_formatter(&|v| format!("{v:.3}"))
                    .label_style(("sans-serif", 12));
            } else {
                mesh.x_labels(0).y_labels(0);
            }
            mesh.draw().map_err(|e| pe(&e))?;
            if i % 2 == 0 {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(xlo, TARGET_ERROR), (xhi, TARGET_ERROR)],
                        6,
                        4,
                        RGBColor(120, 120, 120).stroke_width(1),
                    ))
                    .map_err(|e| pe(&e))?;
            }
            let legend = text && i == 0 && j == 0;
            for (k, s) in series.iter().enumerate() {
                let color = Palette99::pick(k).to_rgba();
                let v = pts(&|r| r.kind == Kind::PhotonMapping && r.series == *s);
                let ls = chart
                    .draw_series(LineSeries::new(v.clone(), color.stroke_width(2)))
                    .map_err(|e| pe(&e))?;
                if legend {
                    ls.label(format!("PM {s}")).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                }
                chart
                    .draw_series(v.iter().map(|&p| Circle::new(p, 3, color.filled())))
                    .map_err(|e| pe(&e))?;
            }
            let v = pts(&|r| r.kind == Kind::PathTracing);
            let ls = chart
                .draw_series(LineSeries::new(v.clone(), BLACK.stroke_width(3)))
                .map_err(|e| pe(&e))?;
            if legend {
                ls.label("path tracer (spp curve)").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(3))
                });
            }
            chart
                .draw_series(v.iter().map(|&p| Circle::new(p, 4, BLACK.filled())))
                .map_err(|e| pe(&e))?;
            let t = pts(&|r| r.kind == Kind::Table71);
            let ts = chart
                .draw_series(t.iter().map(|&p| Cross::new(p, 9, RED.stroke_width(3))))
                .map_err(|e| pe(&e))?;
            if legend {
                ts.label("Table 7.1 point")
                    .legend(|(x, y)| Cross::new((x + 10, y), 6, RED.stroke_width(3)));
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 12))
                    .position(SeriesLabelPosition::UpperRight)
                    .draw()
                    .map_err(|e| pe(&e))?;
            }
        }
    }
    root.present().map_err(|e| pe(&e))?;
    Ok(())
}
