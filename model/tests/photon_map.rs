//! Photon map: kd-tree validity and determinism, kNN gather against brute force and an
//! independent reference, counters, photons examined on large maps. Records, images and the
//! estimate helpers: `photon_map_records.rs`.
//!
//! Randomised tests, proptest properties included, print their seed; set `PM_SEED` (decimal or
//! 0x hex) to replay one (tests/common/mod.rs).

mod common;
use common::photon::*;

use std::cell::Cell;

use glam::Vec3;
use pm_model::num::{Fp16, QPos};
use pm_model::photon_map::kdtree::{left_subtree_size, split_axis};
use pm_model::photon_map::knn::dist2;
use pm_model::photon_map::*;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Named photon position sets covering the corner cases.
fn scenarios(rng: &mut Pcg64) -> Vec<(&'static str, Vec<QPos>)> {
    let mut out = Vec::new();
    out.push(("uniform", (0..3000).map(|_| rpos(rng)).collect()));
    let centres: Vec<QPos> = (0..8).map(|_| rpos(rng)).collect();
    let clusters = (0..3000)
        .map(|_| {
            let c = centres[rng.random_range(0..centres.len())];
            let j = |rng: &mut Pcg64, v: u16| clamp16(i64::from(v) + rng.random_range(-60..=60));
            QPos {
                x: j(rng, c.x),
                y: j(rng, c.y),
                z: j(rng, c.z),
            }
        })
        .collect();
    out.push(("clusters", clusters));
    let distinct: Vec<QPos> = (0..300).map(|_| rpos(rng)).collect();
    out.push((
        "duplicates",
        (0..2000)
            .map(|_| distinct[rng.random_range(0..distinct.len())])
            .collect(),
    ));
    let face = |rng: &mut Pcg64| match rng.random_range(0..4) {
        0 => 0,
        1 => 65535,
        _ => rng.random(),
    };
    out.push((
        "faces",
        (0..2000)
            .map(|_| QPos {
                x: face(rng),
                y: face(rng),
                z: face(rng),
            })
            .collect(),
    ));
    out.push((
        "line",
        (0..500)
            .map(|_| QPos {
                x: 1000,
                y: 2000,
                z: rng.random_range(0..200),
            })
            .collect(),
    ));
    // Small grid: many equal distances.
    out.push((
        "grid",
        (0..729)
            .map(|i| QPos {
                x: 30000 + 10 * (i % 9) as u16,
                y: 30000 + 10 * ((i / 9) % 9) as u16,
                z: 30000 + 10 * (i / 81) as u16,
            })
            .collect(),
    ));
    for n in [0usize, 1, 2, 3, 5, 10] {
        let name = ["tiny0", "tiny1", "tiny2", "tiny3", "tiny5", "tiny10"][[0, 1, 2, 3, 5, 10]
            .iter()
            .position(|&m| m == n)
            .unwrap_or(0)];
        out.push((name, (0..n).map(|_| rpos(rng)).collect()));
    }
    out
}

fn random_query(rng: &mut Pcg64, positions: &[QPos], n: usize) -> Query {
    let pos = match rng.random_range(0..4) {
        0 if !positions.is_empty() => positions[rng.random_range(0..positions.len())],
        1 if !positions.is_empty() => {
            let p = positions[rng.random_range(0..positions.len())];
            let j = |rng: &mut Pcg64, v: u16| clamp16(i64::from(v) + rng.random_range(-300..=300));
            QPos {
                x: j(rng, p.x),
                y: j(rng, p.y),
                z: j(rng, p.z),
            }
        }
        2 => QPos {
            x: [0, 65535][rng.random_range(0..2)],
            y: rng.random(),
            z: [0, 65535][rng.random_range(0..2)],
        },
        _ => rpos(rng),
    };
    let k = match rng.random_range(0..4) {
        0 => 1,
        1 => n + 3,
        _ => rng.random_range(1..=80),
    };
    let max_radius = match rng.random_range(0..4) {
        0 => 113_512,
        1 => 0,
        2 => rng.random_range(0..500),
        _ => rng.random_range(0..20_000),
    };
    let normal = if rng.random_bool(0.3) {
        [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z][rng.random_range(0..6)]
    } else {
        unit(rng).as_vec3()
    };
    let mut q = Query::new(pos, normal, k, max_radius).unwrap_or_else(|e| panic!("{e}"));
    q.pruning = if rng.random_bool(0.5) {
        Pruning::Plane
    } else {
        Pruning::Cell
    };
    q.check = match rng.random_range(0..4) {
        0 => NormalCheck::NONE,
        1 => NormalCheck::default(),
        2 => NormalCheck {
            front_facing: true,
            disc_q8: None,
        },
        _ => NormalCheck {
            front_facing: rng.random_bool(0.5),
            disc_q8: Some(rng.random_range(0..300)),
        },
    };
    q
}

