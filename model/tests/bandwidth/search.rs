//! Image layouts and the kNN searches: every layout and search returns exactly the test's own
//! brute force, best first reading exactly the nodes whose cells meet the final ball; layouts
//! change only the addresses, Hilbert is the bound column. Partners: `main.rs` (the shared
//! frames), `pm_model::photon_map::layout`, docs/photon_map.md ("Gather").

use super::{check_invariants, floor_map, frame, layout, random_frame};
use glam::DVec3;
use pm_model::bandwidth::order::{hilbert_index, hilbert_order};
use pm_model::bandwidth::{analyse, analyse_many, CacheConfig, Order, Sink, StudyOptions};
use pm_model::num::Fp16;
use pm_model::photon_map::knn::{gather, gather_with, NormalCheck, Pruning, Query};
use pm_model::photon_map::{
    ImageLayout, LaidOutView, MapKind, MapView, Photon, PhotonDir, PhotonMap,
};
use pm_model::sampling::seed_from_env;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// The test's own brute force: every record of the heap image, the acceptance rules of
/// docs/photon_map.md ("Gather") written again, the k smallest by `(d2, node)`.
fn brute_force(map: &MapView<'_>, q: &Query) -> (Vec<(u64, u64)>, u64) {
    let x = [q.pos.x, q.pos.y, q.pos.z];
    let r2 = q.max_radius2();
    let n = q.normal.components();
    let mut all: Vec<(u64, u64)> = Vec::new();
    for node in 1..=map.len() {
        let rec = map.record(node).unwrap_or_else(|e| panic!("{e}"));
        let p = rec.photon.coords();
        let d: Vec<i64> = (0..3).map(|a| i64::from(p[a]) - i64::from(x[a])).collect();
        let d2: u64 = d.iter().map(|v| (v * v) as u64).sum();
        if d2 > r2 {
            continue;
        }
        if q.check.front_facing {
            let w = rec.photon.dir().to_q14();
            let dot: i64 = (0..3).map(|a| i64::from(w[a]) * i64::from(n[a])).sum();
            if dot >= 0 {
                continue;
            }
        }
        if let Some(t) = q.check.disc_q8 {
            let dot: i128 = (0..3).map(|a| i128::from(d[a]) * i128::from(n[a])).sum();
            if dot.abs() * 256 > i128::from(t) * i128::from(q.max_radius) * 16384 {
                continue;
            }
        }
        all.push((d2, node));
    }
    all.sort_unstable();
    all.truncate(q.k);
    let radius2 = if all.len() == q.k {
        all.last().map_or(r2, |l| l.0)
    } else {
        r2
    };
    (all, radius2)
}

/// Nodes whose subtree cell (the box of their ancestors' planes) lies within `r2` of `x`:
/// what any exact search bounded by cells must read.
fn nodes_within_cells(map: &MapView<'_>, x: [u16; 3], r2: u64) -> u64 {
    let n = map.len();
    let mut stack = vec![(1u64, [0u16; 3], [u16::MAX; 3])];
    let mut count = 0;
    while let Some((node, lo, hi)) = stack.pop() {
        let d2: u64 = (0..3)
            .map(|a| {
                let v = if x[a] < lo[a] {
                    lo[a] - x[a]
                } else {
                    x[a].saturating_sub(hi[a])
                };
                u64::from(v) * u64::from(v)
            })
            .sum();
        if d2 > r2 {
            continue;
        }
        count += 1;
        let rec = map.record(node).unwrap_or_else(|e| panic!("{e}"));
        if let Some(a) = rec.axis.index() {
            let p = rec.photon.coords()[a];
            let (mut lhi, mut rlo) = (hi, lo);
            lhi[a] = p;
            rlo[a] = p;
            stack.push((2 * node, lo, lhi));
            if 2 * node < n {
                stack.push((2 * node + 1, rlo, hi));
            }
        }
    }
    count
}

