//! The photon-mapping render path (seed section 7.3, `model/src/render/`): packet numerics
//! against f64, determinism across thread counts, and the places where the method or the
//! 16-bit formats break down.

use pm_model::image_io::{psnr, Image};
use pm_model::render::driver::{run, Quiet};
use pm_model::render::Numerics;
use pm_model::scene::{self, Scene};
use std::path::Path;

fn scene_text(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenes")
            .join(name),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A scene file with its `[run]` keys replaced (or appended to `[run]`).
fn with_run(text: &str, keys: &[(&str, &str)]) -> Scene {
    let mut out = String::new();
    let mut in_run = false;
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            in_run = t.starts_with("[run]");
        }
        if in_run
            && keys
                .iter()
                .any(|(k, _)| t.starts_with(&format!("{k} ")) || t.starts_with(&format!("{k}=")))
        {
            continue;
        }
        out.push_str(line);
        out.push('\n');
        if t.starts_with("[run]") {
            for (k, v) in keys {
                out.push_str(&format!("{k} = {v}\n"));
            }
        }
    }
    // Parse as if it were a file in scenes/, so relative OBJ paths resolve.
    let origin = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/test.toml");
    scene::parse(&out, &origin.to_string_lossy()).unwrap_or_else(|e| panic!("{e}"))
}

fn small_cornell() -> Scene {
    let mut s = with_run(
        &scene_text("cornell_box.toml"),
        &[("global_photons", "50000"), ("final_gather_rays", "16")],
    );
    s.set_image_size(32, 32);
    s
}

fn render(s: &Scene, n: Numerics) -> Image {
    let (img, figs) = run(s, n, None, &Quiet).unwrap_or_else(|e| panic!("{e}"));
    assert!(img.is_finite(), "non-finite pixels");
    assert_eq!(
        figs.render.pixels,
        u64::from(s.camera().width * s.camera().height)
    );
    img
}

/// The bound docs/render.md states for the Cornell box: the packet formats change the image
/// by far less than the method's own noise. It holds where the two modes take the same
/// decisions: without irradiance caching and importance sampling, whose discrete choices (a
/// record used or not, a table cell picked) turn a last-bit difference into a different
/// sample. Measured 96.62 dB (deterministic); the margin of 1.6 dB (20 % more RMS error) is
/// for legitimate changes of sampling; a datapath error of one binary16 rounding per result
/// costs about 30 dB (docs/formats.md, "Datapath error bounds", bounds each function).
const PACKET_VS_F64_MIN_PSNR_DB: f64 = 95.0;

#[test]
fn packet_numerics_stay_close_to_f64_on_the_cornell_box() {
    let s = with_run(
        &scene_text("cornell_box.toml"),
        &[
            ("global_photons", "50000"),
            ("final_gather_rays", "16"),
            ("irradiance_cache", "false"),
            ("importance_sampling", "false"),
        ],
    );
    let mut s = s;
    s.set_image_size(32, 32);
    let a = render(&s, Numerics::Packet);
    let b = render(&s, Numerics::F64);
    let peak = b.pixels.iter().flatten().fold(0f32, |m, &v| m.max(v)) as f64;
    let p = psnr(&a, &b, peak).unwrap();
    println!("Cornell box 32x32: PSNR(packet, f64) = {p:.2} dB (peak {peak:.3})");
    assert!(p > PACKET_VS_F64_MIN_PSNR_DB, "{p} dB");
    assert_ne!(a.pixels, b.pixels, "the two modes must really differ");
}

