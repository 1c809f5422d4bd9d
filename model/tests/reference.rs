//! Tests of the converged-reference path tracer (`pm_model::reference`) and of the image output
//! and metrics (`pm_model::image_io`).

use std::path::{Path, PathBuf};

use pm_model::image_io::{
    max_value, psnr, read_exr, relative_rmse, rmse, write_exr, write_png, Image, ImageError,
};
use pm_model::reference::render_reference;
use pm_model::scene::{self, Scene};

const LE: [f32; 3] = [18.387, 13.9873, 6.75357];

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

fn load(name: &str) -> Scene {
    let p = scenes_dir().join(name);
    scene::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

fn cornell_text() -> String {
    std::fs::read_to_string(scenes_dir().join("cornell_box.toml")).unwrap()
}

fn parse(text: &str, name: &str) -> Scene {
    let origin = scenes_dir().join(name);
    scene::parse(text, &origin.display().to_string()).unwrap_or_else(|e| panic!("{e}"))
}

/// The Cornell box with its camera replaced.
fn cornell_with_camera(camera: &str, text: &str) -> Scene {
    let start = text.find("[camera]").unwrap();
    let end = text.find("[[materials]]").unwrap();
    let t = format!("{}{camera}\n{}", &text[..start], &text[end..]);
    parse(&t, "cornell_test.toml")
}

/// Camera inside the Cornell box looking straight up at the light, which fills the image.
const UP_CAMERA: &str = r#"[camera]
position = [0.0, 0.0, 0.01]
look_at = [0.0, 1.0, 0.01]
up = [0.0, 0.0, -1.0]
fov = 15.0
width = 32
height = 32
"#;

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("pm_reference_{}_{name}", std::process::id()))
}

fn mean(img: &Image, xs: std::ops::Range<u32>, ys: std::ops::Range<u32>) -> [f64; 3] {
    let mut s = [0.0; 3];
    let mut n = 0.0;
    for y in ys {
        for x in xs.clone() {
            let p = img.get(x, y);
            for c in 0..3 {
                s[c] += f64::from(p[c]);
            }
            n += 1.0;
        }
    }
    s.map(|v| v / n)
}

// ---------------------------------------------------------------------------------------------
// image_io

