//! Loop and midpoint subdivision, matching MeshLab's filters with threshold 0.
//!
//! Each iteration splits every triangle 1-to-4: a new vertex on every edge, four child
//! faces per face. Vertex order: the old vertices first, at their old indices (so
//! keypoint ids stay valid), then one new vertex per edge in [`EdgeMap`] order. Face
//! order: the four children of face `f` are faces `4f..4f+4` (corner, corner, corner,
//! centre), so per-face data is the parent's, repeated.
//!
//! # Positions
//! - Midpoint: old vertices stay, new ones are edge midpoints.
//! - Loop (Loop's original weights, as MeshLab's `loopweight = Loop`):
//!   - odd (edge) vertex of an interior edge `ab` with opposite vertices `c`, `d`:
//!     `3/8 (a + b) + 1/8 (c + d)`; of a boundary edge: the midpoint;
//!   - even (old) vertex of valence `k` inside the surface:
//!     `(1 − kβ) v + β Σ neighbours`, `β = (5/8 − (3/8 + cos(2π/k)/4)²)/k` for `k > 3`,
//!     `3/16` otherwise; on the boundary: `3/4 v + 1/8 (l + r)` with `l`, `r` its two
//!     boundary neighbours (the interior is ignored, so boundaries stay boundaries and
//!     converge to cubic B-splines).
//!   - A non-manifold (bow-tie) vertex uses only the fan of the first face (lowest index)
//!     that contains it, as MeshLab does.
//!   - Meshes with non-manifold edges (three or more faces on an edge) are refused, as
//!     MeshLab refuses them; midpoint subdivision accepts them.
//!
//! # Attributes
//! - Colours and float vertex attributes are interpolated *linearly*, for both schemes:
//!   an old vertex keeps its value, a new one takes the mean of its edge's ends. This is
//!   exactly [`interpolate_vertex_data`] through the returned [`VertexMap`]; the Loop
//!   stencil is not applied to colours, since it would blur colour detail that belongs to
//!   the input vertices (MeshLab itself blends colours linearly for new vertices).
//! - Integer vertex attributes (labels) are copied from the nearer end of the edge (the
//!   lower corner of the parent face on the tie), never averaged; old vertices keep theirs.
//! - Face attributes and masks: every child face inherits its parent's values (cap faces
//!   stay cap faces).
//! - Per-corner UVs: each new corner gets the midpoint of its parent face's two corner
//!   UVs. One new UV entry is made per (edge, UV pair): two faces share it only when they
//!   share the UV indices of that edge, so texture seams stay seams.
//! - Normals, when present, are recomputed on the new surface; keypoints keep their ids;
//!   the texture is kept.
//!
//! # The vertex map
//! - Midpoint: exact: the input face and barycentric coordinates of the point each vertex
//!   lies at (composed across iterations).
//! - Loop: the point each vertex was *derived from* in the parametrisation of the input
//!   by its control mesh: an old vertex maps to its own input position (a corner of one
//!   of its faces), a new vertex to the midpoint of its edge on one of the edge's faces
//!   (composed across iterations through the child faces). Loop moves vertices off those
//!   points, by up to a fraction of an edge length.

use super::transfer::{interpolate_vertex_data, map_by_closest_point, VertexMap};
use super::Resampled;
use crate::error::{Error, ErrorKind, Result};
use crate::mesh::{EdgeMap, Mesh, Uvs};
use glam::{Vec2, Vec3};
use rayon::prelude::*;

/// Which subdivision rule to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubdivisionScheme {
    /// Loop's approximating scheme (smooths the surface).
    Loop,
    /// Midpoint (1-to-4) split; positions stay on the input surface.
    Midpoint,
}

/// Options of [`subdivide`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubdivideOptions {
    /// The rule. Default value: Loop.
    pub scheme: SubdivisionScheme,
    /// Number of 1-to-4 iterations. Default value: 1.
    pub iterations: usize,
    /// Instead of a fixed count, iterate until at least this many faces (0: use `iterations`).
    /// Default value: 0.
    pub min_faces: usize,
}

impl SubdivideOptions {
    /// The defaults.
    pub const DEFAULT: Self =
        SubdivideOptions { scheme: SubdivisionScheme::Loop, iterations: 1, min_faces: 0 };
}

impl Default for SubdivideOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Most iterations [`subdivide`] runs.
pub const MAX_ITERATIONS: usize = 10;
/// Most faces [`subdivide`] produces.
pub const MAX_FACES: usize = 50_000_000;

