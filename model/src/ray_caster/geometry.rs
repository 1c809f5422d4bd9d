//! Ray-primitive intersection of the behavioural ray caster: rays, triangles (Moller-Trumbore),
//! analytic spheres, and the brute-force reference the BVH is checked against.
//!
//! Everything is f32 ([`glam::Vec3`]) and deterministic: plain IEEE operations in a fixed order
//! (glam does not fuse multiply-adds), so a given ray gives the same bits on every host.
//!
//! Intersection is two-sided: a ray hits a triangle or sphere from either side. [`Hit::normal`]
//! is always the primitive's *defined* (geometric) normal, whichever side the ray came from;
//! callers compare it with the ray direction to tell front from back.

use glam::Vec3;

/// Barycentric tolerance of the triangle test. Triangles are accepted up to this far outside
/// their edges (in barycentric units), so two triangles sharing an edge (identical vertex bits)
/// overlap by a sliver instead of leaving a rounding gap: no ray slips through a mesh edge.
pub const EDGE_EPSILON: f32 = 1.0 / 131072.0;

/// A ray `origin + t * dir`. `dir` need not be unit length (then `t` is in units of `|dir|`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Vec3,
    /// Direction (non-zero, finite).
    pub dir: Vec3,
}

impl Ray {
    /// A ray from `origin` along `dir`.
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self { origin, dir }
    }

    /// The point at parameter `t`: `origin + t * dir`.
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}

/// A triangle; its defined normal follows the right-hand rule over `v0, v1, v2`
/// (counter-clockwise seen from the side the normal points to).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    /// First vertex.
    pub v0: Vec3,
    /// Second vertex.
    pub v1: Vec3,
    /// Third vertex.
    pub v2: Vec3,
    /// Unit normal `normalize((v1 - v0) x (v2 - v0))`.
    pub normal: Vec3,
}

impl Triangle {
    /// The triangle `v0, v1, v2` with its right-hand-rule normal (zero if degenerate).
    pub fn new(v0: Vec3, v1: Vec3, v2: Vec3) -> Self {
        let normal = (v1 - v0).cross(v2 - v0).normalize_or_zero();
        Self { v0, v1, v2, normal }
    }

    /// Moller-Trumbore: the `t` of the hit with `t_min < t < t_max`, if any (both sides).
    pub fn intersect(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<f32> {
        let e1 = self.v1 - self.v0;
        let e2 = self.v2 - self.v0;
        let p = ray.dir.cross(e2);
        let det = e1.dot(p);
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let inv = 1.0 / det;
        let s = ray.origin - self.v0;
        let u = s.dot(p) * inv;
        if !(-EDGE_EPSILON..=1.0 + EDGE_EPSILON).contains(&u) {
            return None;
        }
        let q = s.cross(e1);
        let v = ray.dir.dot(q) * inv;
        if v < -EDGE_EPSILON || u + v > 1.0 + EDGE_EPSILON {
            return None;
        }
        let t = e2.dot(q) * inv;
        (t > t_min && t < t_max).then_some(t)
    }
}

/// A sphere; its defined normal points outwards.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre.
    pub centre: Vec3,
    /// Radius (positive).
    pub radius: f32,
}

impl Sphere {
    /// The nearest `t` with `t_min < t < t_max` where the ray crosses the sphere (from outside
    /// or inside). Uses the numerically robust form of the quadratic (Haines et al., Ray Tracing
    /// Gems ch. 7): the discriminant from the squared distance of the centre to the ray line.
    pub fn intersect(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<f32> {
        let f = ray.origin - self.centre;
        let a = ray.dir.dot(ray.dir);
        let b = f.dot(ray.dir); // half of the usual b
        let c = f.dot(f) - self.radius * self.radius;
        let l = f - ray.dir * (b / a);
        let disc = a * (self.radius * self.radius - l.dot(l));
        if disc.is_nan() || disc < 0.0 || a == 0.0 {
            return None;
        }
        let q = -b - b.signum() * disc.sqrt();
        let (mut t0, mut t1) = (c / q, q / a);
        if q == 0.0 {
            // b == 0 and disc == 0: tangent ray through the closest point.
            t0 = 0.0;
            t1 = 0.0;
        }
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        [t0, t1].into_iter().find(|&t| t > t_min && t < t_max)
    }
}

/// The shape of a primitive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A triangle (quads, box faces and mesh faces are split into these).
    Triangle(Triangle),
    /// An analytic sphere.
    Sphere(Sphere),
}

/// One primitive of the scene as the ray caster sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Primitive {
    /// Its shape.
    pub shape: Shape,
    /// Index into the scene's materials.
    pub material: u32,
    /// Index into the scene's lights if this primitive is (part of) an emitter's surface.
    pub light: Option<u32>,
}

