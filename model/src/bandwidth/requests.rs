//! The records each of the photon gatherer's three request kinds reads, searched as the
//! functional gatherer (`gatherer::functional::Gatherer`) searches it: the study's final-gather
//! trace ([`super::gather_trace`]) extended to the controller's requests, so that the gatherer's
//! whole traffic can be traced (docs/bandwidth.md, "Agreement with the cycle-accurate
//! gatherer").
//!
//! - Final gather (Table 7.3): the global map at the hit point `y`, normal `f_p.n`; no search
//!   if the ray missed.
//! - Caustic (Table 7.4, type 0): the same search in the **caustic** map (another tree, at its
//!   own base address in the gatherer's memory) at `x`, normal `f_p.n`; it always searches, and
//!   not at all if the scene has no caustic map (the answer is zero).
//! - IS/Ravg (Table 7.4, type 1): the global map at `x`, normal `n`: exactly a final gather's
//!   search (the same [`ImageMap::query`]); only the finish differs (energy table and Ravg).

use super::gather_trace;
use crate::controller::packets::{CausticRequest, GatherRequest, IsRavgRequest};
use crate::gatherer::functional::{Gatherer, ImageMap};
use crate::photon_map::{MapKind, PhotonError};
use crate::ray_caster::packets::FgHit;

/// One request to the gatherer, of any kind.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Job {
    FinalGather(FgHit),
    Caustic(CausticRequest),
    IsRavg(IsRavgRequest),
}

impl From<GatherRequest> for Job {
    fn from(r: GatherRequest) -> Job {
        match r {
            GatherRequest::Caustic(c) => Job::Caustic(c),
            GatherRequest::IsRavg(q) => Job::IsRavg(q),
        }
    }
}

/// The nodes one job's search reads, in read order, and the map they belong to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JobTrace {
    pub map: MapKind,
    pub nodes: Vec<u32>,
}

/// A final-gather hit's search in the global map `map` (`None`: the ray missed, no search).
pub fn fg_trace(map: &ImageMap<'_>, hit: &FgHit) -> Result<Option<Vec<u32>>, PhotonError> {
    hit.hit
        .then(|| gather_trace(map, hit.y, hit.f_p.n))
        .transpose()
}

/// A caustic request's search in the caustic map `map` (`ImageMap::caustic`).
pub fn caustic_trace(map: &ImageMap<'_>, req: &CausticRequest) -> Result<Vec<u32>, PhotonError> {
    gather_trace(map, req.x, req.f_p.n)
}

/// An importance-sampling/Ravg request's search in the global map `map` (`ImageMap::is_ravg`).
pub fn is_ravg_trace(map: &ImageMap<'_>, req: &IsRavgRequest) -> Result<Vec<u32>, PhotonError> {
    gather_trace(map, req.x, req.n)
}