/// The number of iterations `options` asks for on a mesh of `faces` faces.
fn iteration_count(faces: usize, options: &SubdivideOptions) -> Result<usize> {
    let count_after = |k: usize| faces.saturating_mul(4usize.saturating_pow(k as u32));
    if options.min_faces > 0 {
        let mut k = 0;
        while count_after(k) < options.min_faces {
            k += 1;
            if k > MAX_ITERATIONS || count_after(k) > MAX_FACES {
                return Err(Error::new(
                    ErrorKind::Unreachable,
                    format!(
                        "reaching {} faces from {faces} would take more than {MAX_ITERATIONS} iterations \
                         or more than {MAX_FACES} faces",
                        options.min_faces
                    ),
                )
                .with_fix("ask for fewer faces"));
            }
        }
        return Ok(k);
    }
    let k = options.iterations;
    if k > MAX_ITERATIONS || count_after(k) > MAX_FACES {
        return Err(Error::invalid_argument(format!(
            "{k} iterations would give {} faces (at most {MAX_ITERATIONS} iterations and {MAX_FACES} faces)",
            count_after(k)
        ))
        .with_fix("use fewer iterations"));
    }
    Ok(k)
}

/// Subdivides `mesh`.
///
/// Fails on a mesh without faces, on one that does not validate (indices out of range,
/// non-finite coordinates), for Loop on one with non-manifold edges, and with
/// [`ErrorKind::Unreachable`] when `min_faces` needs more than [`MAX_ITERATIONS`]
/// iterations or [`MAX_FACES`] faces.
pub fn subdivide(mesh: &Mesh, options: &SubdivideOptions) -> Result<Resampled> {
    if mesh.faces.is_empty() {
        return Err(Error::invalid_data("the mesh has no faces to subdivide")
            .with_fix("check that the input file holds a triangle mesh"));
    }
    mesh.validate()?;
    let iterations = iteration_count(mesh.faces.len(), options)?;

    // The map of the input's own vertices: a corner of the first face using each, or the
    // closest surface point for vertices no face uses.
    let nv = mesh.vertex_count();
    let mut map = VertexMap { face: vec![u32::MAX; nv], bary: vec![Vec3::ZERO; nv] };
    for (f, t) in mesh.faces.iter().enumerate().rev() {
        for (k, &v) in t.iter().enumerate() {
            map.face[v as usize] = f as u32;
            map.bary[v as usize] = Vec3::AXES[k];
        }
    }
    let lonely: Vec<usize> = (0..nv).filter(|&v| map.face[v] == u32::MAX).collect();
    if !lonely.is_empty() {
        let pts: Vec<Vec3> = lonely.iter().map(|&v| mesh.positions[v]).collect();
        let m = map_by_closest_point(mesh, &pts);
        for (i, &v) in lonely.iter().enumerate() {
            map.face[v] = m.face[i];
            map.bary[v] = m.bary[i];
        }
    }

    // Geometry and connectivity, iteration by iteration, with the face tree: for every
    // current face, its input face and its corners' barycentrics there.
    let mut positions = mesh.positions.clone();
    let mut faces = mesh.faces.clone();
    let mut root: Vec<u32> = (0..mesh.faces.len() as u32).collect();
    let mut corners: Vec<[Vec3; 3]> = vec![[Vec3::X, Vec3::Y, Vec3::Z]; mesh.faces.len()];
    let mut uvs = mesh.uvs.clone();
    for _ in 0..iterations {
        let cur = Mesh::new(std::mem::take(&mut positions), std::mem::take(&mut faces));
        let em = EdgeMap::new(&cur);
        let non_manifold = (0..em.len()).filter(|&e| em.faces_of(e).len() > 2).count();
        if options.scheme == SubdivisionScheme::Loop && non_manifold > 0 {
            let [a, b] = em.edges[(0..em.len()).find(|&e| em.faces_of(e).len() > 2).unwrap()];
            return Err(Error::invalid_data(format!(
                "{non_manifold} edges have three or more faces; Loop subdivision needs a manifold mesh"
            ))
            .at(format!("edge {a}-{b}"))
            .with_fix("repair the non-manifold edges, or use midpoint subdivision"));
        }
        positions = match options.scheme {
            SubdivisionScheme::Loop => loop_positions(&cur, &em),
            SubdivisionScheme::Midpoint => midpoint_positions(&cur, &em),
        };
        let n_old = cur.vertex_count() as u32;
        // The new vertices' map entries: the edge midpoint on the edge's first face.
        let new_map: Vec<(u32, Vec3)> = (0..em.len())
            .into_par_iter()
            .map(|e| {
                let f = em.faces_of(e)[0] as usize;
                let [a, b] = em.edges[e];
                let t = cur.faces[f];
                let ka = t.iter().position(|&x| x == a).unwrap();
                let kb = t.iter().position(|&x| x == b).unwrap();
                let c = &corners[f];
                (root[f], (c[ka] + c[kb]) * 0.5)
            })
            .collect();
        for (f, b) in new_map {
            map.face.push(f);
            map.bary.push(b);
        }
        // Children: [a, m0, m2], [m0, b, m1], [m2, m1, c], [m0, m1, m2].
        faces = Vec::with_capacity(cur.faces.len() * 4);
        let mut new_root = Vec::with_capacity(cur.faces.len() * 4);
        let mut new_corners = Vec::with_capacity(cur.faces.len() * 4);
        for (f, t) in cur.faces.iter().enumerate() {
            let fe = em.face_edges[f];
            let [a, b, c] = *t;
            let [m0, m1, m2] = [n_old + fe[0], n_old + fe[1], n_old + fe[2]];
            faces.extend_from_slice(&[[a, m0, m2], [m0, b, m1], [m2, m1, c], [m0, m1, m2]]);
            let [ca, cb, cc] = corners[f];
            let (d0, d1, d2) = ((ca + cb) * 0.5, (cb + cc) * 0.5, (cc + ca) * 0.5);
            new_corners.extend_from_slice(&[[ca, d0, d2], [d0, cb, d1], [d2, d1, cc], [d0, d1, d2]]);
            new_root.extend_from_slice(&[root[f]; 4]);
        }
        if let Some(uv) = &uvs {
            uvs = Some(split_uvs(uv, &cur, &em));
        }
        root = new_root;
        corners = new_corners;
    }

    let mut out = Mesh::new(positions, faces);
    interpolate_vertex_data(mesh, &map).apply_to(&mut out);
    out.uvs = uvs;
    out.texture = mesh.texture.clone();
    out.keypoints = mesh.keypoints.clone();
    out.face_attributes = mesh.face_attributes.iter().map(|(k, a)| (k.clone(), a.gather(&root))).collect();
    if mesh.normals.is_some() {
        out.update_normals();
    }
    Ok(Resampled { mesh: out, map })
}

