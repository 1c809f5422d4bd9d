//! Photon paths: the lights prepared for emission, the specular objects' bounding spheres that
//! caustic photons are aimed at, and the [`Tracer`] that follows a photon through Lambertian,
//! mirror and dielectric surfaces and estimates `R_avg`. Partners: `maps.rs` (the passes that
//! run it), `photon_map/trace.rs` (the options and counters).

use glam::DVec3;

use super::maps::chunked;
use super::{MapStats, EPS_REL_COORD, EPS_REL_EXTENT};
use crate::num::PositionFrame;
use crate::ray_caster::bvh::Bvh;
use crate::ray_caster::geometry::{Hit, Ray, Shape};
use crate::sampling::{cosine_hemisphere, fresnel_dielectric, reflect, to_world, Domain, Stream};
use crate::scene::{MaterialKind, Scene};

/// A light prepared for emission.
pub(super) struct Emitter {
    /// Cumulative selection probability up to and including this light.
    pub(super) cdf: f64,
    /// Selection probability (luminance power / total luminance power).
    pub(super) prob: f64,
    /// Flux, RGB.
    pub(super) power: DVec3,
    /// The quad's triangles `(c0, c1, c2)`, `(c0, c2, c3)`.
    pub(super) tris: [[DVec3; 3]; 2],
    /// Fraction of the quad's area in the first triangle.
    pub(super) split: f64,
    /// Emitting side.
    pub(super) normal: DVec3,
}

/// A stored photon before quantisation.
#[derive(Clone, Copy, Debug)]
pub(super) struct RawPhoton {
    pub(super) pos: DVec3,
    pub(super) power: DVec3,
    pub(super) dir: DVec3,
    /// Surface normal on the side the photon arrived from.
    pub(super) normal: DVec3,
}

#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Pass {
    Global,
    Caustic,
}

/// How caustic photons leave the lights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum CausticEmission {
    /// Like global photons (cosine-distributed); only caustic paths are kept.
    #[cfg_attr(not(test), allow(dead_code))]
    Uniform,
    /// Towards the specular objects' bounding spheres, power corrected by `cos / (pi pdf)`.
    Aimed,
}

/// A bounding sphere of a specular object: caustic photons are aimed at these.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Target {
    pub(super) centre: DVec3,
    pub(super) radius: f64,
}

/// One target's cone seen from an emission point.
#[derive(Clone, Copy, Debug)]
pub(super) struct Cone {
    pub(super) axis: DVec3,
    /// Cosine of the half angle (-1: the point is inside the sphere, the cone is everything).
    pub(super) cos_max: f64,
    /// Solid angle `2 pi (1 - cos_max)`.
    pub(super) solid_angle: f64,
}

impl Cone {
    pub(super) fn contains(&self, d: DVec3) -> bool {
        self.cos_max <= -1.0 || d.dot(self.axis) >= self.cos_max
    }
}

pub(super) struct Tracer<'a> {
    pub(super) scene: &'a Scene,
    pub(super) bvh: Bvh,
    pub(super) emitters: Vec<Emitter>,
    pub(super) eps: f64,
    pub(super) max_depth: u32,
    pub(super) seed: u64,
    pub(super) caustic_emission: CausticEmission,
    pub(super) targets: Vec<Target>,
}

/// The bounding spheres of the scene's specular objects (geometry entries and lights with a
/// mirror or dielectric material): a sphere's own sphere, otherwise the sphere around the
/// bounding box of the object's primitives; enlarged by `slack` against rounding.
pub(super) fn specular_targets(scene: &Scene, slack: f64) -> Vec<Target> {
    let specular = |m: usize| !matches!(scene.materials()[m].kind, MaterialKind::Lambertian { .. });
    let ranges = scene
        .objects()
        .iter()
        .filter(|o| specular(o.material))
        .map(|o| o.prims.clone())
        .chain(
            scene
                .lights()
                .iter()
                .filter(|l| l.material.is_some_and(specular))
                .map(|l| l.prims.clone()),
        );
    let prims = scene.primitives();
    ranges
        .filter(|r| !r.is_empty())
        .map(|r| {
            let target = match (r.len(), prims[r.start].shape) {
                (1, Shape::Sphere(sp)) => Target {
                    centre: sp.centre.as_dvec3(),
                    radius: f64::from(sp.radius),
                },
                _ => {
                    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
                    for p in &prims[r] {
                        let (a, b) = p.bounds();
                        lo = lo.min(a.as_dvec3());
                        hi = hi.max(b.as_dvec3());
                    }
                    Target {
                        centre: (lo + hi) * 0.5,
                        radius: (hi - lo).length() * 0.5,
                    }
                }
            };
            Target {
                radius: target.radius * (1.0 + 1e-6) + slack,
                ..target
            }
        })
        .collect()
}

