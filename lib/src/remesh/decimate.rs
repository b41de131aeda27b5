//! Quadric edge-collapse decimation (Garland–Heckbert) with MeshLab's controls.
//!
//! The error of a vertex is the (area-weighted, see below) sum of squared distances to the
//! planes of the input faces around it (a quadric); collapsing an edge merges the two quadrics and
//! places the new vertex where the merged quadric is smallest. Like MeshLab's "Quadric Edge
//! Collapse Decimation" the cost is divided by the worst triangle quality the collapse
//! produces (clamped at [`DecimateOptions::quality_threshold`]), so slivers are avoided.
//! Unlike MeshLab, an ill-conditioned minimum (flat or cylindrical neighbourhoods) or one
//! farther from the edge than the edge is long falls back to the best point on the edge,
//! and a collapse that folds a triangle over is always refused.
//!
//! Two steps address the worst-case distance, which for coarse targets is set by a few
//! unlucky collapses and changes with tiny input perturbations:
//!
//! - Every result ends with a least-squares fit of its free vertices to the input surface
//!   (`decimate_refine.rs`): input vertices to the output and output vertices and edge
//!   midpoints to the input, as point-to-plane residuals along the actual closest-point
//!   direction, lowered by block Gauss–Seidel with the connectivity fixed. The collapse
//!   sequence only ever places a vertex by the quadric of its own cluster (distances to
//!   infinite planes, never to the input points the new faces pass by); the fit corrects
//!   that. On the gate meshes it lowers the mean by 5–15 % and the max by 5–30 %; at 10 %
//!   it costs one round (about +18 % time on a 99K → 10K foot), below 5 % three.
//! - Below 5 % of the input faces two decimations run side by side, with unweighted face
//!   quadrics (the plane's unit normal, as MeshLab's `UseArea = false`) and with
//!   √area-weighted ones, and the one with the smaller worst vertex distance is kept.
//!   Area weighting (the integral of squared distance) gives the best mean but lets small
//!   strongly curved features (toes, the heel) go first; unweighted quadrics protect them
//!   but treat slivers as much as big faces. Over jittered copies of the FIND template at
//!   1 % and a foot at 1 %, the better of the two was within 0.94× pymeshlab's max in
//!   every case tried (area-weighted runs alone reached 1.06× with the fit and 1.3×
//!   without; MeshLab's own area²-weighted planes, `|cross|²`, are far worse with our
//!   placement: 1.3–3× without the fit).
//!
//! Feature edges — boundaries, UV seams and edges between faces whose face attributes
//! differ (the `cap` outline, labels) — are kept: a vertex on a feature line only moves
//! along it, vertices where feature lines meet or end (and keypoint vertices) never move,
//! and constraint quadrics (weighted by `boundary_weight`) keep lines straight. Every
//! collapse passes the link condition, so the output never gains a non-manifold edge or
//! vertex, and the genus and the number of boundary loops are kept.
//!
//! Attributes carried across: surviving faces keep their face attributes and corner UVs
//! come from the input faces of their own UV chart (closest point restricted to the chart);
//! colours, normals and vertex attributes are interpolated at the closest input point
//! (labels copied from its nearest corner); keypoints keep their vertex.

#[path = "decimate_core.rs"]
mod core;
#[path = "decimate_refine.rs"]
mod refine;

use self::core::{Kind, Settings};
use super::{Resampled, VertexMap};
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::TriangleBvh;
use crate::mesh::{EdgeMap, Mesh, Uvs};
use glam::{DVec3, Vec2, Vec3};
use std::collections::HashMap;

