//! The request orders: every order reads the same records, no order fetches less than the
//! distinct lines, a cache holding the whole image fetches each line once, coinciding orders
//! agree, a constructed two-region frame where grouping provably helps, the recorder, and the
//! analysis' errors. Partners: `main.rs` (the shared frames), `pm_model::bandwidth::order`.

use super::{check_invariants, floor_map, floor_point, layout, random_frame, up};
use pm_model::bandwidth::order::{request_order, tiled_order};
use pm_model::bandwidth::{
    analyse, gather_trace, BandwidthError, CacheConfig, FgQuery, Order, Recorder,
};
use pm_model::gatherer::hash::queue_of;
use pm_model::num::QDir;
use pm_model::photon_map::knn::{gather, gather_with, Query};
use pm_model::photon_map::MapView;
use pm_model::sampling::seed_from_env;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

#[test]
fn every_order_reads_the_same_records_and_fetches_at_least_each_line_once() {
    let mut rng = Pcg64::seed_from_u64(seed_from_env("bandwidth_invariants", 0xB4D0_0001));
    let img = floor_map(&mut rng, 3000);
    let map = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
    let lay = layout(12, 4);
    let qs = random_frame(&mut rng, &lay, 8, 6);
    let r =
        analyse(&qs, &map, 20, 0.1, CacheConfig::default(), lay).unwrap_or_else(|e| panic!("{e}"));
    check_invariants(&r, &qs);
    // Deterministic: the same input gives the same figures.
    let again =
        analyse(&qs, &map, 20, 0.1, CacheConfig::default(), lay).unwrap_or_else(|e| panic!("{e}"));
    for (a, b) in r.orders.iter().zip(&again.orders) {
        assert_eq!(a.cache, b.cache);
    }
}

#[test]
fn a_cache_holding_the_whole_image_fetches_each_line_once() {
    let mut rng = Pcg64::seed_from_u64(seed_from_env("bandwidth_whole_image", 0xB4D0_0002));
    let img = floor_map(&mut rng, 2000);
    let map = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
    let lay = layout(8, 4);
    let qs = random_frame(&mut rng, &lay, 8, 4);
    // 4-way sets, enough of them that every line of the image has its own way.
    let lines = (img.len() as u64).div_ceil(64);
    let sets = lines.div_ceil(4).next_power_of_two() as usize;
    let cache = CacheConfig {
        bytes: sets * 4 * 64,
        line_bytes: 64,
        ways: 4,
    };
    let r = analyse(&qs, &map, 30, 0.15, cache, lay).unwrap_or_else(|e| panic!("{e}"));
    check_invariants(&r, &qs);
    for o in &r.orders {
        assert_eq!(o.cache.misses, r.distinct_lines, "{:?}", o.order);
        assert_eq!(o.cache.evictions, 0);
    }
}

#[test]
fn orders_that_coincide_give_identical_counts() {
    // One tile column as wide as the image: tile order is scanline order.
    let mut rng = Pcg64::seed_from_u64(seed_from_env("bandwidth_coincide", 0xB4D0_0003));
    let img = floor_map(&mut rng, 2000);
    let map = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
    let lay = layout(4, 4);
    let qs = random_frame(&mut rng, &lay, 12, 5);
    assert_eq!(request_order(&qs), tiled_order(&qs));
    let small = CacheConfig {
        bytes: 2048,
        line_bytes: 64,
        ways: 2,
    };
    let r = analyse(&qs, &map, 20, 0.1, small, lay).unwrap_or_else(|e| panic!("{e}"));
    check_invariants(&r, &qs);
    let (a, b) = (r.order(Order::Request), r.order(Order::Tiled));
    assert_eq!(a.map(|o| o.cache), b.map(|o| o.cache));
    assert_eq!(b.map(|o| o.fetched_vs_request), Some(1.0));
}

const DEFAULT_TWO_REGIONS_SEED: u64 = 0xB4D0_0004;

