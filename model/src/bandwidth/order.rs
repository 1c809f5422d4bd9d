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
    /// The bound (issue 11): every gather of the frame sorted by the 3-D Hilbert index of its
    /// hit point ([`hilbert_index`]), unbounded reordering storage.
    Hilbert,
    /// What the queues' storage could buy by sorting instead of hashing: the binned stream's
    /// gathers through a reorder buffer of as many requests as the queues hold (count x slots)
    /// that sweeps the Hilbert curve ([`hilbert_window_order`]).
    HilbertWindow,
    /// The same buffer as the hardware could hold it: linked-list buckets, one per hash cell,
    /// visited in Hilbert order of the cells, FIFO within a bucket
    /// ([`hilbert_buckets_order`]).
    HilbertBuckets,
}

impl Order {
    pub const ALL: [Order; 8] = [
        Order::Request,
        Order::Tiled,
        Order::Binned,
        Order::Hashed,
        Order::TiledHashed,
        Order::Hilbert,
        Order::HilbertWindow,
        Order::HilbertBuckets,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Order::Request => "request",
            Order::Tiled => "tiled",
            Order::Binned => "binned",
            Order::Hashed => "hashed",
            Order::TiledHashed => "tiled_hashed",
            Order::Hilbert => "hilbert",
            Order::HilbertWindow => "hilbert_window",
            Order::HilbertBuckets => "hilbert_buckets",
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

/// The index of `(x, y, z)` (16 bits each) along the 3-D Hilbert curve of order 16 (48 bits;
/// Skilling's transpose algorithm, "Programming the Hilbert curve", AIP Conf. Proc. 707, 2004):
/// points adjacent along the curve are adjacent in space.
pub fn hilbert_index(p: [u16; 3]) -> u64 {
    const BITS: u32 = 16;
    let mut x = [u32::from(p[0]), u32::from(p[1]), u32::from(p[2])];
    // Inverse undo of excess work.
    let m = 1u32 << (BITS - 1);
    let mut q = m;
    while q > 1 {
        let pm = q - 1;
        for i in 0..3 {
            if x[i] & q != 0 {
                x[0] ^= pm;
            } else {
                let t = (x[0] ^ x[i]) & pm;
                x[0] ^= t;
                x[i] ^= t;
            }
        }
        q >>= 1;
    }
    // Gray encode.
    for i in 1..3 {
        x[i] ^= x[i - 1];
    }
    let mut t = 0;
    let mut q = m;
    while q > 1 {
        if x[2] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    for v in &mut x {
        *v ^= t;
    }
    // Interleave the transposed bits, most significant first, axis 0 first.
    let mut h = 0u64;
    for b in (0..BITS).rev() {
        for v in &x {
            h = (h << 1) | u64::from((v >> b) & 1);
        }
    }
    h
}

/// `hilbert`: the rays that hit by `(hilbert_index(y), pixel, seq)`, then the escaped ones by
/// `(pixel, seq)` (they cause no access).
pub fn hilbert_order(queries: &[FgQuery]) -> Vec<usize> {
    sorted_by(queries, |q| match q.hit {
        Some((y, _)) => (0u8, hilbert_index([y.x, y.y, y.z]), q.pixel, q.seq),
        None => (1, 0, q.pixel, q.seq),
    })
}

/// `hilbert_window`: the gathers of `stream` (escaped rays dropped, as the queues drop them)
/// through a reorder buffer of `window` gathers that, whenever it is full (and at the end of
/// the frame), emits the held gather next along the Hilbert curve from the last one emitted
/// (ties in stream order), wrapping to the curve's start: an elevator sweeping the curve. With
/// the queues' 17 x 128 it says what their storage could buy by sorting the hit points instead
/// of hashing them into FIFOs. Not a proof about every policy of that storage; it beat
/// fill-sort-drain windows of the same size in every case measured (docs/bandwidth.md).
pub fn hilbert_window_order(queries: &[FgQuery], stream: &[usize], window: usize) -> Vec<usize> {
    use std::collections::BTreeSet;
    let window = window.max(1);
    let mut held: BTreeSet<(u64, usize, usize)> = BTreeSet::new();
    let mut out = Vec::with_capacity(stream.len());
    let mut at = (0u64, 0usize, 0usize);
    let mut emit = |held: &mut BTreeSet<(u64, usize, usize)>, at: &mut (u64, usize, usize)| {
        let next = held
            .range(*at..)
            .next()
            .or_else(|| held.iter().next())
            .copied();
        if let Some(e) = next {
            held.remove(&e);
            out.push(e.2);
            *at = e;
        }
    };
    for (place, &i) in stream.iter().enumerate() {
        if let Some((y, _)) = queries[i].hit {
            if held.len() == window {
                emit(&mut held, &mut at);
            }
            held.insert((hilbert_index([y.x, y.y, y.z]), place, i));
        }
    }
    while !held.is_empty() {
        emit(&mut held, &mut at);
    }
    out
}

/// `hilbert_buckets`: [`hilbert_window_order`]'s buffer of `window` gathers as hardware could
/// keep it: one bucket per hash cell of `2^cell_shift` position steps per axis (a linked list
/// in one request SRAM; a cell is a run of the Hilbert curve, `hilbert_index >> 3 cell_shift`),
/// FIFO within a bucket. Whenever the buffer is full (and at the end) it emits the head of the
/// current bucket; an empty bucket passes the turn to the next non-empty bucket along the
/// curve, wrapping (a find-first-set over the buckets' occupancy bits).
pub fn hilbert_buckets_order(
    queries: &[FgQuery],
    stream: &[usize],
    window: usize,
    cell_shift: u32,
) -> Vec<usize> {
    use std::collections::{BTreeMap, VecDeque};
    let window = window.max(1);
    let shift = 3 * cell_shift.min(16);
    let mut buckets: BTreeMap<u64, VecDeque<usize>> = BTreeMap::new();
    let (mut held, mut at) = (0usize, 0u64);
    let mut out = Vec::with_capacity(stream.len());
    let mut emit = |buckets: &mut BTreeMap<u64, VecDeque<usize>>, at: &mut u64| {
        let key = buckets
            .range(*at..)
            .next()
            .or_else(|| buckets.iter().next())
            .map(|(&k, _)| k);
        if let Some(k) = key {
            *at = k;
            if let Some(b) = buckets.get_mut(&k) {
                out.extend(b.pop_front());
                if b.is_empty() {
                    buckets.remove(&k);
                }
            }
        }
    };
    for &i in stream {
        if let Some((y, _)) = queries[i].hit {
            if held == window {
                emit(&mut buckets, &mut at);
                held -= 1;
            }
            let cell = hilbert_index([y.x, y.y, y.z])
                .checked_shr(shift)
                .unwrap_or(0);
            buckets.entry(cell).or_default().push_back(i);
            held += 1;
        }
    }
    while !buckets.is_empty() {
        emit(&mut buckets, &mut at);
    }
    out
}

/// The hashed queues' geometry in the study: `count` final-gather queues of `slots` slots,
/// a request's queue `(c(x) + 3 c(y) + 9 c(z)) mod count` with `c(v) = v >> hash_shift` (the
/// gatherer's `hash::queue_of` for 17 queues and `HASH_SHIFT`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
pub struct QueueGeometry {
    pub count: usize,
    pub slots: usize,
    pub hash_shift: u32,
}

impl Default for QueueGeometry {
    /// The chapter's 17 x 128 and the gatherer's `HASH_SHIFT`.
    fn default() -> Self {
        QueueGeometry {
            count: crate::params::FG_QUEUES,
            slots: crate::params::QUEUE_SLOTS,
            hash_shift: crate::params::HASH_SHIFT,
        }
    }
}

impl QueueGeometry {
    /// The gatherer's own geometry (then [`HashedQueues`] itself serves).
    pub fn is_gatherers(&self) -> bool {
        self.count == crate::params::FG_QUEUES && self.hash_shift == crate::params::HASH_SHIFT
    }

    /// The queue of hit point `y`.
    pub fn queue_of(&self, y: crate::num::QPos) -> usize {
        let c = |v: u16| u64::from(v) >> self.hash_shift.min(16);
        ((c(y.x) + 3 * c(y.y) + 9 * c(y.z)) % self.count.max(1) as u64) as usize
    }
}

/// [`HashedQueues`]' lazy use under the chapter's policy, final-gather queues only, for any
/// [`QueueGeometry`] (the gatherer's has 17 queues wired in): the same selection (fullest
/// queue, ties to the lowest index, chosen as soon as the selected queue is empty), one job at
/// a time when an arrival finds its queue full, tile ends ignored. Tested to serve exactly as
/// [`HashedQueues`] for 17 queues.
pub struct LazyQueues {
    slots: usize,
    queues: Vec<std::collections::VecDeque<usize>>,
    selected: Option<usize>,
    held: usize,
    served: Vec<usize>,
    stats: QueueStats,
}

impl LazyQueues {
    pub fn new(count: usize, slots: usize) -> Self {
        LazyQueues {
            slots: slots.max(1),
            queues: vec![std::collections::VecDeque::new(); count.max(1)],
            selected: None,
            held: 0,
            served: Vec::new(),
            stats: QueueStats::default(),
        }
    }

    fn settle(&mut self) {
        if self.selected.is_some_and(|q| !self.queues[q].is_empty()) {
            return;
        }
        let mut best: Option<usize> = None;
        for (q, v) in self.queues.iter().enumerate() {
            if !v.is_empty() && best.is_none_or(|b| v.len() > self.queues[b].len()) {
                best = Some(q);
            }
        }
        self.selected = best;
        if let Some(b) = best {
            self.stats.selections += 1;
            let n = self.queues[b].len();
            if self.queues.iter().filter(|v| v.len() == n).count() > 1 {
                self.stats.tied_selections += 1;
            }
        }
    }

    fn serve_next(&mut self) -> bool {
        self.settle();
        let r = self.selected.and_then(|q| self.queues[q].pop_front());
        if let Some(r) = r {
            self.held -= 1;
            self.served.push(r);
        }
        self.settle();
        r.is_some()
    }

    pub fn push(&mut self, request: usize, queue: usize) {
        let queue = queue % self.queues.len();
        if self.queues[queue].len() >= self.slots {
            self.stats.full_arrivals += 1;
            while self.queues[queue].len() >= self.slots {
                self.serve_next();
            }
        }
        self.queues[queue].push_back(request);
        self.held += 1;
        self.stats.requests += 1;
        self.stats.max_held = self.stats.max_held.max(self.held as u64);
        self.settle();
    }

    pub fn finish(mut self) -> (Vec<usize>, QueueStats) {
        while self.serve_next() {}
        (self.served, self.stats)
    }
}

/// The gathers of `stream` through queues of geometry `g` under the chapter's policy: the
/// gatherer's [`HashedQueues`] for its own geometry, [`LazyQueues`] otherwise.
pub fn through_queues_geometry(
    queries: &[FgQuery],
    stream: &[usize],
    g: &QueueGeometry,
) -> (Vec<usize>, QueueStats) {
    if g.is_gatherers() {
        return through_queues(queries, stream, g.slots);
    }
    let mut lq = LazyQueues::new(g.count, g.slots);
    for &i in stream {
        if let Some((y, _)) = queries[i].hit {
            lq.push(i, g.queue_of(y));
        }
    }
    lq.finish()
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
    fn hilbert_index_is_a_bijection_of_unit_steps() {
        // Order 16 restricted to the 8 x 8 x 8 corner cube: consecutive indices 0..512 are
        // points one unit step apart (the curve fills sub-cubes one after another).
        let mut pts: Vec<(u64, [u16; 3])> = Vec::new();
        for x in 0..8u16 {
            for y in 0..8u16 {
                for z in 0..8u16 {
                    pts.push((hilbert_index([x, y, z]), [x, y, z]));
                }
            }
        }
        pts.sort_unstable();
        assert_eq!(pts[0].0, 0);
        for w in pts.windows(2) {
            assert_eq!(w[1].0, w[0].0 + 1, "{w:?}");
            let d: u32 = (0..3)
                .map(|a| u32::from(w[0].1[a].abs_diff(w[1].1[a])))
                .sum();
            assert_eq!(d, 1, "{w:?}");
        }
        assert_eq!(hilbert_index([u16::MAX; 3]) >> 48, 0);
    }

    fn at(tile: u32, pixel: u32, x: u16, hit: bool) -> FgQuery {
        FgQuery {
            hit: hit.then_some((
                QPos {
                    x,
                    ..QPos::default()
                },
                QDir::default(),
            )),
            ..q(tile, pixel, 0, 0, hit)
        }
    }

    #[test]
    fn hilbert_window_sweeps_the_curve_and_drops_escaped_rays() {
        // Hit points on the x axis (y = z = 0); the curve starts at the origin and its index
        // grows along the first eight steps of the axis.
        let h = |x: u16| hilbert_index([x, 0, 0]);
        assert!(h(0) < h(1));
        let qs = vec![
            at(0, 0, 1, true),  // 0
            at(0, 1, 0, true),  // 1
            at(0, 2, 0, false), // 2: escaped
            at(0, 3, 1, true),  // 3
            at(1, 4, 0, true),  // 4
        ];
        let stream = [0, 1, 2, 3, 4];
        // Buffer of 2: {0, 1} full at 3's arrival -> emit 1 (x = 0, the curve's start); {0, 3}
        // at 4's -> from 1's index the next is 0 (x = 1, earlier in the stream than 3); end:
        // {3, 4}, from 0's index (x = 1): 3 (x = 1, same index), then wrap to 4 (x = 0).
        assert_eq!(hilbert_window_order(&qs, &stream, 2), vec![1, 0, 3, 4]);
        // A buffer of everything: the stable sort by index over the hits.
        assert_eq!(hilbert_window_order(&qs, &stream, 100), vec![1, 4, 0, 3]);
        // A buffer of one: the stream's hits as they came.
        assert_eq!(hilbert_window_order(&qs, &stream, 1), vec![0, 1, 3, 4]);
        assert_eq!(hilbert_window_order(&qs, &stream, 0), vec![0, 1, 3, 4]);
        // Every hit exactly once, whatever the buffer.
        for w in 1..6 {
            let mut o = hilbert_window_order(&qs, &stream, w);
            o.sort_unstable();
            assert_eq!(o, vec![0, 1, 3, 4], "window {w}");
        }
    }

    #[test]
    fn hilbert_buckets_visit_cells_along_the_curve_fifo_within_one() {
        let h = |x: u16| hilbert_index([x, 0, 0]);
        // Cells of 2 steps (shift 1): x = 0, 1 share cell 0; x = 2, 3 are cell 1 or later.
        assert!(h(0) >> 3 == h(1) >> 3 && h(2) >> 3 > h(1) >> 3);
        let qs = vec![
            at(0, 0, 2, true),  // 0: cell of x = 2
            at(0, 1, 1, true),  // 1: cell 0
            at(0, 2, 0, false), // 2: escaped
            at(0, 3, 0, true),  // 3: cell 0
            at(1, 4, 2, true),  // 4: cell of x = 2
        ];
        let stream = [0, 1, 2, 3, 4];
        // Everything held: cell 0 in arrival order (1 then 3, although x = 0 comes first on
        // the curve), then the next cell.
        assert_eq!(
            hilbert_buckets_order(&qs, &stream, 100, 1),
            vec![1, 3, 0, 4]
        );
        // Buffer of 2: {0, 1} full at 3's arrival -> cell 0's head 1; {0, 3} at 4's -> cell 0
        // again: 3; end: {0, 4}, cell 0 empty, the next along the curve: 0 then 4.
        assert_eq!(hilbert_buckets_order(&qs, &stream, 2, 1), vec![1, 3, 0, 4]);
        // A buffer of one: as they came.
        assert_eq!(hilbert_buckets_order(&qs, &stream, 1, 1), vec![0, 1, 3, 4]);
        // One cell for everything (shift 16): FIFO.
        assert_eq!(
            hilbert_buckets_order(&qs, &stream, 100, 16),
            vec![0, 1, 3, 4]
        );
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
