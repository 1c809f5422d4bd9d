//! Deterministic random streams and the sampling routines the renderer's units share (photon
//! emission and bounces, eye-ray pixel samples, shadow rays, final-gather directions).
//!
//! Every stream is keyed by `(seed, domain, index)`: a photon number, a pixel, a sample. The
//! result depends only on that key, never on thread scheduling, so images are bit-identical for
//! any number of threads.

use glam::DVec3;
use rand::{Rng as _, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::f64::consts::PI;

/// What a stream is for, so that equal indices of different purposes never share numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Domain {
    GlobalPhotons = 1,
    CausticPhotons = 2,
    Pixel = 3,
    Ravg = 4,
    Reference = 5,
    /// The ray caster's choices along a final-gather ray (keyed by the ray, not its order).
    FinalGather = 6,
}

/// The seed of a randomised test: `PM_SEED` (decimal or `0x` hex) if set, else `default`;
/// printed with the test's name so that a failure can be replayed.
pub fn seed_from_env(test: &str, default: u64) -> u64 {
    let seed = std::env::var("PM_SEED")
        .ok()
        .and_then(|s| {
            let s = s.trim();
            match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
                Some(hex) => u64::from_str_radix(hex, 16).ok(),
                None => s.parse().ok(),
            }
        })
        .unwrap_or(default);
    println!("{test}: seed {seed:#x} (set PM_SEED to reproduce)");
    seed
}

/// SplitMix64's finaliser: a bijective 64-bit mix.
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A random stream for `(seed, domain, index)`.
pub struct Stream(Pcg64Mcg);

impl Stream {
    pub fn new(seed: u64, domain: Domain, index: u64) -> Self {
        let key = mix64(seed ^ mix64((domain as u64) << 56 ^ mix64(index)));
        Stream(Pcg64Mcg::seed_from_u64(key))
    }

    /// Uniform in [0, 1).
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        self.0.random::<f64>()
    }

    /// Two uniforms in [0, 1).
    #[inline]
    pub fn next_2d(&mut self) -> (f64, f64) {
        (self.next_f64(), self.next_f64())
    }
}

/// An orthonormal basis `(t, b)` completing unit `n` (Duff et al.'s branchless construction).
pub fn basis(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Local `(x, y, z)` in the frame of `n` (z along `n`) to world.
pub fn to_world(n: DVec3, local: DVec3) -> DVec3 {
    let (t, b) = basis(n);
    t * local.x + b * local.y + n * local.z
}

/// Cosine-distributed direction about `n` from two uniforms (pdf = cos(theta) / pi).
pub fn cosine_hemisphere(n: DVec3, u: (f64, f64)) -> DVec3 {
    let r = u.0.sqrt();
    let phi = 2.0 * PI * u.1;
    let z = (1.0 - u.0).max(0.0).sqrt();
    to_world(n, DVec3::new(r * phi.cos(), r * phi.sin(), z))
}

/// Mirror reflection of incoming direction `d` (pointing at the surface) about `n`.
pub fn reflect(d: DVec3, n: DVec3) -> DVec3 {
    d - n * (2.0 * d.dot(n))
}

/// Fresnel reflectance of an unpolarised ray hitting a smooth dielectric and the refracted
/// direction if there is one. `d` points at the surface; `n` is the geometric normal pointing
/// out of the dielectric; `ior` is the dielectric's index (outside is 1).
pub fn fresnel_dielectric(d: DVec3, n: DVec3, ior: f64) -> (f64, Option<DVec3>) {
    let cos_i = -d.dot(n);
    let (eta, n_eff, cos_i) = if cos_i > 0.0 {
        (1.0 / ior, n, cos_i)
    } else {
        (ior, -n, -cos_i)
    };
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t >= 1.0 {
        return (1.0, None); // total internal reflection
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let r = 0.5 * (rs * rs + rp * rp);
    let t = d * eta + n_eff * (eta * cos_i - cos_t);
    (r, Some(t.normalize()))
}

/// Rec. 709 luminance of linear RGB.
pub fn luminance(c: DVec3) -> f64 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_keyed_and_repeatable() {
        let mut s1 = Stream::new(7, Domain::Pixel, 42);
        let mut s2 = Stream::new(7, Domain::Pixel, 42);
        let mut s3 = Stream::new(7, Domain::GlobalPhotons, 42);
        let x1 = s1.next_f64();
        assert_eq!(x1, s2.next_f64());
        assert_ne!(x1, s3.next_f64());
    }

    #[test]
    fn basis_is_orthonormal() {
        let mut s = Stream::new(1, Domain::Reference, 0);
        for _ in 0..1000 {
            let n = cosine_hemisphere(DVec3::Z, s.next_2d())
                * if s.next_f64() < 0.5 { 1.0 } else { -1.0 };
            let (t, b) = basis(n);
            assert!(t.dot(n).abs() < 1e-12 && b.dot(n).abs() < 1e-12 && t.dot(b).abs() < 1e-12);
            assert!((t.length() - 1.0).abs() < 1e-12 && (b.length() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn cosine_samples_have_mean_cosine_two_thirds() {
        let mut s = Stream::new(3, Domain::Reference, 1);
        let n = DVec3::new(0.3, -0.5, 0.8).normalize();
        let m: f64 = (0..200_000)
            .map(|_| cosine_hemisphere(n, s.next_2d()).dot(n))
            .sum::<f64>()
            / 200_000.0;
        assert!((m - 2.0 / 3.0).abs() < 3e-3, "{m}");
    }

    #[test]
    fn fresnel_at_normal_incidence_and_tir() {
        let (r, t) = fresnel_dielectric(-DVec3::Z, DVec3::Z, 1.5);
        assert!((r - 0.04).abs() < 1e-12);
        assert!((t.unwrap() + DVec3::Z).length() < 1e-12);
        // From inside at a grazing angle: total internal reflection.
        let d = DVec3::new(0.9, 0.0, 0.1).normalize();
        let (r, t) = fresnel_dielectric(d, DVec3::Z, 1.5);
        assert_eq!((r, t), (1.0, None));
    }
}
