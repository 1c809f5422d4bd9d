//! Scene description: camera, materials, geometry, lights and run parameters, loaded from TOML.
//! The seed chapter takes a scene as given (its ray caster, section 7.3.2, reads one); the
//! format's written definition is `docs/scenes.md`, and `scenes/` holds the scenes.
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
//!
//! Files: `types.rs` (the loaded scene's types), `run.rs` (`[run]`), `load.rs` (reading,
//! parsing and `[run]` overrides), `builder.rs` (validation and geometry), `raw.rs` (the file
//! as written), `error.rs` ([`SceneError`] and its locator). Consumers: `crate::render`,
//! `crate::photon_map::trace`, `crate::ray_caster`.

mod builder;
pub mod error;
mod load;
mod raw;
mod run;
mod types;

pub use error::{OverrideError, SceneError, SceneErrorKind};
pub use load::{
    load, load_with_run_overrides, override_run_text, parse, parse_override, with_defaults,
};
pub use run::{DensityEstimate, IcScope, PixelFilter, Reorder, RunParams};
pub use types::{Camera, Light, Material, MaterialKind, Object, ObjectShape, Quad, Scene};

/// Relative tolerance of the quad planarity check: every corner within this fraction of the
/// longest diagonal from the quad's plane.
pub const PLANARITY_TOLERANCE: f64 = 1e-6;

/// The position step should resolve the smallest feature (shortest triangle edge, smallest
/// sphere diameter) to this fraction; a coarser step gives a warning.
pub const FEATURE_RESOLUTION: f64 = 1e-3;

/// The maximum gather radius should span at least this many position steps; fewer gives a
/// warning.
pub const MIN_RADIUS_STEPS: f64 = 100.0;
