//! Converged-reference renderer: unbiased f64 path tracing of a [`Scene`] (`docs/reference.md`).
//!
//! The photon-mapped images of the accelerator are biased; this renderer gives the image they
//! are measured against (the shared Cornell-box reference asks for unbiased path tracing, paths
//! of any length with Russian roulette, box-filtered pixels).
//!
//! Estimator, per pixel sample:
//! - the eye ray goes through a uniformly random position inside the pixel (box filter: the
//!   pixel value is the radiance averaged over the pixel's square,
//!   [`Camera::direction`](crate::scene::Camera::direction)); the first `floor(sqrt(spp))^2`
//!   samples are jittered-stratified over the pixel (each still uniform over the square);
//! - intersection is the ray caster's f32 BVH ([`Bvh::intersect`], [`Bvh::occluded_between`]);
//!   hit points and normals are converted to f64 and all shading is f64;
//! - Lambertian (two-sided: shaded on the side the ray arrives from): next-event estimation to
//!   one light point (light chosen with probability proportional to its power, point uniform by
//!   area over the quad, one-sided emission, visibility by a shadow ray), then a
//!   cosine-distributed continuation (weight `reflectance`);
//! - mirror: perfect reflection, weight `reflectance`;
//! - dielectric: reflection with the Fresnel probability `R`, refraction otherwise (weight 1);
//! - emission is added only where next-event estimation did not already count it: on eye rays
//!   and on rays leaving mirror or dielectric vertices (no MIS: every BSDF is Lambertian or a
//!   delta, so light sampling alone is a complete, unbiased split of the integral);
//! - Russian roulette from the fourth vertex on (the first three bounces are always traced):
//!   survival probability `clamp(max(throughput), 0.05, 0.95)`, survivors divided by it. There
//!   is no depth limit; since the survival probability is at most 0.95 every path ends.
//!
//! Determinism: pixel `(i, j)` draws every number from
//! `Stream::new(seed, Domain::Reference, j * width + i)` and sums its samples in order, so the
//! image is bit-identical for any number of rayon threads.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::image_io::Image;
use crate::ray_caster::bvh::Bvh;
use crate::ray_caster::geometry::Ray;
use crate::sampling::{cosine_hemisphere, fresnel_dielectric, luminance, reflect, Domain, Stream};
use crate::scene::{Light, MaterialKind, Scene};

/// Bounces always traced before Russian roulette starts.
pub const RR_START: u32 = 3;
/// Lower clamp of the Russian-roulette survival probability.
pub const RR_MIN: f64 = 0.05;
/// Upper clamp of the Russian-roulette survival probability (makes every path finite).
pub const RR_MAX: f64 = 0.95;

/// Ray-origin offset along the normal, relative to the scene's bounding-box diagonal.
const OFFSET_REL_SCENE: f64 = 2.0e-5;
/// Ray-origin offset along the normal, relative to the hit point's largest coordinate.
const OFFSET_REL_POINT: f64 = 1.0e-5;

/// One light prepared for sampling and for f64 intersection.
struct LightSampler {
    /// The quad's two triangles, oriented like the quad.
    tris: [[DVec3; 3]; 2],
    /// Probability of choosing the first triangle (its share of the quad's area).
    first_share: f64,
    /// Area of the quad (sum of the triangles' areas).
    area: f64,
    /// Emitting side.
    normal: DVec3,
    /// Emitted radiance.
    radiance: DVec3,
    /// Whether the light is geometry (has primitives the BVH finds); otherwise it is found by
    /// intersecting its quad directly.
    is_geometry: bool,
}

fn tri_area(t: &[DVec3; 3]) -> f64 {
    0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length()
}

impl LightSampler {
    fn new(l: &Light) -> Self {
        let tris = l.quad.triangles();
        let (a0, a1) = (tri_area(&tris[0]), tri_area(&tris[1]));
        Self {
            tris,
            first_share: a0 / (a0 + a1),
            area: a0 + a1,
            normal: l.normal(),
            radiance: l.radiance,
            is_geometry: !l.prims.is_empty(),
        }
    }

