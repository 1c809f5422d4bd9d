//! The left-balanced kd-tree in Jensen's heap order and its byte-addressed memory image (see
//! `docs/photon_map.md`, "kd-tree" and "Memory image").
//!
//! Node `i` (1-based) has children `2i` and `2i + 1`; the `n` nodes occupy slots `1..=n` with no
//! holes (the tree is complete: every level full except the last, filled from the left). The
//! record of node `i` lies at byte `HEADER_BYTES + (i - 1) * RECORD_BYTES` of the image.

use glam::DVec3;

use super::record::{Axis, Photon, Record, RECORD_BYTES};
use super::PhotonError;
use crate::num::PositionFrame;

/// The error for a node whose leaf mark disagrees with the heap's shape.
pub(crate) fn shape_error(node: u64, marked_leaf: bool) -> PhotonError {
    let reason = if marked_leaf {
        "marked as a leaf but has children"
    } else {
        "has no children but is not marked as a leaf"
    };
    PhotonError::Tree {
        node,
        reason: reason.into(),
    }
}

/// Image magic, bytes 0..4.
pub const IMAGE_MAGIC: [u8; 4] = *b"PMKD";
/// Image format version, bytes 4..6.
pub const IMAGE_VERSION: u16 = 1;
/// Header size in bytes; the records start here.
pub const HEADER_BYTES: usize = 64;
/// Largest photon count an image may hold (heap indices and `2i + 1` stay below 2^32).
pub const MAX_PHOTONS: usize = (1 << 31) - 1;

/// Header byte offsets (all little-endian).
mod hdr {
    pub const MAGIC: usize = 0;
    pub const VERSION: usize = 4;
    pub const RECORD_BYTES: usize = 6;
    pub const COUNT: usize = 8;
    pub const FLAGS: usize = 12;
    pub const BASE: usize = 16;
    pub const POWER_SCALE: usize = 20;
    pub const ORIGIN: usize = 24;
    pub const STEP: usize = 48;
    pub const RESERVED1: usize = 56;
}

/// Flag bit 0: the map is a caustic map (clear: indirect / global map).
const FLAG_CAUSTIC: u32 = 1;

/// Which photon map an image holds (header flag bit 0).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, serde::Serialize, serde::Deserialize)]
pub enum MapKind {
    /// The indirect (global) photon map.
    Indirect,
    /// The caustic photon map.
    Caustic,
}

/// A photon map built into Jensen's left-balanced heap order.
#[derive(Clone, Debug, PartialEq)]
pub struct PhotonMap {
    frame: PositionFrame,
    kind: MapKind,
    power_scale: f32,
    heap: Vec<Record>,
    source: Vec<u32>,
}

/// Size of the left subtree of a complete (left-balanced) binary tree of `n >= 1` nodes.
pub fn left_subtree_size(n: usize) -> usize {
    if n <= 1 {
        return 0;
    }
    // Levels 0..l-1 are full: 2^l - 1 <= n < 2^(l+1) - 1.
    let l = usize::BITS - 1 - (n + 1).leading_zeros();
    let full = (1usize << l) - 1;
    let last = n - full;
    let half = 1usize << (l - 1);
    (half - 1) + last.min(half)
}

/// The split axis for a set of positions: the axis of largest extent of their bounding box,
/// ties to the lower axis (x before y before z).
pub fn split_axis<I: IntoIterator<Item = [u16; 3]>>(coords: I) -> Axis {
    let mut lo = [u16::MAX; 3];
    let mut hi = [0u16; 3];
    for c in coords {
        for a in 0..3 {
            lo[a] = lo[a].min(c[a]);
            hi[a] = hi[a].max(c[a]);
        }
    }
    let ext = |a: usize| hi[a].saturating_sub(lo[a]);
    let mut best = 0;
    for a in 1..3 {
        if ext(a) > ext(best) {
            best = a;
        }
    }
    [Axis::X, Axis::Y, Axis::Z][best]
}

