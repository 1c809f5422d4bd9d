//! Linear-RGB radiance images: storage, OpenEXR and PNG output, and the error metrics used to
//! compare a rendering with a reference (`docs/reference.md`).
//!
//! An [`Image`] holds linear RGB radiance as f32, row-major, top row first. OpenEXR files hold
//! exactly those f32 values (a round trip is bit-exact); PNG files are for viewing only (sRGB
//! transfer function, clamped to `[0, 1]`, 8 bits).
//!
//! Metrics pool all three channels of all pixels (one number per image pair, not one per
//! channel); the second argument is always the reference:
//! - [`rmse`]: `sqrt(mean((a - b)^2))` over the `3 * width * height` channel values;
//! - [`relative_rmse`]: `rmse(a, b) / mean(b)`, the mean again over all channel values;
//! - [`psnr`]: `10 log10(peak^2 / mse)` with a caller-given `peak`; the project's convention is
//!   `peak = max_value(reference)` (see [`psnr`]).

use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageFormat, Rgb32FImage, RgbImage};

/// Errors of image I/O and of the metrics.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The file could not be read, decoded, encoded or written (the cause is the source, which
    /// `{:#}` prints after the path; the message does not repeat it).
    #[error("{}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        #[source]
        source: image::ImageError,
    },
    /// Two images that must be the same size are not.
    #[error("image sizes differ: {a_width}x{a_height} vs {b_width}x{b_height}")]
    SizeMismatch {
        /// Width of the first image.
        a_width: u32,
        /// Height of the first image.
        a_height: u32,
        /// Width of the second image.
        b_width: u32,
        /// Height of the second image.
        b_height: u32,
    },
    /// A pixel vector whose length is not `width * height`.
    #[error("{width}x{height} image needs {} pixels, got {len}", u64::from(*width) * u64::from(*height))]
    PixelCount {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
        /// Number of pixels given.
        len: usize,
    },
    /// A metric that is undefined for these images (empty image, zero-mean reference,
    /// non-positive peak).
    #[error("{0}")]
    Undefined(String),
}

/// A linear RGB radiance image: row-major, top row first.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` pixels, pixel `(x, y)` at index `y * width + x`.
    pub pixels: Vec<[f32; 3]>,
}

impl Image {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            pixels: vec![[0.0; 3]; width as usize * height as usize],
        }
    }

    /// An image from its pixels (row-major, top row first).
    pub fn from_pixels(width: u32, height: u32, pixels: Vec<[f32; 3]>) -> Result<Self, ImageError> {
        if pixels.len() as u64 != u64::from(width) * u64::from(height) {
            return Err(ImageError::PixelCount {
                width,
                height,
                len: pixels.len(),
            });
        }
        Ok(Self {
            width,
            height,
            pixels,
        })
    }

    fn index(&self, x: u32, y: u32) -> usize {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside a {}x{} image",
            self.width,
            self.height
        );
        y as usize * self.width as usize + x as usize
    }

    /// Pixel `(x, y)` (column, row from the top). Panics outside the image.
    pub fn get(&self, x: u32, y: u32) -> [f32; 3] {
        self.pixels[self.index(x, y)]
    }

    /// Sets pixel `(x, y)`. Panics outside the image.
    pub fn set(&mut self, x: u32, y: u32, value: [f32; 3]) {
        let i = self.index(x, y);
        self.pixels[i] = value;
    }

    /// Whether every channel value is finite.
    pub fn is_finite(&self) -> bool {
        self.pixels.iter().flatten().all(|c| c.is_finite())
    }

    /// `PixelCount` if the pixel vector does not match the size (the fields are public).
    fn check_pixels(&self) -> Result<(), ImageError> {
        if self.pixels.len() as u64 != u64::from(self.width) * u64::from(self.height) {
            return Err(ImageError::PixelCount {
                width: self.width,
                height: self.height,
                len: self.pixels.len(),
            });
        }
        Ok(())
    }

    fn check_size(&self, other: &Image) -> Result<(), ImageError> {
        self.check_pixels()?;
        other.check_pixels()?;
        if (self.width, self.height) != (other.width, other.height) {
            return Err(ImageError::SizeMismatch {
                a_width: self.width,
                a_height: self.height,
                b_width: other.width,
                b_height: other.height,
            });
        }
        Ok(())
    }
}

