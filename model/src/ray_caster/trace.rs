//! The ray caster's behavioural work (seed section 7.3.2): eye rays followed through specular
//! chains to their first diffuse hit with N_S shadow rays for direct light (the content of a
//! Table 7.2 packet), and final-gather rays traced to their diffuse hits (Table 7.5 in,
//! Table 7.3 out). Geometry is f32 ([`super::geometry`]); shading is f64.

use super::bvh::Bvh;
use super::geometry::{Hit, Ray};
use crate::sampling::{fresnel_dielectric, reflect, Stream};
use crate::scene::{MaterialKind, Scene};
use glam::DVec3;

/// Specular bounces followed before a path is dropped.
pub const MAX_SPECULAR_DEPTH: u32 = 16;

/// Offset of secondary-ray origins along the normal, scene units (f32 geometry).
pub const RAY_EPSILON: f64 = 1e-4;

/// Rays cast, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RayCounts {
    pub eye: u64,
    pub specular: u64,
    pub shadow: u64,
    pub final_gather: u64,
}

impl RayCounts {
    pub fn add(&mut self, o: &RayCounts) {
        self.eye += o.eye;
        self.specular += o.specular;
        self.shadow += o.shadow;
        self.final_gather += o.final_gather;
    }
    pub fn total(&self) -> u64 {
        self.eye + self.specular + self.shadow + self.final_gather
    }
}

/// A diffuse surface point as the ray caster reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiffusePoint {
    pub x: DVec3,
    /// Unit normal on the side the ray arrived from.
    pub n: DVec3,
    /// Lambertian BRDF value rho / pi.
    pub f_d: DVec3,
}

/// What an eye ray found (the content of a Table 7.2 packet).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeSample {
    pub hit: Option<DiffusePoint>,
    /// Direction of the viewing ray arriving at the hit (towards the surface).
    pub omega_o: DVec3,
    /// Accumulated specular reflectance along the path.
    pub w_acc: DVec3,
    /// Radiance reaching the eye directly: emitters seen (directly or through specular
    /// bounces) and direct light at the diffuse hit, weighted by `w_acc`.
    pub l_direct: DVec3,
}

/// Where a final-gather ray ended (the content of a Table 7.3 packet).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FgSample {
    pub hit: Option<DiffusePoint>,
    /// Specular attenuation met on the way (RGB) and its mean, which scales w_ic.
    pub attenuation: DVec3,
}

fn f32ray(o: DVec3, d: DVec3) -> Ray {
    Ray::new(o.as_vec3(), d.as_vec3())
}

/// The ray caster over one scene.
pub struct RayCaster<'a> {
    pub scene: &'a Scene,
    pub bvh: &'a Bvh,
}

enum Surface {
    Diffuse(DVec3),
    Mirror(DVec3),
    Glass(f64),
}

impl<'a> RayCaster<'a> {
    pub fn new(scene: &'a Scene, bvh: &'a Bvh) -> Self {
        RayCaster { scene, bvh }
    }

    fn surface(&self, hit: &Hit) -> Surface {
        match self.scene.materials()[hit.material as usize].kind {
            MaterialKind::Lambertian { reflectance } => Surface::Diffuse(reflectance),
            MaterialKind::Mirror { reflectance } => Surface::Mirror(reflectance),
            MaterialKind::Dielectric { ior } => Surface::Glass(ior),
        }
    }

    /// Emitted radiance towards `-dir` if `hit` is on an emitter's front side.
    fn emission(&self, hit: &Hit, dir: DVec3) -> DVec3 {
        let prim = &self.bvh.primitives()[hit.prim as usize];
        match prim.light {
            Some(l) => {
                let light = &self.scene.lights()[l as usize];
                if dir.dot(light.normal()) < 0.0 {
                    light.radiance
                } else {
                    DVec3::ZERO
                }
            }
            None => DVec3::ZERO,
        }
    }

    fn intersect(&self, o: DVec3, d: DVec3, t_min: f64) -> Option<Hit> {
        self.bvh
            .intersect(&f32ray(o, d), t_min as f32, f32::INFINITY)
    }

    /// Follow a ray through mirrors and glass to its first diffuse hit. Returns the hit, the
    /// arriving direction, the specular weight, and the emission met along the way.
    fn follow(
        &self,
        mut o: DVec3,
        mut d: DVec3,
        t_min: f64,
        rng: &mut Stream,
        counts: &mut RayCounts,
        collect_emission: bool,
    ) -> (Option<DiffusePoint>, DVec3, DVec3, DVec3) {
        let mut w = DVec3::ONE;
        let mut emitted = DVec3::ZERO;
        let mut t0 = t_min;
        for depth in 0..=MAX_SPECULAR_DEPTH {
            if depth > 0 {
                counts.specular += 1;
            }
            let Some(hit) = self.intersect(o, d, t0) else {
                return (None, d, w, emitted);
            };
            if collect_emission {
                emitted += w * self.emission(&hit, d);
            }
            let p = hit.point.as_dvec3();
            let ng = hit.normal.as_dvec3();
            match self.surface(&hit) {
                Surface::Diffuse(rho) => {
                    let n = if ng.dot(d) < 0.0 { ng } else { -ng };
                    let point = DiffusePoint {
                        x: p,
                        n,
                        f_d: rho / std::f64::consts::PI,
                    };
                    return (Some(point), d, w, emitted);
                }
                Surface::Mirror(rho) => {
                    let n = if ng.dot(d) < 0.0 { ng } else { -ng };
                    w *= rho;
                    d = reflect(d, n).normalize();
                    o = p + n * RAY_EPSILON;
                }
                Surface::Glass(ior) => {
                    let (r, t) = fresnel_dielectric(d, ng, ior);
                    let side = if ng.dot(d) < 0.0 { ng } else { -ng };
                    match t {
                        Some(t) if rng.next_f64() >= r => {
                            d = t;
                            o = p - side * RAY_EPSILON;
                        }
                        _ => {
                            d = reflect(d, side).normalize();
                            o = p + side * RAY_EPSILON;
                        }
                    }
                }
            }
            t0 = 0.0;
        }
        (None, d, DVec3::ZERO, emitted)
    }

