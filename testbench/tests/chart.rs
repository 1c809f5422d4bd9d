//! `pmsim chart` end to end (docs/sweep.md, "The accuracy chart") on the tiny scene: the CSV's
//! columns and rows, the path tracer's error falling with its samples on the whole image and
//! on the indirect part, the costs each kind has, the derived cycles, a PNG the `image` crate
//! decodes; the direct/indirect split of both renderers; bad options refused with a clear
//! error.

use pm_model::render::driver::{self, Quiet};
use pm_model::render::{Numerics, RenderOptions};
use pm_testbench::study::accuracy::{self, ChartOptions, Kind};
use std::path::{Path, PathBuf};

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

fn out_dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmsim-chart-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts<'a>(out: &'a Path, scene: &'a Path, grid: &'a str, pt: &'a [u32]) -> ChartOptions<'a> {
    ChartOptions {
        scene,
        out,
        size: Some((16, 16)),
        grid,
        base: "eye_samples=4;shadow_strata=true",
        curve: "pixel_samples",
        pt_spp: pt,
        ref_spp: 1024,
        verbose: false,
    }
}

#[test]
fn a_tiny_chart_writes_its_csv_and_png_and_the_path_tracer_converges() {
    let out = out_dir("tiny");
    let sc = scene("tiny.toml");
    let pt = [1, 4, 16, 64];
    let o = accuracy::run(&opts(
        &out,
        &sc,
        "pixel_samples=1,2;final_gather_rays=4",
        &pt,
    ))
    .unwrap_or_else(|e| panic!("{e:#}"));
    // Table 7.1's point, two photon-mapping points, four path-tracer points.
    let kinds: Vec<Kind> = o.rows.iter().map(|r| r.kind).collect();
    assert_eq!(
        kinds,
        [
            Kind::Table71,
            Kind::PhotonMapping,
            Kind::PhotonMapping,
            Kind::PathTracing,
            Kind::PathTracing,
            Kind::PathTracing,
            Kind::PathTracing
        ]
    );
    for r in &o.rows {
        assert!(r.rays > 0 && r.time_s >= 0.0, "{r:?}");
        for e in [
            r.whole.per_pixel,
            r.whole.blocks,
            r.indirect.per_pixel,
            r.indirect.blocks,
        ] {
            assert!(e.is_finite() && e > 0.0, "{r:?}");
        }
        match r.kind {
            Kind::PathTracing => {
                assert_eq!(r.photons_examined, None);
                assert_eq!(r.hw_cycles, None);
                assert_eq!(r.photon_rays, 0);
            }
            _ => {
                let q = r.gather_requests.expect("photon mapping has requests");
                assert!(q > 0 && r.photons_examined.unwrap() > 0, "{r:?}");
                assert!(r.photon_map_bytes.unwrap() > 0, "{r:?}");
                assert_eq!(r.hw_cycles, Some(q as f64 * accuracy::CYCLES_PER_REQUEST));
                assert!(r.photon_rays > 0 && r.photon_rays < r.rays, "{r:?}");
            }
        }
    }
    // Two passes: twice the gathers of one.
    let (a, b) = (&o.rows[1], &o.rows[2]);
    assert_eq!((a.step.as_str(), b.step.as_str()), ("1", "2"));
    assert!(b.gather_requests.unwrap() > a.gather_requests.unwrap() * 3 / 2);
    // The path tracer: rays grow with spp, error falls, whole and indirect, per pixel.
    let pt_rows: Vec<_> = o.rows[3..].iter().collect();
    for w in pt_rows.windows(2) {
        assert!(w[1].rays > 3 * w[0].rays, "{:?} {:?}", w[0], w[1]);
        assert!(
            w[1].whole.per_pixel < w[0].whole.per_pixel,
            "whole: {} then {}",
            w[0].whole.per_pixel,
            w[1].whole.per_pixel
        );
        assert!(
            w[1].indirect.per_pixel < w[0].indirect.per_pixel,
            "indirect: {} then {}",
            w[0].indirect.per_pixel,
            w[1].indirect.per_pixel
        );
    }
    // The CSV: the documented columns, a row per point, empty costs the path tracer lacks.
    let text = std::fs::read_to_string(&o.csv).unwrap_or_else(|e| panic!("{e}"));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], accuracy::CSV_COLUMNS.join(","));
    assert_eq!(lines.len(), 1 + o.rows.len(), "{text}");
    let col = |name: &str| {
        accuracy::CSV_COLUMNS
            .iter()
            .position(|c| *c == name)
            .unwrap()
    };
    for (line, r) in lines[1..].iter().zip(&o.rows) {
        // The label is last and may be quoted with commas inside: split the rest.
        let f: Vec<&str> = line.splitn(accuracy::CSV_COLUMNS.len(), ',').collect();
        assert_eq!(f[col("kind")], r.kind.name(), "{line}");
        assert_eq!(f[col("rays")], r.rays.to_string(), "{line}");
        let pe = f[col("photons_examined")];
        assert_eq!(pe.is_empty(), r.kind == Kind::PathTracing, "{line}");
        let e: f64 = f[col("indirect_pixel")].parse().unwrap();
        assert!((e - r.indirect.per_pixel).abs() < 1e-4, "{line}");
    }
    // The PNG decodes at its size.
    let png = image::open(&o.png).unwrap_or_else(|e| panic!("{}: {e}", o.png.display()));
    assert_eq!((png.width(), png.height()), (2400, 1800));
    assert!(std::fs::metadata(&o.png).unwrap().len() > 10_000);
    assert!(o.summary.contains("indirect per pixel"), "{}", o.summary);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn both_renderers_split_direct_from_indirect() {
    let mut s = pm_model::scene::load(&scene("tiny.toml")).unwrap_or_else(|e| panic!("{e}"));
    s.set_image_size(16, 16);
    let seed = s.run().render_seed;
    // The path tracer: the same image as `pmsim reference`, bit for bit; direct <= whole.
    let split = pm_model::reference::render_reference_split(&s, 64, seed, None);
    let whole = pm_model::reference::render_reference(&s, 64, seed, None);
    assert_eq!(split.image.pixels, whole.pixels);
    assert!(split.rays >= 16 * 16 * 64 * 2, "{}", split.rays);
    let mut ind_pt = 0.0;
    for (a, d) in split.image.pixels.iter().zip(&split.direct.pixels) {
        for c in 0..3 {
            assert!(
                d[c] >= 0.0 && d[c] <= a[c] * (1.0 + 1e-6) + 1e-7,
                "{a:?} {d:?}"
            );
            ind_pt += f64::from(a[c] - d[c]);
        }
    }
    // The photon-mapped render: the same image as `run_with`; direct <= whole; its indirect
    // part is the same light as the path tracer's (tiny photon maps: within a factor 2).
    let o = RenderOptions::new(Numerics::Packet);
    let (img, direct, _) = driver::run_split(&s, &o, &Quiet).unwrap_or_else(|e| panic!("{e}"));
    let (img2, _) = driver::run_with(&s, &o, &Quiet).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(img.pixels, img2.pixels);
    let mut ind_pm = 0.0;
    for (a, d) in img.pixels.iter().zip(&direct.pixels) {
        for c in 0..3 {
            assert!(
                d[c] >= 0.0 && d[c] <= a[c] * (1.0 + 1e-3) + 1e-6,
                "{a:?} {d:?}"
            );
            ind_pm += f64::from(a[c] - d[c]);
        }
    }
    assert!(ind_pt > 0.0 && ind_pm > 0.0);
    let ratio = ind_pm / ind_pt;
    assert!((0.5..2.0).contains(&ratio), "indirect PM / PT = {ratio}");
}

