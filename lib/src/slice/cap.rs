//! Capping a cut: the cut edges on the plane are chained into loops and every loop is
//! filled at once with spade's constrained Delaunay triangulation, keeping the triangles
//! inside an odd number of loops (even-odd), so non-convex loops, several loops and loops
//! inside loops all work. Optionally the cap is refined towards the cut's edge length.

use super::cut::Cut;
use super::plane::Plane;
use crate::error::{Error, Result};
use crate::mesh::{Attribute, AttributeValues, CAP_ATTRIBUTE};
use glam::{DVec3, Vec2};
use spade::{ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation};
use std::collections::HashMap;

/// What [`cap`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct CapReport {
    /// Closed cut loops filled.
    pub loops: usize,
    /// Cap faces added.
    pub faces: usize,
    /// Vertices added inside the cap by refinement.
    pub added_vertices: usize,
    /// Cut vertices merged because they lay within the tolerance of one another.
    pub welded_vertices: usize,
    /// Mean length of the cut edges (metres).
    pub mean_edge_length: f64,
    /// Length-weighted centroid of the cut loops.
    pub centre: DVec3,
}

fn fmt_point(p: DVec3) -> String {
    format!("({:.6}, {:.6}, {:.6})", p.x, p.y, p.z)
}

/// Merges cut vertices closer than `tol` to one another (a mesh with split seams, or
/// near-duplicate scan points), drops faces that collapse, and returns how many merged.
fn weld_on_plane(cut: &mut Cut, tol: f64) -> usize {
    let m = &mut cut.mesh;
    let mut cand: Vec<u32> = (0..m.positions.len() as u32).filter(|&v| cut.on_plane[v as usize]).collect();
    cand.sort_by(|&a, &b| m.positions[a as usize].x.total_cmp(&m.positions[b as usize].x));
    let mut target: HashMap<u32, u32> = HashMap::new();
    for i in 0..cand.len() {
        let a = cand[i];
        if target.contains_key(&a) {
            continue;
        }
        let pa = m.positions[a as usize].as_dvec3();
        for &b in &cand[i + 1..] {
            let pb = m.positions[b as usize].as_dvec3();
            if pb.x - pa.x > tol {
                break;
            }
            if !target.contains_key(&b) && pa.distance(pb) <= tol {
                target.insert(b, a);
            }
        }
    }
    if target.is_empty() {
        return 0;
    }
    for t in &mut m.faces {
        for v in t.iter_mut() {
            if let Some(&w) = target.get(v) {
                *v = w;
            }
        }
    }
    let keep: Vec<bool> = m.faces.iter().map(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2]).collect();
    if keep.iter().any(|&k| !k) {
        m.retain_faces(&keep);
        let mut i = 0;
        cut.source_face.retain(|_| {
            i += 1;
            keep[i - 1]
        });
    }
    target.len()
}

fn extend_default(a: &Attribute, count: usize) -> Attribute {
    let extra = count * a.dim;
    let values = match &a.values {
        AttributeValues::F32(v) => {
            AttributeValues::F32(v.iter().copied().chain(std::iter::repeat_n(0.0, extra)).collect())
        }
        AttributeValues::I32(v) => {
            AttributeValues::I32(v.iter().copied().chain(std::iter::repeat_n(0, extra)).collect())
        }
        AttributeValues::U8(v) => {
            AttributeValues::U8(v.iter().copied().chain(std::iter::repeat_n(0, extra)).collect())
        }
    };
    Attribute { dim: a.dim, values }
}

