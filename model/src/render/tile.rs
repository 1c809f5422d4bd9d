//! The tile loop (seed section 7.3.3; docs/controller.md): the frame's tiles in parallel, each
//! run as the controller runs it, once per pixel sample: (1) eye rays into the central table,
//! (2) caustic and IS/Ravg requests, (3) irradiance caching with linked lists, (4) all of the
//! tile's final-gather rays generated and stored, (5) sent in the reordered sequence and their
//! results accumulated, (6) the records' irradiance spread through the linked lists.
//! Partners: `link.rs` (what crosses each boundary), `crate::controller` (the controller's
//! jobs), `stats.rs`.

use super::accum::Accum;
use super::link::{dir, rgb16, rgb64, Link};
use super::stats::{ControllerStats, RenderStats};
use super::streams::{Log, Recorded};
use super::{Maps, Numerics, RenderError, RenderOptions};
use crate::controller::datapath::{self as cdp, CtrlConfig, HwRecord, HwTable};
use crate::controller::importance::{self, CombinedTable};
use crate::controller::irradiance_cache::{self, IrradianceCache};
use crate::controller::reorder::send_order;
use crate::image_io::Image;
use crate::num::{Fp16, QDir, QPos};
use crate::packet::{PartialBrdf, PixelOffset, Rgb16};
use crate::ray_caster::bvh::Bvh;
use crate::ray_caster::trace::RayCaster;
use crate::sampling::{Domain, Stream as Rng};
use crate::scene::{IcScope, Scene};
use glam::DVec3;
use rayon::prelude::*;

/// The tile's final-gather rays as the bandwidth study sees them, when collecting.
pub type Queries = Option<Vec<crate::bandwidth::FgQuery>>;

/// A diffuse hit as the controller holds it: the decoded values its arithmetic uses and, in
/// packet numerics, the codes its requests copy.
#[derive(Clone, Copy, Debug)]
pub(super) struct Hit {
    pub(super) x: DVec3,
    pub(super) n: DVec3,
    pub(super) f_d: DVec3,
    /// The hemisphere frame of the normal (importance sampling's cells).
    pub(super) frame: (DVec3, DVec3, DVec3),
    /// Codes from the Table 7.2 packet (packet numerics only).
    pub(super) codes: Option<(QPos, QDir, PartialBrdf)>,
}

/// The central table's record of one pixel (section 7.3.3.2), with its accumulators.
pub(super) struct PixelState {
    pub(super) ofs: PixelOffset,
    pub(super) omega_o: DVec3,
    pub(super) w_acc: DVec3,
    pub(super) hit: Option<Hit>,
    pub(super) fb: Accum,
    pub(super) irr: Accum,
    /// The direct light the ray caster sent (`l_direct` as decoded, already in `fb`): the
    /// render's direct component; the rest of `fb` is indirect (caustic and final gather).
    pub(super) direct: DVec3,
    /// Irradiance-cache radius in scene units (from the IS/Ravg answer).
    pub(super) r_avg: f32,
    pub(super) table: Option<CombinedTable>,
    /// Packet numerics: the record radius and the combined table of the hardware datapath.
    pub(super) r_hw: Fp16,
    pub(super) table_hw: Option<HwTable>,
}

/// One stored final-gather ray awaiting its send pass.
pub(super) struct StoredRay {
    pub(super) pixel: usize,
    pub(super) ray: u16,
    pub(super) dir: DVec3,
    pub(super) code: QDir,
    pub(super) w_ic: f32,
    /// Packet numerics: `W_IC` as the hardware computes it.
    pub(super) w_ic16: Fp16,
}

