//! The tracing run: options checked, the emitters built, the global and caustic passes run in
//! parallel chunks (results in photon order), the power scales chosen and the raw photons
//! quantised into the two maps. Partners: `tracer.rs` (the paths), `photon_map/trace.rs` (the
//! entry point [`super::trace_photons`]).

use rayon::prelude::*;

use super::tracer::{
    ray_epsilon, specular_targets, CausticEmission, Emitter, Pass, RawPhoton, Tracer,
};
use super::{has_specular, TraceError, TraceOptions, TraceStats, TracedMaps, CHUNK};
use crate::num::PositionFrame;
use crate::photon_map::kdtree::{MapKind, PhotonMap, MAX_PHOTONS};
use crate::photon_map::record::Photon;
use crate::sampling::luminance;
use crate::scene::Scene;

/// Runs `f(lo, hi)` over `0..n` in chunks of [`CHUNK`] indices on rayon's pool, results in
/// index order.
pub(super) fn chunked<T, F>(n: u64, f: F) -> Vec<T>
where
    T: Send,
    F: Fn(u64, u64) -> T + Sync,
{
    let chunks = n.div_ceil(CHUNK);
    (0..chunks)
        .into_par_iter()
        .map(|c| f(c * CHUNK, ((c + 1) * CHUNK).min(n)))
        .collect()
}

pub(super) fn check_count(map: MapKind, count: u64) -> Result<(), TraceError> {
    if count > MAX_PHOTONS as u64 {
        return Err(TraceError::TooManyPhotons {
            map,
            count,
            max: MAX_PHOTONS as u64,
        });
    }
    Ok(())
}

/// The header `power_scale` of a map of `emitted` photons: the largest channel of the power per
/// emitted photon over all lights (`max_l max_c P_l,c / (emitted p_l)`), so that stored powers
/// are at most 1 and the emitted photons' largest channel is exactly 1.
pub(super) fn power_scale(
    map: MapKind,
    emitters: &[Emitter],
    emitted: u64,
) -> Result<f32, TraceError> {
    let value = emitters
        .iter()
        .map(|e| (e.power / (emitted as f64 * e.prob)).max_element())
        .fold(0.0, f64::max);
    scale_of(map, value)
}

/// `value` as a positive normal f32 power scale.
pub(super) fn scale_of(map: MapKind, value: f64) -> Result<f32, TraceError> {
    let scale = value as f32;
    if !(scale.is_normal() && scale > 0.0) {
        return Err(TraceError::PowerScale { map, value });
    }
    Ok(scale)
}

pub(super) fn float_photons(
    raw: &[RawPhoton],
    ravg: &[Option<f64>],
) -> Vec<crate::gatherer::functional::FloatPhoton> {
    raw.iter()
        .enumerate()
        .map(|(i, p)| crate::gatherer::functional::FloatPhoton {
            pos: p.pos,
            power: p.power,
            omega_in: p.dir,
            ravg: ravg.get(i).copied().flatten(),
        })
        .collect()
}

