//! Photon-map memory bandwidth of final gathering under different request orders: the reason
//! the seed chapter reorders (section 7.3.3: the controller's tiled, direction-binned send
//! order; section 7.3.4: the gatherer's hashed queues and shared cache, "This serves to
//! improve memory cache efficiency"). docs/bandwidth.md defines every figure.
//!
//! Input: one frame's final-gather rays as [`FgQuery`]s. Every ray that hit a surface is one
//! kNN gather in the global map ([`knn::gather_with`] over the memory image, the query built by
//! [`ImageMap::query`] with the run's `k` and `max_radius`); a recording [`NodeReader`] logs the
//! nodes it reads, whose byte addresses (record of node `i` at `64 + 16 (i - 1)`) go through a
//! functional set-associative cache, the gatherer's own tree pseudo-LRU ([`cache::SetAssocCache`]), in each [`Order`]; bytes
//! fetched from memory are the misses times the line size. Each order's replay re-traces its
//! gathers in parallel chunks, so memory stays bounded for any frame.

pub mod cache;
pub mod order;
pub mod requests;

pub use crate::gatherer::queues::{HashedQueues, QueueStats};
pub use cache::{CacheConfig, CacheError, CacheStats, SetAssocCache};
pub use order::{Order, QueueGeometry};
pub use requests::{job_trace, Job, JobTrace};

use crate::gatherer::functional::ImageMap;
use crate::num::{QDir, QPos};
use crate::params::QUEUE_SLOTS;
use crate::photon_map::knn::{self, NodeReader, Pruning, Query};
use crate::photon_map::layout::ImageLayout;
use crate::photon_map::record::{Record, RECORD_BYTES};
use crate::photon_map::{MapView, PhotonError};
use rayon::prelude::*;
use serde::Serialize;
use std::cell::RefCell;

/// One final-gather ray of a frame, as the controller sent it and the ray caster answered.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct FgQuery {
    /// Tile index, `(y / tile_height) * tiles_x + x / tile_width` (the render's numbering).
    pub tile: u32,
    /// Scanline pixel index `y * width + x` in the frame.
    pub pixel: u32,
    /// The ray's index among its pixel's rays, in generation order.
    pub seq: u32,
    /// Final-gather ray direction (Table 7.5 `omega_i`).
    pub dir: QDir,
    /// Hit point `y` and surface normal (Table 7.3), `None` if the ray escaped.
    pub hit: Option<(QPos, QDir)>,
}

/// How the frame is cut into tiles, and the controller's direction binning.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct FrameLayout {
    /// Image width in pixels.
    pub width: u32,
    pub tile_width: u32,
    pub tile_height: u32,
    /// Direction bins per axis of the binned order (`[run] direction_bins`).
    pub direction_bins: u32,
}

impl FrameLayout {
    fn validate(&self) -> Result<(), BandwidthError> {
        if self.width == 0 || self.tile_width == 0 || self.tile_height == 0 {
            return Err(BandwidthError::Layout(*self));
        }
        Ok(())
    }

    /// Tiles per row.
    pub fn tiles_x(&self) -> u32 {
        self.width.div_ceil(self.tile_width.max(1))
    }

    /// The tile of scanline pixel `pixel`.
    pub fn tile_of(&self, pixel: u32) -> u32 {
        let w = self.width.max(1);
        let (x, y) = (pixel % w, pixel / w);
        (y / self.tile_height.max(1)) * self.tiles_x() + x / self.tile_width.max(1)
    }
}

