//! Bounding volume hierarchy over the scene's primitives (behavioural model of the ray caster's
//! traversal).
//!
//! Build: top-down surface-area heuristic, sweeping every split position of the primitives
//! ordered by (centroid on an axis, primitive index) on all three axes, each side keeping at
//! least an eighth of the node; leaves of at most [`LEAF_SIZE`] primitives. The build is a pure
//! function of the primitive list, so every run gives the same tree.
//!
//! Traversal returns exactly what [`brute_force`](super::geometry::brute_force) returns: the
//! nearest hit, ties in `t` going to the lower primitive index. Node boxes are padded so that
//! rounding in the slab test can never cull a primitive the per-primitive test would hit.

use glam::Vec3;

use super::geometry::{Hit, Primitive, Ray, EDGE_EPSILON};

/// Largest number of primitives in a leaf.
pub const LEAF_SIZE: usize = 4;

/// Traversal stack entries. Every split leaves at least an eighth of a node's primitives on
/// each side, so the depth is at most log_{8/7}(n) + 1 (about 167 for 2^32 primitives); a
/// traversal stack holds at most depth + 1 entries.
const STACK: usize = 256;

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: Vec3,
    hi: Vec3,
    /// Leaf: index of the first entry in `order`; interior: index of the right child (the left
    /// child is the next node).
    start: u32,
    /// Number of primitives of a leaf; 0 for an interior node.
    count: u32,
}

/// A BVH owning a copy of the primitives it was built over.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    /// Primitive indices in leaf order.
    order: Vec<u32>,
    prims: Vec<Primitive>,
}

/// Bounds of one primitive, padded for the traversal's rounding (see the module doc).
fn padded_bounds(p: &Primitive) -> (Vec3, Vec3) {
    let (lo, hi) = p.bounds();
    let size = (hi - lo).max_element();
    let magnitude = lo.abs().max(hi.abs()).max_element();
    // Triangles are accepted EDGE_EPSILON (barycentric) outside their edges: cover that, plus a
    // few ulps of the coordinates.
    let pad = 4.0 * EDGE_EPSILON * size + 1.0e-6 * magnitude + f32::MIN_POSITIVE;
    (lo - pad, hi + pad)
}

/// Ray data precomputed once per traversal.
struct RayPre {
    origin: Vec3,
    inv: Vec3,
    zero: [bool; 3],
}

impl RayPre {
    fn new(ray: &Ray) -> Self {
        Self {
            origin: ray.origin,
            inv: ray.dir.recip(),
            zero: [ray.dir.x == 0.0, ray.dir.y == 0.0, ray.dir.z == 0.0],
        }
    }

    /// Entry parameter of the ray into `lo..hi` within `t_min..=t_max`, conservatively widened.
    fn slab(&self, lo: Vec3, hi: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
        let mut near = t_min;
        let mut far = t_max;
        for a in 0..3 {
            let o = self.origin[a];
            if self.zero[a] {
                if o < lo[a] || o > hi[a] {
                    return None;
                }
                continue;
            }
            let t0 = (lo[a] - o) * self.inv[a];
            let t1 = (hi[a] - o) * self.inv[a];
            let (t0, t1) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
            // Widen by a relative 2^-20 against rounding of the slab arithmetic.
            let t0 = t0 - t0.abs() * 1.0e-6;
            let t1 = t1 + t1.abs() * 1.0e-6;
            if t0 > near {
                near = t0;
            }
            if t1 < far {
                far = t1;
            }
            // NaN (0 * inf cannot happen: zero directions are handled above) would fail here.
            if near.partial_cmp(&far).is_none_or(|o| o.is_gt()) {
                return None;
            }
        }
        Some(near)
    }
}

impl Bvh {
    /// Builds the hierarchy over `prims` (which are copied). Hit indices are indices into
    /// `prims`.
    pub fn build(prims: &[Primitive]) -> Self {
        let bounds: Vec<(Vec3, Vec3)> = prims.iter().map(padded_bounds).collect();
        let centroids: Vec<Vec3> = prims
            .iter()
            .map(|p| {
                let (lo, hi) = p.bounds();
                (lo + hi) * 0.5
            })
            .collect();
        let mut order: Vec<u32> = (0..prims.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * prims.len().div_ceil(LEAF_SIZE) + 1);
        if !prims.is_empty() {
            build_node(&mut nodes, &mut order, 0, &bounds, &centroids);
        }
        Self {
            nodes,
            order,
            prims: prims.to_vec(),
        }
    }

    /// The primitives (in their original order).
    pub fn primitives(&self) -> &[Primitive] {
        &self.prims
    }

