//! Building a [`Scene`] from the file as written (`docs/scenes.md`; the geometry the ray caster
//! of seed section 7.3.2 traces): the camera, materials, geometry entries (quads, boxes, spheres, OBJ meshes)
//! and lights are validated and turned into the flat f32 primitive list, with the bounding box,
//! the position frame and the warnings. Partners: `raw.rs` (input), `types.rs` (output),
//! `run.rs` (the `[run]` checks), `crate::ray_caster::geometry` (the primitives).

use std::path::{Path, PathBuf};

use glam::DVec3;

use super::error::{Ctx, SceneError, SceneErrorKind};
use super::raw::{self, Affine, GeometryType, MaterialType, RawScene, IDENTITY};
use super::{
    Camera, Light, Material, MaterialKind, Object, ObjectShape, Quad, Scene, FEATURE_RESOLUTION,
    MIN_RADIUS_STEPS, PLANARITY_TOLERANCE,
};
use crate::num::PositionFrame;
use crate::ray_caster::geometry::{Primitive, Shape, Sphere, Triangle};

/// `x > min`, false when either is NaN.
pub(super) fn above(x: f64, min: f64) -> bool {
    x > min
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// `M p` for a 3x4 affine matrix.
fn apply(m: &Affine, p: DVec3) -> DVec3 {
    let row = |r: &[f64; 4]| r[0] * p.x + r[1] * p.y + r[2] * p.z + r[3];
    DVec3::new(row(&m[0]), row(&m[1]), row(&m[2]))
}

/// Determinant of the linear part, and whether it is singular relative to the rows' sizes.
fn det_singular(m: &Affine) -> (f64, bool) {
    let r = |i: usize| DVec3::new(m[i][0], m[i][1], m[i][2]);
    let det = r(0).dot(r(1).cross(r(2)));
    let scale = r(0).length() * r(1).length() * r(2).length();
    (det, !above(det.abs(), 1e-12 * scale))
}

pub(super) struct Builder<'a> {
    ctx: &'a Ctx<'a>,
    dir: PathBuf,
    materials: Vec<Material>,
    primitives: Vec<Primitive>,
    lo: DVec3,
    hi: DVec3,
    feature: f64,
    warnings: Vec<String>,
}

impl<'a> Builder<'a> {
    pub(super) fn new(ctx: &'a Ctx<'a>, base: &Path) -> Self {
        Self {
            ctx,
            dir: base.parent().map(Path::to_path_buf).unwrap_or_default(),
            materials: Vec::new(),
            primitives: Vec::new(),
            lo: DVec3::INFINITY,
            hi: DVec3::NEG_INFINITY,
            feature: f64::INFINITY,
            warnings: Vec::new(),
        }
    }

    fn err(&self, kind: SceneErrorKind, key: &str, message: impl Into<String>) -> SceneError {
        self.ctx.err(kind, key, message)
    }

    pub(super) fn value(&self, key: &str, message: impl Into<String>) -> SceneError {
        self.err(SceneErrorKind::Value, key, message)
    }

    pub(super) fn build(mut self, raw: &RawScene) -> Result<Scene, SceneError> {
        let camera = self.camera(raw)?;
        self.materials(raw)?;
        let mut objects = Vec::new();
        for (i, g) in raw.geometry.iter().enumerate() {
            objects.push(self.object(i, g)?);
        }
        let mut lights = Vec::new();
        for (i, l) in raw.lights.iter().enumerate() {
            lights.push(self.light(i, l)?);
        }
        if lights.is_empty() {
            return Err(self.value("lights", "the scene has no light"));
        }
        if self.primitives.is_empty() {
            return Err(self.value("geometry", "the scene has no geometry"));
        }
        let run = self.run(raw)?;
        let bounds = (self.lo, self.hi);
        let frame = PositionFrame::fit(self.lo, self.hi).map_err(|e| {
            self.err(
                SceneErrorKind::Degenerate,
                "geometry",
                format!("no position frame fits the scene's bounding box: {e}"),
            )
        })?;
        let step = frame.step();
        if step > FEATURE_RESOLUTION * self.feature {
            self.warnings.push(format!(
                "position step {step:e} scene units is coarser than {FEATURE_RESOLUTION:e} of the \
                 smallest feature ({:e} scene units)",
                self.feature
            ));
        }
        if run.max_radius < MIN_RADIUS_STEPS * step {
            self.warnings.push(format!(
                "run.max_radius = {} spans fewer than {MIN_RADIUS_STEPS} position steps of \
                 {step:e} scene units",
                run.max_radius
            ));
        }
        Ok(Scene {
            file: self.ctx.file.to_string(),
            camera,
            materials: self.materials,
            objects,
            lights,
            primitives: self.primitives,
            run,
            bounds,
            frame,
            warnings: self.warnings,
        })
    }

