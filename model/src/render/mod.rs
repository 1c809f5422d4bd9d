//! The render path of the architecture, untimed (seed section 7.3), run as the controller
//! runs a tile (section 7.3.3; docs/controller.md): eye rays and direct light from the ray
//! caster (Table 7.2) into the central table; caustic and importance-sampling/Ravg requests to
//! the photon gatherer (Tables 7.4, 7.6); irradiance caching over the tile's records with
//! linked lists; final-gather directions from the combined p.d.f. table, all of a tile's rays
//! stored and sent in direction-binned order (Table 7.5); their hits through the ray caster to
//! the photon gatherer (Table 7.3) and the results (Table 7.6) accumulated into the frame buffer
//! and the records' irradiance, which the linked lists then spread.
//!
//! Two numeric modes of the same code: [`Numerics::Packet`] passes every value that crosses a
//! unit boundary through its encoded packet (16-bit positions and directions, binary16
//! weights and colours) and searches the photon maps' memory images with the hardware's integer
//! kNN; [`Numerics::F64`] keeps everything in f64 and searches unquantised photons.

pub mod driver;
pub mod streams;

pub mod accum;

use crate::controller::datapath::{self as cdp, CtrlConfig, HwRecord, HwTable};
use crate::controller::importance::{self, CombinedTable};
use crate::controller::irradiance_cache::{self, IrradianceCache};
use crate::controller::packets::{CausticRequest, FgRay, IsRavgRequest};
use crate::controller::reorder::send_order;
use crate::gatherer::functional::{FloatMap, GatherStats, Gatherer, RadianceSource};
use crate::image_io::Image;
use crate::num::{FormatError, Fp16, PositionFrame, QDir, QPos};
use crate::packet::{decode, encode, Packet, PacketError, PartialBrdf, PixelOffset, Rgb16};
use crate::params::Params;
use crate::ray_caster::bvh::Bvh;
use crate::ray_caster::packets::{EyeResult, FgHit};
use crate::ray_caster::trace::{DiffusePoint, EyeSample, RayCaster, RayCounts};
use crate::sampling::{Domain, Stream as Rng};
use crate::scene::Scene;
use accum::Accum;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

/// A unit boundary whose packets can be recorded (docs/streams.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stream {
    /// Ray caster -> controller, Table 7.2.
    RcCtrl,
    /// Controller -> photon gatherer, Table 7.4 (the `pg_req` bus).
    CtrlPg,
    /// Controller -> ray caster, Table 7.5.
    CtrlRc,
    /// Ray caster -> photon gatherer, Table 7.3.
    RcPg,
    /// Photon gatherer -> controller, Table 7.6 (the `pg_res` bus).
    PgCtrl,
}

impl Stream {
    pub const ALL: [Stream; 5] = [
        Stream::RcCtrl,
        Stream::CtrlPg,
        Stream::CtrlRc,
        Stream::RcPg,
        Stream::PgCtrl,
    ];

    /// File stem of the stream's recording.
    pub fn name(self) -> &'static str {
        match self {
            Stream::RcCtrl => "rc_to_ctrl",
            Stream::CtrlPg => "ctrl_to_pg",
            Stream::CtrlRc => "ctrl_to_rc",
            Stream::RcPg => "rc_to_pg",
            Stream::PgCtrl => "pg_to_ctrl",
        }
    }
}

/// One recorded packet: its stream and its bits (the variant's own length; a bus stream is
/// zero-extended to the bus width when written).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Recorded {
    pub stream: Stream,
    pub bits: crate::packet::PacketBits,
}

/// The packets of one tile in the order the untimed flow produced them, when recording.
pub type Log = Option<Vec<Recorded>>;

/// The tile's final-gather rays as the bandwidth study sees them, when collecting.
pub type Queries = Option<Vec<crate::bandwidth::FgQuery>>;

/// How values cross unit boundaries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Numerics {
    /// Through the encoded packets: the hardware's formats.
    Packet,
    /// f64 everywhere, no quantisation.
    F64,
}

