//! Photon tracing (see `docs/photon_map.md`, "Photon tracing"): emission from the scene's
//! one-sided quad lights, bounces through Lambertian, mirror and dielectric surfaces, and the two
//! maps of Jensen's method that the photon gatherer reads (seed section 7.3.4): the indirect
//! (global) map, whose photons also carry the precomputed `R_avg` that the
//! importance-sampling/Ravg gather returns, and the caustic map.
//!
//! Which paths go where (Heckbert's notation, `L` light, `S` specular, `D` diffuse):
//!
//! - **global map**: a photon at every diffuse hit of a path `L (S|D)* D`, the first hit straight
//!   from the light included. The global map is read only by final gathers at the secondary
//!   hits `y_i`, where it must give all the light leaving `y_i`, direct light at `y_i` first of
//!   all; direct light at the visible point `x` is computed with shadow rays and never read from
//!   the map. Caustic paths `L S+ D` are included too (Jensen's method: the caustic map is read
//!   only at `x`, so nothing is counted twice).
//! - **caustic map**: the first diffuse hit of a path `L S+ D` (at least one specular bounce
//!   since the light, then the first diffuse surface); the path ends there. Traced with its own
//!   emissions (`caustic_photons`), aimed at the bounding spheres of the specular objects (power
//!   corrected by `cos / (pi pdf)`, so the map is unbiased); paths whose first hit is diffuse are
//!   discarded. Only scenes with a mirror or dielectric primitive build one.
//!
//! Every photon `i` of a map draws from its own stream `Stream::new(seed, domain, i)` and `R_avg`
//! of stored global photon `j` from `Stream::new(seed, Domain::Ravg, j)`, so the maps are
//! identical for any number of threads.

use glam::DVec3;
use rayon::prelude::*;

use super::kdtree::{MapKind, PhotonMap, MAX_PHOTONS};
use super::record::Photon;
use super::PhotonError;
use crate::num::PositionFrame;
use crate::ray_caster::bvh::Bvh;
use crate::ray_caster::geometry::{Hit, Ray, Shape};
use crate::sampling::{
    cosine_hemisphere, fresnel_dielectric, luminance, reflect, to_world, Domain, Stream,
};
use crate::scene::{MaterialKind, RunParams, Scene};

/// Default [`TraceOptions::ravg_every`]: every 8th stored global photon carries `R_avg`.
pub const DEFAULT_RAVG_EVERY: u32 = 8;
/// Default [`TraceOptions::ravg_rays`]: rays per `R_avg` estimate.
pub const DEFAULT_RAVG_RAYS: u32 = 16;
/// Default [`TraceOptions::max_depth`]: surface hits per photon path.
pub const DEFAULT_MAX_DEPTH: u32 = 64;

/// Photons emitted per work item (the unit of parallel work; results are concatenated in photon
/// index order, so the chunk size does not change the result).
const CHUNK: u64 = 2048;

/// Ray-origin offset relative to the frame's extent (see [`ray_epsilon`]).
const EPS_REL_EXTENT: f64 = 1e-5;
/// Ray-origin offset relative to the largest absolute coordinate (about 8 f32 ulps).
const EPS_REL_COORD: f64 = 1.0 / (1u64 << 20) as f64;

/// What to trace.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TraceOptions {
    /// Seed of every photon's and every `R_avg` estimate's random stream.
    pub seed: u64,
    /// Photons emitted for the global map (>= 1).
    pub global_photons: u64,
    /// Photons emitted for the caustic map (0: no caustic map). Ignored (no caustic emission)
    /// when the scene has no specular primitive.
    pub caustic_photons: u64,
    /// Every `ravg_every`-th stored global photon (indices 0, N, 2N, ... of the build input)
    /// carries `R_avg`; 0 disables `R_avg`.
    pub ravg_every: u32,
    /// Cosine-distributed rays per `R_avg` estimate (>= 1 unless `ravg_every == 0`).
    pub ravg_rays: u32,
    /// Most surface hits a photon path may have (>= 1); a path still alive after that many is
    /// counted as capped.
    pub max_depth: u32,
}

