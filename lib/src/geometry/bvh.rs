//! A bounding-volume hierarchy over a mesh's triangles for closest-point queries.
//!
//! The tree is built with a binned surface-area heuristic over triangle centroids and
//! stored as a flat, depth-first array of nodes (the left child of an inner node follows
//! it directly). Leaves hold up to `MAX_LEAF` (4) triangles whose corners are copied into a
//! leaf-ordered array, so a query touches contiguous memory. A closest-point query walks
//! the tree nearer child first and skips every box farther away than the best hit so far,
//! which makes it about `O(log n)` for points near the surface.

use crate::mesh::Mesh;
use glam::Vec3;
use rayon::prelude::*;

/// The closest point on a mesh to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestHit {
    /// The face the closest point lies on.
    pub face: u32,
    /// Its barycentric coordinates on that face (they sum to 1).
    pub bary: Vec3,
    /// The closest point.
    pub point: Vec3,
    /// Squared distance from the query to `point`.
    pub distance_sq: f32,
}

/// Most triangles in one leaf.
const MAX_LEAF: usize = 4;
/// Number of SAH bins per split.
const BINS: usize = 16;
/// Below this depth nodes split by SAH, deeper ones at the median, so that the depth
/// stays under `SAH_DEPTH + log2(faces)` and fits the query's fixed stack.
const SAH_DEPTH: usize = 40;
/// The query's traversal stack (one entry per level at most).
const STACK: usize = 96;

#[derive(Debug, Clone, Copy)]
struct Node {
    min: Vec3,
    max: Vec3,
    /// Leaf: first triangle in `tris`; inner node: index of the right child.
    index: u32,
    /// Number of triangles of a leaf; 0 for an inner node.
    count: u32,
}

#[derive(Debug, Clone, Copy)]
struct Tri {
    a: Vec3,
    b: Vec3,
    c: Vec3,
    face: u32,
}

/// A BVH over all faces of a mesh, or over a chosen subset.
#[derive(Debug, Clone)]
pub struct TriangleBvh {
    nodes: Vec<Node>,
    tris: Vec<Tri>,
}

/// A triangle while building: its box, centroid and index into the source list.
#[derive(Clone, Copy)]
struct Item {
    min: Vec3,
    max: Vec3,
    centroid: Vec3,
    index: u32,
}

#[derive(Clone, Copy)]
struct Aabb {
    min: Vec3,
    max: Vec3,
}

impl Aabb {
    const EMPTY: Aabb = Aabb { min: Vec3::splat(f32::INFINITY), max: Vec3::splat(f32::NEG_INFINITY) };

    fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    fn merge(&mut self, o: &Aabb) {
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
    }

    fn half_area(&self) -> f32 {
        let d = self.max - self.min;
        if d.x < 0.0 {
            return 0.0;
        }
        d.x * d.y + d.y * d.z + d.z * d.x
    }
}

/// Squared distance from `p` to the box `[min, max]` (0 inside).
#[inline]
fn box_distance_sq(min: Vec3, max: Vec3, p: Vec3) -> f32 {
    let d = (min - p).max(p - max).max(Vec3::ZERO);
    d.length_squared()
}

impl TriangleBvh {
    /// A BVH over every face of `mesh`.
    pub fn new(mesh: &Mesh) -> Self {
        let faces: Vec<u32> = (0..mesh.faces.len() as u32).collect();
        Self::with_faces(mesh, &faces)
    }

