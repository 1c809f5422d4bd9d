//! The hashed queues serve every request once, in FIFO order per queue and tile by tile when
//! flushed; small queues change only the order; the lazy queues are the gatherer's for its
//! geometry. Partners: `main.rs` (the shared frames), `pm_model::bandwidth::order`,
//! `pm_model::gatherer::queues`.

use super::{check_invariants, floor_map, layout, random_frame};
use pm_model::bandwidth::order::{
    binned_order, hashed_order, through_queues_with_policy, LazyQueues,
};
use pm_model::bandwidth::{analyse_with_slots, CacheConfig, HashedQueues, QueueGeometry};
use pm_model::gatherer::hash::queue_of;
use pm_model::gatherer::queues::QueuePolicy;
use pm_model::params::FG_QUEUES;
use pm_model::photon_map::MapView;
use pm_model::sampling::seed_from_env;
use rand::SeedableRng;
use rand_pcg::Pcg64;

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