impl TraceOptions {
    /// The run's `photon_seed`, `global_photons` and `caustic_photons` with the default
    /// [`DEFAULT_RAVG_EVERY`], [`DEFAULT_RAVG_RAYS`] and [`DEFAULT_MAX_DEPTH`].
    pub fn from_run(run: &RunParams) -> Self {
        Self {
            seed: run.photon_seed,
            global_photons: run.global_photons,
            caustic_photons: run.caustic_photons,
            ravg_every: DEFAULT_RAVG_EVERY,
            ravg_rays: DEFAULT_RAVG_RAYS,
            max_depth: DEFAULT_MAX_DEPTH,
        }
    }
}

impl Default for TraceOptions {
    /// [`TraceOptions::from_run`] of the documented `[run]` defaults.
    fn default() -> Self {
        Self::from_run(&RunParams::default())
    }
}

/// Counters of one map's tracing pass.
///
/// Every emitted path ends in exactly one way: global pass `absorbed + escaped + capped ==
/// emitted`; caustic pass `stored + discarded + absorbed + escaped + capped == emitted` (a
/// caustic path ends at its first diffuse hit, stored or discarded).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MapStats {
    /// Photons emitted from the lights.
    pub emitted: u64,
    /// Photons stored in the map.
    pub stored: u64,
    /// Surface hits of all paths (every intersection found, stored or not).
    pub bounces: u64,
    /// Paths ended by Russian roulette at a diffuse surface, or whose power became zero.
    pub absorbed: u64,
    /// Paths that left the scene (a ray that hits nothing).
    pub escaped: u64,
    /// Paths still alive after `max_depth` hits.
    pub capped: u64,
    /// Caustic pass only: paths that cannot be caustic paths, ended there: the first hit was
    /// diffuse, or the aimed emission found no specular object in front of the light or pointed
    /// behind it.
    pub discarded: u64,
}

impl MapStats {
    fn add(&mut self, o: &MapStats) {
        self.emitted += o.emitted;
        self.stored += o.stored;
        self.bounces += o.bounces;
        self.absorbed += o.absorbed;
        self.escaped += o.escaped;
        self.capped += o.capped;
        self.discarded += o.discarded;
    }
}

/// Counters of a [`trace_photons`] run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TraceStats {
    /// The global map's pass.
    pub global: MapStats,
    /// The caustic map's pass (all zero when no caustic map is traced).
    pub caustic: MapStats,
    /// Global photons that carry `R_avg`.
    pub ravg_photons: u64,
    /// `power_scale` of the global map's header.
    pub global_power_scale: f32,
    /// `power_scale` of the caustic map's header (`None`: no caustic map): the largest channel
    /// of the stored caustic photons' powers (aimed emission gives photons unequal powers), or
    /// the global rule if none was stored.
    pub caustic_power_scale: Option<f32>,
}

/// The traced maps.
#[derive(Clone, Debug, PartialEq)]
pub struct TracedMaps {
    /// The indirect (global) map, [`MapKind::Indirect`].
    pub global: PhotonMap,
    /// The caustic map, [`MapKind::Caustic`]; `None` when the scene has no specular primitive or
    /// `caustic_photons == 0`. (`Some` and empty if caustic photons were emitted but none was
    /// stored.)
    pub caustic: Option<PhotonMap>,
    /// The global map's photons before quantisation (scene units, unscaled power), in the
    /// order they were given to the map builder: what `--numerics f64` searches.
    pub global_f64: Vec<crate::gatherer::functional::FloatPhoton>,
    /// The caustic map's photons before quantisation.
    pub caustic_f64: Option<Vec<crate::gatherer::functional::FloatPhoton>>,
    /// Counters.
    pub stats: TraceStats,
}

