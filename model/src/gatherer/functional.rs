//! The photon gatherer's answers, untimed (seed section 7.3.4): a kNN search in a photon map and
//! the Lambertian radiance estimate for final-gather and caustic requests, the energy table and
//! Ravg for importance-sampling requests. Two sources: the hardware's photon-map memory image
//! searched with integer arithmetic ([`crate::photon_map::knn`]) and finished by the bit-exact
//! datapath ([`crate::gatherer::datapath`]), and an unquantised f64 map for `--numerics f64`.

use crate::gatherer::datapath::{self, dir_q14, DatapathError, FinishScale};
use crate::gatherer::packets::IsRavgResult;
use crate::num::{Fp16, QDir};
use crate::packet::PixelOffset;
use crate::params::Params;
use crate::photon_map::knn::{
    gather_with, IntNormal, Neighbour, NodeReader, NormalCheck, Pruning, Query,
};
use crate::photon_map::{MapView, PhotonError, Record};
use crate::scene::DensityEstimate;
use glam::DVec3;

/// The photons of a gather's list (ascending by distance) that a radiance estimate sums: all of
/// them, or with [`DensityEstimate::KMinus1`] and a full list (`k` found, the search radius the
/// k-th's distance) the `k - 1` nearest, leaving out the k-th photon, which only sets the
/// radius (docs/render.md, "The k-nearest estimate's bias").
pub fn summed<T>(list: &[T], k: usize, estimate: DensityEstimate) -> &[T] {
    match estimate {
        DensityEstimate::KMinus1 if k >= 2 && list.len() >= k => &list[..k - 1],
        _ => list,
    }
}

/// Work done by gathers of one kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct GatherStats {
    pub gathers: u64,
    pub photons_examined: u64,
    pub photons_used: u64,
    pub bytes_read: u64,
    pub max_examined: u64,
}

impl GatherStats {
    pub fn add(&mut self, o: &GatherStats) {
        self.gathers += o.gathers;
        self.photons_examined += o.photons_examined;
        self.photons_used += o.photons_used;
        self.bytes_read += o.bytes_read;
        self.max_examined = self.max_examined.max(o.max_examined);
    }

    fn record(&mut self, examined: u64, used: u64, bytes: u64) {
        self.gathers += 1;
        self.photons_examined += examined;
        self.photons_used += used;
        self.bytes_read += bytes;
        self.max_examined = self.max_examined.max(examined);
    }
}

/// Something that answers "radiance leaving this Lambertian point".
pub trait RadianceSource: Sync {
    /// Outgoing radiance at `x` (normal `n`, BRDF `f_d`) from the photons near it.
    fn radiance(&self, x: DVec3, n: DVec3, f_d: DVec3, stats: &mut GatherStats) -> DVec3;
    /// The memory-image map behind this source, whose packet answers are bit-exact (`None`
    /// for the f64 path).
    fn as_image(&self) -> Option<&ImageMap<'_>> {
        None
    }
}

/// The hardware path: kNN over the memory image with integer traversal, answers computed by
/// the bit-exact datapath ([`crate::gatherer::datapath`]).
pub struct ImageMap<'a> {
    pub view: MapView<'a>,
    pub k: usize,
    /// Maximum radius in position steps.
    pub max_radius: u32,
    /// The finish's per-map constant `power_scale / (pi step^2)`.
    pub scale: FinishScale,
    /// The image's records decoded once (`None` where a record does not decode): a render's
    /// gathers read each record hundreds of times, and decoding it every time was a fifth of
    /// the render's time. The same records as `view.record`, so the same answers.
    decoded: Decoded<'a>,
    /// The photons a radiance estimate sums ([`DensityEstimate::K`], the hardware's, unless
    /// set by [`ImageMap::with_estimate`]).
    pub estimate: DensityEstimate,
}

/// [`MapView`] with its records decoded in advance; an undecodable record is read from the view
/// again, so the error is the view's.
struct Decoded<'a> {
    view: MapView<'a>,
    records: Vec<Option<Record>>,
}

impl NodeReader for Decoded<'_> {
    fn node_count(&self) -> u64 {
        self.records.len() as u64
    }
    fn read(&self, node: u64) -> Result<Record, PhotonError> {
        match node
            .checked_sub(1)
            .and_then(|i| self.records.get(i as usize))
        {
            Some(Some(r)) => Ok(*r),
            _ => self.view.record(node),
        }
    }
}