/// Render `scene` with `maps`. `progress` is called once per finished tile with the number of
/// tiles done so far.
pub fn render(
    scene: &Scene,
    bvh: &Bvh,
    maps: &Maps<'_>,
    options: &RenderOptions<'_>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RenderOutput, RenderError> {
    let cam = scene.camera();
    let run = scene.run();
    let (w, h) = (cam.width, cam.height);
    let (tw, th) = (run.tile_width.max(1), run.tile_height.max(1));
    let tiles_x = w.div_ceil(tw);
    let tiles_y = h.div_ceil(th);
    let frame = scene.position_frame();
    let ctrl = match options.numerics {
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
        numerics: options.numerics,
        frame,
        params: run.energy_table,
        ctrl,
    };
    let rc = RayCaster::new(scene, bvh);
    let lp = TileLoop {
        scene,
        rc: &rc,
        maps,
        link: &link,
        tiles_x,
        record: options.record.is_some(),
        collect_queries: options.bandwidth,
    };
    let done = std::sync::atomic::AtomicU64::new(0);
    let run_tile = |t: u32, nb: &[&TileRecords]| {
        let r = lp.tile(t, nb);
        let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(n);
        r
    };
    let results: Vec<Result<TileOutput, RenderError>> = if run.irradiance_cache
        && run.ic_scope == IcScope::Neighbours
    {
        // Tile (x, y) needs the finished records of (x-1, y), (x-1, y-1), (x, y-1) and
        // (x+1, y-1): the tiles of one wave `x + 2 y` are independent of each other.
        let n = (tiles_x * tiles_y) as usize;
        let mut out: Vec<Option<Result<TileOutput, RenderError>>> = (0..n).map(|_| None).collect();
        let waves = tiles_x + 2 * tiles_y;
        for wave in 0..waves {
            let members: Vec<u32> = (0..tiles_y)
                .filter_map(|ty| {
                    let tx = wave.checked_sub(2 * ty)?;
                    (tx < tiles_x).then_some(ty * tiles_x + tx)
                })
                .collect();
            let empty = TileRecords::new();
            let wave_out: Vec<(u32, Result<TileOutput, RenderError>)> = members
                .par_iter()
                .map(|&t| {
                    let nb: Vec<&TileRecords> = neighbours(t, tiles_x)
                        .into_iter()
                        .map(|u| match &out[u as usize] {
                            Some(Ok(o)) => &o.4,
                            _ => &empty,
                        })
                        .collect();
                    (t, run_tile(t, &nb))
                })
                .collect();
            for (t, r) in wave_out {
                out[t as usize] = Some(r);
            }
        }
        out.into_iter()
            .map(|r| r.expect("every tile is in one wave"))
            .collect()
    } else {
        let tiles: Vec<u32> = (0..tiles_x * tiles_y).collect();
        tiles.par_iter().map(|&t| run_tile(t, &[])).collect()
    };
    let mut img = Image::new(w, h);
    let mut direct = Image::new(w, h);
    let mut stats = RenderStats::default();
    let mut logs = Vec::new();
    let mut queries = Vec::new();
    for (t, r) in results.into_iter().enumerate() {
        let (pix, s, log, q, _) = r?;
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
                img.set(i, j, pix[k].0);
                direct.set(i, j, pix[k].1);
                k += 1;
            }
        }
    }
    Ok(RenderOutput {
        image: img,
        direct,
        stats,
        logs,
        queries,
    })
}

/// What a render produces.
pub struct RenderOutput {
    pub image: Image,
    /// The image's direct part: per pixel the mean of the `l_direct` the ray caster sent
    /// (emitters seen and shadow rays, Table 7.2); `image - direct` is the indirect part
    /// (caustic gathers, irradiance cache and final gathers). In packet numerics the image is
    /// rounded to binary16 once per tile, so the split carries that rounding (2^-11 relative).
    pub direct: Image,
    pub stats: RenderStats,
    /// Per tile, the recorded packets (when recording).
    pub logs: Vec<Vec<Recorded>>,
    /// The frame's final-gather rays in tile order (when collecting; packet numerics only).
    pub queries: Vec<crate::bandwidth::FgQuery>,
}

