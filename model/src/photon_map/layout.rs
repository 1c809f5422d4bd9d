//! Memory layouts of the photon-map image (issue 11; seed section 7.3.4's photon processors read
//! the kd-tree from memory through the gatherer's cache, and the chapter leaves the layout
//! open). A layout is a permutation of where the records of the one left-balanced kd-tree
//! ([`super::kdtree`]) are stored: the tree, its heap indices (the tie rule of the gather), the
//! traversal and every gather result stay the same; only the byte address of node `i` changes,
//! and with it which nodes share a cache line. docs/photon_map.md, "Memory layouts".
//!
//! - [`ImageLayout::Heap`]: Jensen's heap order, node `i` in slot `i - 1` (the default, the
//!   image the RTL reads, [`super::PhotonMap::to_image`]).
//! - [`ImageLayout::Blocked`]: the tree cut into subtrees of `levels` levels (roots at depths
//!   `0, levels, 2 levels, ...`), each stored breadth first in its own block of `2^levels`
//!   slots (`2^levels - 1` nodes and one empty slot); blocks in breadth-first order of the tree
//!   of blocks (a `2^levels`-ary heap). With `16 x 2^levels` bytes equal to the cache line a
//!   gather's path reads one line per `levels` levels. The address is shifts and adds of the
//!   heap index (no table).
//!
//! Partner files: `kdtree.rs` (the tree and the heap image), `knn.rs` (the gather, over
//! [`LaidOutView`] as over `MapView`), `crate::bandwidth` (the study that measures layouts),
//! `model/tests/photon_map_layout.rs`.

use super::kdtree::{MapView, PhotonMap, HEADER_BYTES};
use super::knn::NodeReader;
use super::record::{Record, RECORD_BYTES};
use super::PhotonError;
use serde::Serialize;

/// Header flag bit 1: the records are in [`ImageLayout::Blocked`] order.
pub const FLAG_BLOCKED: u32 = 1 << 1;
/// Header flag bit 2 (with bit 1): the blocks are aligned to the bottom of the tree.
pub const FLAG_BOTTOM: u32 = 1 << 2;
/// Header flag bits 15:8: the blocked layout's `levels`.
pub const LEVELS_SHIFT: u32 = 8;
/// Largest `levels` of [`ImageLayout::Blocked`] (blocks of 2^12 slots, 64 KiB).
pub const MAX_BLOCK_LEVELS: u32 = 12;

/// Where the records of the kd-tree lie in the image.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImageLayout {
    /// Heap order: node `i` in slot `i - 1`.
    #[default]
    Heap,
    /// Subtrees of `levels` levels in blocks of `2^levels` slots, breadth first within and
    /// between blocks (`levels` 1 to [`MAX_BLOCK_LEVELS`]).
    Blocked { levels: u32 },
    /// As `Blocked`, but the cuts aligned to the bottom of the tree: the deepest level `depth`
    /// (`floor(log2 count)`) ends a block level, so only the top block is short
    /// ([`ImageLayout::bottom_blocked`]).
    BottomBlocked { levels: u32, depth: u32 },
}

impl ImageLayout {
    /// Errors on `Blocked` levels outside 1..=[`MAX_BLOCK_LEVELS`].
    pub fn validate(self) -> Result<ImageLayout, PhotonError> {
        match self {
            ImageLayout::Blocked { levels } | ImageLayout::BottomBlocked { levels, .. }
                if !(1..=MAX_BLOCK_LEVELS).contains(&levels) =>
            {
                Err(PhotonError::Value {
                    quantity: "layout.levels",
                    value: f64::from(levels),
                    reason: "blocked layouts take 1 to 12 levels per block",
                })
            }
            l => Ok(l),
        }
    }

    /// The blocked layout whose block is one cache line of `line_bytes` (at least two records).
    pub fn blocked_for_line(line_bytes: usize) -> ImageLayout {
        let slots = (line_bytes / RECORD_BYTES).max(2);
        ImageLayout::Blocked {
            levels: slots.ilog2().min(MAX_BLOCK_LEVELS),
        }
    }