impl<'a> ImageMap<'a> {
    /// `max_radius` in scene units is converted to whole position steps (rounded up). Errors if
    /// the map's finish constant does not fit its fp16 mantissa and 8-bit exponent.
    pub fn new(view: MapView<'a>, k: usize, max_radius: f64) -> Result<Self, DatapathError> {
        let steps = (max_radius / view.frame().step())
            .ceil()
            .clamp(1.0, u32::MAX as f64);
        let scale = FinishScale::new(view.power_scale(), view.frame().step())?;
        let records = (1..=view.len()).map(|i| view.record(i).ok()).collect();
        Ok(ImageMap {
            view,
            k,
            max_radius: steps as u32,
            scale,
            decoded: Decoded { view, records },
            estimate: DensityEstimate::K,
        })
    }

    /// The same map with radiance estimates summing the photons `estimate` says.
    pub fn with_estimate(self, estimate: DensityEstimate) -> Self {
        ImageMap { estimate, ..self }
    }
}

impl ImageMap<'_> {
    /// The query the hardware builds: position, Q1.14 normal from the sine ROM, the map's k and
    /// radius, the default normal checks, plane pruning.
    pub fn query(&self, x: crate::num::QPos, n: QDir) -> Query {
        Query {
            pos: x,
            normal: IntNormal::from_q14(dir_q14(n)),
            k: self.k,
            max_radius: self.max_radius,
            check: NormalCheck::default(),
            pruning: Pruning::Plane,
        }
    }

    /// The k-nearest list and final `radius2` (an unreadable image answers an empty list).
    fn nearest(
        &self,
        x: crate::num::QPos,
        n: QDir,
        stats: &mut GatherStats,
    ) -> (Vec<Neighbour>, u64) {
        let q = self.query(x, n);
        match gather_with(&self.decoded, &q) {
            Ok(r) => {
                stats.record(
                    r.counters.photons_examined,
                    r.neighbours.len() as u64,
                    r.counters.bytes_read,
                );
                (r.neighbours, r.radius2)
            }
            Err(_) => (Vec::new(), q.max_radius2()),
        }
    }

    /// Lambertian radiance at a quantised point with a partial BRDF (fp16 per channel).
    pub fn radiance_at(
        &self,
        x: crate::num::QPos,
        f_p: &crate::packet::PartialBrdf,
        stats: &mut GatherStats,
    ) -> [Fp16; 3] {
        let (list, r2) = self.nearest(x, f_p.n, stats);
        let f_d = [f_p.f_d.r, f_p.f_d.g, f_p.f_d.b];
        let used = summed(&list, self.k, self.estimate);
        datapath::radiance(datapath::power_sum(used), f_d, r2, self.scale)
    }

    /// A final-gather hit's result: zero contributions without a search if the ray missed.
    pub fn fg(
        &self,
        hit: &crate::ray_caster::packets::FgHit,
        stats: &mut GatherStats,
    ) -> crate::gatherer::packets::FgResult {
        use crate::gatherer::packets::FgResult;
        let mut out = FgResult {
            tag: hit.tag,
            ofs: hit.ofs,
            ..FgResult::default()
        };
        if !hit.hit {
            return out;
        }
        let l = self.radiance_at(hit.y, &hit.f_p, stats);
        out.fp_part = weight_rgb(hit.w_acc, l);
        let w = crate::packet::Rgb16 {
            r: hit.w_ic,
            g: hit.w_ic,
            b: hit.w_ic,
        };
        out.e_part = weight_rgb(w, l);
        out
    }

    /// A caustic request's result in this map.
    pub fn caustic(
        &self,
        req: &crate::controller::packets::CausticRequest,
        stats: &mut GatherStats,
    ) -> crate::gatherer::packets::CausticResult {
        let l = self.radiance_at(req.x, &req.f_p, stats);
        crate::gatherer::packets::CausticResult {
            tag: req.tag,
            ofs: req.ofs,
            fp_part: weight_rgb(req.w_acc, l),
        }
    }

    /// The third request kind (Table 7.4 IS/Ravg request, Table 7.6 result): a kNN search in
    /// the indirect map, the energy table of C_J cells over the hemisphere of `n`, and the
    /// nearest photon's Ravg. When none of the k nearest carries one, Ravg is `+inf`, the
    /// record format's "no Ravg" code: the irradiance cache's error term `|x - x_j| / Ravg`
    /// then ignores distance, which the controller must treat as "unknown".
    pub fn is_ravg(
        &self,
        tag: bool,
        ofs: PixelOffset,
        x: crate::num::QPos,
        n: QDir,
        params: &Params,
        stats: &mut GatherStats,
    ) -> IsRavgResult {
        let (list, _) = self.nearest(x, n, stats);
        IsRavgResult {
            tag,
            ofs,
            r_avg: datapath::ravg(&list),
            p_li: datapath::energy_table(&list, n, params),
        }
    }
}

