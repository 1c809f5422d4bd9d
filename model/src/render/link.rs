//! The unit boundaries of a render (seed section 7.3; docs/render.md): identity in f64, an
//! encode/decode round trip in packet numerics, each crossing recorded on its stream when
//! asked. One method per transfer: eye result (Table 7.2), caustic and IS/Ravg requests and
//! results (Tables 7.4, 7.6), and a final-gather ray's round trip through the ray caster and
//! the gatherer (Tables 7.5, 7.3, 7.6). Partners: the packets in `controller/packets.rs`,
//! `ray_caster/packets.rs`, `gatherer/packets.rs`; `tile.rs` calls them.

use super::accum::Accum;
use super::streams::{Log, Recorded, Stream};
use super::tile::{Hit, Pass, PixelState, StoredRay, TileAcc, TileLoop};
use super::{Maps, Numerics, RenderError};
use crate::controller::datapath::{self as cdp, CtrlConfig};
use crate::controller::importance;
use crate::controller::irradiance_cache;
use crate::controller::packets::{CausticRequest, FgRay, IsRavgRequest};
use crate::gatherer::functional::RadianceSource;
use crate::num::{FormatError, Fp16, PositionFrame, QDir};
use crate::packet::{decode, encode, Packet, PacketError, PartialBrdf, PixelOffset, Rgb16};
use crate::params::Params;
use crate::ray_caster::packets::{EyeResult, FgHit};
use crate::ray_caster::trace::{DiffusePoint, EyeSample, RayCaster, RayCounts};
use crate::sampling::{Domain, Stream as Rng};
use glam::DVec3;

/// The boundary between units: identity in f64, an encode/decode round trip in packet mode.
pub(super) struct Link {
    pub(super) numerics: Numerics,
    pub(super) frame: PositionFrame,
    pub(super) params: Params,
    /// The controller's hardware datapath configuration (packet numerics).
    pub(super) ctrl: Option<CtrlConfig>,
}

/// A weight or colour into binary16 for a packet. Values beyond the largest finite binary16
/// saturate to it (65504) instead of becoming +inf, so an over-bright light clips like a
/// sensor rather than poisoning the frame buffer; values below the smallest subnormal become 0
/// (docs/render.md).
pub(super) fn fp16_sat(x: f64) -> Fp16 {
    Fp16::from_f64(x.min(Fp16::MAX.to_f64()))
}

/// A colour as the packets carry it: [`fp16_sat`] per channel.
pub fn rgb16(v: DVec3) -> Rgb16 {
    Rgb16 {
        r: fp16_sat(v.x),
        g: fp16_sat(v.y),
        b: fp16_sat(v.z),
    }
}

pub(super) fn rgb64(c: Rgb16) -> DVec3 {
    DVec3::new(c.r.to_f64(), c.g.to_f64(), c.b.to_f64())
}

pub(super) fn dir(v: DVec3) -> Result<QDir, FormatError> {
    QDir::encode(v)
}