    /// The bottom-aligned blocked layout for an image of `count` nodes.
    pub fn bottom_blocked(levels: u32, count: u64) -> ImageLayout {
        ImageLayout::BottomBlocked {
            levels,
            depth: 63 - count.max(1).leading_zeros(),
        }
    }

    /// A short name: `heap`, `blocked:L`, `bottom:L`.
    pub fn name(self) -> String {
        match self {
            ImageLayout::Heap => "heap".into(),
            ImageLayout::Blocked { levels } => format!("blocked:{levels}"),
            ImageLayout::BottomBlocked { levels, .. } => format!("bottom:{levels}"),
        }
    }

    /// The slot (0-based record index in the image) of heap node `node >= 1`.
    pub fn slot(self, node: u64) -> u64 {
        match self {
            ImageLayout::Heap => node.saturating_sub(1),
            ImageLayout::Blocked { levels: h } => {
                let node = node.max(1);
                let h = u64::from(h.max(1));
                let d = u64::from(63 - node.leading_zeros());
                let bd = d / h;
                let rel = d - bd * h;
                // The block's root (depth bd h) and the node's index within the block's subtree.
                let root = node >> rel;
                let local = (1u64 << rel) | (node & ((1u64 << rel) - 1));
                let fan = 1u64 << h;
                // Blocks above block level bd: sum of fan^j for j < bd.
                let above = ((1u128 << (h * bd)) - 1) / u128::from(fan - 1);
                let block = above as u64 + (root - (1u64 << (bd * h)));
                block * fan + (local - 1)
            }
            ImageLayout::BottomBlocked { levels: h, depth } => {
                let node = node.max(1);
                let h = u64::from(h.max(1));
                // p virtual levels above the root make the tree's levels a multiple of h; the
                // real tree is the leftmost subtree at virtual depth p, and only its blocks are
                // numbered (the first 2^(b h - p) of each virtual block level b >= 1).
                let p = (h - (u64::from(depth) + 1) % h) % h;
                let d = u64::from(63 - node.leading_zeros());
                let v = node + (1u64 << d) * ((1u64 << p) - 1);
                let dv = d + p;
                let bd = dv / h;
                let rel = dv - bd * h;
                let root = v >> rel;
                let local = (1u64 << rel) | (v & ((1u64 << rel) - 1));
                let fan = 1u64 << h;
                let above = if bd == 0 {
                    0
                } else {
                    // 1 + sum_{j=1}^{bd-1} 2^(j h - p)
                    let sum = ((1u128 << (h * bd)) - (1u128 << h)) / u128::from(fan - 1);
                    1 + (sum >> p) as u64
                };
                let block = above + (root - (1u64 << (bd * h)));
                block * fan + (local - 1)
            }
        }
    }

    /// Byte address of heap node `node`'s record.
    pub fn address(self, node: u64) -> u64 {
        HEADER_BYTES as u64 + self.slot(node) * RECORD_BYTES as u64
    }

    /// Record slots an image of `count` nodes occupies (holes included; `count` for `Heap`).
    pub fn slots(self, count: u64) -> u64 {
        match self {
            ImageLayout::Heap => count,
            ImageLayout::Blocked { .. } | ImageLayout::BottomBlocked { .. } => {
                // The highest slot belongs to the last node of some depth: check each depth's.
                let mut top = 0;
                let mut d = 0u32;
                while d < 64 && (1u64 << d) <= count {
                    let last = ((1u64 << d) * 2 - 1).min(count);
                    top = top.max(self.slot(last) + 1);
                    d += 1;
                }
                top
            }
        }
    }

    fn flags(self) -> u32 {
        match self {
            ImageLayout::Heap => 0,
            ImageLayout::Blocked { levels } => FLAG_BLOCKED | (levels << LEVELS_SHIFT),
            ImageLayout::BottomBlocked { levels, .. } => {
                FLAG_BLOCKED | FLAG_BOTTOM | (levels << LEVELS_SHIFT)
            }
        }
    }
}