impl RadianceSource for ImageMap<'_> {
    fn radiance(&self, x: DVec3, n: DVec3, f_d: DVec3, stats: &mut GatherStats) -> DVec3 {
        let frame = self.view.frame();
        let (Ok(q), Ok(d)) = (frame.quantize(x), QDir::encode(n)) else {
            return DVec3::ZERO;
        };
        let f_p = crate::packet::PartialBrdf {
            n: d,
            f_d: crate::packet::Rgb16 {
                r: Fp16::from_f64(f_d.x),
                g: Fp16::from_f64(f_d.y),
                b: Fp16::from_f64(f_d.z),
            },
        };
        let l = self.radiance_at(q, &f_p, stats);
        DVec3::new(l[0].to_f64(), l[1].to_f64(), l[2].to_f64())
    }

    fn as_image(&self) -> Option<&ImageMap<'_>> {
        Some(self)
    }
}

/// One photon without quantisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloatPhoton {
    pub pos: DVec3,
    pub power: DVec3,
    /// Direction of travel when it arrived (pointing into the surface).
    pub omega_in: DVec3,
    /// Average distance to the surfaces seen from the photon (scene units), if it carries one.
    pub ravg: Option<f64>,
}

/// The f64 path: the same k, radius and normal checks on unquantised photons (brute-force
/// search over a uniform grid of cells; the search order does not change the result).
pub struct FloatMap {
    photons: Vec<FloatPhoton>,
    k: usize,
    max_radius: f64,
    /// Fraction of the radius allowed off the tangent plane (the image path's disc check).
    disc: f64,
    grid: Grid,
    /// The photons a radiance estimate sums.
    estimate: DensityEstimate,
}

struct Grid {
    origin: DVec3,
    cell: f64,
    dims: [usize; 3],
    /// Photon indices per cell, cell-major.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl FloatMap {
    pub fn new(photons: Vec<FloatPhoton>, k: usize, max_radius: f64, disc: f64) -> Self {
        let grid = Grid::build(&photons, max_radius);
        FloatMap {
            photons,
            k,
            max_radius,
            disc,
            grid,
            estimate: DensityEstimate::K,
        }
    }

    /// The same map with radiance estimates summing the photons `estimate` says.
    pub fn with_estimate(self, estimate: DensityEstimate) -> Self {
        FloatMap { estimate, ..self }
    }

    pub fn len(&self) -> usize {
        self.photons.len()
    }

    pub fn is_empty(&self) -> bool {
        self.photons.is_empty()
    }
}

impl Grid {
    fn build(photons: &[FloatPhoton], radius: f64) -> Grid {
        let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
        for p in photons {
            lo = lo.min(p.pos);
            hi = hi.max(p.pos);
        }
        if photons.is_empty() {
            lo = DVec3::ZERO;
            hi = DVec3::ZERO;
        }
        let ext = hi - lo;
        // Cells as wide as the radius, at most 512 per axis.
        let cell = radius.max(ext.max_element() / 511.0).max(1e-9);
        let dims = [
            (ext.x / cell) as usize + 1,
            (ext.y / cell) as usize + 1,
            (ext.z / cell) as usize + 1,
        ];
        let ncell = dims[0] * dims[1] * dims[2];
        let idx = |p: DVec3| -> usize {
            let c = ((p - lo) / cell).floor();
            let i = (c.x.max(0.0) as usize).min(dims[0] - 1);
            let j = (c.y.max(0.0) as usize).min(dims[1] - 1);
            let k = (c.z.max(0.0) as usize).min(dims[2] - 1);
            (k * dims[1] + j) * dims[0] + i
        };
        let mut count = vec![0u32; ncell + 1];
        for p in photons {
            count[idx(p.pos) + 1] += 1;
        }
        for i in 0..ncell {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; photons.len()];
        for (n, p) in photons.iter().enumerate() {
            let c = idx(p.pos);
            items[fill[c] as usize] = n as u32;
            fill[c] += 1;
        }
        Grid {
            origin: lo,
            cell,
            dims,
            start: count,
            items,
        }
    }
}

