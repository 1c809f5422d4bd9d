//! The orders in which one frame's final-gather requests reach the photon gatherer (seed
//! sections 7.3.3 and 7.3.4): as the pixels are scanned (`request`), tile by tile (`tiled`),
//! tile by tile in direction-binned passes (`binned`, [`crate::controller::reorder`]), and the
//! binned stream reordered again by the gatherer's hashed queues (`hashed`, [`HashedQueues`]).
//! docs/bandwidth.md defines them.

use super::{BandwidthError, FgQuery, FrameLayout};
use crate::controller::reorder::send_order;
use crate::gatherer::hash::queue_of;
use crate::params::FG_QUEUES;
use crate::scene::Reorder;
use serde::Serialize;
use std::collections::VecDeque;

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

/// What the hashed queues did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct QueueStats {
    /// Requests pushed (= served).
    pub requests: u64,
    /// Times the selector chose a queue to drain.
    pub selections: u64,
    /// Arrivals that found their queue full and made the selector serve first.
    pub full_arrivals: u64,
    /// Largest number of requests held in all queues at once.
    pub max_held: u64,
}

/// An untimed functional model of the gatherer's `FG_QUEUES` hashed final-gather queues of
/// `slots` slots each (docs/bandwidth.md, "Hashed queues"). Serving is lazy, the largest
/// reordering window the queues allow:
///
/// 1. a request goes to the tail of its queue ([`queue_of`] of its hit point `y`);
/// 2. if that queue is full, the selector serves first, until the queue has room: it drains the
///    selected queue until empty; when there is none (or it is empty), it selects the fullest
///    queue (ties to the lowest index) and drains that;
/// 3. at the end of a tile every queue is drained the same way (fullest first), so no request
///    waits across tiles.
///
/// The served order is the gather order.
#[derive(Clone, Debug)]
pub struct HashedQueues {
    slots: usize,
    queues: Vec<VecDeque<usize>>,
    selected: Option<usize>,
    held: usize,
    served: Vec<usize>,
    stats: QueueStats,
}

impl HashedQueues {
    /// `FG_QUEUES` empty queues of `slots` slots (at least 1).
    pub fn new(slots: usize) -> Self {
        HashedQueues {
            slots: slots.max(1),
            queues: vec![VecDeque::new(); FG_QUEUES],
            selected: None,
            held: 0,
            served: Vec::new(),
            stats: QueueStats::default(),
        }
    }

    /// Select the fullest queue (ties to the lowest index); `None` if all are empty.
    fn select(&mut self) -> Option<usize> {
        let (best, len) = self
            .queues
            .iter()
            .enumerate()
            .map(|(i, q)| (i, q.len()))
            .fold((0, 0), |b, c| if c.1 > b.1 { c } else { b });
        if len == 0 {
            self.selected = None;
            return None;
        }
        self.stats.selections += 1;
        self.selected = Some(best);
        Some(best)
    }

    /// Drain the selected queue (selecting one if needed) until empty. False if all are empty.
    fn serve(&mut self) -> bool {
        let q = match self.selected {
            Some(q) if !self.queues[q].is_empty() => q,
            _ => match self.select() {
                Some(q) => q,
                None => return false,
            },
        };
        while let Some(r) = self.queues[q].pop_front() {
            self.served.push(r);
            self.held -= 1;
        }
        true
    }

    /// Push request `request` (an opaque id) into queue `queue` (`< FG_QUEUES`).
    pub fn push(&mut self, request: usize, queue: usize) {
        let queue = queue % FG_QUEUES;
        if self.queues[queue].len() >= self.slots {
            self.stats.full_arrivals += 1;
            while self.queues[queue].len() >= self.slots {
                self.serve();
            }
        }
        self.queues[queue].push_back(request);
        self.held += 1;
        self.stats.requests += 1;
        self.stats.max_held = self.stats.max_held.max(self.held as u64);
    }

    /// End of a tile: drain every queue.
    pub fn drain_all(&mut self) {
        while self.serve() {}
        self.selected = None;
    }

    /// Requests held now.
    pub fn held(&self) -> usize {
        self.held
    }

    /// The served requests so far, in service order.
    pub fn served(&self) -> &[usize] {
        &self.served
    }

    pub fn stats(&self) -> QueueStats {
        self.stats
    }

    /// The served order and the statistics.
    pub fn finish(mut self) -> (Vec<usize>, QueueStats) {
        self.drain_all();
        (self.served, self.stats)
    }
}

/// `hashed`: the gathers of the binned stream (escaped rays do not enter the gatherer's queues)
/// through [`HashedQueues`] with `slots` slots, drained at every tile end.
pub fn hashed_order(
    queries: &[FgQuery],
    direction_bins: u32,
    slots: usize,
) -> (Vec<usize>, QueueStats) {
    through_queues(queries, &binned_order(queries, direction_bins), slots)
}

/// The gathers of `stream` (indices into `queries`, tile by tile) through [`HashedQueues`]
/// with `slots` slots, drained at every tile end (`tiled_hashed` passes the tiled order).
pub fn through_queues(
    queries: &[FgQuery],
    stream: &[usize],
    slots: usize,
) -> (Vec<usize>, QueueStats) {
    let mut hq = HashedQueues::new(slots);
    let mut tile = None;
    for &i in stream {
        let q = &queries[i];
        if tile.is_some_and(|t| t != q.tile) {
            hq.drain_all();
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
    fn lazy_queues_drain_the_selected_queue_then_the_fullest() {
        let mut h = HashedQueues::new(2);
        h.push(10, 3);
        h.push(11, 5);
        h.push(12, 5);
        h.push(13, 3);
        assert!(h.served().is_empty());
        // Queue 5 is full: the fullest (3 and 5 tie at 2: lowest index 3) is drained first,
        // which leaves 5 full; then 5 is drained.
        h.push(14, 5);
        assert_eq!(h.served(), &[10, 13, 11, 12]);
        assert_eq!(h.held(), 1);
        h.push(15, 1);
        let (served, s) = h.finish();
        assert_eq!(served, vec![10, 13, 11, 12, 14, 15]);
        assert_eq!(s.requests, 6);
        assert_eq!(s.full_arrivals, 1);
        assert_eq!(s.max_held, 4);
        // Selections: 3, 5; at the end 5 is still selected (holding 14), then 1.
        assert_eq!(s.selections, 3);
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