/// A reader that counts the records it hands out.
struct Counting<'a> {
    view: MapView<'a>,
    reads: Cell<u64>,
}

impl NodeReader for Counting<'_> {
    fn node_count(&self) -> u64 {
        self.view.len()
    }
    fn read(&self, node: u64) -> Result<Record, PhotonError> {
        self.reads.set(self.reads.get() + 1);
        self.view.record(node)
    }
}

/// The test's own reference, written from the documented rules without the library's search
/// code: every record, the radius, front-facing and disc rules in integers, sort by
/// `(d2, node)`, keep k.
fn independent_knn(view: &MapView<'_>, q: &Query) -> (Vec<(u64, u64)>, u64) {
    let x = [q.pos.x, q.pos.y, q.pos.z];
    let n = q.normal.components().map(i64::from);
    let mut all = Vec::new();
    for node in 1..=view.len() {
        let rec = ok(view.record(node));
        let p = rec.photon.coords();
        let d: Vec<i64> = (0..3).map(|a| i64::from(p[a]) - i64::from(x[a])).collect();
        let d2 = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as u64;
        assert_eq!(d2, dist2(p, x));
        if d2 > u64::from(q.max_radius).pow(2) {
            continue;
        }
        if q.check.front_facing {
            let w = rec.photon.dir().to_q14().map(i64::from);
            if w[0] * n[0] + w[1] * n[1] + w[2] * n[2] >= 0 {
                continue;
            }
        }
        if let Some(disc) = q.check.disc_q8 {
            let plane = (d[0] * n[0] + d[1] * n[1] + d[2] * n[2]).abs();
            if i128::from(plane) * 256 > i128::from(disc) * i128::from(q.max_radius) * 16384 {
                continue;
            }
        }
        all.push((d2, node));
    }
    all.sort_unstable();
    all.truncate(q.k);
    let r2 = if all.len() == q.k && q.k > 0 {
        all[q.k - 1].0
    } else {
        u64::from(q.max_radius).pow(2)
    };
    (all, r2)
}

fn keys(r: &GatherResult) -> Vec<(u64, u64)> {
    r.neighbours.iter().map(|n| (n.dist2, n.node)).collect()
}

#[test]
fn knn_equals_brute_force() {
    let mut rng = rng_for("knn_equals_brute_force");
    for (name, positions) in scenarios(&mut rng) {
        let (map, _) = build(&mut rng, &positions);
        let image = map.to_image();
        let view = ok(MapView::parse(&image));
        ok(view.validate());
        let mut examined = 0u64;
        let queries = 150;
        for qi in 0..queries {
            let q = random_query(&mut rng, &positions, positions.len());
            let counting = Counting {
                view,
                reads: Cell::new(0),
            };
            let fast = ok(gather_with(&counting, &q));
            let slow = ok(gather_brute_force(&view, &q));
            assert_eq!(
                keys(&fast),
                keys(&slow),
                "{name} query {qi}: {q:?}\nfast {:?}",
                fast.counters
            );
            assert_eq!(fast.neighbours, slow.neighbours, "{name} query {qi}");
            assert_eq!(fast.radius2, slow.radius2, "{name} query {qi}");
            let (want, want_r2) = independent_knn(&view, &q);
            assert_eq!(
                keys(&fast),
                want,
                "{name} query {qi}: independent reference"
            );
            assert_eq!(fast.radius2, want_r2, "{name} query {qi}");
            let c = fast.counters;
            assert_eq!(c.photons_examined, counting.reads.get());
            assert_eq!(c.bytes_read, 16 * counting.reads.get());
            assert_eq!(c.nodes_visited, c.photons_examined + c.subtrees_culled);
            assert!(fast.neighbours.len() <= q.k);
            assert!(c.photons_examined <= positions.len() as u64);
            // Sorted by (dist2, node), all within the final radius.
            assert!(keys(&fast).windows(2).all(|w| w[0] < w[1]));
            assert!(fast.neighbours.iter().all(|n| n.dist2 <= fast.radius2));
            if fast.neighbours.len() < q.k {
                assert_eq!(fast.radius2, q.max_radius2());
            }
            examined += c.photons_examined;
        }
        println!(
            "{name}: {} photons, mean photons examined {:.1} over {queries} queries",
            positions.len(),
            examined as f64 / queries as f64
        );
    }
}