#[test]
fn grouping_two_regions_fetches_only_their_lines_and_alternating_fetches_more() {
    let seed = seed_from_env("bandwidth_two_regions", DEFAULT_TWO_REGIONS_SEED);
    let mut rng = Pcg64::seed_from_u64(seed);
    let img = floor_map(&mut rng, 4000);
    let map = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
    let (a, b) = (floor_point(-0.6, -0.6), floor_point(0.6, 0.5));
    assert_ne!(queue_of(a), queue_of(b), "the two regions must hash apart");
    // Small gathers, so that one region's lines fit a fully associative cache of at most 32
    // ways (the gatherer's cache's limit).
    let (k, radius) = (12, 0.06);
    let im = pm_model::gatherer::functional::ImageMap::new(map, k, radius)
        .unwrap_or_else(|e| panic!("{e}"));
    let lines = |y| {
        let mut l: Vec<u64> = gather_trace(&im, y, up())
            .unwrap_or_else(|e| panic!("{e}"))
            .iter()
            .map(|&n| pm_model::bandwidth::record_address(n) / 64)
            .collect();
        l.sort_unstable();
        l.dedup();
        l
    };
    let (la, lb) = (lines(a), lines(b));
    let union = {
        let mut u = [la.clone(), lb.clone()].concat();
        u.sort_unstable();
        u.dedup();
        u.len()
    };
    // The gatherer's cache takes power-of-two ways.
    let ways = la.len().max(lb.len()).next_power_of_two();
    assert!(
        union > ways,
        "the regions' lines must not fit the cache together"
    );
    // Fully associative, holding either region's lines but not both.
    let cache = CacheConfig {
        bytes: ways * 64,
        line_bytes: 64,
        ways,
    };
    // One pixel, 200 rays alternating between the regions: request order alternates, the
    // hashed queues (128 slots) hold the whole tile and serve region by region.
    let n = 200u32;
    let qs: Vec<FgQuery> = (0..n)
        .map(|seq| FgQuery {
            tile: 0,
            pixel: 0,
            seq,
            dir: QDir::default(),
            hit: Some((if seq % 2 == 0 { a } else { b }, up())),
        })
        .collect();
    let r = analyse(&qs, &map, k, radius, cache, layout(1, 1)).unwrap_or_else(|e| panic!("{e}"));
    check_invariants(&r, &qs);
    let sum = (la.len() + lb.len()) as u64;
    let union = union as u64;
    // Hashed: one region's gathers, then the other's. Each region's lines fit the cache, so
    // its first gather misses them and the rest hit, up to what tree pseudo-LRU (the gatherer's
    // policy) loses: unlike true LRU it may evict a line of the region being filled while
    // stale lines of the other remain (with true LRU this frame gave at most |La| + |Lb|
    // misses exactly; with PLRU it gives one more). Bound: compulsory misses below, one fetch
    // per region line plus a tenth above.
    let hashed = r.order(Order::Hashed).map_or(0, |o| o.cache.misses);
    assert!(
        (union..=sum + sum / 10).contains(&hashed),
        "{hashed} not in {union}..={}",
        sum + sum / 10
    );
    // Request: the regions alternate and do not fit together, so the cache thrashes: at least
    // ten times the grouped order's misses.
    let request = r.order(Order::Request).map_or(0, |o| o.cache.misses);
    assert!(request >= 10 * hashed, "request {request}, hashed {hashed}");
    // With the default seed the figures are exact (deterministic map, queries and cache): 37
    // distinct lines, 41 misses grouped, 1438 alternating.
    if seed == DEFAULT_TWO_REGIONS_SEED {
        assert_eq!((union, hashed, request), (37, 41, 1438));
    }
    assert!(
        sum - union < u64::from(n) - 2,
        "the regions share too many lines"
    );
    assert!(hashed < request);
    println!(
        "two regions: {} + {} lines ({union} distinct), cache {ways} lines: request {request} misses, hashed {hashed}",
        la.len(),
        lb.len(),
    );
}

