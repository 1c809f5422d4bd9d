//! Reference helpers on a gather result, computed in f32 (see `docs/photon_map.md`,
//! "Estimates"). They state *what* the photon gatherer computes, in f32; the bit-exact
//! definition the gatherer, its cycle model and its RTL use is [`crate::gatherer::datapath`].

use std::f32::consts::{PI, TAU};

use glam::Vec3;

use super::knn::GatherResult;
use crate::num::Fp16;
use crate::params::Params;

/// Rec. 709 luminance `0.2126 R + 0.7152 G + 0.0722 B` of an fp16 RGB power.
pub fn luminance(p: [Fp16; 3]) -> f32 {
    0.2126 * p[0].to_f32() + 0.7152 * p[1].to_f32() + 0.0722 * p[2].to_f32()
}

/// Lambertian radiance estimate `L = f_d * power_scale * sum(power) / (pi r^2)` over the
/// accepted photons, with `r^2 = max(radius2, 1) * step^2` (scene units; `step` is the frame's
/// step, `power_scale` the image header's, and the clamp to one step^2 avoids a division by zero
/// when all k photons sit on the query point).
pub fn radiance_lambertian(
    result: &GatherResult,
    f_d: [f32; 3],
    step: f64,
    power_scale: f32,
) -> [f32; 3] {
    let mut sum = [0f32; 3];
    for n in &result.neighbours {
        let p = n.photon.power();
        for c in 0..3 {
            sum[c] += p[c].to_f32();
        }
    }
    let r2 = (result.radius2.max(1) as f64 * step * step) as f32;
    let norm = power_scale / (PI * r2);
    [
        f_d[0] * sum[0] * norm,
        f_d[1] * sum[1] * norm,
        f_d[2] * sum[2] * norm,
    ]
}

/// The orthonormal frame `(t, b)` completing the unit normal `n` to a right-handed basis
/// `(t, b, n)` (Duff et al. 2017, "Building an orthonormal basis, revisited"), in f32.
pub fn local_frame(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    let t = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
    let bt = Vec3::new(b, sign + n.y * n.y * a, -n.y);
    (t, bt)
}

/// The importance-sampling energy table of `C_J = c_j_theta x c_j_phi` cells over the hemisphere
/// of `normal`: cell `row * c_j_phi + col` (theta-major; cell 0 is nearest the normal at phi 0)
/// holds the summed luminance of the accepted photons arriving from it, as fp16.
///
/// Each photon's arrival direction `w = -omega_in` is expressed in [`local_frame`]`(n)`: `w_z =
/// w . n`, `w_x = w . t`, `w_y = w . b`. Photons with `w_z <= 0` (from behind) are skipped.
/// `row = floor((1 - w_z^2) c_j_theta)` (cells uniform in `cos^2 theta`, i.e. equal projected
/// solid angle: a cosine-weighted sample `(u, v)` lands in cell `(floor(u c_theta), floor(v
/// c_phi))` via `cos theta = sqrt(1 - u)`), `col = floor(phi / (2 pi) c_j_phi)` with `phi =
/// atan2(w_y, w_x)` in `[0, 2 pi)`; both clamped to the last cell. Sums in f32, one
/// `Fp16::from_f32` per cell.
pub fn energy_table(result: &GatherResult, normal: Vec3, params: &Params) -> Vec<Fp16> {
    let (ct, cp) = (params.c_j_theta, params.c_j_phi);
    let mut acc = vec![0f32; params.c_j()];
    let n = normal.normalize_or_zero();
    if n == Vec3::ZERO || acc.is_empty() {
        return vec![Fp16::ZERO; acc.len()];
    }
    let (t, b) = local_frame(n);
    for nb in &result.neighbours {
        let w = -nb.photon.dir().decode().as_vec3();
        let wz = w.dot(n);
        if wz <= 0.0 {
            continue;
        }
        let u = (1.0 - wz * wz).clamp(0.0, 1.0);
        let row = ((u * ct as f32) as usize).min(ct - 1);
        let mut phi = w.dot(b).atan2(w.dot(t));
        if phi < 0.0 {
            phi += TAU;
        }
        let col = ((phi / TAU * cp as f32) as usize).min(cp - 1);
        acc[row * cp + col] += luminance(nb.photon.power());
    }
    acc.into_iter().map(Fp16::from_f32).collect()
}

/// The `Ravg` of the nearest accepted photon that carries one, with its heap node: the first in
/// the result's `(dist2, node)` order.
pub fn nearest_ravg(result: &GatherResult) -> Option<(u64, Fp16)> {
    result
        .neighbours
        .iter()
        .find_map(|n| n.photon.ravg().map(|r| (n.node, r)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal() {
        for n in [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(0.3, -0.4, 0.5).normalize(),
            Vec3::new(-1e-4, 1e-4, -1.0).normalize(),
        ] {
            let (t, b) = local_frame(n);
            assert!(t.dot(b).abs() < 1e-5 && t.dot(n).abs() < 1e-5 && b.dot(n).abs() < 1e-5);
            assert!((t.length() - 1.0).abs() < 1e-5 && (b.length() - 1.0).abs() < 1e-5);
            assert!((t.cross(b) - n).length() < 1e-5);
        }
    }
}
