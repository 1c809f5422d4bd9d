//! Photon map: record round trips, kd-tree validity and determinism, image decoding robustness,
//! kNN gather against brute force, counters, and the estimate helpers.
//!
//! Randomised tests, proptest properties included, print their seed; set `PM_SEED` (decimal or
//! 0x hex) to replay one (tests/common/mod.rs).

mod common;

use std::cell::Cell;

use glam::{DVec3, Vec3};
use pm_model::num::{Fp16, PositionFrame, QPos};
use pm_model::params::Params;
use pm_model::photon_map::kdtree::{left_subtree_size, split_axis};
use pm_model::photon_map::knn::dist2;
use pm_model::photon_map::*;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn seed(test: &str) -> u64 {
    pm_model::sampling::seed_from_env(test, 0x5EED_F07A_0003_0001)
}

fn rng_for(test: &str) -> Pcg64 {
    let s = seed(test);
    // Different tests draw different streams from the one seed.
    let h = test.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    });
    Pcg64::seed_from_u64(s ^ h)
}

fn cornell() -> PositionFrame {
    PositionFrame::fit(DVec3::splat(-1.0), DVec3::splat(1.0)).unwrap_or_else(|e| panic!("{e}"))
}

fn unit(rng: &mut Pcg64) -> DVec3 {
    loop {
        let v = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let l = v.length();
        if l > 1e-3 && l <= 1.0 {
            return v / l;
        }
    }
}

fn photon_at(rng: &mut Pcg64, pos: QPos) -> Photon {
    let power = [0, 1, 2].map(|_| Fp16::from_f32(rng.random_range(0.0f32..2.0)));
    let dir = PhotonDir::encode(unit(rng)).unwrap_or_else(|e| panic!("{e}"));
    let ravg = if rng.random_bool(0.3) {
        Some(Fp16::from_f32(rng.random_range(0.0f32..0.5)))
    } else {
        None
    };
    Photon::new(pos, power, dir, ravg).unwrap_or_else(|e| panic!("{e}"))
}

fn rpos(rng: &mut Pcg64) -> QPos {
    QPos {
        x: rng.random(),
        y: rng.random(),
        z: rng.random(),
    }
}

fn clamp16(v: i64) -> u16 {
    v.clamp(0, 65535) as u16
}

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