    /// A point uniformly distributed by area over the quad (pdf `1 / area`).
    fn sample(&self, pick: f64, u: (f64, f64)) -> DVec3 {
        let t = if pick < self.first_share {
            &self.tris[0]
        } else {
            &self.tris[1]
        };
        let su = u.0.sqrt();
        let b0 = 1.0 - su;
        let b1 = u.1 * su;
        t[0] * b0 + t[1] * b1 + t[2] * (1.0 - b0 - b1)
    }

    /// Ray parameter of the nearest crossing of the quad with `0 < t < t_max` (either side).
    fn intersect(&self, o: DVec3, d: DVec3, t_max: f64) -> Option<f64> {
        self.tris
            .iter()
            .filter_map(|t| {
                let e1 = t[1] - t[0];
                let e2 = t[2] - t[0];
                let p = d.cross(e2);
                let det = e1.dot(p);
                if det == 0.0 {
                    return None;
                }
                let inv = 1.0 / det;
                let s = o - t[0];
                let u = s.dot(p) * inv;
                let q = s.cross(e1);
                let v = d.dot(q) * inv;
                let t = e2.dot(q) * inv;
                (u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && t < t_max).then_some(t)
            })
            .reduce(f64::min)
    }
}

/// Everything a path needs that does not change between paths.
struct Tracer<'a> {
    scene: &'a Scene,
    bvh: Bvh,
    lights: Vec<LightSampler>,
    /// Cumulative light-selection probabilities (by power luminance), last entry 1.
    light_cdf: Vec<f64>,
    /// Light-selection probabilities.
    light_pick: Vec<f64>,
    /// For every primitive, the light it belongs to.
    prim_light: Vec<Option<usize>>,
    offset_scene: f64,
}

impl<'a> Tracer<'a> {
    fn new(scene: &'a Scene) -> Self {
        let lights: Vec<LightSampler> = scene.lights().iter().map(LightSampler::new).collect();
        let weights: Vec<f64> = lights
            .iter()
            .map(|l| luminance(l.radiance) * l.area)
            .collect();
        let total: f64 = weights.iter().sum();
        let light_pick: Vec<f64> = weights.iter().map(|w| w / total).collect();
        let mut acc = 0.0;
        let mut light_cdf: Vec<f64> = light_pick
            .iter()
            .map(|p| {
                acc += p;
                acc
            })
            .collect();
        if let Some(last) = light_cdf.last_mut() {
            *last = 1.0;
        }
        let (lo, hi) = scene.bounds();
        Self {
            scene,
            bvh: scene.bvh(),
            lights,
            light_cdf,
            light_pick,
            prim_light: scene
                .primitives()
                .iter()
                .map(|p| p.light.map(|l| l as usize))
                .collect(),
            offset_scene: OFFSET_REL_SCENE * (hi - lo).length(),
        }
    }

    fn offset(&self, p: DVec3) -> f64 {
        self.offset_scene + OFFSET_REL_POINT * p.abs().max_element()
    }

    /// Radiance emitted towards the ray's origin by the first emitter along `o + t d` before
    /// `t_hit` (the light the BVH hit, `hit_light`, or a light that is not geometry).
    fn emitted(&self, o: DVec3, d: DVec3, t_hit: f64, hit_light: Option<usize>) -> DVec3 {
        let mut best: Option<(f64, usize)> = None;
        for (i, l) in self.lights.iter().enumerate() {
            if l.is_geometry {
                continue;
            }
            let limit = best.map_or(t_hit, |(t, _)| t);
            if let Some(t) = l.intersect(o, d, limit) {
                best = Some((t, i));
            }
        }
        match best.map(|(_, i)| i).or(hit_light) {
            Some(i) if d.dot(self.lights[i].normal) < 0.0 => self.lights[i].radiance,
            _ => DVec3::ZERO,
        }
    }