/// Midpoint rule: old vertices stay, one new vertex at the middle of every edge.
fn midpoint_positions(m: &Mesh, em: &EdgeMap) -> Vec<Vec3> {
    let mut p = Vec::with_capacity(m.vertex_count() + em.len());
    p.extend_from_slice(&m.positions);
    p.par_extend(
        em.edges.par_iter().map(|&[a, b]| (m.positions[a as usize] + m.positions[b as usize]) * 0.5),
    );
    p
}

/// Loop's even-vertex weight β for an interior vertex of valence `k`.
fn loop_beta(k: usize) -> f32 {
    if k > 3 {
        let c = 3.0 / 8.0 + (2.0 * std::f64::consts::PI / k as f64).cos() / 4.0;
        ((5.0 / 8.0 - c * c) / k as f64) as f32
    } else {
        3.0 / 16.0
    }
}

/// The vertex of face `t` that is neither `a` nor `b`.
#[inline]
fn opposite(t: [u32; 3], a: u32, b: u32) -> u32 {
    t.into_iter().find(|&x| x != a && x != b).unwrap_or(t[0])
}

/// Loop rule: the new positions of the old vertices, then one per edge.
fn loop_positions(m: &Mesh, em: &EdgeMap) -> Vec<Vec3> {
    let nv = m.vertex_count();
    let pos = &m.positions;
    // Vertex → faces (CSR) to find each vertex's first face and walk its fan.
    let (start, vf) = crate::mesh::vertex_faces(m);
    let even = (0..nv as u32).into_par_iter().map(|v| {
        let fan = &vf[start[v as usize] as usize..start[v as usize + 1] as usize];
        match fan.first() {
            None => pos[v as usize],
            Some(&f0) => even_position(m, em, v, f0, fan.len()),
        }
    });
    let odd = em.edges.par_iter().enumerate().map(|(e, &[a, b])| {
        let fs = em.faces_of(e);
        let (pa, pb) = (pos[a as usize], pos[b as usize]);
        if fs.len() == 2 {
            let c = opposite(m.faces[fs[0] as usize], a, b);
            let d = opposite(m.faces[fs[1] as usize], a, b);
            (pa + pb) * (3.0 / 8.0) + (pos[c as usize] + pos[d as usize]) * (1.0 / 8.0)
        } else {
            (pa + pb) * 0.5
        }
    });
    let mut out: Vec<Vec3> = Vec::with_capacity(nv + em.len());
    out.par_extend(even);
    out.par_extend(odd);
    out
}