/// Quantises raw photons into a map.
pub(super) fn build_map(
    frame: PositionFrame,
    kind: MapKind,
    raw: &[RawPhoton],
    ravg: &[Option<f64>],
    scale: f32,
) -> Result<PhotonMap, TraceError> {
    check_count(kind, raw.len() as u64)?;
    let inv = 1.0 / f64::from(scale);
    let photons = raw
        .iter()
        .zip(ravg)
        .map(|(p, &r)| {
            let pw = p.power * inv;
            Photon::from_world(
                &frame,
                p.pos,
                [pw.x as f32, pw.y as f32, pw.z as f32],
                p.dir,
                r,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(PhotonMap::build(frame, kind, photons)?.with_power_scale(scale)?)
}

pub(super) fn trace_with(
    scene: &Scene,
    opts: &TraceOptions,
    caustic_emission: CausticEmission,
) -> Result<TracedMaps, TraceError> {
    let option = |option, value: u64, reason| {
        Err(TraceError::Option {
            option,
            value,
            reason,
        })
    };
    if opts.global_photons == 0 {
        return option("global_photons", 0, "at least one photon must be emitted");
    }
    if opts.max_depth == 0 {
        return option("max_depth", 0, "a path needs at least one hit");
    }
    if opts.ravg_every > 0 && opts.ravg_rays == 0 {
        return option(
            "ravg_rays",
            0,
            "R_avg needs at least one ray (or ravg_every = 0)",
        );
    }
    check_count(MapKind::Indirect, opts.global_photons)?;
    check_count(MapKind::Caustic, opts.caustic_photons)?;
    let file = scene.file().to_string();
    if scene.lights().is_empty() {
        return Err(TraceError::NoLights { file });
    }
    let lum: Vec<f64> = scene
        .lights()
        .iter()
        .map(|l| luminance(l.power()).max(0.0))
        .collect();
    let total: f64 = lum.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return Err(TraceError::ZeroPower { file, power: total });
    }
    let mut acc = 0.0;
    let emitters = scene
        .lights()
        .iter()
        .zip(&lum)
        .map(|(l, &w)| {
            acc += w;
            let [t0, t1] = l.quad.triangles();
            let a0 = (t0[1] - t0[0]).cross(t0[2] - t0[0]).length();
            let a1 = (t1[1] - t1[0]).cross(t1[2] - t1[0]).length();
            Emitter {
                cdf: acc / total,
                prob: w / total,
                power: l.power(),
                tris: [t0, t1],
                split: a0 / (a0 + a1),
                normal: l.normal(),
            }
        })
        .filter(|e| e.prob > 0.0)
        .collect::<Vec<_>>();
    let frame = scene.position_frame();
    let eps = ray_epsilon(scene, &frame);
    let tracer = Tracer {
        scene,
        bvh: scene.bvh(),
        emitters,
        eps,
        max_depth: opts.max_depth,
        seed: opts.seed,
        caustic_emission,
        targets: specular_targets(scene, 4.0 * eps),
    };
    let mut stats = TraceStats::default();

    // Global map.
    let gscale = power_scale(MapKind::Indirect, &tracer.emitters, opts.global_photons)?;
    let (graw, gstats) = tracer.trace_pass(Pass::Global, opts.global_photons);
    check_count(MapKind::Indirect, graw.len() as u64)?;
    let escape = frame.extent();
    let ravg: Vec<Option<f64>> = if opts.ravg_every == 0 {
        vec![None; graw.len()]
    } else {
        let every = u64::from(opts.ravg_every);
        chunked(graw.len() as u64, |lo, hi| {
            (lo..hi)
                .map(|j| {
                    (j % every == 0)
                        .then(|| tracer.ravg(&graw[j as usize], j, opts.ravg_rays, escape))
                })
                .collect::<Vec<_>>()
        })
        .into_iter()
        .flatten()
        .collect()
    };
    stats.ravg_photons = ravg.iter().filter(|r| r.is_some()).count() as u64;
    let global = build_map(frame, MapKind::Indirect, &graw, &ravg, gscale)?;
    let global_f64 = float_photons(&graw, &ravg);
    drop(graw);
    stats.global = gstats;
    stats.global_power_scale = gscale;

    // Caustic map.
    let caustic = if opts.caustic_photons > 0 && has_specular(scene) {
        let (craw, cstats) = tracer.trace_pass(Pass::Caustic, opts.caustic_photons);
        let cscale = match craw
            .iter()
            .map(|p| p.power.max_element())
            .fold(0.0, f64::max)
        {
            m if m > 0.0 => scale_of(MapKind::Caustic, m)?,
            _ => power_scale(MapKind::Caustic, &tracer.emitters, opts.caustic_photons)?,
        };
        let none = vec![None; craw.len()];
        let map = build_map(frame, MapKind::Caustic, &craw, &none, cscale)?;
        stats.caustic = cstats;
        stats.caustic_power_scale = Some(cscale);
        Some((map, float_photons(&craw, &none)))
    } else {
        None
    };
    let (caustic, caustic_f64) = match caustic {
        Some((m, f)) => (Some(m), Some(f)),
        None => (None, None),
    };
    Ok(TracedMaps {
        global,
        caustic,
        global_f64,
        caustic_f64,
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn caustic_powers(m: &TracedMaps) -> (DVec3, DVec3, usize) {
        let c = m.caustic.as_ref().expect("a caustic map");
        let scale = f64::from(c.power_scale());
        let frame = c.frame();
        let below_glass = DVec3::new(0.45, -1.0, 0.3);
        let (mut total, mut below) = (DVec3::ZERO, DVec3::ZERO);
        for r in c.records() {
            let p = r.photon.power();
            let pw = DVec3::new(p[0].to_f64(), p[1].to_f64(), p[2].to_f64()) * scale;
            total += pw;
            let x = frame.dequantize(r.photon.pos());
            if (x.y + 1.0).abs() < 1e-3 && (x - below_glass).length() < 0.4 {
                below += pw;
            }
        }
        (total, below, c.len())
    }

    /// Aiming at the specular objects' bounding spheres is unbiased: the same caustic power in
    /// total and below the glass sphere as emitting like the global photons, with several
    /// times the photons per emission.
    #[test]
    fn aimed_caustics_match_uniform_emission() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenes/cornell_caustics.toml");
        let scene = crate::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let seed = crate::num::test_seed("aimed_caustics_match_uniform_emission");
        let opts = |caustic| TraceOptions {
            seed,
            global_photons: 1,
            caustic_photons: caustic,
            ravg_every: 0,
            ..TraceOptions::default()
        };
        let run = |n, e| trace_with(&scene, &opts(n), e).unwrap_or_else(|e| panic!("{e}"));
        let uniform = run(400_000, CausticEmission::Uniform);
        let aimed = run(100_000, CausticEmission::Aimed);
        let (tu, bu, nu) = caustic_powers(&uniform);
        let (ta, ba, na) = caustic_powers(&aimed);
        println!("uniform: {nu} photons, total {tu}, below the glass {bu}");
        println!("aimed:   {na} photons, total {ta}, below the glass {ba}");
        println!("{:?}\n{:?}", uniform.stats.caustic, aimed.stats.caustic);
        for c in 0..3 {
            assert!((ta[c] / tu[c] - 1.0).abs() < 0.03, "total, channel {c}");
            assert!(
                (ba[c] / bu[c] - 1.0).abs() < 0.03,
                "below the glass, channel {c}"
            );
        }
        // Per emitted photon, aiming stores several times more caustic photons.
        assert!(na as f64 / 100_000.0 > 3.0 * nu as f64 / 400_000.0);
    }

    #[test]
    fn chunks_cover_in_order() {
        let v: Vec<(u64, u64)> = chunked(2 * CHUNK + 5, |a, b| (a, b));
        assert_eq!(
            v,
            vec![(0, CHUNK), (CHUNK, 2 * CHUNK), (2 * CHUNK, 2 * CHUNK + 5)]
        );
        assert!(chunked(0, |a, b| (a, b)).is_empty());
    }
}