/// Errors of a render.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("packet: {0}")]
    Packet(#[from] PacketError),
    #[error("number format: {0}")]
    Format(#[from] FormatError),
    #[error("controller configuration: {0}")]
    Ctrl(#[from] cdp::CtrlConfigError),
}

/// The photon maps the gatherer searches: the hardware's gatherer on memory images, or
/// unquantised photons for `--numerics f64`.
pub enum Maps<'a> {
    Packet(Gatherer<'a>),
    F64 {
        global: FloatMap,
        caustic: Option<FloatMap>,
    },
}

impl Maps<'_> {
    fn has_caustic(&self) -> bool {
        match self {
            Maps::Packet(g) => g.caustic.is_some(),
            Maps::F64 { caustic, .. } => caustic.is_some(),
        }
    }
}

/// The controller's work on its tiles (section 7.3.3; docs/stats.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ControllerStats {
    /// Pixels whose eye ray reached a diffuse surface.
    pub hit_pixels: u64,
    /// Pixels that final-gathered (records of the irradiance cache, or every hit pixel without
    /// caching).
    pub fg_pixels: u64,
    /// Pixels that took their indirect light from the irradiance cache.
    pub ic_pixels: u64,
    /// Links in the linked lists (one per usable record of an interpolating pixel).
    pub links: u64,
    /// Records considered by irradiance-cache lookups.
    pub records_considered: u64,
    /// Records whose R_avg was unknown (no nearby photon carried one).
    pub ravg_unknown: u64,
    /// The largest per-tile final-gather fraction and links per pixel seen.
    pub max_tile_r_fg: f64,
    pub max_tile_l_ic: f64,
    /// Final-gather rays whose stored send position differs from their generation position.
    pub fg_rays_reordered: u64,
}

impl ControllerStats {
    fn add(&mut self, o: &ControllerStats) {
        self.hit_pixels += o.hit_pixels;
        self.fg_pixels += o.fg_pixels;
        self.ic_pixels += o.ic_pixels;
        self.links += o.links;
        self.records_considered += o.records_considered;
        self.ravg_unknown += o.ravg_unknown;
        self.max_tile_r_fg = self.max_tile_r_fg.max(o.max_tile_r_fg);
        self.max_tile_l_ic = self.max_tile_l_ic.max(o.max_tile_l_ic);
        self.fg_rays_reordered += o.fg_rays_reordered;
    }
}

/// Work counted by a render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RenderStats {
    pub tiles: u64,
    pub pixels: u64,
    pub eye_samples: u64,
    pub eye_hits: u64,
    pub rays: RayCounts,
    pub final_gather: GatherStats,
    pub caustic: GatherStats,
    pub is_ravg: GatherStats,
    pub controller: ControllerStats,
    /// Transfers across a unit boundary, by table: encoded packets in packet mode, the same
    /// messages unencoded in f64 mode (one per final-gather ray for 7.3, 7.5 and 7.6, also
    /// when the ray escapes and 7.3 carries `hit = 0`).
    pub packets_7_2: u64,
    pub packets_7_3: u64,
    pub packets_7_4: u64,
    pub packets_7_5: u64,
    pub packets_7_6: u64,
}

impl RenderStats {
    fn add(&mut self, o: &RenderStats) {
        self.tiles += o.tiles;
        self.pixels += o.pixels;
        self.eye_samples += o.eye_samples;
        self.eye_hits += o.eye_hits;
        self.rays.add(&o.rays);
        self.final_gather.add(&o.final_gather);
        self.caustic.add(&o.caustic);
        self.is_ravg.add(&o.is_ravg);
        self.controller.add(&o.controller);
        self.packets_7_2 += o.packets_7_2;
        self.packets_7_3 += o.packets_7_3;
        self.packets_7_4 += o.packets_7_4;
        self.packets_7_5 += o.packets_7_5;
        self.packets_7_6 += o.packets_7_6;
    }
}

/// The boundary between units: identity in f64, an encode/decode round trip in packet mode.
struct Link {
    numerics: Numerics,
    frame: PositionFrame,
    params: Params,
    /// The controller's hardware datapath configuration (packet numerics).
    ctrl: Option<CtrlConfig>,
}

/// A weight or colour into binary16 for a packet. Values beyond the largest finite binary16
/// saturate to it (65504) instead of becoming +inf, so an over-bright light clips like a
/// sensor rather than poisoning the frame buffer; values below the smallest subnormal become 0
/// (docs/render.md).
fn fp16_sat(x: f64) -> Fp16 {
    Fp16::from_f64(x.min(Fp16::MAX.to_f64()))
}

fn rgb16(v: DVec3) -> Rgb16 {
    Rgb16 {
        r: fp16_sat(v.x),
        g: fp16_sat(v.y),
        b: fp16_sat(v.z),
    }
}