#[test]
fn the_recorder_sees_exactly_the_records_the_gather_examines() {
    let mut rng = Pcg64::seed_from_u64(seed_from_env("bandwidth_recorder", 0xB4D0_0007));
    let img = floor_map(&mut rng, 1500);
    let map = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..50 {
        let y = floor_point(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let q = Query::new(y, glam::Vec3::Y, 25, 4000).unwrap_or_else(|e| panic!("{e}"));
        let rec = Recorder::new(&map);
        let via = gather_with(&rec, &q).unwrap_or_else(|e| panic!("{e}"));
        let direct = gather(&map, &q).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(via, direct);
        let reads = rec.into_reads();
        assert_eq!(reads.len() as u64, direct.counters.photons_examined);
        assert_eq!(reads.first(), Some(&1), "the traversal starts at the root");
    }
}

#[test]
fn bad_inputs_are_errors() {
    let mut rng = Pcg64::seed_from_u64(1);
    let img = floor_map(&mut rng, 100);
    let map = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
    let lay = layout(4, 2);
    let mut qs = random_frame(&mut rng, &lay, 4, 1);
    let bad = CacheConfig {
        bytes: 1000,
        line_bytes: 64,
        ways: 4,
    };
    assert!(matches!(
        analyse(&qs, &map, 5, 0.1, bad, lay),
        Err(BandwidthError::Cache(_))
    ));
    assert!(matches!(
        analyse(&qs, &map, 0, 0.1, CacheConfig::default(), lay),
        Err(BandwidthError::K)
    ));
    qs[0].tile += 1;
    let e = analyse(&qs, &map, 5, 0.1, CacheConfig::default(), lay).unwrap_err();
    assert!(matches!(e, BandwidthError::Tile { query: 0, .. }), "{e}");
    assert!(e.to_string().contains("query 0"), "{e}");
}

#[test]
fn the_sorted_reorder_buffers_serve_every_hit_once_and_sort_when_they_hold_everything() {
    use pm_model::bandwidth::order::{
        binned_order, hilbert_buckets_order, hilbert_index, hilbert_window_order,
    };
    let mut rng = Pcg64::seed_from_u64(seed_from_env("bandwidth_sorted_buffers", 0xB4D0_0011));
    let lay = layout(12, 4);
    let qs = random_frame(&mut rng, &lay, 8, 6);
    let stream = binned_order(&qs, lay.direction_bins);
    let mut hits: Vec<usize> = stream
        .iter()
        .copied()
        .filter(|&i| qs[i].hit.is_some())
        .collect();
    hits.sort_unstable();
    let key = |i: usize| {
        let (y, _) = qs[i]
            .hit
            .unwrap_or_else(|| panic!("query {i} escaped but was served"));
        hilbert_index([y.x, y.y, y.z])
    };
    for _ in 0..20 {
        let window = rng.random_range(1..=hits.len() + 10);
        let shift = rng.random_range(0..=16);
        for (name, o) in [
            ("window", hilbert_window_order(&qs, &stream, window)),
            (
                "buckets",
                hilbert_buckets_order(&qs, &stream, window, shift),
            ),
        ] {
            let mut s = o.clone();
            s.sort_unstable();
            assert_eq!(
                s, hits,
                "{name}, window {window}, shift {shift}: each hit once"
            );
            if window >= hits.len() && (name == "window" || shift == 0) {
                // Holding the whole frame, both are the curve order (buckets of one point).
                assert!(
                    o.windows(2).all(|w| key(w[0]) <= key(w[1])),
                    "{name}, window {window}: along the curve"
                );
            }
        }
    }
    // A buffer of one request reorders nothing.
    let mut first = hilbert_window_order(&qs, &stream, 1);
    let as_came: Vec<usize> = stream
        .iter()
        .copied()
        .filter(|&i| qs[i].hit.is_some())
        .collect();
    assert_eq!(first, as_came);
    first = hilbert_buckets_order(&qs, &stream, 1, 12);
    assert_eq!(first, as_came);
}