/// Options of [`decimate`], named after MeshLab's "Quadric Edge Collapse Decimation"
/// (pymeshlab `meshing_decimation_quadric_edge_collapse`), with its defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecimateOptions {
    /// Target number of faces (`targetfacenum`). Default value: 0 (must be set).
    pub target_faces: usize,
    /// Keep boundary vertices where they are: they never move nor disappear
    /// (`preserveboundary`). Default value: false.
    pub preserve_boundary: bool,
    /// Weight of the constraint quadrics along boundaries and other feature edges; the
    /// plane's quadric is scaled by its square, as in MeshLab (`boundaryweight`).
    /// Default value: 1.0.
    pub boundary_weight: f64,
    /// Penalise collapses that turn a face normal by more than 45°, as MeshLab does
    /// (`preservenormal`); fold-overs (more than 90°) are refused whatever this says.
    /// Default value: false.
    pub preserve_normal: bool,
    /// MeshLab's `preservetopology`. Here every collapse passes the link condition whatever
    /// this says (it is what keeps the output free of new non-manifold edges and vertices),
    /// which already keeps the genus, the components and the boundary loops, so the flag
    /// changes nothing; it is accepted for parity with MeshLab. Default value: false.
    pub preserve_topology: bool,
    /// Place the merged vertex at the quadric's minimum, not at an endpoint
    /// (`optimalplacement`). Default value: true.
    pub optimal_placement: bool,
    /// Add small planar quadrics along every edge so flat regions keep well-shaped
    /// triangles (`planarquadric`). Default value: false.
    pub planar_quadric: bool,
    /// Weight of the planar quadrics, squared like `boundary_weight` (`planarweight`).
    /// Default value: 0.001.
    pub planar_weight: f64,
    /// Collapses that make triangles of lower quality (twice the area over the longest
    /// squared edge, 0.87 for equilateral) than this are penalised; 0 turns it off
    /// (`qualitythr`). Default value: 0.3.
    pub quality_threshold: f64,
    /// MeshLab's `qualityweight` (weight the error by per-vertex quality). Not supported:
    /// must be false. Default value: false.
    pub quality_weight: bool,
    /// Drop vertices no face uses from the output (`autoclean`); the output never has
    /// degenerate faces either way. Default value: true.
    pub autoclean: bool,
    /// Fail when the target cannot be reached (no allowed collapse is left above it); when
    /// false, return the nearest mesh reached, as MeshLab does (the caller sees its face
    /// count). Default value: true.
    pub exact: bool,
}

impl DecimateOptions {
    /// MeshLab's defaults (target to be set).
    pub const DEFAULT: Self = DecimateOptions {
        target_faces: 0,
        preserve_boundary: false,
        boundary_weight: 1.0,
        preserve_normal: false,
        preserve_topology: false,
        optimal_placement: true,
        planar_quadric: false,
        planar_weight: 0.001,
        quality_threshold: 0.3,
        quality_weight: false,
        autoclean: true,
        exact: true,
    };

    /// The defaults with a target face count.
    pub fn with_target(target_faces: usize) -> Self {
        DecimateOptions { target_faces, ..Self::DEFAULT }
    }
}

