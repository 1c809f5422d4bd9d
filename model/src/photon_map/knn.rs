//! kNN gather over a photon-map image with integer traversal (seed section 7.3.4; see
//! `docs/photon_map.md`, "Gather").
//!
//! Acceptance of a photon `p` for a query at `x` with normal `n` (all integer):
//!
//! 1. radius: `d2 = |p - x|^2 <= max_radius^2` (u64, in steps^2);
//! 2. front-facing (if enabled): `dot(omega_q14, n_q14) < 0`, i.e. `dot(-omega_in, n) > 0`;
//! 3. disc (if enabled): `256 |dot(p - x, n_q14)| <= disc_q8 * max_radius * 16384`, i.e. the
//!    photon lies within `disc_q8 / 256` of the maximum radius of the tangent plane at `x`.
//!
//! Among the accepted photons the result is the `k` smallest by `(d2, heap index)`; the
//! traversal prunes a deferred subtree only when its splitting-plane distance squared exceeds the
//! current bound (the `k`-th `d2` once `k` are held, `max_radius^2` before), so it returns exactly
//! what [`gather_brute_force`] returns.

use glam::Vec3;

use super::kdtree::{shape_error, MapView};
use super::record::{q14, Photon, Record, Q14_ONE, RECORD_BYTES};
use super::PhotonError;
use crate::num::{QDir, QPos};

/// A unit normal in Q1.14 integers (`16384` = 1.0), as the integer checks use it.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, serde::Serialize, serde::Deserialize)]
pub struct IntNormal([i32; 3]);

impl IntNormal {
    /// `round_even(n / |n| * 16384)` per component, normalised in f64. Errors on a non-finite or
    /// zero vector.
    pub fn from_vec3(n: Vec3) -> Result<IntNormal, PhotonError> {
        let d = n.as_dvec3();
        if !d.is_finite() {
            return Err(PhotonError::Value {
                quantity: "normal",
                value: f64::NAN,
                reason: "components must be finite",
            });
        }
        let len = d.length();
        if len == 0.0 || !len.is_finite() {
            return Err(PhotonError::Value {
                quantity: "normal",
                value: len,
                reason: "length must be non-zero and finite",
            });
        }
        let u = d / len;
        Ok(IntNormal([q14(u.x), q14(u.y), q14(u.z)]))
    }

    /// The normal of a [`QDir`] code (decoded, then rounded to Q1.14).
    pub fn from_qdir(d: QDir) -> IntNormal {
        let u = d.decode();
        IntNormal([q14(u.x), q14(u.y), q14(u.z)])
    }

    /// A normal from Q1.14 components as the hardware computes them
    /// ([`crate::gatherer::datapath::dir_q14`]).
    pub fn from_q14(c: [i32; 3]) -> IntNormal {
        IntNormal(c)
    }

    /// The Q1.14 components.
    pub fn components(self) -> [i32; 3] {
        self.0
    }

    /// As an f32 vector (components / 16384).
    pub fn to_vec3(self) -> Vec3 {
        let s = 1.0 / Q14_ONE as f32;
        Vec3::new(
            self.0[0] as f32 * s,
            self.0[1] as f32 * s,
            self.0[2] as f32 * s,
        )
    }
}

/// The normal-check rule of a gather (see the module documentation).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, serde::Serialize, serde::Deserialize)]
pub struct NormalCheck {
    /// Require `dot(-omega_in, n) > 0` (the photon arrived from n's hemisphere).
    pub front_facing: bool,
    /// Disc check: `|dot(p - x, n)| <= disc_q8 / 256 * max_radius`; `None` disables it.
    pub disc_q8: Option<u16>,
}

impl NormalCheck {
    /// Default disc thickness: a quarter of the maximum radius (64 / 256).
    pub const DEFAULT_DISC_Q8: u16 = 64;
    /// No normal checks (pure kNN).
    pub const NONE: NormalCheck = NormalCheck {
        front_facing: false,
        disc_q8: None,
    };
}