/// Fills the cut of `cut` on `plane` with cap faces facing along the plane's normal, and
/// marks them in the `cap` face mask (faces already marked as cap stay marked). The cut
/// edges are the boundary edges of the kept part whose two ends lie on the plane.
///
/// With `refine`, spade adds vertices inside the cap until its triangles are no larger
/// than equilateral ones with the cut's mean edge length (the cut edges are kept).
/// Fails, naming a point of the offending loop, when a cut curve is not closed (the mesh
/// below the plane has a hole reaching it), a loop is degenerate, or loops cross.
pub fn cap(cut: &mut Cut, plane: &Plane, refine: bool, tolerance: f64) -> Result<CapReport> {
    let welded = weld_on_plane(cut, tolerance);
    let mesh = &mut cut.mesh;
    let key = |a: u32, b: u32| ((a as u64) << 32) | b as u64;
    let mut half: HashMap<u64, u32> = HashMap::new();
    for t in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if cut.on_plane[a as usize] && cut.on_plane[b as usize] {
                *half.entry(key(a, b)).or_default() += 1;
            }
        }
    }
    let mut next: HashMap<u32, Vec<u32>> = HashMap::new();
    for (&h, _) in half.iter() {
        let (a, b) = ((h >> 32) as u32, h as u32);
        if !half.contains_key(&key(b, a)) {
            next.entry(a).or_default().push(b);
        }
    }
    let mut starts: Vec<u32> = next.keys().copied().collect();
    starts.sort_unstable();
    for v in next.values_mut() {
        v.sort_unstable();
    }
    let positions_snapshot = mesh.positions.clone();
    let pos = |v: u32| positions_snapshot[v as usize].as_dvec3();
    let mut loops: Vec<Vec<u32>> = Vec::new();
    for s in starts {
        while next.get(&s).is_some_and(|v| !v.is_empty()) {
            let mut lp = vec![s];
            let mut cur = s;
            loop {
                let Some(to) = next.get_mut(&cur).and_then(|v| v.pop()) else {
                    return Err(Error::invalid_data(format!(
                        "the cut is not a closed curve: it ends at {}; the mesh below the plane has a hole or \
                         open boundary reaching the plane",
                        fmt_point(pos(cur))
                    ))
                    .with_fix("close the hole, or cut lower (a smaller --height)"));
                };
                if to == s {
                    break;
                }
                lp.push(to);
                cur = to;
            }
            loops.push(lp);
        }
    }
    if loops.is_empty() {
        return Err(Error::invalid_data("the slice plane only touches the mesh: there is no cut to cap")
            .with_fix("move the plane into the mesh"));
    }
    // 2D coordinates in the plane, u × v = normal, so counter-clockwise is along the normal.
    let u = plane.normal.any_orthonormal_vector();
    let v = plane.normal.cross(u);
    let to2 = |p: DVec3| {
        let d = p - plane.point;
        Point2::new(d.dot(u), d.dot(v))
    };
    let mut index: HashMap<u32, usize> = HashMap::new();
    let mut verts: Vec<u32> = Vec::new();
    let mut points: Vec<Point2<f64>> = Vec::new();
    let mut edges: Vec<[usize; 2]> = Vec::new();
    let (mut total_len, mut centre, mut edge_count) = (0.0, DVec3::ZERO, 0usize);
    for lp in &loops {
        let area2: f64 = (0..lp.len())
            .map(|i| {
                let (a, b) = (to2(pos(lp[i])), to2(pos(lp[(i + 1) % lp.len()])));
                a.x * b.y - a.y * b.x
            })
            .sum();
        let perimeter: f64 = (0..lp.len()).map(|i| pos(lp[i]).distance(pos(lp[(i + 1) % lp.len()]))).sum();
        if lp.len() < 3 || area2.abs() <= 1e-12 * perimeter * perimeter {
            return Err(Error::invalid_data(format!(
                "a cut loop of {} vertices at {} is degenerate (it encloses no area)",
                lp.len(),
                fmt_point(pos(lp[0]))
            ))
            .with_fix("move the plane off the sliver, or clean the mesh"));
        }
        let ids: Vec<usize> = lp
            .iter()
            .map(|&mv| {
                *index.entry(mv).or_insert_with(|| {
                    verts.push(mv);
                    points.push(to2(pos(mv)));
                    verts.len() - 1
                })
            })
            .collect();
        for i in 0..ids.len() {
            edges.push([ids[i], ids[(i + 1) % ids.len()]]);
            let (a, b) = (pos(lp[i]), pos(lp[(i + 1) % lp.len()]));
            let w = a.distance(b);
            total_len += w;
            centre += w * 0.5 * (a + b);
            edge_count += 1;
        }
    }
    let mut conflicts = Vec::new();
    let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::try_bulk_load_cdt(points, edges, |e| {
        conflicts.push(e)
    })
    .map_err(|e| Error::invalid_data(format!("the cut has an invalid point: {e}")))?;
    if let Some(&[a, _]) = conflicts.first() {
        let p = if cdt.num_vertices() == verts.len() { fmt_point(pos(verts[a])) } else { "the cut".into() };
        return Err(Error::invalid_data(format!(
            "the cut loops intersect themselves or each other near {p}"
        ))
        .with_fix("repair the self-intersecting surface, or move the plane"));
    }
    if cdt.num_vertices() != verts.len() {
        return Err(Error::invalid_data(
            "the cut has coincident points that spade merged (vertices closer than f64 precision)",
        )
        .with_fix("weld duplicate vertices of the mesh first"));
    }
    let mean_edge = total_len / edge_count.max(1) as f64;
    if refine && mean_edge > 0.0 {
        let area = 3f64.sqrt() / 4.0 * mean_edge * mean_edge;
        cdt.refine(
            RefinementParameters::<f64>::new()
                .exclude_outer_faces(true)
                .keep_constraint_edges()
                .with_max_allowed_area(area)
                .with_max_additional_vertices(1_000_000),
        );
    }
    // Even-odd parity by flood fill: crossing a constraint edge flips inside/outside.
    let nf = cdt.num_all_faces();
    let mut parity: Vec<i8> = vec![-1; nf];
    let mut stack: Vec<usize> = Vec::new();
    for f in cdt.inner_faces() {
        for e in f.adjacent_edges() {
            if e.rev().face().is_outer() {
                let fi = f.fix().index();
                let p = e.is_constraint_edge() as i8;
                if parity[fi] < 0 {
                    parity[fi] = p;
                    stack.push(fi);
                }
            }
        }
    }
    let inner: Vec<_> = cdt.inner_faces().map(|f| f.fix()).collect();
    let mut by_index = vec![None; nf];
    for h in &inner {
        by_index[h.index()] = Some(*h);
    }
    while let Some(fi) = stack.pop() {
        let h = by_index[fi].expect("inner face");
        let f = cdt.face(h);
        for e in f.adjacent_edges() {
            let g = e.rev().face();
            if let Some(gi) = g.as_inner() {
                let gi = gi.index();
                if parity[gi] < 0 {
                    parity[gi] = parity[fi] ^ e.is_constraint_edge() as i8;
                    stack.push(gi);
                }
            }
        }
    }
    // Vertices added by refinement go on the plane at the end of the mesh.
    let base = mesh.positions.len() as u32;
    let n_cdt = cdt.num_vertices();
    let added = n_cdt - verts.len();
    let mut map: Vec<u32> = verts.clone();
    for i in verts.len()..n_cdt {
        let p = cdt.vertex(spade::handles::FixedVertexHandle::from_index(i)).position();
        let q = plane.point + p.x * u + p.y * v;
        mesh.positions.push(q.as_vec3());
        cut.on_plane.push(true);
        map.push(base + (i - verts.len()) as u32);
    }
    if added > 0 {
        // Copy per-vertex data from the nearest cut vertex.
        let nearest: Vec<u32> = (0..added)
            .map(|k| {
                let q = mesh.positions[base as usize + k].as_dvec3();
                *verts
                    .iter()
                    .min_by(|&&a, &&b| pos2(mesh, a, q).total_cmp(&pos2(mesh, b, q)))
                    .expect("a cut vertex")
            })
            .collect();
        let src: Vec<u32> = (0..base).chain(nearest.iter().copied()).collect();
        if let Some(c) = &mut mesh.colors {
            let extra: Vec<_> = nearest.iter().map(|&s| c[s as usize]).collect();
            c.extend(extra);
        }
        if let Some(nr) = &mut mesh.normals {
            nr.extend(std::iter::repeat_n(plane.normal.as_vec3(), added));
        }
        for a in mesh.vertex_attributes.values_mut() {
            *a = a.gather(&src);
        }
    }
    let first_cap = mesh.faces.len();
    for f in cdt.inner_faces() {
        if parity[f.fix().index()] == 1 {
            let [a, b, c] = f.vertices().map(|h| map[h.fix().index()]);
            mesh.faces.push([a, b, c]);
        }
    }
    let cap_faces = mesh.faces.len() - first_cap;
    // Watertight check: every cut edge a→b needs the cap edge b→a.
    let mut cap_half: std::collections::HashSet<u64> = std::collections::HashSet::new();
    for t in &mesh.faces[first_cap..] {
        for k in 0..3 {
            cap_half.insert(key(t[k], t[(k + 1) % 3]));
        }
    }
    for lp in &loops {
        for i in 0..lp.len() {
            let (a, b) = (lp[i], lp[(i + 1) % lp.len()]);
            if !cap_half.contains(&key(b, a)) {
                return Err(Error::invalid_data(format!(
                    "the cap does not follow the cut near {} (overlapping or collinear cut edges)",
                    fmt_point(pos(a))
                ))
                .with_fix("clean the mesh, or move the plane slightly"));
            }
        }
    }
    if let Some(uv) = &mut mesh.uvs {
        let zero = match uv.coords.last() {
            Some(&c) if c == Vec2::ZERO => (uv.coords.len() - 1) as u32,
            _ => {
                uv.coords.push(Vec2::ZERO);
                (uv.coords.len() - 1) as u32
            }
        };
        uv.faces.extend(std::iter::repeat_n([zero; 3], cap_faces));
    }
    let old_cap = mesh.face_mask(CAP_ATTRIBUTE);
    for a in mesh.face_attributes.values_mut() {
        *a = extend_default(a, cap_faces);
    }
    let mut mask = old_cap.map(|mut m| {
        m.truncate(first_cap);
        m
    });
    let mask = mask.get_or_insert_with(|| vec![false; first_cap]);
    mask.resize(first_cap + cap_faces, true);
    mesh.set_face_mask(CAP_ATTRIBUTE, mask);
    cut.source_face.extend(std::iter::repeat_n(u32::MAX, cap_faces));
    Ok(CapReport {
        loops: loops.len(),
        faces: cap_faces,
        added_vertices: added,
        welded_vertices: welded,
        mean_edge_length: mean_edge,
        centre: if total_len > 0.0 { centre / total_len } else { plane.point },
    })
}