#[test]
fn k_zero_and_empty_map() {
    let mut rng = rng_for("k_zero_and_empty_map");
    let (map, _) = build(&mut rng, &[]);
    let image = map.to_image();
    assert_eq!(image.len(), HEADER_BYTES);
    let view = ok(MapView::parse(&image));
    let q = ok(Query::new(QPos::default(), Vec3::Z, 5, 100));
    let r = ok(gather(&view, &q));
    assert!(r.neighbours.is_empty());
    assert_eq!(r.radius2, 10_000);
    assert_eq!(r.counters, GatherCounters::default());
    let positions: Vec<QPos> = (0..100).map(|_| rpos(&mut rng)).collect();
    let (map, _) = build(&mut rng, &positions);
    let image = map.to_image();
    let view = ok(MapView::parse(&image));
    let mut q = ok(Query::new(positions[0], Vec3::Z, 0, 100));
    q.check = NormalCheck::NONE;
    let r = ok(gather(&view, &q));
    assert!(r.neighbours.is_empty() && r.counters.photons_examined == 0);
    // k = 1 at a photon's own position, no checks: that photon (lowest node among duplicates).
    q.k = 1;
    let r = ok(gather(&view, &q));
    assert_eq!(r.neighbours.len(), 1);
    assert_eq!(r.neighbours[0].dist2, 0);
    assert_eq!(r.radius2, 0);
    assert_eq!(r.neighbours[0].photon.pos(), positions[0]);
}

/// Independent check of the heap: shape, split order, axis choice and permutation.
#[test]
fn heap_is_a_left_balanced_kd_tree() {
    let mut rng = rng_for("heap_is_a_left_balanced_kd_tree");
    for (name, positions) in scenarios(&mut rng) {
        let (map, photons) = build(&mut rng, &positions);
        let recs = map.records();
        let n = recs.len();
        assert_eq!(n, photons.len());
        // A permutation of the input.
        let mut seen = vec![false; n];
        for (i, r) in recs.iter().enumerate() {
            let s = map.source_index(i + 1).unwrap_or(u32::MAX) as usize;
            assert!(!seen[s], "{name}: source {s} used twice");
            seen[s] = true;
            assert_eq!(r.photon, photons[s]);
        }
        fn subtree(node: usize, n: usize, out: &mut Vec<usize>) {
            if node <= n {
                out.push(node);
                subtree(2 * node, n, out);
                subtree(2 * node + 1, n, out);
            }
        }
        for i in 1..=n {
            let r = &recs[i - 1];
            let has_children = 2 * i <= n;
            assert_eq!(r.axis == Axis::Leaf, !has_children, "{name} node {i}");
            let mut all = Vec::new();
            subtree(i, n, &mut all);
            assert_eq!(left_subtree_size(all.len()) + 1, {
                let mut l = Vec::new();
                subtree(2 * i, n, &mut l);
                l.len() + 1
            });
            if let Some(a) = r.axis.index() {
                let split = r.photon.coords()[a];
                let mut left = Vec::new();
                subtree(2 * i, n, &mut left);
                let mut right = Vec::new();
                subtree(2 * i + 1, n, &mut right);
                assert!(left
                    .iter()
                    .all(|&j| recs[j - 1].photon.coords()[a] <= split));
                assert!(right
                    .iter()
                    .all(|&j| recs[j - 1].photon.coords()[a] >= split));
                let axis = split_axis(all.iter().map(|&j| recs[j - 1].photon.coords()));
                assert_eq!(
                    axis, r.axis,
                    "{name} node {i}: not the axis of largest extent"
                );
            }
        }
        let image = map.to_image();
        ok(ok(MapView::parse(&image)).validate());
    }
}

#[test]
fn build_is_deterministic() {
    let mut rng = rng_for("build_is_deterministic");
    for (name, positions) in scenarios(&mut rng) {
        let photons: Vec<Photon> = positions.iter().map(|&p| photon_at(&mut rng, p)).collect();
        let a = ok(PhotonMap::build(
            cornell(),
            MapKind::Caustic,
            photons.clone(),
        ))
        .to_image();
        let b = ok(PhotonMap::build(
            cornell(),
            MapKind::Caustic,
            photons.clone(),
        ))
        .to_image();
        assert_eq!(a, b, "{name}");
        let view = ok(MapView::parse(&a));
        assert_eq!(view.kind(), MapKind::Caustic);
        assert_eq!(view.power_scale(), 1.0);
        let scaled =
            ok(ok(PhotonMap::build(cornell(), MapKind::Caustic, photons)).with_power_scale(1e-5))
                .to_image();
        assert_eq!(ok(MapView::parse(&scaled)).power_scale(), 1e-5);
        assert_eq!(scaled[24..], a[24..]);
        assert_eq!(view.frame(), cornell());
    }
    // Ties on the split axis go by input order: two photons at the same point.
    let p = QPos { x: 5, y: 5, z: 5 };
    let ph0 = photon_at(&mut rng, p);
    let ph1 = photon_at(&mut rng, p);
    let map = ok(PhotonMap::build(
        cornell(),
        MapKind::Indirect,
        vec![ph0, ph1],
    ));
    // Two nodes: rank 1 (the later input) is the root, the earlier its left child.
    assert_eq!(map.source_index(1), Some(1));
    assert_eq!(map.source_index(2), Some(0));
}