impl Default for DecimateOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Decimates `mesh` to `options.target_faces` faces (it stops at the target or one below,
/// when a last collapse removes two faces).
///
/// - A target at or above the current face count returns the mesh unchanged (with an
///   identity map); the command-line tool subdivides instead.
/// - An empty mesh, a target of 0 or `quality_weight` are errors.
/// - When no allowed collapse is left before the target (a closed surface cannot go below
///   4 faces, constraints may stop earlier), the error is of kind
///   [`ErrorKind::Unreachable`] and names the face count reached; with `exact: false` the
///   mesh reached is returned instead.
/// - Non-manifold input is decimated, but vertices on non-manifold or inconsistently
///   oriented edges and bow-tie vertices never move nor disappear, so it never gets worse.
///   Faces with a repeated vertex are dropped.
/// - The same input and options always give the same output.
pub fn decimate(mesh: &Mesh, options: &DecimateOptions) -> Result<Resampled> {
    mesh.validate()?;
    if mesh.faces.is_empty() {
        return Err(Error::invalid_data("cannot decimate a mesh without faces")
            .with_fix("give a mesh with at least one triangle"));
    }
    if options.target_faces == 0 {
        return Err(Error::invalid_argument("the target face count is 0")
            .with_fix("ask for at least 4 faces (a closed surface cannot have fewer)"));
    }
    if options.quality_weight {
        return Err(Error::invalid_argument("quality-weighted decimation is not supported")
            .with_fix("leave quality_weight off"));
    }
    for (what, w) in [("boundary_weight", options.boundary_weight), ("planar_weight", options.planar_weight)]
    {
        if !(w >= 0.0 && w.is_finite()) {
            return Err(Error::invalid_argument(format!(
                "{what} must be a finite non-negative number, not {w}"
            )));
        }
    }
    if !(options.quality_threshold >= 0.0 && options.quality_threshold.is_finite()) {
        return Err(Error::invalid_argument(format!(
            "quality_threshold must be a finite non-negative number, not {}",
            options.quality_threshold
        )));
    }
    if options.target_faces >= mesh.faces.len() {
        return Ok(unchanged(mesh));
    }

    let nv = mesh.positions.len();
    let nf = mesh.faces.len();
    let face_alive: Vec<bool> =
        mesh.faces.iter().map(|t| t[0] != t[1] && t[1] != t[2] && t[2] != t[0]).collect();
    let mut clean = Mesh::new(mesh.positions.clone(), Vec::with_capacity(nf));
    for (f, t) in mesh.faces.iter().enumerate() {
        // Dead faces stay as placeholders pointing at one vertex so that indices match.
        clean.faces.push(if face_alive[f] { *t } else { [t[0], t[0], t[0]] });
    }
    let em = EdgeMap::new(&clean);
    let features = FeatureEdges::new(mesh, &face_alive);

    // Per-face feature bits and per-vertex kinds.
    let mut side = vec![0u8; nf];
    let mut feature_degree = vec![0u32; nv];
    let mut boundary = vec![false; nv];
    let mut frozen = vec![false; nv];
    for e in 0..em.len() {
        let [a, b] = em.edges[e];
        if a == b {
            continue;
        }
        let fs: Vec<u32> = em.faces_of(e).iter().copied().filter(|&f| face_alive[f as usize]).collect();
        let feature = match fs.len() {
            0 => continue,
            1 => {
                boundary[a as usize] = true;
                boundary[b as usize] = true;
                true
            }
            2 => {
                let (f, g) = (fs[0] as usize, fs[1] as usize);
                if same_direction(&mesh.faces[f], &mesh.faces[g], a, b) {
                    frozen[a as usize] = true;
                    frozen[b as usize] = true;
                }
                features.differ(f, g, a, b)
            }
            _ => {
                frozen[a as usize] = true;
                frozen[b as usize] = true;
                true
            }
        };
        if feature {
            feature_degree[a as usize] += 1;
            feature_degree[b as usize] += 1;
            for &f in &fs {
                let t = mesh.faces[f as usize];
                for k in 0..3 {
                    let (p, q) = (t[k], t[(k + 1) % 3]);
                    if (p == a && q == b) || (p == b && q == a) {
                        side[f as usize] |= 1 << k;
                    }
                }
            }
        }
    }
    mark_bow_ties(&clean, &face_alive, &mut frozen);
    let mut kind: Vec<Kind> = (0..nv)
        .map(|v| {
            if frozen[v] {
                Kind::Frozen
            } else if options.preserve_boundary && boundary[v] {
                Kind::Corner
            } else {
                match feature_degree[v] {
                    0 => Kind::Interior,
                    2 => Kind::Line,
                    _ => Kind::Corner,
                }
            }
        })
        .collect();
    for &v in mesh.keypoints.values() {
        if kind[v as usize] != Kind::Frozen {
            kind[v as usize] = Kind::Corner;
        }
    }
    let positions: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    let settings = Settings {
        target_faces: options.target_faces,
        optimal_placement: options.optimal_placement,
        quality_threshold: options.quality_threshold,
        normal_penalty: options.preserve_normal,
        boundary_weight: options.boundary_weight,
        planar_weight: if options.planar_quadric { options.planar_weight } else { 0.0 },
        area_exponent: 1.0,
    };
    // Every result gets a final least-squares fit of its free vertices to the input
    // (`decimate_refine.rs`). Coarse decimations (below 5 % of the faces) run twice side by
    // side, with unweighted and with √area-weighted face quadrics, and the one farther from
    // the input at its worst vertex loses: the worst error of a coarse decimation hinges
    // on single collapses, and two different collapse orders halve the chance of a bad one.
    let coarse = options.target_faces * 20 < nf;
    let (rounds, sweeps) = if coarse { (3, 4) } else { (1, 3) };
    let collapse = |area_exponent: f64| {
        core::run(
            positions.clone(),
            mesh.faces.clone(),
            face_alive.clone(),
            side.clone(),
            kind.clone(),
            boundary.clone(),
            Settings { area_exponent, ..settings },
        )
    };
    let fit = |out: &mut core::Outcome, input_bvh: &TriangleBvh| {
        if out.face_count <= options.target_faces {
            refine::refine(mesh, input_bvh, out, &kind, rounds, sweeps);
        }
    };
    if !coarse {
        // The input's BVH is built on the second core while the collapses run.
        let (input_bvh, mut out) = rayon::join(|| TriangleBvh::new(mesh), || collapse(1.0));
        fit(&mut out, &input_bvh);
        return finish(mesh, &input_bvh, out, options);
    }
    let input_bvh = TriangleBvh::new(mesh);
    let run = |area_exponent: f64| {
        let mut out = collapse(area_exponent);
        fit(&mut out, &input_bvh);
        out
    };
    let score = |o: &core::Outcome| vertex_distance(mesh, &input_bvh, o);
    let ((o1, s1), (o2, s2)) = rayon::join(
        || {
            let o = run(0.0);
            let s = score(&o);
            (o, s)
        },
        || {
            let o = run(0.5);
            let s = score(&o);
            (o, s)
        },
    );
    let reached = |o: &core::Outcome| o.face_count <= options.target_faces;
    let out = match (reached(&o1), reached(&o2)) {
        (true, false) => o1,
        (false, true) => o2,
        _ if s2 < s1 => o2,
        _ => o1,
    };
    finish(mesh, &input_bvh, out, options)
}

/// The unreachable-target error, or the assembled output.
fn finish(
    mesh: &Mesh,
    input_bvh: &TriangleBvh,
    out: core::Outcome,
    options: &DecimateOptions,
) -> Result<Resampled> {
    if out.face_count > options.target_faces && options.exact {
        return Err(Error::new(
            ErrorKind::Unreachable,
            format!(
                "unreachable target: decimation stopped at {} faces, above the target of {}: every remaining \
                 collapse would break the topology or a constraint (boundary, seam, face-attribute outline, keypoint)",
                out.face_count, options.target_faces
            ),
        )
        .with_fix(format!(
            "ask for at least {} faces, or relax preserve_boundary / remove constraints",
            out.face_count
        )));
    }
    Ok(assemble(mesh, input_bvh, &out, options.autoclean))
}

/// `(max, mean)` of the two one-sided vertex distances between the input and a decimation
/// result: input vertices to the result's surface and result vertices to the input's.
fn vertex_distance(mesh: &Mesh, input_bvh: &TriangleBvh, o: &core::Outcome) -> (f64, f64) {
    let mut out =
        Mesh::new(o.positions.iter().map(|p| p.as_vec3()).collect(), Vec::with_capacity(o.face_count));
    for (f, t) in o.faces.iter().enumerate() {
        if o.face_alive[f] {
            out.faces.push(*t);
        }
    }
    if out.faces.is_empty() {
        return (f64::INFINITY, f64::INFINITY);
    }
    let live: Vec<Vec3> =
        (0..o.positions.len()).filter(|&v| o.vertex_alive[v]).map(|v| out.positions[v]).collect();
    let bvh = TriangleBvh::new(&out);
    let (mut max, mut sum, mut n) = (0f64, 0f64, 0usize);
    let mut add = |hits: Vec<Option<crate::geometry::ClosestHit>>| {
        for h in hits.into_iter().flatten() {
            let d = (h.distance_sq as f64).sqrt();
            max = max.max(d);
            sum += d;
            n += 1;
        }
    };
    add(bvh.closest_points(&mesh.positions));
    add(input_bvh.closest_points(&live));
    (max, sum / n.max(1) as f64)
}

/// Edges between faces whose face attributes or corner UVs differ.
struct FeatureEdges<'a> {
    mesh: &'a Mesh,
}