#[test]
fn bad_chart_options_are_refused_before_rendering() {
    let out = out_dir("bad");
    let sc = scene("tiny.toml");
    let pt = [1, 4];
    let err = |grid: &str, curve: &str| {
        let mut o = opts(&out, &sc, grid, &pt);
        o.curve = curve;
        match accuracy::run(&o) {
            Ok(_) => panic!("`{grid}` / `{curve}` was accepted"),
            Err(e) => format!("{e:#}"),
        }
    };
    let e = err("final_gather_rays=4,8", "pixel_samples");
    assert!(e.contains("--curve pixel_samples: not an axis"), "{e}");
    let e = err("pixel_samples=1,2;numerics=f64", "pixel_samples");
    assert!(e.contains("packet numerics only"), "{e}");
    let e = err("pixel_samples=1,2;bogus_key=3", "pixel_samples");
    assert!(e.contains("bogus_key"), "{e}");
    // Nothing was rendered: no reference was written.
    assert!(!out.join("reference.exr").exists());
    for bad in ["4", "0,4", "4,x", ""] {
        let e = accuracy::parse_spp_list(bad).expect_err(bad);
        assert!(format!("{e}").contains("--pt-spp"), "{bad}: {e}");
    }
    assert_eq!(accuracy::parse_spp_list("1,16").unwrap(), [1, 16]);
}
