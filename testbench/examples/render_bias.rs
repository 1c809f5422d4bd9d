//! Where a photon-mapped render's error against the path tracer lies (issue 14; docs/render.md
//! "The k-nearest estimate's bias"): renders split into their direct and indirect parts, and
//! per region (what the pixel's centre eye ray meets, refracting at glass) the ratio of the
//! render's sum to the reference's, for the image and each part; the 8 x 8 block error by
//! region (share of the squared block error, mean signed error) and the worst blocks.
//!
//! ```text
//! cargo run --release -p pm-testbench --example render_bias -- pm SCENE OUT WxH packet|f64 [KEY=VALUE...]
//! cargo run --release -p pm-testbench --example render_bias -- ref SCENE OUT WxH SPP SEED
//! cargo run --release -p pm-testbench --example render_bias -- cmp SCENE WxH RENDER_DIR REF_DIR
//! ```
//!
//! `pm` writes `OUT/image.exr` and `OUT/direct.exr` (`driver::run_split`, the `[run]` keys
//! given as `--set` would be, no render defaults), `ref` the same from
//! `reference::render_reference_split`; `cmp` reads `image.exr` (and `direct.exr` where both
//! have one) of the two folders. The emitter mask (reference above 1.0 in a channel; its
//! blocks left out) is `pmsim compare`'s.

use pm_model::image_io::{self, Image};
use pm_model::reference::render_reference_split;
use pm_model::render::driver::{run_split, Quiet};
use pm_model::render::{Numerics, RenderOptions};
use pm_model::sampling::{fresnel_dielectric, reflect};
use pm_model::scene::{self, MaterialKind, Scene};
use pm_testbench::study::metrics::masked_errors;
use std::collections::BTreeMap;
use std::path::Path;

fn load(path: &str, size: &str, sets: &[String]) -> Scene {
    let mut s = scene::load_with_run_overrides(Path::new(path), sets).expect("scene");
    let (w, h) = size.split_once('x').unwrap();
    s.set_image_size(w.parse().unwrap(), h.parse().unwrap());
    s
}

fn sub(a: &Image, b: &Image) -> Image {
    let mut o = Image::new(a.width, a.height);
    for (k, p) in o.pixels.iter_mut().enumerate() {
        *p = std::array::from_fn(|c| a.pixels[k][c] - b.pixels[k][c]);
    }
    o
}

