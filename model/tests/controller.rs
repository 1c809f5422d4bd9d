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

const SMALL: &[&str] = &["global_photons=30000", "final_gather_rays=16"];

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