/// The search `g` makes for `job`, in the map `g` answers it from (`None`: no search). A map
/// without photons is not searched (it reads nothing; the gatherer's processor skips a map of
/// 0 nodes).
pub fn job_trace(g: &Gatherer<'_>, job: &Job) -> Result<Option<JobTrace>, PhotonError> {
    let global = |nodes| JobTrace {
        map: MapKind::Indirect,
        nodes,
    };
    let t = match job {
        Job::FinalGather(h) => fg_trace(&g.global, h)?.map(global),
        Job::Caustic(c) => match &g.caustic {
            Some(m) => Some(JobTrace {
                map: MapKind::Caustic,
                nodes: caustic_trace(m, c)?,
            }),
            None => None,
        },
        Job::IsRavg(q) => Some(global(is_ravg_trace(&g.global, q)?)),
    };
    Ok(t.filter(|t| !t.nodes.is_empty()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gatherer::functional::GatherStats;
    use crate::num::{Fp16, PositionFrame, QDir, QPos};
    use crate::packet::{PartialBrdf, PixelOffset, Rgb16};
    use crate::params::Params;
    use crate::photon_map::{MapView, Photon, PhotonDir, PhotonMap};
    use glam::DVec3;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    fn frame() -> PositionFrame {
        PositionFrame::fit(DVec3::splat(-1.0), DVec3::splat(1.0)).unwrap()
    }

    /// `n` photons uniform on the plane y = 0 of `f`, arriving from above.
    fn floor_image(f: PositionFrame, kind: MapKind, rng: &mut Pcg64, n: usize) -> Vec<u8> {
        let y0 = f.quantize(DVec3::ZERO).unwrap().y;
        let dir = PhotonDir::encode(DVec3::new(0.0, -1.0, 0.0)).unwrap();
        let photons = (0..n)
            .map(|_| {
                let pos = QPos {
                    x: rng.random(),
                    y: y0,
                    z: rng.random(),
                };
                Photon::new(pos, [Fp16::ONE; 3], dir, None).unwrap()
            })
            .collect();
        PhotonMap::build(f, kind, photons).unwrap().to_image()
    }

    fn up() -> QDir {
        QDir::encode(DVec3::Y).unwrap()
    }

    fn brdf() -> PartialBrdf {
        PartialBrdf {
            n: up(),
            f_d: Rgb16 {
                r: Fp16::ONE,
                g: Fp16::ONE,
                b: Fp16::ONE,
            },
        }
    }

    /// The three jobs at one floor point of the global frame (`x` in [-0.9, 0.9]).
    fn jobs_at(x: f64, z: f64) -> (FgHit, CausticRequest, IsRavgRequest) {
        let p = frame().quantize(DVec3::new(x, 0.0, z)).unwrap();
        let ofs = PixelOffset { xo: 3, yo: 5 };
        (
            FgHit {
                hit: true,
                y: p,
                f_p: brdf(),
                w_acc: brdf().f_d,
                w_ic: Fp16::ONE,
                ofs,
                ..FgHit::default()
            },
            CausticRequest {
                x: p,
                f_p: brdf(),
                w_acc: brdf().f_d,
                ofs,
                ..CausticRequest::default()
            },
            IsRavgRequest {
                x: p,
                n: up(),
                ofs,
                ..IsRavgRequest::default()
            },
        )
    }

    /// Each kind's trace is the search the functional gatherer makes for it: as many records as
    /// its answer examined, in the map it answers from; an IS/Ravg request reads exactly the
    /// final gather's records at the same point, a caustic request the caustic map's.
    #[test]
    fn each_kind_reads_what_the_functional_gatherer_examines() {
        let mut rng = Pcg64::seed_from_u64(11);
        let global = floor_image(frame(), MapKind::Indirect, &mut rng, 3000);
        // The scene's frame for both maps, as `photon_map::trace` builds them.
        let caustic = floor_image(frame(), MapKind::Caustic, &mut rng, 800);
        let map = |b: &[u8]| {
            let b: &'static [u8] = Box::leak(b.to_vec().into_boxed_slice());
            ImageMap::new(MapView::parse(b).unwrap(), 20, 0.15).unwrap()
        };
        let g = Gatherer {
            global: map(&global),
            caustic: Some(map(&caustic)),
            params: Params::HARDWARE,
        };
        let (mut differ, mut searched, mut reads) = (0, 0, 0);
        for _ in 0..40 {
            let (fg, ca, is) = jobs_at(rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9));
            let examined = |f: &dyn Fn(&mut GatherStats)| {
                let mut st = GatherStats::default();
                f(&mut st);
                assert_eq!(st.gathers, 1, "one search");
                st.photons_examined as usize
            };
            let t_fg = job_trace(&g, &Job::FinalGather(fg.clone()))
                .unwrap()
                .unwrap();
            let t_ca = job_trace(&g, &Job::Caustic(ca.clone())).unwrap().unwrap();
            let t_is = job_trace(&g, &Job::IsRavg(is.clone())).unwrap().unwrap();
            assert_eq!(t_fg.map, MapKind::Indirect);
            assert_eq!(t_ca.map, MapKind::Caustic);
            assert_eq!(t_is.map, MapKind::Indirect);
            assert_eq!(
                t_fg.nodes.len(),
                examined(&|st| {
                    let _ = g.fg(&fg, st);
                })
            );
            assert_eq!(
                t_ca.nodes.len(),
                examined(&|st| {
                    let _ = g.caustic(&ca, st);
                })
            );
            assert_eq!(
                t_is.nodes.len(),
                examined(&|st| {
                    let _ = g.is_ravg(&is, st);
                })
            );
            assert_eq!(t_is.nodes, t_fg.nodes, "IS/Ravg searches as a final gather");
            assert_eq!(
                t_fg.nodes,
                gather_trace(&g.global, fg.y, fg.f_p.n).unwrap(),
                "the study's final-gather trace"
            );
            assert_eq!(t_fg.nodes[0], 1, "a search starts at the root");
            assert_eq!(t_ca.nodes[0], 1, "a search starts at the root");
            differ += usize::from(t_ca.nodes != t_fg.nodes);
            searched += 1;
            reads += t_fg.nodes.len();
        }
        assert_eq!(differ, searched, "the caustic map is another tree");
        assert!(
            reads > 2 * 20 * searched,
            "the searches fill their lists: {reads} reads"
        );
    }

    /// No search for a final gather that missed, nor for a caustic request without a caustic
    /// map (the functional gatherer answers both with zeros without reading a record), nor in a
    /// map without photons.
    #[test]
    fn no_search_without_a_hit_or_a_caustic_map() {
        let mut rng = Pcg64::seed_from_u64(12);
        let global = floor_image(frame(), MapKind::Indirect, &mut rng, 500);
        let b: &'static [u8] = Box::leak(global.into_boxed_slice());
        let g = Gatherer {
            global: ImageMap::new(MapView::parse(b).unwrap(), 8, 0.2).unwrap(),
            caustic: None,
            params: Params::HARDWARE,
        };
        let (mut fg, ca, _) = jobs_at(0.1, -0.2);
        fg.hit = false;
        let mut st = GatherStats::default();
        g.fg(&fg, &mut st);
        g.caustic(&ca, &mut st);
        assert_eq!(st, GatherStats::default(), "nothing examined");
        assert_eq!(job_trace(&g, &Job::FinalGather(fg.clone())).unwrap(), None);
        assert_eq!(job_trace(&g, &Job::Caustic(ca.clone())).unwrap(), None);

        let empty = floor_image(frame(), MapKind::Indirect, &mut rng, 0);
        let b: &'static [u8] = Box::leak(empty.into_boxed_slice());
        let g = Gatherer {
            global: ImageMap::new(MapView::parse(b).unwrap(), 8, 0.2).unwrap(),
            caustic: Some(ImageMap::new(MapView::parse(b).unwrap(), 8, 0.2).unwrap()),
            params: Params::HARDWARE,
        };
        let (fg, ca, is) = jobs_at(0.1, -0.2);
        for j in [Job::FinalGather(fg), Job::Caustic(ca), Job::IsRavg(is)] {
            assert_eq!(job_trace(&g, &j).unwrap(), None, "{j:?}");
        }
    }
}