impl Default for NormalCheck {
    /// Front-facing check on, disc of a quarter of the maximum radius.
    fn default() -> Self {
        NormalCheck {
            front_facing: true,
            disc_q8: Some(Self::DEFAULT_DISC_Q8),
        }
    }
}

/// How the traversal bounds a deferred far subtree before reading it.
#[derive(
    Clone, Copy, PartialEq, Eq, Hash, Debug, Default, serde::Serialize, serde::Deserialize,
)]
pub enum Pruning {
    /// Jensen / SaarCOR: the squared distance to the one splitting plane, `delta^2`.
    #[default]
    Plane,
    /// Arya-Mount incremental distance: the squared distance from the query to the subtree's
    /// cell (the box cut out by all its ancestors' planes), kept per stack entry as three
    /// per-axis offsets and their sum of squares. Never smaller than `Plane`'s bound, so it reads
    /// at most as many records; still integer.
    Cell,
    /// Not the hardware's (a functional option of the bandwidth study, issue 11): Arya-Mount
    /// priority search. The `Cell` bound, but the deferred subtrees wait in a min-heap by
    /// `(bound^2, node)` instead of a stack, so the nearest pending cell is always entered next
    /// and the `k`-th distance shrinks as early as the tree allows. Same result, fewer reads.
    BestFirst,
}

/// A gather request.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, serde::Serialize, serde::Deserialize)]
pub struct Query {
    /// Gather position `x`.
    pub pos: QPos,
    /// Surface normal at `x`.
    pub normal: IntNormal,
    /// Number of photons wanted.
    pub k: usize,
    /// Maximum search radius in position steps (inclusive: `d2 <= max_radius^2`).
    pub max_radius: u32,
    /// Normal checks.
    pub check: NormalCheck,
    /// Subtree bound used by the traversal (does not change the result, only the work).
    pub pruning: Pruning,
}

impl Query {
    /// A query with the default [`NormalCheck`].
    pub fn new(pos: QPos, normal: Vec3, k: usize, max_radius: u32) -> Result<Query, PhotonError> {
        Ok(Query {
            pos,
            normal: IntNormal::from_vec3(normal)?,
            k,
            max_radius,
            check: NormalCheck::default(),
            pruning: Pruning::Plane,
        })
    }

    /// `max_radius^2` in steps^2.
    pub fn max_radius2(&self) -> u64 {
        u64::from(self.max_radius) * u64::from(self.max_radius)
    }
}

/// One of the k nearest photons.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, serde::Serialize, serde::Deserialize)]
pub struct Neighbour {
    /// 1-based heap index of the photon's node.
    pub node: u64,
    /// Squared distance to the query in steps^2.
    pub dist2: u64,
    /// The photon.
    pub photon: Photon,
}

/// Work done by one gather.
#[derive(
    Clone, Copy, PartialEq, Eq, Hash, Debug, Default, serde::Serialize, serde::Deserialize,
)]
pub struct GatherCounters {
    /// Records read from the image (each one's distance and normal checks are evaluated).
    pub photons_examined: u64,
    /// Image bytes read: `photons_examined * RECORD_BYTES` (the header is read once per map, not
    /// per gather, and is not counted).
    pub bytes_read: u64,
    /// Nodes reached by the traversal: the examined ones plus the deferred subtrees dropped
    /// without reading their root (`subtrees_culled`).
    pub nodes_visited: u64,
    /// Deferred far subtrees dropped at pop time because their plane distance^2 exceeded the
    /// bound.
    pub subtrees_culled: u64,
    /// Examined photons rejected because `d2 > max_radius^2`.
    pub rejected_radius: u64,
    /// Examined photons within the radius rejected by the normal checks.
    pub rejected_normal: u64,
    /// Photons inserted into the sorted list (including ones later displaced).
    pub inserted: u64,
    /// Largest number of deferred subtrees on the stack at any time.
    pub max_stack_depth: u64,
}