/// With the controller's algorithms on, packet and f64 numerics take different discrete
/// decisions at a few pixels, so they differ like two renders with different seeds, never
/// more: the formats add no error of their own beyond the method's noise.
#[test]
fn with_caching_and_importance_sampling_packet_differs_from_f64_only_by_noise() {
    let s = small_cornell();
    let a = render(&s, Numerics::Packet);
    let b = render(&s, Numerics::F64);
    let mut s2 = with_run(
        &scene_text("cornell_box.toml"),
        &[
            ("global_photons", "50000"),
            ("final_gather_rays", "16"),
            ("render_seed", "77"),
        ],
    );
    s2.set_image_size(32, 32);
    let c = render(&s2, Numerics::Packet);
    let peak = b.pixels.iter().flatten().fold(0f32, |m, &v| m.max(v)) as f64;
    let formats = psnr(&a, &b, peak).unwrap();
    let seeds = psnr(&a, &c, peak).unwrap();
    println!("PSNR(packet, f64) = {formats:.2} dB, PSNR(seed 2, seed 77) = {seeds:.2} dB");
    assert!(
        formats >= seeds,
        "{formats} dB against {seeds} dB between seeds"
    );
}

#[test]
fn same_bits_for_any_thread_count() {
    let s = small_cornell();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| render(&s, Numerics::Packet));
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(|| render(&s, Numerics::Packet));
    assert_eq!(one.pixels, two.pixels);
}

#[test]
fn fewer_photons_than_k() {
    // 20 photons, k = 50: every gather comes back short; the estimate uses the maximum radius.
    // The photons must reach the image (not only the direct light): gathers find some of the
    // 20, never more, and the packet estimate agrees with the f64 one on the mean, which it
    // would not if a short list's radius were taken from a missing k-th entry.
    let s = with_run(
        &scene_text("tiny.toml"),
        &[("global_photons", "20"), ("k", "50")],
    );
    let mut means = Vec::new();
    for n in [Numerics::Packet, Numerics::F64] {
        let (img, figs) = run(&s, n, None, &Quiet).unwrap_or_else(|e| panic!("{e}"));
        let fg = figs.render.final_gather;
        println!("{n:?}: {fg:?}");
        assert!(fg.gathers > 0 && fg.photons_used > 0, "{n:?}: {fg:?}");
        assert!(
            fg.photons_used <= 20 * fg.gathers,
            "{n:?}: more than 20 per gather"
        );
        let mean = img
            .pixels
            .iter()
            .flatten()
            .map(|&v| f64::from(v))
            .sum::<f64>()
            / img.pixels.len() as f64;
        means.push(mean);
    }
    let rel = (means[0] - means[1]).abs() / means[1];
    println!(
        "mean pixel: packet {}, f64 {}, relative {rel:.2e}",
        means[0], means[1]
    );
    assert!(rel < FEWER_THAN_K_MEAN_REL, "{rel}");
}

/// Measured 0.56 % on the tiny scene (the f64 path searches unquantised photons, so its short
/// lists differ a little); a short list's radius taken from a missing entry would change the
/// mean by orders of magnitude.
const FEWER_THAN_K_MEAN_REL: f64 = 0.01;

#[test]
fn empty_caustic_map_and_no_caustic_map() {
    // The caustics scene with no caustic photons builds no caustic map and sends no caustic
    // gathers; the Cornell box (no specular surface) never does.
    let mut s = with_run(
        &scene_text("cornell_caustics.toml"),
        &[("caustic_photons", "0")],
    );
    s.set_image_size(16, 16);
    let (_, figs) = run(&s, Numerics::Packet, None, &Quiet).unwrap();
    assert_eq!(figs.maps.len(), 1);
    assert_eq!(figs.render.caustic.gathers, 0);
    let (_, figs) = run(&small_cornell(), Numerics::Packet, None, &Quiet).unwrap();
    assert!(figs.maps.iter().all(|m| m.name != "caustic"));
    assert_eq!(figs.render.caustic.gathers, 0);
    // The only Table 7.4 requests left are the IS/Ravg ones, one per hit pixel.
    assert_eq!(figs.render.packets_7_4, figs.render.is_ravg.gathers);
    assert_eq!(figs.render.packets_7_4, figs.render.eye_hits);
    assert!(figs.units.iter().all(|u| !u.contains("caustic gathers")));
    assert!(figs
        .units
        .iter()
        .any(|u| u.contains("final-gather gathers")));
}