/// Why photons cannot be traced.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum TraceError {
    /// The scene has no light.
    #[error("scene {file}: no lights, nothing emits photons")]
    NoLights {
        /// The scene's file name.
        file: String,
    },
    /// The lights' total power is zero (or not a positive finite number).
    #[error("scene {file}: the lights emit no power (total luminance power {power})")]
    ZeroPower {
        /// The scene's file name.
        file: String,
        /// Sum of the lights' luminance powers.
        power: f64,
    },
    /// More photons than a photon map can hold.
    #[error("{map:?} map: {count} photons exceed the map's limit of {max}")]
    TooManyPhotons {
        /// The map.
        map: MapKind,
        /// Photons requested (emitted) or stored.
        count: u64,
        /// [`MAX_PHOTONS`].
        max: u64,
    },
    /// An option has an impossible value.
    #[error("trace option {option} = {value} is invalid: {reason}")]
    Option {
        /// The option's name.
        option: &'static str,
        /// Its value.
        value: u64,
        /// What is wrong.
        reason: &'static str,
    },
    /// The power per emitted photon cannot be a map header's `power_scale`.
    #[error(
        "{map:?} map: power per photon {value} is not a positive normal f32 (light power too \
         small or too large for the number of photons)"
    )]
    PowerScale {
        /// The map.
        map: MapKind,
        /// The largest channel of the power per emitted photon.
        value: f64,
    },
    /// A photon or map could not be encoded.
    #[error(transparent)]
    Photon(#[from] PhotonError),
}

/// A light prepared for emission.
struct Emitter {
    /// Cumulative selection probability up to and including this light.
    cdf: f64,
    /// Selection probability (luminance power / total luminance power).
    prob: f64,
    /// Flux, RGB.
    power: DVec3,
    /// The quad's triangles `(c0, c1, c2)`, `(c0, c2, c3)`.
    tris: [[DVec3; 3]; 2],
    /// Fraction of the quad's area in the first triangle.
    split: f64,
    /// Emitting side.
    normal: DVec3,
}

/// A stored photon before quantisation.
#[derive(Clone, Copy, Debug)]
struct RawPhoton {
    pos: DVec3,
    power: DVec3,
    dir: DVec3,
    /// Surface normal on the side the photon arrived from.
    normal: DVec3,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Pass {
    Global,
    Caustic,
}

/// How caustic photons leave the lights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum CausticEmission {
    /// Like global photons (cosine-distributed); only caustic paths are kept.
    #[cfg_attr(not(test), allow(dead_code))]
    Uniform,
    /// Towards the specular objects' bounding spheres, power corrected by `cos / (pi pdf)`.
    Aimed,
}

/// A bounding sphere of a specular object: caustic photons are aimed at these.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Target {
    centre: DVec3,
    radius: f64,
}

/// One target's cone seen from an emission point.
#[derive(Clone, Copy, Debug)]
struct Cone {
    axis: DVec3,
    /// Cosine of the half angle (-1: the point is inside the sphere, the cone is everything).
    cos_max: f64,
    /// Solid angle `2 pi (1 - cos_max)`.
    solid_angle: f64,
}

impl Cone {
    fn contains(&self, d: DVec3) -> bool {
        self.cos_max <= -1.0 || d.dot(self.axis) >= self.cos_max
    }
}

struct Tracer<'a> {
    scene: &'a Scene,
    bvh: Bvh,
    emitters: Vec<Emitter>,
    eps: f64,
    max_depth: u32,
    seed: u64,
    caustic_emission: CausticEmission,
    targets: Vec<Target>,
}