impl PhotonMap {
    /// Builds the left-balanced kd-tree. At each node with `m >= 2` photons: the split axis is
    /// [`split_axis`] of the node's photons; the photons are ordered by `(coordinate on that
    /// axis, original index)`; the node takes the one at rank [`left_subtree_size`]`(m)`, the
    /// lower ranks form the left subtree and the higher ones the right. A single photon is a
    /// leaf ([`Axis::Leaf`]). Deterministic: the same input gives the same tree.
    pub fn build(
        frame: PositionFrame,
        kind: MapKind,
        photons: Vec<Photon>,
    ) -> Result<PhotonMap, PhotonError> {
        let n = photons.len();
        if n > MAX_PHOTONS {
            return Err(PhotonError::TooManyPhotons {
                count: n,
                max: MAX_PHOTONS,
            });
        }
        let mut ids: Vec<u32> = (0..n as u32).collect();
        let mut slots: Vec<Option<(u32, Axis)>> = vec![None; n];
        build_rec(&photons, &mut ids, 1, &mut slots);
        let mut heap = Vec::with_capacity(n);
        let mut source = Vec::with_capacity(n);
        for (id, axis) in slots.into_iter().flatten() {
            heap.push(Record {
                photon: photons[id as usize],
                axis,
            });
            source.push(id);
        }
        debug_assert_eq!(heap.len(), n);
        Ok(PhotonMap {
            frame,
            kind,
            power_scale: 1.0,
            heap,
            source,
        })
    }

    /// Sets the header's `power_scale`: the factor by which stored photon powers must be
    /// multiplied to get scene units (e.g. the light's power divided by the number of emitted
    /// photons, so that the stored fp16 powers are near 1 and keep their 11 significant bits).
    /// Errors unless it is a positive normal f32.
    pub fn with_power_scale(mut self, scale: f32) -> Result<PhotonMap, PhotonError> {
        if !(scale.is_normal() && scale > 0.0) {
            return Err(PhotonError::Value {
                quantity: "power_scale",
                value: scale.into(),
                reason: "must be a positive normal f32",
            });
        }
        self.power_scale = scale;
        Ok(self)
    }

    /// Factor from stored photon power to scene units (header field, default 1).
    pub fn power_scale(&self) -> f32 {
        self.power_scale
    }

    /// Number of photons.
    pub fn len(&self) -> usize {
        self.heap.len()
    }

    /// Whether the map holds no photons.
    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    /// The position frame the photons are quantised in.
    pub fn frame(&self) -> PositionFrame {
        self.frame
    }

    /// Indirect or caustic.
    pub fn kind(&self) -> MapKind {
        self.kind
    }

    /// The records in heap order: `records()[i - 1]` is node `i`.
    pub fn records(&self) -> &[Record] {
        &self.heap
    }

    /// Index into the `build` input of the photon at heap node `node` (1-based).
    pub fn source_index(&self, node: usize) -> Option<u32> {
        node.checked_sub(1)
            .and_then(|i| self.source.get(i).copied())
    }

    /// The memory image: the 64-byte header, then the records in heap order.
    pub fn to_image(&self) -> Vec<u8> {
        let mut out = vec![0u8; HEADER_BYTES + self.heap.len() * RECORD_BYTES];
        out[hdr::MAGIC..hdr::MAGIC + 4].copy_from_slice(&IMAGE_MAGIC);
        out[hdr::VERSION..hdr::VERSION + 2].copy_from_slice(&IMAGE_VERSION.to_le_bytes());
        out[hdr::RECORD_BYTES..hdr::RECORD_BYTES + 2]
            .copy_from_slice(&(RECORD_BYTES as u16).to_le_bytes());
        out[hdr::COUNT..hdr::COUNT + 4].copy_from_slice(&(self.heap.len() as u32).to_le_bytes());
        let flags = match self.kind {
            MapKind::Indirect => 0,
            MapKind::Caustic => FLAG_CAUSTIC,
        };
        out[hdr::FLAGS..hdr::FLAGS + 4].copy_from_slice(&flags.to_le_bytes());
        out[hdr::BASE..hdr::BASE + 4].copy_from_slice(&(HEADER_BYTES as u32).to_le_bytes());
        out[hdr::POWER_SCALE..hdr::POWER_SCALE + 4]
            .copy_from_slice(&self.power_scale.to_le_bytes());
        let o = self.frame.origin();
        for a in 0..3 {
            let at = hdr::ORIGIN + 8 * a;
            out[at..at + 8].copy_from_slice(&o[a].to_le_bytes());
        }
        out[hdr::STEP..hdr::STEP + 8].copy_from_slice(&self.frame.step().to_le_bytes());
        for (i, r) in self.heap.iter().enumerate() {
            let at = HEADER_BYTES + i * RECORD_BYTES;
            out[at..at + RECORD_BYTES].copy_from_slice(&r.encode());
        }
        out
    }
}