    /// Number of nodes of the tree.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Depth of the tree (1 for a single leaf, 0 when empty).
    pub fn depth(&self) -> usize {
        fn depth(nodes: &[Node], i: usize) -> usize {
            let n = &nodes[i];
            if n.count > 0 {
                1
            } else {
                1 + depth(nodes, i + 1).max(depth(nodes, n.start as usize))
            }
        }
        if self.nodes.is_empty() {
            0
        } else {
            depth(&self.nodes, 0)
        }
    }

    /// Nearest hit with `t_min < t < t_max`; ties in `t` go to the lower primitive index, so the
    /// result equals [`brute_force`](super::geometry::brute_force) over the same primitives.
    pub fn intersect(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        let pre = RayPre::new(ray);
        let mut best: Option<(f32, u32)> = None;
        // (node, entry parameter); at most depth + 1 entries (see STACK).
        let mut stack = [(0u32, 0.0f32); STACK];
        let mut top = 0;
        if self.nodes.is_empty() {
            return None;
        }
        if let Some(t) = self.entry(&pre, 0, t_min, t_max) {
            stack[0] = (0, t);
            top = 1;
        }
        while top > 0 {
            top -= 1;
            let (i, entry) = stack[top];
            let limit = best.map_or(t_max, |(t, _)| t);
            if entry > limit {
                continue;
            }
            let node = &self.nodes[i as usize];
            if node.count > 0 {
                let start = node.start as usize;
                for &p in &self.order[start..start + node.count as usize] {
                    if let Some(t) = self.prims[p as usize].intersect(ray, t_min, t_max) {
                        let better = match best {
                            None => true,
                            Some((bt, bp)) => t < bt || (t == bt && p < bp),
                        };
                        if better {
                            best = Some((t, p));
                        }
                    }
                }
            } else {
                let (l, r) = (i + 1, node.start);
                let tl = self.entry(&pre, l, t_min, limit);
                let tr = self.entry(&pre, r, t_min, limit);
                // Push the farther child first so the nearer one is visited first.
                let mut push = |n: u32, t: f32| {
                    stack[top] = (n, t);
                    top += 1;
                };
                match (tl, tr) {
                    (Some(a), Some(b)) if a <= b => {
                        push(r, b);
                        push(l, a);
                    }
                    (Some(a), Some(b)) => {
                        push(l, a);
                        push(r, b);
                    }
                    (Some(a), None) => push(l, a),
                    (None, Some(b)) => push(r, b),
                    (None, None) => {}
                }
            }
        }
        best.map(|(t, p)| self.prims[p as usize].hit(p, ray, t))
    }

    fn entry(&self, pre: &RayPre, node: u32, t_min: f32, t_max: f32) -> Option<f32> {
        let n = &self.nodes[node as usize];
        pre.slab(n.lo, n.hi, t_min, t_max)
    }

    /// Whether anything is hit with `t_min < t < t_max` (any hit, not the nearest; for shadow
    /// rays). Equals `self.intersect(ray, t_min, t_max).is_some()`.
    pub fn occluded_between(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        let pre = RayPre::new(ray);
        let mut stack = [0u32; STACK];
        let mut top = usize::from(!self.nodes.is_empty());
        while top > 0 {
            top -= 1;
            let i = stack[top];
            let node = &self.nodes[i as usize];
            if pre.slab(node.lo, node.hi, t_min, t_max).is_none() {
                continue;
            }
            if node.count > 0 {
                let start = node.start as usize;
                let hit = self.order[start..start + node.count as usize]
                    .iter()
                    .any(|&p| {
                        self.prims[p as usize]
                            .intersect(ray, t_min, t_max)
                            .is_some()
                    });
                if hit {
                    return true;
                }
            } else {
                stack[top] = node.start;
                stack[top + 1] = i + 1;
                top += 2;
            }
        }
        false
    }

    /// Shadow-ray test: whether anything is hit with `0 < t < t_max`. The caller offsets the
    /// origin (or uses [`Bvh::occluded_between`] with a positive `t_min`) to avoid hitting the
    /// surface the ray starts on.
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.occluded_between(ray, 0.0, t_max)
    }
}

