//! Image error helpers shared by `pmsim render --compare` and `pmsim sweep` (the metrics
//! themselves, RMSE, relative RMSE and PSNR, are `pm_model::image_io`'s).

use pm_model::image_io::Image;

/// Every channel clamped to [0, 1], the display range: the aliased edges of a bright light no
/// longer dominate an error.
pub fn clamp01(img: &Image) -> Image {
    let mut out = img.clone();
    for p in &mut out.pixels {
        *p = p.map(|v| v.clamp(0.0, 1.0));
    }
    out
}

/// Average `f x f` blocks (a partial block at the edge is dropped).
pub fn downsample(img: &Image, f: u32) -> Image {
    let (w, h) = ((img.width / f).max(1), (img.height / f).max(1));
    let mut out = Image::new(w, h);
    for j in 0..h {
        for i in 0..w {
            let mut acc = [0f64; 3];
            let mut n = 0.0;
            for y in j * f..((j + 1) * f).min(img.height) {
                for x in i * f..((i + 1) * f).min(img.width) {
                    let p = img.get(x, y);
                    for c in 0..3 {
                        acc[c] += f64::from(p[c]);
                    }
                    n += 1.0;
                }
            }
            out.set(i, j, acc.map(|a| (a / n) as f32));
        }
    }
    out
}
