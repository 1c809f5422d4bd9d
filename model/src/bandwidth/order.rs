//! The orders in which one frame's final-gather requests reach the photon gatherer (seed
//! sections 7.3.3 and 7.3.4): as the pixels are scanned (`request`), tile by tile (`tiled`),
//! tile by tile in direction-binned passes (`binned`, [`crate::controller::reorder`]), and the
//! binned stream reordered again by the gatherer's hashed queues (`hashed`, [`HashedQueues`]).
//! docs/bandwidth.md defines them.

use super::{BandwidthError, FgQuery, FrameLayout};
use crate::controller::reorder::send_order;
use crate::gatherer::hash::queue_of;
use crate::gatherer::queues::{HashedQueues, QueuePolicy, QueueStats};
use crate::params::CIS_QUEUE_SLOTS;
use crate::scene::Reorder;
use serde::Serialize;

/// A request order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Order {
    /// Scanline pixel order over the whole frame, a pixel's rays in `seq` order; no tiles.
    Request,
    /// Tile by tile (tile index order), scanline pixel order within a tile, `seq` order.
    Tiled,
    /// Tile by tile; within a tile the controller's direction-binned send order over the
    /// tile's rays stored in tiled order.
    Binned,
    /// The binned stream through the gatherer's hashed queues (the served order).
    Hashed,
    /// The tiled stream (no direction binning) through the hashed queues: the queues' effect
    /// alone.
    TiledHashed,
}

impl Order {
    pub const ALL: [Order; 5] = [
        Order::Request,
        Order::Tiled,
        Order::Binned,
        Order::Hashed,
        Order::TiledHashed,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Order::Request => "request",
            Order::Tiled => "tiled",
            Order::Binned => "binned",
            Order::Hashed => "hashed",
            Order::TiledHashed => "tiled_hashed",
        }
    }
}

/// Checks every query's tile and pixel against the frame layout.
pub fn check_layout(queries: &[FgQuery], layout: &FrameLayout) -> Result<(), BandwidthError> {
    layout.validate()?;
    for (i, q) in queries.iter().enumerate() {
        let t = layout.tile_of(q.pixel);
        if t != q.tile {
            return Err(BandwidthError::Tile {
                query: i,
                pixel: q.pixel,
                tile: q.tile,
                expected: t,
            });
        }
    }
    Ok(())
}

/// Indices of `queries` sorted by `key`, ties by index (stable).
fn sorted_by<K: Ord>(queries: &[FgQuery], key: impl Fn(&FgQuery) -> K) -> Vec<usize> {
    let mut o: Vec<usize> = (0..queries.len()).collect();
    o.sort_by_key(|&i| key(&queries[i]));
    o
}

/// `request`: by `(pixel, seq)`.
pub fn request_order(queries: &[FgQuery]) -> Vec<usize> {
    sorted_by(queries, |q| (q.pixel, q.seq))
}

/// `tiled`: by `(tile, pixel, seq)`.
pub fn tiled_order(queries: &[FgQuery]) -> Vec<usize> {
    sorted_by(queries, |q| (q.tile, q.pixel, q.seq))
}

/// `binned`: the tiled order, each tile's run of rays (the controller's store) permuted by
/// `send_order(.., Reorder::Binned, direction_bins)`.
pub fn binned_order(queries: &[FgQuery], direction_bins: u32) -> Vec<usize> {
    let tiled = tiled_order(queries);
    let mut out = Vec::with_capacity(tiled.len());
    for run in tiled.chunk_by(|&a, &b| queries[a].tile == queries[b].tile) {
        let dirs: Vec<_> = run.iter().map(|&i| queries[i].dir).collect();
        out.extend(
            send_order(&dirs, Reorder::Binned, direction_bins)
                .into_iter()
                .map(|j| run[j]),
        );
    }
    out
}

/// `hashed`: the gathers of the binned stream (escaped rays do not enter the gatherer's queues)
/// through [`HashedQueues`] with `slots` slots under the chapter's policy (served lazily; tile
/// ends leave the queues alone, as in `pm_pg_queues`).
pub fn hashed_order(
    queries: &[FgQuery],
    direction_bins: u32,
    slots: usize,
) -> (Vec<usize>, QueueStats) {
    through_queues(queries, &binned_order(queries, direction_bins), slots)
}

/// The gathers of `stream` (indices into `queries`, tile by tile) through [`HashedQueues`]
/// with `slots` slots, a tile end between tiles (`tiled_hashed` passes the tiled order).
pub fn through_queues(
    queries: &[FgQuery],
    stream: &[usize],
    slots: usize,
) -> (Vec<usize>, QueueStats) {
    through_queues_with_policy(queries, stream, slots, QueuePolicy::CHAPTER)
}

/// [`through_queues`] under `policy` (`QueuePolicy::LEGACY` drains the queues at every tile
/// end, as the gatherer did before issue 10).
pub fn through_queues_with_policy(
    queries: &[FgQuery],
    stream: &[usize],
    slots: usize,
    policy: QueuePolicy,
) -> (Vec<usize>, QueueStats) {
    let mut hq = HashedQueues::with_policy(slots, CIS_QUEUE_SLOTS, policy);
    let mut tile = None;
    for &i in stream {
        let q = &queries[i];
        if tile.is_some_and(|t| t != q.tile) {
            hq.tile_end();
        }
        tile = Some(q.tile);
        if let Some((y, _)) = q.hit {
            hq.push(i, queue_of(y));
        }
    }
    hq.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::num::{QDir, QPos};

    fn q(tile: u32, pixel: u32, seq: u32, theta: u16, hit: bool) -> FgQuery {
        FgQuery {
            tile,
            pixel,
            seq,
            dir: QDir { theta, phi: 0 },
            hit: hit.then_some((QPos::default(), QDir::default())),
        }
    }

    #[test]
    fn request_tiled_and_binned_orders() {
        // 4 x 1 image, tiles 2 x 1: pixels 0, 1 in tile 0, pixels 2, 3 in tile 1; queries
        // given in a scrambled order.
        let qs = vec![
            q(1, 2, 0, 0xF000, true), // 0
            q(0, 1, 1, 0x0000, true), // 1
            q(0, 0, 0, 0xF000, true), // 2
            q(1, 3, 0, 0x0000, true), // 3
            q(0, 1, 0, 0xF000, true), // 4
            q(0, 0, 1, 0x0000, true), // 5
        ];
        assert_eq!(request_order(&qs), vec![2, 5, 4, 1, 0, 3]);
        assert_eq!(tiled_order(&qs), vec![2, 5, 4, 1, 0, 3]);
        // 2 bins per axis: theta 0 is bin 0, theta 0xF000 bin 2; stable within a bin.
        assert_eq!(binned_order(&qs, 2), vec![5, 1, 2, 4, 3, 0]);
        // 4 x 2 image with 2 x 2 tiles: request (scanline) and tiled orders differ.
        let qs = vec![
            q(0, 0, 0, 0, true),
            q(1, 2, 0, 0, true),
            q(0, 4, 0, 0, true),
        ];
        assert_eq!(request_order(&qs), vec![0, 1, 2]);
        assert_eq!(tiled_order(&qs), vec![0, 2, 1]);
    }

    #[test]
    fn escaped_rays_are_not_queued_and_tiles_are_drained() {
        let qs = vec![
            q(0, 0, 0, 0, true),
            q(0, 0, 1, 0, false),
            q(1, 1, 0, 0, true),
        ];
        let (served, s) = hashed_order(&qs, 8, 128);
        assert_eq!(served, vec![0, 2]);
        assert_eq!(s.requests, 2);
    }
}