impl<'a> FeatureEdges<'a> {
    fn new(mesh: &'a Mesh, _alive: &[bool]) -> Self {
        FeatureEdges { mesh }
    }

    /// True when faces `f` and `g` (sharing edge `a`–`b`) differ in a face attribute or in
    /// the UVs of the edge's ends.
    fn differ(&self, f: usize, g: usize, a: u32, b: u32) -> bool {
        for attr in self.mesh.face_attributes.values() {
            let d = attr.dim;
            for k in 0..d {
                if attr.values.get_f64(f * d + k) != attr.values.get_f64(g * d + k) {
                    return true;
                }
            }
        }
        if let Some(uv) = &self.mesh.uvs {
            let corner_uv = |face: usize, v: u32| -> Vec2 {
                let t = self.mesh.faces[face];
                let k = t.iter().position(|&x| x == v).unwrap_or(0);
                uv.coords[uv.faces[face][k] as usize]
            };
            for v in [a, b] {
                if corner_uv(f, v) != corner_uv(g, v) {
                    return true;
                }
            }
        }
        false
    }
}

/// True when faces `f` and `g` both traverse `a → b` the same way (inconsistent winding).
fn same_direction(f: &[u32; 3], g: &[u32; 3], a: u32, b: u32) -> bool {
    let dir = |t: &[u32; 3]| (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b);
    dir(f) == dir(g)
}

/// The most faces a vertex may be in and still move or go: weighing a collapse at a vertex
/// walks its whole fan, so a polygon of 100,000 corners fanned around one vertex (every
/// collapse next to it costing 100,000 steps) took 22 s, and one of a million would take
/// hours. A real mesh's vertices are in 4–12 faces.
const MAX_VALENCE: usize = 1024;