fn build_rec(photons: &[Photon], ids: &mut [u32], node: usize, slots: &mut [Option<(u32, Axis)>]) {
    let m = ids.len();
    if m == 0 {
        return;
    }
    if m == 1 {
        slots[node - 1] = Some((ids[0], Axis::Leaf));
        return;
    }
    let axis = split_axis(ids.iter().map(|&i| photons[i as usize].coords()));
    let a = axis.index().unwrap_or(0);
    let rank = left_subtree_size(m);
    // Keys are unique (the original index breaks ties), so the unstable selection is
    // deterministic.
    ids.select_nth_unstable_by_key(rank, |&i| (photons[i as usize].coords()[a], i));
    slots[node - 1] = Some((ids[rank], axis));
    let (left, rest) = ids.split_at_mut(rank);
    build_rec(photons, left, 2 * node, slots);
    build_rec(photons, &mut rest[1..], 2 * node + 1, slots);
}

/// A parsed memory image: the header checked, the records read on demand.
///
/// [`MapView::parse`] checks only the header and the length (constant time), as the hardware
/// does before a gather; [`MapView::validate`] checks every record and the kd-tree order.
#[derive(Clone, Copy, Debug)]
pub struct MapView<'a> {
    bytes: &'a [u8],
    count: u64,
    frame: PositionFrame,
    kind: MapKind,
    power_scale: f32,
}

