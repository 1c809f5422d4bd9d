//! Photon-map bandwidth under the request orders (`pm_model::bandwidth`, docs/bandwidth.md):
//! properties that hold for any frame (every order reads the same records, no order fetches
//! less than the distinct lines, a cache holding the whole image fetches each line once, the
//! hashed queues serve every request once, in FIFO order per queue, tile by tile when a tile
//! end flushes them), a
//! constructed frame where the reordering effect is provable, and a small Cornell box frame
//! whose figures are printed.
//!
//! Randomised tests print their seed; set `PM_SEED` (decimal or 0x hex) to replay one.
//!
//! Split by concept: this file (the shared frames, maps and invariants), `orders.rs` (the
//! request orders and the analysis' inputs), `queues.rs` (the hashed and lazy queues),
//! `cornell.rs` (the Cornell box frame's figures) and `search.rs` (image layouts and the
//! best-first search against a brute force).

mod cornell;
mod orders;
mod queues;
mod search;

use glam::DVec3;
use pm_model::bandwidth::{BandwidthReport, FgQuery, FrameLayout, Order};
use pm_model::num::{Fp16, PositionFrame, QDir, QPos};
use pm_model::photon_map::{MapKind, Photon, PhotonDir, PhotonMap};
use rand::Rng;
use rand_pcg::Pcg64;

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