/// Freezes vertices whose faces form more than one fan (bow ties), and those in more than
/// [`MAX_VALENCE`] faces.
fn mark_bow_ties(mesh: &Mesh, alive: &[bool], frozen: &mut [bool]) {
    let nv = mesh.positions.len();
    let mut start = vec![0u32; nv + 1];
    for (f, t) in mesh.faces.iter().enumerate() {
        if alive[f] {
            for &v in t {
                start[v as usize + 1] += 1;
            }
        }
    }
    for i in 0..nv {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut vf = vec![0u32; start[nv] as usize];
    for (f, t) in mesh.faces.iter().enumerate() {
        if alive[f] {
            for &v in t {
                vf[fill[v as usize] as usize] = f as u32;
                fill[v as usize] += 1;
            }
        }
    }
    let (mut sets, mut scratch) = (crate::mesh::UnionFind::default(), Vec::new());
    for v in 0..nv {
        let fan = &vf[start[v] as usize..start[v + 1] as usize];
        if fan.len() > MAX_VALENCE {
            frozen[v] = true;
            continue;
        }
        if fan.len() < 2 {
            continue;
        }
        if crate::mesh::fan_count(mesh, v as u32, fan, &mut sets, &mut scratch) > 1 {
            frozen[v] = true;
        }
    }
}

/// The mesh unchanged, each vertex mapped to a corner of a face that uses it.
fn unchanged(mesh: &Mesh) -> Resampled {
    let nv = mesh.positions.len();
    let mut face = vec![u32::MAX; nv];
    let mut bary = vec![Vec3::ZERO; nv];
    for (f, t) in mesh.faces.iter().enumerate() {
        for (k, &v) in t.iter().enumerate() {
            if face[v as usize] == u32::MAX {
                face[v as usize] = f as u32;
                bary[v as usize][k] = 1.0;
            }
        }
    }
    // Unreferenced vertices map to their closest point.
    if face.contains(&u32::MAX) {
        let bvh = TriangleBvh::new(mesh);
        for v in 0..nv {
            if face[v] == u32::MAX {
                if let Some(h) = bvh.closest_point(mesh.positions[v]) {
                    face[v] = h.face;
                    bary[v] = h.bary;
                }
            }
        }
    }
    Resampled { mesh: mesh.clone(), map: VertexMap { face, bary } }
}

/// Builds the output mesh: compacts vertices and faces, and carries attributes across.
fn assemble(mesh: &Mesh, bvh: &TriangleBvh, out: &core::Outcome, autoclean: bool) -> Resampled {
    let nv = mesh.positions.len();
    let mut used = vec![false; nv];
    for (f, t) in out.faces.iter().enumerate() {
        if out.face_alive[f] {
            for &v in t {
                used[v as usize] = true;
            }
        }
    }
    if !autoclean {
        // Keep input vertices no input face used (the only unreferenced ones we may keep).
        let mut referenced = vec![false; nv];
        for t in &mesh.faces {
            for &v in t {
                referenced[v as usize] = true;
            }
        }
        for v in 0..nv {
            if !referenced[v] && out.vertex_alive[v] {
                used[v] = true;
            }
        }
    }
    let mut remap = vec![u32::MAX; nv];
    let mut old_of_new = Vec::new();
    for v in 0..nv {
        if used[v] {
            remap[v] = old_of_new.len() as u32;
            old_of_new.push(v as u32);
        }
    }
    let positions: Vec<Vec3> = old_of_new.iter().map(|&v| out.positions[v as usize].as_vec3()).collect();
    let mut faces = Vec::with_capacity(out.face_count);
    for (f, t) in out.faces.iter().enumerate() {
        if out.face_alive[f] {
            faces.push([remap[t[0] as usize], remap[t[1] as usize], remap[t[2] as usize]]);
        }
    }
    let mut res = Mesh::new(positions, faces);

    // Where each new vertex lies on the input.
    let hits = bvh.closest_points(&res.positions);
    let mut map = VertexMap { face: Vec::with_capacity(hits.len()), bary: Vec::with_capacity(hits.len()) };
    for (i, h) in hits.iter().enumerate() {
        match h {
            Some(h) => {
                map.face.push(h.face);
                map.bary.push(h.bary);
            }
            None => {
                // No faces to project on (cannot happen for a non-empty mesh); use the
                // vertex itself through any face that has it.
                let v = old_of_new[i];
                let f = mesh.faces.iter().position(|t| t.contains(&v)).unwrap_or(0);
                let k = mesh.faces[f].iter().position(|&x| x == v).unwrap_or(0);
                let mut b = Vec3::ZERO;
                b[k] = 1.0;
                map.face.push(f as u32);
                map.bary.push(b);
            }
        }
    }
    let sources: Vec<[(u32, f32); 3]> = map
        .face
        .iter()
        .zip(&map.bary)
        .map(|(&f, b)| {
            let t = mesh.faces[f as usize];
            [(t[0], b.x), (t[1], b.y), (t[2], b.z)]
        })
        .collect();
    let blend3 = |v: &[Vec3]| -> Vec<Vec3> {
        sources.iter().map(|s| s.iter().map(|&(i, w)| v[i as usize] * w).sum::<Vec3>()).collect()
    };
    if let Some(c) = &mesh.colors {
        res.colors = Some(blend3(c).into_iter().map(|c| c.clamp(Vec3::ZERO, Vec3::ONE)).collect());
    }
    if let Some(n) = &mesh.normals {
        let interpolated = blend3(n);
        let fresh = res.compute_vertex_normals();
        res.normals = Some(
            interpolated
                .into_iter()
                .zip(fresh)
                .map(|(n, f)| {
                    let n = n.normalize_or_zero();
                    if n == Vec3::ZERO {
                        f
                    } else {
                        n
                    }
                })
                .collect(),
        );
    }
    for (name, a) in &mesh.vertex_attributes {
        res.vertex_attributes.insert(name.clone(), a.blend(&sources));
    }
    let face_keep = out.face_alive.clone();
    for (name, a) in &mesh.face_attributes {
        res.face_attributes.insert(name.clone(), a.select(&face_keep));
    }
    // Keypoints: their vertices are fixed, so they survive; otherwise the nearest vertex.
    for (name, &v) in &mesh.keypoints {
        let nv_new = if remap[v as usize] != u32::MAX {
            remap[v as usize]
        } else {
            let p = mesh.positions[v as usize];
            (0..res.positions.len() as u32)
                .min_by(|&x, &y| {
                    (res.positions[x as usize] - p)
                        .length_squared()
                        .total_cmp(&(res.positions[y as usize] - p).length_squared())
                })
                .unwrap_or(0)
        };
        res.keypoints.insert(name.clone(), nv_new);
    }
    if let Some(uv) = &mesh.uvs {
        res.uvs = Some(transfer_uvs(mesh, uv, &res, out));
    }
    res.texture = mesh.texture.clone();
    Resampled { mesh: res, map }
}

/// UV charts: faces joined across edges whose two faces agree on both ends' UVs.
fn uv_charts(mesh: &Mesh, uv: &Uvs) -> Vec<u32> {
    let nf = mesh.faces.len();
    let mut sets = crate::mesh::UnionFind::new(nf);
    let em = EdgeMap::new(mesh);
    let corner_uv = |f: usize, v: u32| -> Vec2 {
        let k = mesh.faces[f].iter().position(|&x| x == v).unwrap_or(0);
        uv.coords[uv.faces[f][k] as usize]
    };
    for e in 0..em.len() {
        let fs = em.faces_of(e);
        let [a, b] = em.edges[e];
        for w in fs.windows(2) {
            let (f, g) = (w[0] as usize, w[1] as usize);
            if corner_uv(f, a) == corner_uv(g, a) && corner_uv(f, b) == corner_uv(g, b) {
                sets.union(f as u32, g as u32);
            }
        }
    }
    (0..nf as u32).map(|f| sets.find(f)).collect()
}

/// Per-corner UVs of the output: each corner takes the UV of its vertex's closest point on
/// the input faces of its face's own chart.
fn transfer_uvs(mesh: &Mesh, uv: &Uvs, res: &Mesh, out: &core::Outcome) -> Uvs {
    let chart = uv_charts(mesh, uv);
    let mut chart_faces: HashMap<u32, Vec<u32>> = HashMap::new();
    for (f, &c) in chart.iter().enumerate() {
        chart_faces.entry(c).or_default().push(f as u32);
    }
    let mut bvhs: HashMap<u32, TriangleBvh> = HashMap::new();
    let mut index: HashMap<(u32, u32), u32> = HashMap::new();
    let mut coords = Vec::new();
    let mut faces = Vec::with_capacity(res.faces.len());
    let mut new_face = 0;
    for f in 0..mesh.faces.len() {
        if !out.face_alive[f] {
            continue;
        }
        let c = chart[f];
        let t = res.faces[new_face];
        new_face += 1;
        let mut corners = [0u32; 3];
        for k in 0..3 {
            let v = t[k];
            let id = *index.entry((v, c)).or_insert_with(|| {
                let bvh = bvhs.entry(c).or_insert_with(|| TriangleBvh::with_faces(mesh, &chart_faces[&c]));
                let value = match bvh.closest_point(res.positions[v as usize]) {
                    Some(h) => {
                        let u = uv.faces[h.face as usize];
                        uv.coords[u[0] as usize] * h.bary.x
                            + uv.coords[u[1] as usize] * h.bary.y
                            + uv.coords[u[2] as usize] * h.bary.z
                    }
                    None => uv.coords[uv.faces[f][k] as usize],
                };
                coords.push(value);
                (coords.len() - 1) as u32
            });
            corners[k] = id;
        }
        faces.push(corners);
    }
    Uvs { coords, faces }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Topology, CAP_ATTRIBUTE};
    use crate::shapes;

    fn opts(target: usize) -> DecimateOptions {
        DecimateOptions::with_target(target)
    }

    #[test]
    fn sphere_reaches_the_target_and_stays_watertight_and_round() {
        let m = shapes::cube_sphere(12); // 1728 faces
        let r = decimate(&m, &opts(300)).unwrap();
        let n = r.mesh.face_count();
        assert!((299..=300).contains(&n), "{n} faces");
        let t = Topology::of(&r.mesh);
        assert!(t.is_watertight(), "{t:?}");
        assert_eq!(t.euler_characteristic(&r.mesh), 2);
        // Every vertex stays within 1 % of the unit sphere.
        for p in &r.mesh.positions {
            assert!((p.length() - 1.0).abs() < 0.02, "{p}");
        }
        assert_eq!(r.map.face.len(), r.mesh.vertex_count());
        r.mesh.validate().unwrap();
    }

    #[test]
    fn a_polygon_fanned_around_one_vertex_decimates_with_its_hub_in_place() {
        // A disc of 3,000 rim corners fanned around its first corner (as a reader fans one
        // polygon): the hub, in more faces than MAX_VALENCE, stays; the rim collapses.
        let n = 3000;
        let positions: Vec<Vec3> = (0..n)
            .map(|i| {
                let a = std::f32::consts::TAU * i as f32 / n as f32;
                Vec3::new(0.1 * a.cos(), 0.1 * a.sin(), 0.0)
            })
            .collect();
        let faces = (1..n as u32 - 1).map(|i| [0, i, i + 1]).collect();
        let m = Mesh::new(positions, faces);
        let r = decimate(&m, &opts(200)).unwrap();
        assert!(r.mesh.face_count() <= 200, "{} faces", r.mesh.face_count());
        assert!(r.mesh.positions.contains(&m.positions[0]), "the hub moved");
        // Still the disc: its area within 1 % of the input's, every vertex on the rim.
        let (a, b) = (r.mesh.area(), m.area());
        assert!((a - b).abs() < 0.01 * b, "{a} vs {b}");
        for p in &r.mesh.positions {
            assert!((p.length() - 0.1).abs() < 1e-4, "{p}");
        }
    }

    #[test]
    fn output_is_deterministic() {
        let m = shapes::foot(8);
        let a = decimate(&m, &opts(200)).unwrap();
        let b = decimate(&m, &opts(200)).unwrap();
        assert_eq!(a.mesh.positions, b.mesh.positions);
        assert_eq!(a.mesh.faces, b.mesh.faces);
        assert_eq!(a.map, b.map);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let e = decimate(&Mesh::default(), &opts(10)).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidData);
        let m = shapes::cube_sphere(2);
        let m = Mesh::new(m.positions, m.faces); // no UV seams to keep
        let e = decimate(&m, &opts(0)).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidArgument);
        // A closed surface cannot go below a tetrahedron.
        let e = decimate(&m, &opts(3)).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Unreachable);
        assert!(
            e.to_string().contains("unreachable target") && e.to_string().contains("stopped at 4 faces"),
            "{e}"
        );
        assert!(e.to_string().contains("fix: ask for at least 4 faces"), "{e}");
        // At or above the face count: unchanged.
        let r = decimate(&m, &opts(1000)).unwrap();
        assert_eq!(r.mesh.faces, m.faces);
        assert_eq!(r.map.face.len(), m.vertex_count());
        let bad = DecimateOptions { boundary_weight: f64::NAN, ..opts(10) };
        assert_eq!(decimate(&m, &bad).unwrap_err().kind(), ErrorKind::InvalidArgument);
    }

    #[test]
    fn non_manifold_input_never_gets_worse() {
        // A grid with a fin: a third face on an interior edge, and a degenerate face.
        let mut m = shapes::grid(10, 0.1);
        let [a, b, _] = m.faces[50];
        m.positions.push(Vec3::new(0.5, 0.5, 0.5));
        let top = (m.positions.len() - 1) as u32;
        m.faces.push([a, b, top]);
        m.faces.push([a, a, b]);
        let before = Topology::of(&m);
        assert_eq!(before.non_manifold_edges, 1);
        let r = decimate(&m, &opts(60)).unwrap();
        let after = Topology::of(&r.mesh);
        assert!(after.non_manifold_edges <= 1 && after.non_manifold_vertices <= before.non_manifold_vertices);
        assert!(r.mesh.face_count() <= 60);
        for p in [m.positions[a as usize], m.positions[b as usize], Vec3::new(0.5, 0.5, 0.5)] {
            assert!(r.mesh.positions.contains(&p), "fin vertex {p} moved");
        }
    }

    #[test]
    fn preserve_boundary_keeps_boundary_vertices_in_place() {
        let m = shapes::grid(16, 0.2);
        let t0 = Topology::of(&m);
        let r = decimate(&m, &DecimateOptions { preserve_boundary: true, ..opts(150) }).unwrap();
        let t1 = Topology::of(&r.mesh);
        assert_eq!(t1.boundary_loops.len(), 1);
        assert_eq!(t1.boundary_edges, t0.boundary_edges);
        for &v in &t0.boundary_loops[0] {
            assert!(r.mesh.positions.contains(&m.positions[v as usize]));
        }
        // Without the flag boundary vertices still only slide along the boundary.
        let r = decimate(&m, &opts(150)).unwrap();
        let t2 = Topology::of(&r.mesh);
        assert_eq!(t2.boundary_loops.len(), 1);
        let lp = &t0.boundary_loops[0];
        let seg_dist = |p: Vec3| -> f32 {
            (0..lp.len())
                .map(|i| {
                    let (a, b) = (m.positions[lp[i] as usize], m.positions[lp[(i + 1) % lp.len()] as usize]);
                    let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
                    (a + (b - a) * t - p).length()
                })
                .fold(f32::INFINITY, f32::min)
        };
        for &v in &t2.boundary_loops[0] {
            let p = r.mesh.positions[v as usize];
            assert!(seg_dist(p) < 1e-4, "boundary vertex {p} left the outline by {}", seg_dist(p));
        }
    }

    #[test]
    fn foot_keeps_cap_keypoints_and_uv_charts() {
        let m = shapes::foot(10); // 1200 faces
        let r = decimate(&m, &opts(240)).unwrap();
        let out = &r.mesh;
        out.validate().unwrap();
        assert!(Topology::of(out).is_watertight());
        let cap_z = m.bounds().unwrap().1.z;
        let cap = out.face_mask(CAP_ATTRIBUTE).unwrap();
        let cap_area: f64 = (0..out.face_count()).filter(|&f| cap[f]).map(|f| out.face_area(f) as f64).sum();
        let cap0 = m.face_mask(CAP_ATTRIBUTE).unwrap();
        let cap_area0: f64 = (0..m.face_count()).filter(|&f| cap0[f]).map(|f| m.face_area(f) as f64).sum();
        for f in 0..out.face_count() {
            if cap[f] {
                assert!(
                    out.triangle(f).iter().all(|p| (p.z - cap_z).abs() < 1e-6),
                    "cap face {f} left the cap"
                );
            }
        }
        // The outline is a staircase of grid edges; straightening it changes the area a little.
        assert!((cap_area - cap_area0).abs() < 0.05 * cap_area0, "cap area {cap_area} vs {cap_area0}");
        for (name, &v) in &m.keypoints {
            assert_eq!(out.positions[out.keypoints[name] as usize], m.positions[v as usize], "{name}");
        }
        // Charts sit in separate cells of a 3 × 2 atlas: a face's UVs share one cell.
        let uv = out.uvs.as_ref().unwrap();
        assert_eq!(uv.faces.len(), out.face_count());
        for t in &uv.faces {
            let cell = |i: u32| {
                let c = uv.coords[i as usize];
                ((c.x * 3.0).floor() as i32, (c.y * 2.0).floor() as i32)
            };
            assert!(cell(t[0]) == cell(t[1]) && cell(t[1]) == cell(t[2]), "a face mixes UV charts");
        }
        assert!(uv.coords.len() > out.vertex_count(), "seams keep several UVs per vertex");
        assert_eq!(out.colors.as_ref().unwrap().len(), out.vertex_count());
    }
}
