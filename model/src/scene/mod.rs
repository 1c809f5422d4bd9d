//! Scene description (issue 3): camera, materials, geometry, lights and run parameters, loaded
//! from TOML (`docs/scenes.md` is the format's written definition; `scenes/` holds the scenes).
//!
//! [`load`] / [`parse`] validate everything a renderer would otherwise trip over (degenerate
//! geometry, non-finite numbers, unknown materials, impossible parameters) and report it as a
//! [`SceneError`] naming the file, the key path and, where it can be found, the line. A loaded
//! [`Scene`] keeps the geometry as written (f64, [`Scene::objects`], [`Scene::lights`]) and as the
//! ray caster's flat primitive list (f32 triangles and spheres, [`Scene::primitives`]).
//!
//! Conventions: a quad's corners go counter-clockwise seen from the side its normal points to
//! (right-hand rule: `normal ~ (c1 - c0) x (c2 - c1)`); box faces and spheres face outwards;
//! lights are one-sided and emit on their normal's side.

pub mod error;
mod raw;

use std::ops::Range;
use std::path::{Path, PathBuf};

use glam::DVec3;

use error::Ctx;
pub use error::{SceneError, SceneErrorKind};
use raw::{Affine, GeometryType, MaterialType, RawScene, IDENTITY};

use crate::num::PositionFrame;
use crate::params::Params;
use crate::ray_caster::bvh::Bvh;
use crate::ray_caster::geometry::{Primitive, Ray, Shape, Sphere, Triangle};

/// Relative tolerance of the quad planarity check: every corner within this fraction of the
/// longest diagonal from the quad's plane.
pub const PLANARITY_TOLERANCE: f64 = 1e-6;

/// The position step should resolve the smallest feature (shortest triangle edge, smallest
/// sphere diameter) to this fraction; a coarser step gives a warning.
pub const FEATURE_RESOLUTION: f64 = 1e-3;

/// The maximum gather radius should span at least this many position steps; fewer gives a
/// warning.
pub const MIN_RADIUS_STEPS: f64 = 100.0;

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

/// Pixel reconstruction filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFilter {
    /// Average over the pixel's square (one pixel wide box).
    Box,
}

/// The run's parameters (`[run]`; defaults in `docs/scenes.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunParams {
    /// Photons emitted for the global photon map.
    pub global_photons: u64,
    /// Photons emitted for the caustic photon map (0: no caustic map).
    pub caustic_photons: u64,
    /// Photons per radiance estimate (k nearest).
    pub k: u32,
    /// Maximum gather radius, scene units.
    pub max_radius: f64,
    /// Tile width in pixels (1..=16).
    pub tile_width: u32,
    /// Tile height in pixels (1..=16).
    pub tile_height: u32,
    /// Shadow rays per light sample point (N_S).
    pub shadow_rays: u32,
    /// Final-gather rays per pixel sample (N_FG).
    pub final_gather_rays: u32,
    /// Energy-table size C_J = theta x phi cells.
    pub energy_table: Params,
    /// Seed of the photon tracing.
    pub photon_seed: u64,
    /// Seed of the rendering pass (pixel samples, final gather, shadow rays).
    pub render_seed: u64,
    /// Samples per pixel.
    pub pixel_samples: u32,
    /// Pixel filter.
    pub filter: PixelFilter,
    /// Irradiance caching in the controller (section 7.3.3, chapter 5).
    pub irradiance_cache: bool,
    /// Irradiance-cache error bound eps_max on `|x - x_j| / Ravg + sqrt(1 - n . n_j)`.
    pub eps_max: f64,
    /// Combined importance sampling of final-gather directions (chapter 6).
    pub importance_sampling: bool,
    /// Floor added to every energy-table cell, as a fraction of the table's mean cell.
    pub is_floor: f64,
    /// Order in which a tile's final-gather rays leave the controller.
    pub reorder: Reorder,
    /// Direction bins per axis of the reordering (bins = direction_bins^2).
    pub direction_bins: u32,
}

/// The order of a tile's final-gather rays (section 7.3.3, chapter 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Reorder {
    /// Pixel by pixel, as generated.
    None,
    /// Direction-binned: one pass per bin over the stored rays.
    Binned,
}