#[test]
fn exr_round_trip_is_exact() {
    let mut img = Image::new(7, 5);
    let mut x = 0x1234_5678u32;
    for p in img.pixels.iter_mut() {
        for c in p.iter_mut() {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            // Random finite f32 bit patterns of both signs and all magnitudes.
            let v = f32::from_bits(x);
            *c = if v.is_finite() { v } else { 1.0 };
        }
    }
    img.set(0, 0, [0.0, 1.0e-40, 65504.5]);
    img.set(6, 4, [LE[0], LE[1], LE[2]]);
    let path = temp("round_trip.exr");
    write_exr(&img, &path).unwrap();
    let back = read_exr(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!((back.width, back.height), (7, 5));
    for (a, b) in img.pixels.iter().zip(&back.pixels) {
        for c in 0..3 {
            assert_eq!(a[c].to_bits(), b[c].to_bits());
        }
    }
}

#[test]
fn png_has_srgb_bytes() {
    let mut img = Image::new(3, 2);
    img.set(0, 0, [0.5, 0.0, 1.0]);
    img.set(1, 0, [0.18, 2.0, -1.0]);
    img.set(2, 0, [0.001, 0.0031308, 0.04]);
    img.set(0, 1, [f32::NAN, f32::INFINITY, 0.25]);
    let path = temp("bytes.png");
    write_png(&img, &path).unwrap();
    let png = image::open(&path).unwrap().into_rgb8();
    std::fs::remove_file(&path).ok();
    assert_eq!(png.dimensions(), (3, 2));
    assert_eq!(png.get_pixel(0, 0).0, [188, 0, 255]);
    assert_eq!(png.get_pixel(1, 0).0, [118, 255, 0]);
    // 12.92 * 0.001 * 255 = 3.29; 0.0031308 -> 0.04045 * 255 = 10.3; 0.04 -> 0.2214 * 255 = 56.5
    assert_eq!(png.get_pixel(2, 0).0, [3, 10, 56]);
    assert_eq!(png.get_pixel(0, 1).0, [0, 255, 137]);
    assert_eq!(png.get_pixel(1, 1).0, [0, 0, 0]);
}

#[test]
fn io_errors_name_the_path() {
    let missing = temp("does_not_exist.exr");
    let e = read_exr(&missing).unwrap_err();
    assert!(e.to_string().contains("does_not_exist.exr"), "{e}");
    let bad = temp("no_such_dir").join("x.png");
    let e = write_png(&Image::new(1, 1), &bad).unwrap_err();
    assert!(matches!(e, ImageError::File { .. }));
    assert!(e.to_string().contains("x.png"), "{e}");
    // A PNG is not an EXR.
    let png = temp("not_exr.png");
    write_png(&Image::new(2, 2), &png).unwrap();
    let e = read_exr(&png).unwrap_err();
    std::fs::remove_file(&png).ok();
    assert!(e.to_string().contains("not_exr.png"), "{e}");
}

#[test]
fn metrics_on_known_images() {
    let b = Image::from_pixels(2, 1, vec![[1.0, 2.0, 3.0], [2.0, 2.0, 2.0]]).unwrap();
    let mut a = b.clone();
    assert_eq!(rmse(&a, &b).unwrap(), 0.0);
    assert_eq!(psnr(&a, &b, 3.0).unwrap(), f64::INFINITY);
    // One channel off by 1.2: mse = 1.44 / 6 = 0.24.
    a.set(1, 0, [2.0, 3.2, 2.0]);
    let e = rmse(&a, &b).unwrap();
    assert!((e - 0.24f64.sqrt()).abs() < 1e-6, "{e}");
    // mean(b) = 2.
    let r = relative_rmse(&a, &b).unwrap();
    assert!((r - 0.24f64.sqrt() / 2.0).abs() < 1e-6, "{r}");
    let peak = f64::from(max_value(&b));
    assert_eq!(peak, 3.0);
    let p = psnr(&a, &b, peak).unwrap();
    assert!((p - 10.0 * (9.0f64 / 0.24).log10()).abs() < 1e-4, "{p}");
    // Errors, not panics.
    let c = Image::new(1, 2);
    assert!(matches!(rmse(&a, &c), Err(ImageError::SizeMismatch { .. })));
    assert!(relative_rmse(&a, &Image::new(2, 1)).is_err());
    assert!(psnr(&a, &b, 0.0).is_err());
    assert!(rmse(&Image::new(0, 0), &Image::new(0, 0)).is_err());
}

// ---------------------------------------------------------------------------------------------
// reference renderer

#[test]
fn bit_identical_for_any_thread_count() {
    let s = load("tiny.toml");
    let render = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| render_reference(&s, 16, 7, None))
    };
    let one = render(1);
    let two = render(2);
    assert!(one.is_finite());
    assert!(one.pixels.iter().flatten().any(|&c| c > 0.0));
    for (a, b) in one.pixels.iter().zip(&two.pixels) {
        for c in 0..3 {
            assert_eq!(a[c].to_bits(), b[c].to_bits());
        }
    }
    // Another seed gives another image; progress reports every sample.
    let done = std::sync::atomic::AtomicU64::new(0);
    let report = |d: u64, t: u64| {
        assert_eq!(t, 16 * 16 * 4);
        done.fetch_max(d, std::sync::atomic::Ordering::Relaxed);
    };
    let other = render_reference(&s, 4, 8, Some(&report));
    assert_eq!(done.into_inner(), 16 * 16 * 4);
    assert_ne!(other, one);
}

#[test]
fn looking_at_the_light_gives_its_radiance() {
    let s = cornell_with_camera(UP_CAMERA, &cornell_text());
    let img = render_reference(&s, 64, 1, None);
    // Emission plus what the light's white surface reflects from the room: at least Le, and
    // only a few per cent more.
    for p in &img.pixels {
        for c in 0..3 {
            assert!(p[c] >= LE[c] && p[c] < 1.06 * LE[c], "{p:?}");
        }
    }
}

