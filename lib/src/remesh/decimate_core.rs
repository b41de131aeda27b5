//! The quadric edge-collapse engine behind [`super::decimate`]: f64 quadrics, a binary heap
//! with lazy invalidation (per-vertex stamps), per-vertex corner lists linked through the
//! faces (no allocation per collapse), static vertex kinds that keep boundaries, seams and
//! attribute outlines in place, and the link condition so that no collapse ever creates a
//! non-manifold edge or vertex.

use glam::DVec3;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

const NIL: u32 = u32::MAX;

/// A symmetric quadric `xᵀAx + 2bᵀx + c`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Quadric {
    a: [f64; 6], // xx xy xz yy yz zz
    b: [f64; 3],
    c: f64,
}

impl Quadric {
    /// `w · (n·x + d)²` for a unit normal `n`.
    fn plane(n: DVec3, d: f64, w: f64) -> Self {
        Quadric {
            a: [w * n.x * n.x, w * n.x * n.y, w * n.x * n.z, w * n.y * n.y, w * n.y * n.z, w * n.z * n.z],
            b: [w * d * n.x, w * d * n.y, w * d * n.z],
            c: w * d * d,
        }
    }

    fn add(&mut self, q: &Quadric) {
        for i in 0..6 {
            self.a[i] += q.a[i];
        }
        for i in 0..3 {
            self.b[i] += q.b[i];
        }
        self.c += q.c;
    }

    fn sum(p: &Quadric, q: &Quadric) -> Quadric {
        let mut r = *p;
        r.add(q);
        r
    }

    #[inline]
    fn mul(&self, p: DVec3) -> DVec3 {
        let a = &self.a;
        DVec3::new(
            a[0] * p.x + a[1] * p.y + a[2] * p.z,
            a[1] * p.x + a[3] * p.y + a[4] * p.z,
            a[2] * p.x + a[4] * p.y + a[5] * p.z,
        )
    }

    #[inline]
    fn eval(&self, p: DVec3) -> f64 {
        let b = DVec3::from(self.b);
        (p.dot(self.mul(p)) + 2.0 * b.dot(p) + self.c).max(0.0)
    }

    /// The minimiser, when the system is well conditioned (smallest-to-largest eigenvalue
    /// ratio roughly above `1e-5`, judged from the determinant and the norm).
    fn minimum(&self) -> Option<DVec3> {
        crate::geometry::eigen::solve_symmetric3(&self.a, -DVec3::from(self.b), 1e-10)
    }

    /// The minimiser on the segment `p..q`.
    fn segment_minimum(&self, p: DVec3, q: DVec3) -> DVec3 {
        let d = q - p;
        let ad = self.mul(d);
        let denom = d.dot(ad);
        if !(denom > 0.0) {
            return if self.eval(p) <= self.eval(q) { p } else { q };
        }
        // f(t) = f(p) + 2t (Ap + b)·d + t² dᵀAd
        let g = (self.mul(p) + DVec3::from(self.b)).dot(d);
        let t = (-g / denom).clamp(0.0, 1.0);
        p + d * t
    }
}

/// How a vertex may move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    /// Free: may collapse anywhere.
    Interior,
    /// On a feature line (boundary, seam, attribute outline) with exactly two feature
    /// edges: may only collapse along them.
    Line,
    /// Never moves nor disappears; neighbours may collapse into it.
    Corner,
    /// Touches non-manifold input: no collapse involves it.
    Frozen,
}

/// Engine settings (derived from `DecimateOptions`).
#[derive(Debug, Clone, Copy)]
pub(super) struct Settings {
    pub target_faces: usize,
    pub optimal_placement: bool,
    pub quality_threshold: f64,
    pub normal_penalty: bool,
    pub boundary_weight: f64,
    pub planar_weight: f64,
    /// Face quadrics are weighted by area to this power (1: the integral of squared
    /// distance; smaller values favour small faces, i.e. small features).
    pub area_exponent: f64,
}

/// What the engine hands back.
pub(super) struct Outcome {
    /// Final positions (valid for live vertices).
    pub positions: Vec<DVec3>,
    /// Live vertices.
    pub vertex_alive: Vec<bool>,
    /// Faces (renamed), indexed like the input.
    pub faces: Vec<[u32; 3]>,
    /// Live faces.
    pub face_alive: Vec<bool>,
    /// Number of live faces.
    pub face_count: usize,
}

