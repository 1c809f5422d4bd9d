//! The controller's algorithms (section 7.3.3; docs/controller.md): irradiance caching with
//! linked lists, combined importance sampling, direction-binned reordering, and where each
//! method breaks down.

use pm_model::image_io::Image;
use pm_model::render::driver::{run, Quiet, RunFigures};
use pm_model::render::Numerics;
use pm_model::scene::{self, Scene};
use std::path::{Path, PathBuf};

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

/// `name` with `[run]` overrides at `w x h`.
fn scene_with(name: &str, size: u32, set: &[&str]) -> Scene {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let mut s =
        scene::load_with_run_overrides(&scene_path(name), &set).unwrap_or_else(|e| panic!("{e}"));
    s.set_image_size(size, size);
    s
}

fn render(s: &Scene) -> (Image, RunFigures) {
    let (img, figs) = run(s, Numerics::Packet, None, &Quiet).unwrap_or_else(|e| panic!("{e}"));
    assert!(img.is_finite(), "non-finite pixels");
    (img, figs)
}

fn bits(img: &Image) -> Vec<u32> {
    img.pixels.iter().flatten().map(|c| c.to_bits()).collect()
}

/// Small renders; `eps_max = 0.2` (the default is 0.05) so that a 32 x 32 image, whose pixels
/// are large against a record's zone, still interpolates most pixels.
const SMALL: &[&str] = &[
    "global_photons=30000",
    "final_gather_rays=16",
    "eps_max=0.2",
];

/// Reordering changes the order of every tile's final-gather rays but not one bit of the
/// image: results are accumulated exactly and the ray caster keys its random choices by ray.
#[test]
fn reordering_leaves_the_image_bit_identical() {
    let mut imgs = Vec::new();
    for (reorder, bins) in [("\"none\"", 8), ("\"binned\"", 8), ("\"binned\"", 3)] {
        let mut set = SMALL.to_vec();
        let r = format!("reorder={reorder}");
        let b = format!("direction_bins={bins}");
        set.push(&r);
        set.push(&b);
        let (img, figs) = render(&scene_with("cornell_caustics.toml", 32, &set));
        if reorder.contains("binned") {
            assert!(
                figs.reordering.rays_moved > figs.render.rays.final_gather / 2,
                "binning should move most rays: {:?}",
                figs.reordering
            );
        } else {
            assert_eq!(figs.reordering.rays_moved, 0);
        }
        imgs.push(bits(&img));
    }
    assert!(imgs[0] == imgs[1], "binned order changed the image");
    assert!(
        imgs[0] == imgs[2],
        "a different bin count changed the image"
    );
}

/// With the cache on, only records final-gather, every other hit pixel links to records; off,
/// every hit pixel gathers. The counters agree with the packets sent.
#[test]
fn irradiance_cache_replaces_final_gathers_by_links() {
    let n_fg = 16u64;
    let (_, on) = render(&scene_with("cornell_box.toml", 32, SMALL));
    let ic = &on.irradiance_cache;
    assert!(ic.enabled);
    assert_eq!(ic.records + ic.interpolated, ic.hit_pixels);
    assert!(ic.records > 0 && ic.interpolated > 0, "{ic:?}");
    assert!(on.r_fg < 0.6, "R_FG {} with caching", on.r_fg);
    assert!(ic.links >= ic.interpolated);
    assert_eq!(on.render.rays.final_gather, ic.records * n_fg);
    assert_eq!(on.render.packets_7_5, ic.records * n_fg);
    // One IS/Ravg and no caustic request per hit pixel (the Cornell box has no caustic map).
    assert_eq!(on.render.packets_7_4, ic.hit_pixels);
    assert_eq!(on.importance_sampling.is_ravg_gathers, ic.hit_pixels);

    let mut set = SMALL.to_vec();
    set.push("irradiance_cache=false");
    let (_, off) = render(&scene_with("cornell_box.toml", 32, &set));
    let oc = &off.irradiance_cache;
    assert_eq!(
        (oc.records, oc.interpolated, oc.links),
        (oc.hit_pixels, 0, 0)
    );
    assert_eq!(off.l_ic, 0.0);
    assert_eq!(off.render.rays.final_gather, oc.hit_pixels * n_fg);

    set.push("importance_sampling=false");
    let (_, neither) = render(&scene_with("cornell_box.toml", 32, &set));
    assert_eq!(neither.importance_sampling.is_ravg_gathers, 0);
    assert_eq!(neither.render.packets_7_4, 0);
}