/// A map of photons on the six faces of the [-1, 1]^3 frame (and a few inside), arriving
/// from inside; quantised coordinates, so ties of distance occur.
fn box_map(rng: &mut Pcg64, n: usize) -> PhotonMap {
    let f = frame();
    let photons = (0..n)
        .map(|i| {
            let (u, v): (f64, f64) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let face = i % 7;
            let (p, inward) = match face {
                0 => (DVec3::new(-1.0, u, v), DVec3::X),
                1 => (DVec3::new(1.0, u, v), -DVec3::X),
                2 => (DVec3::new(u, -1.0, v), DVec3::Y),
                3 => (DVec3::new(u, 1.0, v), -DVec3::Y),
                4 => (DVec3::new(u, v, -1.0), DVec3::Z),
                5 => (DVec3::new(u, v, 1.0), -DVec3::Z),
                _ => (DVec3::new(u, v, rng.random_range(-1.0..1.0)), DVec3::Y),
            };
            let pos = f
                .quantize(p.clamp(DVec3::splat(-1.0), DVec3::splat(1.0)))
                .unwrap_or_else(|e| panic!("{e}"));
            let dir = PhotonDir::encode(-inward).unwrap_or_else(|e| panic!("{e}"));
            Photon::new(pos, [Fp16::ONE; 3], dir, None).unwrap_or_else(|e| panic!("{e}"))
        })
        .collect();
    PhotonMap::build(f, MapKind::Indirect, photons).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn layouts_and_best_first_search_return_exactly_the_brute_force() {
    let seed = seed_from_env("bandwidth_layouts_knn", 0xB4D0_0008);
    let mut rng = Pcg64::seed_from_u64(seed);
    println!("seed {seed:#x}");
    let pm = box_map(&mut rng, 3000);
    let heap = pm.to_image();
    let map = MapView::parse(&heap).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        pm.to_image_with_layout(ImageLayout::Heap)
            .unwrap_or_else(|e| panic!("{e}")),
        heap,
        "the heap layout is the default image"
    );
    let n = pm.len() as u64;
    let blocked: Vec<Vec<u8>> = (1..=4)
        .flat_map(|levels| {
            [
                ImageLayout::Blocked { levels },
                ImageLayout::bottom_blocked(levels, n),
            ]
        })
        .map(|l| pm.to_image_with_layout(l).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    // The hardware's reader refuses a blocked image (its flag bit is not the heap's).
    assert!(MapView::parse(&blocked[1]).is_err());
    let views: Vec<LaidOutView<'_>> = blocked
        .iter()
        .map(|b| LaidOutView::parse(b).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    assert_eq!(views[3].layout(), ImageLayout::bottom_blocked(2, n));
    assert_eq!(
        LaidOutView::parse(&heap).map(|v| v.layout()).ok(),
        Some(ImageLayout::Heap)
    );
    let faces = [
        (DVec3::new(-1.0, 0.0, 0.0), DVec3::X),
        (DVec3::new(0.0, -1.0, 0.0), DVec3::Y),
        (DVec3::new(0.0, 0.0, 1.0), -DVec3::Z),
    ];
    let (mut plane_total, mut best_total) = (0u64, 0u64);
    for i in 0..120 {
        let (c, nrm) = faces[i % 3];
        let jitter = DVec3::new(
            rng.random_range(-0.95..0.95),
            rng.random_range(-0.95..0.95),
            rng.random_range(-0.95..0.95),
        ) * (DVec3::ONE - nrm.abs());
        // Some queries at corners and edges, where the normal checks reject photons.
        let p = if i % 10 == 0 {
            c + (DVec3::ONE - nrm.abs()) * 0.999
        } else {
            c + jitter
        };
        let y = frame().quantize(p).unwrap_or_else(|e| panic!("{e}"));
        let k = [1, 8, 50][i % 3];
        let radius = [300u32, 4000, 60000][i % 3];
        let mut q = Query::new(y, nrm.as_vec3(), k, radius).unwrap_or_else(|e| panic!("{e}"));
        if i % 4 == 3 {
            q.check = NormalCheck::NONE;
        }
        let (want, want_r2) = brute_force(&map, &q);
        let got = |r: &pm_model::photon_map::GatherResult| {
            (
                r.neighbours
                    .iter()
                    .map(|n| (n.dist2, n.node))
                    .collect::<Vec<_>>(),
                r.radius2,
            )
        };
        let plane = gather(&map, &q).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            got(&plane),
            (want.clone(), want_r2),
            "query {i}: heap, plane"
        );
        for view in &views {
            let r = gather_with(view, &q).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(
                r,
                plane,
                "query {i}: {:?} differs from the heap",
                view.layout()
            );
        }
        let cell = gather(
            &map,
            &Query {
                pruning: Pruning::Cell,
                ..q
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let best = gather(
            &map,
            &Query {
                pruning: Pruning::BestFirst,
                ..q
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(got(&best), (want.clone(), want_r2), "query {i}: best first");
        assert_eq!(best.neighbours, plane.neighbours);
        for view in &views {
            let r = gather_with(
                view,
                &Query {
                    pruning: Pruning::BestFirst,
                    ..q
                },
            )
            .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(r, best, "query {i}: best first over {:?}", view.layout());
        }
        // Best first reads exactly the nodes whose cells meet the final ball (the least any
        // cell-bounded search reads); the depth-first orders read at least those.
        let floor = nodes_within_cells(&map, [y.x, y.y, y.z], want_r2);
        assert_eq!(best.counters.photons_examined, floor, "query {i}");
        assert!(floor <= cell.counters.photons_examined);
        assert!(cell.counters.photons_examined <= plane.counters.photons_examined);
        assert_eq!(
            best.counters.nodes_visited,
            best.counters.photons_examined + best.counters.subtrees_culled
        );
        plane_total += plane.counters.photons_examined;
        best_total += best.counters.photons_examined;
    }
    assert!(best_total < plane_total);
    println!("120 queries: plane {plane_total} records, best first {best_total}");
}

#[test]
fn layouts_change_only_the_addresses_and_hilbert_is_the_bound_column() {
    let mut rng = Pcg64::seed_from_u64(seed_from_env("bandwidth_layouts", 0xB4D0_000A));
    let img = floor_map(&mut rng, 3000);
    let map = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
    let lay = layout(12, 4);
    let qs = random_frame(&mut rng, &lay, 8, 6);
    let cache = CacheConfig::default();
    let sinks: Vec<Sink> = [
        ImageLayout::Heap,
        ImageLayout::Blocked { levels: 2 },
        ImageLayout::Blocked { levels: 4 },
    ]
    .iter()
    .map(|&layout| Sink { layout, cache })
    .collect();
    let opts = StudyOptions::default();
    let rs = analyse_many(&qs, &map, 20, 0.1, lay, &opts, &sinks, &|_| {})
        .unwrap_or_else(|e| panic!("{e}"));
    let alone = analyse(&qs, &map, 20, 0.1, cache, lay).unwrap_or_else(|e| panic!("{e}"));
    for (a, b) in rs[0].orders.iter().zip(&alone.orders) {
        assert_eq!(
            (a.order, a.cache),
            (b.order, b.cache),
            "heap sink = analyse"
        );
    }
    for r in &rs {
        check_invariants(r, &qs);
        assert_eq!(r.orders[0].records_read, alone.orders[0].records_read);
        let h = r
            .order(Order::Hilbert)
            .unwrap_or_else(|| panic!("no hilbert"));
        assert_eq!(h.fetched_vs_hilbert, 1.0);
    }
    // Blocked images have holes (one empty slot per block).
    assert!(rs[1].laid_out_image_bytes > rs[0].laid_out_image_bytes);
    // Best first reads fewer records in every order, the same in each.
    let bf = analyse_many(
        &qs,
        &map,
        20,
        0.1,
        lay,
        &StudyOptions {
            pruning: Pruning::BestFirst,
            ..opts
        },
        &sinks[..1],
        &|_| {},
    )
    .unwrap_or_else(|e| panic!("{e}"));
    check_invariants(&bf[0], &qs);
    assert!(bf[0].orders[0].records_read < alone.orders[0].records_read);
    // The hilbert order sorts the hits by their curve index.
    let h = hilbert_order(&qs);
    let keys: Vec<u64> = h
        .iter()
        .filter_map(|&i| qs[i].hit.map(|(y, _)| hilbert_index([y.x, y.y, y.z])))
        .collect();
    assert!(keys.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(h.len(), qs.len());
}