impl Primitive {
    /// `t` of the nearest crossing with `t_min < t < t_max`.
    pub fn intersect(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<f32> {
        match &self.shape {
            Shape::Triangle(tri) => tri.intersect(ray, t_min, t_max),
            Shape::Sphere(s) => s.intersect(ray, t_min, t_max),
        }
    }

    /// Axis-aligned bounds (exact for triangles; centre +- radius for spheres).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match &self.shape {
            Shape::Triangle(t) => (t.v0.min(t.v1).min(t.v2), t.v0.max(t.v1).max(t.v2)),
            Shape::Sphere(s) => (s.centre - s.radius, s.centre + s.radius),
        }
    }

    /// The primitive's defined normal at `point` (a point on its surface).
    pub fn normal_at(&self, point: Vec3) -> Vec3 {
        match &self.shape {
            Shape::Triangle(t) => t.normal,
            Shape::Sphere(s) => (point - s.centre).normalize_or_zero(),
        }
    }

    /// The full hit record of this primitive (index `prim`) at parameter `t` of `ray`.
    pub fn hit(&self, prim: u32, ray: &Ray, t: f32) -> Hit {
        let point = ray.at(t);
        Hit {
            t,
            point,
            normal: self.normal_at(point),
            prim,
            material: self.material,
        }
    }
}

/// An intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// `ray.origin + t * ray.dir`.
    pub point: Vec3,
    /// The primitive's defined unit normal (quads: corner order; boxes and spheres: outwards),
    /// independent of the side the ray came from.
    pub normal: Vec3,
    /// Index of the primitive in the scene's primitive list.
    pub prim: u32,
    /// Its material index.
    pub material: u32,
}

/// Nearest hit with `t_min < t < t_max` by testing every primitive; ties in `t` go to the lower
/// primitive index. The reference the BVH must agree with exactly.
pub fn brute_force(prims: &[Primitive], ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
    let mut best: Option<(f32, usize)> = None;
    for (i, p) in prims.iter().enumerate() {
        if let Some(t) = p.intersect(ray, t_min, t_max) {
            if best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, i));
            }
        }
    }
    best.map(|(t, i)| prims[i].hit(i as u32, ray, t))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> Triangle {
        Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y)
    }

    #[test]
    fn triangle_hits_both_sides() {
        let t = tri();
        assert_eq!(t.normal, Vec3::Z);
        let down = Ray::new(Vec3::new(0.25, 0.25, 1.0), -Vec3::Z);
        assert_eq!(t.intersect(&down, 0.0, f32::INFINITY), Some(1.0));
        let up = Ray::new(Vec3::new(0.25, 0.25, -2.0), Vec3::Z);
        assert_eq!(t.intersect(&up, 0.0, f32::INFINITY), Some(2.0));
        assert_eq!(t.intersect(&up, 0.0, 2.0), None);
        assert_eq!(t.intersect(&up, 2.0, 3.0), None);
        let miss = Ray::new(Vec3::new(0.75, 0.75, 1.0), -Vec3::Z);
        assert_eq!(t.intersect(&miss, 0.0, f32::INFINITY), None);
        let parallel = Ray::new(Vec3::new(0.25, 0.25, 0.0), Vec3::X);
        assert_eq!(t.intersect(&parallel, 0.0, f32::INFINITY), None);
    }

    #[test]
    fn shared_edge_has_no_gap() {
        // Two triangles of a quad; rays exactly on the diagonal must hit one of them.
        let a = Triangle::new(Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0));
        let b = Triangle::new(Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0), Vec3::Y);
        for i in 0..=1000 {
            let s = i as f32 / 1000.0;
            let dir = Vec3::new(0.1, -0.07, -1.0);
            let r = Ray::new(Vec3::new(s, s, 0.0) - dir * 3.0, dir);
            let hit = a.intersect(&r, 0.0, 10.0).or(b.intersect(&r, 0.0, 10.0));
            assert!(hit.is_some() || s == 0.0 || s == 1.0, "gap at s = {s}");
        }
    }

    #[test]
    fn sphere_hits() {
        let s = Sphere {
            centre: Vec3::new(0.0, 0.0, -5.0),
            radius: 1.0,
        };
        let r = Ray::new(Vec3::ZERO, -Vec3::Z);
        assert_eq!(s.intersect(&r, 0.0, f32::INFINITY), Some(4.0));
        assert_eq!(s.intersect(&r, 4.0, f32::INFINITY), Some(6.0));
        assert_eq!(s.intersect(&r, 6.0, f32::INFINITY), None);
        let inside = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::X);
        assert_eq!(s.intersect(&inside, 0.0, f32::INFINITY), Some(1.0));
        let miss = Ray::new(Vec3::new(0.0, 1.01, 0.0), -Vec3::Z);
        assert_eq!(s.intersect(&miss, 0.0, f32::INFINITY), None);
        let p = Primitive {
            shape: Shape::Sphere(s),
            material: 3,
            light: None,
        };
        let h = p.hit(7, &r, 4.0);
        assert_eq!(h.normal, Vec3::Z);
        assert_eq!(h.point, Vec3::new(0.0, 0.0, -4.0));
        assert_eq!((h.prim, h.material), (7, 3));
        // Far away, small sphere: the robust discriminant still finds it.
        let far = Sphere {
            centre: Vec3::new(0.0, 0.0, -1.0e4),
            radius: 0.01,
        };
        let t = far.intersect(&r, 0.0, f32::INFINITY);
        assert!(t.is_some_and(|t| (t - 9999.99).abs() < 0.01), "{t:?}");
    }
}