/// A queued collapse: 16 bytes. `cost` is the non-negative f32 cost's bit pattern (which
/// orders like the value); `stamp` is the sum of the two vertices' stamps when queued —
/// stamps only grow, so any change at either end makes the entry stale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Entry {
    cost: u32,
    a: u32,
    b: u32,
    stamp: u32,
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    // Reversed: BinaryHeap is a max-heap, we pop the cheapest; ties broken by vertex ids.
    fn cmp(&self, o: &Self) -> Ordering {
        (o.cost, o.a, o.b).cmp(&(self.cost, self.a, self.b))
    }
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    cost: f64,
    remove: u32,
    keep: u32,
    pos: DVec3,
}

struct Engine {
    s: Settings,
    pos: Vec<DVec3>,
    quad: Vec<Quadric>,
    kind: Vec<Kind>,
    boundary: Vec<bool>,
    v_alive: Vec<bool>,
    stamp: Vec<u32>,
    nface: Vec<u32>,
    /// Corners of dead faces still in each vertex's list (dropped in bulk by
    /// [`Engine::tidy`], so that a vertex of a huge fan is not walked at every collapse).
    dead: Vec<u32>,
    faces: Vec<[u32; 3]>,
    f_alive: Vec<bool>,
    /// Bit k: side (corner k, corner k+1) is a feature edge.
    side: Vec<u8>,
    head: Vec<u32>,
    next: Vec<u32>,
    mark: Vec<u32>,
    mark_id: u32,
    live_faces: usize,
    /// 1 / diagonal⁴: costs are area × squared distance.
    cost_scale: f64,
    heap: BinaryHeap<Entry>,
}

/// Runs the decimation. `kind` and `boundary` are per vertex, `side` per face (feature
/// bits), `faces` with `face_alive` false for faces to ignore (degenerate input faces).
pub(super) fn run(
    positions: Vec<DVec3>,
    faces: Vec<[u32; 3]>,
    face_alive: Vec<bool>,
    side: Vec<u8>,
    kind: Vec<Kind>,
    boundary: Vec<bool>,
    s: Settings,
) -> Outcome {
    let nv = positions.len();
    let nf = faces.len();
    let mut e = Engine {
        s,
        quad: vec![Quadric::default(); nv],
        pos: positions,
        kind,
        boundary,
        v_alive: vec![true; nv],
        stamp: vec![0; nv],
        nface: vec![0; nv],
        dead: vec![0; nv],
        f_alive: face_alive,
        side,
        head: vec![NIL; nv],
        next: vec![NIL; nf * 3],
        mark: vec![0; nv],
        mark_id: 0,
        live_faces: 0,
        cost_scale: 1.0,
        heap: BinaryHeap::new(),
        faces,
    };
    e.init();
    e.simplify();
    Outcome {
        positions: e.pos,
        vertex_alive: e.v_alive,
        faces: e.faces,
        face_count: e.live_faces,
        face_alive: e.f_alive,
    }
}

#[inline]
fn tri_cross(a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    (b - a).cross(c - a)
}

/// The square of MeshLab's triangle quality, twice the area over the longest squared edge
/// (0.866 for an equilateral triangle, 0 for a degenerate one), from the squared length of
/// the edge cross product.
#[inline]
fn quality_sq(a: DVec3, b: DVec3, c: DVec3, cross_len_sq: f64) -> f64 {
    let m = (b - a).length_squared().max((c - a).length_squared()).max((c - b).length_squared());
    if m > 0.0 {
        cross_len_sq / (m * m)
    } else {
        0.0
    }
}