fn build(rng: &mut Pcg64, positions: &[QPos]) -> (PhotonMap, Vec<Photon>) {
    let photons: Vec<Photon> = positions.iter().map(|&p| photon_at(rng, p)).collect();
    let map = PhotonMap::build(cornell(), MapKind::Indirect, photons.clone())
        .unwrap_or_else(|e| panic!("{e}"));
    (map, photons)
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

fn ok<T>(r: Result<T, PhotonError>) -> T {
    r.unwrap_or_else(|e| panic!("{e}"))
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

#[test]
fn image_header_layout() {
    let mut rng = rng_for("image_header_layout");
    let positions: Vec<QPos> = (0..3).map(|_| rpos(&mut rng)).collect();
    let (map, _) = build(&mut rng, &positions);
    let img = map.to_image();
    assert_eq!(&img[0..4], b"PMKD");
    assert_eq!(&img[4..6], &[1, 0]);
    assert_eq!(&img[6..8], &[16, 0]);
    assert_eq!(&img[8..12], &[3, 0, 0, 0]);
    assert_eq!(&img[12..16], &[0, 0, 0, 0]);
    assert_eq!(&img[16..20], &[64, 0, 0, 0]);
    assert_eq!(&img[20..24], &1.0f32.to_le_bytes());
    assert_eq!(&img[24..32], &(-1.0f64).to_le_bytes());
    assert_eq!(&img[48..56], &(2.0f64 / 65535.0).to_le_bytes());
    assert_eq!(img.len(), 64 + 3 * 16);
    for (i, r) in map.records().iter().enumerate() {
        assert_eq!(&img[64 + 16 * i..80 + 16 * i], &r.encode());
        assert_eq!(MapView::record_address(i as u64 + 1), 64 + 16 * i as u64);
    }
}

#[test]
fn truncated_and_corrupted_images_are_errors() {
    let mut rng = rng_for("truncated_and_corrupted_images_are_errors");
    let positions: Vec<QPos> = (0..40).map(|_| rpos(&mut rng)).collect();
    let (map, _) = build(&mut rng, &positions);
    let img = map.to_image();
    for len in 0..img.len() {
        assert!(
            matches!(
                MapView::parse(&img[..len]),
                Err(PhotonError::ImageLength { .. })
            ),
            "prefix {len}"
        );
    }
    let mut long = img.clone();
    long.push(0);
    assert!(matches!(
        MapView::parse(&long),
        Err(PhotonError::ImageLength { .. })
    ));
    let corrupt = |at: usize, v: u8| {
        let mut c = img.clone();
        c[at] = v;
        c
    };
    let field_of = |c: Vec<u8>| match MapView::parse(&c) {
        Err(PhotonError::Header { field, .. }) => field,
        other => panic!("{other:?}"),
    };
    assert_eq!(field_of(corrupt(0, b'X')), "magic");
    assert_eq!(field_of(corrupt(4, 2)), "version");
    assert_eq!(field_of(corrupt(6, 32)), "record_bytes");
    assert_eq!(field_of(corrupt(12, 2)), "flags");
    assert_eq!(field_of(corrupt(16, 0)), "records_base");
    assert_eq!(field_of(corrupt(23, 0xFF)), "power_scale"); // 1.0f32 -> NaN
    assert_eq!(field_of(corrupt(23, 0xBF)), "power_scale"); // -1.0
    assert_eq!(field_of(corrupt(63, 1)), "reserved1");
    assert!(matches!(
        MapView::parse(&corrupt(8, 41)),
        Err(PhotonError::ImageLength { .. })
    ));
    // Step = NaN.
    let mut c = img.clone();
    c[48..56].copy_from_slice(&f64::NAN.to_le_bytes());
    assert!(matches!(MapView::parse(&c), Err(PhotonError::Format(_))));
    // A negative power in node 3: validate and a gather that reads it report node and field.
    let mut c = img.clone();
    c[64 + 2 * 16 + 7] |= 0x80;
    let view = ok(MapView::parse(&c));
    match view.validate() {
        Err(PhotonError::Record { node: 3, source }) => {
            assert!(matches!(
                *source,
                PhotonError::Field {
                    field: "power.r",
                    ..
                }
            ))
        }
        other => panic!("{other:?}"),
    }
    // Axis of the root set to leaf: validate and gather both refuse.
    let mut c = img.clone();
    c[64 + 14] |= 3;
    let view = ok(MapView::parse(&c));
    assert!(matches!(
        view.validate(),
        Err(PhotonError::Tree { node: 1, .. })
    ));
    let q = ok(Query::new(positions[0], Vec3::Z, 5, 1000));
    assert!(matches!(
        gather(&view, &q),
        Err(PhotonError::Tree { node: 1, .. })
    ));
    // A leaf's position moved across its parent's split: validate catches it.
    let mut found = false;
    for node in (2..=40u64).rev() {
        let parent = map.records()[(node / 2 - 1) as usize];
        let a = parent.axis.index().unwrap_or(0);
        let split = parent.photon.coords()[a];
        let bad = if node % 2 == 0 {
            split.checked_add(1)
        } else {
            split.checked_sub(1)
        };
        if let Some(bad) = bad {
            let mut c = img.clone();
            let at = 64 + 16 * (node as usize - 1) + 2 * a;
            c[at..at + 2].copy_from_slice(&bad.to_le_bytes());
            let view = ok(MapView::parse(&c));
            assert!(matches!(view.validate(), Err(PhotonError::Tree { .. })));
            found = true;
            break;
        }
    }
    assert!(found);
}

fn valid_photon() -> impl Strategy<Value = Photon> {
    let power = 0u16..0x7C00;
    (
        any::<[u16; 3]>(),
        [power.clone(), power.clone(), power],
        0u8..128,
        0u8..128,
        proptest::option::of(0u16..0x7C00),
    )
        .prop_map(|(c, p, t, ph, r)| {
            let dir = PhotonDir::from_codes(t, ph).unwrap_or_default();
            Photon::new(
                QPos {
                    x: c[0],
                    y: c[1],
                    z: c[2],
                },
                p.map(Fp16::from_bits),
                dir,
                r.map(Fp16::from_bits),
            )
            .unwrap_or_else(|e| panic!("{e}"))
        })
}

proptest! {
    #![proptest_config(common::proptest_config("photon_map records proptest", 2000))]

    #[test]
    fn record_round_trip(photon in valid_photon(), axis in 0u8..4) {
        let rec = Record { photon, axis: Axis::from_code(axis) };
        let bytes = rec.encode();
        prop_assert_eq!(Record::decode(&bytes), Ok(rec));
    }

    #[test]
    fn record_decode_is_canonical(bytes in any::<[u8; 16]>()) {
        if let Ok(rec) = Record::decode(&bytes) {
            prop_assert_eq!(rec.encode(), bytes);
        }
    }
}

proptest! {
    #![proptest_config(common::proptest_config("photon_map images proptest", 500))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        if let Ok(view) = MapView::parse(&bytes) {
            let _ = view.validate();
            if let Ok(q) = Query::new(QPos::default(), Vec3::Z, 4, 70000) {
                let _ = gather(&view, &q);
            }
        }
    }

    /// A valid header over random record bytes: every path reads records; on images that
    /// validate, gather equals brute force.
    #[test]
    fn random_records_never_panic(
        count in 0usize..40,
        seed in any::<u64>(),
        qx in any::<u16>(), qy in any::<u16>(), qz in any::<u16>(),
        k in 1usize..10,
    ) {
        let mut img = ok(PhotonMap::build(cornell(), MapKind::Indirect, vec![])).to_image();
        img[8..12].copy_from_slice(&(count as u32).to_le_bytes());
        let mut rng = Pcg64::seed_from_u64(seed);
        img.extend((0..16 * count).map(|_| rng.random::<u8>()));
        let view = ok(MapView::parse(&img));
        let q = Query {
            check: NormalCheck::NONE,
            ..ok(Query::new(QPos { x: qx, y: qy, z: qz }, Vec3::Z, k, 120_000))
        };
        let valid = view.validate().is_ok();
        let fast = gather(&view, &q);
        let cell = gather(&view, &Query { pruning: Pruning::Cell, ..q });
        if valid {
            let slow = ok(gather_brute_force(&view, &q));
            prop_assert_eq!(&ok(fast).neighbours, &slow.neighbours);
            prop_assert_eq!(&ok(cell).neighbours, &slow.neighbours);
        }
    }

    #[test]
    fn mutated_images_never_panic(at in 0usize..(64 + 30 * 16), v in any::<u8>(), qn in 0usize..30) {
        let mut rng = Pcg64::seed_from_u64(7);
        let positions: Vec<QPos> = (0..30).map(|_| rpos(&mut rng)).collect();
        let (map, _) = build(&mut rng, &positions);
        let mut img = map.to_image();
        img[at] = v;
        if let Ok(view) = MapView::parse(&img) {
            let mut q = ok(Query::new(positions[qn], Vec3::Z, 6, 40_000));
            q.check = NormalCheck::NONE;
            let valid = view.validate().is_ok();
            let fast = gather(&view, &q);
            if valid {
                prop_assert_eq!(ok(fast).neighbours, ok(gather_brute_force(&view, &q)).neighbours);
            }
        }
    }
}