    /// Direct light at a diffuse point from every light, `shadow_rays` samples each.
    pub fn direct(
        &self,
        p: &DiffusePoint,
        shadow_rays: u32,
        rng: &mut Stream,
        counts: &mut RayCounts,
    ) -> DVec3 {
        let n_s = shadow_rays.max(1);
        self.direct_from(p, n_s, &mut |_, _| rng.next_2d(), counts)
    }

    /// Direct light at a diffuse point from every light, `n_s` shadow rays each, the light
    /// point of ray `r` of light `l` at quad coordinates `uv(l, r)`.
    fn direct_from(
        &self,
        p: &DiffusePoint,
        n_s: u32,
        uv: &mut dyn FnMut(usize, u32) -> (f64, f64),
        counts: &mut RayCounts,
    ) -> DVec3 {
        let mut sum = DVec3::ZERO;
        let origin = p.x + p.n * RAY_EPSILON;
        for (l, light) in self.scene.lights().iter().enumerate() {
            let ln = light.normal();
            let mut acc = DVec3::ZERO;
            for r in 0..n_s {
                let (u, v) = uv(l, r);
                let q = light.quad.point(u, v);
                let to = q - origin;
                let d2 = to.length_squared();
                if d2 <= 0.0 {
                    continue;
                }
                let dist = d2.sqrt();
                let wi = to / dist;
                let cos_x = p.n.dot(wi);
                let cos_l = -ln.dot(wi);
                if cos_x <= 0.0 || cos_l <= 0.0 {
                    continue;
                }
                counts.shadow += 1;
                let ray = Ray::new(origin.as_vec3(), wi.as_vec3());
                // Stop short of the light's own surface (it may be geometry too).
                if self
                    .bvh
                    .occluded(&ray, (dist * (1.0 - 1e-4) - RAY_EPSILON) as f32)
                {
                    continue;
                }
                acc += light.radiance * (cos_x * cos_l / d2);
            }
            sum += acc * (light.area() / f64::from(n_s));
        }
        sum * p.f_d
    }

    /// Trace an eye ray from the camera through image position `(px, py)`.
    pub fn eye(
        &self,
        px: f64,
        py: f64,
        shadow_rays: u32,
        rng: &mut Stream,
        counts: &mut RayCounts,
    ) -> EyeSample {
        self.eye_by(px, py, rng, counts, |s, p, rng, c| {
            s.direct(p, shadow_rays, rng, c)
        })
    }

    /// Trace an eye ray from the camera through image position `(px, py)` whose `n_s` shadow
    /// rays per light take their light points from `uv(light, ray)` (stratified over the
    /// light by the caller) instead of the stream.
    pub fn eye_with_lights(
        &self,
        px: f64,
        py: f64,
        n_s: u32,
        uv: &mut dyn FnMut(usize, u32) -> (f64, f64),
        rng: &mut Stream,
        counts: &mut RayCounts,
    ) -> EyeSample {
        self.eye_by(px, py, rng, counts, |s, p, _, c| {
            s.direct_from(p, n_s.max(1), uv, c)
        })
    }

    /// The eye ray through `(px, py)`, its direct light at the diffuse hit from `direct`
    /// (called after the path's own draws from `rng`, so both kinds of eye sample draw in the
    /// same order).
    fn eye_by(
        &self,
        px: f64,
        py: f64,
        rng: &mut Stream,
        counts: &mut RayCounts,
        direct: impl FnOnce(&Self, &DiffusePoint, &mut Stream, &mut RayCounts) -> DVec3,
    ) -> EyeSample {
        let cam = self.scene.camera();
        let d = cam.direction(px, py);
        counts.eye += 1;
        let (hit, omega_o, w, emitted) = self.follow(cam.position, d, 0.0, rng, counts, true);
        let mut l = emitted;
        if let Some(p) = &hit {
            l += w * direct(self, p, rng, counts);
        }
        EyeSample {
            hit,
            omega_o,
            w_acc: w,
            l_direct: l,
        }
    }

    /// Trace a final-gather ray from `x` along unit `dir` to its diffuse hit. `t_min` keeps it
    /// off its own surface (the origin may be quantised).
    pub fn final_gather(
        &self,
        x: DVec3,
        dir: DVec3,
        t_min: f64,
        rng: &mut Stream,
        counts: &mut RayCounts,
    ) -> FgSample {
        counts.final_gather += 1;
        let (hit, _, w, _) = self.follow(x, dir, t_min, rng, counts, false);
        FgSample {
            hit,
            attenuation: w,
        }
    }
}