impl Engine {
    fn init(&mut self) {
        let (lo, hi) = self
            .pos
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        let diag = (hi - lo).length();
        if diag > 0.0 && diag.is_finite() {
            self.cost_scale = 1.0 / (diag * diag * diag * diag);
        }
        // Corner lists, in reverse so that iteration order follows face order.
        for f in (0..self.faces.len()).rev() {
            if !self.f_alive[f] {
                continue;
            }
            for k in 0..3 {
                let v = self.faces[f][k] as usize;
                let c = (f * 3 + k) as u32;
                self.next[c as usize] = self.head[v];
                self.head[v] = c;
                self.nface[v] += 1;
            }
            self.live_faces += 1;
        }
        // Quadrics: area-weighted face planes, plus constraint planes along feature edges
        // (and along every edge with the planar weight).
        let bw = self.s.boundary_weight * self.s.boundary_weight;
        let pw = self.s.planar_weight * self.s.planar_weight;
        for f in 0..self.faces.len() {
            if !self.f_alive[f] {
                continue;
            }
            let t = self.faces[f];
            let p = [self.pos[t[0] as usize], self.pos[t[1] as usize], self.pos[t[2] as usize]];
            let cr = tri_cross(p[0], p[1], p[2]);
            let len = cr.length();
            if !(len > 0.0) {
                continue;
            }
            let area = 0.5 * len;
            let n = cr / len;
            let weight = if self.s.area_exponent == 1.0 { area } else { area.powf(self.s.area_exponent) };
            let q = Quadric::plane(n, -n.dot(p[0]), weight);
            for &v in &t {
                self.quad[v as usize].add(&q);
            }
            for k in 0..3 {
                let feature = self.side[f] & (1 << k) != 0;
                let w = if feature { bw } else { pw };
                if !(w > 0.0) {
                    continue;
                }
                let (i, j) = (k, (k + 1) % 3);
                let edge = p[j] - p[i];
                let m = n.cross(edge).normalize_or_zero();
                if m == DVec3::ZERO {
                    continue;
                }
                let q = Quadric::plane(m, -m.dot(p[i]), w * weight);
                self.quad[t[i] as usize].add(&q);
                self.quad[t[j] as usize].add(&q);
            }
        }
        self.rebuild();
    }