/// Ray-origin offset along the normal when a path leaves a surface:
/// `max(1e-5 x extent, 2^-20 x largest |coordinate| of the bounds)` (below one position step,
/// above the f32 rounding of hit points).
pub(super) fn ray_epsilon(scene: &Scene, frame: &PositionFrame) -> f64 {
    let (lo, hi) = scene.bounds();
    let coord = lo.abs().max(hi.abs()).max_element();
    (EPS_REL_EXTENT * frame.extent()).max(EPS_REL_COORD * coord)
}

/// Uniform point on a triangle from two uniforms.
pub(super) fn triangle_point(t: &[DVec3; 3], u: f64, v: f64) -> DVec3 {
    let su = u.sqrt();
    t[0] * (1.0 - su) + t[1] * (su * (1.0 - v)) + t[2] * (su * v)
}

impl Tracer<'_> {
    /// Light index for a uniform `u`: the first light with `u < cdf`.
    pub(super) fn pick(&self, u: f64) -> &Emitter {
        self.emitters
            .iter()
            .find(|e| u < e.cdf)
            .unwrap_or_else(|| &self.emitters[self.emitters.len() - 1])
    }

    pub(super) fn hit(&self, origin: DVec3, dir: DVec3) -> Option<Hit> {
        let ray = Ray::new(origin.as_vec3(), dir.as_vec3());
        self.bvh.intersect(&ray, 0.0, f32::INFINITY)
    }

    /// Traces photon `index` of a pass of `emitted` photons.
    pub(super) fn trace(
        &self,
        pass: Pass,
        index: u64,
        emitted: u64,
        out: &mut Vec<RawPhoton>,
        st: &mut MapStats,
    ) {
        let domain = match pass {
            Pass::Global => Domain::GlobalPhotons,
            Pass::Caustic => Domain::CausticPhotons,
        };
        let mut s = Stream::new(self.seed, domain, index);
        st.emitted += 1;
        // Emission: light by luminance power, point uniform on the quad, cosine direction on
        // the emitting side (caustic pass: aimed at the specular objects instead).
        let e = self.pick(s.next_f64());
        let (ut, u, v) = (s.next_f64(), s.next_f64(), s.next_f64());
        let tri = if ut < e.split { &e.tris[0] } else { &e.tris[1] };
        let start = triangle_point(tri, u, v);
        let mut power = e.power / (emitted as f64 * e.prob);
        let mut dir = if pass == Pass::Caustic && self.caustic_emission == CausticEmission::Aimed {
            match self.aim(start, e.normal, &mut s) {
                Some((d, weight)) => {
                    power *= weight;
                    d
                }
                None => {
                    st.discarded += 1;
                    return;
                }
            }
        } else {
            cosine_hemisphere(e.normal, s.next_2d())
        };
        let mut origin = start + e.normal * self.eps;
        let materials = self.scene.materials();
        let mut depth = 0u32;
        loop {
            if depth == self.max_depth {
                st.capped += 1;
                return;
            }
            let Some(hit) = self.hit(origin, dir) else {
                st.escaped += 1;
                return;
            };
            st.bounces += 1;
            depth += 1;
            let p = hit.point.as_dvec3();
            let n = hit.normal.as_dvec3().normalize_or_zero();
            let n = if n == DVec3::ZERO { -dir } else { n };
            let nf = if dir.dot(n) < 0.0 { n } else { -n };
            match materials[hit.material as usize].kind {
                MaterialKind::Lambertian { reflectance } => {
                    // Global: every diffuse hit. Caustic: the first diffuse hit after at least
                    // one specular bounce (a first hit at depth 1 is `L D`).
                    let store = pass == Pass::Global || depth >= 2;
                    if store {
                        out.push(RawPhoton {
                            pos: p,
                            power,
                            dir,
                            normal: nf,
                        });
                        st.stored += 1;
                    }
                    if pass == Pass::Caustic {
                        if !store {
                            st.discarded += 1;
                        }
                        return;
                    }
                    let q = reflectance.max_element();
                    if s.next_f64() >= q {
                        st.absorbed += 1;
                        return;
                    }
                    power = power * reflectance / q;
                    dir = cosine_hemisphere(nf, s.next_2d());
                    origin = p + nf * self.eps;
                }
                MaterialKind::Mirror { reflectance } => {
                    power *= reflectance;
                    if power.max_element() <= 0.0 {
                        st.absorbed += 1;
                        return;
                    }
                    dir = reflect(dir, n).normalize();
                    origin = p + nf * self.eps;
                }
                MaterialKind::Dielectric { ior } => {
                    let (r, t) = fresnel_dielectric(dir, n, ior);
                    match t {
                        Some(t) if s.next_f64() >= r => {
                            dir = t;
                            origin = p - nf * self.eps;
                        }
                        _ => {
                            dir = reflect(dir, n).normalize();
                            origin = p + nf * self.eps;
                        }
                    }
                }
            }
        }
    }

    /// An aimed caustic emission direction from light point `x` with normal `n` and its power
    /// weight `(cos / pi) / pdf`: a target is chosen with probability proportional to its cone's
    /// solid angle (targets entirely behind the light's plane are skipped), the direction is
    /// uniform in its cone, and `pdf` is the mixture density of all cones containing it. `None`
    /// (three or fewer uniforms used) when no target is in front of the light or the direction
    /// points behind it: such a photon cannot start a caustic path.
    pub(super) fn aim(&self, x: DVec3, n: DVec3, s: &mut Stream) -> Option<(DVec3, f64)> {
        let cones: Vec<Cone> = self
            .targets
            .iter()
            .filter_map(|t| {
                let v = t.centre - x;
                let d2 = v.length_squared();
                let r2 = t.radius * t.radius;
                if v.dot(n) <= -t.radius {
                    return None;
                }
                if d2 <= r2 {
                    return Some(Cone {
                        axis: n,
                        cos_max: -1.0,
                        solid_angle: 4.0 * std::f64::consts::PI,
                    });
                }
                let sin2 = r2 / d2;
                let cos_max = (1.0 - sin2).sqrt();
                // 1 - cos_max without cancellation.
                let one_minus = sin2 / (1.0 + cos_max);
                Some(Cone {
                    axis: v / d2.sqrt(),
                    cos_max,
                    solid_angle: std::f64::consts::TAU * one_minus,
                })
            })
            .collect();
        let total: f64 = cones.iter().map(|c| c.solid_angle).sum();
        if cones.is_empty() || !total.is_normal() {
            return None;
        }
        let u = s.next_f64() * total;
        let mut acc = 0.0;
        let k = cones
            .iter()
            .position(|c| {
                acc += c.solid_angle;
                u < acc
            })
            .unwrap_or(cones.len() - 1);
        let c = cones[k];
        let (u1, u2) = s.next_2d();
        let cos_t = 1.0 - u1 * (c.solid_angle / std::f64::consts::TAU);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let phi = std::f64::consts::TAU * u2;
        let d = to_world(
            c.axis,
            DVec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t),
        );
        let d = d.normalize();
        let cos_n = d.dot(n);
        if cos_n <= 0.0 {
            return None;
        }
        // Mixture pdf: cone j is chosen with probability solid_angle_j / total and has density
        // 1 / solid_angle_j inside, so pdf = (number of cones containing d) / total.
        let count = cones
            .iter()
            .enumerate()
            .filter(|&(j, cj)| j == k || cj.contains(d))
            .count();
        Some((d, cos_n / std::f64::consts::PI * total / count as f64))
    }

    /// Traces photons `lo..hi` of a pass of `emitted`.
    pub(super) fn trace_range(
        &self,
        pass: Pass,
        lo: u64,
        hi: u64,
        emitted: u64,
    ) -> (Vec<RawPhoton>, MapStats) {
        let mut out = Vec::new();
        let mut st = MapStats::default();
        for i in lo..hi {
            self.trace(pass, i, emitted, &mut out, &mut st);
        }
        (out, st)
    }

    /// Traces a whole pass, in parallel chunks, concatenated in photon index order.
    pub(super) fn trace_pass(&self, pass: Pass, emitted: u64) -> (Vec<RawPhoton>, MapStats) {
        let parts = chunked(emitted, |lo, hi| self.trace_range(pass, lo, hi, emitted));
        let mut photons = Vec::with_capacity(parts.iter().map(|(p, _)| p.len()).sum());
        let mut st = MapStats::default();
        for (p, s) in parts {
            photons.extend(p);
            st.add(&s);
        }
        (photons, st)
    }

    /// Harmonic mean distance from `ph` to the scene over `rays` cosine-distributed rays about
    /// its normal (stream `(seed, Ravg, index)`); escaping rays count as `escape`, each distance
    /// is clamped below at the ray offset.
    pub(super) fn ravg(&self, ph: &RawPhoton, index: u64, rays: u32, escape: f64) -> f64 {
        let mut s = Stream::new(self.seed, Domain::Ravg, index);
        let origin = ph.pos + ph.normal * self.eps;
        let mut inv = 0.0;
        for _ in 0..rays {
            let d = cosine_hemisphere(ph.normal, s.next_2d());
            let dist = match self.hit(origin, d) {
                Some(h) => (h.t * d.as_vec3().length()).into(),
                None => escape,
            };
            inv += 1.0 / f64::max(dist, self.eps);
        }
        f64::from(rays) / inv
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_points_are_inside() {
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let mut s = Stream::new(1, Domain::Reference, 0);
        let mut mean = DVec3::ZERO;
        for _ in 0..10_000 {
            let p = triangle_point(&t, s.next_f64(), s.next_f64());
            assert!(p.x >= 0.0 && p.y >= 0.0 && p.x + p.y <= 1.0 + 1e-12);
            mean += p / 10_000.0;
        }
        // The centroid (1/3, 1/3).
        assert!(
            (mean - DVec3::new(1.0, 1.0, 0.0) / 3.0).length() < 0.01,
            "{mean}"
        );
    }
}