#[test]
fn caustics_scene_gathers_caustics() {
    let mut s = with_run(
        &scene_text("cornell_caustics.toml"),
        &[
            ("global_photons", "20000"),
            ("caustic_photons", "20000"),
            ("final_gather_rays", "8"),
        ],
    );
    s.set_image_size(24, 24);
    let (img, figs) = run(&s, Numerics::Packet, None, &Quiet).unwrap();
    assert!(img.is_finite());
    assert!(figs
        .maps
        .iter()
        .any(|m| m.name == "caustic" && m.photons > 0));
    assert_eq!(figs.render.caustic.gathers, figs.render.eye_hits);
    assert!(
        figs.render.rays.specular > 0,
        "eye paths through the spheres"
    );
}

#[test]
fn lights_too_bright_for_fp16_saturate() {
    // Radiance 1e6: binary16 overflows at 65520. Packet fields saturate at 65504, so the image
    // stays finite (clipped), while f64 keeps the true values.
    let text = scene_text("tiny.toml");
    let re = regex_free_replace_radiance(&text, "[1.0e6, 1.0e6, 1.0e6]");
    let s = with_run(&re, &[]);
    let p = render(&s, Numerics::Packet);
    let f = render(&s, Numerics::F64);
    let pmax = p.pixels.iter().flatten().fold(0f32, |m, &v| m.max(v));
    let fmax = f.pixels.iter().flatten().fold(0f32, |m, &v| m.max(v));
    let saturated = p.pixels.iter().flatten().filter(|&&v| v == 65504.0).count();
    println!("bright light: packet max {pmax}, f64 max {fmax}, {saturated} channels at 65504");
    assert!(fmax > 65504.0);
    // The packet image clips at binary16's largest finite value, exactly.
    assert_eq!(pmax, 65504.0);
    assert!(saturated > 0);
}

#[test]
fn lights_too_dim_for_fp16_underflow_to_subnormals_and_zero() {
    // binary16's normals end at 6.1e-5 and its subnormals at 6e-8 (steps of 6e-8). At radiance
    // 1e-3 the pixels (around 1e-4) stay normal: the packet image matches f64 closely. At 1e-6
    // they (around 1e-7) fall into the subnormal range and round to a few steps of 6e-8: energy
    // is lost, but not all of it (no flush to zero), and nothing goes negative or NaN.
    let text = scene_text("tiny.toml");
    let sum = |i: &Image| {
        i.pixels
            .iter()
            .flatten()
            .map(|&v| f64::from(v))
            .sum::<f64>()
    };
    let mut rel = Vec::new();
    for radiance in ["[1.0e-3, 1.0e-3, 1.0e-3]", "[1.0e-6, 1.0e-6, 1.0e-6]"] {
        let s = with_run(&regex_free_replace_radiance(&text, radiance), &[]);
        let p = render(&s, Numerics::Packet);
        let f = render(&s, Numerics::F64);
        assert!(p.pixels.iter().flatten().all(|&v| v >= 0.0));
        let r = (sum(&p) - sum(&f)) / sum(&f);
        println!(
            "radiance {radiance}: packet sum {}, f64 sum {}, relative {r:.4}",
            sum(&p),
            sum(&f)
        );
        assert!(sum(&p) > 0.0, "subnormals are kept, not flushed to zero");
        rel.push(r);
    }
    // Measured -0.13 % in the normal range and -67.2 % deep in the subnormals. In the normal
    // range each fp16 result is rounded once or twice (up to 2^-11 each, averaging out); since
    // the controller's hardware datapath (controller/datapath.rs) decides the packet render's
    // irradiance-cache links, record radii and final-gather directions on quantized codes, the
    // packet image also gathers along slightly different rays than the f64 one (it was -0.04 %
    // before that datapath).
    assert!(rel[0].abs() < 0.002, "normal range: {}", rel[0]);
    assert!(
        (-0.75..-0.6).contains(&rel[1]),
        "deep in the subnormals energy is lost: {}",
        rel[1]
    );
}

