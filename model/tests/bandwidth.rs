//! Photon-map bandwidth under the request orders (`pm_model::bandwidth`, docs/bandwidth.md):
//! properties that hold for any frame (every order reads the same records, no order fetches
//! less than the distinct lines, a cache holding the whole image fetches each line once, the
//! hashed queues serve every request once, in FIFO order per queue, tile by tile when a tile
//! end flushes them), a
//! constructed frame where the reordering effect is provable, and a small Cornell box frame
//! whose figures are printed.
//!
//! Randomised tests print their seed; set `PM_SEED` (decimal or 0x hex) to replay one.

use glam::DVec3;
use pm_model::bandwidth::order::{
    binned_order, hashed_order, hilbert_index, hilbert_order, request_order,
    through_queues_with_policy, tiled_order, LazyQueues,
};
use pm_model::bandwidth::{
    analyse, analyse_many, analyse_with_slots, gather_trace, BandwidthError, BandwidthReport,
    CacheConfig, FgQuery, FrameLayout, HashedQueues, Order, QueueGeometry, Recorder, Sink,
    StudyOptions,
};
use pm_model::gatherer::hash::queue_of;
use pm_model::gatherer::queues::QueuePolicy;
use pm_model::num::{Fp16, PositionFrame, QDir, QPos};
use pm_model::params::FG_QUEUES;
use pm_model::photon_map::knn::{gather, gather_with, NormalCheck, Pruning, Query};
use pm_model::photon_map::trace::{trace_photons, TraceOptions};
use pm_model::photon_map::{ImageLayout, LaidOutView};
use pm_model::photon_map::{MapKind, MapView, Photon, PhotonDir, PhotonMap};
use pm_model::ray_caster::trace::{RayCaster, RayCounts, RAY_EPSILON};
use pm_model::render::fg_origin;
use pm_model::sampling::{cosine_hemisphere, seed_from_env, Domain, Stream};
use pm_model::scene;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::path::Path;

fn frame() -> PositionFrame {
    PositionFrame::fit(DVec3::splat(-1.0), DVec3::splat(1.0)).unwrap_or_else(|e| panic!("{e}"))
}

/// `n` photons uniform on the plane y = 0 of the [-1, 1]^3 frame, arriving from above.
fn floor_map(rng: &mut Pcg64, n: usize) -> Vec<u8> {
    let f = frame();
    let y0 = f.quantize(DVec3::ZERO).unwrap_or_else(|e| panic!("{e}")).y;
    let dir = PhotonDir::encode(DVec3::new(0.0, -1.0, 0.0)).unwrap_or_else(|e| panic!("{e}"));
    let photons = (0..n)
        .map(|_| {
            let pos = QPos {
                x: rng.random(),
                y: y0,
                z: rng.random(),
            };
            Photon::new(pos, [Fp16::ONE; 3], dir, None).unwrap_or_else(|e| panic!("{e}"))
        })
        .collect();
    PhotonMap::build(f, MapKind::Indirect, photons)
        .unwrap_or_else(|e| panic!("{e}"))
        .to_image()
}

fn up() -> QDir {
    QDir::encode(DVec3::Y).unwrap_or_else(|e| panic!("{e}"))
}