/// The result of a gather.
#[derive(Clone, PartialEq, Eq, Hash, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct GatherResult {
    /// The accepted photons, at most `k`, ascending by `(dist2, node)`.
    pub neighbours: Vec<Neighbour>,
    /// Final search radius^2: the k-th `dist2` if `k` photons were found, else `max_radius^2`.
    pub radius2: u64,
    /// Work counters.
    pub counters: GatherCounters,
}

/// Random access to the records of a heap (the gatherer's memory port). [`MapView`] implements
/// it; a cache model or an instrumented reader can wrap it.
pub trait NodeReader {
    /// Number of nodes.
    fn node_count(&self) -> u64;
    /// The record of node `node` (1-based).
    fn read(&self, node: u64) -> Result<Record, PhotonError>;
}

impl NodeReader for MapView<'_> {
    fn node_count(&self) -> u64 {
        self.len()
    }
    fn read(&self, node: u64) -> Result<Record, PhotonError> {
        self.record(node)
    }
}

/// Squared integer distance between two positions (steps^2, at most 3 x 65535^2).
pub fn dist2(a: [u16; 3], b: [u16; 3]) -> u64 {
    (0..3)
        .map(|i| {
            let d = i64::from(a[i]) - i64::from(b[i]);
            (d * d) as u64
        })
        .sum()
}

/// Whether a photon within the radius passes the query's normal checks.
pub fn passes_normal_check(q: &Query, photon: &Photon) -> bool {
    let n = q.normal.0;
    if q.check.front_facing {
        let w = photon.dir().to_q14();
        let dot: i64 = (0..3).map(|i| i64::from(w[i]) * i64::from(n[i])).sum();
        if dot >= 0 {
            return false;
        }
    }
    if let Some(disc) = q.check.disc_q8 {
        let p = photon.coords();
        let x = [q.pos.x, q.pos.y, q.pos.z];
        let dot: i128 = (0..3)
            .map(|i| (i128::from(p[i]) - i128::from(x[i])) * i128::from(n[i]))
            .sum();
        let lhs = dot.abs() * 256;
        let rhs = i128::from(disc) * i128::from(q.max_radius) * i128::from(Q14_ONE);
        if lhs > rhs {
            return false;
        }
    }
    true
}

/// The sorted k-nearest list (insertion into ascending `(dist2, node)` order).
struct Nearest {
    k: usize,
    max2: u64,
    list: Vec<Neighbour>,
}

impl Nearest {
    fn bound(&self) -> u64 {
        if self.list.len() == self.k {
            self.list.last().map_or(self.max2, |n| n.dist2)
        } else {
            self.max2
        }
    }

    fn offer(&mut self, n: Neighbour) -> bool {
        let key = (n.dist2, n.node);
        if self.list.len() == self.k {
            match self.list.last() {
                Some(last) if key < (last.dist2, last.node) => {
                    self.list.pop();
                }
                _ => return false,
            }
        }
        let at = self.list.partition_point(|e| (e.dist2, e.node) < key);
        self.list.insert(at, n);
        true
    }
}

/// Examines one record: radius and normal checks, then the sorted list.
fn examine(q: &Query, near: &mut Nearest, c: &mut GatherCounters, node: u64, rec: &Record) {
    let d2 = dist2(rec.photon.coords(), [q.pos.x, q.pos.y, q.pos.z]);
    if d2 > near.max2 {
        c.rejected_radius += 1;
    } else if !passes_normal_check(q, &rec.photon) {
        c.rejected_normal += 1;
    } else if near.offer(Neighbour {
        node,
        dist2: d2,
        photon: rec.photon,
    }) {
        c.inserted += 1;
    }
}

fn finish(near: Nearest, counters: GatherCounters) -> GatherResult {
    let radius2 = near.bound();
    GatherResult {
        neighbours: near.list,
        radius2,
        counters,
    }
}

/// kNN gather over a parsed image (see [`gather_with`]).
pub fn gather(map: &MapView<'_>, q: &Query) -> Result<GatherResult, PhotonError> {
    gather_with(map, q)
}