    fn camera(&self, raw: &RawScene) -> Result<Camera, SceneError> {
        let c = &raw.camera;
        let cam = Camera {
            position: v3(c.position),
            look_at: v3(c.look_at),
            up: v3(c.up),
            fov_deg: c.fov,
            width: c.width,
            height: c.height,
        };
        if !(c.fov > 0.0 && c.fov < 180.0) {
            return Err(self.value(
                "camera.fov",
                format!("field of view {} must be between 0 and 180 degrees", c.fov),
            ));
        }
        if c.width == 0 {
            return Err(self.value("camera.width", "image width must be at least 1"));
        }
        if c.height == 0 {
            return Err(self.value("camera.height", "image height must be at least 1"));
        }
        let view = cam.look_at - cam.position;
        if !above(view.length(), 0.0) {
            return Err(self.value("camera.look_at", "look_at equals the camera position"));
        }
        if !above(
            view.normalize().cross(cam.up.normalize_or_zero()).length(),
            1e-9,
        ) {
            return Err(self.value(
                "camera.up",
                "up is zero or parallel to the viewing direction",
            ));
        }
        Ok(cam)
    }

    fn materials(&mut self, raw: &RawScene) -> Result<(), SceneError> {
        for (i, m) in raw.materials.iter().enumerate() {
            let key = |k: &str| format!("materials[{i}].{k}");
            if self.materials.iter().any(|o| o.name == m.name) {
                return Err(self.value(&key("name"), format!("duplicate material `{}`", m.name)));
            }
            let forbid = |present: bool, k: &str| {
                if present {
                    Err(self.err(
                        SceneErrorKind::Schema,
                        &key(k),
                        format!("`{k}` is not a key of a {:?} material", m.kind).to_lowercase(),
                    ))
                } else {
                    Ok(())
                }
            };
            let check_rho = |rho: [f64; 3]| {
                if rho.iter().all(|&r| (0.0..=1.0).contains(&r)) {
                    Ok(v3(rho))
                } else {
                    Err(self.value(
                        &key("reflectance"),
                        format!("reflectance {rho:?} must lie in [0, 1] on every channel"),
                    ))
                }
            };
            let kind = match m.kind {
                MaterialType::Lambertian => {
                    forbid(m.ior.is_some(), "ior")?;
                    let rho = m.reflectance.ok_or_else(|| {
                        self.err(
                            SceneErrorKind::Schema,
                            &key("reflectance"),
                            "missing field `reflectance` (required for a lambertian material)",
                        )
                    })?;
                    MaterialKind::Lambertian {
                        reflectance: check_rho(rho)?,
                    }
                }
                MaterialType::Mirror => {
                    forbid(m.ior.is_some(), "ior")?;
                    MaterialKind::Mirror {
                        reflectance: check_rho(m.reflectance.unwrap_or([1.0; 3]))?,
                    }
                }
                MaterialType::Dielectric => {
                    forbid(m.reflectance.is_some(), "reflectance")?;
                    let ior = m.ior.unwrap_or(1.5);
                    if !above(ior, 0.0) {
                        return Err(self.value(
                            &key("ior"),
                            format!("index of refraction {ior} must be positive"),
                        ));
                    }
                    MaterialKind::Dielectric { ior }
                }
            };
            self.materials.push(Material {
                name: m.name.clone(),
                kind,
            });
        }
        Ok(())
    }

    fn material(&self, key: &str, name: &str) -> Result<usize, SceneError> {
        self.materials
            .iter()
            .position(|m| m.name == name)
            .ok_or_else(|| {
                let known: Vec<&str> = self.materials.iter().map(|m| m.name.as_str()).collect();
                self.err(
                    SceneErrorKind::UnknownMaterial,
                    key,
                    format!("unknown material `{name}` (materials: {known:?})"),
                )
            })
    }