fn le_u16(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn le_u64(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

impl<'a> MapView<'a> {
    /// Checks the header (magic, version, record size, flags, base, power scale, reserved field,
    /// frame) and
    /// that the image is exactly `HEADER_BYTES + count * RECORD_BYTES` bytes.
    pub fn parse(bytes: &'a [u8]) -> Result<MapView<'a>, PhotonError> {
        if bytes.len() < HEADER_BYTES {
            return Err(PhotonError::ImageLength {
                needed: HEADER_BYTES as u64,
                got: bytes.len() as u64,
            });
        }
        let magic = &bytes[hdr::MAGIC..hdr::MAGIC + 4];
        if magic != IMAGE_MAGIC {
            return Err(PhotonError::Header {
                field: "magic",
                value: le_u32(bytes, hdr::MAGIC).into(),
                reason: "must be the bytes \"PMKD\"",
            });
        }
        let header_u = |field, value: u64, want: u64, reason| {
            if value == want {
                Ok(())
            } else {
                Err(PhotonError::Header {
                    field,
                    value,
                    reason,
                })
            }
        };
        header_u(
            "version",
            le_u16(bytes, hdr::VERSION).into(),
            IMAGE_VERSION.into(),
            "unsupported version (this reader knows version 1)",
        )?;
        header_u(
            "record_bytes",
            le_u16(bytes, hdr::RECORD_BYTES).into(),
            RECORD_BYTES as u64,
            "must be 16",
        )?;
        let flags = le_u32(bytes, hdr::FLAGS);
        if flags & !FLAG_CAUSTIC != 0 {
            return Err(PhotonError::Header {
                field: "flags",
                value: flags.into(),
                reason: "reserved flag bits (31:1) must be zero",
            });
        }
        header_u(
            "records_base",
            le_u32(bytes, hdr::BASE).into(),
            HEADER_BYTES as u64,
            "must be 64",
        )?;
        let scale_bits = le_u32(bytes, hdr::POWER_SCALE);
        let power_scale = f32::from_bits(scale_bits);
        if !(power_scale.is_normal() && power_scale > 0.0) {
            return Err(PhotonError::Header {
                field: "power_scale",
                value: scale_bits.into(),
                reason: "must be a positive normal f32",
            });
        }
        header_u(
            "reserved1",
            le_u64(bytes, hdr::RESERVED1),
            0,
            "must be zero",
        )?;
        let count = u64::from(le_u32(bytes, hdr::COUNT));
        if count > MAX_PHOTONS as u64 {
            return Err(PhotonError::Header {
                field: "count",
                value: count,
                reason: "exceeds 2^31 - 1",
            });
        }
        let needed = HEADER_BYTES as u64 + count * RECORD_BYTES as u64;
        if bytes.len() as u64 != needed {
            return Err(PhotonError::ImageLength {
                needed,
                got: bytes.len() as u64,
            });
        }
        let f = |at: usize| f64::from_le_bytes(le_u64(bytes, at).to_le_bytes());
        let origin = DVec3::new(f(hdr::ORIGIN), f(hdr::ORIGIN + 8), f(hdr::ORIGIN + 16));
        let frame = PositionFrame::from_origin_step(origin, f(hdr::STEP))?;
        let kind = if flags & FLAG_CAUSTIC != 0 {
            MapKind::Caustic
        } else {
            MapKind::Indirect
        };
        Ok(MapView {
            bytes,
            count,
            frame,
            kind,
            power_scale,
        })
    }

    /// Number of photons (nodes).
    pub fn len(&self) -> u64 {
        self.count
    }

    /// Whether the map is empty.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The position frame from the header.
    pub fn frame(&self) -> PositionFrame {
        self.frame
    }

    /// The map kind from the header.
    pub fn kind(&self) -> MapKind {
        self.kind
    }

    /// Factor from stored photon power to scene units, from the header.
    pub fn power_scale(&self) -> f32 {
        self.power_scale
    }

    /// Byte address of node `node`'s record (1-based), `HEADER_BYTES + (node - 1) * 16`.
    pub fn record_address(node: u64) -> u64 {
        HEADER_BYTES as u64 + (node.saturating_sub(1)) * RECORD_BYTES as u64
    }

    /// Decodes the record of heap node `node` (1-based).
    pub fn record(&self, node: u64) -> Result<Record, PhotonError> {
        if node == 0 || node > self.count {
            return Err(PhotonError::Tree {
                node,
                reason: format!("no such node (the map has {} nodes)", self.count),
            });
        }
        let at = Self::record_address(node) as usize;
        Record::decode(&self.bytes[at..at + RECORD_BYTES]).map_err(|e| PhotonError::Record {
            node,
            source: Box::new(e),
        })
    }

    /// Checks every record: it decodes; its axis is [`Axis::Leaf`] exactly when the node has no
    /// children (`2 node > count`); and it lies within the half-spaces of all its ancestors
    /// (left subtree `<=` split coordinate `<=` right subtree, on each ancestor's axis).
    pub fn validate(&self) -> Result<(), PhotonError> {
        if self.count == 0 {
            return Ok(());
        }
        let mut stack: Vec<(u64, [u16; 3], [u16; 3])> = vec![(1, [0; 3], [u16::MAX; 3])];
        while let Some((node, lo, hi)) = stack.pop() {
            let rec = self.record(node)?;
            let c = rec.photon.coords();
            for a in 0..3 {
                if c[a] < lo[a] || c[a] > hi[a] {
                    return Err(PhotonError::Tree {
                        node,
                        reason: format!(
                            "coordinate {} = {} lies outside {}..={} set by its ancestors' splits",
                            ["x", "y", "z"][a],
                            c[a],
                            lo[a],
                            hi[a]
                        ),
                    });
                }
            }
            let has_children = 2 * node <= self.count;
            match (rec.axis.index(), has_children) {
                (None, false) => {}
                (Some(a), true) => {
                    let mut lhi = hi;
                    lhi[a] = c[a];
                    stack.push((2 * node, lo, lhi));
                    if 2 * node < self.count {
                        let mut rlo = lo;
                        rlo[a] = c[a];
                        stack.push((2 * node + 1, rlo, hi));
                    }
                }
                (None, true) => return Err(shape_error(node, true)),
                (Some(_), false) => return Err(shape_error(node, false)),
            }
        }
        Ok(())
    }

    /// All records in heap order (decoding each).
    pub fn records(&self) -> Result<Vec<Record>, PhotonError> {
        (1..=self.count).map(|i| self.record(i)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn left_sizes() {
        let want = [0, 0, 1, 1, 2, 3, 3, 3, 4, 5, 6, 7, 7, 7, 7, 7, 8];
        for (n, &w) in want.iter().enumerate() {
            assert_eq!(left_subtree_size(n), w, "n = {n}");
        }
        // The right subtree is never larger and both are complete.
        for n in 1..2000 {
            let l = left_subtree_size(n);
            assert!(n - 1 - l <= l);
        }
    }

    #[test]
    fn split_axis_ties() {
        assert_eq!(split_axis([[0, 0, 0], [5, 5, 5]]), Axis::X);
        assert_eq!(split_axis([[0, 0, 0], [4, 5, 5]]), Axis::Y);
        assert_eq!(split_axis([[0, 0, 0], [4, 4, 5]]), Axis::Z);
        assert_eq!(split_axis([[7, 7, 7], [7, 7, 7]]), Axis::X);
    }
}