impl PhotonMap {
    /// The memory image in `layout`: the heap image's header (with [`FLAG_BLOCKED`] and the
    /// levels in flag bits 15:8 for a blocked layout), then the records at their slots, empty
    /// slots zero. `Heap` gives exactly [`PhotonMap::to_image`] (what `MapView::parse` and the
    /// RTL read); a blocked image is read by [`LaidOutView`]. Errors on invalid levels.
    pub fn to_image_with_layout(&self, layout: ImageLayout) -> Result<Vec<u8>, PhotonError> {
        let layout = layout.validate()?;
        let heap = self.to_image();
        if layout == ImageLayout::Heap {
            return Ok(heap);
        }
        let n = self.len() as u64;
        let slots = layout.slots(n) as usize;
        let mut out = vec![0u8; HEADER_BYTES + slots * RECORD_BYTES];
        out[..HEADER_BYTES].copy_from_slice(&heap[..HEADER_BYTES]);
        let flags = u32::from_le_bytes([out[12], out[13], out[14], out[15]]) | layout.flags();
        out[12..16].copy_from_slice(&flags.to_le_bytes());
        for node in 1..=n {
            let from = HEADER_BYTES + (node as usize - 1) * RECORD_BYTES;
            let to = layout.address(node) as usize;
            out[to..to + RECORD_BYTES].copy_from_slice(&heap[from..from + RECORD_BYTES]);
        }
        Ok(out)
    }
}

/// A parsed image in any [`ImageLayout`]: the header checked as `MapView::parse` checks it
/// (layout flag bits aside) and the length against the layout's slots; records read on demand
/// by heap node. A [`NodeReader`], so `knn::gather_with` runs over it unchanged.
#[derive(Clone, Copy, Debug)]
pub struct LaidOutView<'a> {
    bytes: &'a [u8],
    count: u64,
    layout: ImageLayout,
}

impl<'a> LaidOutView<'a> {
    pub fn parse(bytes: &'a [u8]) -> Result<LaidOutView<'a>, PhotonError> {
        if bytes.len() < HEADER_BYTES {
            return Err(PhotonError::ImageLength {
                needed: HEADER_BYTES as u64,
                got: bytes.len() as u64,
            });
        }
        let flags = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]);
        let count_field = u64::from(u32::from_le_bytes([
            bytes[8], bytes[9], bytes[10], bytes[11],
        ]));
        let layout = if flags & FLAG_BLOCKED != 0 {
            let levels = (flags >> LEVELS_SHIFT) & 0xFF;
            if flags & FLAG_BOTTOM != 0 {
                ImageLayout::bottom_blocked(levels, count_field)
            } else {
                ImageLayout::Blocked { levels }
            }
            .validate()
            .map_err(|_| PhotonError::Header {
                field: "flags",
                value: flags.into(),
                reason: "blocked layout levels (bits 15:8) must be 1 to 12",
            })?
        } else {
            ImageLayout::Heap
        };
        // Every other header field as MapView checks it: a header-only heap image.
        let mut hdr = bytes[..HEADER_BYTES].to_vec();
        let rest = flags & !(FLAG_BLOCKED | FLAG_BOTTOM | (0xFF << LEVELS_SHIFT));
        let rest = if layout == ImageLayout::Heap {
            flags
        } else {
            rest
        };
        hdr[12..16].copy_from_slice(&rest.to_le_bytes());
        let count = u64::from(u32::from_le_bytes([hdr[8], hdr[9], hdr[10], hdr[11]]));
        hdr[8..12].copy_from_slice(&0u32.to_le_bytes());
        MapView::parse(&hdr)?;
        if count > super::kdtree::MAX_PHOTONS as u64 {
            return Err(PhotonError::Header {
                field: "count",
                value: count,
                reason: "exceeds 2^31 - 1",
            });
        }
        let needed = HEADER_BYTES as u64 + layout.slots(count) * RECORD_BYTES as u64;
        if bytes.len() as u64 != needed {
            return Err(PhotonError::ImageLength {
                needed,
                got: bytes.len() as u64,
            });
        }
        Ok(LaidOutView {
            bytes,
            count,
            layout,
        })
    }

    pub fn layout(&self) -> ImageLayout {
        self.layout
    }

    pub fn len(&self) -> u64 {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The record of heap node `node` (1-based), from its slot.
    pub fn record(&self, node: u64) -> Result<Record, PhotonError> {
        if node == 0 || node > self.count {
            return Err(PhotonError::Tree {
                node,
                reason: format!("no such node (the map has {} nodes)", self.count),
            });
        }
        let at = self.layout.address(node) as usize;
        Record::decode(&self.bytes[at..at + RECORD_BYTES]).map_err(|e| PhotonError::Record {
            node,
            source: Box::new(e),
        })
    }
}