/// kNN gather over any [`NodeReader`]: an iterative depth-first traversal with a stack of
/// deferred far subtrees.
///
/// At node `i` the record is read (one photon examined), the photon is tested, and if the node
/// has children (`2i <= n`): `delta = x[axis] - p[axis]` (integer); the near child is `2i` if
/// `delta <= 0`, else `2i + 1`; the far child (if it exists) is pushed with its bound, and the
/// traversal continues into the near child (if it exists), else pops. A popped subtree is
/// dropped if its bound (`delta^2`, or the cell distance^2 with [`Pruning::Cell`]) exceeds the
/// current bound. Errors on an unreadable record or a record whose axis disagrees with the heap
/// shape (leaf code on an inner node or vice versa).
pub fn gather_with<R: NodeReader + ?Sized>(
    reader: &R,
    q: &Query,
) -> Result<GatherResult, PhotonError> {
    if q.pruning == Pruning::BestFirst {
        return gather_best_first(reader, q);
    }
    let n = reader.node_count();
    let mut near = Nearest {
        k: q.k,
        max2: q.max_radius2(),
        list: Vec::with_capacity(q.k.min(1024) + 1),
    };
    let mut c = GatherCounters::default();
    if n == 0 || q.k == 0 {
        return Ok(finish(near, c));
    }
    let x = [q.pos.x, q.pos.y, q.pos.z];
    // Deferred far subtrees: (node, bound^2, per-axis cell offsets for `Pruning::Cell`).
    let mut stack: Vec<(u64, u64, [u64; 3])> = Vec::with_capacity(64);
    let mut next = Some(1u64);
    // Cell distance^2 and per-axis offsets of the subtree being entered.
    let (mut cur2, mut cur_off) = (0u64, [0u64; 3]);
    loop {
        let node = match next.take() {
            Some(node) => {
                c.nodes_visited += 1;
                node
            }
            None => match stack.pop() {
                None => break,
                Some((node, bound2, off)) => {
                    c.nodes_visited += 1;
                    if bound2 > near.bound() {
                        c.subtrees_culled += 1;
                        continue;
                    }
                    (cur2, cur_off) = (bound2, off);
                    node
                }
            },
        };
        let (near_child, far) = visit(reader, q, &x, (node, cur2, cur_off), &mut near, &mut c)?;
        if let Some(f) = far {
            let entry = match q.pruning {
                Pruning::Plane => (f.node, f.plane2, cur_off),
                Pruning::Cell | Pruning::BestFirst => (f.node, f.cell2, f.off),
            };
            stack.push(entry);
            c.max_stack_depth = c.max_stack_depth.max(stack.len() as u64);
        }
        next = near_child;
    }
    Ok(finish(near, c))
}

/// The far child of a visited node: its bounds (the splitting plane's `delta^2`, and the cell
/// distance^2 with its per-axis offsets).
struct Far {
    node: u64,
    plane2: u64,
    cell2: u64,
    off: [u64; 3],
}

/// Visit `node` (entered with cell distance^2 `cur2` and offsets `off`): read and examine its
/// record, and return its near child (searched next) and its far child (deferred), each if it
/// exists. The step both traversals share.
fn visit<R: NodeReader + ?Sized>(
    reader: &R,
    q: &Query,
    x: &[u16; 3],
    (node, cur2, off): (u64, u64, [u64; 3]),
    near: &mut Nearest,
    c: &mut GatherCounters,
) -> Result<(Option<u64>, Option<Far>), PhotonError> {
    let n = reader.node_count();
    let rec = reader.read(node)?;
    c.photons_examined += 1;
    c.bytes_read += RECORD_BYTES as u64;
    examine(q, near, c, node, &rec);
    match (rec.axis.index(), 2 * node <= n) {
        (None, false) => Ok((None, None)),
        (Some(a), true) => {
            let delta = i64::from(x[a]) - i64::from(rec.photon.coords()[a]);
            let (near_child, far_child) = if delta <= 0 {
                (2 * node, 2 * node + 1)
            } else {
                (2 * node + 1, 2 * node)
            };
            let far = (far_child <= n).then(|| {
                let d = delta.unsigned_abs();
                let mut far_off = off;
                let old = far_off[a];
                far_off[a] = d;
                Far {
                    node: far_child,
                    plane2: d * d,
                    cell2: cur2 - old * old + d * d,
                    off: far_off,
                }
            });
            Ok(((near_child <= n).then_some(near_child), far))
        }
        (None, true) => Err(shape_error(node, true)),
        (Some(_), false) => Err(shape_error(node, false)),
    }
}