/// Per pruning mode (plane, cell): (mean photons examined, most examined, mean found).
fn stats(name: &str, view: &MapView<'_>, queries: &[Query]) -> [(f64, u64, f64); 2] {
    [Pruning::Plane, Pruning::Cell].map(|pruning| {
        let qs: Vec<Query> = queries.iter().map(|q| Query { pruning, ..*q }).collect();
        stats_one(&format!("{name}, {pruning:?} pruning"), view, &qs)
    })
}

fn stats_one(name: &str, view: &MapView<'_>, queries: &[Query]) -> (f64, u64, f64) {
    assert!(!queries.is_empty());
    let counting = Counting {
        view: *view,
        reads: Cell::new(0),
    };
    let mut sum = GatherCounters::default();
    let mut in_radius = 0u64;
    let (mut lo, mut hi) = (u64::MAX, 0);
    let mut found = 0usize;
    for q in queries {
        let before = counting.reads.get();
        let r = ok(gather_with(&counting, q));
        let c = r.counters;
        assert_eq!(c.photons_examined, counting.reads.get() - before);
        assert_eq!(c.bytes_read, 16 * c.photons_examined);
        assert_eq!(c.nodes_visited, c.photons_examined + c.subtrees_culled);
        lo = lo.min(c.photons_examined);
        hi = hi.max(c.photons_examined);
        sum.photons_examined += c.photons_examined;
        in_radius += c.photons_examined - c.rejected_radius;
        sum.nodes_visited += c.nodes_visited;
        sum.subtrees_culled += c.subtrees_culled;
        sum.bytes_read += c.bytes_read;
        sum.max_stack_depth = sum.max_stack_depth.max(c.max_stack_depth);
        found += r.neighbours.len();
    }
    let m = queries.len() as f64;
    let k = queries[0].k as f64;
    println!(
        "{name}: k = {k}, {} queries: photons examined mean {:.0} ({:.2} k), min {lo}, max {hi}; \
         within max radius {:.0}; nodes visited {:.0}; bytes read {:.0}; mean found {:.1}; max stack depth {}",
        queries.len(),
        sum.photons_examined as f64 / m,
        sum.photons_examined as f64 / m / k,
        in_radius as f64 / m,
        sum.nodes_visited as f64 / m,
        sum.bytes_read as f64 / m,
        found as f64 / m,
        sum.max_stack_depth
    );
    (sum.photons_examined as f64 / m, hi, found as f64 / m)
}