impl RunParams {
    fn from_raw(r: &raw::RawRun) -> Self {
        Self {
            global_photons: r.global_photons,
            caustic_photons: r.caustic_photons,
            k: r.k,
            max_radius: r.max_radius,
            tile_width: r.tile_size[0],
            tile_height: r.tile_size[1],
            shadow_rays: r.shadow_rays,
            final_gather_rays: r.final_gather_rays,
            energy_table: Params {
                c_j_theta: r.c_j_theta as usize,
                c_j_phi: r.c_j_phi as usize,
            },
            photon_seed: r.photon_seed,
            render_seed: r.render_seed,
            pixel_samples: r.pixel_samples,
            filter: match r.filter {
                raw::RawFilter::Box => PixelFilter::Box,
            },
            irradiance_cache: r.irradiance_cache,
            eps_max: r.eps_max,
            importance_sampling: r.importance_sampling,
            is_floor: r.is_floor,
            reorder: match r.reorder {
                raw::RawReorder::None => Reorder::None,
                raw::RawReorder::Binned => Reorder::Binned,
            },
            direction_bins: r.direction_bins,
        }
    }
}

impl Default for RunParams {
    /// The documented defaults of `[run]`.
    fn default() -> Self {
        Self::from_raw(&raw::RawRun::default())
    }
}

/// A loaded, validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    file: String,
    camera: Camera,
    materials: Vec<Material>,
    objects: Vec<Object>,
    lights: Vec<Light>,
    primitives: Vec<Primitive>,
    run: RunParams,
    bounds: (DVec3, DVec3),
    frame: PositionFrame,
    warnings: Vec<String>,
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

/// The scene file's name (for errors) and text.
fn read_text(path: &Path) -> Result<(String, String), SceneError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((file, text)),
        Err(e) => Err(SceneError {
            file,
            key: String::new(),
            line: None,
            column: None,
            kind: SceneErrorKind::Io,
            message: format!("cannot read the scene file: {e}"),
        }),
    }
}

/// Reads and validates the scene file at `path` (OBJ paths are relative to its directory).
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let (file, text) = read_text(path)?;
    parse(&text, &file)
}

/// Scene text with `[run]` keys set (a missing `[run]` is added), the rest of the text
/// untouched so that the loader's line numbers stay true for every other key. The one
/// implementation of overrides: `pmsim render --set` and `pmsim sweep` both use it.
pub fn override_run_text(
    text: &str,
    origin: &str,
    settings: &[(String, toml_edit::Value)],
) -> Result<String, SceneError> {
    let bad = |message: String| SceneError {
        file: origin.to_string(),
        key: "run".into(),
        line: None,
        column: None,
        kind: SceneErrorKind::Syntax,
        message,
    };
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .map_err(|e| bad(format!("the scene is not valid TOML: {e}")))?;
    if !doc.contains_key("run") {
        doc["run"] = toml_edit::table();
    }
    let Some(run) = doc["run"].as_table_like_mut() else {
        return Err(bad("`run` is not a table".into()));
    };
    for (k, v) in settings {
        run.insert(k, toml_edit::Item::Value(v.clone()));
    }
    Ok(doc.to_string())
}

/// A `KEY=VALUE` override as [`override_run_text`] takes it: the value is a TOML literal
/// (`20`, `false`, `"none"`, `[8, 8]`) or a bare word taken as a string.
pub fn parse_override(o: &str) -> Result<(String, toml_edit::Value), String> {
    let Some((k, v)) = o.split_once('=') else {
        return Err(format!("override {o:?}: expected KEY=VALUE"));
    };
    let (k, v) = (k.trim(), v.trim());
    if k.is_empty() || !k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(format!("override {o:?}: {k:?} is not a key name"));
    }
    if v.is_empty() {
        return Err(format!("override {o:?}: empty value"));
    }
    let value = v
        .parse::<toml_edit::Value>()
        .unwrap_or_else(|_| toml_edit::Value::from(v));
    Ok((k.to_string(), value))
}

/// Loads `path` with `[run]` keys replaced by `KEY=VALUE` overrides ([`parse_override`]).
/// Unknown keys and bad values are reported by the normal validation, naming `run.KEY`.
pub fn load_with_run_overrides(path: &Path, overrides: &[String]) -> Result<Scene, SceneError> {
    if overrides.is_empty() {
        return load(path);
    }
    let (file, text) = read_text(path)?;
    let settings = overrides
        .iter()
        .map(|o| parse_override(o))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|message| SceneError {
            file: file.clone(),
            key: "run".into(),
            line: None,
            column: None,
            kind: SceneErrorKind::Value,
            message,
        })?;
    let text = override_run_text(&text, &file, &settings)?;
    parse(&text, &file)
}