/// A tile's pixels (row-major within the tile) with their direct parts, its counters, its recorded packets, its
/// final-gather queries and (with `ic_scope = "neighbours"`) its finished records.
type TileOutput = (
    Vec<([f32; 3], [f32; 3])>,
    RenderStats,
    Log,
    Queries,
    TileRecords,
);

/// An irradiance-cache record of a finished tile, with its irradiance: what a later tile
/// keeps of it with `ic_scope = "neighbours"`.
#[derive(Clone, Copy, Debug)]
pub(super) struct DoneRecord {
    /// Packet numerics: the hardware record (its `pixel` unused) and its irradiance.
    hw: Option<(HwRecord, Rgb16)>,
    /// f64 numerics: the record and its irradiance.
    f: Option<(irradiance_cache::Record, DVec3)>,
}

/// A pixel's frame-buffer value and its direct part.
type PixelSplit = (DVec3, DVec3);

/// A finished tile's records, per pixel sample (pass).
pub(super) type TileRecords = Vec<Vec<DoneRecord>>;

/// The tiles rendered before tile `t` that touch it: left, upper-left, upper, upper-right.
fn neighbours(t: u32, tiles_x: u32) -> Vec<u32> {
    let (tx, ty) = (t % tiles_x, t / tiles_x);
    let mut v = Vec::new();
    if tx > 0 {
        v.push(t - 1);
    }
    if ty > 0 {
        if tx > 0 {
            v.push(t - tiles_x - 1);
        }
        v.push(t - tiles_x);
        if tx + 1 < tiles_x {
            v.push(t - tiles_x + 1);
        }
    }
    v
}

/// What every tile of one render shares.
pub(super) struct TileLoop<'a> {
    pub(super) scene: &'a Scene,
    pub(super) rc: &'a RayCaster<'a>,
    pub(super) maps: &'a Maps<'a>,
    pub(super) link: &'a Link,
    tiles_x: u32,
    /// Record the packets (where they exist: in packet numerics).
    record: bool,
    /// Collect the final-gather queries (packet numerics only).
    collect_queries: bool,
}

/// One pass of the controller over a tile: which tile and which pixel sample.
pub(super) struct Pass {
    pub(super) tile: u32,
    /// Two tiles are in flight in the architecture; the tag tells them apart.
    pub(super) tag: bool,
    /// The tile's top-left pixel.
    pub(super) x0: u32,
    pub(super) y0: u32,
    /// The pixel sample.
    pub(super) s: u32,
    /// The controller's random source is keyed by tile, pixel and ray; distinct samples of
    /// one pixel get distinct tile keys.
    pub(super) ctrl_seed: u64,
    /// The ray caster's random choices for the pass's final-gather rays.
    pub(super) fg_seed: u64,
}

/// What a tile's passes accumulate: its counters, recorded packets and final-gather queries.
pub(super) struct TileAcc {
    pub(super) stats: RenderStats,
    pub(super) log: Log,
    pub(super) queries: Queries,
}