    /// A BVH over the faces of `mesh` listed in `faces`; hits report the original face index.
    ///
    /// # Panics
    /// When a listed face or one of its vertex indices is out of range (validate the mesh
    /// first with [`Mesh::validate`]).
    pub fn with_faces(mesh: &Mesh, faces: &[u32]) -> Self {
        let n = faces.len();
        if n == 0 {
            return TriangleBvh { nodes: Vec::new(), tris: Vec::new() };
        }
        let src: Vec<Tri> = faces
            .iter()
            .map(|&f| {
                let [a, b, c] = mesh.triangle(f as usize);
                Tri { a, b, c, face: f }
            })
            .collect();
        // Build items, partitioned in place so that every pass reads memory in order.
        let mut items: Vec<Item> = src
            .iter()
            .enumerate()
            .map(|(i, t)| Item {
                min: t.a.min(t.b).min(t.c),
                max: t.a.max(t.b).max(t.c),
                centroid: (t.a + t.b + t.c) / 3.0,
                index: i as u32,
            })
            .collect();
        let mut nodes: Vec<Node> = Vec::with_capacity(2 * n / MAX_LEAF + 1);

        // Depth-first build with an explicit stack of (parent if this is a right child,
        // start, end, depth). A node is allocated when it is popped: a left child is popped
        // right after its parent, so it lands at `parent + 1`; a right child is popped after
        // the whole left subtree and its index is written into the parent.
        let mut stack: Vec<(u32, usize, usize, usize)> = vec![(u32::MAX, 0, n, 0)];
        while let Some((parent, start, end, depth)) = stack.pop() {
            let node = nodes.len();
            nodes.push(Node { min: Vec3::ZERO, max: Vec3::ZERO, index: 0, count: 0 });
            if parent != u32::MAX {
                nodes[parent as usize].index = node as u32;
            }
            let mut bounds = Aabb::EMPTY;
            let mut cbounds = Aabb::EMPTY;
            for it in items[start..end].iter() {
                bounds.merge(&Aabb { min: it.min, max: it.max });
                cbounds.grow(it.centroid);
            }
            nodes[node].min = bounds.min;
            nodes[node].max = bounds.max;
            let mut end = end;
            if end - start > MAX_LEAF && cbounds.min == cbounds.max {
                // Every centroid at one point: copies of one triangle, most likely (a file of
                // 100,000 of them had every query visit all). Each is kept once; the copies
                // stay at the end of the range, in `tris` but in no leaf.
                end = start + keep_distinct(&mut items[start..end], &src);
            }
            let slice = &mut items[start..end];
            let count = end - start;
            if count <= MAX_LEAF {
                nodes[node].index = start as u32;
                nodes[node].count = count as u32;
                continue;
            }
            let mut mid = 0;
            let sah = if depth < SAH_DEPTH { sah_split(slice, &cbounds) } else { None };
            if let Some((axis, pos)) = sah {
                let mut j = slice.len();
                while mid < j {
                    if slice[mid].centroid[axis] < pos {
                        mid += 1;
                    } else {
                        j -= 1;
                        slice.swap(mid, j);
                    }
                }
            }
            if mid == 0 || mid == slice.len() {
                // No useful SAH split (all centroids equal, or the tree is already deep):
                // split at the median of the longest axis, which bounds the depth.
                let axis = (cbounds.max - cbounds.min).max_position();
                mid = slice.len() / 2;
                slice.select_nth_unstable_by(mid, |x, y| x.centroid[axis].total_cmp(&y.centroid[axis]));
            }
            stack.push((node as u32, start + mid, end, depth + 1));
            stack.push((u32::MAX, start, start + mid, depth + 1));
        }
        let tris = items.iter().map(|it| src[it.index as usize]).collect();
        TriangleBvh { nodes, tris }
    }

    /// Number of faces in the BVH.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Number of faces its leaves hold: [`TriangleBvh::len`] less the copies of a triangle
    /// kept once.
    pub fn searched_len(&self) -> usize {
        self.nodes.iter().map(|n| n.count as usize).sum()
    }

    /// True when the BVH has no faces.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// The closest point on the faces to `p` (`None` when the BVH has no faces).
    pub fn closest_point(&self, p: Vec3) -> Option<ClosestHit> {
        self.closest_point_within(p, f32::INFINITY)
    }

