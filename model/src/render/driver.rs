//! One whole render of a scene through the untimed architecture (seed section 7.3): photon
//! tracing, the photon maps in their memory images (or unquantised for `--numerics f64`), the
//! tile loop of [`super::render`], and the figures of `stats.json` (documented in
//! docs/stats.md), with the controller's storage of section 7.3.3.2. Partners: `tile.rs`,
//! `streams.rs` (`--record`), `crate::bandwidth` (`--bandwidth`); callers `pmsim render`
//! (`testbench/src/cli/render.rs`) and the sweep (`testbench/src/study/sweep.rs`).

use super::{render, Maps, Numerics, RenderError, RenderOptions, RenderStats};
use crate::gatherer::functional::{FloatMap, Gatherer, ImageMap};
use crate::image_io::Image;
use crate::photon_map::knn::NormalCheck;
use crate::photon_map::trace::{trace_photons, TraceError, TraceOptions, TraceStats};
use crate::photon_map::{MapView, PhotonError, PhotonMap};
use crate::scene::{DensityEstimate, RunParams, Scene};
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
    #[error("recording packet streams: streams exist only as packets: use --numerics packet")]
    RecordNeedsPackets,
    #[error(
        "recording packet streams: density_estimate = \"k_minus_1\" is the model's alone (the \
         gatherer RTL sums all k photons, and the co-simulations replay recordings against it): \
         record with density_estimate = \"k\""
    )]
    RecordNeedsHardwareEstimate,
    #[error("recording packet streams in {}", dir.display())]
    Record {
        /// The stream directory.
        dir: std::path::PathBuf,
        /// What went wrong.
        #[source]
        source: std::io::Error,
    },
    #[error("bandwidth study: {0}")]
    Bandwidth(#[from] crate::bandwidth::BandwidthError),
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
    /// N_FG: final-gather rays per final-gathering pixel sample.
    pub n_fg: u32,
    /// N_S: shadow rays per shading point.
    pub n_s: u32,
    /// P: pixels per tile.
    pub p: u32,
    /// R_FG: fraction of pixels doing a final gather (over all pixels, as the chapter's
    /// `P R_FG N_FG` counts them).
    pub r_fg: f64,
    /// L_IC: links per pixel in the irradiance cache's linked lists.
    pub l_ic: f64,
    /// C_J: energy-table cells.
    pub c_j: usize,
    pub irradiance_cache: IrradianceCacheFigures,
    pub importance_sampling: ImportanceFigures,
    pub reordering: ReorderFigures,
    /// The controller's storage (section 7.3.3.2): from the mean L_IC and R_FG, and from the
    /// worst tile's.
    pub controller_storage: StorageFigures,
    pub render: RenderStats,
    /// Photon-map bytes fetched through the cache model by the frame's final gathers, per
    /// image layout (`heap`, `blocked:L`) and order (docs/bandwidth.md); `null` unless measured.
    pub photon_map_bytes:
        Option<std::collections::BTreeMap<String, std::collections::BTreeMap<String, u64>>>,
    /// The whole bandwidth study of the heap image (docs/bandwidth.md); `null` unless measured.
    pub bandwidth: Option<crate::bandwidth::BandwidthReport>,
    /// The same for the other image layouts measured (`bottom:4`).
    pub bandwidth_layouts: Vec<crate::bandwidth::BandwidthReport>,
    /// Mean photons examined per gather, by kind.
    pub photons_examined_per_fg_gather: f64,
    pub photons_examined_per_caustic_gather: f64,
    /// Bytes read from the photon-map images by all gathers.
    pub photon_map_bytes_read: u64,
    pub tracing: TraceStatsJson,
    pub times: Times,
    pub warnings: Vec<String>,
}

/// Irradiance caching (section 7.3.3, chapter 5).
#[derive(Clone, Debug, Serialize)]
pub struct IrradianceCacheFigures {
    pub enabled: bool,
    pub eps_max: f64,
    /// Pixels with a diffuse hit.
    pub hit_pixels: u64,
    /// Pixels that final-gathered (the cache's records).
    pub records: u64,
    /// Pixels that interpolated from records.
    pub interpolated: u64,
    pub links: u64,
    /// R_FG over pixels with a hit.
    pub r_fg_of_hits: f64,
    pub records_considered: u64,
    /// Records whose R_avg was unknown and fell back to the maximum gather radius.
    pub ravg_unknown: u64,
}