    /// Validates four corners as a planar convex quad of non-zero area.
    fn quad(&self, key: &str, corners: [[f64; 3]; 4]) -> Result<Quad, SceneError> {
        let c = corners.map(v3);
        let cross = (c[2] - c[0]).cross(c[3] - c[1]);
        let diag = (c[2] - c[0]).length().max((c[3] - c[1]).length());
        let area = 0.5 * cross.length();
        let degenerate = |m: String| self.err(SceneErrorKind::Degenerate, key, m);
        if !above(area, 1e-12 * diag * diag) || !area.is_finite() {
            return Err(degenerate(format!("quad {corners:?} has zero area")));
        }
        let normal = cross / (2.0 * area);
        let centre = (c[0] + c[1] + c[2] + c[3]) * 0.25;
        let off = c
            .iter()
            .map(|&p| (p - centre).dot(normal).abs())
            .fold(0.0, f64::max);
        if off > PLANARITY_TOLERANCE * diag {
            return Err(degenerate(format!(
                "quad {corners:?} is not planar: a corner lies {off:e} from its plane \
                 (tolerance {PLANARITY_TOLERANCE:e} of the diagonal)"
            )));
        }
        for i in 0..4 {
            let turn = (c[(i + 1) % 4] - c[i]).cross(c[(i + 2) % 4] - c[(i + 1) % 4]);
            if !above(turn.dot(normal), 1e-12 * diag * diag) {
                return Err(degenerate(format!(
                    "quad {corners:?} is not convex (or has collinear corners) at corner {}",
                    (i + 1) % 4
                )));
            }
        }
        Ok(Quad {
            corners: c,
            normal,
            area,
        })
    }

    fn include(&mut self, p: DVec3) {
        self.lo = self.lo.min(p);
        self.hi = self.hi.max(p);
    }

    fn triangle(&mut self, v: [DVec3; 3], material: usize, light: Option<usize>) {
        for p in v {
            self.include(p);
        }
        for i in 0..3 {
            self.feature = self.feature.min((v[(i + 1) % 3] - v[i]).length());
        }
        self.primitives.push(Primitive {
            shape: Shape::Triangle(Triangle::new(
                v[0].as_vec3(),
                v[1].as_vec3(),
                v[2].as_vec3(),
            )),
            material: material as u32,
            light: light.map(|l| l as u32),
        });
    }

    fn quad_prims(&mut self, q: &Quad, material: usize, light: Option<usize>) {
        for t in q.triangles() {
            self.triangle(t, material, light);
        }
    }

    fn affine(&self, key: &str, m: Affine) -> Result<(Affine, bool), SceneError> {
        let (det, singular) = det_singular(&m);
        if singular {
            return Err(self.err(
                SceneErrorKind::Degenerate,
                key,
                format!("matrix {m:?} is singular (determinant {det:e})"),
            ));
        }
        Ok((m, det < 0.0))
    }

    fn object(&mut self, i: usize, g: &raw::RawGeometry) -> Result<Object, SceneError> {
        let key = |k: &str| format!("geometry[{i}].{k}");
        let material = self.material(&key("material"), &g.material)?;
        let allowed: &[&str] = match g.kind {
            GeometryType::Quad => &["corners"],
            GeometryType::Box => &["transform"],
            GeometryType::Sphere => &["centre", "radius"],
            GeometryType::Mesh => &["path", "transform"],
        };
        let present = [
            ("corners", g.corners.is_some()),
            ("transform", g.transform.is_some()),
            ("centre", g.centre.is_some()),
            ("radius", g.radius.is_some()),
            ("path", g.path.is_some()),
        ];
        for (k, is) in present {
            if is && !allowed.contains(&k) {
                return Err(self.err(
                    SceneErrorKind::Schema,
                    &key(k),
                    format!("`{k}` is not a key of a {:?}", g.kind).to_lowercase(),
                ));
            }
        }
        let missing = |k: &str| {
            self.err(
                SceneErrorKind::Schema,
                &key(k),
                format!("missing field `{k}` (required for a {:?})", g.kind).to_lowercase(),
            )
        };
        let start = self.primitives.len();
        let shape = match g.kind {
            GeometryType::Quad => {
                let q = self.quad(
                    &key("corners"),
                    g.corners.ok_or_else(|| missing("corners"))?,
                )?;
                self.quad_prims(&q, material, None);
                ObjectShape::Quad(q)
            }
            GeometryType::Box => {
                let (m, flip) = self.affine(&key("transform"), g.transform.unwrap_or(IDENTITY))?;
                self.box_prims(&m, flip, material);
                ObjectShape::Box { transform: m }
            }
            GeometryType::Sphere => {
                let centre = v3(g.centre.ok_or_else(|| missing("centre"))?);
                let radius = g.radius.ok_or_else(|| missing("radius"))?;
                if !above(radius, 0.0) {
                    return Err(self.err(
                        SceneErrorKind::Degenerate,
                        &key("radius"),
                        format!("sphere radius {radius} must be positive"),
                    ));
                }
                self.include(centre - radius);
                self.include(centre + radius);
                self.feature = self.feature.min(2.0 * radius);
                self.primitives.push(Primitive {
                    shape: Shape::Sphere(Sphere {
                        centre: centre.as_vec3(),
                        radius: radius as f32,
                    }),
                    material: material as u32,
                    light: None,
                });
                ObjectShape::Sphere { centre, radius }
            }
            GeometryType::Mesh => {
                let rel = g.path.as_deref().ok_or_else(|| missing("path"))?;
                let (m, flip) = self.affine(&key("transform"), g.transform.unwrap_or(IDENTITY))?;
                let path = self.dir.join(rel);
                let triangles = self.mesh(&key("path"), &path, &m, flip, material)?;
                ObjectShape::Mesh {
                    path,
                    transform: m,
                    triangles,
                }
            }
        };
        Ok(Object {
            name: g.name.clone(),
            shape,
            material,
            prims: start..self.primitives.len(),
        })
    }

