//! `pmsim bench knn`: kNN gathers per second over a scene's indirect photon map, the hardware's
//! integer search over the memory image against the `kiddo` crate on the same photons and
//! queries (same k and radius, no normal checks since kiddo has none), single-threaded, reported
//! as a ratio measured in the same run.

use anyhow::Result;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use pm_model::photon_map::knn::{gather, NormalCheck, Pruning, Query};
use pm_model::photon_map::trace::{trace_photons, TraceOptions};
use pm_model::photon_map::MapView;
use pm_model::scene;
use std::num::NonZero;
use std::path::Path;
use std::time::Instant;

pub struct KnnBench {
    pub photons: usize,
    pub queries: usize,
    pub k: usize,
    pub ours_per_s: f64,
    pub kiddo_per_s: f64,
    pub examined_per_gather: f64,
    /// Queries where both found the same number of photons (the positions differ by the
    /// 16-bit quantisation, so a few near the radius may differ).
    pub same_count: usize,
}

pub fn run(scene_path: &Path, queries: usize) -> Result<KnnBench> {
    let s = scene::load(scene_path).map_err(pm_model::Error::from)?;
    let run = s.run();
    let traced = trace_photons(&s, &TraceOptions::from_run(run)).map_err(pm_model::Error::from)?;
    // Query points on the scene's surfaces: photons of an independent tracing pass.
    let mut qo = TraceOptions::from_run(run);
    qo.seed ^= 0x5eed_0f9a;
    qo.global_photons = (queries as u64 / 2).max(1);
    qo.caustic_photons = 0;
    qo.ravg_every = 0;
    let qs: Vec<_> = trace_photons(&s, &qo)
        .map_err(pm_model::Error::from)?
        .global_f64
        .into_iter()
        .take(queries)
        .map(|p| p.pos)
        .collect();
    let image = traced.global.to_image();
    let view = MapView::parse(&image).map_err(pm_model::Error::from)?;
    let frame = view.frame();
    let k = run.k as usize;
    let steps = (run.max_radius / frame.step()).ceil() as u32;

    let t = Instant::now();
    let mut counts = Vec::with_capacity(qs.len());
    let mut examined = 0u64;
    for q in &qs {
        let pos = frame.quantize(*q).map_err(pm_model::Error::from)?;
        let query = Query {
            check: NormalCheck::NONE,
            pruning: Pruning::Plane,
            ..Query::new(pos, glam::Vec3::Y, k, steps).map_err(pm_model::Error::from)?
        };
        let r = gather(&view, &query).map_err(pm_model::Error::from)?;
        examined += r.counters.photons_examined;
        counts.push(r.neighbours.len());
    }
    let ours = qs.len() as f64 / t.elapsed().as_secs_f64();

    let points: Vec<[f64; 3]> = traced.global_f64.iter().map(|p| p.pos.to_array()).collect();
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&points);
    let r2 = run.max_radius * run.max_radius;
    let kk = NonZero::new(k.max(1)).unwrap_or(NonZero::<usize>::MIN);
    let t = Instant::now();
    let mut same = 0;
    for (q, c) in qs.iter().zip(&counts) {
        let n = tree.nearest_n_within::<SquaredEuclidean>(&q.to_array(), r2, kk, true);
        same += (n.len() == *c) as usize;
    }
    let theirs = qs.len() as f64 / t.elapsed().as_secs_f64();
    Ok(KnnBench {
        photons: points.len(),
        queries: qs.len(),
        k,
        ours_per_s: ours,
        kiddo_per_s: theirs,
        examined_per_gather: examined as f64 / qs.len().max(1) as f64,
        same_count: same,
    })
}