/// [`Pruning::BestFirst`]: the traversal of [`gather_with`] with the `Cell` bound, but a popped
/// entry is the pending subtree of least `(bound^2, node)` (a binary heap, deterministic). From a
/// node the search continues into the near child at once (its cell distance equals the node's,
/// the least pending); the far child is deferred with its cell distance. A deferred subtree is
/// dropped when its bound exceeds the current one (`k`-th `d2` once `k` are held); since
/// entries leave the heap in ascending bound, the first dropped one ends the search (every later
/// bound is at least as large). Counters as in [`gather_with`] (`subtrees_culled` counts the
/// entries left when the search ends; `max_stack_depth` the largest heap).
fn gather_best_first<R: NodeReader + ?Sized>(
    reader: &R,
    q: &Query,
) -> Result<GatherResult, PhotonError> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let n = reader.node_count();
    let mut near = Nearest {
        k: q.k,
        max2: q.max_radius2(),
        list: Vec::with_capacity(q.k.min(1024) + 1),
    };
    let mut c = GatherCounters::default();
    if n == 0 || q.k == 0 {
        return Ok(finish(near, c));
    }
    let x = [q.pos.x, q.pos.y, q.pos.z];
    let mut heap: BinaryHeap<Reverse<(u64, u64, [u64; 3])>> = BinaryHeap::with_capacity(64);
    // Entries (bound^2, node, per-axis cell offsets): the heap orders by bound, then node.
    let mut next = Some((0u64, 1u64, [0u64; 3]));
    loop {
        let (cur2, node, off) = match next.take() {
            Some(e) => e,
            None => match heap.pop() {
                None => break,
                Some(Reverse(e)) => {
                    if e.0 > near.bound() {
                        // Every pending bound is >= this one: all are dropped unread.
                        c.subtrees_culled += 1 + heap.len() as u64;
                        c.nodes_visited += 1 + heap.len() as u64;
                        break;
                    }
                    e
                }
            },
        };
        c.nodes_visited += 1;
        let (near_child, far) = visit(reader, q, &x, (node, cur2, off), &mut near, &mut c)?;
        if let Some(f) = far {
            heap.push(Reverse((f.cell2, f.node, f.off)));
            c.max_stack_depth = c.max_stack_depth.max(heap.len() as u64);
        }
        next = near_child.map(|nc| (cur2, nc, off));
    }
    Ok(finish(near, c))
}

/// The reference: examines every record in heap order with the same acceptance rules and the
/// same sorted list. Its neighbours and `radius2` equal [`gather`]'s on a valid image; its
/// counters count every node.
pub fn gather_brute_force(map: &MapView<'_>, q: &Query) -> Result<GatherResult, PhotonError> {
    let mut near = Nearest {
        k: q.k,
        max2: q.max_radius2(),
        list: Vec::new(),
    };
    let mut c = GatherCounters::default();
    if q.k == 0 {
        return Ok(finish(near, c));
    }
    for node in 1..=map.len() {
        let rec = map.record(node)?;
        c.photons_examined += 1;
        c.nodes_visited += 1;
        c.bytes_read += RECORD_BYTES as u64;
        examine(q, &mut near, &mut c, node, &rec);
    }
    Ok(finish(near, c))
}