/// Label of a pixel: the chain of objects the centre eye ray meets (refraction branch at
/// glass), up to the first diffuse one.
fn label(s: &Scene, bvh: &pm_model::ray_caster::bvh::Bvh, i: u32, j: u32) -> String {
    let cam = s.camera();
    let mut o = cam.position;
    let mut d = cam.direction(f64::from(i) + 0.5, f64::from(j) + 0.5);
    let mut names = Vec::new();
    let objname = |prim: u32| -> String {
        for ob in s.objects() {
            if ob.prims.contains(&(prim as usize)) {
                return ob.name.clone().unwrap_or_default();
            }
        }
        for l in s.lights() {
            if l.prims.contains(&(prim as usize)) {
                return "LIGHT".into();
            }
        }
        "?".into()
    };
    for _ in 0..8 {
        let ray = pm_model::ray_caster::geometry::Ray::new(o.as_vec3(), d.as_vec3());
        let Some(h) = bvh.intersect(&ray, 1e-4, f32::INFINITY) else {
            names.push("ESC".to_string());
            break;
        };
        let n = objname(h.prim);
        let p = h.point.as_dvec3();
        let ng = h.normal.as_dvec3();
        match s.materials()[h.material as usize].kind {
            MaterialKind::Lambertian { .. } => {
                names.push(n);
                break;
            }
            MaterialKind::Mirror { .. } => {
                if names.last() != Some(&n) {
                    names.push(n);
                }
                d = reflect(d, ng).normalize();
                o = p + ng * 1e-4 * if d.dot(ng) > 0.0 { 1.0 } else { -1.0 };
            }
            MaterialKind::Dielectric { ior } => {
                if names.last() != Some(&n) {
                    names.push(n);
                }
                let (_, t) = fresnel_dielectric(d, ng, ior);
                d = match t {
                    Some(t) => t,
                    None => reflect(d, ng).normalize(),
                };
                o = p + ng * 1e-4 * if d.dot(ng) > 0.0 { 1.0 } else { -1.0 };
            }
        }
    }
    names.join(">")
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    match a[1].as_str() {
        "pm" => {
            let numerics = if a[5] == "f64" {
                Numerics::F64
            } else {
                Numerics::Packet
            };
            let s = load(&a[2], &a[4], &a[6..]);
            let t = std::time::Instant::now();
            let (img, direct, _) =
                run_split(&s, &RenderOptions::new(numerics), &Quiet).expect("render");
            eprintln!("pm render {:.1} s", t.elapsed().as_secs_f64());
            let out = Path::new(&a[3]);
            std::fs::create_dir_all(out).unwrap();
            image_io::write_exr(&img, &out.join("image.exr")).unwrap();
            image_io::write_exr(&direct, &out.join("direct.exr")).unwrap();
        }
        "ref" => {
            let s = load(&a[2], &a[4], &[]);
            let spp: u32 = a[5].parse().unwrap();
            let seed: u64 = a[6].parse().unwrap();
            let t = std::time::Instant::now();
            let r = render_reference_split(&s, spp, seed, None);
            eprintln!("ref render {:.1} s", t.elapsed().as_secs_f64());
            let out = Path::new(&a[3]);
            std::fs::create_dir_all(out).unwrap();
            image_io::write_exr(&r.image, &out.join("image.exr")).unwrap();
            image_io::write_exr(&r.direct, &out.join("direct.exr")).unwrap();
        }
        "cmp" => {
            let s = load(&a[2], &a[3], &[]);
            let bvh = s.bvh();
            let rd = |d: &str, f: &str| image_io::read_exr(&Path::new(d).join(f)).ok();
            let pi = rd(&a[4], "image.exr").unwrap();
            let ri = rd(&a[5], "image.exr").unwrap();
            let (w, h) = (pi.width, pi.height);
            let pd = rd(&a[4], "direct.exr");
            let rdd = rd(&a[5], "direct.exr");
            let e = masked_errors(&pi, &ri, 8);
            println!(
                "image: per pixel {:.4}  blocks {:.4}",
                e.per_pixel, e.blocks
            );
            let parts: Vec<(&str, Image, Image)> = match (&pd, &rdd) {
                (Some(pd), Some(rdd)) => {
                    let ei = pm_testbench::study::metrics::masked_errors_by(pd, rdd, &ri, 8);
                    println!(
                        "direct (vs ref direct, ref-image mask): px {:.4} blocks {:.4}",
                        ei.per_pixel, ei.blocks
                    );
                    let (pin, rin) = (sub(&pi, pd), sub(&ri, rdd));
                    let ei = pm_testbench::study::metrics::masked_errors_by(&pin, &rin, &ri, 8);
                    println!("indirect: px {:.4} blocks {:.4}", ei.per_pixel, ei.blocks);
                    vec![
                        ("image", pi.clone(), ri.clone()),
                        ("direct", pd.clone(), rdd.clone()),
                        ("indirect", pin, rin),
                    ]
                }
                _ => vec![("image", pi.clone(), ri.clone())],
            };
            let keep: Vec<bool> = ri
                .pixels
                .iter()
                .map(|p| p.iter().all(|&v| v <= 1.0))
                .collect();
            let mean_ref: f64 = ri
                .pixels
                .iter()
                .zip(&keep)
                .filter(|(_, &k)| k)
                .map(|(p, _)| p.iter().map(|&v| f64::from(v)).sum::<f64>() / 3.0)
                .sum::<f64>()
                / keep.iter().filter(|&&k| k).count() as f64;
            println!("mean of kept ref {mean_ref:.5}");
            let labels: Vec<String> = (0..h)
                .flat_map(|j| (0..w).map(move |i| (i, j)))
                .map(|(i, j)| label(&s, &bvh, i, j))
                .collect();
            // Per label: pixel count, sums per part (pm, ref), luminance-ish mean of channels.
            let mut stats: BTreeMap<String, (u64, Vec<(f64, f64)>)> = BTreeMap::new();
            for k in 0..(w * h) as usize {
                if !keep[k] {
                    continue;
                }
                let e = stats
                    .entry(labels[k].clone())
                    .or_insert((0, vec![(0.0, 0.0); parts.len()]));
                e.0 += 1;
                for (pi_, (_, a, b)) in parts.iter().enumerate() {
                    let sa: f64 = a.pixels[k].iter().map(|&v| f64::from(v)).sum();
                    let sb: f64 = b.pixels[k].iter().map(|&v| f64::from(v)).sum();
                    e.1[pi_].0 += sa / 3.0;
                    e.1[pi_].1 += sb / 3.0;
                }
            }
            println!("region (pixels) | per part: render/reference sum ratio, (render - reference) sum / (kept pixels x reference mean)");
            let npix = keep.iter().filter(|&&k| k).count() as f64;
            for (l, (n, v)) in &stats {
                if *n < 20 {
                    continue;
                }
                let mut line = format!("{l:<36} {n:>6}");
                for (pi_, (pa, pb)) in v.iter().enumerate() {
                    line += &format!(
                        " | {} {:.4} {:+.5}",
                        parts[pi_].0,
                        pa / pb,
                        (pa - pb) / (mean_ref * npix)
                    );
                }
                println!("{line}");
            }
            // Block error decomposition by majority label of the block.
            let b = 8u32;
            let mut contrib: BTreeMap<String, (u64, f64, f64)> = BTreeMap::new();
            let mut tot = 0.0;
            let mut nblk = 0u64;
            let mut worst = Vec::new();
            for by in 0..h / b {
                for bx in 0..w / b {
                    let mut ok = true;
                    let mut sa = [0f64; 3];
                    let mut sb = [0f64; 3];
                    let mut cnt: BTreeMap<&str, u32> = BTreeMap::new();
                    for y in by * b..by * b + b {
                        for x in bx * b..bx * b + b {
                            let k = (y * w + x) as usize;
                            ok &= keep[k];
                            for c in 0..3 {
                                sa[c] += f64::from(pi.pixels[k][c]) / 64.0;
                                sb[c] += f64::from(ri.pixels[k][c]) / 64.0;
                            }
                            *cnt.entry(labels[k].as_str()).or_default() += 1;
                        }
                    }
                    if !ok {
                        continue;
                    }
                    let se: f64 = (0..3).map(|c| (sa[c] - sb[c]).powi(2)).sum();
                    let signed: f64 = (0..3).map(|c| sa[c] - sb[c]).sum::<f64>() / 3.0;
                    let maj = cnt.iter().max_by_key(|e| e.1).unwrap().0.to_string();
                    let e = contrib.entry(maj.clone()).or_insert((0, 0.0, 0.0));
                    e.0 += 1;
                    e.1 += se;
                    e.2 += signed;
                    tot += se;
                    nblk += 1;
                    worst.push((se, bx, by, signed, sb.iter().sum::<f64>() / 3.0, maj));
                }
            }
            let rel = (tot / (3.0 * nblk as f64)).sqrt() / mean_ref;
            println!("blocks {nblk}, rel block err (approx mean) {rel:.4}");
            println!(
                "majority label: blocks, share of squared block error, mean signed err/mean_ref"
            );
            for (l, (n, se, sg)) in &contrib {
                println!(
                    "  {l:<36} {n:>5} {:>6.1}%  {:+.4}",
                    100.0 * se / tot,
                    sg / *n as f64 / mean_ref
                );
            }
            worst.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap());
            println!(
                "worst blocks: share, bx, by, signed/mean_ref, ref block mean/mean_ref, label"
            );
            for wv in worst.iter().take(25) {
                println!(
                    "  {:5.1}% ({:2},{:2}) {:+.3} {:.3} {}",
                    100.0 * wv.0 / tot,
                    wv.1,
                    wv.2,
                    wv.3 / mean_ref,
                    wv.4 / mean_ref,
                    wv.5
                );
            }
        }
        _ => panic!("usage: render_bias pm|ref|cmp ..., see the file's documentation"),
    }
}
