//! A final least-squares fit of the decimated vertices to the input surface.
//!
//! With the connectivity fixed, each free vertex is moved to reduce the squared distances
//! between the two surfaces in both directions: input vertices to their closest output
//! faces, and output vertices and edge midpoints to their closest input points. With the
//! correspondences and the face normals frozen, every distance is a point-to-plane
//! residual linear in the vertex positions, so the sum is a quadratic that block
//! Gauss–Seidel (one 3 × 3 solve per vertex) lowers monotonically; correspondences and
//! normals are then refreshed and the fit repeated. A small pull towards the position at
//! the start of each round keeps vertices from sliding along flat regions, and a move is
//! taken (or halved, then dropped) only if no face around the vertex flips or turns into a
//! sliver.

use super::core::{Kind, Outcome};
use crate::geometry::eigen::solve_symmetric3;
use crate::geometry::TriangleBvh;
use crate::mesh::Mesh;
use glam::{DVec3, Vec3};

/// Weight of the pull towards the round's start position, relative to the mean diagonal
/// of the vertex's system.
const ANCHOR: f64 = 0.02;

/// One point-to-plane residual `n · (Σ βₖ x_{vₖ} − p)` over up to three output vertices.
#[derive(Clone, Copy)]
struct Residual {
    v: [u32; 3],
    beta: [f64; 3],
    n: DVec3,
    p: DVec3,
    w: f64,
}