fn rgb64(c: Rgb16) -> DVec3 {
    DVec3::new(c.r.to_f64(), c.g.to_f64(), c.b.to_f64())
}

fn dir(v: DVec3) -> Result<QDir, FormatError> {
    QDir::encode(v)
}

/// The origin the controller gives a final-gather ray from `x` with normal `n`: one position
/// step in front of the surface. A quantised position may lie up to `sqrt(3)/2` steps from
/// `x`, possibly behind the surface, where a grazing ray would hit its own surface from
/// below; one step along `n` keeps the quantised origin in front (docs/render.md).
pub fn fg_origin(frame: &PositionFrame, x: DVec3, n: DVec3) -> DVec3 {
    x + n * frame.step()
}

/// A diffuse hit as the controller holds it: the decoded values its arithmetic uses and, in
/// packet numerics, the codes its requests copy.
#[derive(Clone, Copy, Debug)]
struct Hit {
    x: DVec3,
    n: DVec3,
    f_d: DVec3,
    /// The hemisphere frame of the normal (importance sampling's cells).
    frame: (DVec3, DVec3, DVec3),
    /// Codes from the Table 7.2 packet (packet numerics only).
    codes: Option<(QPos, QDir, PartialBrdf)>,
}

/// The central table's record of one pixel (section 7.3.3.2), with its accumulators.
struct PixelState {
    ofs: PixelOffset,
    omega_o: DVec3,
    w_acc: DVec3,
    hit: Option<Hit>,
    fb: Accum,
    irr: Accum,
    /// Irradiance-cache radius in scene units (from the IS/Ravg answer).
    r_avg: f32,
    table: Option<CombinedTable>,
    /// Packet numerics: the record radius and the combined table of the hardware datapath.
    r_hw: Fp16,
    table_hw: Option<HwTable>,
}

/// One stored final-gather ray awaiting its send pass.
struct StoredRay {
    pixel: usize,
    ray: u16,
    dir: DVec3,
    code: QDir,
    w_ic: f32,
    /// Packet numerics: `W_IC` as the hardware computes it.
    w_ic16: Fp16,
}

impl Link {
    /// Encode `p`, log its bits on `stream` if recording, decode it on the far side.
    fn cross<P: Packet>(&self, p: &P, stream: Stream, log: &mut Log) -> Result<P, PacketError> {
        let bits = encode(p, &self.params)?;
        let back = decode(&bits, &self.params)?;
        if let Some(l) = log {
            l.push(Recorded { stream, bits });
        }
        Ok(back)
    }

    fn brdf(&self, p: &DiffusePoint) -> Result<PartialBrdf, FormatError> {
        Ok(PartialBrdf {
            n: dir(p.n)?,
            f_d: rgb16(p.f_d),
        })
    }

    /// Ray caster -> controller (Table 7.2): the pixel's central-table record.
    fn eye(
        &self,
        tag: bool,
        ofs: PixelOffset,
        e: &EyeSample,
        log: &mut Log,
    ) -> Result<PixelState, RenderError> {
        let mut st = PixelState {
            ofs,
            omega_o: e.omega_o,
            w_acc: e.w_acc,
            hit: None,
            fb: Accum::default(),
            irr: Accum::default(),
            r_avg: 0.0,
            table: None,
            r_hw: Fp16::ZERO,
            table_hw: None,
        };
        if self.numerics == Numerics::F64 {
            st.fb.add_f64(e.l_direct);
            st.hit = e.hit.map(|h| Hit {
                x: h.x,
                n: h.n,
                f_d: h.f_d,
                frame: importance::hemisphere_frame_of(h.n),
                codes: None,
            });
            return Ok(st);
        }
        let mut pkt = EyeResult {
            tag,
            ofs,
            hit: e.hit.is_some(),
            omega_o: dir(e.omega_o)?,
            w_acc: rgb16(e.w_acc),
            l_direct: rgb16(e.l_direct),
            ..EyeResult::default()
        };
        if let Some(h) = &e.hit {
            pkt.x = self.frame.quantize(h.x)?;
            pkt.n = dir(h.n)?;
            pkt.f_p = self.brdf(h)?;
        }
        let p = self.cross(&pkt, Stream::RcCtrl, log)?;
        st.omega_o = p.omega_o.decode();
        st.w_acc = rgb64(p.w_acc);
        st.fb.add_fp16(p.l_direct);
        st.hit = p.hit.then(|| Hit {
            x: self.frame.dequantize(p.x),
            n: p.n.decode(),
            f_d: rgb64(p.f_p.f_d),
            frame: importance::hemisphere_frame(p.n),
            codes: Some((p.x, p.n, p.f_p)),
        });
        Ok(st)
    }