/// Why an analysis cannot run.
#[derive(Debug, thiserror::Error)]
pub enum BandwidthError {
    #[error("cache: {0}")]
    Cache(#[from] CacheError),
    #[error("photon map: {0}")]
    Photon(#[from] PhotonError),
    #[error("gatherer datapath: {0}")]
    Datapath(#[from] crate::gatherer::datapath::DatapathError),
    #[error("frame layout {0:?}: width and tile sides must be at least 1")]
    Layout(FrameLayout),
    #[error("query {query}: pixel {pixel} lies in tile {expected}, the query says tile {tile}")]
    Tile {
        query: usize,
        pixel: u32,
        tile: u32,
        expected: u32,
    },
    #[error("k = 0: a gather must want at least one photon")]
    K,
    #[error("order {0:?} performed other gathers than the request order (a bug)")]
    Inconsistent(Order),
}

/// The figures of one order.
#[derive(Clone, Debug, Serialize)]
pub struct OrderReport {
    pub order: Order,
    /// kNN gathers performed (rays that hit).
    pub gathers: u64,
    /// Photon records read by them (the same in every order).
    pub records_read: u64,
    /// `records_read * 16`: what the gathers ask of the memory port.
    pub bytes_requested: u64,
    /// Cache line accesses, hits, misses.
    pub cache: CacheStats,
    /// `cache.hits / cache.accesses`.
    pub hit_rate: f64,
    /// `cache.bytes_fetched`: bytes brought from memory (misses x line).
    pub bytes_fetched: u64,
    pub bytes_fetched_per_gather: f64,
    /// `bytes_fetched / bytes_requested`.
    pub fetched_per_requested: f64,
    /// This order's `bytes_fetched` over the `request` order's.
    pub fetched_vs_request: f64,
    /// This order's `bytes_fetched` over the `hilbert` order's (the bound).
    pub fetched_vs_hilbert: f64,
}

/// The whole analysis of a frame.
#[derive(Clone, Debug, Serialize)]
pub struct BandwidthReport {
    /// Final-gather rays given.
    pub rays: u64,
    /// Of them, rays that escaped (no gather).
    pub escaped: u64,
    pub k: usize,
    /// Maximum radius in position steps (as `ImageMap::new` rounds it).
    pub max_radius_steps: u32,
    pub cache: CacheConfig,
    pub cache_sets: usize,
    pub layout: FrameLayout,
    /// Slots per hashed queue in the `hashed` order.
    pub queue_slots: usize,
    /// The hashed queues' count, slots and hash cell (`queue_slots` repeated).
    pub queue_geometry: QueueGeometry,
    /// Where the records lie in the image (docs/photon_map.md, "Memory layouts").
    pub image_layout: ImageLayout,
    /// The gathers' traversal bound (`Plane`: the hardware's).
    pub pruning: Pruning,
    /// Photons in the map and its heap image size.
    pub map_photons: u64,
    pub image_bytes: u64,
    /// The image's size in `image_layout` (holes included).
    pub laid_out_image_bytes: u64,
    /// Distinct cache lines the frame's gathers touch, and `distinct_lines * line_bytes`: no
    /// order can fetch less (each line is fetched at least once).
    pub distinct_lines: u64,
    pub compulsory_bytes: u64,
    /// What the hashed queues did in the `hashed` order (binned input).
    pub queues: QueueStats,
    /// One entry per order, in [`Order::ALL`]'s order.
    pub orders: Vec<OrderReport>,
}

impl BandwidthReport {
    pub fn order(&self, o: Order) -> Option<&OrderReport> {
        self.orders.iter().find(|r| r.order == o)
    }
}

/// A [`NodeReader`] that logs every node it reads.
pub struct Recorder<'a, R: NodeReader + ?Sized> {
    inner: &'a R,
    reads: RefCell<Vec<u32>>,
}

impl<'a, R: NodeReader + ?Sized> Recorder<'a, R> {
    pub fn new(inner: &'a R) -> Self {
        Recorder {
            inner,
            reads: RefCell::new(Vec::new()),
        }
    }

    /// The nodes read so far, in read order.
    pub fn into_reads(self) -> Vec<u32> {
        self.reads.into_inner()
    }
}

impl<R: NodeReader + ?Sized> NodeReader for Recorder<'_, R> {
    fn node_count(&self) -> u64 {
        self.inner.node_count()
    }
    fn read(&self, node: u64) -> Result<Record, PhotonError> {
        let r = self.inner.read(node)?;
        // Image nodes are at most 2^31 - 1 (kdtree::MAX_PHOTONS).
        self.reads.borrow_mut().push(node as u32);
        Ok(r)
    }
}

/// Byte address of node `node`'s record in the heap image.
pub fn record_address(node: u32) -> u64 {
    MapView::record_address(u64::from(node))
}

/// The nodes one gather reads, for a ray that hit at `y` with normal `n`: the query the
/// gatherer builds ([`ImageMap::query`]: its k and radius, the sine-ROM normal, default
/// checks, plane pruning) over a recording reader of its image.
pub fn gather_trace(map: &ImageMap<'_>, y: QPos, n: QDir) -> Result<Vec<u32>, PhotonError> {
    gather_trace_with(map, &map.view, y, n, Pruning::Plane)
}

/// [`gather_trace`] with another traversal bound, over `reader` (the map's image in any
/// layout: the nodes read do not depend on where they lie).
pub fn gather_trace_with<R: NodeReader + ?Sized>(
    map: &ImageMap<'_>,
    reader: &R,
    y: QPos,
    n: QDir,
    pruning: Pruning,
) -> Result<Vec<u32>, PhotonError> {
    let q = Query {
        pruning,
        ..map.query(y, n)
    };
    let rec = Recorder::new(reader);
    knn::gather_with(&rec, &q)?;
    Ok(rec.into_reads())
}

/// Gathers traced at once, in parallel, while an order is replayed (bounds the memory of a
/// replay, whatever the frame's size).
pub const REPLAY_CHUNK: usize = 8192;

/// What one order's replay saw.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Replay {
    pub cache: CacheStats,
    /// Gathers performed and records they read.
    pub gathers: u64,
    pub records_read: u64,
    /// Distinct cache lines touched.
    pub distinct_lines: u64,
}

