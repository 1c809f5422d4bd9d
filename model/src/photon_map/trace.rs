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
//!
//! The module is split by concept: this file (options, counters, errors, the entry point) and,
//! in `photon_map/trace/`, `tracer.rs` (emission, the paths through the scene, aiming at
//! specular objects, `R_avg`) and `maps.rs` (the passes run in parallel chunks, power scales,
//! quantisation into the maps).

mod maps;
mod tracer;

use maps::trace_with;
use tracer::CausticEmission;

use super::kdtree::{MapKind, PhotonMap};
use super::PhotonError;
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