    /// The 12 triangles of the cube `[-1, 1]^3` mapped by `m`, faces outwards. Shared corners
    /// are transformed once, so adjacent faces have bit-identical edges (watertight).
    fn box_prims(&mut self, m: &Affine, flip: bool, material: usize) {
        let corner = |p: [f64; 3]| apply(m, v3(p));
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                // Counter-clockwise in (b, c) gives normal +axis (e_b x e_c = e_axis).
                let mut local = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]].map(|uv| {
                    let mut p = [0.0; 3];
                    p[axis] = sign;
                    p[b] = uv[0];
                    p[c] = uv[1];
                    corner(p)
                });
                if (sign < 0.0) != flip {
                    local.reverse();
                }
                let area = 0.5 * (local[2] - local[0]).cross(local[3] - local[1]).length();
                let q = Quad {
                    corners: local,
                    normal: (local[2] - local[0]).cross(local[3] - local[1]).normalize(),
                    area,
                };
                self.quad_prims(&q, material, None);
            }
        }
    }

    fn mesh(
        &mut self,
        key: &str,
        path: &Path,
        m: &Affine,
        flip: bool,
        material: usize,
    ) -> Result<usize, SceneError> {
        let options = tobj::LoadOptions {
            triangulate: true,
            single_index: false,
            ignore_points: true,
            ignore_lines: true,
        };
        let (models, _materials) = tobj::load_obj(path, &options).map_err(|e| {
            self.err(
                SceneErrorKind::Mesh,
                key,
                format!("cannot load OBJ file {}: {e}", path.display()),
            )
        })?;
        let mut kept = 0;
        let mut dropped = 0;
        for model in &models {
            let mesh = &model.mesh;
            let vertex = |i: u32| -> Option<DVec3> {
                let i = i as usize * 3;
                let p = mesh.positions.get(i..i + 3)?;
                Some(apply(
                    m,
                    DVec3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])),
                ))
            };
            for f in mesh.indices.chunks_exact(3) {
                let (Some(a), Some(b), Some(c)) = (vertex(f[0]), vertex(f[1]), vertex(f[2])) else {
                    return Err(self.err(
                        SceneErrorKind::Mesh,
                        key,
                        format!(
                            "OBJ file {} has a face with an invalid vertex index",
                            path.display()
                        ),
                    ));
                };
                if !(a.is_finite() && b.is_finite() && c.is_finite()) {
                    return Err(self.err(
                        SceneErrorKind::NonFinite,
                        key,
                        format!("OBJ file {} has a non-finite vertex", path.display()),
                    ));
                }
                let n = (b - a).cross(c - a).length();
                let size = (b - a).length().max((c - a).length());
                if !above(n, 1e-12 * size * size) {
                    dropped += 1;
                    continue;
                }
                let v = if flip { [a, c, b] } else { [a, b, c] };
                self.triangle(v, material, None);
                kept += 1;
            }
        }
        if dropped > 0 {
            self.warnings.push(format!(
                "{key}: dropped {dropped} degenerate triangle(s) of {}",
                path.display()
            ));
        }
        if kept == 0 {
            return Err(self.err(
                SceneErrorKind::Degenerate,
                key,
                format!(
                    "OBJ file {} has no (non-degenerate) triangles",
                    path.display()
                ),
            ));
        }
        Ok(kept)
    }

    fn light(&mut self, i: usize, l: &raw::RawLight) -> Result<Light, SceneError> {
        let key = |k: &str| format!("lights[{i}].{k}");
        let mut quad = self.quad(&key("corners"), l.corners)?;
        if let Some(n) = l.normal {
            let n = v3(n).normalize_or_zero();
            let d = n.dot(quad.normal);
            if d < -(1.0 - 1e-9) {
                // The explicit normal picks the other side: reverse the corner order.
                quad.corners.reverse();
                quad.normal = -quad.normal;
            } else if !above(d, 1.0 - 1e-9) {
                return Err(self.err(
                    SceneErrorKind::Degenerate,
                    &key("normal"),
                    format!(
                        "normal {:?} is not perpendicular to the quad (corner-order normal {:?})",
                        l.normal.unwrap_or_default(),
                        quad.normal.to_array()
                    ),
                ));
            }
        }
        let radiance = v3(l.radiance);
        if radiance.min_element() < 0.0 || radiance.max_element() <= 0.0 {
            return Err(self.value(
                &key("radiance"),
                format!(
                    "radiance {:?} must be non-negative and not all zero",
                    l.radiance
                ),
            ));
        }
        let material = match &l.material {
            Some(name) => Some(self.material(&key("material"), name)?),
            None => None,
        };
        let start = self.primitives.len();
        if let Some(m) = material {
            self.quad_prims(&quad, m, Some(i));
        }
        Ok(Light {
            name: l.name.clone(),
            quad,
            radiance,
            material,
            prims: start..self.primitives.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{parse, RunParams};

    const MINI: &str = r#"
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]

[[materials]]
name = "w"
type = "lambertian"
reflectance = [0.5, 0.5, 0.5]

[[geometry]]
type = "sphere"
material = "w"
centre = [0, 0, 0]
radius = 1

[[lights]]
corners = [[-1, 2, -1], [1, 2, -1], [1, 2, 1], [-1, 2, 1]]
normal = [0, -1, 0]
radiance = [1, 1, 1]
"#;

    #[test]
    fn minimal_scene_and_defaults() {
        let s = parse(MINI, "mini.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.camera().fov_deg, 40.0);
        assert_eq!((s.camera().width, s.camera().height), (256, 256));
        assert_eq!(*s.run(), RunParams::default());
        assert_eq!(s.primitives().len(), 1);
        // The explicit normal agrees with the corner order: kept as written.
        assert_eq!(s.lights()[0].normal(), DVec3::new(0.0, -1.0, 0.0));
        assert_eq!(s.lights()[0].quad.corners[0], DVec3::new(-1.0, 2.0, -1.0));
        // The opposite explicit normal reverses the corner order.
        let up = parse(
            &MINI.replace("normal = [0, -1, 0]", "normal = [0, 1, 0]"),
            "up.toml",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(up.lights()[0].normal(), DVec3::Y);
        assert_eq!(up.lights()[0].quad.corners[0], DVec3::new(-1.0, 2.0, 1.0));
        let skew = MINI.replace("normal = [0, -1, 0]", "normal = [0, -1, 1]");
        assert!(parse(&skew, "skew.toml").is_err());
        assert!(s.lights()[0].prims.is_empty());
        assert_eq!(s.bounds(), (DVec3::splat(-1.0), DVec3::splat(1.0)));
    }

    #[test]
    fn box_faces_point_outwards_even_when_mirrored() {
        for m in [
            IDENTITY,
            [
                [-2.0, 0.0, 0.0, 1.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
            ],
        ] {
            let text = MINI.replace(
                "type = \"sphere\"\nmaterial = \"w\"\ncentre = [0, 0, 0]\nradius = 1",
                &format!("type = \"box\"\nmaterial = \"w\"\ntransform = {m:?}"),
            );
            let s = parse(&text, "box.toml").unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(s.primitives().len(), 12);
            let centre = apply(&m, DVec3::ZERO).as_vec3();
            for p in s.primitives() {
                let Shape::Triangle(t) = p.shape else {
                    panic!("not a triangle")
                };
                let c = (t.v0 + t.v1 + t.v2) / 3.0;
                assert!(t.normal.dot(c - centre) > 0.0, "{m:?} {t:?}");
            }
        }
    }
}