fn regex_free_replace_radiance(text: &str, value: &str) -> String {
    text.lines()
        .map(|l| {
            if l.trim_start().starts_with("radiance") {
                format!("radiance = {value}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn huge_scene_warns_about_the_position_step() {
    // Scale the tiny room by 1e5: a 16-bit step becomes about 3 scene units, coarser than the
    // scene's features; the loader warns and names the step.
    let text = scene_text("tiny.toml");
    let scaled: String = text
        .lines()
        .map(|l| {
            let t = l.trim_start();
            let scaled = ["corners", "position", "centre", "radius", "max_radius"];
            if scaled.iter().any(|k| t.starts_with(k)) {
                scale_numbers(l, 1e5)
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let origin = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/huge.toml");
    match scene::parse(&scaled, &origin.to_string_lossy()) {
        Ok(s) => {
            let w = s.warnings().join("\n");
            println!("{w}");
            assert!(w.contains("step"), "warning names the step: {w}");
        }
        Err(e) => panic!("{e}"),
    }
}

fn scale_numbers(line: &str, k: f64) -> String {
    let (key, rest) = line.split_once('=').unwrap_or((line, ""));
    let mut out = String::from(key);
    out.push('=');
    let mut num = String::new();
    let flush = |num: &mut String, out: &mut String| {
        if !num.is_empty() {
            let v: f64 = num.parse().unwrap_or(0.0);
            out.push_str(&format!("{:?}", v * k));
            num.clear();
        }
    };
    for c in rest.chars() {
        if c.is_ascii_digit() || c == '.' || c == '-' || c == 'e' || c == '+' {
            num.push(c);
        } else {
            flush(&mut num, &mut out);
            out.push(c);
        }
    }
    flush(&mut num, &mut out);
    out
}

mod gatherer_edges {
    use super::*;
    use pm_model::gatherer::functional::{GatherStats, ImageMap, RadianceSource};
    use pm_model::packet::{decode, encode, PixelOffset};
    use pm_model::photon_map::knn::{gather, NormalCheck, Query};
    use pm_model::photon_map::trace::{trace_photons, TraceOptions};
    use pm_model::photon_map::MapView;
    use pm_model::ray_caster::trace::RayCaster;
    use pm_model::sampling::{Domain, Stream};

    fn cornell() -> (Scene, Vec<u8>) {
        let s = with_run(
            &scene_text("cornell_box.toml"),
            &[("global_photons", "100000")],
        );
        let m = trace_photons(&s, &TraceOptions::from_run(s.run())).unwrap();
        let img = m.global.to_image();
        (s, img)
    }

    /// At the room's corner (floor, back and red wall meet, all on the position frame's
    /// faces) the normal checks keep only floor photons: every accepted photon lies within the
    /// disc of the floor's plane and arrived from above. Without them the walls' photons mix in.
    #[test]
    fn corner_gathers_keep_to_their_surface() {
        let (_, img) = cornell();
        let view = MapView::parse(&img).unwrap();
        let frame = view.frame();
        let x = glam::DVec3::new(-0.999, -1.0, -0.999);
        let q = frame.quantize(x).unwrap();
        assert_eq!((q.x, q.z), (33, 33), "near the frame's faces");
        let steps = (0.1 / frame.step()).ceil() as u32;
        let with = gather(&view, &Query::new(q, glam::Vec3::Y, 50, steps).unwrap()).unwrap();
        let without = gather(
            &view,
            &Query {
                check: NormalCheck::NONE,
                ..Query::new(q, glam::Vec3::Y, 50, steps).unwrap()
            },
        )
        .unwrap();
        let floor_y = frame.quantize(glam::DVec3::new(0.0, -1.0, 0.0)).unwrap().y;
        let disc = u32::from(NormalCheck::DEFAULT_DISC_Q8) * steps / 256;
        assert!(!with.neighbours.is_empty());
        for nb in &with.neighbours {
            let dy = (i64::from(nb.photon.pos().y) - i64::from(floor_y)).unsigned_abs();
            assert!(dy <= u64::from(disc), "photon {dy} steps off the floor");
            assert!(nb.photon.dir().decode().y < 0.0, "arrived from above");
        }
        let off_floor = without
            .neighbours
            .iter()
            .filter(|nb| nb.photon.pos().y.abs_diff(floor_y) > 64)
            .count();
        println!(
            "corner: {} photons with checks, {off_floor} wall photons without",
            with.neighbours.len()
        );
        assert!(
            off_floor > 0,
            "without the checks the walls' photons mix in"
        );
    }

    /// Final-gather rays that graze their surface (cos theta down to 1e-9) neither hit their
    /// own surface nor produce non-finite radiance.
    #[test]
    fn grazing_final_gather_rays() {
        let (s, img) = cornell();
        let view = MapView::parse(&img).unwrap();
        let map = ImageMap::new(view, 50, 0.1).unwrap();
        let bvh = s.bvh();
        let rc = RayCaster::new(&s, &bvh);
        let frame = s.position_frame();
        // The origin as the render path builds it, then quantised as a Table 7.5 packet does.
        let p = glam::DVec3::new(0.2, -1.0, 0.3);
        let o = pm_model::render::fg_origin(&frame, p, glam::DVec3::Y);
        let x = frame.dequantize(frame.quantize(o).unwrap());
        assert!(x.y > -1.0, "the quantised origin is in front of the floor");
        let mut rng = Stream::new(1, Domain::Pixel, 0);
        let mut counts = Default::default();
        let mut stats = GatherStats::default();
        let mut hits = 0;
        for (i, eps) in [1e-2, 1e-4, 1e-6, 1e-9, 0.0].into_iter().enumerate() {
            let a = i as f64 * 1.3;
            let d = glam::DVec3::new(a.cos(), eps, a.sin()).normalize();
            let t_min = 4.0 * frame.step() + pm_model::ray_caster::trace::RAY_EPSILON;
            let fg = rc.final_gather(x, d, t_min, &mut rng, &mut counts);
            if let Some(y) = fg.hit {
                assert!(
                    y.x.y > -1.0 + 1e-6 || (y.x - x).length() > 0.5,
                    "hit its own floor at {:?}",
                    y.x
                );
                let l = map.radiance(y.x, y.n, y.f_d, &mut stats);
                assert!(l.is_finite() && l.min_element() >= 0.0, "{l}");
                hits += 1;
            }
        }
        println!("grazing rays: {hits} of 5 hit");
        assert!(
            hits >= 3,
            "the grazing rays must hit something to test it: {hits}"
        );
    }

    /// The importance-sampling/Ravg request kind answers with an energy table of C_J cells
    /// and the nearest Ravg; the result crosses its Table 7.6 packet unchanged.
    #[test]
    fn is_ravg_requests_answer_tables_and_ravg() {
        let (s, img) = cornell();
        let view = MapView::parse(&img).unwrap();
        let frame = view.frame();
        let map = ImageMap::new(view, 50, 0.1).unwrap();
        let params = s.run().energy_table;
        let mut stats = GatherStats::default();
        let q = frame.quantize(glam::DVec3::new(0.0, -1.0, 0.0)).unwrap();
        let ofs = PixelOffset::new(3, 9).unwrap();
        let n = pm_model::num::QDir::encode(glam::DVec3::Y).unwrap();
        let r = map.is_ravg(true, ofs, q, n, &params, &mut stats);
        assert_eq!(r.p_li.len(), params.c_j());
        let total: f32 = r.p_li.iter().map(|c| c.to_f32()).sum();
        assert!(total > 0.0, "light arrives at the floor");
        assert!(
            r.r_avg.to_f64() > 0.0 && r.r_avg.to_f64() < 2.0,
            "Ravg {}",
            r.r_avg
        );
        let back: pm_model::gatherer::packets::IsRavgResult =
            decode(&encode(&r, &params).unwrap(), &params).unwrap();
        assert_eq!(back, r);
        assert_eq!(stats.gathers, 1);
    }
}

/// `--record`: every packet of every tile is written, each line decodes as the packet it
/// names, the counts match the render's transfer counters, and the photon-map image is there.
#[test]
fn recorded_streams_decode_and_add_up() {
    use pm_model::packet::Family;
    use pm_model::render::streams::{from_hex, Line, Manifest};
    let mut s = with_run(
        &scene_text("cornell_caustics.toml"),
        &[
            ("global_photons", "5000"),
            ("caustic_photons", "5000"),
            ("final_gather_rays", "4"),
        ],
    );
    s.set_image_size(20, 18);
    let dir = std::env::temp_dir().join(format!("pmsim-streams-{}", std::process::id()));
    let (_, figs) = run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap();
    let params = s.run().energy_table;
    let m: Manifest =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m.tiles, figs.render.tiles as u32);
    let mut counts = std::collections::BTreeMap::new();
    for (name, _, width) in &m.streams {
        let text = std::fs::read_to_string(dir.join(format!("{name}.jsonl"))).unwrap();
        for l in text.lines() {
            let line: Line = serde_json::from_str(l).unwrap();
            assert_eq!(line.width, *width);
            let bits = from_hex(&line.hex, line.width).unwrap();
            let ok = match name.as_str() {
                "ctrl_to_pg" => {
                    pm_model::controller::packets::GatherRequest::decode(&bits, &params)
                        .map(|_| ())
                        .map_err(|e| e.to_string())
                }
                "pg_to_ctrl" => pm_model::gatherer::packets::GatherResult::decode(&bits, &params)
                    .map(|_| ())
                    .map_err(|e| e.to_string()),
                _ => pm_model::catalog::validate(&params, &line.packet, &bits)
                    .map_err(|e| e.to_string()),
            };
            assert!(ok.is_ok(), "{name}: {l}: {ok:?}");
            *counts.entry(name.clone()).or_insert(0u64) += 1;
        }
    }
    let r = &figs.render;
    assert_eq!(counts["rc_to_ctrl"], r.packets_7_2);
    assert_eq!(counts["ctrl_to_rc"], r.packets_7_5);
    assert_eq!(counts["rc_to_pg"], r.packets_7_3);
    assert_eq!(counts["ctrl_to_pg"], r.packets_7_4);
    assert_eq!(counts["pg_to_ctrl"], r.packets_7_6);
    assert!(r.packets_7_4 > 0, "caustic requests recorded");
    let img = std::fs::read(dir.join("global.pmkd")).unwrap();
    assert!(pm_model::photon_map::MapView::parse(&img).is_ok());
    assert!(dir.join("caustic.pmkd").exists());
    let _ = std::fs::remove_dir_all(&dir);
    // Recording needs packets.
    assert!(run(&s, Numerics::F64, Some(&dir), &Quiet).is_err());
}

/// Pixels black in `img` (every channel <= 0) whose reference `r` is not (mean above 1 % of
/// the reference's mean): the measure of `pmsim render --compare`'s `black_pixels`.
fn black_where_reference_is_not(img: &Image, r: &Image) -> usize {
    let mean = pm_model::image_io::mean_value(r);
    img.pixels
        .iter()
        .zip(&r.pixels)
        .filter(|(a, b)| {
            a.iter().all(|&v| v <= 0.0)
                && b.iter().map(|&v| f64::from(v)).sum::<f64>() / 3.0 > 0.01 * mean
        })
        .count()
}

/// `eye_samples = 1` without `shadow_strata` is the chapter's one eye ray per pixel, drawn
/// exactly as before the keys existed (the controller RTL's co-simulations depend on it).
#[test]
fn one_eye_sample_is_the_chapter_eye_ray() {
    let base = small_cornell();
    let text = scene_text("cornell_box.toml");
    let mut pinned = with_run(
        &text,
        &[
            ("global_photons", "50000"),
            ("final_gather_rays", "16"),
            ("eye_samples", "1"),
            ("shadow_strata", "false"),
        ],
    );
    pinned.set_image_size(32, 32);
    let a = render(&base, Numerics::Packet);
    let b = render(&pinned, Numerics::Packet);
    assert!(a.pixels == b.pixels, "eye_samples = 1 changed the image");
}

/// Stratified eye samples and shadow rays: the same mean as one sample per pixel (both are
/// unbiased), and a smaller error against a converged path tracing, above all at edges.
#[test]
fn stratified_eye_samples_cut_the_error_and_keep_the_mean() {
    let text = scene_text("cornell_box.toml");
    let scene = |keys: &[(&str, &str)]| {
        let mut k = vec![("global_photons", "50000"), ("final_gather_rays", "16")];
        k.extend_from_slice(keys);
        let mut s = with_run(&text, &k);
        s.set_image_size(32, 32);
        s
    };
    let one = scene(&[]);
    let many = scene(&[("eye_samples", "16"), ("shadow_strata", "true")]);
    let reference = pm_model::reference::render_reference(&one, 1024, 7, None);
    let (a, figs_a) = run(&one, Numerics::Packet, None, &Quiet).unwrap();
    let (b, figs_b) = run(&many, Numerics::Packet, None, &Quiet).unwrap();
    assert!(b.is_finite());
    // 16 eye rays per pixel, still one Table 7.2 packet per pixel.
    assert_eq!(figs_b.render.rays.eye, 16 * figs_a.render.rays.eye);
    assert_eq!(figs_b.render.packets_7_2, figs_a.render.packets_7_2);
    let (ma, mb, mr) = (
        pm_model::image_io::mean_value(&a),
        pm_model::image_io::mean_value(&b),
        pm_model::image_io::mean_value(&reference),
    );
    eprintln!("means: 1 eye sample {ma}, 16 {mb}, reference {mr}");
    assert!((mb / mr - 1.0).abs() < 0.03, "means {mb} and {mr}");
    let ea = pm_model::image_io::relative_rmse(&a, &reference).unwrap();
    let eb = pm_model::image_io::relative_rmse(&b, &reference).unwrap();
    eprintln!("relative RMSE: 1 eye sample {ea:.4}, 16 stratified {eb:.4}");
    assert!(eb < 0.5 * ea, "16 stratified samples: {eb}, one: {ea}");
}

/// Glass (`cornell_caustics`): with several eye samples no pixel is black where the converged
/// path tracing is not, while one eye ray per pixel leaves black pixels (an eye path that the
/// Fresnel choice sends out of the open front of the box carries nothing).
#[test]
fn glass_has_no_black_pixels_where_the_reference_is_not() {
    let text = scene_text("cornell_caustics.toml");
    let scene = |keys: &[(&str, &str)]| {
        let mut k = vec![
            ("global_photons", "20000"),
            ("caustic_photons", "20000"),
            ("final_gather_rays", "8"),
        ];
        k.extend_from_slice(keys);
        let mut s = with_run(&text, &k);
        s.set_image_size(64, 64);
        s
    };
    let one = scene(&[]);
    let many = scene(&[("eye_samples", "16"), ("shadow_strata", "true")]);
    let reference = pm_model::reference::render_reference(&one, 256, 7, None);
    let (a, _) = run(&one, Numerics::Packet, None, &Quiet).unwrap();
    let (b, _) = run(&many, Numerics::Packet, None, &Quiet).unwrap();
    let (na, nb) = (
        black_where_reference_is_not(&a, &reference),
        black_where_reference_is_not(&b, &reference),
    );
    eprintln!("black pixels where the reference is not: 1 eye sample {na}, 16: {nb}");
    assert!(
        na > 0,
        "one eye sample per pixel left no black pixel: the test sees nothing"
    );
    assert_eq!(nb, 0, "16 eye samples left {nb} black pixels");
}