#[test]
fn zero_reflectance_renders_direct_emission_only() {
    let text = cornell_text()
        .replace("[0.885809, 0.698859, 0.666422]", "[0.0, 0.0, 0.0]")
        .replace("[0.570068, 0.0430135, 0.0443706]", "[0.0, 0.0, 0.0]")
        .replace("[0.105421, 0.37798, 0.076425]", "[0.0, 0.0, 0.0]");
    assert_eq!(text.matches("[0.0, 0.0, 0.0]").count(), 4); // and look_at
                                                            // Looking up at the light: exactly its radiance everywhere.
    let up = render_reference(&cornell_with_camera(UP_CAMERA, &text), 16, 2, None);
    assert!(up.pixels.iter().all(|p| *p == LE), "{:?}", up.pixels[0]);
    // The usual view: light pixels exactly Le, the rest exactly 0, edge pixels the fraction
    // k / spp of Le covered by the light.
    let spp = 16;
    let cam = "[camera]\nposition = [0.0, 0.0, 3.9]\nlook_at = [0.0, 0.0, 0.0]\nfov = 39.3077\n\
               width = 64\nheight = 64\n";
    let img = render_reference(&cornell_with_camera(cam, &text), spp, 3, None);
    let (mut lit, mut dark, mut edge) = (0, 0, 0);
    for p in &img.pixels {
        if *p == [0.0; 3] {
            dark += 1;
        } else if *p == LE {
            lit += 1;
        } else {
            let k = (f64::from(p[0]) / f64::from(LE[0]) * f64::from(spp)).round();
            assert!(k >= 1.0 && k < f64::from(spp), "{p:?}");
            for c in 0..3 {
                let want = f64::from(LE[c]) * k / f64::from(spp);
                assert!((f64::from(p[c]) - want).abs() < 1e-5 * want, "{p:?} k {k}");
            }
            edge += 1;
        }
    }
    assert!(lit >= 8 && dark > 3900 && edge > 0, "{lit} {dark} {edge}");
}

/// A floor under a square light that is not geometry (invisible, casts no shadow): the
/// radiance of the floor point below the light's centre is `rho * Le * F`, with `F` the
/// differential form factor of the point to the parallel square (closed form).
fn floor_scene(material: &str, fov: f64) -> Scene {
    let text = format!(
        r#"
[camera]
position = [0.0, 3.0, 0.0]
look_at = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov = {fov}
width = 1
height = 1

[[materials]]
name = "m"
{material}

[[geometry]]
type = "quad"
material = "m"
corners = [[-10.0, 0.0, 10.0], [10.0, 0.0, 10.0], [10.0, 0.0, -10.0], [-10.0, 0.0, -10.0]]

[[lights]]
corners = [[-0.5, 1.0, -0.5], [0.5, 1.0, -0.5], [0.5, 1.0, 0.5], [-0.5, 1.0, 0.5]]
normal = [0.0, -1.0, 0.0]
radiance = [1.0, 2.0, 4.0]
"#
    );
    parse(&text, "floor.toml")
}

#[test]
fn direct_light_on_a_floor_matches_the_form_factor() {
    let rho = [0.5, 0.25, 0.8];
    let s = floor_scene("type = \"lambertian\"\nreflectance = [0.5, 0.25, 0.8]", 0.5);
    let img = render_reference(&s, 100_000, 4, None);
    // Corner-aligned a x b rectangle at height h: F = 1/(2 pi) [A/sqrt(1+A^2) atan(B/sqrt(1+A^2))
    // + B/sqrt(1+B^2) atan(A/sqrt(1+B^2))], A = a/h, B = b/h; four such corners.
    let a: f64 = 0.5;
    let k = (1.0 + a * a).sqrt();
    let f = 4.0 / (2.0 * std::f64::consts::PI) * 2.0 * (a / k) * (a / k).atan();
    let le = [1.0, 2.0, 4.0];
    let p = img.get(0, 0);
    for c in 0..3 {
        let want = rho[c] * le[c] * f;
        let got = f64::from(p[c]);
        assert!(
            (got - want).abs() < 0.005 * want,
            "channel {c}: {got} vs {want}"
        );
    }
}