    /// Next-event estimate of the radiance reflected by a Lambertian point `x` (normal `n`
    /// facing the incoming ray, BRDF `rho / pi`) from one sampled light point.
    fn direct(&self, x: DVec3, n: DVec3, rho: DVec3, rng: &mut Stream, rays: &mut u64) -> DVec3 {
        let pick = rng.next_f64();
        let tri = rng.next_f64();
        let u = rng.next_2d();
        if self.lights.is_empty() {
            return DVec3::ZERO;
        }
        let li = self.light_cdf.partition_point(|&c| c <= pick);
        let li = li.min(self.lights.len() - 1);
        let light = &self.lights[li];
        let y = light.sample(tri, u);
        let d = y - x;
        let dist2 = d.length_squared();
        let dist = dist2.sqrt();
        if dist == 0.0 {
            return DVec3::ZERO;
        }
        let w = d / dist;
        let cos_x = n.dot(w);
        let cos_l = -light.normal.dot(w);
        if cos_x <= 0.0 || cos_l <= 0.0 {
            return DVec3::ZERO;
        }
        let eps = self.offset(x);
        let origin = x + n * eps;
        let dir = y - origin;
        let t_max = 1.0 - eps / dist;
        if t_max <= 0.0 {
            return DVec3::ZERO;
        }
        let shadow = Ray::new(origin.as_vec3(), dir.as_vec3());
        *rays += 1;
        if self.bvh.occluded_between(&shadow, 0.0, t_max as f32) {
            return DVec3::ZERO;
        }
        // f * Le * cos_x * cos_l / dist^2 / pdf, pdf = pick / area.
        let g = cos_x * cos_l / dist2 * light.area / self.light_pick[li];
        rho * light.radiance * (g / std::f64::consts::PI)
    }

    /// One path's radiance along the eye ray `o + t d` (`d` unit): the whole, and its direct
    /// part (what arrives before the path leaves its first diffuse vertex: emission seen along
    /// the eye ray and its specular bounces, and the next-event estimate at the first diffuse
    /// vertex; the rest is indirect light, caustics included). `rays` counts the rays cast
    /// (path segments and shadow rays).
    fn radiance(
        &self,
        mut o: DVec3,
        mut d: DVec3,
        rng: &mut Stream,
        rays: &mut u64,
    ) -> (DVec3, DVec3) {
        let mut sum = DVec3::ZERO;
        let mut direct = None;
        let mut beta = DVec3::ONE;
        let mut count_emission = true;
        let mut depth = 0u32;
        loop {
            let ray = Ray::new(o.as_vec3(), d.as_vec3());
            *rays += 1;
            let hit = self.bvh.intersect(&ray, 0.0, f32::INFINITY);
            if count_emission {
                let (t_hit, hit_light) = match &hit {
                    Some(h) => (f64::from(h.t), self.prim_light[h.prim as usize]),
                    None => (f64::INFINITY, None),
                };
                sum += beta * self.emitted(o, d, t_hit, hit_light);
            }
            let Some(hit) = hit else {
                break;
            };
            let p = vec3(hit.point);
            let ng = vec3(hit.normal);
            let kind = self.scene.materials()[hit.material as usize].kind;
            let next = match kind {
                MaterialKind::Lambertian { reflectance } => {
                    let n = if d.dot(ng) < 0.0 { ng } else { -ng };
                    sum += beta * self.direct(p, n, reflectance, rng, rays);
                    direct.get_or_insert(sum);
                    beta *= reflectance;
                    count_emission = false;
                    cosine_hemisphere(n, rng.next_2d())
                }
                MaterialKind::Mirror { reflectance } => {
                    beta *= reflectance;
                    count_emission = true;
                    reflect(d, ng)
                }
                MaterialKind::Dielectric { ior } => {
                    let (r, t) = fresnel_dielectric(d, ng, ior);
                    count_emission = true;
                    let choose = rng.next_f64();
                    match t {
                        Some(t) if choose >= r => t,
                        _ => reflect(d, ng),
                    }
                }
            };
            if beta.max_element() <= 0.0 {
                break;
            }
            depth += 1;
            if depth > RR_START {
                let q = beta.max_element().clamp(RR_MIN, RR_MAX);
                if rng.next_f64() >= q {
                    break;
                }
                beta /= q;
            }
            let side = if next.dot(ng) >= 0.0 { ng } else { -ng };
            o = p + side * self.offset(p);
            d = next.normalize();
        }
        (sum, direct.unwrap_or(sum))
    }
}