/// Walks the fan of `v` that contains face `f0` and applies Loop's even rule to it.
/// `limit` (the number of faces at `v`) bounds the walk on degenerate input.
fn even_position(m: &Mesh, em: &EdgeMap, v: u32, f0: u32, limit: usize) -> Vec3 {
    let pos = &m.positions;
    // The edges of face f at v: (edge index, other end) for both sides touching v.
    let sides = |f: u32| -> [(u32, u32); 2] {
        let t = m.faces[f as usize];
        let fe = em.face_edges[f as usize];
        let k = t.iter().position(|&x| x == v).unwrap_or(0);
        // Side k is (t[k], t[k+1]); side k+2 is (t[k+2], t[k]).
        [(fe[k], t[(k + 1) % 3]), (fe[(k + 2) % 3], t[(k + 2) % 3])]
    };
    // Walks from f0 leaving through `side`; returns the neighbours met, and the last
    // neighbour if the walk ended on a boundary edge (None when it closed the fan).
    let walk = |side: usize, out: &mut Vec<u32>| -> Option<u32> {
        let mut f = f0;
        let (mut e, mut w) = sides(f0)[side];
        for _ in 0..=limit {
            out.push(w);
            let fs = em.faces_of(e as usize);
            if fs.len() != 2 {
                return Some(w);
            }
            let g = if fs[0] == f { fs[1] } else { fs[0] };
            if g == f0 {
                return None;
            }
            let s = sides(g);
            let next = if s[0].0 == e { s[1] } else { s[0] };
            f = g;
            (e, w) = next;
        }
        None
    };
    let mut ring = Vec::with_capacity(8);
    match walk(0, &mut ring) {
        None => {
            // Closed fan: the neighbours are the `ring` (each met once).
            let k = ring.len();
            let beta = loop_beta(k);
            let sum = ring.iter().fold(Vec3::ZERO, |s, &w| s + pos[w as usize]);
            pos[v as usize] * (1.0 - k as f32 * beta) + sum * beta
        }
        Some(r) => {
            let mut other = Vec::with_capacity(8);
            let l = walk(1, &mut other).unwrap_or(r);
            pos[v as usize] * 0.75 + (pos[l as usize] + pos[r as usize]) * 0.125
        }
    }
}

/// Splits the per-corner UVs with the faces: a new UV entry per (edge, UV pair), shared by
/// two faces only when they share that edge's UV indices.
fn split_uvs(uv: &Uvs, m: &Mesh, em: &EdgeMap) -> Uvs {
    let mut coords: Vec<Vec2> = uv.coords.clone();
    // New UV index of side k of face f.
    let mut side_uv = vec![[u32::MAX; 3]; m.faces.len()];
    let mut out_faces = Vec::with_capacity(m.faces.len() * 4);
    for f in 0..m.faces.len() {
        let tu = uv.faces[f];
        let t = m.faces[f];
        for k in 0..3 {
            let (ua, ub) = (tu[k], tu[(k + 1) % 3]);
            let e = em.face_edges[f][k] as usize;
            let mut found = u32::MAX;
            for &g in em.faces_of(e) {
                if g as usize >= f {
                    continue;
                }
                let tg = m.faces[g as usize];
                let ug = uv.faces[g as usize];
                for j in 0..3 {
                    if em.face_edges[g as usize][j] as usize == e {
                        let (va, vb) = (ug[j], ug[(j + 1) % 3]);
                        // Same UV indices at the same geometric ends.
                        let same = (tg[j] == t[k] && va == ua && vb == ub)
                            || (tg[j] == t[(k + 1) % 3] && va == ub && vb == ua);
                        if same {
                            found = side_uv[g as usize][j];
                        }
                    }
                }
            }
            if found == u32::MAX {
                found = coords.len() as u32;
                coords.push((uv.coords[ua as usize] + uv.coords[ub as usize]) * 0.5);
            }
            side_uv[f][k] = found;
        }
        let [a, b, c] = tu;
        let [m0, m1, m2] = side_uv[f];
        out_faces.extend_from_slice(&[[a, m0, m2], [m0, b, m1], [m2, m1, c], [m0, m1, m2]]);
    }
    Uvs { coords, faces: out_faces }
}