/// The bounding spheres of the scene's specular objects (geometry entries and lights with a
/// mirror or dielectric material): a sphere's own sphere, otherwise the sphere around the
/// bounding box of the object's primitives; enlarged by `slack` against rounding.
fn specular_targets(scene: &Scene, slack: f64) -> Vec<Target> {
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
fn ray_epsilon(scene: &Scene, frame: &PositionFrame) -> f64 {
    let (lo, hi) = scene.bounds();
    let coord = lo.abs().max(hi.abs()).max_element();
    (EPS_REL_EXTENT * frame.extent()).max(EPS_REL_COORD * coord)
}

/// Uniform point on a triangle from two uniforms.
fn triangle_point(t: &[DVec3; 3], u: f64, v: f64) -> DVec3 {
    let su = u.sqrt();
    t[0] * (1.0 - su) + t[1] * (su * (1.0 - v)) + t[2] * (su * v)
}

impl Tracer<'_> {
    /// Light index for a uniform `u`: the first light with `u < cdf`.
    fn pick(&self, u: f64) -> &Emitter {
        self.emitters
            .iter()
            .find(|e| u < e.cdf)
            .unwrap_or_else(|| &self.emitters[self.emitters.len() - 1])
    }

    fn hit(&self, origin: DVec3, dir: DVec3) -> Option<Hit> {
        let ray = Ray::new(origin.as_vec3(), dir.as_vec3());
        self.bvh.intersect(&ray, 0.0, f32::INFINITY)
    }

    /// Traces photon `index` of a pass of `emitted` photons.
    fn trace(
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
    fn aim(&self, x: DVec3, n: DVec3, s: &mut Stream) -> Option<(DVec3, f64)> {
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
    fn trace_range(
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
    fn trace_pass(&self, pass: Pass, emitted: u64) -> (Vec<RawPhoton>, MapStats) {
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
    fn ravg(&self, ph: &RawPhoton, index: u64, rays: u32, escape: f64) -> f64 {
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

/// Runs `f(lo, hi)` over `0..n` in chunks of [`CHUNK`] indices on rayon's pool, results in
/// index order.
fn chunked<T, F>(n: u64, f: F) -> Vec<T>
where
    T: Send,
    F: Fn(u64, u64) -> T + Sync,
{
    let chunks = n.div_ceil(CHUNK);
    (0..chunks)
        .into_par_iter()
        .map(|c| f(c * CHUNK, ((c + 1) * CHUNK).min(n)))
        .collect()
}

fn check_count(map: MapKind, count: u64) -> Result<(), TraceError> {
    if count > MAX_PHOTONS as u64 {
        return Err(TraceError::TooManyPhotons {
            map,
            count,
            max: MAX_PHOTONS as u64,
        });
    }
    Ok(())
}

/// The header `power_scale` of a map of `emitted` photons: the largest channel of the power per
/// emitted photon over all lights (`max_l max_c P_l,c / (emitted p_l)`), so that stored powers
/// are at most 1 and the emitted photons' largest channel is exactly 1.
fn power_scale(map: MapKind, emitters: &[Emitter], emitted: u64) -> Result<f32, TraceError> {
    let value = emitters
        .iter()
        .map(|e| (e.power / (emitted as f64 * e.prob)).max_element())
        .fold(0.0, f64::max);
    scale_of(map, value)
}

/// `value` as a positive normal f32 power scale.
fn scale_of(map: MapKind, value: f64) -> Result<f32, TraceError> {
    let scale = value as f32;
    if !(scale.is_normal() && scale > 0.0) {
        return Err(TraceError::PowerScale { map, value });
    }
    Ok(scale)
}

fn float_photons(
    raw: &[RawPhoton],
    ravg: &[Option<f64>],
) -> Vec<crate::gatherer::functional::FloatPhoton> {
    raw.iter()
        .enumerate()
        .map(|(i, p)| crate::gatherer::functional::FloatPhoton {
            pos: p.pos,
            power: p.power,
            omega_in: p.dir,
            ravg: ravg.get(i).copied().flatten(),
        })
        .collect()
}

/// Quantises raw photons into a map.
fn build_map(
    frame: PositionFrame,
    kind: MapKind,
    raw: &[RawPhoton],
    ravg: &[Option<f64>],
    scale: f32,
) -> Result<PhotonMap, TraceError> {
    check_count(kind, raw.len() as u64)?;
    let inv = 1.0 / f64::from(scale);
    let photons = raw
        .iter()
        .zip(ravg)
        .map(|(p, &r)| {
            let pw = p.power * inv;
            Photon::from_world(
                &frame,
                p.pos,
                [pw.x as f32, pw.y as f32, pw.z as f32],
                p.dir,
                r,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(PhotonMap::build(frame, kind, photons)?.with_power_scale(scale)?)
}

/// Whether any primitive of the scene is a mirror or a dielectric.
pub fn has_specular(scene: &Scene) -> bool {
    scene.primitives().iter().any(|p| {
        !matches!(
            scene.materials()[p.material as usize].kind,
            MaterialKind::Lambertian { .. }
        )
    })
}

/// Traces the scene's photons into the global map (with `R_avg` on every
/// [`TraceOptions::ravg_every`]-th photon) and, if the scene has a specular primitive and
/// `caustic_photons > 0`, the caustic map. See the module documentation and
/// `docs/photon_map.md`, "Photon tracing".
pub fn trace_photons(scene: &Scene, opts: &TraceOptions) -> Result<TracedMaps, TraceError> {
    trace_with(scene, opts, CausticEmission::Aimed)
}

fn trace_with(
    scene: &Scene,
    opts: &TraceOptions,
    caustic_emission: CausticEmission,
) -> Result<TracedMaps, TraceError> {
    let option = |option, value: u64, reason| {
        Err(TraceError::Option {
            option,
            value,
            reason,
        })
    };
    if opts.global_photons == 0 {
        return option("global_photons", 0, "at least one photon must be emitted");
    }
    if opts.max_depth == 0 {
        return option("max_depth", 0, "a path needs at least one hit");
    }
    if opts.ravg_every > 0 && opts.ravg_rays == 0 {
        return option(
            "ravg_rays",
            0,
            "R_avg needs at least one ray (or ravg_every = 0)",
        );
    }
    check_count(MapKind::Indirect, opts.global_photons)?;
    check_count(MapKind::Caustic, opts.caustic_photons)?;
    let file = scene.file().to_string();
    if scene.lights().is_empty() {
        return Err(TraceError::NoLights { file });
    }
    let lum: Vec<f64> = scene
        .lights()
        .iter()
        .map(|l| luminance(l.power()).max(0.0))
        .collect();
    let total: f64 = lum.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return Err(TraceError::ZeroPower { file, power: total });
    }
    let mut acc = 0.0;
    let emitters = scene
        .lights()
        .iter()
        .zip(&lum)
        .map(|(l, &w)| {
            acc += w;
            let [t0, t1] = l.quad.triangles();
            let a0 = (t0[1] - t0[0]).cross(t0[2] - t0[0]).length();
            let a1 = (t1[1] - t1[0]).cross(t1[2] - t1[0]).length();
            Emitter {
                cdf: acc / total,
                prob: w / total,
                power: l.power(),
                tris: [t0, t1],
                split: a0 / (a0 + a1),
                normal: l.normal(),
            }
        })
        .filter(|e| e.prob > 0.0)
        .collect::<Vec<_>>();
    let frame = scene.position_frame();
    let eps = ray_epsilon(scene, &frame);
    let tracer = Tracer {
        scene,
        bvh: scene.bvh(),
        emitters,
        eps,
        max_depth: opts.max_depth,
        seed: opts.seed,
        caustic_emission,
        targets: specular_targets(scene, 4.0 * eps),
    };
    let mut stats = TraceStats::default();

    // Global map.
    let gscale = power_scale(MapKind::Indirect, &tracer.emitters, opts.global_photons)?;
    let (graw, gstats) = tracer.trace_pass(Pass::Global, opts.global_photons);
    check_count(MapKind::Indirect, graw.len() as u64)?;
    let escape = frame.extent();
    let ravg: Vec<Option<f64>> = if opts.ravg_every == 0 {
        vec![None; graw.len()]
    } else {
        let every = u64::from(opts.ravg_every);
        chunked(graw.len() as u64, |lo, hi| {
            (lo..hi)
                .map(|j| {
                    (j % every == 0)
                        .then(|| tracer.ravg(&graw[j as usize], j, opts.ravg_rays, escape))
                })
                .collect::<Vec<_>>()
        })
        .into_iter()
        .flatten()
        .collect()
    };
    stats.ravg_photons = ravg.iter().filter(|r| r.is_some()).count() as u64;
    let global = build_map(frame, MapKind::Indirect, &graw, &ravg, gscale)?;
    let global_f64 = float_photons(&graw, &ravg);
    drop(graw);
    stats.global = gstats;
    stats.global_power_scale = gscale;

    // Caustic map.
    let caustic = if opts.caustic_photons > 0 && has_specular(scene) {
        let (craw, cstats) = tracer.trace_pass(Pass::Caustic, opts.caustic_photons);
        let cscale = match craw
            .iter()
            .map(|p| p.power.max_element())
            .fold(0.0, f64::max)
        {
            m if m > 0.0 => scale_of(MapKind::Caustic, m)?,
            _ => power_scale(MapKind::Caustic, &tracer.emitters, opts.caustic_photons)?,
        };
        let none = vec![None; craw.len()];
        let map = build_map(frame, MapKind::Caustic, &craw, &none, cscale)?;
        stats.caustic = cstats;
        stats.caustic_power_scale = Some(cscale);
        Some((map, float_photons(&craw, &none)))
    } else {
        None
    };
    let (caustic, caustic_f64) = match caustic {
        Some((m, f)) => (Some(m), Some(f)),
        None => (None, None),
    };
    Ok(TracedMaps {
        global,
        caustic,
        global_f64,
        caustic_f64,
        stats,
    })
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

    fn caustic_powers(m: &TracedMaps) -> (DVec3, DVec3, usize) {
        let c = m.caustic.as_ref().expect("a caustic map");
        let scale = f64::from(c.power_scale());
        let frame = c.frame();
        let below_glass = DVec3::new(0.45, -1.0, 0.3);
        let (mut total, mut below) = (DVec3::ZERO, DVec3::ZERO);
        for r in c.records() {
            let p = r.photon.power();
            let pw = DVec3::new(p[0].to_f64(), p[1].to_f64(), p[2].to_f64()) * scale;
            total += pw;
            let x = frame.dequantize(r.photon.pos());
            if (x.y + 1.0).abs() < 1e-3 && (x - below_glass).length() < 0.4 {
                below += pw;
            }
        }
        (total, below, c.len())
    }

    /// Aiming at the specular objects' bounding spheres is unbiased: the same caustic power in
    /// total and below the glass sphere as emitting like the global photons, with several
    /// times the photons per emission.
    #[test]
    fn aimed_caustics_match_uniform_emission() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenes/cornell_caustics.toml");
        let scene = crate::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let seed = crate::num::test_seed("aimed_caustics_match_uniform_emission");
        let opts = |caustic| TraceOptions {
            seed,
            global_photons: 1,
            caustic_photons: caustic,
            ravg_every: 0,
            ..TraceOptions::default()
        };
        let run = |n, e| trace_with(&scene, &opts(n), e).unwrap_or_else(|e| panic!("{e}"));
        let uniform = run(400_000, CausticEmission::Uniform);
        let aimed = run(100_000, CausticEmission::Aimed);
        let (tu, bu, nu) = caustic_powers(&uniform);
        let (ta, ba, na) = caustic_powers(&aimed);
        println!("uniform: {nu} photons, total {tu}, below the glass {bu}");
        println!("aimed:   {na} photons, total {ta}, below the glass {ba}");
        println!("{:?}\n{:?}", uniform.stats.caustic, aimed.stats.caustic);
        for c in 0..3 {
            assert!((ta[c] / tu[c] - 1.0).abs() < 0.03, "total, channel {c}");
            assert!(
                (ba[c] / bu[c] - 1.0).abs() < 0.03,
                "below the glass, channel {c}"
            );
        }
        // Per emitted photon, aiming stores several times more caustic photons.
        assert!(na as f64 / 100_000.0 > 3.0 * nu as f64 / 400_000.0);
    }

    #[test]
    fn chunks_cover_in_order() {
        let v: Vec<(u64, u64)> = chunked(2 * CHUNK + 5, |a, b| (a, b));
        assert_eq!(
            v,
            vec![(0, CHUNK), (CHUNK, 2 * CHUNK), (2 * CHUNK, 2 * CHUNK + 5)]
        );
        assert!(chunked(0, |a, b| (a, b)).is_empty());
    }
}