/// Combined importance sampling (chapter 6).
#[derive(Clone, Debug, Serialize)]
pub struct ImportanceFigures {
    pub enabled: bool,
    pub is_floor: f64,
    pub brdf_fraction: f32,
    /// IS/Ravg gathers and the photons they examined.
    pub is_ravg_gathers: u64,
    pub photons_examined_per_is_gather: f64,
}

/// Final-gather reordering in the controller.
#[derive(Clone, Debug, Serialize)]
pub struct ReorderFigures {
    pub order: crate::scene::Reorder,
    pub direction_bins: u32,
    /// Rays sent at a different position than generated.
    pub rays_moved: u64,
}

/// The controller's storage, bytes.
#[derive(Clone, Debug, Serialize)]
pub struct StorageFigures {
    pub mean: crate::controller::storage::ControllerStorage,
    pub worst_tile: crate::controller::storage::ControllerStorage,
    /// The chapter's own figures at its parameters: about 9 KB of links, 33 KB of rays.
    pub chapter_links_kb: f64,
    pub chapter_fg_rays_kb: f64,
    /// What the controller's RTL memories hold (fixed by the hardware, not by the run).
    pub rtl: crate::controller::storage::RtlStorage,
}

/// The tracer's counters, for JSON.
#[derive(Clone, Debug, Serialize)]
pub struct TraceStatsJson {
    pub global_emitted: u64,
    pub global_stored: u64,
    pub caustic_emitted: u64,
    pub caustic_stored: u64,
    pub ravg_photons: u64,
    /// Rays photon tracing cast, both maps: every path segment (a surface hit or an escape).
    pub photon_rays: u64,
}

