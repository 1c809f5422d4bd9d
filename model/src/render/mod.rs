//! The render path of the architecture, untimed (seed section 7.3): tiles of pixels, eye rays
//! and direct light from the ray caster (Table 7.2), caustic gathers (Tables 7.4 and 7.6),
//! and final gathering (Tables 7.5, 7.3 and 7.6) into the indirect photon map. Every pixel
//! gathers; irradiance caching, combined importance sampling and reordering belong to the
//! controller issue.
//!
//! Two numeric modes of the same code: [`Numerics::Packet`] passes every value that crosses a
//! unit boundary through its encoded packet (16-bit positions and directions, binary16
//! weights and colours) and searches the photon maps' memory images with the hardware's integer
//! kNN; [`Numerics::F64`] keeps everything in f64 and searches unquantised photons.

pub mod driver;
pub mod streams;

use crate::controller::packets::{CausticRequest, FgRay};
use crate::gatherer::functional::{GatherStats, RadianceSource};
use crate::gatherer::packets::{CausticResult, FgResult};
use crate::image_io::Image;
use crate::num::{FormatError, Fp16, PositionFrame, QDir};
use crate::packet::{decode, encode, Packet, PacketError, PartialBrdf, PixelOffset, Rgb16};
use crate::params::Params;
use crate::ray_caster::bvh::Bvh;
use crate::ray_caster::packets::{EyeResult, FgHit};
use crate::ray_caster::trace::{DiffusePoint, EyeSample, FgSample, RayCaster, RayCounts};
use crate::sampling::{cosine_hemisphere, Domain, Stream as Rng};
use crate::scene::Scene;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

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
}

/// The photon maps the gatherer searches.
pub struct Maps<'a> {
    pub global: &'a dyn RadianceSource,
    pub caustic: Option<&'a dyn RadianceSource>,
}

/// Work counted by a render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RenderStats {
    pub tiles: u64,
    pub pixels: u64,
    pub eye_samples: u64,
    pub eye_hits: u64,
    pub rays: RayCounts,
    pub final_gather: GatherStats,
    pub caustic: GatherStats,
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

/// What the controller holds of a pixel after its Table 7.2 packet.
struct PixelRecord {
    hit: Option<DiffusePoint>,
    omega_o: DVec3,
    w_acc: DVec3,
    l_direct: DVec3,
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

    fn point(&self, x: crate::num::QPos, f: &PartialBrdf) -> DiffusePoint {
        DiffusePoint {
            x: self.frame.dequantize(x),
            n: f.n.decode(),
            f_d: rgb64(f.f_d),
        }
    }