/// Position of sample `k` inside the pixel's unit square from two uniforms `u`: jittered
/// stratification on an `m x m` grid for the first `m^2` samples (`m = floor(sqrt(spp))`),
/// uniform over the whole square for the rest. Every sample on its own is uniform over the
/// square, so the mean stays an unbiased box-filter estimate; the strata only lower the
/// variance at edges (the light's border above all).
fn pixel_position(k: u32, m: u32, u: (f64, f64)) -> (f64, f64) {
    if k < m * m {
        let m_f = f64::from(m);
        (
            (f64::from(k % m) + u.0) / m_f,
            (f64::from(k / m) + u.1) / m_f,
        )
    } else {
        u
    }
}

fn vec3(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

/// A reference render split into its components, with its cost.
pub struct ReferenceSplit {
    /// The image (the mean of every pixel's samples).
    pub image: Image,
    /// Its direct part (see [`Tracer::radiance`]): emission seen along the eye ray and its
    /// specular bounces, and next-event estimation at the first diffuse vertex. The indirect
    /// part is `image - direct`.
    pub direct: Image,
    /// Rays cast: path segments and shadow rays.
    pub rays: u64,
}

/// Renders `scene` (its camera's size) with `spp` path samples per pixel; the pixel value is
/// the mean of its samples (linear RGB radiance). `seed` keys the random streams (pass
/// `scene.run().render_seed` for the scene's own). `progress`, if given, is called after every
/// finished row with `(samples done, samples in total)`, from whichever thread finished it
/// (calls from different threads may interleave).
pub fn render_reference(
    scene: &Scene,
    spp: u32,
    seed: u64,
    progress: Option<&(dyn Fn(u64, u64) + Sync)>,
) -> Image {
    render_reference_split(scene, spp, seed, progress).image
}

/// [`render_reference`] with the direct part and the rays cast (the same image, bit for bit).
pub fn render_reference_split(
    scene: &Scene,
    spp: u32,
    seed: u64,
    progress: Option<&(dyn Fn(u64, u64) + Sync)>,
) -> ReferenceSplit {
    let cam = *scene.camera();
    let (w, h) = (cam.width, cam.height);
    let mut img = Image::new(w, h);
    let mut direct = Image::new(w, h);
    if w == 0 || h == 0 {
        return ReferenceSplit {
            image: img,
            direct,
            rays: 0,
        };
    }
    let tracer = Tracer::new(scene);
    let strata = spp.isqrt();
    let origin = cam.position;
    let row_samples = u64::from(w) * u64::from(spp);
    let total = row_samples * u64::from(h);
    let done = AtomicU64::new(0);
    let rays = AtomicU64::new(0);
    img.pixels
        .par_chunks_mut(w as usize)
        .zip(direct.pixels.par_chunks_mut(w as usize))
        .enumerate()
        .for_each(|(j, (row, drow))| {
            let mut row_rays = 0u64;
            for (i, (px, dpx)) in row.iter_mut().zip(drow.iter_mut()).enumerate() {
                let index = j as u64 * u64::from(w) + i as u64;
                let mut rng = Stream::new(seed, Domain::Reference, index);
                let mut acc = DVec3::ZERO;
                let mut dacc = DVec3::ZERO;
                for k in 0..spp {
                    let (u, v) = pixel_position(k, strata, rng.next_2d());
                    let d = cam.direction(i as f64 + u, j as f64 + v);
                    let (l, ld) = tracer.radiance(origin, d, &mut rng, &mut row_rays);
                    acc += l;
                    dacc += ld;
                }
                let n = f64::from(spp.max(1));
                let (mean, dmean) = if spp > 0 {
                    (acc / n, dacc / n)
                } else {
                    (DVec3::ZERO, DVec3::ZERO)
                };
                *px = mean.as_vec3().to_array();
                *dpx = dmean.as_vec3().to_array();
            }
            rays.fetch_add(row_rays, Ordering::Relaxed);
            let now = done.fetch_add(row_samples, Ordering::Relaxed) + row_samples;
            if let Some(f) = progress {
                f(now, total);
            }
        });
    ReferenceSplit {
        image: img,
        direct,
        rays: rays.into_inner(),
    }
}