impl From<&TraceStats> for TraceStatsJson {
    fn from(s: &TraceStats) -> Self {
        TraceStatsJson {
            global_emitted: s.global.emitted,
            global_stored: s.global.stored,
            caustic_emitted: s.caustic.emitted,
            caustic_stored: s.caustic.stored,
            ravg_photons: s.ravg_photons,
            photon_rays: s.global.bounces
                + s.global.escaped
                + s.caustic.bounces
                + s.caustic.escaped,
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

/// One frame's final gathers as the bandwidth study takes them (`pmsim bandwidth`).
pub struct FrameGathers {
    /// The global map's heap image.
    pub image: Vec<u8>,
    /// The frame's final-gather rays, as the render's controller sent them.
    pub queries: Vec<crate::bandwidth::FgQuery>,
    pub k: usize,
    pub max_radius: f64,
    pub layout: crate::bandwidth::FrameLayout,
    /// Stored photons in the global map.
    pub photons: u64,
    /// Photons examined per final-gather gather in the render (the hardware's traversal).
    pub photons_examined_per_fg_gather: f64,
}

/// The packet-numerics gatherer over the maps' memory images (`caustic` when the scene has
/// one), with the scene's k, radius bound, density estimate and energy table: the one place
/// `frame_gathers` and `run_split` build it.
fn packet_gatherer<'a>(
    run: &RunParams,
    global: &'a [u8],
    caustic: Option<&'a [u8]>,
) -> Result<Gatherer<'a>, DriverError> {
    let (k, est) = (run.k as usize, run.density_estimate);
    let map = |img: &'a [u8]| -> Result<ImageMap<'a>, DriverError> {
        Ok(ImageMap::new(MapView::parse(img)?, k, run.max_radius)?.with_estimate(est))
    };
    Ok(Gatherer {
        global: map(global)?,
        caustic: caustic.map(map).transpose()?,
        params: run.energy_table,
    })
}

/// Traces `scene`'s photons and renders it in packet numerics, collecting the final-gather
/// rays (as `run_with` with `bandwidth` does) but not analysing them.
pub fn frame_gathers(scene: &Scene, progress: &dyn Progress) -> Result<FrameGathers, DriverError> {
    let run = scene.run();
    progress.phase("photon tracing", 0);
    let traced = trace_photons(scene, &TraceOptions::from_run(run))?;
    let g_img = traced.global.to_image();
    let c_img = traced.caustic.as_ref().map(|c| c.to_image());
    let k = run.k as usize;
    let maps = Maps::Packet(packet_gatherer(run, &g_img, c_img.as_deref())?);
    let bvh = scene.bvh();
    let cam = scene.camera();
    let tiles = u64::from(cam.width.div_ceil(run.tile_width.max(1)))
        * u64::from(cam.height.div_ceil(run.tile_height.max(1)));
    progress.phase("rendering tiles", tiles);
    let options = RenderOptions {
        bandwidth: true,
        ..RenderOptions::new(Numerics::Packet)
    };
    let out = render(scene, &bvh, &maps, &options, &|n| progress.advance(n))?;
    let g = &out.stats.final_gather;
    let per = if g.gathers == 0 {
        0.0
    } else {
        g.photons_examined as f64 / g.gathers as f64
    };
    drop(maps);
    Ok(FrameGathers {
        photons: traced.global.len() as u64,
        image: g_img,
        queries: out.queries,
        k,
        max_radius: run.max_radius,
        layout: crate::bandwidth::FrameLayout {
            width: cam.width,
            tile_width: run.tile_width,
            tile_height: run.tile_height,
            direction_bins: run.direction_bins,
        },
        photons_examined_per_fg_gather: per,
    })
}

/// Trace, build and render `scene`; with `record`, write the packet streams of every tile and
/// the photon-map images there (docs/streams.md).
pub fn run(
    scene: &Scene,
    numerics: Numerics,
    record: Option<&Path>,
    progress: &dyn Progress,
) -> Result<(Image, RunFigures), DriverError> {
    run_with(
        scene,
        &RenderOptions {
            record,
            ..RenderOptions::new(numerics)
        },
        progress,
    )
}

/// [`run`] with all the options.
pub fn run_with(
    scene: &Scene,
    options: &RenderOptions<'_>,
    progress: &dyn Progress,
) -> Result<(Image, RunFigures), DriverError> {
    run_split(scene, options, progress).map(|(img, _, figs)| (img, figs))
}

/// [`run_with`] with the image's direct part as well (`RenderOutput::direct`: the ray
/// caster's `l_direct`; the indirect part is the image minus it).
pub fn run_split(
    scene: &Scene,
    options: &RenderOptions<'_>,
    progress: &dyn Progress,
) -> Result<(Image, Image, RunFigures), DriverError> {
    let (numerics, record) = (options.numerics, options.record);
    if record.is_some() && numerics != Numerics::Packet {
        return Err(DriverError::RecordNeedsPackets);
    }
    if record.is_some() && scene.run().density_estimate != DensityEstimate::K {
        return Err(DriverError::RecordNeedsHardwareEstimate);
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
    let est = run.density_estimate;
    let maps = match numerics {
        Numerics::Packet => Maps::Packet(packet_gatherer(run, &g_img, c_img.as_deref())?),
        Numerics::F64 => Maps::F64 {
            global: FloatMap::new(traced.global_f64.clone(), k, run.max_radius, disc)
                .with_estimate(est),
            caustic: traced
                .caustic_f64
                .as_ref()
                .map(|c| FloatMap::new(c.clone(), k, run.max_radius, disc).with_estimate(est)),
        },
    };
    let bvh = scene.bvh();
    let t_build = t1.elapsed().as_secs_f64();

    let cam = scene.camera();
    let tiles = u64::from(cam.width.div_ceil(run.tile_width.max(1)))
        * u64::from(cam.height.div_ceil(run.tile_height.max(1)));
    progress.phase("rendering tiles", tiles);
    let t2 = Instant::now();
    let out = render(scene, &bvh, &maps, options, &|n| progress.advance(n))?;
    let (image, direct, stats, logs) = (out.image, out.direct, out.stats, out.logs);
    let bandwidth = if options.bandwidth && numerics == Numerics::Packet {
        progress.phase(
            "bandwidth: final gathers in every order through the cache",
            0,
        );
        let layout = crate::bandwidth::FrameLayout {
            width: cam.width,
            tile_width: run.tile_width,
            tile_height: run.tile_height,
            direction_bins: run.direction_bins,
        };
        // The heap image (the hardware's) and the bottom-aligned blocked layout of four
        // levels (the best measured, docs/bandwidth.md "Layouts"), in one pass of traces.
        let cache = crate::bandwidth::CacheConfig::default();
        let nodes = MapView::parse(&g_img)?.len();
        let sinks = [
            crate::bandwidth::Sink {
                layout: crate::photon_map::ImageLayout::Heap,
                cache,
            },
            crate::bandwidth::Sink {
                layout: crate::photon_map::ImageLayout::bottom_blocked(4, nodes),
                cache,
            },
        ];
        Some(crate::bandwidth::analyse_many(
            &out.queries,
            &MapView::parse(&g_img)?,
            k,
            run.max_radius,
            layout,
            &crate::bandwidth::StudyOptions::default(),
            &sinks,
            &|_| {},
        )?)
    } else {
        None
    };
    if let Some(dir) = record {
        super::streams::write(dir, scene, &logs, &g_img, c_img.as_deref()).map_err(|source| {
            DriverError::Record {
                dir: dir.to_path_buf(),
                source,
            }
        })?;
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
    units.push(format!(
        "controller: tiles, irradiance cache {}, importance sampling {}, {:?} reordering",
        if run.irradiance_cache { "on" } else { "off" },
        if run.importance_sampling { "on" } else { "off" },
        run.reorder
    ));
    let c = &stats.controller;
    let pixels = stats.pixels.max(1) as f64;
    let p = run.tile_width * run.tile_height;
    let r_fg = c.fg_pixels as f64 / pixels;
    let l_ic = c.links as f64 / pixels;
    let n_fg = run.final_gather_rays;
    use crate::controller::storage::ControllerStorage;
    if stats.is_ravg.gathers > 0 {
        units.push("photon gatherer: importance-sampling/Ravg gathers in the indirect map".into());
    }
    let photon_map_bytes = bandwidth.as_ref().map(|reports| {
        reports
            .iter()
            .map(|b| {
                let by_order = b
                    .orders
                    .iter()
                    .map(|o| (o.order.name().to_string(), o.bytes_fetched))
                    .collect();
                (b.image_layout.name(), by_order)
            })
            .collect()
    });
    let (bandwidth, bandwidth_layouts) = match bandwidth {
        Some(mut v) if !v.is_empty() => {
            let heap = v.remove(0);
            (Some(heap), v)
        }
        _ => (None, Vec::new()),
    };
    let figs = RunFigures {
        photon_map_bytes,
        bandwidth,
        bandwidth_layouts,
        p,
        r_fg,
        l_ic,
        c_j: run.energy_table.c_j(),
        irradiance_cache: IrradianceCacheFigures {
            enabled: run.irradiance_cache,
            eps_max: run.eps_max,
            hit_pixels: c.hit_pixels,
            records: c.fg_pixels,
            interpolated: c.ic_pixels,
            links: c.links,
            r_fg_of_hits: c.fg_pixels as f64 / c.hit_pixels.max(1) as f64,
            records_considered: c.records_considered,
            ravg_unknown: c.ravg_unknown,
        },
        importance_sampling: ImportanceFigures {
            enabled: run.importance_sampling,
            is_floor: run.is_floor,
            brdf_fraction: crate::controller::importance::BRDF_FRACTION,
            is_ravg_gathers: stats.is_ravg.gathers,
            photons_examined_per_is_gather: per(&stats.is_ravg),
        },
        reordering: ReorderFigures {
            order: run.reorder,
            direction_bins: run.direction_bins,
            rays_moved: c.fg_rays_reordered,
        },
        controller_storage: StorageFigures {
            mean: ControllerStorage::new(p, l_ic, r_fg, n_fg),
            worst_tile: ControllerStorage::new(p, c.max_tile_l_ic, c.max_tile_r_fg, n_fg),
            chapter_links_kb: ControllerStorage::new(256, 4.0, 0.2, 64).links / 1024.0,
            chapter_fg_rays_kb: ControllerStorage::new(256, 4.0, 0.2, 64).fg_rays / 1024.0,
            rtl: crate::controller::storage::RtlStorage::new(),
        },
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
        photon_map_bytes_read: stats.final_gather.bytes_read
            + stats.caustic.bytes_read
            + stats.is_ravg.bytes_read,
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
    Ok((image, direct, figs))
}
