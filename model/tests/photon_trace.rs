//! Photon tracing (`pm_model::photon_map::trace`): determinism, energy conservation against the
//! geometric series in a closed grey box, which paths reach which map, where the photons lie, and
//! the `R_avg` values.
//!
//! The tracing seed is `PM_SEED` (decimal or 0x hex) if set, else a fixed default; every test
//! prints the seed it uses.

use std::path::Path;

use glam::DVec3;
use pm_model::num::Fp16;
use pm_model::photon_map::trace::{
    has_specular, trace_photons, MapStats, TraceError, TraceOptions, TracedMaps,
};
use pm_model::photon_map::{MapKind, MapView, PhotonDir, PhotonMap};
use pm_model::ray_caster::geometry::Shape;
use pm_model::scene::{self, MaterialKind, Scene};

fn seed(test: &str) -> u64 {
    pm_model::sampling::seed_from_env(test, 0x5EED_7ACE_0000_0001)
}

fn load(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn opts(seed: u64, global: u64, caustic: u64) -> TraceOptions {
    TraceOptions {
        seed,
        global_photons: global,
        caustic_photons: caustic,
        ..TraceOptions::default()
    }
}

fn trace(scene: &Scene, o: &TraceOptions) -> TracedMaps {
    let t = std::time::Instant::now();
    let m = trace_photons(scene, o).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "{}: {:?} in {:.2?}\n  global {:?}\n  caustic {:?}\n  ravg {} scales {} {:?}",
        scene.file(),
        o,
        t.elapsed(),
        m.stats.global,
        m.stats.caustic,
        m.stats.ravg_photons,
        m.stats.global_power_scale,
        m.stats.caustic_power_scale
    );
    m
}

/// Every path ends exactly once (see `MapStats`).
fn check_stats(m: &TracedMaps, o: &TraceOptions) {
    let g = &m.stats.global;
    assert_eq!(g.emitted, o.global_photons);
    assert_eq!(g.absorbed + g.escaped + g.capped, g.emitted, "{g:?}");
    assert_eq!(g.stored, m.global.len() as u64);
    assert_eq!(g.discarded, 0);
    assert!(g.bounces >= g.stored);
    let c = &m.stats.caustic;
    match &m.caustic {
        None => {
            assert_eq!(*c, MapStats::default());
            assert_eq!(m.stats.caustic_power_scale, None);
        }
        Some(map) => {
            assert_eq!(c.emitted, o.caustic_photons);
            assert_eq!(
                c.stored + c.discarded + c.absorbed + c.escaped + c.capped,
                c.emitted,
                "{c:?}"
            );
            assert_eq!(c.stored, map.len() as u64);
            assert_eq!(map.kind(), MapKind::Caustic);
            assert_eq!(Some(map.power_scale()), m.stats.caustic_power_scale);
        }
    }
    assert_eq!(m.global.kind(), MapKind::Indirect);
    assert_eq!(m.global.power_scale(), m.stats.global_power_scale);
    let with_ravg = m
        .global
        .records()
        .iter()
        .filter(|r| r.photon.ravg().is_some())
        .count() as u64;
    assert_eq!(with_ravg, m.stats.ravg_photons);
    if o.ravg_every > 0 {
        assert_eq!(
            m.stats.ravg_photons,
            g.stored.div_ceil(u64::from(o.ravg_every))
        );
    }
    for map in std::iter::once(&m.global).chain(&m.caustic) {
        let img = map.to_image();
        let view = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
        view.validate().unwrap_or_else(|e| panic!("{e}"));
        // Stored powers are at most 1 (power scale = the largest channel per emitted photon,
        // and no bounce raises a channel).
        for r in map.records() {
            for p in r.photon.power() {
                assert!(p.to_f64() <= 1.0, "{}", p.to_f64());
            }
        }
    }
}

