//! Photon-map memory bandwidth of final gathering under different request orders: the reason
//! the seed chapter reorders (section 7.3.3: the controller's tiled, direction-binned send
//! order; section 7.3.4: the gatherer's hashed queues and shared cache, "This serves to
//! improve memory cache efficiency"). docs/bandwidth.md defines every figure.
//!
//! Input: one frame's final-gather rays as [`FgQuery`]s. Every ray that hit a surface is one
//! kNN gather in the global map ([`knn::gather_with`] over the memory image, with the run's `k`
//! and `max_radius` exactly as [`ImageMap`] searches it); a recording [`NodeReader`] logs the
//! nodes it reads, whose byte addresses (record of node `i` at `64 + 16 (i - 1)`) go through a
//! functional set-associative LRU cache ([`cache::SetAssocCache`]) in each [`Order`]; bytes
//! fetched from memory are the misses times the line size. The gathers do not depend on the
//! order, so each is traced once and its trace replayed per order.

pub mod cache;
pub mod order;

pub use cache::{CacheConfig, CacheError, CacheStats, SetAssocCache};
pub use order::{HashedQueues, Order, QueueStats};

use crate::gatherer::functional::ImageMap;
use crate::num::{QDir, QPos};
use crate::params::QUEUE_SLOTS;
use crate::photon_map::knn::{self, NodeReader, Query};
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
    /// Photons in the map and its image size.
    pub map_photons: u64,
    pub image_bytes: u64,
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

/// Byte address of node `node`'s record in the image.
pub fn record_address(node: u32) -> u64 {
    MapView::record_address(u64::from(node))
}

/// The nodes one gather reads, for a ray that hit at `y` with normal `n`.
pub fn gather_trace(
    map: &MapView<'_>,
    y: QPos,
    n: QDir,
    k: usize,
    max_radius_steps: u32,
) -> Result<Vec<u32>, PhotonError> {
    // As `ImageMap::radiance` builds it: the decoded normal, in f32, to Q1.14.
    let q = Query::new(y, n.decode().as_vec3(), k, max_radius_steps)?;
    let rec = Recorder::new(map);
    knn::gather_with(&rec, &q)?;
    Ok(rec.into_reads())
}

/// Replays the traces of `order`'s gathers through an empty cache.
pub fn replay(
    order: &[usize],
    traces: &[Option<Vec<u32>>],
    cache: CacheConfig,
) -> Result<CacheStats, CacheError> {
    let mut c = SetAssocCache::with_config(cache)?;
    for &i in order {
        if let Some(t) = &traces[i] {
            for &node in t {
                c.access_range(record_address(node), RECORD_BYTES as u64);
            }
        }
    }
    Ok(c.stats())
}

/// The send order of `order` over `queries` (indices; escaped rays included except in
/// `hashed`, where they never enter the gatherer's queues).
pub fn order_of(
    queries: &[FgQuery],
    order: Order,
    layout: &FrameLayout,
    queue_slots: usize,
) -> (Vec<usize>, Option<QueueStats>) {
    match order {
        Order::Request => (order::request_order(queries), None),
        Order::Tiled => (order::tiled_order(queries), None),
        Order::Binned => (order::binned_order(queries, layout.direction_bins), None),
        Order::Hashed => {
            let (o, s) = order::hashed_order(queries, layout.direction_bins, queue_slots);
            (o, Some(s))
        }
        Order::TiledHashed => {
            let (o, _) = order::through_queues(queries, &order::tiled_order(queries), queue_slots);
            (o, None)
        }
    }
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
    if k == 0 {
        return Err(BandwidthError::K);
    }
    let sets = cache.sets()?;
    order::check_layout(queries, &layout)?;
    let steps = ImageMap::new(*map, k, max_radius).max_radius;
    let traces: Vec<Option<Vec<u32>>> = queries
        .par_iter()
        .map(|q| {
            q.hit
                .map(|(y, n)| gather_trace(map, y, n, k, steps))
                .transpose()
        })
        .collect::<Result<_, _>>()?;
    let line = cache.line_bytes as u64;
    let mut lines: Vec<u64> = traces
        .iter()
        .flatten()
        .flatten()
        .flat_map(|&n| {
            let a = record_address(n);
            (a / line)..=((a + RECORD_BYTES as u64 - 1) / line)
        })
        .collect();
    lines.sort_unstable();
    lines.dedup();
    let records_read: u64 = traces.iter().flatten().map(|t| t.len() as u64).sum();
    let gathers = traces.iter().flatten().count() as u64;

    let runs: Vec<(Order, CacheStats, Option<QueueStats>)> = Order::ALL
        .par_iter()
        .map(|&o| {
            let (seq, qs) = order_of(queries, o, &layout, queue_slots);
            replay(&seq, &traces, cache).map(|s| (o, s, qs))
        })
        .collect::<Result<_, _>>()?;
    let base = runs
        .iter()
        .find(|r| r.0 == Order::Request)
        .map_or(0, |r| r.1.bytes_fetched);
    let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let mut queues = QueueStats::default();
    let orders = runs
        .into_iter()
        .map(|(o, s, qs)| {
            if let Some(qs) = qs {
                queues = qs;
            }
            let requested = records_read * RECORD_BYTES as u64;
            OrderReport {
                order: o,
                gathers,
                records_read,
                bytes_requested: requested,
                cache: s,
                hit_rate: s.hit_rate(),
                bytes_fetched: s.bytes_fetched,
                bytes_fetched_per_gather: ratio(s.bytes_fetched, gathers),
                fetched_per_requested: ratio(s.bytes_fetched, requested),
                fetched_vs_request: ratio(s.bytes_fetched, base),
            }
        })
        .collect();
    Ok(BandwidthReport {
        rays: queries.len() as u64,
        escaped: queries.iter().filter(|q| q.hit.is_none()).count() as u64,
        k,
        max_radius_steps: steps,
        cache,
        cache_sets: sets,
        layout,
        queue_slots,
        map_photons: map.len(),
        image_bytes: crate::photon_map::HEADER_BYTES as u64 + map.len() * RECORD_BYTES as u64,
        distinct_lines: lines.len() as u64,
        compulsory_bytes: lines.len() as u64 * line,
        queues,
        orders,
    })
}