#[test]
fn mirror_shows_the_light_times_its_reflectance() {
    let s = floor_scene("type = \"mirror\"\nreflectance = [0.5, 0.25, 1.0]", 0.5);
    // The eye ray passes the light from its back (no emission), the mirror sends it up into
    // the light's emitting side.
    let img = render_reference(&s, 8, 5, None);
    let p = img.get(0, 0);
    for (c, want) in [0.5f32, 0.5, 4.0].into_iter().enumerate() {
        assert!((p[c] - want).abs() < 1e-6 * want, "{p:?}");
    }
}

#[test]
fn glass_floor_transmits_and_reflects() {
    // A glass half-space seen from above: the eye ray refracts into the glass (lost, nothing
    // below) or reflects into the light with the Fresnel probability of normal incidence 0.04.
    let s = floor_scene("type = \"dielectric\"\nior = 1.5", 0.5);
    let img = render_reference(&s, 40_000, 6, None);
    let p = img.get(0, 0);
    for (c, le) in [1.0f64, 2.0, 4.0].into_iter().enumerate() {
        let want = 0.04 * le;
        let got = f64::from(p[c]);
        assert!((got - want).abs() < 0.1 * want, "{p:?}");
    }
}

#[test]
fn radiance_grows_with_reflectance() {
    let text = cornell_text();
    let scaled = |s: f64| {
        let mut t = text.clone();
        for rho in [
            [0.885809, 0.698859, 0.666422],
            [0.570068, 0.0430135, 0.0443706],
            [0.105421, 0.37798, 0.076425],
        ] {
            let from = format!("[{}, {}, {}]", rho[0], rho[1], rho[2]);
            let to = format!("[{}, {}, {}]", rho[0] * s, rho[1] * s, rho[2] * s);
            assert!(t.contains(&from));
            t = t.replace(&from, &to);
        }
        let cam = "[camera]\nposition = [0.0, 0.0, 3.9]\nlook_at = [0.0, 0.0, 0.0]\n\
                   fov = 39.3077\nwidth = 16\nheight = 16\n";
        let img = render_reference(&cornell_with_camera(cam, &t), 32, 9, None);
        assert!(img.is_finite());
        // Mean of the lower part of the image (the light is in rows 4 and 5).
        let m = mean(&img, 0..16, 6..16);
        m[0] + m[1] + m[2]
    };
    let means: Vec<f64> = [0.25, 0.5, 0.75, 1.0].into_iter().map(scaled).collect();
    for w in means.windows(2) {
        // Direct light alone scales linearly (ratio >= the reflectance ratio).
        assert!(w[1] > w[0] * 1.2, "{means:?}");
    }
}

#[test]
fn cornell_box_image_is_plausible() {
    let text = cornell_text().replace("width = 256\nheight = 256", "width = 64\nheight = 64");
    let s = parse(&text, "cornell_64.toml");
    assert_eq!(s.camera().width, 64);
    let t = std::time::Instant::now();
    let img = render_reference(&s, 64, s.run().render_seed, None);
    eprintln!(
        "cornell 64x64 at 64 spp: {:.2} s",
        t.elapsed().as_secs_f64()
    );
    assert!(img.is_finite());
    assert!(img.pixels.iter().flatten().all(|&c| c >= 0.0));
    // Red wall on the left, green on the right (mid-height).
    let red = mean(&img, 3..10, 26..38);
    let green = mean(&img, 54..61, 26..38);
    assert!(
        red[0] > 2.0 * red[1] && red[0] > green[0],
        "{red:?} {green:?}"
    );
    assert!(
        green[1] > 2.0 * green[0] && green[1] > red[1],
        "{red:?} {green:?}"
    );
    // The light (rows 8-10, columns 27-37) at least its radiance.
    let light = mean(&img, 29..35, 9..10);
    for c in 0..3 {
        assert!(light[c] >= f64::from(LE[c]) && light[c] < 1.06 * f64::from(LE[c]));
    }
    // The ceiling just in front of the light is lit (indirectly) but far dimmer than the light;
    // the floor below the light is brighter than the ceiling.
    let ceiling = mean(&img, 28..36, 3..6);
    let floor = mean(&img, 28..36, 56..60);
    assert!(
        ceiling[0] > 0.05 && ceiling[0] < 0.2 * f64::from(LE[0]),
        "{ceiling:?}"
    );
    assert!(floor[0] > ceiling[0], "{floor:?} {ceiling:?}");
    if std::env::var_os("PM_REFERENCE_PNG").is_some() {
        write_png(&img, &temp("cornell64.png")).unwrap();
    }
}