    /// Controller -> gatherer caustic request (Table 7.4) and its result (Table 7.6), added to
    /// the pixel's frame buffer.
    fn caustic(
        &self,
        tag: bool,
        st: &mut PixelState,
        hit: &Hit,
        maps: &Maps<'_>,
        stats: &mut RenderStats,
        log: &mut Log,
    ) -> Result<(), RenderError> {
        stats.packets_7_4 += 1;
        stats.packets_7_6 += 1;
        match (maps, hit.codes) {
            (Maps::Packet(g), Some((x, _, f_p))) => {
                let req = self.cross(
                    &CausticRequest {
                        tag,
                        ofs: st.ofs,
                        x,
                        omega_o: dir(st.omega_o)?,
                        w_acc: rgb16(st.w_acc),
                        f_p,
                    },
                    Stream::CtrlPg,
                    log,
                )?;
                let res = self.cross(&g.caustic(&req, &mut stats.caustic), Stream::PgCtrl, log)?;
                st.fb.add_fp16(res.fp_part);
            }
            (
                Maps::F64 {
                    caustic: Some(c), ..
                },
                _,
            ) => {
                let l = c.radiance(hit.x, hit.n, hit.f_d, &mut stats.caustic);
                st.fb.add_f64(st.w_acc * l);
            }
            _ => {}
        }
        Ok(())
    }

    /// Controller -> gatherer importance-sampling/Ravg request (Table 7.4) and its result
    /// (Table 7.6): the record radius (scene units, fallback applied) and the energy table.
    #[allow(clippy::too_many_arguments)]
    fn is_ravg(
        &self,
        tag: bool,
        ofs: PixelOffset,
        hit: &Hit,
        maps: &Maps<'_>,
        max_radius: f64,
        stats: &mut RenderStats,
        log: &mut Log,
    ) -> Result<IsRavgAnswer, RenderError> {
        stats.packets_7_4 += 1;
        stats.packets_7_6 += 1;
        let extent = self.frame.extent();
        match (maps, hit.codes) {
            (Maps::Packet(g), Some((x, n, _))) => {
                let req = self.cross(&IsRavgRequest { tag, ofs, x, n }, Stream::CtrlPg, log)?;
                let res = g.is_ravg(&req, &mut stats.is_ravg);
                let res = self.cross(&res, Stream::PgCtrl, log)?;
                let known = res.r_avg.is_finite();
                Ok((
                    irradiance_cache::record_radius(res.r_avg.to_f32(), extent, max_radius),
                    importance::energy_of(&res.p_li),
                    known,
                    Some((res.r_avg, res.p_li)),
                ))
            }
            (Maps::F64 { global, .. }, _) => {
                let (ravg, table) =
                    global.is_ravg(hit.x, &hit.frame, &self.params, &mut stats.is_ravg);
                let frac = ravg.map_or(f32::INFINITY, |r| (r / extent) as f32);
                Ok((
                    irradiance_cache::record_radius(frac, extent, max_radius),
                    table.iter().map(|&v| v as f32).collect(),
                    ravg.is_some(),
                    None,
                ))
            }
            (Maps::Packet(_), None) => unreachable!("packet numerics always carry codes"),
        }
    }