#[test]
fn photons_examined_on_large_maps() {
    let mut rng = rng_for("photons_examined_on_large_maps");
    let n = 100_000;
    let k = 50;
    // Uniform in the volume.
    let positions: Vec<QPos> = (0..n).map(|_| rpos(&mut rng)).collect();
    let (map, _) = build(&mut rng, &positions);
    let img = map.to_image();
    let view = ok(MapView::parse(&img));
    let queries: Vec<Query> = (0..400)
        .map(|_| Query {
            check: NormalCheck::NONE,
            ..ok(Query::new(rpos(&mut rng), Vec3::Z, k, 113_512))
        })
        .collect();
    let unbounded = stats("uniform volume, unbounded radius", &view, &queries);
    // Max radius of the ball expected to hold 2k photons: r^3 = 2k * 3 / (4 pi) * 65536^3 / n.
    let r = (2.0 * k as f64 * 3.0 / (4.0 * std::f64::consts::PI) / n as f64).cbrt() * 65536.0;
    let bounded: Vec<Query> = queries
        .iter()
        .map(|q| Query {
            max_radius: r as u32,
            ..*q
        })
        .collect();
    let bounded = stats("uniform volume, radius ~2k photons", &view, &bounded);
    // Photons on the six faces of the box, queries on the faces with the inward normal and the
    // default checks, max radius chosen so that about 2k photons fall inside.
    let face_normals = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    let on_face = |rng: &mut Pcg64, f: usize| {
        let mut c = [
            rng.random::<u16>(),
            rng.random::<u16>(),
            rng.random::<u16>(),
        ];
        c[f / 2] = if f % 2 == 0 { 0 } else { 65535 };
        QPos {
            x: c[0],
            y: c[1],
            z: c[2],
        }
    };
    let photons: Vec<Photon> = (0..n)
        .map(|_| {
            let f = rng.random_range(0..6);
            let pos = on_face(&mut rng, f);
            // Arriving into the face (against its inward normal), cosine-ish spread.
            let mut d = unit(&mut rng);
            let nrm = face_normals[f].as_dvec3();
            if d.dot(nrm) > 0.0 {
                d = -d;
            }
            ok(Photon::new(
                pos,
                [Fp16::ONE; 3],
                ok(PhotonDir::encode(d)),
                None,
            ))
        })
        .collect();
    let map = ok(PhotonMap::build(cornell(), MapKind::Indirect, photons));
    let img = map.to_image();
    let view = ok(MapView::parse(&img));
    // Face area 65535^2, n/6 photons per face: 2k photons within r = sqrt(2k A / (pi n/6)).
    let r = (2.0 * k as f64 * 65535.0f64.powi(2) / (std::f64::consts::PI * n as f64 / 6.0)).sqrt();
    let queries: Vec<Query> = (0..400)
        .map(|_| {
            let f = rng.random_range(0..6);
            ok(Query::new(
                on_face(&mut rng, f),
                face_normals[f],
                k,
                r as u32,
            ))
        })
        .collect();
    let faces = stats(
        "box faces, radius ~2k photons, default checks",
        &view,
        &queries,
    );
    // Records examined per gather against the chapter's rule of thumb, 1.2 k (section 7.3.4:
    // "1.2k photons must be examined", 60 here), and a brute force (n = 100 000). Measured
    // means, plane / cell pruning (deterministic): unbounded 314 / 241, bounded 293 / 222,
    // faces 164 / 145, i.e. 2.4 to 5.2 times the rule of thumb and 0.15 to 0.3 % of a brute
    // force. The bounds are the measured means plus about 10 %, as multiples of 1.2 k; a search
    // that prunes less (or degrades towards a brute force) exceeds them.
    let rule = 1.2 * k as f64;
    for (name, got, bound, found) in [
        ("unbounded", unbounded, [5.75, 4.4], 50.0),
        ("bounded", bounded, [5.4, 4.1], 49.0),
        ("faces", faces, [3.0, 2.7], 49.9),
    ] {
        for (mode, (mean, max, mean_found)) in ["plane", "cell"].into_iter().zip(got) {
            println!(
                "{name}, {mode}: {:.2} x 1.2k examined (bound {:.2}), max {max}",
                mean / rule,
                bound[usize::from(mode == "cell")]
            );
            assert!(
                mean <= bound[usize::from(mode == "cell")] * rule,
                "{name}, {mode} pruning: {mean} records per gather"
            );
            assert!(
                max < n as u64 / 100,
                "{name}, {mode}: {max} records in one gather"
            );
            assert!(mean_found >= found, "{name}, {mode}: {mean_found} found");
        }
    }
}

proptest! {
    #![proptest_config(common::proptest_config("photon_map ties proptest", 300))]

    /// Tiny coordinate ranges: nearly every distance ties, so the `(d2, node)` rule decides.
    #[test]
    fn ties_match_brute_force(
        coords in proptest::collection::vec((0u16..6, 0u16..6, 0u16..3), 0..80),
        q in (0u16..6, 0u16..6, 0u16..3),
        k in 1usize..30,
        r in 0u32..8,
        cell in any::<bool>(),
    ) {
        let mut rng = Pcg64::seed_from_u64(u64::from(r) + 17 * k as u64);
        let positions: Vec<QPos> = coords.iter().map(|&(x, y, z)| QPos { x, y, z }).collect();
        let (map, _) = build(&mut rng, &positions);
        let img = map.to_image();
        let view = ok(MapView::parse(&img));
        ok(view.validate());
        let mut query = ok(Query::new(QPos { x: q.0, y: q.1, z: q.2 }, Vec3::Z, k, r));
        query.check = NormalCheck::NONE;
        query.pruning = if cell { Pruning::Cell } else { Pruning::Plane };
        let fast = ok(gather(&view, &query));
        let (want, want_r2) = independent_knn(&view, &query);
        prop_assert_eq!(keys(&fast), want);
        prop_assert_eq!(fast.radius2, want_r2);
    }
}
