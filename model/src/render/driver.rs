//! One whole render of a scene: photon tracing, the photon maps in their memory images (or
//! unquantised for `--numerics f64`), the tile loop of [`super::render`], and the figures of
//! `stats.json` (documented in docs/stats.md).

use super::{render, Maps, Numerics, RenderError, RenderStats};
use crate::gatherer::functional::{FloatMap, ImageMap, RadianceSource};
use crate::image_io::Image;
use crate::photon_map::knn::NormalCheck;
use crate::photon_map::trace::{trace_photons, TraceError, TraceOptions, TraceStats};
use crate::photon_map::{MapView, PhotonError, PhotonMap};
use crate::scene::Scene;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Errors of a whole render.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("photon tracing: {0}")]
    Trace(#[from] TraceError),
    #[error("photon map: {0}")]
    Photon(#[from] PhotonError),
    #[error("{0}")]
    Render(#[from] RenderError),
    #[error("gatherer datapath: {0}")]
    Datapath(#[from] crate::gatherer::datapath::DatapathError),
    #[error("recording packet streams: {0}")]
    Record(String),
}

/// One photon map as the run used it.
#[derive(Clone, Debug, Serialize)]
pub struct MapFigures {
    pub name: &'static str,
    pub photons: u64,
    /// Size of its memory image (header + 16-byte records).
    pub image_bytes: u64,
    pub record_bytes: u64,
    pub power_scale: f32,
}

/// Seconds spent per phase.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Times {
    pub photon_tracing: f64,
    pub map_build: f64,
    pub render: f64,
    pub total: f64,
}

/// Everything `stats.json` reports.
#[derive(Clone, Debug, Serialize)]
pub struct RunFigures {
    pub scene: String,
    pub numerics: Numerics,
    pub width: u32,
    pub height: u32,
    /// The photon maps built; a scene without specular surfaces builds no caustic map.
    pub maps: Vec<MapFigures>,
    /// The units of the architecture and the request kinds this run exercised (a scene needs
    /// no more than it uses: without specular surfaces there is no caustic map and no caustic
    /// gather).
    pub units: Vec<String>,
    /// The fixed-point position frame: step in scene units and the box it spans.
    pub position_step: f64,
    pub position_origin: [f64; 3],
    pub position_extent: f64,
    pub k: u32,
    pub max_radius: f64,
    pub n_fg: u32,
    pub n_s: u32,
    pub render: RenderStats,
    /// Mean photons examined per gather, by kind.
    pub photons_examined_per_fg_gather: f64,
    pub photons_examined_per_caustic_gather: f64,
    /// Bytes read from the photon-map images by all gathers.
    pub photon_map_bytes_read: u64,
    pub tracing: TraceStatsJson,
    pub times: Times,
    pub warnings: Vec<String>,
}

/// The tracer's counters, for JSON.
#[derive(Clone, Debug, Serialize)]
pub struct TraceStatsJson {
    pub global_emitted: u64,
    pub global_stored: u64,
    pub caustic_emitted: u64,
    pub caustic_stored: u64,
    pub ravg_photons: u64,
}

impl From<&TraceStats> for TraceStatsJson {
    fn from(s: &TraceStats) -> Self {
        TraceStatsJson {
            global_emitted: s.global.emitted,
            global_stored: s.global.stored,
            caustic_emitted: s.caustic.emitted,
            caustic_stored: s.caustic.stored,
            ravg_photons: s.ravg_photons,
        }
    }
}

/// Progress callbacks of a run.
pub trait Progress: Sync {
    fn phase(&self, _name: &str, _total: u64) {}
    fn advance(&self, _done: u64) {}
}

/// No progress reporting.
pub struct Quiet;
impl Progress for Quiet {}

fn figures(name: &'static str, map: &PhotonMap, image: &[u8]) -> MapFigures {
    MapFigures {
        name,
        photons: map.len() as u64,
        image_bytes: image.len() as u64,
        record_bytes: crate::photon_map::record::RECORD_BYTES as u64,
        power_scale: map.power_scale(),
    }
}

/// Trace, build and render `scene`; with `record`, write the packet streams of every tile and
/// the photon-map images there (docs/streams.md).
pub fn run(
    scene: &Scene,
    numerics: Numerics,
    record: Option<&Path>,
    progress: &dyn Progress,
) -> Result<(Image, RunFigures), DriverError> {
    if record.is_some() && numerics != Numerics::Packet {
        return Err(DriverError::Record(
            "streams exist only as packets: use --numerics packet".into(),
        ));
    }
    let t0 = Instant::now();
    let run = scene.run();
    progress.phase("photon tracing", 0);
    let traced = trace_photons(scene, &TraceOptions::from_run(run))?;
    let t_trace = t0.elapsed().as_secs_f64();

    let t1 = Instant::now();
    let g_img = traced.global.to_image();
    let c_img = traced.caustic.as_ref().map(|c| c.to_image());
    let mut maps_fig = vec![figures("global", &traced.global, &g_img)];
    if let (Some(c), Some(img)) = (&traced.caustic, &c_img) {
        maps_fig.push(figures("caustic", c, img));
    }
    let k = run.k as usize;
    let disc = f64::from(NormalCheck::DEFAULT_DISC_Q8) / 256.0;
    let (g_src, c_src): (Box<dyn RadianceSource>, Option<Box<dyn RadianceSource>>) = match numerics
    {
        Numerics::Packet => (
            Box::new(ImageMap::new(MapView::parse(&g_img)?, k, run.max_radius)?),
            match &c_img {
                Some(img) => Some(Box::new(ImageMap::new(
                    MapView::parse(img)?,
                    k,
                    run.max_radius,
                )?)),
                None => None,
            },
        ),
        Numerics::F64 => (
            Box::new(FloatMap::new(
                traced.global_f64.clone(),
                k,
                run.max_radius,
                disc,
            )),
            traced.caustic_f64.as_ref().map(|c| {
                Box::new(FloatMap::new(c.clone(), k, run.max_radius, disc))
                    as Box<dyn RadianceSource>
            }),
        ),
    };
    let bvh = scene.bvh();
    let t_build = t1.elapsed().as_secs_f64();

    let cam = scene.camera();
    let tiles = u64::from(cam.width.div_ceil(run.tile_width.max(1)))
        * u64::from(cam.height.div_ceil(run.tile_height.max(1)));
    progress.phase("rendering tiles", tiles);
    let t2 = Instant::now();
    let maps = Maps {
        global: g_src.as_ref(),
        caustic: c_src.as_deref(),
    };
    let (image, stats, logs) = render(scene, &bvh, &maps, numerics, record.is_some(), &|n| {
        progress.advance(n)
    })?;
    if let Some(dir) = record {
        super::streams::write(dir, scene, &logs, &g_img, c_img.as_deref())
            .map_err(|e| DriverError::Record(e.to_string()))?;
    }
    let t_render = t2.elapsed().as_secs_f64();

    let frame = scene.position_frame();
    let per = |g: &crate::gatherer::functional::GatherStats| {
        if g.gathers == 0 {
            0.0
        } else {
            g.photons_examined as f64 / g.gathers as f64
        }
    };
    let o = frame.origin();
    let mut units = vec![format!(
        "ray caster: {} eye, {} shadow, {} final-gather rays",
        stats.rays.eye, stats.rays.shadow, stats.rays.final_gather
    )];
    if stats.final_gather.gathers > 0 {
        units.push("photon gatherer: final-gather gathers in the indirect map".into());
    }
    if stats.caustic.gathers > 0 {
        units.push("photon gatherer: caustic gathers in the caustic map".into());
    }
    units.push("controller: tiles, caustic requests and final-gather rays".into());
    let figs = RunFigures {
        units,
        scene: scene.file().to_string(),
        numerics,
        width: cam.width,
        height: cam.height,
        maps: maps_fig,
        position_step: frame.step(),
        position_origin: [o.x, o.y, o.z],
        position_extent: frame.extent(),
        k: run.k,
        max_radius: run.max_radius,
        n_fg: run.final_gather_rays,
        n_s: run.shadow_rays,
        photons_examined_per_fg_gather: per(&stats.final_gather),
        photons_examined_per_caustic_gather: per(&stats.caustic),
        photon_map_bytes_read: stats.final_gather.bytes_read + stats.caustic.bytes_read,
        render: stats,
        tracing: (&traced.stats).into(),
        times: Times {
            photon_tracing: t_trace,
            map_build: t_build,
            render: t_render,
            total: t0.elapsed().as_secs_f64(),
        },
        warnings: scene.warnings().to_vec(),
    };
    Ok((image, figs))
}