impl NodeReader for LaidOutView<'_> {
    fn node_count(&self) -> u64 {
        self.count
    }
    fn read(&self, node: u64) -> Result<Record, PhotonError> {
        self.record(node)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocked_slots_are_a_permutation_packed_into_blocks() {
        for levels in 1..=5u32 {
            let fan = 1u64 << levels;
            for n in [1u64, 2, 3, 7, 8, 100, 1000, 4095, 4096] {
                for l in [
                    ImageLayout::Blocked { levels },
                    ImageLayout::bottom_blocked(levels, n),
                ] {
                    let mut seen = std::collections::HashSet::new();
                    for node in 1..=n {
                        let s = l.slot(node);
                        assert!(s < l.slots(n), "levels {levels} n {n} node {node}");
                        assert!(
                            seen.insert(s),
                            "levels {levels} node {node} shares slot {s}"
                        );
                        // The last slot of every block stays empty.
                        assert_ne!(s % fan, fan - 1);
                        // A node and its children within the same block level share the block.
                        let d = 63 - node.leading_zeros();
                        let shift = match l {
                            ImageLayout::BottomBlocked { depth, .. } => {
                                (levels - (depth + 1) % levels) % levels
                            }
                            _ => 0,
                        };
                        if (d + shift + 1) % levels != 0 && 2 * node <= n {
                            assert_eq!(l.slot(2 * node) / fan, s / fan, "{l:?} n {n} node {node}");
                        }
                    }
                    // Compact: fewer than one block of holes per block level beyond the padding.
                    assert!(
                        l.slots(n) <= 2 * n * fan + fan,
                        "{l:?} n {n}: {}",
                        l.slots(n)
                    );
                }
            }
        }
        // Bottom-aligned, 2 levels, 7 nodes (3 levels): the root alone in the top block, then
        // (2, 4, 5) and (3, 6, 7).
        let b = ImageLayout::bottom_blocked(2, 7);
        assert_eq!(
            (1..=7).map(|i| b.slot(i)).collect::<Vec<_>>(),
            vec![1, 4, 8, 5, 6, 9, 10]
        );
        // Two levels: the root's block holds nodes 1, 2, 3; node 4's block is the next one.
        let l = ImageLayout::Blocked { levels: 2 };
        assert_eq!((l.slot(1), l.slot(2), l.slot(3), l.slot(4)), (0, 1, 2, 4));
        assert_eq!((l.slot(8), l.slot(9), l.slot(7)), (5, 6, 16));
        assert_eq!(ImageLayout::Heap.slot(5), 4);
    }

    #[test]
    fn levels_are_validated() {
        assert!(ImageLayout::Blocked { levels: 0 }.validate().is_err());
        assert!(ImageLayout::Blocked { levels: 13 }.validate().is_err());
        assert_eq!(
            ImageLayout::blocked_for_line(64),
            ImageLayout::Blocked { levels: 2 }
        );
        assert_eq!(
            ImageLayout::blocked_for_line(256),
            ImageLayout::Blocked { levels: 4 }
        );
    }
}
