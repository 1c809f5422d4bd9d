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

/// A pixel whose reference value exceeds this in any channel is left out of the masked
/// errors: the light itself (radiance 18.4 in the Cornell box) and the pixels straddling its
/// edge, which are all emitter and no photon mapping.
pub const EMITTER_LEVEL: f32 = 1.0;

/// The tile side the border blocks of [`MaskedErrors`] refer to (the hardware's 16 x 16).
const TILE: u32 = 16;

/// Errors with the emitter pixels left out (docs/render.md, "Accuracy").
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MaskedErrors {
    /// Relative RMSE over the kept pixels' channel values: RMSE / mean of the reference's kept
    /// values.
    pub per_pixel: f64,
    /// The same on the means of `block x block` pixel blocks; a block with an emitter pixel is
    /// left out.
    pub blocks: f64,
    /// The block size.
    pub block: u32,
    /// The block error on the blocks of a grid shifted by half a block that straddle a
    /// 16 x 16 tile border (the irradiance cache's records are tile-local: its artefact shows
    /// here), and on those inside a tile.
    pub tile_border_blocks: f64,
    pub tile_interior_blocks: f64,
    /// Pixels left out.
    pub emitter_pixels: u64,
    /// Pixels black in the render (every channel <= 0) whose reference is not (mean over the
    /// channels above 1 % of the reference's kept mean).
    pub black_pixels: u64,
}

/// [`MaskedErrors`] of `img` against the reference `r` (same size) with `block x block` blocks.
pub fn masked_errors(img: &Image, r: &Image, block: u32) -> MaskedErrors {
    masked_errors_by(img, r, r, block)
}

/// [`masked_errors`] with the emitter pixels found in `mask` instead of `r` (same size): for a
/// component of an image (its indirect part), the whole reference's emitter pixels.
pub fn masked_errors_by(img: &Image, r: &Image, mask: &Image, block: u32) -> MaskedErrors {
    assert_eq!((img.width, img.height), (r.width, r.height));
    assert_eq!((mask.width, mask.height), (r.width, r.height));
    let keep: Vec<bool> = mask
        .pixels
        .iter()
        .map(|p| p.iter().all(|&v| v <= EMITTER_LEVEL))
        .collect();
    let rel = |pairs: &mut dyn Iterator<Item = ([f64; 3], [f64; 3])>| {
        let (mut se, mut sr, mut n) = (0.0, 0.0, 0.0);
        for (a, b) in pairs {
            for c in 0..3 {
                se += (a[c] - b[c]).powi(2);
                sr += b[c];
                n += 1.0;
            }
        }
        if n == 0.0 || sr <= 0.0 {
            f64::NAN
        } else {
            (se / n).sqrt() / (sr / n)
        }
    };
    let f = |p: [f32; 3]| p.map(f64::from);
    let per_pixel = rel(&mut img
        .pixels
        .iter()
        .zip(&r.pixels)
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|((a, b), _)| (f(*a), f(*b))));
    let mean_kept = {
        let (mut s, mut n) = (0.0, 0.0);
        for (p, _) in r.pixels.iter().zip(&keep).filter(|(_, &k)| k) {
            s += f(*p).iter().sum::<f64>() / 3.0;
            n += 1.0;
        }
        if n > 0.0 {
            s / n
        } else {
            0.0
        }
    };
    let black_pixels = img
        .pixels
        .iter()
        .zip(&r.pixels)
        .filter(|(a, b)| {
            a.iter().all(|&v| v <= 0.0) && f(**b).iter().sum::<f64>() / 3.0 > 0.01 * mean_kept
        })
        .count() as u64;
    let block = block.max(1);
    // The kept blocks of the grid starting at `(o, o)`, each with whether it straddles a
    // tile border.
    let grid = |o: u32| {
        let mut out = Vec::new();
        let mut y0 = o;
        while y0 + block <= img.height {
            let mut x0 = o;
            while x0 + block <= img.width {
                let (mut a, mut b, mut ok) = ([0f64; 3], [0f64; 3], true);
                for y in y0..y0 + block {
                    for x in x0..x0 + block {
                        let k = (y * img.width + x) as usize;
                        ok &= keep[k];
                        for c in 0..3 {
                            a[c] += f64::from(img.pixels[k][c]);
                            b[c] += f64::from(r.pixels[k][c]);
                        }
                    }
                }
                let crosses = |z0: u32| z0 / TILE != (z0 + block - 1) / TILE;
                if ok {
                    out.push((a, b, crosses(x0) || crosses(y0)));
                }
                x0 += block;
            }
            y0 += block;
        }
        out
    };
    let blocks = grid(0);
    let shifted = grid(block / 2);
    let pick = |border: bool| {
        rel(&mut shifted
            .iter()
            .filter(|b| b.2 == border)
            .map(|&(a, b, _)| (a, b)))
    };
    MaskedErrors {
        per_pixel,
        tile_border_blocks: pick(true),
        tile_interior_blocks: pick(false),
        blocks: rel(&mut blocks.into_iter().map(|(a, b, _)| (a, b))),
        block,
        emitter_pixels: keep.iter().filter(|&&k| !k).count() as u64,
        black_pixels,
    }
}