/// An integrating sphere: inside a Lambertian sphere of reflectance `rho` and area `A` the
/// irradiance due to light reflected at least once is uniform, `E = rho * Phi / (A (1 - rho))`
/// for emitted power `Phi`. A small one-sided light at the centre (not geometry) emits
/// downwards, so the upper half receives no direct light and, seen from the centre, has the
/// uniform radiance `rho / pi * E = rho^2 * Le * A_light / (4 pi R^2 (1 - rho))`: a closed-form
/// check of the whole multi-bounce estimator with Russian roulette.
#[test]
fn integrating_sphere_matches_the_closed_form() {
    let text = r#"
[camera]
position = [0.0, 0.0, 0.0]
look_at = [0.0, 1.0, 0.0]
up = [0.0, 0.0, -1.0]
fov = 60.0
width = 8
height = 8

[[materials]]
name = "wall"
type = "lambertian"
reflectance = [0.7, 0.5, 0.3]

[[geometry]]
type = "sphere"
material = "wall"
centre = [0.0, 0.0, 0.0]
radius = 1.0

[[lights]]
corners = [[-0.1, -0.01, -0.1], [0.1, -0.01, -0.1], [0.1, -0.01, 0.1], [-0.1, -0.01, 0.1]]
normal = [0.0, -1.0, 0.0]
radiance = [50.0, 50.0, 50.0]
"#;
    let s = parse(text, "sphere.toml");
    let img = render_reference(&s, 4000, 10, None);
    let m = mean(&img, 0..8, 0..8);
    let a_light = 0.04;
    for (c, rho) in [0.7f64, 0.5, 0.3].into_iter().enumerate() {
        let want = rho * rho * 50.0 * a_light / (4.0 * std::f64::consts::PI * (1.0 - rho));
        assert!(
            (m[c] - want).abs() < 0.01 * want,
            "channel {c}: {} vs {want}",
            m[c]
        );
    }
}

/// Renders the converged 256 x 256 Cornell-box reference and reports its speed (ignored: run
/// with `cargo test --release -p pm-model --test reference -- --ignored --nocapture`).
/// `PM_REFERENCE_SPP` sets the samples per pixel (default 1024), `PM_REFERENCE_OUT` a path
/// prefix to write `<prefix>.exr` and `<prefix>.png` to; `PM_REFERENCE_NOISE` (any value) also
/// renders a second image with the next seed and prints the noise (relative RMSE) of one image.
#[test]
#[ignore]
fn converged_cornell_reference() {
    let s = load("cornell_box.toml");
    let spp: u32 = std::env::var("PM_REFERENCE_SPP")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1024);
    let t = std::time::Instant::now();
    let img = render_reference(&s, spp, s.run().render_seed, None);
    let secs = t.elapsed().as_secs_f64();
    let samples = f64::from(img.width) * f64::from(img.height) * f64::from(spp);
    eprintln!(
        "cornell {}x{} at {spp} spp: {secs:.1} s, {:.0} samples/s on {} threads",
        img.width,
        img.height,
        samples / secs,
        rayon::current_num_threads()
    );
    assert!(img.is_finite());
    if std::env::var_os("PM_REFERENCE_NOISE").is_some() {
        // A second, independent image: the relative RMSE of the difference over sqrt(2) is the
        // noise of one image.
        let other = render_reference(&s, spp, s.run().render_seed + 1, None);
        let noise = relative_rmse(&other, &img).unwrap() / std::f64::consts::SQRT_2;
        eprintln!("noise of one image at {spp} spp: relative RMSE {noise:.4}");
    }
    if let Some(prefix) = std::env::var_os("PM_REFERENCE_OUT") {
        let prefix = PathBuf::from(prefix);
        write_exr(&img, &prefix.with_extension("exr")).unwrap();
        write_png(&img, &prefix.with_extension("png")).unwrap();
    }
}