fn file_err(path: &Path) -> impl FnOnce(image::ImageError) -> ImageError + '_ {
    move |source| ImageError::File {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `img` as a linear RGB, 32-bit float OpenEXR file (bit-exact f32 values).
pub fn write_exr(img: &Image, path: &Path) -> Result<(), ImageError> {
    let data: Vec<f32> = img.pixels.iter().flatten().copied().collect();
    let buf = Rgb32FImage::from_raw(img.width, img.height, data).ok_or_else(|| {
        ImageError::PixelCount {
            width: img.width,
            height: img.height,
            len: img.pixels.len(),
        }
    })?;
    DynamicImage::ImageRgb32F(buf)
        .save_with_format(path, ImageFormat::OpenExr)
        .map_err(file_err(path))
}

/// Reads an OpenEXR file as linear RGB f32 (an alpha channel is dropped). Any other format is
/// an error.
pub fn read_exr(path: &Path) -> Result<Image, ImageError> {
    let mut reader = image::ImageReader::open(path).map_err(|e| ImageError::File {
        path: path.to_path_buf(),
        source: image::ImageError::IoError(e),
    })?;
    reader.set_format(ImageFormat::OpenExr);
    let buf = reader.decode().map_err(file_err(path))?.into_rgb32f();
    let (width, height) = buf.dimensions();
    let pixels = buf
        .into_raw()
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    Image::from_pixels(width, height, pixels)
}

/// The sRGB transfer function (IEC 61966-2-1) of a linear value in `[0, 1]`.
pub fn srgb_encode(linear: f64) -> f64 {
    if linear <= 0.003_130_8 {
        12.92 * linear
    } else {
        1.055 * linear.powf(1.0 / 2.4) - 0.055
    }
}

/// The 8-bit sRGB code of a linear value: clamped to `[0, 1]` (NaN gives 0), encoded with
/// [`srgb_encode`], scaled by 255 and rounded to nearest.
pub fn srgb_byte(linear: f32) -> u8 {
    let v = if linear.is_nan() {
        0.0
    } else {
        f64::from(linear).clamp(0.0, 1.0)
    };
    (srgb_encode(v) * 255.0).round() as u8
}

/// Writes `img` as an 8-bit sRGB PNG (see [`srgb_byte`]) for viewing.
pub fn write_png(img: &Image, path: &Path) -> Result<(), ImageError> {
    let data: Vec<u8> = img.pixels.iter().flatten().map(|&c| srgb_byte(c)).collect();
    let buf =
        RgbImage::from_raw(img.width, img.height, data).ok_or_else(|| ImageError::PixelCount {
            width: img.width,
            height: img.height,
            len: img.pixels.len(),
        })?;
    buf.save_with_format(path, ImageFormat::Png)
        .map_err(file_err(path))
}

/// Mean squared difference over all channel values (f64 accumulation).
fn mse(a: &Image, b: &Image) -> Result<f64, ImageError> {
    a.check_size(b)?;
    if a.pixels.is_empty() {
        return Err(ImageError::Undefined("metric of an empty image".into()));
    }
    let sum: f64 = a
        .pixels
        .iter()
        .flatten()
        .zip(b.pixels.iter().flatten())
        .map(|(&x, &y)| {
            let d = f64::from(x) - f64::from(y);
            d * d
        })
        .sum();
    Ok(sum / (3.0 * a.pixels.len() as f64))
}

/// Mean of all channel values of `img`.
pub fn mean_value(img: &Image) -> f64 {
    let n = 3 * img.pixels.len();
    img.pixels
        .iter()
        .flatten()
        .map(|&c| f64::from(c))
        .sum::<f64>()
        / n as f64
}

/// Largest channel value of `img` (NaN ignored; `-inf` for an empty image).
pub fn max_value(img: &Image) -> f32 {
    img.pixels
        .iter()
        .flatten()
        .copied()
        .fold(f32::NEG_INFINITY, f32::max)
}

/// Root-mean-square difference of `a` and `b` over all channel values of all pixels.
pub fn rmse(a: &Image, b: &Image) -> Result<f64, ImageError> {
    Ok(mse(a, b)?.sqrt())
}

/// [`rmse`]`(a, b)` divided by the mean of all channel values of the reference `b` (pooled over
/// the channels, like the RMSE: one number per image pair). Error if that mean is not positive.
pub fn relative_rmse(a: &Image, b: &Image) -> Result<f64, ImageError> {
    let e = rmse(a, b)?;
    let m = mean_value(b);
    if !(m > 0.0 && m.is_finite()) {
        return Err(ImageError::Undefined(format!(
            "relative RMSE against a reference of mean {m}"
        )));
    }
    Ok(e / m)
}

/// Peak signal-to-noise ratio in dB, `10 log10(peak^2 / mse)`, mse over all channel values of
/// the unclamped linear images (`+inf` if they are identical).
///
/// Convention: pass `peak = max_value(reference)`. The images are high-dynamic-range radiance;
/// clamping them to `[0, 1]` first would discard every error in pixels brighter than 1 (the
/// light and much of the lit ceiling of the Cornell box), while the reference's maximum keeps
/// all errors and makes the PSNR invariant to a common scale of both images. With that peak the
/// light's radiance dominates the scale, so PSNR is a coarse summary; [`relative_rmse`] is the
/// primary metric.
pub fn psnr(a: &Image, b: &Image, peak: f64) -> Result<f64, ImageError> {
    if !(peak > 0.0 && peak.is_finite()) {
        return Err(ImageError::Undefined(format!(
            "PSNR with peak {peak} (must be positive)"
        )));
    }
    let m = mse(a, b)?;
    Ok(if m == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (peak * peak / m).log10()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn get_set_row_major() {
        let mut img = Image::new(3, 2);
        img.set(2, 1, [1.0, 2.0, 3.0]);
        assert_eq!(img.pixels[5], [1.0, 2.0, 3.0]);
        assert_eq!(img.get(2, 1), [1.0, 2.0, 3.0]);
        assert_eq!(img.get(0, 0), [0.0; 3]);
        assert!(Image::from_pixels(2, 2, vec![[0.0; 3]; 3]).is_err());
    }

    #[test]
    fn srgb_bytes() {
        assert_eq!(srgb_byte(0.0), 0);
        assert_eq!(srgb_byte(1.0), 255);
        assert_eq!(srgb_byte(0.5), 188);
        assert_eq!(srgb_byte(0.18), 118);
        assert_eq!(srgb_byte(0.001), 3); // linear segment: 12.92 * 0.001 * 255 = 3.29
        assert_eq!(srgb_byte(-1.0), 0);
        assert_eq!(srgb_byte(7.0), 255);
        assert_eq!(srgb_byte(f32::NAN), 0);
        assert_eq!(srgb_byte(f32::INFINITY), 255);
    }
}