#[test]
fn direction_error_within_bound() {
    let mut rng = rng_for("direction_error_within_bound");
    let mut worst = 0f64;
    for _ in 0..200_000 {
        let d = unit(&mut rng);
        let q = ok(PhotonDir::encode(d)).decode();
        let e = d.angle_between(q);
        worst = worst.max(e);
        assert!(e <= PhotonDir::MAX_ANGULAR_ERROR, "{d} -> {q}: {e}");
    }
    println!(
        "photon direction: worst sampled error {worst:.6} rad, bound {}",
        PhotonDir::MAX_ANGULAR_ERROR
    );
    assert!(worst > 0.8 * PhotonDir::MAX_ANGULAR_ERROR);
}

#[test]
fn from_world_quantises_and_names_errors() {
    let f = cornell();
    let p = ok(Photon::from_world(
        &f,
        DVec3::new(0.0, -1.0, 1.0),
        [1.0, 0.5, 0.0],
        DVec3::new(0.0, 0.0, -1.0),
        Some(0.1),
    ));
    assert_eq!(
        p.pos(),
        QPos {
            x: 32768,
            y: 0,
            z: 65535
        }
    );
    assert_eq!(p.power(), [Fp16::ONE, Fp16::from_f32(0.5), Fp16::ZERO]);
    assert_eq!(p.dir().theta_code(), 127);
    assert_eq!(p.ravg(), Some(Fp16::from_f64(0.05)));
    let err = |power: [f32; 3], r: Option<f64>| {
        Photon::from_world(&f, DVec3::ZERO, power, DVec3::Z, r)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    assert!(err([1.0, -1.0, 0.0], None).contains("power.g"));
    assert!(err([1.0, 0.0, 1e6], None).contains("power.b"));
    assert!(err([1.0, 0.0, 0.0], Some(f64::NAN)).contains("ravg"));
    assert!(
        Photon::from_world(&f, DVec3::new(f64::NAN, 0.0, 0.0), [0.0; 3], DVec3::Z, None).is_err()
    );
    assert!(Photon::new(
        QPos::default(),
        [Fp16::NEG_ZERO, Fp16::ZERO, Fp16::ZERO],
        PhotonDir::default(),
        None
    )
    .is_ok_and(|p| p.power()[0] == Fp16::ZERO));
    assert!(Photon::new(
        QPos::default(),
        [Fp16::ZERO, Fp16::INFINITY, Fp16::ZERO],
        PhotonDir::default(),
        None
    )
    .is_err());
}

#[test]
fn normal_checks() {
    let mut rng = rng_for("normal_checks");
    let frame = cornell();
    let at = |x: u16, y: u16, z: u16| QPos { x, y, z };
    let mk = |rng: &mut Pcg64, pos: QPos, dir: DVec3| {
        let _ = rng;
        ok(Photon::new(
            pos,
            [Fp16::ONE; 3],
            ok(PhotonDir::encode(dir)),
            None,
        ))
    };
    // Query on the floor z = 1000 with normal +z, radius 100.
    let photons = vec![
        mk(&mut rng, at(1000, 1000, 1000), -DVec3::Z), // arrives from above: accepted
        mk(&mut rng, at(1001, 1000, 1000), DVec3::Z),  // from below: front-facing rejects
        mk(&mut rng, at(1000, 1001, 1030), -DVec3::Z), // 30 above the plane: disc (25) rejects
        mk(&mut rng, at(1000, 1002, 1025), -DVec3::Z), // 25 above: disc accepts (inclusive)
        mk(&mut rng, at(1000, 1003, 1000), DVec3::X),  // grazing: dot = 0, rejected
        mk(&mut rng, at(1100, 1000, 1000), -DVec3::Z), // at exactly the radius: accepted
        mk(&mut rng, at(1101, 1000, 1000), -DVec3::Z), // beyond: rejected
    ];
    let map = ok(PhotonMap::build(frame, MapKind::Indirect, photons));
    let img = map.to_image();
    let view = ok(MapView::parse(&img));
    let q = ok(Query::new(at(1000, 1000, 1000), Vec3::Z, 10, 100));
    let r = ok(gather(&view, &q));
    let mut got: Vec<QPos> = r.neighbours.iter().map(|n| n.photon.pos()).collect();
    got.sort_by_key(|p| (p.x, p.y, p.z));
    assert_eq!(
        got,
        vec![
            at(1000, 1000, 1000),
            at(1000, 1002, 1025),
            at(1100, 1000, 1000)
        ]
    );
    assert_eq!(r.counters.rejected_radius, 1);
    assert_eq!(r.counters.rejected_normal, 3);
    let mut q2 = q;
    q2.check = NormalCheck::NONE;
    assert_eq!(ok(gather(&view, &q2)).neighbours.len(), 6);
}

#[test]
fn estimates() {
    let frame = cornell();
    let step = frame.step();
    let n = 20u16;
    // k photons of power (1, 2, 4) at distance 10 from the query, arriving straight down.
    let photons: Vec<Photon> = (0..n)
        .map(|i| {
            let ravg = if i == 7 {
                Some(Fp16::from_f32(0.25))
            } else {
                None
            };
            ok(Photon::new(
                QPos {
                    x: 5000 + if i % 2 == 0 { 10 } else { 0 },
                    y: 5000 + if i % 2 == 1 { 10 } else { 0 },
                    z: 5000,
                },
                [Fp16::ONE, Fp16::from_f32(2.0), Fp16::from_f32(4.0)],
                ok(PhotonDir::encode(-DVec3::Z)),
                ravg,
            ))
        })
        .collect();
    let map = ok(PhotonMap::build(frame, MapKind::Indirect, photons));
    let img = map.to_image();
    let view = ok(MapView::parse(&img));
    let q = ok(Query::new(
        QPos {
            x: 5000,
            y: 5000,
            z: 5000,
        },
        Vec3::Z,
        n as usize,
        50,
    ));
    let r = ok(gather(&view, &q));
    assert_eq!(r.neighbours.len(), n as usize);
    assert_eq!(r.radius2, 100);
    let l = radiance_lambertian(&r, [0.5, 0.5, 0.5], step, view.power_scale());
    let area = std::f64::consts::PI * 100.0 * step * step;
    let want = 0.5 * 20.0 / area;
    for (c, m) in [1.0, 2.0, 4.0].into_iter().enumerate() {
        let rel = (f64::from(l[c]) - want * m).abs() / (want * m);
        assert!(rel < 1e-5, "channel {c}: {} vs {}", l[c], want * m);
    }
    let params = Params::HARDWARE;
    let table = energy_table(&r, Vec3::Z, &params);
    assert_eq!(table.len(), 32);
    // All from (nearly) the normal direction: one cell of row 0 holds everything. (-z encodes
    // to theta code 127, 1.4 degrees off the pole at phi = 0, hence w has phi = pi: cell 4.)
    let lum = luminance([Fp16::ONE, Fp16::from_f32(2.0), Fp16::from_f32(4.0)]);
    let nonzero: Vec<usize> = (0..32).filter(|&i| table[i] != Fp16::ZERO).collect();
    assert_eq!(nonzero, vec![4]);
    assert_eq!(table[4], Fp16::from_f32(20.0 * lum));
    // Seen from below nothing is in the hemisphere.
    assert!(energy_table(&r, -Vec3::Z, &params)
        .iter()
        .all(|&c| c == Fp16::ZERO));
    let (node, ravg) = nearest_ravg(&r).unwrap_or((0, Fp16::NAN));
    assert_eq!(ravg, Fp16::from_f32(0.25));
    assert_eq!(map.source_index(node as usize), Some(7));
}

#[test]
fn energy_table_cells() {
    // One photon per direction; check its cell against the documented mapping.
    let frame = cornell();
    let params = Params::HARDWARE;
    let n = Vec3::new(0.2, -0.3, 0.9).normalize();
    let (t, b) = local_frame(n);
    let mut rng = rng_for("energy_table_cells");
    for _ in 0..500 {
        let w = unit(&mut rng);
        let photon = ok(Photon::new(
            QPos::default(),
            [Fp16::ONE; 3],
            ok(PhotonDir::encode(-w)),
            None,
        ));
        let map = ok(PhotonMap::build(frame, MapKind::Indirect, vec![photon]));
        let img = map.to_image();
        let view = ok(MapView::parse(&img));
        let mut q = ok(Query::new(QPos::default(), n, 1, 10));
        q.check = NormalCheck::NONE;
        let r = ok(gather(&view, &q));
        let table = energy_table(&r, n, &params);
        let wq = -photon.dir().decode().as_vec3();
        let wz = wq.dot(n);
        let nonzero: Vec<usize> = (0..32).filter(|&i| table[i] != Fp16::ZERO).collect();
        if wz <= 0.0 {
            assert!(nonzero.is_empty());
            continue;
        }
        let row = (((1.0 - wz * wz) * 4.0) as usize).min(3);
        let mut phi = wq.dot(b).atan2(wq.dot(t));
        if phi < 0.0 {
            phi += std::f32::consts::TAU;
        }
        let col = ((phi / std::f32::consts::TAU * 8.0) as usize).min(7);
        assert_eq!(nonzero, vec![row * 8 + col]);
        assert_eq!(table[row * 8 + col], Fp16::from_f32(1.0));
    }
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