/// Fits the free (`Kind::Interior`) vertices of `o` to the input surface in place, with
/// `rounds` rounds of (correspondences, normals, `sweeps` Gauss–Seidel sweeps).
pub(super) fn refine(
    mesh: &Mesh,
    input_bvh: &TriangleBvh,
    o: &mut Outcome,
    kind: &[Kind],
    rounds: usize,
    sweeps: usize,
) {
    let live: Vec<usize> = (0..o.faces.len()).filter(|&f| o.face_alive[f]).collect();
    if live.is_empty() {
        return;
    }
    let nv = o.positions.len();
    // Input samples: vertices, weighted by a third of their faces' area.
    let mut in_weight = vec![0f64; mesh.positions.len()];
    for (f, t) in mesh.faces.iter().enumerate() {
        if t[0] == t[1] || t[1] == t[2] || t[2] == t[0] {
            continue;
        }
        let a = mesh.face_area(f) as f64 / 3.0;
        for &v in t {
            in_weight[v as usize] += a;
        }
    }
    let in_points: Vec<Vec3> =
        (0..mesh.positions.len()).filter(|&v| in_weight[v] > 0.0).map(|v| mesh.positions[v]).collect();
    let in_w: Vec<f64> = in_weight.iter().copied().filter(|&w| w > 0.0).collect();
    // Faces around each vertex (CSR).
    let mut start = vec![0u32; nv + 1];
    for &f in &live {
        for &v in &o.faces[f] {
            start[v as usize + 1] += 1;
        }
    }
    for i in 0..nv {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut star = vec![0u32; start[nv] as usize];
    for &f in &live {
        for &v in &o.faces[f] {
            star[fill[v as usize] as usize] = f as u32;
            fill[v as usize] += 1;
        }
    }
    let movable: Vec<bool> =
        (0..nv).map(|v| o.vertex_alive[v] && kind[v] == Kind::Interior && start[v + 1] > start[v]).collect();
    // Output edges, once each (with one of their faces).
    let mut edges: Vec<(u32, u32, usize)> = Vec::with_capacity(live.len() * 3);
    for &f in &live {
        let t = o.faces[f];
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges.push((a.min(b), a.max(b), f));
        }
    }
    edges.sort_unstable();
    edges.dedup_by_key(|e| (e.0, e.1));

    for _ in 0..rounds {
        let normals: Vec<DVec3> = o
            .faces
            .iter()
            .enumerate()
            .map(|(f, t)| {
                if !o.face_alive[f] {
                    return DVec3::ZERO;
                }
                let p = t.map(|v| o.positions[v as usize]);
                (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero()
            })
            .collect();
        let areas: Vec<f64> = o
            .faces
            .iter()
            .enumerate()
            .map(|(f, t)| {
                if !o.face_alive[f] {
                    return 0.0;
                }
                let p = t.map(|v| o.positions[v as usize]);
                0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
            })
            .collect();
        let out = Mesh::new(
            o.positions.iter().map(|p| p.as_vec3()).collect(),
            live.iter().map(|&f| o.faces[f]).collect(),
        );
        let out_bvh = TriangleBvh::new(&out);
        let mut res: Vec<Residual> = Vec::with_capacity(in_points.len() + nv + edges.len());
        // Input vertices to the output surface.
        for (i, h) in out_bvh.closest_points(&in_points).into_iter().enumerate() {
            let Some(h) = h else { continue };
            let f = live[h.face as usize];
            let n = normals[f];
            if n == DVec3::ZERO {
                continue;
            }
            let b = h.bary.as_dvec3();
            let p = in_points[i].as_dvec3();
            let n = direction(p - h.point.as_dvec3(), n);
            res.push(Residual { v: o.faces[f], beta: [b.x, b.y, b.z], n, p, w: in_w[i] });
        }
        // Output vertices and edge midpoints to the input surface.
        let mut queries: Vec<Vec3> = Vec::with_capacity(nv + edges.len());
        let mut who: Vec<([u32; 3], [f64; 3], f64)> = Vec::with_capacity(nv + edges.len());
        for v in 0..nv {
            if start[v + 1] > start[v] && o.vertex_alive[v] {
                let a: f64 =
                    star[start[v] as usize..start[v + 1] as usize].iter().map(|&f| areas[f as usize]).sum();
                queries.push(o.positions[v].as_vec3());
                who.push(([v as u32, v as u32, v as u32], [1.0, 0.0, 0.0], a / 3.0));
            }
        }
        for &(a, b, f) in &edges {
            queries.push(((o.positions[a as usize] + o.positions[b as usize]) * 0.5).as_vec3());
            who.push(([a, b, a], [0.5, 0.5, 0.0], areas[f] / 3.0));
        }
        for (h, (v, beta, w)) in input_bvh.closest_points(&queries).into_iter().zip(who) {
            let Some(h) = h else { continue };
            let n = mesh.face_normal(h.face as usize).as_dvec3();
            if n == DVec3::ZERO || !(w > 0.0) {
                continue;
            }
            let p = h.point.as_dvec3();
            let q = v.iter().zip(beta).map(|(&x, b)| b * o.positions[x as usize]).sum::<DVec3>();
            let n = direction(q - p, n);
            res.push(Residual { v, beta, n, p, w });
        }
        // Residuals touching each vertex (CSR).
        let mut rs = vec![0u32; nv + 1];
        for r in &res {
            for k in 0..3 {
                if r.beta[k] != 0.0 && (k == 0 || r.v[k] != r.v[0]) {
                    rs[r.v[k] as usize + 1] += 1;
                }
            }
        }
        for i in 0..nv {
            rs[i + 1] += rs[i];
        }
        let mut fill = rs.clone();
        let mut rl = vec![(0u32, 0u8); rs[nv] as usize];
        for (i, r) in res.iter().enumerate() {
            for k in 0..3 {
                if r.beta[k] != 0.0 && (k == 0 || r.v[k] != r.v[0]) {
                    rl[fill[r.v[k] as usize] as usize] = (i as u32, k as u8);
                    fill[r.v[k] as usize] += 1;
                }
            }
        }
        let anchor = o.positions.clone();
        for _ in 0..sweeps {
            for v in 0..nv {
                if !movable[v] || rs[v + 1] == rs[v] {
                    continue;
                }
                let (mut a, mut rhs) = ([0f64; 6], DVec3::ZERO);
                for &(i, k) in &rl[rs[v] as usize..rs[v + 1] as usize] {
                    let r = &res[i as usize];
                    let k = k as usize;
                    let bk = r.beta[k];
                    // Residual n·(bk x + rest − p): the other corners at their current place.
                    let mut rest = DVec3::ZERO;
                    for j in 0..3 {
                        if j != k && r.v[j] != v as u32 {
                            rest += r.beta[j] * o.positions[r.v[j] as usize];
                        }
                    }
                    let target = r.n.dot(r.p - rest);
                    let s = r.w * bk * bk;
                    let n = r.n;
                    a[0] += s * n.x * n.x;
                    a[1] += s * n.x * n.y;
                    a[2] += s * n.x * n.z;
                    a[3] += s * n.y * n.y;
                    a[4] += s * n.y * n.z;
                    a[5] += s * n.z * n.z;
                    rhs += (r.w * bk * target) * n;
                }
                let lambda = ANCHOR * (a[0] + a[3] + a[5]) / 3.0;
                if !(lambda > 0.0) {
                    continue;
                }
                a[0] += lambda;
                a[3] += lambda;
                a[5] += lambda;
                rhs += lambda * anchor[v];
                let Some(x) = solve_symmetric3(&a, rhs, 0.0) else { continue };
                let old = o.positions[v];
                for step in [1.0, 0.5] {
                    let p = old + (x - old) * step;
                    if acceptable(o, &star[start[v] as usize..start[v + 1] as usize], v as u32, p) {
                        o.positions[v] = p;
                        break;
                    }
                }
            }
        }
    }
}

/// The unit direction of `d` when it is long enough to have one, else `fallback`.
fn direction(d: DVec3, fallback: DVec3) -> DVec3 {
    let l = d.length();
    if l > 1e-7 {
        d / l
    } else {
        fallback
    }
}

/// True when moving `v` to `p` keeps every face around it from flipping or becoming
/// much worse shaped (quality below half its current value and below 0.1).
fn acceptable(o: &Outcome, star: &[u32], v: u32, p: DVec3) -> bool {
    for &f in star {
        let t = o.faces[f as usize];
        let k = t.iter().position(|&x| x == v).unwrap_or(0);
        let (p1, p2) = (o.positions[t[(k + 1) % 3] as usize], o.positions[t[(k + 2) % 3] as usize]);
        let p0 = o.positions[v as usize];
        let old = (p1 - p0).cross(p2 - p0);
        let new = (p1 - p).cross(p2 - p);
        if !(old.dot(new) > 0.0) {
            return false;
        }
        let q = |a: DVec3, b: DVec3, c: DVec3, cr: DVec3| {
            let m = (b - a).length_squared().max((c - a).length_squared()).max((c - b).length_squared());
            if m > 0.0 {
                cr.length() / m
            } else {
                0.0
            }
        };
        let (qo, qn) = (q(p0, p1, p2, old), q(p, p1, p2, new));
        if qn < 0.5 * qo && qn < 0.1 {
            return false;
        }
        // The normal may turn, but not by more than 60°.
        if old.dot(new) < 0.5 * old.length() * new.length() {
            return false;
        }
    }
    true
}