    /// The closest point on the faces to `p` if one lies at a squared distance below
    /// `max_distance_sq`; `None` otherwise.
    pub fn closest_point_within(&self, p: Vec3, max_distance_sq: f32) -> Option<ClosestHit> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best: Option<ClosestHit> = None;
        let mut best_d = max_distance_sq;
        let mut stack = [0u32; STACK];
        let mut sp = 0usize;
        let mut node = 0u32;
        loop {
            let nd = &self.nodes[node as usize];
            if nd.count > 0 {
                let s = nd.index as usize;
                for t in &self.tris[s..s + nd.count as usize] {
                    let (q, bary) = closest_on_triangle(p, t.a, t.b, t.c);
                    let d = (q - p).length_squared();
                    if d < best_d || (best.is_none() && d <= best_d) {
                        best_d = d;
                        best = Some(ClosestHit { face: t.face, bary, point: q, distance_sq: d });
                    }
                }
            } else {
                let (l, r) = (node + 1, nd.index);
                let (ln, rn) = (&self.nodes[l as usize], &self.nodes[r as usize]);
                let dl = box_distance_sq(ln.min, ln.max, p);
                let dr = box_distance_sq(rn.min, rn.max, p);
                let (near, dn, far, df) = if dl <= dr { (l, dl, r, dr) } else { (r, dr, l, dl) };
                // Once there is a hit, a box no nearer than it cannot hold a better one (hits
                // replace only when strictly nearer): skipping it keeps copies of one triangle
                // from being visited one by one.
                let worth = |d: f32| d < best_d || (best.is_none() && d <= best_d);
                if worth(dn) {
                    if worth(df) {
                        stack[sp] = far;
                        sp += 1;
                    }
                    node = near;
                    continue;
                }
            }
            // Pop the next node still worth visiting.
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let cand = stack[sp];
                let c = &self.nodes[cand as usize];
                let d = box_distance_sq(c.min, c.max, p);
                if d < best_d || (best.is_none() && d <= best_d) {
                    node = cand;
                    break;
                }
            }
        }
    }

    /// [`TriangleBvh::closest_point`] for many points, in parallel.
    pub fn closest_points(&self, points: &[Vec3]) -> Vec<Option<ClosestHit>> {
        points.par_iter().with_min_len(256).map(|&p| self.closest_point(p)).collect()
    }
}

/// Moves one of each set of identical triangles of `items` (the same three corners, in any
/// order; the lowest face index kept) to its front, and returns how many there are.
fn keep_distinct(items: &mut [Item], src: &[Tri]) -> usize {
    let key = |it: &Item| {
        let t = &src[it.index as usize];
        let mut corners = [t.a, t.b, t.c].map(|v| v.to_array().map(f32::to_bits));
        corners.sort_unstable();
        (corners, t.face)
    };
    items.sort_unstable_by_key(key);
    let mut kept = 1;
    for i in 1..items.len() {
        if key(&items[i]).0 != key(&items[kept - 1]).0 {
            items.swap(kept, i);
            kept += 1;
        }
    }
    kept
}

/// The best binned-SAH split `(axis, position)` of the triangles `items`, or `None` when
/// splitting is no cheaper than a leaf or the centroids cannot be separated.
fn sah_split(items: &[Item], cbounds: &Aabb) -> Option<(usize, f32)> {
    let extent = cbounds.max - cbounds.min;
    let mut best: Option<(usize, f32)> = None;
    let mut best_cost = f32::INFINITY;
    for axis in 0..3 {
        if !(extent[axis] > 0.0) {
            continue;
        }
        let lo = cbounds.min[axis];
        let scale = BINS as f32 / extent[axis];
        let mut bin_box = [Aabb::EMPTY; BINS];
        let mut bin_count = [0u32; BINS];
        for it in items {
            let b = (((it.centroid[axis] - lo) * scale) as usize).min(BINS - 1);
            bin_count[b] += 1;
            bin_box[b].merge(&Aabb { min: it.min, max: it.max });
        }
        // Sweep from the right to get suffix areas, then from the left.
        let mut right_area = [0f32; BINS];
        let mut right_count = [0u32; BINS];
        let mut acc = Aabb::EMPTY;
        let mut cnt = 0;
        for b in (1..BINS).rev() {
            acc.merge(&bin_box[b]);
            cnt += bin_count[b];
            right_area[b] = acc.half_area();
            right_count[b] = cnt;
        }
        let mut acc = Aabb::EMPTY;
        let mut cnt = 0;
        for b in 0..BINS - 1 {
            acc.merge(&bin_box[b]);
            cnt += bin_count[b];
            let rc = right_count[b + 1];
            if cnt == 0 || rc == 0 {
                continue;
            }
            let cost = cnt as f32 * acc.half_area() + rc as f32 * right_area[b + 1];
            if cost < best_cost {
                best_cost = cost;
                best = Some((axis, lo + (b + 1) as f32 / scale));
            }
        }
    }
    best
}

