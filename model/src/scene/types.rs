//! The loaded scene's types (`docs/scenes.md`; the seed takes the scene as given): pinhole
//! [`Camera`], [`Material`]s, the `[[geometry]]` entries as [`Object`]s, one-sided quad
//! [`Light`]s, and [`Scene`], which also holds the ray caster's (section 7.3.2) flat primitive
//! list. Partners: `builder.rs` fills them in from the file, `run.rs` holds `[run]`.

use std::ops::Range;
use std::path::PathBuf;

use glam::DVec3;

use super::RunParams;
use crate::num::PositionFrame;
use crate::ray_caster::bvh::Bvh;
use crate::ray_caster::geometry::{Primitive, Ray};

/// Pinhole camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub position: DVec3,
    /// Point the camera looks at (the image centre).
    pub look_at: DVec3,
    /// Up hint (the image's up is its component orthogonal to the view direction).
    pub up: DVec3,
    /// Field of view across the image's smaller axis, degrees.
    pub fov_deg: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl Camera {
    /// Orthonormal basis `(forward, right, up)`; `right = forward x up_hint`, normalised.
    pub fn basis(&self) -> (DVec3, DVec3, DVec3) {
        let forward = (self.look_at - self.position).normalize();
        let right = forward.cross(self.up).normalize();
        let up = right.cross(forward);
        (forward, right, up)
    }

    /// Unit direction through image position `(x, y)` in pixels: `(0, 0)` is the top-left
    /// corner of the image, `(width, height)` the bottom-right, pixel `(i, j)` covers
    /// `[i, i + 1] x [j, j + 1]`. The smaller axis spans the field of view.
    pub fn direction(&self, x: f64, y: f64) -> DVec3 {
        let (forward, right, up) = self.basis();
        let w = f64::from(self.width);
        let h = f64::from(self.height);
        let s = w.min(h);
        let tan_half = (self.fov_deg.to_radians() * 0.5).tan();
        let sx = (2.0 * x - w) / s * tan_half;
        let sy = (h - 2.0 * y) / s * tan_half;
        (forward + right * sx + up * sy).normalize()
    }

    /// The primary ray through image position `(x, y)` (see [`Camera::direction`]), in f32.
    pub fn ray(&self, x: f64, y: f64) -> Ray {
        Ray::new(self.position.as_vec3(), self.direction(x, y).as_vec3())
    }
}

/// Reflection model of a material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MaterialKind {
    /// Ideal diffuse reflector, BRDF `reflectance / pi` (linear RGB, each in `[0, 1]`).
    Lambertian {
        /// RGB reflectance.
        reflectance: DVec3,
    },
    /// Ideal specular reflector scaled by `reflectance`.
    Mirror {
        /// RGB reflectance.
        reflectance: DVec3,
    },
    /// Smooth dielectric (Fresnel reflection and refraction), outside medium of index 1.
    Dielectric {
        /// Index of refraction.
        ior: f64,
    },
}

/// A named material; primitives refer to it by its index in [`Scene::materials`].
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Its name in the scene file.
    pub name: String,
    /// Its reflection model.
    pub kind: MaterialKind,
}

/// A planar convex quad, corners counter-clockwise seen from its normal's side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quad {
    /// Corners in order.
    pub corners: [DVec3; 4],
    /// Unit normal, `normalize((c2 - c0) x (c3 - c1))` (for a planar convex quad the same
    /// direction as `(c1 - c0) x (c2 - c1)`).
    pub normal: DVec3,
    /// Area, `|(c2 - c0) x (c3 - c1)| / 2`.
    pub area: f64,
}

impl Quad {
    /// The two triangles `(c0, c1, c2)` and `(c0, c2, c3)`, both oriented like the quad.
    pub fn triangles(&self) -> [[DVec3; 3]; 2] {
        let c = self.corners;
        [[c[0], c[1], c[2]], [c[0], c[2], c[3]]]
    }

    /// The point with parameters `(u, v)` in `[0, 1]^2`, bilinear over the corners (uniform in
    /// area for a parallelogram).
    pub fn point(&self, u: f64, v: f64) -> DVec3 {
        let c = self.corners;
        let a = c[0].lerp(c[1], u);
        let b = c[3].lerp(c[2], u);
        a.lerp(b, v)
    }
}