fn floor_point(x: f64, z: f64) -> QPos {
    frame()
        .quantize(DVec3::new(x, 0.0, z))
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A random frame of `w x h` pixels, `rays` rays per pixel, a fraction escaping, hit points
/// spatially coherent per pixel (around a point that moves with the pixel).
fn random_frame(rng: &mut Pcg64, layout: &FrameLayout, h: u32, rays: u32) -> Vec<FgQuery> {
    let mut out = Vec::new();
    for pixel in 0..layout.width * h {
        let (px, py) = (pixel % layout.width, pixel / layout.width);
        let cx = -0.9 + 1.8 * f64::from(px) / f64::from(layout.width);
        let cz = -0.9 + 1.8 * f64::from(py) / f64::from(h);
        for seq in 0..rays {
            let dir = QDir {
                theta: rng.random(),
                phi: rng.random(),
            };
            let hit = rng.random_bool(0.85).then(|| {
                let x = (cx + rng.random_range(-0.3..0.3)).clamp(-1.0, 1.0);
                let z = (cz + rng.random_range(-0.3..0.3)).clamp(-1.0, 1.0);
                (floor_point(x, z), up())
            });
            out.push(FgQuery {
                tile: layout.tile_of(pixel),
                pixel,
                seq,
                dir,
                hit,
            });
        }
    }
    // The analysis must not depend on the order the queries are given in.
    for i in (1..out.len()).rev() {
        out.swap(i, rng.random_range(0..=i));
    }
    out
}

fn layout(width: u32, tile: u32) -> FrameLayout {
    FrameLayout {
        width,
        tile_width: tile,
        tile_height: tile,
        direction_bins: 4,
    }
}

fn check_invariants(r: &BandwidthReport, queries: &[FgQuery]) {
    let hits = queries.iter().filter(|q| q.hit.is_some()).count() as u64;
    assert_eq!(r.rays, queries.len() as u64);
    assert_eq!(r.escaped, queries.len() as u64 - hits);
    assert_eq!(r.orders.len(), Order::ALL.len());
    let base = r
        .order(Order::Request)
        .unwrap_or_else(|| panic!("no request"));
    for o in &r.orders {
        assert_eq!(o.gathers, hits, "{:?}", o.order);
        assert_eq!(o.records_read, base.records_read, "{:?}", o.order);
        assert_eq!(o.bytes_requested, 16 * o.records_read);
        // 64-byte lines hold whole records: one line access per record read.
        assert_eq!(o.cache.accesses, o.records_read);
        assert_eq!(o.cache.hits + o.cache.misses, o.cache.accesses);
        assert_eq!(o.bytes_fetched, o.cache.misses * r.cache.line_bytes as u64);
        assert!(
            o.bytes_fetched >= r.compulsory_bytes,
            "{:?} fetched {} < compulsory {}",
            o.order,
            o.bytes_fetched,
            r.compulsory_bytes
        );
    }
    assert_eq!(r.queues.requests, hits);
}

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
fn hashed_queues_serve_every_request_once_fifo_per_queue_and_tile_by_tile_when_flushed() {
    let seed = seed_from_env("bandwidth_hashed_queues", 0xB4D0_0005);
    let mut rng = Pcg64::seed_from_u64(seed);
    let lay = layout(20, 5);
    let qs = random_frame(&mut rng, &lay, 10, 7);
    let binned = binned_order(&qs, lay.direction_bins);
    let rank: std::collections::HashMap<usize, usize> =
        binned.iter().enumerate().map(|(r, &i)| (i, r)).collect();
    let mut interleaved = 0;
    for slots in [1, 3, 16, 128] {
        for policy in [QueuePolicy::CHAPTER, QueuePolicy::LEGACY] {
            let (served, stats) = through_queues_with_policy(&qs, &binned, slots, policy);
            if policy == QueuePolicy::CHAPTER {
                let h = hashed_order(&qs, lay.direction_bins, slots);
                assert_eq!(
                    (&served, stats),
                    (&h.0, h.1),
                    "hashed is the chapter's policy"
                );
            }
            let mut expect: Vec<usize> = (0..qs.len()).filter(|&i| qs[i].hit.is_some()).collect();
            let mut got = served.clone();
            got.sort_unstable();
            expect.sort_unstable();
            assert_eq!(got, expect, "slots {slots}: not a permutation of the hits");
            assert_eq!(stats.requests as usize, expect.len());
            assert!(stats.max_held <= (slots * FG_QUEUES) as u64);
            // Tiles are never interleaved when a tile end flushes the queues; under the
            // chapter's policy the next tile's requests join the queues at once.
            let tiles: Vec<u32> = served.iter().map(|&i| qs[i].tile).collect();
            let in_order = tiles.windows(2).all(|w| w[0] <= w[1]);
            if policy.tile_flush {
                assert!(in_order, "slots {slots}");
            } else if !in_order {
                interleaved += 1;
            }
            // FIFO per queue over the whole frame: service follows the binned send order.
            for qi in 0..FG_QUEUES {
                let ranks: Vec<usize> = served
                    .iter()
                    .filter(|&&i| qs[i].hit.is_some_and(|(y, _)| queue_of(y) == qi))
                    .map(|i| rank[i])
                    .collect();
                assert!(ranks.windows(2).all(|w| w[0] < w[1]), "slots {slots}");
            }
        }
    }
    assert!(interleaved > 0, "the chapter's policy lets tiles mix");
    // One slot per queue: every arrival to a non-empty queue forces service.
    let mut h = HashedQueues::new(1);
    for i in 0..5 {
        h.push(i, 7);
    }
    assert_eq!(h.served(), &[0, 1, 2, 3]);
    assert_eq!(h.stats().full_arrivals, 4);
}

#[test]
fn small_queues_change_the_hashed_order_but_not_the_records() {
    let mut rng = Pcg64::seed_from_u64(seed_from_env("bandwidth_small_queues", 0xB4D0_0006));
    let img = floor_map(&mut rng, 2000);
    let map = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
    let lay = layout(8, 8);
    let qs = random_frame(&mut rng, &lay, 8, 8);
    let a = analyse_with_slots(&qs, &map, 20, 0.1, CacheConfig::default(), lay, 2)
        .unwrap_or_else(|e| panic!("{e}"));
    let b = analyse_with_slots(&qs, &map, 20, 0.1, CacheConfig::default(), lay, 128)
        .unwrap_or_else(|e| panic!("{e}"));
    check_invariants(&a, &qs);
    check_invariants(&b, &qs);
    assert!(a.queues.full_arrivals > b.queues.full_arrivals);
    assert_eq!(
        b.queues.full_arrivals, 0,
        "an 8x8 tile of 8 rays fits 17 x 128 slots"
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

/// A small Cornell box frame: photons traced for the real scene, one eye ray through each
/// pixel centre, `n_fg` cosine-distributed final-gather rays from each diffuse hit, traced by
/// the ray caster as the render does (origin one step off the surface, quantised into the
/// packets' formats).
fn cornell_frame(size: u32, photons: u64, n_fg: u32) -> (Vec<u8>, Vec<FgQuery>, FrameLayout, f64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell_box.toml");
    let mut s = scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    s.set_image_size(size, size);
    let mut opts = TraceOptions::from_run(s.run());
    opts.global_photons = photons;
    let traced = trace_photons(&s, &opts).unwrap_or_else(|e| panic!("{e}"));
    let img = traced.global.to_image();
    let bvh = s.bvh();
    let rc = RayCaster::new(&s, &bvh);
    let f = s.position_frame();
    let run = s.run();
    let lay = FrameLayout {
        width: size,
        tile_width: run.tile_width,
        tile_height: run.tile_height,
        direction_bins: run.direction_bins,
    };
    let mut counts = RayCounts::default();
    let mut qs = Vec::new();
    let t_min = 4.0 * f.step() + RAY_EPSILON;
    for pixel in 0..size * size {
        let (i, j) = (pixel % size, pixel / size);
        let mut rng = Stream::new(run.render_seed, Domain::Pixel, u64::from(pixel));
        let e = rc.eye(
            f64::from(i) + 0.5,
            f64::from(j) + 0.5,
            1,
            &mut rng,
            &mut counts,
        );
        let Some(hit) = e.hit else { continue };
        let origin = fg_origin(&f, hit.x, hit.n);
        for seq in 0..n_fg {
            let d = cosine_hemisphere(hit.n, rng.next_2d());
            let fg = rc.final_gather(origin, d, t_min, &mut rng, &mut counts);
            let enc = |v| QDir::encode(v).unwrap_or_else(|e| panic!("{e}"));
            qs.push(FgQuery {
                tile: lay.tile_of(pixel),
                pixel,
                seq,
                dir: enc(d),
                hit: fg
                    .hit
                    .map(|y| (f.quantize(y.x).unwrap_or_else(|e| panic!("{e}")), enc(y.n))),
            });
        }
    }
    (img, qs, lay, run.max_radius)
}

#[test]
fn cornell_box_frame_figures() {
    let (img, qs, lay, radius) = cornell_frame(32, 4000, 8);
    let map = MapView::parse(&img).unwrap_or_else(|e| panic!("{e}"));
    // The 16 KiB cache the study was first measured with (docs/bandwidth.md); the gatherer's
    // default is now 64 KiB (issue 10), measured below.
    let small = CacheConfig {
        bytes: 16 * 1024,
        line_bytes: 64,
        ways: 4,
    };
    let r = analyse(&qs, &map, 50, radius, small, lay).unwrap_or_else(|e| panic!("{e}"));
    check_invariants(&r, &qs);
    assert!(r.rays > 0 && r.escaped < r.rays);
    // The default cache (64 KiB, 64-byte lines, 4 ways), every order exactly as measured.
    let d = analyse(&qs, &map, 50, radius, CacheConfig::default(), lay)
        .unwrap_or_else(|e| panic!("{e}"));
    check_invariants(&d, &qs);
    let got: Vec<u64> = d.orders.iter().map(|o| o.bytes_fetched).collect();
    let order: Vec<Order> = d.orders.iter().map(|o| o.order).collect();
    assert_eq!(
        order,
        [
            Order::Request,
            Order::Tiled,
            Order::Binned,
            Order::Hashed,
            Order::TiledHashed,
            Order::Hilbert
        ]
    );
    assert_eq!(
        got,
        [2_501_184, 2_216_384, 1_625_408, 2_328_704, 2_275_968, 187_328],
        "64 KiB cache"
    );
    // The chapter's point: direction binning makes the gathers share cache lines (0.711 of the
    // request order's bytes, docs/bandwidth.md). Deterministic (the scene's fixed seeds, the
    // cache's fixed policy): the bytes of every order are asserted exactly.
    let fetched = |o| r.order(o).map_or(0, |x| x.bytes_fetched);
    let want = [
        (Order::Request, 6_120_832u64),
        (Order::Tiled, 6_110_912),
        (Order::Binned, 4_354_816),
        // The hashed orders under the chapter's queue policy (issue 10: one job at a time, no
        // flush at tile ends); under the legacy policy they were 6 110 912 and 6 237 120.
        (Order::Hashed, 6_228_928),
        (Order::TiledHashed, 6_308_864),
        // The bound (issue 11): the whole frame in Hilbert order of the hit points, 14.4 x
        // fewer bytes than request order with the same 16 KiB cache.
        (Order::Hilbert, 426_496),
    ];
    let got: Vec<(Order, u64)> = want.iter().map(|&(o, _)| (o, fetched(o))).collect();
    assert_eq!(got, want, "bytes fetched per order");
    // Binned / request = 4 354 816 / 6 120 832 = 0.7115 exactly as measured.
    assert_eq!(
        r.order(Order::Binned).map(|o| o.fetched_vs_request),
        Some(4_354_816.0 / 6_120_832.0)
    );
    // The blocked layout moves only addresses: the same gathers and records, other lines.
    let sinks = [
        Sink {
            layout: ImageLayout::Heap,
            cache: small,
        },
        Sink {
            layout: ImageLayout::blocked_for_line(64),
            cache: small,
        },
    ];
    let both = analyse_many(
        &qs,
        &map,
        50,
        radius,
        lay,
        &StudyOptions::default(),
        &sinks,
        &|_| {},
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let heap_bytes: Vec<u64> = both[0].orders.iter().map(|o| o.bytes_fetched).collect();
    assert_eq!(
        heap_bytes,
        r.orders.iter().map(|o| o.bytes_fetched).collect::<Vec<_>>()
    );
    check_invariants(&both[1], &qs);
    // Measured, deterministic: the blocked image's holes (a 4-slot block holds 3 nodes, the
    // last block level one node per block) cost lines: 2.5 x the heap's compulsory bytes,
    // and more in every order (docs/bandwidth.md).
    assert_eq!(
        (both[1].compulsory_bytes, r.compulsory_bytes),
        (349_376, 138_624)
    );
    let blocked = |o| both[1].order(o).map_or(0, |x| x.bytes_fetched);
    assert_eq!(
        (blocked(Order::Request), blocked(Order::Hilbert)),
        (7_805_952, 744_192)
    );
    println!(
        "  blocked:2: compulsory {} B (heap {} B); {}",
        both[1].compulsory_bytes,
        r.compulsory_bytes,
        both[1]
            .orders
            .iter()
            .map(|o| format!("{} {} B", o.order.name(), o.bytes_fetched))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "Cornell box 32x32, N_FG 8, {} photons ({} KiB image), k 50, cache {} KiB / {} B lines / {} ways: {} rays, {} escaped, {} distinct lines",
        r.map_photons,
        r.image_bytes / 1024,
        r.cache.bytes / 1024,
        r.cache.line_bytes,
        r.cache.ways,
        r.rays,
        r.escaped,
        r.distinct_lines
    );
    for o in &r.orders {
        println!(
            "  {:>8}: {} gathers, {} records, {:.3} hit rate, {} B fetched ({:.0} B/gather), x{:.3} of request",
            o.order.name(),
            o.gathers,
            o.records_read,
            o.hit_rate,
            o.bytes_fetched,
            o.bytes_fetched_per_gather,
            o.fetched_vs_request
        );
    }
}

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
fn lazy_queues_serve_as_the_gatherers_queues_for_its_geometry() {
    let mut rng = Pcg64::seed_from_u64(seed_from_env("bandwidth_lazy_queues", 0xB4D0_0009));
    let lay = layout(24, 6);
    let qs = random_frame(&mut rng, &lay, 12, 9);
    let binned = binned_order(&qs, lay.direction_bins);
    for slots in [1, 4, 32, 128] {
        let want = pm_model::bandwidth::order::through_queues(&qs, &binned, slots);
        let mut lq = LazyQueues::new(FG_QUEUES, slots);
        let g = QueueGeometry {
            slots,
            ..QueueGeometry::default()
        };
        for &i in &binned {
            if let Some((y, _)) = qs[i].hit {
                assert_eq!(g.queue_of(y), queue_of(y));
                lq.push(i, g.queue_of(y));
            }
        }
        assert_eq!(lq.finish(), want, "slots {slots}");
    }
    // Other geometries are a permutation of the hits too.
    let g = QueueGeometry {
        count: 5,
        slots: 3,
        hash_shift: 9,
    };
    let (mut served, stats) = pm_model::bandwidth::order::through_queues_geometry(&qs, &binned, &g);
    assert!(stats.full_arrivals > 0);
    served.sort_unstable();
    let hits: Vec<usize> = (0..qs.len()).filter(|&i| qs[i].hit.is_some()).collect();
    assert_eq!(served, hits);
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