impl TileLoop<'_> {
    /// Tile `tile`, all its pixel samples; `nb`: the neighbouring tiles' finished records
    /// (`ic_scope = "neighbours"`, else empty).
    fn tile(&self, tile: u32, nb: &[&TileRecords]) -> Result<TileOutput, RenderError> {
        let (scene, link, tiles_x) = (self.scene, self.link, self.tiles_x);
        let (record, collect_queries) = (self.record, self.collect_queries);
        let run = scene.run();
        let (tw, th) = (run.tile_width.max(1), run.tile_height.max(1));
        let (tx, ty) = (tile % tiles_x, tile / tiles_x);
        // Two tiles are in flight in the architecture; the tag tells them apart.
        let tag = tile % 2 == 1;
        let spp = run.pixel_samples.max(1);
        let mut acc = TileAcc {
            stats: RenderStats {
                tiles: 1,
                ..RenderStats::default()
            },
            // Packets are only recorded where they exist: in packet mode.
            log: (record && link.numerics == Numerics::Packet).then(Vec::new),
            queries: (collect_queries && link.numerics == Numerics::Packet).then(Vec::new),
        };
        let mut sums: Vec<PixelSplit> = Vec::new();
        let mut done: TileRecords = Vec::new();
        for s in 0..spp {
            let pass = Pass {
                tile,
                tag,
                x0: tx * tw,
                y0: ty * th,
                s,
                ctrl_seed: crate::sampling::mix64(run.render_seed ^ u64::from(s) << 48),
                fg_seed: run.render_seed ^ u64::from(s) << 48,
            };
            let kept: Vec<DoneRecord> = nb
                .iter()
                .filter_map(|t| t.get(s as usize))
                .flatten()
                .copied()
                .collect();
            let (pix, recs) = self.pass(&pass, &kept, &mut acc)?;
            if run.ic_scope == IcScope::Neighbours {
                done.push(recs);
            }
            if sums.is_empty() {
                sums = pix;
            } else {
                sums.iter_mut().zip(pix).for_each(|(a, b)| {
                    a.0 += b.0;
                    a.1 += b.1;
                });
            }
        }
        let out = sums
            .into_iter()
            .map(|(m, d)| {
                let (m, d) = (m / f64::from(spp), d / f64::from(spp));
                (
                    [m.x as f32, m.y as f32, m.z as f32],
                    [d.x as f32, d.y as f32, d.z as f32],
                )
            })
            .collect();
        Ok((out, acc.stats, acc.log, acc.queries, done))
    }

    /// One pass of the controller over a tile with pixel sample `pass.s`, its lookups also
    /// seeing the finished records `kept` of the neighbouring tiles; returns the pixels'
    /// frame-buffer values (row-major within the tile) and the pass's finished records.
    fn pass(
        &self,
        pass: &Pass,
        kept: &[DoneRecord],
        acc: &mut TileAcc,
    ) -> Result<(Vec<PixelSplit>, Vec<DoneRecord>), RenderError> {
        let (scene, rc, maps, link) = (self.scene, self.rc, self.maps, self.link);
        let (tile, tag, x0, y0, s) = (pass.tile, pass.tag, pass.x0, pass.y0, pass.s);
        let cam = scene.camera();
        let run = scene.run();
        let (tw, th) = (run.tile_width.max(1), run.tile_height.max(1));
        let spp = run.pixel_samples.max(1);
        let n_fg = run.final_gather_rays.max(1);
        let params = &link.params;
        let ctrl_seed = pass.ctrl_seed;

        // 1. Eye rays, in the order they arrive: the central table.
        let mut px: Vec<PixelState> = Vec::with_capacity((tw * th) as usize);
        for j in y0..(y0 + th).min(cam.height) {
            for i in x0..(x0 + tw).min(cam.width) {
                acc.stats.pixels += 1;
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
                let e = if run.eye_samples <= 1 && !run.shadow_strata {
                    let (u, v) = rng.next_2d();
                    rc.eye(
                        f64::from(i) + u,
                        f64::from(j) + v,
                        run.shadow_rays,
                        &mut rng,
                        &mut acc.stats.rays,
                    )
                } else {
                    eye_stratified(rc, run, i, j, &mut rng, &mut acc.stats.rays)
                };
                acc.stats.eye_samples += 1;
                acc.stats.packets_7_2 += 1;
                px.push(link.eye(tag, ofs, &e, &mut acc.log)?);
            }
        }

        // 2. Gather requests per hit pixel: caustic, and IS/Ravg when the cache or importance
        //    sampling needs it.
        let need_is = run.irradiance_cache || run.importance_sampling;
        let mut ctl = ControllerStats::default();
        for st in px.iter_mut() {
            let Some(hit) = st.hit else { continue };
            acc.stats.eye_hits += 1;
            ctl.hit_pixels += 1;
            if maps.has_caustic() {
                link.caustic(tag, st, &hit, maps, acc)?;
            }
            if need_is {
                let (r, table, known, raw) =
                    link.is_ravg(tag, st.ofs, &hit, maps, run.max_radius, acc)?;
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
        // The neighbours' finished records come first in the list; their irradiance is known,
        // so a pixel using one adds its share at once instead of linking.
        let kept_hw: Vec<(HwRecord, Rgb16)> = kept.iter().filter_map(|r| r.hw).collect();
        let kept_f: Vec<(irradiance_cache::Record, DVec3)> =
            kept.iter().filter_map(|r| r.f).collect();
        let mut ic = IrradianceCache {
            records: kept_f.iter().map(|r| r.0).collect(),
            ..IrradianceCache::default()
        };
        let mut hw_records: Vec<HwRecord> = kept_hw.iter().map(|r| r.0).collect();
        let (n_kept_hw, n_kept_f) = (kept_hw.len(), kept_f.len());
        let mut links: Vec<Vec<(usize, Rgb16, DVec3)>> = vec![Vec::new(); px.len()];
        // Shares of the neighbours' records: (pixel, packet value, f64 value).
        let mut direct_uses: Vec<(usize, Rgb16, DVec3)> = Vec::new();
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
                            if r < n_kept_hw {
                                direct_uses.push((
                                    i,
                                    cdp::rgb_mul(cdp::rgb_scale(wf, w), kept_hw[r].1),
                                    DVec3::ZERO,
                                ));
                                ctl.neighbour_uses += 1;
                                continue;
                            }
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
                        // The link's weight turns the record's irradiance into this pixel's
                        // radiance: W_acc * rho/pi * w.
                        let w = st.w_acc * hit.f_d * f64::from(u.weight);
                        if u.record < n_kept_f {
                            direct_uses.push((i, Rgb16::default(), w * kept_f[u.record].1));
                            ctl.neighbour_uses += 1;
                            continue;
                        }
                        let rec = ic.records[u.record].pixel as usize;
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
            link.final_gather(self, pass, st, ray, acc)?;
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

        for &(dep, v16, v64) in &direct_uses {
            match link.numerics {
                Numerics::Packet => px[dep].fb.add_fp16(v16),
                Numerics::F64 => px[dep].fb.add_f64(v64),
            }
        }
        // The pass's own records with their irradiance, for the tiles after it.
        let done: Vec<DoneRecord> = if run.ic_scope == IcScope::Neighbours {
            let hw = hw_records[n_kept_hw..].iter().map(|r| DoneRecord {
                hw: Some((*r, px[r.pixel as usize].irr.fp16())),
                f: None,
            });
            let f = ic.records[n_kept_f..].iter().map(|r| DoneRecord {
                hw: None,
                f: Some((*r, px[r.pixel as usize].irr.f64())),
            });
            hw.chain(f).collect()
        } else {
            Vec::new()
        };

        let p = px.len().max(1) as f64;
        ctl.max_tile_r_fg = ctl.fg_pixels as f64 / p;
        ctl.max_tile_l_ic = ctl.links as f64 / p;
        acc.stats.controller.add(&ctl);
        Ok((
            px.iter()
                .map(|st| {
                    let total = match link.numerics {
                        Numerics::Packet => rgb64(st.fb.fp16()),
                        Numerics::F64 => st.fb.f64(),
                    };
                    (total, st.direct)
                })
                .collect(),
            done,
        ))
    }
}

/// `m x m` jittered strata (`m = floor(sqrt(n))`) then uniform points, `n` in all, each point
/// on its own uniform over the unit square.
fn jittered(n: u32, rng: &mut Rng) -> Vec<(f64, f64)> {
    let m = (f64::from(n).sqrt().floor() as u32).max(1);
    (0..n)
        .map(|k| {
            let (u, v) = rng.next_2d();
            if k < m * m {
                (
                    (f64::from(k % m) + u) / f64::from(m),
                    (f64::from(k / m) + v) / f64::from(m),
                )
            } else {
                (u, v)
            }
        })
        .collect()
}

/// A uniformly random permutation of `v` (Fisher-Yates).
fn shuffle<T>(v: &mut [T], rng: &mut Rng) {
    for i in (1..v.len()).rev() {
        let j = ((rng.next_f64() * (i + 1) as f64) as usize).min(i);
        v.swap(i, j);
    }
}

/// The ray caster's answer for pixel `(i, j)` with `run.eye_samples` eye samples at
/// jittered-stratified positions of the pixel (docs/render.md, "Anti-aliasing"): the direct
/// light (emitters seen and shadow rays) is their mean; the pixel's diffuse hit is one of the
/// samples that have one, chosen uniformly, its `w_acc` scaled by the fraction of samples
/// with a hit, so that the controller's one indirect estimate at that hit is an unbiased
/// estimate of the indirect light averaged over the pixel. With `run.shadow_strata`, the
/// `eye_samples * shadow_rays` light points of each light are jittered-stratified over the
/// light and randomly assigned to the samples' shadow rays (a random assignment keeps every
/// ray's point uniform over the light, so the pixel's estimate stays unbiased).
fn eye_stratified(
    rc: &RayCaster<'_>,
    run: &crate::scene::RunParams,
    i: u32,
    j: u32,
    rng: &mut Rng,
    counts: &mut crate::ray_caster::trace::RayCounts,
) -> crate::ray_caster::trace::EyeSample {
    let n_e = run.eye_samples.max(1);
    let n_s = run.shadow_rays.max(1);
    let lights = rc.scene.lights().len();
    let positions = jittered(n_e, rng);
    let light_points: Vec<Vec<(f64, f64)>> = if run.shadow_strata {
        (0..lights)
            .map(|_| {
                let mut p = jittered(n_e * n_s, rng);
                shuffle(&mut p, rng);
                p
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut l_direct = DVec3::ZERO;
    // The hit is chosen by reservoir sampling (the k-th sample with a hit replaces the kept
    // one with probability 1/k): one hit's storage per pixel in the ray caster.
    let mut kept: Option<crate::ray_caster::trace::EyeSample> = None;
    let mut n_hits = 0u32;
    for (k, &(u, v)) in positions.iter().enumerate() {
        let e = if run.shadow_strata {
            let base = k as u32 * n_s;
            let mut uv = |l: usize, r: u32| light_points[l][(base + r) as usize];
            rc.eye_with_lights(
                f64::from(i) + u,
                f64::from(j) + v,
                n_s,
                &mut uv,
                rng,
                counts,
            )
        } else {
            rc.eye(f64::from(i) + u, f64::from(j) + v, n_s, rng, counts)
        };
        l_direct += e.l_direct;
        if e.hit.is_some() {
            n_hits += 1;
            if n_hits == 1 || rng.next_f64() * f64::from(n_hits) < 1.0 {
                kept = Some(e);
            }
        }
    }
    let mut out = crate::ray_caster::trace::EyeSample {
        hit: None,
        omega_o: DVec3::Z,
        w_acc: DVec3::ZERO,
        l_direct: l_direct / f64::from(n_e),
    };
    if let Some(h) = kept {
        out.hit = h.hit;
        out.omega_o = h.omega_o;
        out.w_acc = h.w_acc * (f64::from(n_hits) / f64::from(n_e));
    } else if let Some(&(u, v)) = positions.first() {
        // No sample found a diffuse surface: the packet still names a viewing direction.
        out.omega_o = rc
            .scene
            .camera()
            .direction(f64::from(i) + u, f64::from(j) + v);
    }
    out
}