    /// Pushes every live edge.
    fn rebuild(&mut self) {
        self.heap.clear();
        for f in 0..self.faces.len() {
            if !self.f_alive[f] {
                continue;
            }
            let t = self.faces[f];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                // Each interior edge appears twice, once each way; take one. Boundary
                // edges appear once, either way.
                if a < b || self.side[f] & (1 << k) != 0 && self.boundary[a as usize] {
                    self.push(a, b);
                }
            }
        }
    }

    fn push(&mut self, a: u32, b: u32) {
        if let Some(c) = self.evaluate(a, b) {
            let stamp = self.stamp[a as usize].wrapping_add(self.stamp[b as usize]);
            self.heap.push(Entry { cost: self.key(c.cost), a, b, stamp });
        }
    }

    /// The heap key of a cost: scaled to the mesh size (so f32 neither under- nor
    /// overflows) and stored as bits.
    fn key(&self, cost: f64) -> u32 {
        let k = (cost * self.cost_scale) as f32;
        if k.is_finite() {
            k.max(0.0).to_bits()
        } else {
            f32::MAX.to_bits()
        }
    }

    /// The length of `v`'s corner list, live and dead corners.
    fn list_len(&self, v: u32) -> u32 {
        self.nface[v as usize] + self.dead[v as usize]
    }

    /// The feature bits of the edge `a`–`b` (`None` when no live face has it), and the
    /// number of live faces on it.
    fn edge_info(&self, a: u32, b: u32) -> (bool, u32) {
        // The faces on a–b are in both lists: walk the shorter.
        let (a, b) = if self.list_len(b) < self.list_len(a) { (b, a) } else { (a, b) };
        let mut feature = false;
        let mut count = 0;
        let mut c = self.head[a as usize];
        while c != NIL {
            let f = (c / 3) as usize;
            if self.f_alive[f] {
                let t = self.faces[f];
                let k = (c % 3) as usize;
                if t[(k + 1) % 3] == b {
                    count += 1;
                    feature |= self.side[f] & (1 << k) != 0;
                } else if t[(k + 2) % 3] == b {
                    count += 1;
                    feature |= self.side[f] & (1 << ((k + 2) % 3)) != 0;
                }
            }
            c = self.next[c as usize];
        }
        (feature, count)
    }

    /// Cost and placement of collapsing the edge `a`–`b`, or `None` when not allowed.
    fn evaluate(&self, a: u32, b: u32) -> Option<Candidate> {
        use Kind::*;
        let (ka, kb) = (self.kind[a as usize], self.kind[b as usize]);
        let (pa, pb) = (self.pos[a as usize], self.pos[b as usize]);
        let q = Quadric::sum(&self.quad[a as usize], &self.quad[b as usize]);
        let (remove, keep, pos) = match (ka, kb) {
            (Frozen, _) | (_, Frozen) | (Corner, Corner) => return None,
            (Interior, Interior) => {
                let (remove, keep) =
                    if self.nface[a as usize] > self.nface[b as usize] { (b, a) } else { (a, b) };
                let pos = if self.s.optimal_placement {
                    self.optimal(&q, pa, pb)
                } else if q.eval(pa) < q.eval(pb) {
                    pa
                } else {
                    pb
                };
                (remove, keep, pos)
            }
            (Interior, _) => (a, b, pb),
            (_, Interior) => (b, a, pa),
            (Line, Line) | (Line, Corner) | (Corner, Line) => {
                let (feature, _) = self.edge_info(a, b);
                if !feature {
                    return None;
                }
                if self.common_feature_neighbour(a, b) {
                    return None;
                }
                match (ka, kb) {
                    (Line, Corner) => (a, b, pb),
                    (Corner, Line) => (b, a, pa),
                    _ => {
                        let (remove, keep) =
                            if self.nface[a as usize] > self.nface[b as usize] { (b, a) } else { (a, b) };
                        let pos = if self.s.optimal_placement {
                            q.segment_minimum(pa, pb)
                        } else if q.eval(pa) < q.eval(pb) {
                            pa
                        } else {
                            pb
                        };
                        (remove, keep, pos)
                    }
                }
            }
        };
        // Geometric checks on the faces that survive the collapse.
        let mut min_q2 = f64::INFINITY;
        let mut min_cos = 1.0f64;
        for (v, other) in [(remove, keep), (keep, remove)] {
            let mut c = self.head[v as usize];
            while c != NIL {
                let f = (c / 3) as usize;
                if self.f_alive[f] {
                    let t = self.faces[f];
                    if !t.contains(&other) {
                        let k = (c % 3) as usize;
                        let p1 = self.pos[t[(k + 1) % 3] as usize];
                        let p2 = self.pos[t[(k + 2) % 3] as usize];
                        let old = tri_cross(self.pos[v as usize], p1, p2);
                        let new = tri_cross(pos, p1, p2);
                        let (lo2, ln2) = (old.length_squared(), new.length_squared());
                        if !(ln2 > 0.0) {
                            return None;
                        }
                        let dot = old.dot(new);
                        if dot < 0.0 {
                            return None; // a fold-over is never worth it
                        }
                        if self.s.normal_penalty && lo2 > 0.0 {
                            min_cos = min_cos.min(dot / (lo2 * ln2).sqrt());
                        }
                        min_q2 = min_q2.min(quality_sq(pos, p1, p2, ln2));
                    }
                }
                c = self.next[c as usize];
            }
        }
        let l2 = (pa - pb).length_squared();
        let mut cost = q.eval(pos) + 1e-12 * l2 * l2;
        if self.s.quality_threshold > 0.0 && min_q2.is_finite() {
            cost /= min_q2.sqrt().min(self.s.quality_threshold).max(1e-6);
        }
        if self.s.normal_penalty {
            // MeshLab's soft normal check: no penalty below 45°, growing towards a flip.
            let c = min_cos.min(std::f64::consts::FRAC_1_SQRT_2);
            cost /= ((c + 1.0) * 0.5).max(1e-6);
        }
        Some(Candidate { cost, remove, keep, pos })
    }

    /// The QEM minimiser, falling back to the best point of the edge when the system is
    /// ill-conditioned or the minimiser lies far from the edge.
    fn optimal(&self, q: &Quadric, pa: DVec3, pb: DVec3) -> DVec3 {
        if let Some(x) = q.minimum() {
            let mid = 0.5 * (pa + pb);
            let l2 = (pa - pb).length_squared();
            if (x - mid).length_squared() <= l2 {
                return x;
            }
        }
        q.segment_minimum(pa, pb)
    }

    /// True when `a` and `b` share a neighbour `x` with both `a`–`x` and `b`–`x` feature
    /// edges (collapsing would fold a feature loop onto itself).
    fn common_feature_neighbour(&self, a: u32, b: u32) -> bool {
        let mut c = self.head[a as usize];
        while c != NIL {
            let f = (c / 3) as usize;
            if self.f_alive[f] {
                let t = self.faces[f];
                let k = (c % 3) as usize;
                for (x, bit) in [(t[(k + 1) % 3], k), (t[(k + 2) % 3], (k + 2) % 3)] {
                    if x != b && self.side[f] & (1 << bit) != 0 && self.edge_info(b, x).0 {
                        return true;
                    }
                }
            }
            c = self.next[c as usize];
        }
        false
    }

    fn next_mark(&mut self) -> u32 {
        self.mark_id = self.mark_id.wrapping_add(1);
        if self.mark_id == 0 {
            self.mark.iter_mut().for_each(|m| *m = 0);
            self.mark_id = 1;
        }
        self.mark_id
    }

    /// The link condition (with a virtual vertex closing the boundary) and the checks that
    /// keep closed pieces from degenerating below a tetrahedron.
    fn link_ok(&mut self, a: u32, b: u32) -> bool {
        let (_, opposite) = self.edge_info(a, b);
        if opposite == 0 || opposite > 2 {
            return false;
        }
        if opposite == 2 && self.boundary[a as usize] && self.boundary[b as usize] {
            return false;
        }
        let m1 = self.next_mark();
        let mut c = self.head[a as usize];
        while c != NIL {
            let f = (c / 3) as usize;
            if self.f_alive[f] {
                for &x in &self.faces[f] {
                    if x != a && x != b {
                        self.mark[x as usize] = m1;
                    }
                }
            }
            c = self.next[c as usize];
        }
        let m2 = self.next_mark();
        let mut common = 0;
        let mut c = self.head[b as usize];
        while c != NIL {
            let f = (c / 3) as usize;
            if self.f_alive[f] {
                for i in 0..3 {
                    let x = self.faces[f][i];
                    if self.mark[x as usize] == m1 {
                        self.mark[x as usize] = m2;
                        common += 1;
                        // An opposite vertex must keep a proper fan.
                        let n = self.nface[x as usize];
                        if n <= 1 || (!self.boundary[x as usize] && n <= 3) {
                            return false;
                        }
                    }
                }
            }
            c = self.next[c as usize];
        }
        common == opposite
    }

    fn simplify(&mut self) {
        let target = self.s.target_faces;
        let mut collapsed_since_rebuild = false;
        while self.live_faces > target {
            // Stale entries pile up (every collapse re-queues the survivor's edges): drop
            // them when they outnumber the live edges, so the heap stays small and warm.
            if self.heap.len() > 4 * self.live_faces + 1024 {
                let (alive, stamp) = (&self.v_alive, &self.stamp);
                self.heap.retain(|en| {
                    let (a, b) = (en.a as usize, en.b as usize);
                    alive[a] && alive[b] && stamp[a].wrapping_add(stamp[b]) == en.stamp
                });
            }
            let Some(en) = self.heap.pop() else {
                if collapsed_since_rebuild {
                    collapsed_since_rebuild = false;
                    self.rebuild();
                    continue;
                }
                break;
            };
            let (a, b) = (en.a as usize, en.b as usize);
            if !self.v_alive[a] || !self.v_alive[b] || self.stamp[a].wrapping_add(self.stamp[b]) != en.stamp {
                continue;
            }
            let Some(c) = self.evaluate(en.a, en.b) else {
                continue;
            };
            let key = self.key(c.cost);
            if key > en.cost {
                if let Some(top) = self.heap.peek() {
                    if top.cost < key {
                        self.heap.push(Entry { cost: key, ..en });
                        continue;
                    }
                }
            }
            if !self.link_ok(c.remove, c.keep) {
                continue;
            }
            self.collapse(c);
            collapsed_since_rebuild = true;
            // Re-queue the edges around the survivor.
            let keep = c.keep;
            let m = self.next_mark();
            let mut cc = self.head[keep as usize];
            while cc != NIL {
                let f = (cc / 3) as usize;
                let k = (cc % 3) as usize;
                let t = self.faces[f];
                cc = self.next[cc as usize];
                for x in [t[(k + 1) % 3], t[(k + 2) % 3]] {
                    if self.mark[x as usize] != m {
                        self.mark[x as usize] = m;
                        self.push(keep, x);
                    }
                }
            }
        }
    }

    /// Sets the feature bit of the side `x`–`y` on every live face other than `skip`
    /// around `x` that has that side.
    fn flag_side(&mut self, x: u32, y: u32, skip: usize) {
        // The faces on x–y are in both lists: walk the shorter.
        let (x, y) = if self.list_len(y) < self.list_len(x) { (y, x) } else { (x, y) };
        let mut c = self.head[x as usize];
        while c != NIL {
            let f = (c / 3) as usize;
            if f != skip && self.f_alive[f] {
                let t = self.faces[f];
                let k = (c % 3) as usize;
                if t[(k + 1) % 3] == y {
                    self.side[f] |= 1 << k;
                } else if t[(k + 2) % 3] == y {
                    self.side[f] |= 1 << ((k + 2) % 3);
                }
            }
            c = self.next[c as usize];
        }
    }

    fn collapse(&mut self, c: Candidate) {
        let (a, b) = (c.remove, c.keep);
        // 1. Faces on the edge die; their other two sides merge into one edge.
        let mut cc = self.head[a as usize];
        while cc != NIL {
            let f = (cc / 3) as usize;
            cc = self.next[cc as usize];
            if !self.f_alive[f] {
                continue;
            }
            let t = self.faces[f];
            if !t.contains(&b) {
                continue;
            }
            self.f_alive[f] = false;
            self.live_faces -= 1;
            let x = t.iter().copied().find(|&v| v != a && v != b).unwrap_or(a);
            let side_bit = |u: u32, w: u32| -> u8 {
                (0..3)
                    .find(|&k| {
                        let (p, q) = (t[k], t[(k + 1) % 3]);
                        (p == u && q == w) || (p == w && q == u)
                    })
                    .map_or(0, |k| (self.side[f] >> k) & 1)
            };
            let merged = side_bit(b, x) | side_bit(x, a);
            if merged != 0 {
                self.flag_side(x, b, f);
                self.flag_side(x, a, f);
            }
            for v in t {
                self.nface[v as usize] -= 1;
                self.dead[v as usize] += 1;
            }
            self.tidy(x);
        }
        // 2. Rename a → b and splice a's live corners in front of b's.
        let mut first = NIL;
        let mut last = NIL;
        let mut cc = self.head[a as usize];
        while cc != NIL {
            let nxt = self.next[cc as usize];
            let f = (cc / 3) as usize;
            if self.f_alive[f] {
                self.faces[f][(cc % 3) as usize] = b;
                if last == NIL {
                    first = cc;
                } else {
                    self.next[last as usize] = cc;
                }
                last = cc;
            }
            cc = nxt;
        }
        self.head[a as usize] = NIL;
        self.dead[a as usize] = 0;
        self.tidy(b);
        if last != NIL {
            self.next[last as usize] = self.head[b as usize];
            self.head[b as usize] = first;
        }
        self.nface[b as usize] += self.nface[a as usize];
        self.nface[a as usize] = 0;
        let qa = self.quad[a as usize];
        self.quad[b as usize].add(&qa);
        self.pos[b as usize] = c.pos;
        self.v_alive[a as usize] = false;
        self.stamp[b as usize] = self.stamp[b as usize].wrapping_add(1);
    }

    /// Drops the corners of dead faces from `v`'s list once they outnumber its live ones
    /// (amortised: each dead corner is walked past a bounded number of times).
    fn tidy(&mut self, v: u32) {
        if self.dead[v as usize] > self.nface[v as usize] + 8 {
            self.unlink_dead(v);
        }
    }

    /// Drops the corners of dead faces from `v`'s list.
    fn unlink_dead(&mut self, v: u32) {
        self.dead[v as usize] = 0;
        let mut prev = NIL;
        let mut cc = self.head[v as usize];
        while cc != NIL {
            let nxt = self.next[cc as usize];
            if self.f_alive[(cc / 3) as usize] {
                prev = cc;
            } else if prev == NIL {
                self.head[v as usize] = nxt;
            } else {
                self.next[prev as usize] = nxt;
            }
            cc = nxt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadric_minimum_of_three_planes_is_their_corner() {
        let mut q = Quadric::plane(DVec3::X, -1.0, 1.0);
        q.add(&Quadric::plane(DVec3::Y, -2.0, 1.0));
        q.add(&Quadric::plane(DVec3::Z, -3.0, 2.0));
        let x = q.minimum().unwrap();
        assert!((x - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-12);
        assert!(q.eval(x) < 1e-20);
        // One plane: singular, the segment minimum lies on the plane.
        let q = Quadric::plane(DVec3::Z, 0.0, 1.0);
        assert!(q.minimum().is_none());
        let s = q.segment_minimum(DVec3::new(0.0, 0.0, -1.0), DVec3::new(0.0, 0.0, 3.0));
        assert!(s.z.abs() < 1e-12);
    }
}