    /// Ray caster -> controller (Table 7.2).
    fn eye(
        &self,
        tag: bool,
        ofs: PixelOffset,
        e: &EyeSample,
        log: &mut Log,
    ) -> Result<PixelRecord, RenderError> {
        if self.numerics == Numerics::F64 {
            return Ok(PixelRecord {
                hit: e.hit,
                omega_o: e.omega_o,
                w_acc: e.w_acc,
                l_direct: e.l_direct,
            });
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
        Ok(PixelRecord {
            hit: p.hit.then(|| DiffusePoint {
                x: self.frame.dequantize(p.x),
                n: p.n.decode(),
                f_d: rgb64(p.f_p.f_d),
            }),
            omega_o: p.omega_o.decode(),
            w_acc: rgb64(p.w_acc),
            l_direct: rgb64(p.l_direct),
        })
    }

    /// Controller -> gatherer caustic request (Table 7.4) and its result (Table 7.6).
    #[allow(clippy::too_many_arguments)]
    fn caustic(
        &self,
        tag: bool,
        ofs: PixelOffset,
        rec: &PixelRecord,
        hit: &DiffusePoint,
        map: &dyn RadianceSource,
        stats: &mut GatherStats,
        log: &mut Log,
    ) -> Result<DVec3, RenderError> {
        if self.numerics == Numerics::F64 {
            return Ok(rec.w_acc * map.radiance(hit.x, hit.n, hit.f_d, stats));
        }
        let req = self.cross(
            &CausticRequest {
                tag,
                ofs,
                x: self.frame.quantize(hit.x)?,
                omega_o: dir(rec.omega_o)?,
                w_acc: rgb16(rec.w_acc),
                f_p: self.brdf(hit)?,
            },
            Stream::CtrlPg,
            log,
        )?;
        let answer = match map.as_image() {
            Some(m) => m.caustic(&req, stats),
            None => {
                let at = self.point(req.x, &req.f_p);
                let l = map.radiance(at.x, at.n, at.f_d, stats);
                CausticResult {
                    tag: req.tag,
                    ofs: req.ofs,
                    fp_part: rgb16(rgb64(req.w_acc) * l),
                }
            }
        };
        let res = self.cross(&answer, Stream::PgCtrl, log)?;
        Ok(rgb64(res.fp_part))
    }

    /// One final-gather ray: controller -> ray caster (Table 7.5), ray caster -> gatherer
    /// (Table 7.3), gatherer -> controller (Table 7.6). Returns the frame-buffer part.
    #[allow(clippy::too_many_arguments)]
    fn final_gather(
        &self,
        tag: bool,
        ofs: PixelOffset,
        x: DVec3,
        omega_i: DVec3,
        w_acc: DVec3,
        w_ic: f64,
        rc: &RayCaster<'_>,
        map: &dyn RadianceSource,
        rng: &mut Rng,
        stats: &mut RenderStats,
        log: &mut Log,
    ) -> Result<DVec3, RenderError> {
        // Keep the ray off its own surface: the origin may be up to half a step per axis off.
        let t_min = 4.0 * self.frame.step() + crate::ray_caster::trace::RAY_EPSILON;
        stats.packets_7_3 += 1;
        stats.packets_7_5 += 1;
        stats.packets_7_6 += 1;
        if self.numerics == Numerics::F64 {
            let s: FgSample = rc.final_gather(x, omega_i, t_min, rng, &mut stats.rays);
            return Ok(match s.hit {
                Some(y) => {
                    w_acc * s.attenuation * map.radiance(y.x, y.n, y.f_d, &mut stats.final_gather)
                }
                None => DVec3::ZERO,
            });
        }
        let ray = self.cross(
            &FgRay {
                tag,
                ofs,
                x: self.frame.quantize(x)?,
                omega_i: dir(omega_i)?,
                w_acc: rgb16(w_acc),
                w_ic: fp16_sat(w_ic),
            },
            Stream::CtrlRc,
            log,
        )?;
        let s = rc.final_gather(
            self.frame.dequantize(ray.x),
            ray.omega_i.decode(),
            t_min,
            rng,
            &mut stats.rays,
        );
        let atten = s.attenuation;
        let mut hit = FgHit {
            tag: ray.tag,
            ofs: ray.ofs,
            hit: s.hit.is_some(),
            w_acc: rgb16(rgb64(ray.w_acc) * atten),
            w_ic: fp16_sat(ray.w_ic.to_f64() * atten.element_sum() / 3.0),
            ..FgHit::default()
        };
        if let Some(y) = &s.hit {
            hit.y = self.frame.quantize(y.x)?;
            hit.f_p = self.brdf(y)?;
        }
        let hit = self.cross(&hit, Stream::RcPg, log)?;
        let answer = match map.as_image() {
            Some(m) => m.fg(&hit, &mut stats.final_gather),
            None => {
                let l = if hit.hit {
                    let y = self.point(hit.y, &hit.f_p);
                    map.radiance(y.x, y.n, y.f_d, &mut stats.final_gather)
                } else {
                    DVec3::ZERO
                };
                FgResult {
                    tag: hit.tag,
                    ofs: hit.ofs,
                    fp_part: rgb16(rgb64(hit.w_acc) * l),
                    e_part: rgb16(hit.w_ic.to_f64() * l),
                }
            }
        };
        let res = self.cross(&answer, Stream::PgCtrl, log)?;
        Ok(rgb64(res.fp_part))
    }
}

/// Render `scene` with `maps`. `progress` is called once per finished tile with the number of
/// tiles done so far.
pub fn render(
    scene: &Scene,
    bvh: &Bvh,
    maps: &Maps<'_>,
    numerics: Numerics,
    record: bool,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(Image, RenderStats, Vec<Vec<Recorded>>), RenderError> {
    let cam = scene.camera();
    let run = scene.run();
    let (w, h) = (cam.width, cam.height);
    let (tw, th) = (run.tile_width.max(1), run.tile_height.max(1));
    let tiles_x = w.div_ceil(tw);
    let tiles_y = h.div_ceil(th);
    let link = Link {
        numerics,
        frame: scene.position_frame(),
        params: run.energy_table,
    };
    let rc = RayCaster::new(scene, bvh);
    let done = std::sync::atomic::AtomicU64::new(0);
    let tiles: Vec<u32> = (0..tiles_x * tiles_y).collect();
    let results: Vec<Result<TileOutput, RenderError>> = tiles
        .par_iter()
        .map(|&t| {
            let r = render_tile(scene, &rc, maps, &link, t, tiles_x, record);
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(n);
            r
        })
        .collect();
    let mut img = Image::new(w, h);
    let mut stats = RenderStats::default();
    let mut logs = Vec::new();
    for (t, r) in results.into_iter().enumerate() {
        let (pix, s, log) = r?;
        stats.add(&s);
        if let Some(l) = log {
            logs.push(l);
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
    Ok((img, stats, logs))
}

/// A tile's pixels (row-major within the tile), its counters and its recorded packets.
type TileOutput = (Vec<[f32; 3]>, RenderStats, Log);

fn render_tile(
    scene: &Scene,
    rc: &RayCaster<'_>,
    maps: &Maps<'_>,
    link: &Link,
    tile: u32,
    tiles_x: u32,
    record: bool,
) -> Result<TileOutput, RenderError> {
    let cam = scene.camera();
    let run = scene.run();
    let (tw, th) = (run.tile_width.max(1), run.tile_height.max(1));
    let (tx, ty) = (tile % tiles_x, tile / tiles_x);
    // Two tiles are in flight in the architecture; the tag tells them apart.
    let tag = tile % 2 == 1;
    let spp = run.pixel_samples.max(1);
    let n_fg = run.final_gather_rays.max(1);
    let mut stats = RenderStats {
        tiles: 1,
        ..RenderStats::default()
    };
    let mut out = Vec::with_capacity((tw * th) as usize);
    // Packets are only recorded where they exist: in packet mode.
    let mut log: Log = (record && link.numerics == Numerics::Packet).then(Vec::new);
    for j in ty * th..((ty + 1) * th).min(cam.height) {
        for i in tx * tw..((tx + 1) * tw).min(cam.width) {
            stats.pixels += 1;
            let ofs = PixelOffset {
                xo: (i - tx * tw) as u8,
                yo: (j - ty * th) as u8,
            };
            let pixel = u64::from(j) * u64::from(cam.width) + u64::from(i);
            let mut sum = DVec3::ZERO;
            for s in 0..spp {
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
                let rec = link.eye(tag, ofs, &e, &mut log)?;
                stats.packets_7_2 += 1;
                let mut c = rec.l_direct;
                if let Some(hit) = rec.hit {
                    stats.eye_hits += 1;
                    if let Some(cm) = maps.caustic {
                        c +=
                            link.caustic(tag, ofs, &rec, &hit, cm, &mut stats.caustic, &mut log)?;
                        stats.packets_7_4 += 1;
                        stats.packets_7_6 += 1;
                    }
                    // Cosine-distributed final gather: the estimator's weight per ray is
                    // rho / N_FG on the frame buffer and pi / N_FG on the irradiance.
                    let w_acc = rec.w_acc * hit.f_d * (PI / f64::from(n_fg));
                    let w_ic = PI / f64::from(n_fg);
                    let origin = fg_origin(&link.frame, hit.x, hit.n);
                    for _ in 0..n_fg {
                        let d = cosine_hemisphere(hit.n, rng.next_2d());
                        c += link.final_gather(
                            tag,
                            ofs,
                            origin,
                            d,
                            w_acc,
                            w_ic,
                            rc,
                            maps.global,
                            &mut rng,
                            &mut stats,
                            &mut log,
                        )?;
                    }
                }
                sum += c;
            }
            let m = sum / f64::from(spp);
            out.push([m.x as f32, m.y as f32, m.z as f32]);
        }
    }
    Ok((out, stats, log))
}