/// Parses and validates scene text; `origin` names it in errors and its directory is where OBJ
/// paths are resolved (`parse(text, "scenes/x.toml")` loads meshes from `scenes/`).
pub fn parse(text: &str, origin: &str) -> Result<Scene, SceneError> {
    let ctx = Ctx { file: origin, text };
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        ctx.err_at(
            SceneErrorKind::Syntax,
            e.span().map(|s| s.start),
            e.message(),
        )
    })?;
    check_finite(&ctx, &toml::Value::Table(table), &mut String::new())?;
    let raw: RawScene = toml::from_str(text).map_err(|e| {
        ctx.err_at(
            SceneErrorKind::Schema,
            e.span().map(|s| s.start),
            e.message(),
        )
    })?;
    Builder::new(&ctx, Path::new(origin)).build(&raw)
}

/// First NaN or infinite float anywhere in the document.
fn check_finite(ctx: &Ctx<'_>, v: &toml::Value, path: &mut String) -> Result<(), SceneError> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Err(ctx.err(
            SceneErrorKind::NonFinite,
            path,
            format!("{f} is not a finite number"),
        )),
        toml::Value::Table(t) => {
            for (k, v) in t {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                check_finite(ctx, v, path)?;
                path.truncate(len);
            }
            Ok(())
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                check_finite(ctx, v, path)?;
                path.truncate(len);
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// `x > min`, false when either is NaN.
fn above(x: f64, min: f64) -> bool {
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

struct Builder<'a> {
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
    fn new(ctx: &'a Ctx<'a>, base: &Path) -> Self {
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

    fn value(&self, key: &str, message: impl Into<String>) -> SceneError {
        self.err(SceneErrorKind::Value, key, message)
    }

    fn build(mut self, raw: &RawScene) -> Result<Scene, SceneError> {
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

    fn run(&self, raw: &RawScene) -> Result<RunParams, SceneError> {
        let r = &raw.run;
        let at_least_one = [
            ("global_photons", r.global_photons),
            ("k", u64::from(r.k)),
            ("shadow_rays", u64::from(r.shadow_rays)),
            ("final_gather_rays", u64::from(r.final_gather_rays)),
            ("c_j_theta", u64::from(r.c_j_theta)),
            ("c_j_phi", u64::from(r.c_j_phi)),
            ("pixel_samples", u64::from(r.pixel_samples)),
            ("direction_bins", u64::from(r.direction_bins)),
        ];
        for (k, v) in at_least_one {
            if v == 0 {
                return Err(self.value(&format!("run.{k}"), format!("{k} = 0: must be at least 1")));
            }
        }
        if !above(r.max_radius, 0.0) {
            return Err(self.value(
                "run.max_radius",
                format!("max_radius {} must be positive", r.max_radius),
            ));
        }
        if !above(r.eps_max, 0.0) {
            return Err(self.value(
                "run.eps_max",
                format!("eps_max {} must be positive", r.eps_max),
            ));
        }
        if !(r.is_floor.is_finite() && r.is_floor >= 0.0) {
            return Err(self.value(
                "run.is_floor",
                format!("is_floor {} must be finite and >= 0", r.is_floor),
            ));
        }
        if r.direction_bins > 64 {
            return Err(self.value(
                "run.direction_bins",
                format!(
                    "direction_bins {} must be 1..=64 (bins = direction_bins^2)",
                    r.direction_bins
                ),
            ));
        }
        let tile_max = [crate::params::TILE_W as u32, crate::params::TILE_H as u32];
        for (&side, max) in r.tile_size.iter().zip(tile_max) {
            if side == 0 || side > max {
                return Err(self.value(
                    "run.tile_size",
                    format!(
                        "tile_size {:?}: each side must be 1..={max} (pixel offsets are 4 bits)",
                        r.tile_size
                    ),
                ));
            }
        }
        let run = RunParams::from_raw(r);
        run.energy_table
            .validate()
            .map_err(|e| self.value("run.c_j_theta", e))?;
        Ok(run)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