    /// One final-gather ray: controller -> ray caster (Table 7.5), ray caster -> gatherer
    /// (Table 7.3), gatherer -> controller (Table 7.6); the result is added to the pixel's
    /// frame buffer and irradiance.
    #[allow(clippy::too_many_arguments)]
    fn final_gather(
        &self,
        tag: bool,
        tile: u32,
        st: &mut PixelState,
        hit: &Hit,
        ray: &StoredRay,
        n_fg_weight: DVec3,
        rc: &RayCaster<'_>,
        maps: &Maps<'_>,
        seed: u64,
        stats: &mut RenderStats,
        log: &mut Log,
        query: Option<(&mut Vec<crate::bandwidth::FgQuery>, u32, u32)>,
    ) -> Result<(), RenderError> {
        // Keep the ray off its own surface: the origin may be up to half a step per axis off.
        let t_min = 4.0 * self.frame.step() + crate::ray_caster::trace::RAY_EPSILON;
        stats.packets_7_3 += 1;
        stats.packets_7_5 += 1;
        stats.packets_7_6 += 1;
        match maps {
            Maps::F64 { global, .. } => {
                let origin = fg_origin(&self.frame, hit.x, hit.n);
                let w_ic = f64::from(ray.w_ic);
                let w_acc = n_fg_weight * w_ic;
                // The ray caster's random choices (glass) are keyed by the ray, not by the order
                // rays arrive in.
                let key = u64::from(tile) << 24 | (ray.pixel as u64) << 16 | u64::from(ray.ray);
                let mut rng = Rng::new(seed, Domain::FinalGather, key);
                let s = rc.final_gather(origin, ray.dir, t_min, &mut rng, &mut stats.rays);
                if let Some(y) = s.hit {
                    let l = global.radiance(y.x, y.n, y.f_d, &mut stats.final_gather);
                    st.fb.add_f64(w_acc * s.attenuation * l);
                    st.irr.add_f64(w_ic * s.attenuation.element_sum() / 3.0 * l);
                }
            }
            Maps::Packet(g) => {
                // The hardware datapath: origin one step along the normal code, the weights
                // as binary16 products.
                let (x, n, f_p) = hit.codes.expect("packet numerics carry codes");
                let pkt = FgRay {
                    tag,
                    ofs: st.ofs,
                    x: cdp::fg_origin(x, n),
                    omega_i: ray.code,
                    w_acc: cdp::rgb_scale(cdp::pixel_weight(rgb16(st.w_acc), f_p.f_d), ray.w_ic16),
                    w_ic: ray.w_ic16,
                };
                let bits = encode(&pkt, &self.params)?;
                let ray_pkt: FgRay = self.cross(&pkt, Stream::CtrlRc, log)?;
                let key = u64::from(tile) << 40 ^ crate::sampling::mix64(bits_key(&bits));
                let mut rng = Rng::new(seed, Domain::FinalGather, key);
                let s = rc.final_gather(
                    self.frame.dequantize(ray_pkt.x),
                    ray_pkt.omega_i.decode(),
                    t_min,
                    &mut rng,
                    &mut stats.rays,
                );
                let atten = s.attenuation;
                let mut fh = FgHit {
                    tag: ray_pkt.tag,
                    ofs: ray_pkt.ofs,
                    hit: s.hit.is_some(),
                    w_acc: rgb16(rgb64(ray_pkt.w_acc) * atten),
                    w_ic: fp16_sat(ray_pkt.w_ic.to_f64() * atten.element_sum() / 3.0),
                    ..FgHit::default()
                };
                if let Some(y) = &s.hit {
                    fh.y = self.frame.quantize(y.x)?;
                    fh.f_p = self.brdf(y)?;
                }
                let fh = self.cross(&fh, Stream::RcPg, log)?;
                if let Some((q, pixel, seq)) = query {
                    q.push(crate::bandwidth::FgQuery {
                        tile,
                        pixel,
                        seq,
                        dir: ray.code,
                        hit: fh.hit.then_some((fh.y, fh.f_p.n)),
                    });
                }
                let res = self.cross(&g.fg(&fh, &mut stats.final_gather), Stream::PgCtrl, log)?;
                st.fb.add_fp16(res.fp_part);
                st.irr.add_fp16(res.e_part);
            }
        }
        Ok(())
    }
}

/// An IS/Ravg answer: the record radius (scene units), the energy table, whether `R_avg` was
/// known, and in packet numerics the packet's `R_avg` and cells.
type IsRavgAnswer = (f32, Vec<f32>, bool, Option<(Fp16, Vec<Fp16>)>);

/// A 64-bit key of a packet's bits (the ray caster's random choices for a final-gather ray).
fn bits_key(bits: &crate::packet::PacketBits) -> u64 {
    bits.as_raw_slice()
        .iter()
        .fold(0u64, |h, &w| crate::sampling::mix64(h ^ u64::from(w)))
}

