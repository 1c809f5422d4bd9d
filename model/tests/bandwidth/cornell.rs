//! A small Cornell box frame (photons traced for the real scene, final-gather rays traced by
//! the ray caster as the render does) and its bandwidth figures, printed. Partners: `main.rs`
//! (the invariants), docs/bandwidth.md (the figures).

use super::check_invariants;
use pm_model::bandwidth::{
    analyse, analyse_many, CacheConfig, FgQuery, FrameLayout, Order, Sink, StudyOptions,
};
use pm_model::num::QDir;
use pm_model::photon_map::trace::{trace_photons, TraceOptions};
use pm_model::photon_map::{ImageLayout, MapView};
use pm_model::ray_caster::trace::{RayCaster, RayCounts, RAY_EPSILON};
use pm_model::render::fg_origin;
use pm_model::sampling::{cosine_hemisphere, Domain, Stream};
use pm_model::scene;
use std::path::Path;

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
            Order::Hilbert,
            Order::HilbertWindow,
            Order::HilbertBuckets
        ]
    );
    assert_eq!(
        got,
        [2_501_184, 2_216_384, 1_625_408, 2_328_704, 2_275_968, 187_328, 308_672, 308_352],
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
        // The queues' 17 x 128 slots sorting the binned stream's hit points in Hilbert order
        // instead of hashing them (issue 11's windowed bound).
        (Order::HilbertWindow, 619_776),
        // The same storage as linked-list buckets of hash cells visited along the curve.
        (Order::HilbertBuckets, 622_656),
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