fn pos2(mesh: &crate::mesh::Mesh, v: u32, q: DVec3) -> f64 {
    mesh.positions[v as usize].as_dvec3().distance_squared(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;
    use glam::Vec3;

    /// Walls standing below z = 0 on each counter-clockwise polyline loop: their top edges
    /// are the cut, oriented as the outside of a solid below would be (holes `true`
    /// reversed).
    fn fence(loops: &[Vec<[f32; 2]>]) -> Cut {
        fence_holes(loops, &vec![false; loops.len()])
    }

    fn fence_holes(loops: &[Vec<[f32; 2]>], hole: &[bool]) -> Cut {
        let mut m = Mesh::default();
        for (lp, &hole) in loops.iter().zip(hole) {
            let base = m.positions.len() as u32;
            m.positions.extend(lp.iter().map(|p| Vec3::new(p[0], p[1], 0.0)));
            let apex = m.positions.len() as u32;
            m.positions.push(Vec3::new(lp[0][0], lp[0][1], -1.0));
            for i in 0..lp.len() as u32 {
                let (a, b) = (base + i, base + (i + 1) % lp.len() as u32);
                m.faces.push(if hole { [a, b, apex] } else { [b, a, apex] });
            }
        }
        let on_plane = m.positions.iter().map(|p| p.z == 0.0).collect();
        let n = m.faces.len() as u32;
        Cut { mesh: m, on_plane, source_face: (0..n).collect() }
    }

    fn cap_area(cut: &Cut) -> f64 {
        let mask = cut.mesh.face_mask(CAP_ATTRIBUTE).unwrap();
        (0..cut.mesh.face_count()).filter(|&f| mask[f]).map(|f| cut.mesh.face_area(f) as f64).sum()
    }

    const Z: Plane = Plane { point: DVec3::ZERO, normal: DVec3::Z };

    #[test]
    fn square_with_hole_and_island_fill_even_odd_facing_up() {
        let sq = |c: f32, r: f32| vec![[c - r, c - r], [c + r, c - r], [c + r, c + r], [c - r, c + r]];
        // A 4×4 square, a 2×2 hole in it, and a 1×1 island in the hole.
        let mut cut = fence_holes(&[sq(0.0, 2.0), sq(0.0, 1.0), sq(0.0, 0.5)], &[false, true, false]);
        let r = cap(&mut cut, &Z, false, 1e-9).unwrap();
        assert_eq!(r.loops, 3);
        assert!((cap_area(&cut) - (16.0 - 4.0 + 1.0)).abs() < 1e-9, "{}", cap_area(&cut));
        let mask = cut.mesh.face_mask(CAP_ATTRIBUTE).unwrap();
        for f in (0..cut.mesh.face_count()).filter(|&f| mask[f]) {
            assert!(cut.mesh.face_normal(f).z > 0.999999);
        }
        assert_eq!(r.added_vertices, 0);
    }

    #[test]
    fn non_convex_loop_and_refinement() {
        // An L-shape of area 3.
        let l = vec![[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 2.0], [0.0, 2.0]];
        let mut cut = fence(std::slice::from_ref(&l));
        cap(&mut cut, &Z, false, 1e-9).unwrap();
        assert!((cap_area(&cut) - 3.0).abs() < 1e-9);
        // A wavy non-convex disc of 96 short edges: refinement fills it with small triangles.
        let wavy: Vec<[f32; 2]> = (0..96)
            .map(|k| {
                let t = k as f32 / 96.0 * std::f32::consts::TAU;
                let r = 1.0 + 0.3 * (5.0 * t).cos();
                [r * t.cos(), r * t.sin()]
            })
            .collect();
        let shoelace: f64 = (0..96)
            .map(|i| {
                let (a, b) = (wavy[i], wavy[(i + 1) % 96]);
                0.5 * (a[0] as f64 * b[1] as f64 - a[1] as f64 * b[0] as f64)
            })
            .sum();
        let mut plain = fence(std::slice::from_ref(&wavy));
        cap(&mut plain, &Z, false, 1e-9).unwrap();
        assert!((cap_area(&plain) - shoelace).abs() < 1e-5 * shoelace);
        let mut cut = fence(&[wavy]);
        let r = cap(&mut cut, &Z, true, 1e-9).unwrap();
        assert!(r.added_vertices > 50, "{r:?}");
        assert!((cap_area(&cut) - shoelace).abs() < 1e-5 * shoelace);
        // Refined triangles are at most twice an equilateral one on the cut's mean edge (spade
        // cannot split the kept cut edges, so triangles along them may exceed the target).
        let mask = cut.mesh.face_mask(CAP_ATTRIBUTE).unwrap();
        let biggest = (0..cut.mesh.face_count())
            .filter(|&f| mask[f])
            .map(|f| cut.mesh.face_area(f))
            .fold(0.0, f32::max);
        assert!((biggest as f64) < 2.0 * 3f64.sqrt() / 4.0 * r.mean_edge_length.powi(2), "{biggest}");
    }

    #[test]
    fn crossing_and_degenerate_loops_are_errors() {
        let star: Vec<[f32; 2]> = (0..5)
            .map(|k| {
                let t = (90.0f32 + 144.0 * k as f32).to_radians();
                [t.cos(), t.sin()]
            })
            .collect();
        let e = cap(&mut fence(&[star]), &Z, false, 1e-9).unwrap_err();
        assert!(e.to_string().contains("intersect"), "{e}");
        let bow = vec![[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(cap(&mut fence(&[bow]), &Z, false, 1e-9).is_err());
        let flat = vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]];
        let e = cap(&mut fence(&[flat]), &Z, false, 1e-9).unwrap_err();
        assert!(e.to_string().contains("degenerate"), "{e}");
        // Two squares crossing each other.
        let a = vec![[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        let b = vec![[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]];
        assert!(cap(&mut fence(&[a, b]), &Z, false, 1e-9).is_err());
    }

    #[test]
    fn near_duplicate_cut_points_are_welded() {
        let mut cut = fence(&[vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]]);
        // Split the corner (1, 1) into two vertices 1e-9 apart, as a scan with split seams has.
        let m = &mut cut.mesh;
        m.positions.push(Vec3::new(1.0, 1.0 + 1e-9, 0.0));
        cut.on_plane.push(true);
        let dup = (m.positions.len() - 1) as u32;
        m.faces[2][1] = dup;
        let r = cap(&mut cut, &Z, false, 1e-6).unwrap();
        assert_eq!(r.welded_vertices, 1);
        assert!((cap_area(&cut) - 1.0).abs() < 1e-6);
    }
}