/// The origin the controller gives a final-gather ray from `x` with normal `n`: one position
/// step in front of the surface. A quantised position may lie up to `sqrt(3)/2` steps from
/// `x`, possibly behind the surface, where a grazing ray would hit its own surface from
/// below; one step along `n` keeps the quantised origin in front (docs/render.md).
pub fn fg_origin(frame: &PositionFrame, x: DVec3, n: DVec3) -> DVec3 {
    x + n * frame.step()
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
    pub(super) fn eye(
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
            direct: e.l_direct,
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
        st.direct = rgb64(p.l_direct);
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
    pub(super) fn caustic(
        &self,
        tag: bool,
        st: &mut PixelState,
        hit: &Hit,
        maps: &Maps<'_>,
        acc: &mut TileAcc,
    ) -> Result<(), RenderError> {
        let TileAcc { stats, log, .. } = acc;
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
    pub(super) fn is_ravg(
        &self,
        tag: bool,
        ofs: PixelOffset,
        hit: &Hit,
        maps: &Maps<'_>,
        max_radius: f64,
        acc: &mut TileAcc,
    ) -> Result<IsRavgAnswer, RenderError> {
        let TileAcc { stats, log, .. } = acc;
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
    /// frame buffer and irradiance. `ray` belongs to `st`, a final-gathering pixel of `pass`.
    pub(super) fn final_gather(
        &self,
        lp: &TileLoop<'_>,
        pass: &Pass,
        st: &mut PixelState,
        ray: &StoredRay,
        acc: &mut TileAcc,
    ) -> Result<(), RenderError> {
        let (tag, tile, seed) = (pass.tag, pass.tile, pass.fg_seed);
        let (rc, maps) = (lp.rc, lp.maps);
        let hit = st.hit.expect("final-gather pixels have hits");
        // The frame-buffer weight per unit W_IC: W_acc * rho/pi.
        let n_fg_weight = st.w_acc * hit.f_d;
        let TileAcc {
            stats,
            log,
            queries,
        } = acc;
        let query = queries.as_mut().map(|q| {
            let (x0, y0) = (pass.x0, pass.y0);
            let width = lp.scene.camera().width;
            let n_fg = lp.scene.run().final_gather_rays.max(1);
            let pixel = (y0 + u32::from(st.ofs.yo)) * width + x0 + u32::from(st.ofs.xo);
            (q, pixel, pass.s * n_fg + u32::from(ray.ray))
        });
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
                let fh = trace_fg_ray(
                    rc,
                    &self.frame,
                    tile,
                    seed,
                    &ray_pkt,
                    &bits,
                    &mut stats.rays,
                )?;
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

/// The ray caster's half of a final-gather ray in packet numerics (Table 7.5 in, Table 7.3
/// out), as the render runs it and as the frame co-simulation's behavioural ray caster answers
/// the controller RTL's rays (`pmsim cosim frame`): traced from the packet's decoded origin
/// and direction, its random choices (glass) keyed by `tile` and the packet's bits `bits`
/// rather than by arrival order, the weights attenuated along the path.
pub fn trace_fg_ray(
    rc: &RayCaster<'_>,
    frame: &PositionFrame,
    tile: u32,
    fg_seed: u64,
    ray: &FgRay,
    bits: &crate::packet::PacketBits,
    counts: &mut RayCounts,
) -> Result<FgHit, FormatError> {
    // Keep the ray off its own surface: the origin may be up to half a step per axis off.
    let t_min = 4.0 * frame.step() + crate::ray_caster::trace::RAY_EPSILON;
    let key = u64::from(tile) << 40 ^ crate::sampling::mix64(bits_key(bits));
    let mut rng = Rng::new(fg_seed, Domain::FinalGather, key);
    let s = rc.final_gather(
        frame.dequantize(ray.x),
        ray.omega_i.decode(),
        t_min,
        &mut rng,
        counts,
    );
    let atten = s.attenuation;
    let mut fh = FgHit {
        tag: ray.tag,
        ofs: ray.ofs,
        hit: s.hit.is_some(),
        w_acc: rgb16(rgb64(ray.w_acc) * atten),
        w_ic: fp16_sat(ray.w_ic.to_f64() * atten.element_sum() / 3.0),
        ..FgHit::default()
    };
    if let Some(y) = &s.hit {
        fh.y = frame.quantize(y.x)?;
        fh.f_p = PartialBrdf {
            n: dir(y.n)?,
            f_d: rgb16(y.f_d),
        };
    }
    Ok(fh)
}

/// An IS/Ravg answer: the record radius (scene units), the energy table, whether `R_avg` was
/// known, and in packet numerics the packet's `R_avg` and cells.
pub(super) type IsRavgAnswer = (f32, Vec<f32>, bool, Option<(Fp16, Vec<Fp16>)>);

/// A 64-bit key of a packet's bits (the ray caster's random choices for a final-gather ray).
fn bits_key(bits: &crate::packet::PacketBits) -> u64 {
    bits.as_raw_slice()
        .iter()
        .fold(0u64, |h, &w| crate::sampling::mix64(h ^ u64::from(w)))
}
