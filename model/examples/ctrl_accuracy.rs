//! What the controller's hardware datapath (`controller::datapath`) costs in image accuracy:
//! for both Cornell scenes, the relative RMSE of the packet and f64 renders against a
//! path-traced reference (per pixel, and of 4 x 4 block means clamped to [0, 1], the figure
//! of docs/controller.md), and the PSNR of packet against f64.
//!
//! `cargo run --release -p pm-model --example ctrl_accuracy -- [SIZE] [REF_SPP]` (defaults 128
//! and 256). References are cached in the system temp directory.

use pm_model::image_io::{self, Image};
use pm_model::reference::render_reference;
use pm_model::render::driver::{run, Quiet};
use pm_model::render::Numerics;
use pm_model::scene;
use std::path::Path;

fn blocks_clamped(img: &Image, f: u32) -> Image {
    let (w, h) = (img.width / f, img.height / f);
    let mut out = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let mut s = [0f64; 3];
            for j in 0..f {
                for i in 0..f {
                    let p = img.get(x * f + i, y * f + j);
                    for c in 0..3 {
                        s[c] += f64::from(p[c]);
                    }
                }
            }
            let n = f64::from(f * f);
            out.set(x, y, s.map(|v| (v / n).clamp(0.0, 1.0) as f32));
        }
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let size: u32 = args.get(1).map_or(128, |s| s.parse().expect("SIZE"));
    let spp: u32 = args.get(2).map_or(256, |s| s.parse().expect("REF_SPP"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
    for name in ["cornell_box", "cornell_caustics"] {
        let path = root.join(format!("{name}.toml"));
        let mut s = scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        s.set_image_size(size, size);
        let cache = std::env::temp_dir().join(format!("ctrl_ref_{name}_{size}_{spp}.exr"));
        let r = match image_io::read_exr(&cache) {
            Ok(r) => r,
            Err(_) => {
                let r = render_reference(&s, spp, s.run().render_seed ^ 0x5eed, None);
                image_io::write_exr(&r, &cache).expect("cache the reference");
                r
            }
        };
        let mut imgs = Vec::new();
        for n in [Numerics::Packet, Numerics::F64] {
            let (img, _) = run(&s, n, None, &Quiet).unwrap_or_else(|e| panic!("{e}"));
            let rel = image_io::relative_rmse(&img, &r).unwrap();
            let blk =
                image_io::relative_rmse(&blocks_clamped(&img, 4), &blocks_clamped(&r, 4)).unwrap();
            println!("{name} {size}x{size} {n:?}: rel. RMSE {rel:.4}, 4x4 blocks clamped {blk:.4}");
            imgs.push(img);
        }
        let peak = f64::from(image_io::max_value(&imgs[1]));
        let p = image_io::psnr(&imgs[0], &imgs[1], peak).unwrap();
        println!("{name} {size}x{size}: PSNR(packet, f64) = {p:.2} dB");
    }
}