/// Render `scene` with `maps`. `progress` is called once per finished tile with the number of
/// tiles done so far.
pub fn render(
    scene: &Scene,
    bvh: &Bvh,
    maps: &Maps<'_>,
    numerics: Numerics,
    record: bool,
    collect_queries: bool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RenderOutput, RenderError> {
    let cam = scene.camera();
    let run = scene.run();
    let (w, h) = (cam.width, cam.height);
    let (tw, th) = (run.tile_width.max(1), run.tile_height.max(1));
    let tiles_x = w.div_ceil(tw);
    let tiles_y = h.div_ceil(th);
    let frame = scene.position_frame();
    let ctrl = match numerics {
        Numerics::Packet => Some(CtrlConfig::new(
            run.eps_max,
            run.max_radius,
            frame.extent(),
            run.is_floor,
            run.final_gather_rays.max(1),
            &run.energy_table,
        )?),
        Numerics::F64 => None,
    };
    let link = Link {
        numerics,
        frame,
        params: run.energy_table,
        ctrl,
    };
    let rc = RayCaster::new(scene, bvh);
    let done = std::sync::atomic::AtomicU64::new(0);
    let tiles: Vec<u32> = (0..tiles_x * tiles_y).collect();
    let results: Vec<Result<TileOutput, RenderError>> = tiles
        .par_iter()
        .map(|&t| {
            let r = render_tile(scene, &rc, maps, &link, t, tiles_x, record, collect_queries);
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(n);
            r
        })
        .collect();
    let mut img = Image::new(w, h);
    let mut stats = RenderStats::default();
    let mut logs = Vec::new();
    let mut queries = Vec::new();
    for (t, r) in results.into_iter().enumerate() {
        let (pix, s, log, q) = r?;
        stats.add(&s);
        if let Some(l) = log {
            logs.push(l);
        }
        if let Some(q) = q {
            queries.extend(q);
        }
        let (tx, ty) = (t as u32 % tiles_x, t as u32 / tiles_x);
        let mut k = 0;
        for j in ty * th..((ty + 1) * th).min(h) {
            for i in tx * tw..((tx + 1) * tw).min(w) {
                img.set(i, j, pix[k]);
                k += 1;
            }
        }
    }
    Ok(RenderOutput {
        image: img,
        stats,
        logs,
        queries,
    })
}

/// What a render produces.
pub struct RenderOutput {
    pub image: Image,
    pub stats: RenderStats,
    /// Per tile, the recorded packets (when recording).
    pub logs: Vec<Vec<Recorded>>,
    /// The frame's final-gather rays in tile order (when collecting; packet numerics only).
    pub queries: Vec<crate::bandwidth::FgQuery>,
}

/// A tile's pixels (row-major within the tile), its counters, its recorded packets and its
/// final-gather queries.
type TileOutput = (Vec<[f32; 3]>, RenderStats, Log, Queries);

#[allow(clippy::too_many_arguments)]
fn render_tile(
    scene: &Scene,
    rc: &RayCaster<'_>,
    maps: &Maps<'_>,
    link: &Link,
    tile: u32,
    tiles_x: u32,
    record: bool,
    collect_queries: bool,
) -> Result<TileOutput, RenderError> {
    let run = scene.run();
    let (tw, th) = (run.tile_width.max(1), run.tile_height.max(1));
    let (tx, ty) = (tile % tiles_x, tile / tiles_x);
    // Two tiles are in flight in the architecture; the tag tells them apart.
    let tag = tile % 2 == 1;
    let spp = run.pixel_samples.max(1);
    let mut stats = RenderStats {
        tiles: 1,
        ..RenderStats::default()
    };
    // Packets are only recorded where they exist: in packet mode.
    let mut log: Log = (record && link.numerics == Numerics::Packet).then(Vec::new);
    let mut queries: Queries =
        (collect_queries && link.numerics == Numerics::Packet).then(Vec::new);
    let mut sums: Vec<DVec3> = Vec::new();
    for s in 0..spp {
        let pix = tile_pass(
            scene,
            rc,
            maps,
            link,
            tile,
            tag,
            tx * tw,
            ty * th,
            s,
            &mut stats,
            &mut log,
            &mut queries,
        )?;
        if sums.is_empty() {
            sums = pix;
        } else {
            sums.iter_mut().zip(pix).for_each(|(a, b)| *a += b);
        }
    }
    let out = sums
        .into_iter()
        .map(|m| {
            let m = m / f64::from(spp);
            [m.x as f32, m.y as f32, m.z as f32]
        })
        .collect();
    Ok((out, stats, log, queries))
}

/// One pass of the controller over a tile with pixel sample `s`; returns the pixels'
/// frame-buffer values (row-major within the tile).
#[allow(clippy::too_many_arguments)]
fn tile_pass(
    scene: &Scene,
    rc: &RayCaster<'_>,
    maps: &Maps<'_>,
    link: &Link,
    tile: u32,
    tag: bool,
    x0: u32,
    y0: u32,
    s: u32,
    stats: &mut RenderStats,
    log: &mut Log,
    queries: &mut Queries,
) -> Result<Vec<DVec3>, RenderError> {
    let cam = scene.camera();
    let run = scene.run();
    let (tw, th) = (run.tile_width.max(1), run.tile_height.max(1));
    let spp = run.pixel_samples.max(1);
    let n_fg = run.final_gather_rays.max(1);
    let params = &link.params;
    // The controller's random source is keyed by tile, pixel and ray; distinct samples of
    // one pixel get distinct tile keys.
    let ctrl_seed = crate::sampling::mix64(run.render_seed ^ u64::from(s) << 48);
    let fg_seed = run.render_seed ^ u64::from(s) << 48;

    // 1. Eye rays, in the order they arrive: the central table.
    let mut px: Vec<PixelState> = Vec::with_capacity((tw * th) as usize);
    for j in y0..(y0 + th).min(cam.height) {
        for i in x0..(x0 + tw).min(cam.width) {
            stats.pixels += 1;
            let ofs = PixelOffset {
                xo: (i - x0) as u8,
                yo: (j - y0) as u8,
            };
            let pixel = u64::from(j) * u64::from(cam.width) + u64::from(i);
            let mut rng = Rng::new(
                run.render_seed,
                Domain::Pixel,
                pixel * u64::from(spp) + u64::from(s),
            );
            let (u, v) = rng.next_2d();
            let e = rc.eye(
                f64::from(i) + u,
                f64::from(j) + v,
                run.shadow_rays,
                &mut rng,
                &mut stats.rays,
            );
            stats.eye_samples += 1;
            stats.packets_7_2 += 1;
            px.push(link.eye(tag, ofs, &e, log)?);
        }
    }

    // 2. Gather requests per hit pixel: caustic, and IS/Ravg when the cache or importance
    //    sampling needs it.
    let need_is = run.irradiance_cache || run.importance_sampling;
    let mut ctl = ControllerStats::default();
    for st in px.iter_mut() {
        let Some(hit) = st.hit else { continue };
        stats.eye_hits += 1;
        ctl.hit_pixels += 1;
        if maps.has_caustic() {
            link.caustic(tag, st, &hit, maps, stats, log)?;
        }
        if need_is {
            let (r, table, known, raw) =
                link.is_ravg(tag, st.ofs, &hit, maps, run.max_radius, stats, log)?;
            st.r_avg = r;
            if !known {
                ctl.ravg_unknown += 1;
            }
            match (raw, &link.ctrl) {
                (Some((r_avg, cells)), Some(cfg)) => {
                    st.r_hw = cdp::record_radius(r_avg, cfg).0;
                    if run.importance_sampling {
                        st.table_hw = Some(HwTable::new(&cells, cfg.floor_q8));
                    }
                }
                _ => {
                    if run.importance_sampling {
                        st.table = Some(CombinedTable::new(&table, run.is_floor as f32));
                    }
                }
            }
        }
    }

    // 3. Irradiance caching in arrival order: a pixel with usable records links to them;
    //    one without becomes a record and final-gathers.
    let mut ic = IrradianceCache::default();
    let mut hw_records: Vec<HwRecord> = Vec::new();
    let mut links: Vec<Vec<(usize, Rgb16, DVec3)>> = vec![Vec::new(); px.len()];
    let mut fg_pixels: Vec<usize> = Vec::new();
    for (i, st) in px.iter().enumerate() {
        let Some(hit) = st.hit else { continue };
        if let (Some(cfg), Some((x, n, f_p))) = (&link.ctrl, hit.codes) {
            // Packet numerics: the hardware datapath's record list.
            if run.irradiance_cache {
                ctl.records_considered += hw_records.len() as u64;
                let uses = cdp::ic_lookup(x, n, &hw_records, cfg);
                if !uses.is_empty() {
                    ctl.ic_pixels += 1;
                    let wf = cdp::pixel_weight(rgb16(st.w_acc), f_p.f_d);
                    for (r, w) in uses {
                        let rec = hw_records[r].pixel as usize;
                        links[rec].push((i, cdp::rgb_scale(wf, w), DVec3::ZERO));
                        ctl.links += 1;
                    }
                    continue;
                }
                hw_records.push(HwRecord {
                    pixel: i as u8,
                    x,
                    n,
                    r: st.r_hw,
                });
            }
            fg_pixels.push(i);
            continue;
        }
        let n32 = [hit.n.x as f32, hit.n.y as f32, hit.n.z as f32];
        if run.irradiance_cache {
            let uses = ic.lookup(hit.x, n32, run.eps_max as f32);
            if !uses.is_empty() {
                ctl.ic_pixels += 1;
                for u in uses {
                    let rec = ic.records[u.record].pixel as usize;
                    // The link's weight turns the record's irradiance into this pixel's
                    // radiance: W_acc * rho/pi * w.
                    let w = st.w_acc * hit.f_d * f64::from(u.weight);
                    links[rec].push((i, rgb16(w), w));
                    ctl.links += 1;
                }
                continue;
            }
            ic.insert(irradiance_cache::Record {
                pixel: i as u8,
                x: hit.x,
                n: n32,
                r_avg: st.r_avg,
            });
        }
        fg_pixels.push(i);
    }
    ctl.records_considered += ic.records_considered;
    ctl.fg_pixels = fg_pixels.len() as u64;

    // 4. Generate and store all of the tile's final-gather rays.
    let mut store: Vec<StoredRay> = Vec::with_capacity(fg_pixels.len() * n_fg as usize);
    for &i in &fg_pixels {
        let st = &px[i];
        let hit = st.hit.expect("final-gather pixels have hits");
        if let (Some(cfg), Some((_, n, _))) = (&link.ctrl, hit.codes) {
            for r in 0..n_fg {
                let (code, w_ic16) = cdp::fg_ray(
                    ctrl_seed,
                    tile,
                    st.ofs,
                    r as u16,
                    n,
                    st.table_hw.as_ref(),
                    cfg,
                );
                store.push(StoredRay {
                    pixel: i,
                    ray: r as u16,
                    dir: DVec3::ZERO,
                    code,
                    w_ic: w_ic16.to_f32(),
                    w_ic16,
                });
            }
            continue;
        }
        for r in 0..n_fg {
            let d = importance::direction(
                ctrl_seed,
                tile,
                st.ofs,
                r as u16,
                &hit.frame,
                n_fg,
                st.table.as_ref(),
                params,
            );
            store.push(StoredRay {
                pixel: i,
                ray: r as u16,
                dir: d.dir,
                code: dir(d.dir)?,
                w_ic: d.w_ic,
                w_ic16: Fp16::ZERO,
            });
        }
    }

    // 5. Send them in the reordered sequence; accumulate the results.
    let codes: Vec<QDir> = store.iter().map(|r| r.code).collect();
    let order = send_order(&codes, run.reorder, run.direction_bins);
    ctl.fg_rays_reordered = order.iter().enumerate().filter(|(k, &o)| *k != o).count() as u64;
    for &o in &order {
        let ray = &store[o];
        let st = &mut px[ray.pixel];
        let hit = st.hit.expect("final-gather pixels have hits");
        // The frame-buffer weight per unit W_IC: W_acc * rho/pi.
        let wf = st.w_acc * hit.f_d;
        let q = queries.as_mut().map(|q| {
            let pixel = (y0 + u32::from(st.ofs.yo)) * cam.width + x0 + u32::from(st.ofs.xo);
            (q, pixel, s * n_fg + u32::from(ray.ray))
        });
        link.final_gather(
            tag, tile, st, &hit, ray, wf, rc, maps, fg_seed, stats, log, q,
        )?;
    }

    // 6. The records' irradiance through the linked lists.
    for (rec, list) in links.iter().enumerate() {
        if list.is_empty() {
            continue;
        }
        let e16 = px[rec].irr.fp16();
        let e64 = px[rec].irr.f64();
        for &(dep, w16, w64) in list {
            match link.numerics {
                Numerics::Packet => px[dep].fb.add_fp16(cdp::rgb_mul(w16, e16)),
                Numerics::F64 => px[dep].fb.add_f64(w64 * e64),
            }
        }
    }

    let p = px.len().max(1) as f64;
    ctl.max_tile_r_fg = ctl.fg_pixels as f64 / p;
    ctl.max_tile_l_ic = ctl.links as f64 / p;
    stats.controller.add(&ctl);
    Ok(px
        .iter()
        .map(|st| match link.numerics {
            Numerics::Packet => rgb64(st.fb.fp16()),
            Numerics::F64 => st.fb.f64(),
        })
        .collect())
}