/// One cache fed by a replay: the image's layout and the cache's geometry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Sink {
    pub layout: ImageLayout,
    pub cache: CacheConfig,
}

/// Replays `order` (indices into `queries`): each query that hit is gathered (traced in
/// parallel chunks of [`REPLAY_CHUNK`]) and its record reads go through an empty cache, in
/// order.
pub fn replay(
    queries: &[FgQuery],
    order: &[usize],
    map: &ImageMap<'_>,
    cache: CacheConfig,
) -> Result<Replay, BandwidthError> {
    let sink = Sink {
        layout: ImageLayout::Heap,
        cache,
    };
    let mut r = replay_many(queries, order, map, Pruning::Plane, &[sink], &|_| {})?;
    Ok(r.remove(0))
}

/// [`replay`] into several caches at once, one per [`Sink`] (each with its own empty cache
/// and the record addresses of its layout), the gathers traced once with `pruning`;
/// `progress` is told the gathers replayed after each chunk.
pub fn replay_many(
    queries: &[FgQuery],
    order: &[usize],
    map: &ImageMap<'_>,
    pruning: Pruning,
    sinks: &[Sink],
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<Replay>, BandwidthError> {
    struct State {
        cache: SetAssocCache,
        line: u64,
        layout: ImageLayout,
        touched: Vec<u64>,
    }
    let mut states: Vec<State> = sinks
        .iter()
        .map(|s| {
            let layout = s.layout.validate()?;
            let line = s.cache.line_bytes as u64;
            let image = crate::photon_map::HEADER_BYTES as u64
                + layout.slots(map.view.len()) * RECORD_BYTES as u64;
            Ok(State {
                cache: s.cache.build()?,
                line,
                layout,
                touched: vec![0u64; (image.div_ceil(line) as usize).div_ceil(64) + 1],
            })
        })
        .collect::<Result<_, BandwidthError>>()?;
    let (mut gathers, mut records) = (0u64, 0u64);
    for chunk in order.chunks(REPLAY_CHUNK) {
        let traces: Vec<Option<Vec<u32>>> = chunk
            .par_iter()
            .map(|&i| {
                queries[i]
                    .hit
                    .map(|(y, n)| gather_trace_with(map, &map.view, y, n, pruning))
                    .transpose()
            })
            .collect::<Result<_, _>>()?;
        for t in traces.iter().flatten() {
            gathers += 1;
            records += t.len() as u64;
        }
        states.par_iter_mut().for_each(|st| {
            for t in traces.iter().flatten() {
                for &node in t {
                    let a = st.layout.address(u64::from(node));
                    // Lines hold whole records (at least 16 bytes, power-of-two aligned).
                    st.cache.access(a);
                    let l = a / st.line;
                    st.touched[(l / 64) as usize] |= 1 << (l % 64);
                }
            }
        });
        progress(chunk.len() as u64);
    }
    Ok(states
        .into_iter()
        .map(|st| Replay {
            cache: st.cache.stats().into(),
            gathers,
            records_read: records,
            distinct_lines: st.touched.iter().map(|w| u64::from(w.count_ones())).sum(),
        })
        .collect())
}

/// The send order of `order` over `queries` (indices; escaped rays included except in
/// `hashed`, where they never enter the gatherer's queues).
pub fn order_of(
    queries: &[FgQuery],
    order: Order,
    layout: &FrameLayout,
    queue_slots: usize,
) -> (Vec<usize>, Option<QueueStats>) {
    let g = QueueGeometry {
        slots: queue_slots,
        ..QueueGeometry::default()
    };
    order_of_with(queries, order, layout, &g)
}

/// [`order_of`] with hashed queues of geometry `g`.
pub fn order_of_with(
    queries: &[FgQuery],
    order: Order,
    layout: &FrameLayout,
    g: &QueueGeometry,
) -> (Vec<usize>, Option<QueueStats>) {
    match order {
        Order::Request => (order::request_order(queries), None),
        Order::Tiled => (order::tiled_order(queries), None),
        Order::Binned => (order::binned_order(queries, layout.direction_bins), None),
        Order::Hashed => {
            let binned = order::binned_order(queries, layout.direction_bins);
            let (o, s) = order::through_queues_geometry(queries, &binned, g);
            (o, Some(s))
        }
        Order::TiledHashed => {
            let (o, _) = order::through_queues_geometry(queries, &order::tiled_order(queries), g);
            (o, None)
        }
        Order::Hilbert => (order::hilbert_order(queries), None),
        Order::HilbertWindow => {
            let binned = order::binned_order(queries, layout.direction_bins);
            let window = g.count.saturating_mul(g.slots);
            (order::hilbert_window_order(queries, &binned, window), None)
        }
        Order::HilbertBuckets => {
            let binned = order::binned_order(queries, layout.direction_bins);
            let window = g.count.saturating_mul(g.slots);
            let o = order::hilbert_buckets_order(queries, &binned, window, g.hash_shift);
            (o, None)
        }
    }
}

/// What the study varies besides the cache and the frame layout. The default is the hardware:
/// the chapter's queues, the heap image, plane pruning.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct StudyOptions {
    pub queues: QueueGeometry,
    pub pruning: Pruning,
}