fn total_power(map: &PhotonMap) -> DVec3 {
    let s = f64::from(map.power_scale());
    map.records()
        .iter()
        .map(|r| {
            let p = r.photon.power();
            DVec3::new(p[0].to_f64(), p[1].to_f64(), p[2].to_f64()) * s
        })
        .sum()
}

#[test]
fn deterministic_for_a_seed() {
    let s = load("cornell_caustics.toml");
    let seed = seed("deterministic_for_a_seed");
    let o = opts(seed, 20_000, 20_000);
    let a = trace(&s, &o);
    let b = trace(&s, &o);
    check_stats(&a, &o);
    assert_eq!(a.global.to_image(), b.global.to_image());
    let ca = a.caustic.as_ref().map(PhotonMap::to_image);
    assert!(ca.is_some());
    assert_eq!(ca, b.caustic.as_ref().map(PhotonMap::to_image));
    assert_eq!(a.stats, b.stats);
    // Any number of threads: the same bytes.
    for threads in [1, 2, 5] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap_or_else(|e| panic!("{e}"));
        let t = pool.install(|| trace(&s, &o));
        assert_eq!(
            t.global.to_image(),
            a.global.to_image(),
            "{threads} threads"
        );
        assert_eq!(
            t.caustic.as_ref().map(PhotonMap::to_image),
            ca,
            "{threads} threads"
        );
        assert_eq!(t.stats, a.stats, "{threads} threads");
    }
    // Another seed gives other photons.
    let c = trace(&s, &opts(seed ^ 1, 20_000, 20_000));
    assert_ne!(a.global.to_image(), c.global.to_image());
    // A prefix of the photon indices traces the same paths: the first 10 000 photons of the
    // 20 000 land where they did (powers differ by the factor 2 of the emission count only).
    let half = trace(&s, &opts(seed, 10_000, 0));
    assert!(half.caustic.is_none());
    let by_input = |m: &PhotonMap| {
        let mut v = vec![None; m.len()];
        for (node, r) in m.records().iter().enumerate() {
            let i = m
                .source_index(node + 1)
                .unwrap_or_else(|| panic!("node {node}"));
            v[i as usize] = Some((r.photon.pos(), r.photon.dir(), r.photon.ravg()));
        }
        v
    };
    let (full, prefix) = (by_input(&a.global), by_input(&half.global));
    assert!(!prefix.is_empty() && prefix.len() < full.len());
    assert_eq!(prefix[..], full[..prefix.len()]);
}

/// A closed box `[-1, 1]^3` of six inward quads, all Lambertian with grey reflectance `rho`, a
/// light of radiance 1 on the ceiling (`light_geometry`: 0.01 below it, with the walls'
/// material; otherwise an invisible emitter in the ceiling's plane).
fn grey_box(rho: f64, light_geometry: bool) -> Scene {
    grey_box_with(rho, light_geometry, "")
}