/// The storage figures follow the chapter's formula with the measured L_IC and R_FG.
#[test]
fn storage_follows_the_chapters_formula() {
    let (_, f) = render(&scene_with("cornell_box.toml", 32, SMALL));
    let s = &f.controller_storage.mean;
    let p = 256.0;
    let expect = 2.0 * p * (27.0 + 10.0) + 9.0 * p * f.l_ic + 10.0 * p * f.r_fg * 16.0 + 2.0 * p;
    assert!((s.chapter_total - expect).abs() < 1e-6, "{s:?}");
    assert!(f.controller_storage.worst_tile.chapter_total >= s.chapter_total);
    assert_eq!(f.controller_storage.chapter_links_kb, 9.0);
}

/// Same scene, same seed: the same bits and the same counters.
#[test]
fn controller_runs_are_deterministic() {
    let s = scene_with("cornell_caustics.toml", 24, SMALL);
    let (a, fa) = render(&s);
    let (b, fb) = render(&s);
    assert!(bits(&a) == bits(&b));
    assert_eq!(fa.render, fb.render);
}

/// A floor meeting a back wall at `z = wall_z`, lit from above, seen from the front.
fn corner_scene(wall_z: f64, set: &[&str]) -> Scene {
    let text = format!(
        r#"
[camera]
position = [0.0, 0.2, 2.5]
look_at = [0.0, -0.6, {wall_z}]
fov = 50.0
width = 32
height = 32

[[materials]]
name = "white"
type = "lambertian"
reflectance = [0.7, 0.7, 0.7]

[[geometry]]
name = "floor"
type = "quad"
material = "white"
corners = [[-3.0, -1.0, 3.0], [3.0, -1.0, 3.0], [3.0, -1.0, {wall_z}], [-3.0, -1.0, {wall_z}]]

[[geometry]]
name = "wall"
type = "quad"
material = "white"
corners = [[-3.0, -1.0, {wall_z}], [3.0, -1.0, {wall_z}], [3.0, 2.0, {wall_z}], [-3.0, 2.0, {wall_z}]]

[[lights]]
corners = [[-0.3, 1.5, -0.3], [0.3, 1.5, -0.3], [0.3, 1.5, 0.3], [-0.3, 1.5, 0.3]]
radiance = [20.0, 20.0, 20.0]

[run]
global_photons = 40000
caustic_photons = 0
final_gather_rays = 16
max_radius = 0.2
"#
    );
    let dir = std::env::temp_dir().join(format!("pm-corner-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("corner_{}.toml", (wall_z * 100.0).abs() as u32));
    std::fs::write(&path, text).unwrap();
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    scene::load_with_run_overrides(&path, &set).unwrap_or_else(|e| panic!("{e}"))
}

/// Block means (4 x 4 pixels) of luminance.
fn blocks(img: &Image) -> Vec<f64> {
    let (w, h) = (img.width / 4, img.height / 4);
    let mut out = Vec::new();
    for by in 0..h {
        for bx in 0..w {
            let mut s = 0.0;
            for j in 0..4 {
                for i in 0..4 {
                    let p = img.get(bx * 4 + i, by * 4 + j);
                    s += 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64;
                }
            }
            out.push(s / 16.0);
        }
    }
    out
}

/// Mean and worst relative change of 4 x 4 block means from `b` to `a`.
fn block_change(a: &Image, b: &Image) -> (f64, f64) {
    let e: Vec<f64> = blocks(a)
        .iter()
        .zip(blocks(b))
        .map(|(x, y)| (x - y).abs() / y.max(1e-3))
        .collect();
    let worst = e.iter().copied().fold(0.0, f64::max);
    (e.iter().sum::<f64>() / e.len() as f64, worst)
}

/// Irradiance caching where it is weakest: at corners and contact shadows irradiance changes
/// fastest. The cached image stays within the documented bounds of the uncached one (same
/// seed) over 4 x 4 blocks, at a bare floor-wall corner and in the Cornell box, whose worst
/// blocks are the small block's contact shadow and a ceiling corner (docs/controller.md,
/// "Where the methods break down"). The bounds are the measured figures with a margin; a
/// broken weight, radius or link shows as a change several times larger.
#[test]
fn irradiance_cache_error_is_bounded_at_corners_and_contact_shadows() {
    let (on, f) = render(&corner_scene(-1.0, &["eps_max=0.2"]));
    let (off, _) = render(&corner_scene(-1.0, &["irradiance_cache=false"]));
    let (mean, worst) = block_change(&on, &off);
    println!(
        "corner: R_FG {:.3}; block change mean {mean:.3}, worst {worst:.3}",
        f.r_fg
    );
    assert_eq!(f.irradiance_cache.ravg_unknown, 0);
    assert!(mean < IC_CORNER_MEAN_BLOCK_CHANGE, "{mean}");
    assert!(worst < IC_CORNER_WORST_BLOCK_CHANGE, "{worst}");

    let base = [
        "global_photons=40000",
        "final_gather_rays=16",
        "eps_max=0.2",
    ];
    let (on, f) = render(&scene_with("cornell_box.toml", 32, &base));
    let mut set = base.to_vec();
    set.push("irradiance_cache=false");
    let (off, _) = render(&scene_with("cornell_box.toml", 32, &set));
    let (mean, worst) = block_change(&on, &off);
    println!(
        "Cornell box: R_FG {:.3}; block change mean {mean:.3}, worst {worst:.3}",
        f.r_fg
    );
    assert!(mean < IC_CORNELL_MEAN_BLOCK_CHANGE, "{mean}");
    assert!(worst < IC_CORNELL_WORST_BLOCK_CHANGE, "{worst}");
}

/// docs/controller.md: caching with `eps_max = 0.2` changes 4 x 4 block means by these fractions
/// (32 x 32, N_FG 16, deterministic): on average 0.083 at the corner and 0.062 in the Cornell
/// box; at worst 0.255 at the bare corner and 0.396 in the Cornell box (the small block's
/// contact shadow). The bounds are the measured values plus about 15 %, room for a change of
/// sampling; a broken weight, radius or link changes them several times over.
const IC_CORNER_MEAN_BLOCK_CHANGE: f64 = 0.095;
const IC_CORNELL_MEAN_BLOCK_CHANGE: f64 = 0.072;
const IC_CORNER_WORST_BLOCK_CHANGE: f64 = 0.295;
const IC_CORNELL_WORST_BLOCK_CHANGE: f64 = 0.455;

/// Importance sampling with few photons: most energy-table cells are empty, the floor and
/// the BRDF half of the combined p.d.f. keep every direction possible, and the image agrees
/// with cosine sampling on average (the estimator stays unbiased) with no non-finite pixel.
#[test]
fn importance_sampling_with_few_photons_stays_unbiased() {
    let few = [
        "global_photons=300",
        "final_gather_rays=32",
        "irradiance_cache=false",
    ];
    let (is_img, f) = render(&scene_with("cornell_box.toml", 32, &few));
    let mut cos = few.to_vec();
    cos.push("importance_sampling=false");
    let (cos_img, _) = render(&scene_with("cornell_box.toml", 32, &cos));
    let mean = |img: &Image| blocks(img).iter().sum::<f64>() / 64.0;
    let (m_is, m_cos) = (mean(&is_img), mean(&cos_img));
    println!(
        "300 photons: mean luminance IS {m_is:.4}, cosine {m_cos:.4}; {} photons per IS gather",
        f.importance_sampling.photons_examined_per_is_gather
    );
    // Measured 0.24 % (0.1262 against 0.1265, deterministic); the two estimators' Monte-Carlo
    // noise at 32 rays per pixel is of that order, so the bound leaves it twice that.
    assert!(
        (m_is - m_cos).abs() / m_cos < 0.005,
        "{m_is} against {m_cos}"
    );
}