impl FloatMap {
    /// The accepted photons nearest `x` (at most k, ascending by `(d2, index)`), the squared
    /// search radius and the photons examined.
    fn nearest(&self, x: DVec3, n: DVec3) -> (Vec<(f64, u32)>, f64, u64) {
        let r = self.max_radius;
        let g = &self.grid;
        let lo = ((x - r - g.origin) / g.cell).floor();
        let hi = ((x + r - g.origin) / g.cell).floor();
        let clampi = |v: f64, d: usize| (v.max(0.0) as usize).min(d - 1);
        let mut cand: Vec<(f64, u32)> = Vec::new();
        let mut examined = 0u64;
        if !self.photons.is_empty() && hi.x >= 0.0 && hi.y >= 0.0 && hi.z >= 0.0 {
            for k in clampi(lo.z, g.dims[2])..=clampi(hi.z, g.dims[2]) {
                for j in clampi(lo.y, g.dims[1])..=clampi(hi.y, g.dims[1]) {
                    for i in clampi(lo.x, g.dims[0])..=clampi(hi.x, g.dims[0]) {
                        let c = (k * g.dims[1] + j) * g.dims[0] + i;
                        for &pi in &g.items[g.start[c] as usize..g.start[c + 1] as usize] {
                            examined += 1;
                            let p = &self.photons[pi as usize];
                            let dv = p.pos - x;
                            let d2 = dv.length_squared();
                            if d2 > r * r {
                                continue;
                            }
                            // Same checks as the image path: the photon arrives from the front
                            // and lies near the tangent plane.
                            if p.omega_in.dot(n) >= 0.0 || dv.dot(n).abs() > self.disc * r {
                                continue;
                            }
                            cand.push((d2, pi));
                        }
                    }
                }
            }
        }
        cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        cand.truncate(self.k);
        let r2 = if cand.len() == self.k && self.k > 0 {
            cand[self.k - 1].0
        } else {
            r * r
        };
        (cand, r2, examined)
    }

    /// The importance-sampling/Ravg answer without quantisation: the nearest photon's `R_avg`
    /// (scene units) and the energy table (summed luminance per cell of
    /// [`crate::controller::importance::cell_of`] in `frame`).
    pub fn is_ravg(
        &self,
        x: DVec3,
        frame: &(DVec3, DVec3, DVec3),
        params: &Params,
        stats: &mut GatherStats,
    ) -> (Option<f64>, Vec<f64>) {
        let (cand, _, examined) = self.nearest(x, frame.2);
        stats.record(examined, cand.len() as u64, 0);
        let mut table = vec![0.0; params.c_j()];
        for &(_, i) in &cand {
            let p = &self.photons[i as usize];
            if let Some(c) = crate::controller::importance::cell_of(frame, -p.omega_in, params) {
                table[c] += crate::sampling::luminance(p.power);
            }
        }
        let ravg = cand
            .iter()
            .find_map(|&(_, i)| self.photons[i as usize].ravg);
        (ravg, table)
    }
}

impl RadianceSource for FloatMap {
    fn radiance(&self, x: DVec3, n: DVec3, f_d: DVec3, stats: &mut GatherStats) -> DVec3 {
        let (cand, r2, examined) = self.nearest(x, n);
        stats.record(examined, cand.len() as u64, 0);
        if cand.is_empty() || r2 <= 0.0 {
            return DVec3::ZERO;
        }
        let sum: DVec3 = summed(&cand, self.k, self.estimate)
            .iter()
            .map(|&(_, i)| self.photons[i as usize].power)
            .sum();
        f_d * sum / (std::f64::consts::PI * r2)
    }
}

/// The photon gatherer at its packet boundary (section 7.3.4): Table 7.3 final-gather hits and
/// Table 7.4 requests in, Table 7.6 results out. This is the golden answer the cycle model and
/// the RTL must equal bit for bit, whatever order they serve requests in: the result of a
/// request depends on that request and the memory images only.
pub struct Gatherer<'a> {
    /// The indirect (global) map: final-gather and importance-sampling/Ravg requests.
    pub global: ImageMap<'a>,
    /// The caustic map, if the scene has one.
    pub caustic: Option<ImageMap<'a>>,
    pub params: Params,
}

impl Gatherer<'_> {
    /// Answer a final-gather hit: zero contributions without a search if the ray missed.
    pub fn fg(
        &self,
        hit: &crate::ray_caster::packets::FgHit,
        stats: &mut GatherStats,
    ) -> crate::gatherer::packets::FgResult {
        self.global.fg(hit, stats)
    }

    /// Answer a caustic request (zero if the scene has no caustic map).
    pub fn caustic(
        &self,
        req: &crate::controller::packets::CausticRequest,
        stats: &mut GatherStats,
    ) -> crate::gatherer::packets::CausticResult {
        match &self.caustic {
            Some(m) => m.caustic(req, stats),
            None => crate::gatherer::packets::CausticResult {
                tag: req.tag,
                ofs: req.ofs,
                fp_part: crate::packet::Rgb16::default(),
            },
        }
    }

    /// Answer an importance-sampling/Ravg request in the indirect map.
    pub fn is_ravg(
        &self,
        req: &crate::controller::packets::IsRavgRequest,
        stats: &mut GatherStats,
    ) -> IsRavgResult {
        self.global
            .is_ravg(req.tag, req.ofs, req.x, req.n, &self.params, stats)
    }
}