/// Builds the subtree over `order[..]` (the slice starts at `offset` in the full order).
fn build_node(
    nodes: &mut Vec<Node>,
    order: &mut [u32],
    offset: usize,
    bounds: &[(Vec3, Vec3)],
    centroids: &[Vec3],
) -> u32 {
    let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    let (mut clo, mut chi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for &p in order.iter() {
        let (a, b) = bounds[p as usize];
        lo = lo.min(a);
        hi = hi.max(b);
        clo = clo.min(centroids[p as usize]);
        chi = chi.max(centroids[p as usize]);
    }
    let index = nodes.len() as u32;
    let n = order.len();
    let spread = (chi - clo).max_element();
    if n <= LEAF_SIZE || spread.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        nodes.push(Node {
            lo,
            hi,
            start: offset as u32,
            count: n as u32,
        });
        return index;
    }
    // Surface-area heuristic over every split position of the primitives sorted by centroid
    // (ties by index) on each axis, restricted to the middle three quarters so the depth stays
    // logarithmic. Cost = area(left) * |left| + area(right) * |right|; ties go to the lower axis,
    // then the lower position. f64 sums keep the comparison exact enough to be stable.
    let lo_split = (n / 8).max(1);
    let hi_split = n - lo_split;
    let mut best: Option<(f64, usize, usize)> = None;
    let mut suffix = vec![0.0f64; n + 1];
    for axis in 0..3 {
        sort_axis(order, centroids, axis);
        let (mut a, mut b) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for i in (0..n).rev() {
            let (pa, pb) = bounds[order[i] as usize];
            a = a.min(pa);
            b = b.max(pb);
            suffix[i] = half_area(a, b);
        }
        let (mut a, mut b) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for i in 1..n {
            let (pa, pb) = bounds[order[i - 1] as usize];
            a = a.min(pa);
            b = b.max(pb);
            if i < lo_split || i > hi_split {
                continue;
            }
            let cost = half_area(a, b) * i as f64 + suffix[i] * (n - i) as f64;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, i));
            }
        }
    }
    let (_, axis, mid) = best.unwrap_or((0.0, 0, n / 2));
    sort_axis(order, centroids, axis);
    nodes.push(Node {
        lo,
        hi,
        start: 0,
        count: 0,
    });
    let (left, right) = order.split_at_mut(mid);
    build_node(nodes, left, offset, bounds, centroids);
    let r = build_node(nodes, right, offset + mid, bounds, centroids);
    nodes[index as usize].start = r;
    index
}

/// Sorts primitive indices by centroid on `axis`, ties by index (a total, deterministic order).
fn sort_axis(order: &mut [u32], centroids: &[Vec3], axis: usize) {
    order.sort_unstable_by(|&a, &b| {
        centroids[a as usize][axis]
            .total_cmp(&centroids[b as usize][axis])
            .then(a.cmp(&b))
    });
}

/// Half the surface area of the box `a..b`, in f64.
fn half_area(a: Vec3, b: Vec3) -> f64 {
    let d = (b - a).as_dvec3();
    d.x * d.y + d.y * d.z + d.z * d.x
}

#[cfg(test)]
mod tests {
    use super::super::geometry::{brute_force, Shape, Sphere, Triangle};
    use super::*;

    /// A deterministic pseudo-random stream (xorshift) for the unit test.
    fn stream(mut s: u64) -> impl FnMut() -> f32 {
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        }
    }

    #[test]
    fn matches_brute_force_on_a_soup() {
        let mut r = stream(0x9E37_79B9_7F4A_7C15);
        let mut prims = Vec::new();
        for i in 0..2000 {
            let c = Vec3::new(r(), r(), r()) * 4.0 - 2.0;
            let shape = if i % 5 == 0 {
                Shape::Sphere(Sphere {
                    centre: c,
                    radius: 0.05 + 0.2 * r(),
                })
            } else {
                let d = |r: &mut dyn FnMut() -> f32| Vec3::new(r(), r(), r()) * 0.6 - 0.3;
                Shape::Triangle(Triangle::new(c, c + d(&mut r), c + d(&mut r)))
            };
            prims.push(Primitive {
                shape,
                material: i % 3,
                light: None,
            });
        }
        let bvh = Bvh::build(&prims);
        assert!(bvh.depth() < 20);
        let mut hits = 0;
        for _ in 0..2000 {
            let o = Vec3::new(r(), r(), r()) * 6.0 - 3.0;
            let d = Vec3::new(r(), r(), r()) * 2.0 - 1.0;
            let ray = Ray::new(o, d);
            let a = bvh.intersect(&ray, 0.0, f32::INFINITY);
            let b = brute_force(&prims, &ray, 0.0, f32::INFINITY);
            assert_eq!(a, b);
            hits += usize::from(a.is_some());
            assert_eq!(
                bvh.occluded(&ray, 1.0),
                bvh.intersect(&ray, 0.0, 1.0).is_some()
            );
        }
        assert!(hits > 100, "{hits}");
        assert!(Bvh::build(&[])
            .intersect(&Ray::new(Vec3::ZERO, Vec3::X), 0.0, 1.0)
            .is_none());
    }
}