/// The shape of a geometry entry, as written in the scene file.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectShape {
    /// A quad.
    Quad(Quad),
    /// The cube `[-1, 1]^3` mapped by a 3x4 affine matrix (rows; last column translation).
    Box {
        /// The matrix.
        transform: [[f64; 4]; 3],
    },
    /// A sphere.
    Sphere {
        /// Centre.
        centre: DVec3,
        /// Radius.
        radius: f64,
    },
    /// A triangle mesh from a Wavefront OBJ file.
    Mesh {
        /// The OBJ file (resolved against the scene file's directory).
        path: PathBuf,
        /// Affine transform applied to the OBJ's vertices.
        transform: [[f64; 4]; 3],
        /// Number of triangles kept (degenerate ones are dropped with a warning).
        triangles: usize,
    },
}

/// One `[[geometry]]` entry.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// Optional name.
    pub name: Option<String>,
    /// Its shape.
    pub shape: ObjectShape,
    /// Material index.
    pub material: usize,
    /// Its primitives in [`Scene::primitives`].
    pub prims: Range<usize>,
}

/// A one-sided quad area light, emitting on the side of its normal.
#[derive(Clone, Debug, PartialEq)]
pub struct Light {
    /// Optional name.
    pub name: Option<String>,
    /// Its surface (the normal is the emitting side).
    pub quad: Quad,
    /// Emitted radiance (linear RGB, W sr^-1 m^-2 in scene units), uniform over the quad.
    pub radiance: DVec3,
    /// Material of the light's surface if it is also geometry (reflects light, blocks rays).
    pub material: Option<usize>,
    /// Its primitives in [`Scene::primitives`] (empty if it has no material).
    pub prims: Range<usize>,
}

impl Light {
    /// Area of the quad.
    pub fn area(&self) -> f64 {
        self.quad.area
    }

    /// Unit normal, the emitting side.
    pub fn normal(&self) -> DVec3 {
        self.quad.normal
    }

    /// Emitted power (flux) of a one-sided Lambertian emitter: `pi * area * radiance`.
    pub fn power(&self) -> DVec3 {
        self.radiance * (std::f64::consts::PI * self.quad.area)
    }
}

/// A loaded, validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    pub(super) file: String,
    pub(super) camera: Camera,
    pub(super) materials: Vec<Material>,
    pub(super) objects: Vec<Object>,
    pub(super) lights: Vec<Light>,
    pub(super) primitives: Vec<Primitive>,
    pub(super) run: RunParams,
    pub(super) bounds: (DVec3, DVec3),
    pub(super) frame: PositionFrame,
    pub(super) warnings: Vec<String>,
}

impl Scene {
    /// The scene file's name (as given to [`load`] or [`parse`]).
    pub fn file(&self) -> &str {
        &self.file
    }
    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }
    /// Materials in file order; primitives refer to them by index.
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }
    /// Index of the material called `name`.
    pub fn material_index(&self, name: &str) -> Option<usize> {
        self.materials.iter().position(|m| m.name == name)
    }
    /// The `[[geometry]]` entries in file order.
    pub fn objects(&self) -> &[Object] {
        &self.objects
    }
    /// The `[[lights]]` in file order.
    pub fn lights(&self) -> &[Light] {
        &self.lights
    }
    /// Flat primitive list for the ray caster: the geometry entries' primitives in file order,
    /// then those of the lights that have a material.
    pub fn primitives(&self) -> &[Primitive] {
        &self.primitives
    }
    /// The run's parameters.
    pub fn run(&self) -> &RunParams {
        &self.run
    }
    /// Bounding box `(min, max)` of all geometry (every primitive, lights with a material
    /// included), computed in f64 from the geometry as written.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.bounds
    }
    /// `PositionFrame::fit(bounds)`: the packets' position codes for this scene.
    pub fn position_frame(&self) -> PositionFrame {
        self.frame
    }
    /// Non-fatal remarks (coarse position step, dropped degenerate mesh triangles, ...).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }
    /// Render at `width` x `height` instead of the file's size (both at least 1; the field of
    /// view keeps spanning the smaller axis).
    pub fn set_image_size(&mut self, width: u32, height: u32) {
        self.camera.width = width.max(1);
        self.camera.height = height.max(1);
    }
    /// A BVH over [`Scene::primitives`].
    pub fn bvh(&self) -> Bvh {
        Bvh::build(&self.primitives)
    }
}