/// `w * l` per channel with the datapath's fp16 multiplier (saturating at 65504).
fn weight_rgb(w: crate::packet::Rgb16, l: [Fp16; 3]) -> crate::packet::Rgb16 {
    crate::packet::Rgb16 {
        r: datapath::mul(w.r, l[0]),
        g: datapath::mul(w.g, l[1]),
        b: datapath::mul(w.b, l[2]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{Domain, Stream};

    /// `n` photons of power 1 uniform over the unit square of the plane z = 0, arriving from
    /// above: power density `n` per unit area.
    fn uniform_plane(n: usize, seed: u64) -> Vec<FloatPhoton> {
        let mut s = Stream::new(seed, Domain::Reference, 0);
        (0..n)
            .map(|_| {
                let (u, v) = s.next_2d();
                FloatPhoton {
                    pos: DVec3::new(u, v, 0.0),
                    power: DVec3::ONE,
                    omega_in: -DVec3::Z,
                    ravg: None,
                }
            })
            .collect()
    }

    /// Mean radiance estimate with `f_d = 1` (so the power density) over `queries` random
    /// points away from the square's edges.
    fn mean_estimate(map: &FloatMap, queries: usize) -> f64 {
        let mut s = Stream::new(9, Domain::Reference, 1);
        let mut st = GatherStats::default();
        let mut sum = 0.0;
        for _ in 0..queries {
            let (u, v) = s.next_2d();
            let x = DVec3::new(0.1 + 0.8 * u, 0.1 + 0.8 * v, 0.0);
            sum += map.radiance(x, DVec3::Z, DVec3::ONE, &mut st).x;
        }
        sum / queries as f64
    }

    #[test]
    fn the_k_minus_1_estimate_is_unbiased_where_jensen_s_is_k_over_k_minus_1_high() {
        // k = 10 makes Jensen's bias k / (k - 1) = 1.111 large against the noise of the mean
        // (about 0.4 % here); the radius (about 0.004) is far below the maximum, so every
        // list is full.
        let n = 200_000;
        let (k, r) = (10, 0.02);
        let photons = uniform_plane(n, 5);
        let jensen = FloatMap::new(photons.clone(), k, r, 0.25);
        let km1 = FloatMap::new(photons, k, r, 0.25).with_estimate(DensityEstimate::KMinus1);
        let density = n as f64;
        let j = mean_estimate(&jensen, 4000) / density;
        let u = mean_estimate(&km1, 4000) / density;
        assert!((u - 1.0).abs() < 0.02, "k - 1 estimate / density = {u}");
        assert!(
            (j - 10.0 / 9.0).abs() < 0.025,
            "Jensen's estimate / density = {j}"
        );
        // Exactly (k - 1) / k of Jensen's at every point with photons of equal power.
        assert!((u / j - 0.9).abs() < 1e-9, "{u} / {j}");
    }

    #[test]
    fn a_short_list_sums_every_photon_found() {
        // Fewer than k within the maximum radius: the radius is the maximum and both estimates
        // sum the same photons.
        let photons = uniform_plane(1000, 6);
        let (k, r) = (50, 0.05);
        let jensen = FloatMap::new(photons.clone(), k, r, 0.25);
        let km1 = FloatMap::new(photons, k, r, 0.25).with_estimate(DensityEstimate::KMinus1);
        let mut st = GatherStats::default();
        let x = DVec3::new(0.5, 0.5, 0.0);
        let a = jensen.radiance(x, DVec3::Z, DVec3::ONE, &mut st);
        let b = km1.radiance(x, DVec3::Z, DVec3::ONE, &mut st);
        assert!(a.x > 0.0);
        assert_eq!(a, b);
        assert_eq!(summed(&[1, 2, 3], 3, DensityEstimate::KMinus1), &[1, 2]);
        assert_eq!(summed(&[1, 2], 3, DensityEstimate::KMinus1), &[1, 2]);
        assert_eq!(summed(&[1, 2, 3], 3, DensityEstimate::K), &[1, 2, 3]);
    }
}