/// Analyse one frame's final-gather queries against the global map `map` searched with `k` and
/// `max_radius` (scene units), through a cache of geometry `cache`, with the gatherer's
/// `QUEUE_SLOTS` queue slots.
pub fn analyse(
    queries: &[FgQuery],
    map: &MapView<'_>,
    k: usize,
    max_radius: f64,
    cache: CacheConfig,
    layout: FrameLayout,
) -> Result<BandwidthReport, BandwidthError> {
    analyse_with_slots(queries, map, k, max_radius, cache, layout, QUEUE_SLOTS)
}

/// [`analyse`] with `queue_slots` slots per hashed queue.
pub fn analyse_with_slots(
    queries: &[FgQuery],
    map: &MapView<'_>,
    k: usize,
    max_radius: f64,
    cache: CacheConfig,
    layout: FrameLayout,
    queue_slots: usize,
) -> Result<BandwidthReport, BandwidthError> {
    let opts = StudyOptions {
        queues: QueueGeometry {
            slots: queue_slots,
            ..QueueGeometry::default()
        },
        pruning: Pruning::Plane,
    };
    let sink = Sink {
        layout: ImageLayout::Heap,
        cache,
    };
    let mut r = analyse_many(queries, map, k, max_radius, layout, &opts, &[sink], &|_| {})?;
    Ok(r.remove(0))
}