/// [`grey_box`] with more TOML appended (e.g. a second light).
fn grey_box_with(rho: f64, light_geometry: bool, extra: &str) -> Scene {
    let (y, mat) = if light_geometry {
        (0.99, "material = \"grey\"\n")
    } else {
        (1.0, "")
    };
    let text = format!(
        r#"
[camera]
position = [0.0, 0.0, 0.5]
look_at = [0.0, 0.0, 0.0]

[[materials]]
name = "grey"
type = "lambertian"
reflectance = [{rho}, {rho}, {rho}]

[[geometry]]
type = "quad"
material = "grey"
corners = [[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, -1.0, -1.0]]
[[geometry]]
type = "quad"
material = "grey"
corners = [[-1.0, 1.0, -1.0], [1.0, 1.0, -1.0], [1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]]
[[geometry]]
type = "quad"
material = "grey"
corners = [[-1.0, -1.0, -1.0], [1.0, -1.0, -1.0], [1.0, 1.0, -1.0], [-1.0, 1.0, -1.0]]
[[geometry]]
type = "quad"
material = "grey"
corners = [[-1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [-1.0, -1.0, 1.0]]
[[geometry]]
type = "quad"
material = "grey"
corners = [[1.0, -1.0, -1.0], [1.0, -1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, -1.0]]
[[geometry]]
type = "quad"
material = "grey"
corners = [[-1.0, -1.0, 1.0], [-1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, 1.0, 1.0]]

[[lights]]
corners = [[-0.25, {y}, -0.25], [0.25, {y}, -0.25], [0.25, {y}, 0.25], [-0.25, {y}, 0.25]]
normal = [0.0, -1.0, 0.0]
radiance = [1.0, 1.0, 1.0]
{mat}
{extra}"#
    );
    scene::parse(&text, "grey_box.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// Closed box, every surface grey `rho`, Russian roulette with probability `rho` and weight
/// `rho / rho = 1`: every stored photon carries exactly `P / N`. Every hit is stored; a path
/// reaches its `(k+1)`-th hit with probability `rho^k`, so the expected stored power is
/// `P (1 + rho + rho^2 + ...) = P / (1 - rho)` (minus `rho^64` of the depth cap). The light
/// quad, if it is geometry, has the same grey material, so the series does not change. Per
/// photon the stored count `1 + G` is geometric with variance `rho / (1 - rho)^2`: with N
/// photons the relative standard deviation is `sqrt(rho / N)` (0.22 % for `rho = 0.5`,
/// N = 10^5).
#[test]
fn energy_matches_the_geometric_series() {
    let seed = seed("energy_matches_the_geometric_series");
    for (rho, light_geometry) in [(0.5, false), (0.5, true), (0.75, false)] {
        let s = grey_box(rho, light_geometry);
        assert!(!has_specular(&s));
        let n = 100_000;
        let o = TraceOptions {
            ravg_every: 64,
            ..opts(seed, n, 10_000)
        };
        let m = trace(&s, &o);
        check_stats(&m, &o);
        assert!(m.caustic.is_none(), "no specular surface, no caustic map");
        assert_eq!(m.stats.global.escaped, 0, "the box is closed");
        let p = s.lights()[0].power();
        assert!((p.x - std::f64::consts::PI * 0.25).abs() < 1e-12);
        let expect = p / (1.0 - rho);
        let got = total_power(&m.global);
        let rel = (got.x / expect.x - 1.0).abs();
        println!(
            "rho {rho} light geometry {light_geometry}: stored {got} expected {expect} ({rel:.4})"
        );
        // Six standard deviations of the estimate, plus the fp16 rounding of P / N.
        let sigma = (rho / n as f64).sqrt();
        assert!(rel < 6.0 * sigma + 1e-3, "{rel} vs sigma {sigma}");
        assert!(got.x == got.y && got.y == got.z, "grey light, grey walls");
        // Every stored photon carries P / N: stored power 1 at scale P / N.
        let scale = (p.x / n as f64) as f32;
        assert_eq!(m.global.power_scale(), scale);
        for r in m.global.records() {
            assert_eq!(r.photon.power(), [Fp16::from_f32(1.0); 3]);
        }
        // Mean path length: 1 / (1 - rho) hits.
        let hits = m.stats.global.bounces as f64 / n as f64;
        assert!((hits * (1.0 - rho) - 1.0).abs() < 0.02, "{hits}");
    }
}

/// Two lights of different colours and powers: a light is picked by luminance power and its
/// photons carry `P_l / (N p_l)`, so each channel's expected stored total is still
/// `sum_l P_l,c / (1 - rho)`.
#[test]
fn energy_with_two_coloured_lights() {
    let seed = seed("energy_with_two_coloured_lights");
    let rho = 0.5;
    let s = grey_box_with(
        rho,
        false,
        r#"
[[lights]]
corners = [[-0.5, -1.0, 0.5], [0.5, -1.0, 0.5], [0.5, -1.0, -0.5], [-0.5, -1.0, -0.5]]
normal = [0.0, 1.0, 0.0]
radiance = [0.1, 0.4, 2.0]
"#,
    );
    let n = 100_000;
    let o = TraceOptions {
        ravg_every: 0,
        ..opts(seed, n, 0)
    };
    let m = trace(&s, &o);
    check_stats(&m, &o);
    let p: DVec3 = s.lights().iter().map(|l| l.power()).sum();
    let expect = p / (1.0 - rho);
    let got = total_power(&m.global);
    println!("two lights: stored {got} expected {expect}");
    for c in 0..3 {
        let rel = (got[c] / expect[c] - 1.0).abs();
        assert!(rel < 0.03, "channel {c}: {rel}");
    }
    // The power scale is the larger light's largest channel per photon: the floor light's blue.
    let lum = |v: DVec3| 0.2126 * v.x + 0.7152 * v.y + 0.0722 * v.z;
    let total_lum: f64 = s.lights().iter().map(|l| lum(l.power())).sum();
    let want = s
        .lights()
        .iter()
        .map(|l| (l.power() * total_lum / lum(l.power()) / n as f64).max_element())
        .fold(0.0, f64::max);
    assert!(
        ((f64::from(m.global.power_scale()) / want) - 1.0).abs() < 1e-6,
        "{} vs {want}",
        m.global.power_scale()
    );
}

#[test]
fn cornell_box_builds_no_caustic_map() {
    let s = load("cornell_box.toml");
    assert!(!has_specular(&s));
    let o = opts(seed("cornell_box_builds_no_caustic_map"), 20_000, 50_000);
    let m = trace(&s, &o);
    check_stats(&m, &o);
    assert!(m.caustic.is_none());
    assert_eq!(m.stats.caustic.emitted, 0);
    assert!(m.stats.global.escaped > 0, "the box is open at the front");
}

/// Distance from `p` to a triangle (Ericson's closest point), f64.
fn dist_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (p - a).length();
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (p - b).length();
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (p - (a + ab * (d1 / (d1 - d3)))).length();
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (p - c).length();
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (p - (a + ac * (d2 / (d2 - d6)))).length();
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (p - (b + (c - b) * w)).length();
    }
    let denom = 1.0 / (va + vb + vc);
    (p - (a + ab * (vb * denom) + ac * (vc * denom))).length()
}

/// Checks that every photon of `map` lies within `tol_steps` position steps of a diffuse
/// primitive and arrives at its front side (decoded direction against the defined normal, with
/// the direction code's angular error as slack). Photons on the back of a light's surface (the
/// gap between a light and the ceiling) are allowed and counted; returns their number.
fn check_on_diffuse_fronts(s: &Scene, map: &PhotonMap, tol_steps: f64) -> usize {
    let frame = map.frame();
    let tol = tol_steps * frame.step();
    let slack = PhotonDir::MAX_ANGULAR_ERROR.sin();
    let diffuse: Vec<_> = s
        .primitives()
        .iter()
        .filter(|p| {
            matches!(
                s.materials()[p.material as usize].kind,
                MaterialKind::Lambertian { .. }
            )
        })
        .collect();
    let mut light_backs = 0;
    for (i, r) in map.records().iter().enumerate() {
        let p = frame.dequantize(r.photon.pos());
        let d = r.photon.dir().decode();
        let mut near = false;
        let mut front = false;
        let mut light_back = false;
        for prim in &diffuse {
            let (dist, n) = match prim.shape {
                Shape::Triangle(t) => (
                    dist_triangle(p, t.v0.as_dvec3(), t.v1.as_dvec3(), t.v2.as_dvec3()),
                    t.normal.as_dvec3(),
                ),
                Shape::Sphere(sp) => {
                    let c = sp.centre.as_dvec3();
                    (
                        ((p - c).length() - f64::from(sp.radius)).abs(),
                        (p - c).normalize(),
                    )
                }
            };
            if dist <= tol {
                near = true;
                if d.dot(n) < slack {
                    front = true;
                } else if prim.light.is_some() {
                    light_back = true;
                }
            }
        }
        assert!(near, "photon {i} at {p} is on no diffuse surface");
        assert!(
            front || light_back,
            "photon {i} at {p} arrives from behind ({d})"
        );
        if !front {
            light_backs += 1;
        }
    }
    light_backs
}

#[test]
fn photons_lie_on_diffuse_front_faces() {
    let seed = seed("photons_lie_on_diffuse_front_faces");
    for name in ["cornell_box.toml", "cornell_caustics.toml"] {
        let s = load(name);
        let o = opts(seed, 20_000, 20_000);
        let m = trace(&s, &o);
        check_stats(&m, &o);
        for map in std::iter::once(&m.global).chain(&m.caustic) {
            let backs = check_on_diffuse_fronts(&s, map, 4.0);
            println!(
                "{name} {:?}: {} photons, {backs} on a light's back",
                map.kind(),
                map.len()
            );
            assert!(backs * 200 <= map.len(), "{backs} of {}", map.len());
        }
    }
}

#[test]
fn caustic_map_lies_under_the_spheres() {
    let s = load("cornell_caustics.toml");
    assert!(has_specular(&s));
    let o = opts(seed("caustic_map_lies_under_the_spheres"), 10_000, 100_000);
    let m = trace(&s, &o);
    check_stats(&m, &o);
    let c = m
        .caustic
        .as_ref()
        .unwrap_or_else(|| panic!("no caustic map"));
    assert!(!c.is_empty());
    let st = &m.stats.caustic;
    println!(
        "caustic efficiency: {} of {} emitted photons stored ({:.1} %)",
        st.stored,
        st.emitted,
        100.0 * st.stored as f64 / st.emitted as f64
    );
    // Aimed at the spheres: most emitted caustic photons make caustic paths.
    assert!(st.stored * 2 > st.emitted, "{st:?}");
    // The glass sphere (centre (0.45, -0.6, 0.3), radius 0.4) focuses the light below it onto
    // the floor: a large share of the caustic photons lies on the floor within 0.4 of the point
    // below its centre (4 % of the floor's area), and their density there is many times the
    // floor's average.
    let frame = c.frame();
    let glass = DVec3::new(0.45, -1.0, 0.3);
    let mut floor = 0usize;
    let mut below = 0usize;
    let mut below_power = 0.0;
    let mut floor_power = 0.0;
    for r in c.records() {
        let p = frame.dequantize(r.photon.pos());
        let pw = r.photon.power()[1].to_f64();
        if (p.y + 1.0).abs() < 1e-3 {
            floor += 1;
            floor_power += pw;
            if (p - glass).length() < 0.4 {
                below += 1;
                below_power += pw;
            }
        }
    }
    let share = below as f64 / c.len() as f64;
    let area = std::f64::consts::PI * 0.16 / 4.0;
    let density_ratio = (below_power / area) / (floor_power / 4.0);
    println!(
        "caustic photons: {} on the floor, {below} below the glass sphere ({:.1} %), \
         power density there {density_ratio:.1} x the floor's mean",
        floor,
        100.0 * share
    );
    assert!(share > 0.2, "{share}");
    assert!(density_ratio > 3.0, "{density_ratio}");
    // Caustic photons are also in the global map (Jensen: the global map holds L (S|D)* D), so
    // the global map has photons below the glass sphere as well; both maps' totals are finite
    // and positive.
    let tc = total_power(c);
    let tg = total_power(&m.global);
    assert!(tc.min_element() > 0.0);
    assert!(
        tc.y < tg.y,
        "caustic power {tc} is part of the indirect power {tg}"
    );
}

#[test]
fn ravg_is_positive_and_within_the_room() {
    let s = load("cornell_box.toml");
    let o = opts(seed("ravg_is_positive_and_within_the_room"), 20_000, 0);
    let m = trace(&s, &o);
    check_stats(&m, &o);
    let (lo, hi) = s.bounds();
    let diagonal = (hi - lo).length();
    let extent = m.global.frame().extent();
    let values: Vec<f64> = m
        .global
        .records()
        .iter()
        .filter_map(|r| r.photon.ravg())
        .map(|r| r.to_f64() * extent)
        .collect();
    assert!(values.len() > 100, "{}", values.len());
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let min = values.iter().copied().fold(f64::INFINITY, f64::min);
    let max = values.iter().copied().fold(0.0, f64::max);
    println!(
        "{} photons with Ravg: min {min:.4} mean {mean:.4} max {max:.4}, diagonal {diagonal:.4}",
        values.len()
    );
    assert!(min > 0.0);
    assert!(max < diagonal);
    // A harmonic mean over a room of size 2: typically a fraction of the room.
    assert!(mean > 0.05 && mean < 1.5, "{mean}");
    // Disabled: no photon carries Ravg.
    let m = trace(
        &s,
        &TraceOptions {
            ravg_every: 0,
            ..opts(1, 2_000, 0)
        },
    );
    assert_eq!(m.stats.ravg_photons, 0);
    assert!(m.global.records().iter().all(|r| r.photon.ravg().is_none()));
}

#[test]
fn options_and_errors() {
    let s = load("cornell_box.toml");
    let o = TraceOptions::from_run(s.run());
    assert_eq!(o.seed, s.run().photon_seed);
    assert_eq!(o.global_photons, s.run().global_photons);
    assert_eq!(o.caustic_photons, s.run().caustic_photons);
    assert_eq!((o.ravg_every, o.ravg_rays, o.max_depth), (8, 16, 64));

    let err = |o: TraceOptions| match trace_photons(&s, &o) {
        Err(e) => {
            println!("{e}");
            e
        }
        Ok(_) => panic!("{o:?} traced"),
    };
    assert!(matches!(
        err(opts(1, 1 << 31, 0)),
        TraceError::TooManyPhotons {
            map: MapKind::Indirect,
            count: 2_147_483_648,
            ..
        }
    ));
    assert!(matches!(
        err(opts(1, 10, 1 << 40)),
        TraceError::TooManyPhotons {
            map: MapKind::Caustic,
            ..
        }
    ));
    assert!(matches!(
        err(opts(1, 0, 0)),
        TraceError::Option {
            option: "global_photons",
            ..
        }
    ));
    assert!(matches!(
        err(TraceOptions {
            max_depth: 0,
            ..opts(1, 10, 0)
        }),
        TraceError::Option {
            option: "max_depth",
            ..
        }
    ));
    assert!(matches!(
        err(TraceOptions {
            ravg_rays: 0,
            ..opts(1, 10, 0)
        }),
        TraceError::Option {
            option: "ravg_rays",
            ..
        }
    ));

    // A light too faint for a normal f32 power per photon.
    let faint = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell_box.toml"),
    )
    .unwrap_or_else(|e| panic!("{e}"))
    .replace(
        "radiance = [18.387, 13.9873, 6.75357]",
        "radiance = [1e-300, 0.0, 0.0]",
    );
    let faint = scene::parse(&faint, "faint.toml").unwrap_or_else(|e| panic!("{e}"));
    let e = trace_photons(&faint, &opts(1, 100, 0));
    println!("{e:?}");
    assert!(matches!(
        e,
        Err(TraceError::PowerScale {
            map: MapKind::Indirect,
            ..
        })
    ));
    let zero = faint_scene_power(&faint);
    assert!(zero > 0.0);

    // The depth cap: one hit per path stores only first hits and caps every path that survives.
    let m = trace(
        &s,
        &TraceOptions {
            max_depth: 1,
            ..opts(1, 5_000, 0)
        },
    );
    check_stats(
        &m,
        &TraceOptions {
            max_depth: 1,
            ..opts(1, 5_000, 0)
        },
    );
    assert_eq!(m.global.len() as u64, m.stats.global.stored);
    assert!(m.stats.global.stored > 0);
    assert!(m.stats.global.capped > 0);
}

fn faint_scene_power(s: &Scene) -> f64 {
    s.lights().iter().map(|l| l.power().x).sum()
}