/// The point of triangle `abc` closest to `p`, with its barycentric coordinates
/// (Ericson, *Real-Time Collision Detection*, §5.1.5: find the Voronoi region of `p`
/// among the vertices, edges and face). Degenerate triangles fall back to the closest
/// point on their edges.
#[inline]
pub fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, Vec3) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Vec3::X);
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Vec3::Y);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, Vec3::new(1.0 - v, v, 0.0));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Vec3::Z);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, Vec3::new(1.0 - w, 0.0, w));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, Vec3::new(0.0, 1.0 - w, w));
    }
    let denom = va + vb + vc;
    if !(denom > 0.0) || !denom.is_finite() {
        return closest_on_edges(p, a, b, c);
    }
    let v = vb / denom;
    let w = vc / denom;
    (a + ab * v + ac * w, Vec3::new(1.0 - v - w, v, w))
}

/// Closest point on the three edges of a (degenerate) triangle.
fn closest_on_edges(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, Vec3) {
    let seg = |x: Vec3, y: Vec3| -> (Vec3, f32) {
        let d = y - x;
        let l = d.length_squared();
        let t = if l > 0.0 { ((p - x).dot(d) / l).clamp(0.0, 1.0) } else { 0.0 };
        (x + d * t, t)
    };
    let (q0, t0) = seg(a, b);
    let (q1, t1) = seg(b, c);
    let (q2, t2) = seg(c, a);
    let cands = [
        (q0, Vec3::new(1.0 - t0, t0, 0.0)),
        (q1, Vec3::new(0.0, 1.0 - t1, t1)),
        (q2, Vec3::new(t2, 0.0, 1.0 - t2)),
    ];
    let mut best = cands[0];
    for c in &cands[1..] {
        if (c.0 - p).length_squared() < (best.0 - p).length_squared() {
            best = *c;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn brute(mesh: &Mesh, faces: &[u32], p: Vec3) -> f32 {
        faces
            .iter()
            .map(|&f| {
                let [a, b, c] = mesh.triangle(f as usize);
                (closest_on_triangle(p, a, b, c).0 - p).length_squared()
            })
            .fold(f32::INFINITY, f32::min)
    }

    fn check_hit(mesh: &Mesh, p: Vec3, h: &ClosestHit) {
        // The reported point is on the reported face, at the barycentrics, at the distance.
        let [a, b, c] = mesh.triangle(h.face as usize);
        let q = a * h.bary.x + b * h.bary.y + c * h.bary.z;
        assert!((q - h.point).length() < 1e-5, "bary point {q} vs {}", h.point);
        assert!((h.bary.x + h.bary.y + h.bary.z - 1.0).abs() < 1e-5);
        assert!(h.bary.min_element() >= -1e-6, "bary {}", h.bary);
        assert!(((h.point - p).length_squared() - h.distance_sq).abs() <= 1e-6 * h.distance_sq.max(1e-6));
    }

    #[test]
    fn copies_of_one_triangle_are_searched_once() {
        // 20,000 copies of one triangle (corners in turned orders) and 20,000 of another
        // with the same centroid: each query visited all 40,000 before.
        let (a, b, c) = (Vec3::ZERO, Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.0, 0.1, 0.0));
        let (d, e, f) = (Vec3::new(0.0, 0.0, 0.05), Vec3::new(0.1, 0.0, -0.05), Vec3::new(0.0, 0.1, 0.0));
        let mut positions = Vec::new();
        for i in 0..40_000 {
            let t = if i % 2 == 0 { [a, b, c] } else { [d, e, f] };
            let k = i / 2 % 3;
            positions.extend([t[k], t[(k + 1) % 3], t[(k + 2) % 3]]);
        }
        let faces = (0..40_000u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        let mesh = Mesh::new(positions, faces);
        let bvh = TriangleBvh::new(&mesh);
        assert_eq!((bvh.len(), bvh.searched_len()), (40_000, 2));
        let first_two = [0u32, 1];
        for p in [Vec3::new(0.08, 0.08, 0.02), Vec3::new(-0.1, 0.3, 0.2), Vec3::new(0.02, 0.02, -0.01)] {
            let h = bvh.closest_point(p).unwrap();
            check_hit(&mesh, p, &h);
            assert_eq!(h.distance_sq, brute(&mesh, &first_two, p), "{p}");
            assert!(h.face < 2, "the lowest face of the copies, not {}", h.face);
        }
        // Distinct triangles are all searched.
        let foot = crate::shapes::foot(8);
        assert_eq!(TriangleBvh::new(&foot).searched_len(), foot.faces.len());
    }

    #[test]
    fn closest_point_matches_brute_force() {
        let mesh = crate::shapes::foot(8);
        let all: Vec<u32> = (0..mesh.faces.len() as u32).collect();
        let bvh = TriangleBvh::new(&mesh);
        assert_eq!(bvh.len(), mesh.faces.len());
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let (lo, hi) = mesh.bounds().unwrap();
        let pad = (hi - lo) * 0.5;
        let points: Vec<Vec3> = (0..2000)
            .map(|_| {
                let t = Vec3::new(rng.random(), rng.random(), rng.random());
                lo - pad + (hi - lo + 2.0 * pad) * t
            })
            .collect();
        let hits = bvh.closest_points(&points);
        for (&p, h) in points.iter().zip(&hits) {
            let h = h.unwrap();
            let want = brute(&mesh, &all, p);
            // Exact search: the BVH finds the brute-force minimum (up to rounding).
            assert!((h.distance_sq - want).abs() <= 1e-6 * want.max(1e-9), "{} vs {want}", h.distance_sq);
            check_hit(&mesh, p, &h);
        }
    }

    #[test]
    fn subset_reports_original_faces_and_empty_is_none() {
        let mesh = crate::shapes::cube_sphere(6);
        let subset: Vec<u32> = (0..mesh.faces.len() as u32).filter(|f| f % 3 == 1).collect();
        let bvh = TriangleBvh::with_faces(&mesh, &subset);
        let mut rng = rand::rngs::StdRng::seed_from_u64(2);
        for _ in 0..500 {
            let p = Vec3::new(rng.random(), rng.random(), rng.random()) * 4.0 - 2.0;
            let h = bvh.closest_point(p).unwrap();
            assert!(subset.contains(&h.face));
            let want = brute(&mesh, &subset, p);
            assert!((h.distance_sq - want).abs() <= 1e-6 * want.max(1e-9));
            check_hit(&mesh, p, &h);
        }
        assert!(TriangleBvh::with_faces(&mesh, &[]).closest_point(Vec3::ZERO).is_none());
        let limited = bvh.closest_point_within(Vec3::splat(10.0), 1.0);
        assert!(limited.is_none(), "nothing within distance 1 of (10,10,10)");
    }

    #[test]
    fn triangle_regions_and_degenerate_faces() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let (q, w) = closest_on_triangle(Vec3::new(0.25, 0.25, 1.0), a, b, c);
        assert!((q - Vec3::new(0.25, 0.25, 0.0)).length() < 1e-6);
        assert!((w - Vec3::new(0.5, 0.25, 0.25)).length() < 1e-6);
        assert_eq!(closest_on_triangle(Vec3::new(-1.0, -1.0, 0.0), a, b, c).0, a);
        assert_eq!(closest_on_triangle(Vec3::new(2.0, -0.5, 0.0), a, b, c).0, b);
        let (q, _) = closest_on_triangle(Vec3::new(1.0, 1.0, 0.0), a, b, c);
        assert!((q - Vec3::new(0.5, 0.5, 0.0)).length() < 1e-6);
        // A collinear triangle: the answer is on its segment, never NaN.
        let (q, w) = closest_on_triangle(Vec3::new(0.5, 1.0, 0.0), a, Vec3::X * 0.5, Vec3::X);
        assert!(q.is_finite() && w.is_finite());
        assert!((q - Vec3::new(0.5, 0.0, 0.0)).length() < 1e-6, "{q}");
        // Many identical faces still build a shallow tree and answer.
        let m = Mesh::new(vec![a, b, c], vec![[0, 1, 2]; 1000]);
        let h = TriangleBvh::new(&m).closest_point(Vec3::Z).unwrap();
        assert!((h.distance_sq - 1.0).abs() < 1e-6);
    }
}