/// The analysis for several sinks (image layouts and caches) at once: each order's gathers are
/// traced once and fed to every sink; one report per sink, in `sinks`' order. `progress` is
/// told the gathers replayed (all orders together: `Order::ALL.len()` x the queries).
#[allow(clippy::too_many_arguments)]
pub fn analyse_many(
    queries: &[FgQuery],
    map: &MapView<'_>,
    k: usize,
    max_radius: f64,
    layout: FrameLayout,
    opts: &StudyOptions,
    sinks: &[Sink],
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<BandwidthReport>, BandwidthError> {
    if k == 0 {
        return Err(BandwidthError::K);
    }
    for s in sinks {
        s.cache.sets()?;
        s.layout.validate()?;
    }
    order::check_layout(queries, &layout)?;
    let image_map = ImageMap::new(*map, k, max_radius)?;
    let steps = image_map.max_radius;
    // runs[order][sink]
    let runs: Vec<(Order, Vec<Replay>, Option<QueueStats>)> = Order::ALL
        .par_iter()
        .map(|&o| {
            let (seq, qs) = order_of_with(queries, o, &layout, &opts.queues);
            replay_many(queries, &seq, &image_map, opts.pruning, sinks, progress)
                .map(|r| (o, r, qs))
        })
        .collect::<Result<_, _>>()?;
    let mut queues = QueueStats::default();
    for (_, _, qs) in &runs {
        if let Some(qs) = qs {
            queues = *qs;
        }
    }
    let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let mut reports = Vec::with_capacity(sinks.len());
    for (si, sink) in sinks.iter().enumerate() {
        let first = &runs[0].1[si];
        let (gathers, records_read, distinct) =
            (first.gathers, first.records_read, first.distinct_lines);
        // Every order performs the same gathers; a difference is a bug here.
        for (o, r, _) in &runs {
            let r = &r[si];
            if (r.gathers, r.records_read, r.distinct_lines) != (gathers, records_read, distinct) {
                return Err(BandwidthError::Inconsistent(*o));
            }
        }
        let fetched = |want: Order| {
            runs.iter()
                .find(|r| r.0 == want)
                .map_or(0, |r| r.1[si].cache.bytes_fetched)
        };
        let (base, bound) = (fetched(Order::Request), fetched(Order::Hilbert));
        let orders = runs
            .iter()
            .map(|(o, r, _)| {
                let s = r[si].cache;
                let requested = records_read * RECORD_BYTES as u64;
                OrderReport {
                    order: *o,
                    gathers,
                    records_read,
                    bytes_requested: requested,
                    cache: s,
                    hit_rate: s.hit_rate(),
                    bytes_fetched: s.bytes_fetched,
                    bytes_fetched_per_gather: ratio(s.bytes_fetched, gathers),
                    fetched_per_requested: ratio(s.bytes_fetched, requested),
                    fetched_vs_request: ratio(s.bytes_fetched, base),
                    fetched_vs_hilbert: ratio(s.bytes_fetched, bound),
                }
            })
            .collect();
        let cache = sink.cache;
        reports.push(BandwidthReport {
            rays: queries.len() as u64,
            escaped: queries.iter().filter(|q| q.hit.is_none()).count() as u64,
            k,
            max_radius_steps: steps,
            cache,
            cache_sets: cache.sets()?,
            layout,
            queue_slots: opts.queues.slots,
            queue_geometry: opts.queues,
            image_layout: sink.layout,
            pruning: opts.pruning,
            map_photons: map.len(),
            image_bytes: crate::photon_map::HEADER_BYTES as u64 + map.len() * RECORD_BYTES as u64,
            laid_out_image_bytes: crate::photon_map::HEADER_BYTES as u64
                + sink.layout.slots(map.len()) * RECORD_BYTES as u64,
            distinct_lines: distinct,
            compulsory_bytes: distinct * cache.line_bytes as u64,
            queues,
            orders,
        });
    }
    Ok(reports)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_are_numbered_as_the_render_numbers_them() {
        // 40 x 20 pixels in 16 x 16 tiles: 3 tiles per row (the last 8 wide), 2 rows.
        let l = FrameLayout {
            width: 40,
            tile_width: 16,
            tile_height: 16,
            direction_bins: 8,
        };
        assert_eq!(l.tiles_x(), 3);
        let at = |x: u32, y: u32| l.tile_of(y * 40 + x);
        assert_eq!(at(0, 0), 0);
        assert_eq!(at(17, 3), 1);
        assert_eq!(at(39, 15), 2);
        assert_eq!(at(0, 16), 3);
        assert_eq!(at(39, 19), 5);
    }
}
