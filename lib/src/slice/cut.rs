//! Cutting a mesh with a plane: faces crossing it are split, with colours, normals, UVs and
//! attributes interpolated on the new vertices; vertices within a tolerance of the plane
//! are moved onto it instead of being duplicated by a split next to them.

use super::plane::Plane;
use crate::error::{Error, Result};
use crate::mesh::{Mesh, Uvs};
use glam::{DVec3, Vec2};
use std::collections::HashMap;

/// The part of a mesh below a plane, uncapped.
#[derive(Debug, Clone)]
pub struct Cut {
    /// The kept part: faces below the plane, and the lower pieces of split faces.
    pub mesh: Mesh,
    /// For every vertex of `mesh`, whether it lies on the plane (snapped or new).
    pub on_plane: Vec<bool>,
    /// For every face of `mesh`, the input face it comes from.
    pub source_face: Vec<u32>,
}

/// Keeps the part of `mesh` on the side the plane's normal points away from. Vertices
/// closer than `tolerance` (metres) to the plane are moved onto it; faces crossing the
/// plane are split there. Faces lying in the plane, and everything on the far side, are
/// dropped. Colours, normals, float vertex attributes and UVs are interpolated along the
/// cut edges; integer vertex attributes come from the nearer end; face attributes and
/// UV charts from the face that was split. Keypoints on dropped vertices are dropped.
///
/// Fails when the plane does not meet the mesh (all of it on one side).
pub fn cut_below(mesh: &Mesh, plane: &Plane, tolerance: f64) -> Result<Cut> {
    let n = plane.normal;
    let dist: Vec<f64> = mesh.positions.iter().map(|p| plane.distance(p.as_dvec3())).collect();
    let side: Vec<i8> = dist
        .iter()
        .map(|&d| {
            if d.abs() <= tolerance {
                0
            } else if d < 0.0 {
                -1
            } else {
                1
            }
        })
        .collect();
    let (below, above) =
        side.iter().fold((0usize, 0usize), |(b, a), &s| (b + (s < 0) as usize, a + (s > 0) as usize));
    if below == 0 {
        return Err(Error::invalid_data(
            "the slice plane does not meet the mesh: the whole mesh lies on the leg side of it",
        )
        .with_fix("check the plane's point and normal (the normal points away from the foot)"));
    }
    if above == 0 && below == mesh.positions.len() {
        return Err(Error::invalid_data(
            "the slice plane does not meet the mesh: the whole mesh lies on the foot side of it",
        )
        .with_fix("move the plane into the mesh"));
    }

    let mut positions = mesh.positions.clone();
    let mut on_plane: Vec<bool> = side.iter().map(|&s| s == 0).collect();
    for (i, p) in positions.iter_mut().enumerate() {
        if side[i] == 0 {
            *p = (p.as_dvec3() - dist[i] * n).as_vec3();
        }
    }
    // New vertices: (low end, high end, weight of the high end).
    let mut blends: Vec<(u32, u32, f64)> = Vec::new();
    let mut edge_vertex: HashMap<u64, u32> = HashMap::new();
    let uvs_in = mesh.uvs.as_ref();
    let mut uv_coords: Vec<Vec2> = uvs_in.map(|u| u.coords.clone()).unwrap_or_default();
    let mut uv_faces: Vec<[u32; 3]> = Vec::new();
    let mut edge_uv: HashMap<(u64, u32, u32), u32> = HashMap::new();
    let mut faces: Vec<[u32; 3]> = Vec::with_capacity(mesh.faces.len());
    let mut source_face: Vec<u32> = Vec::with_capacity(mesh.faces.len());

    for (f, t) in mesh.faces.iter().enumerate() {
        let s = t.map(|v| side[v as usize]);
        let neg = s.iter().any(|&x| x < 0);
        let pos = s.iter().any(|&x| x > 0);
        if !neg {
            continue;
        }
        let uvt = uvs_in.map(|u| u.faces[f]);
        if !pos {
            faces.push(*t);
            if let Some(u) = uvt {
                uv_faces.push(u);
            }
            source_face.push(f as u32);
            continue;
        }
        // Clip the triangle to the kept side (Sutherland–Hodgman on one plane).
        let mut poly: [(u32, u32); 4] = [(0, 0); 4];
        let mut len = 0;
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let (sa, sb) = (s[k], s[(k + 1) % 3]);
            let (ua, ub) = uvt.map_or((0, 0), |u| (u[k], u[(k + 1) % 3]));
            if sa <= 0 {
                poly[len] = (a, ua);
                len += 1;
            }
            if sa * sb < 0 {
                let (lo, hi, ulo, uhi) = if a < b { (a, b, ua, ub) } else { (b, a, ub, ua) };
                let key = ((lo as u64) << 32) | hi as u64;
                let w = dist[lo as usize] / (dist[lo as usize] - dist[hi as usize]);
                let v = *edge_vertex.entry(key).or_insert_with(|| {
                    let (pl, ph) =
                        (mesh.positions[lo as usize].as_dvec3(), mesh.positions[hi as usize].as_dvec3());
                    let p: DVec3 = pl + w * (ph - pl);
                    let p = p - plane.distance(p) * n;
                    positions.push(p.as_vec3());
                    on_plane.push(true);
                    blends.push((lo, hi, w));
                    (positions.len() - 1) as u32
                });
                let uv = if uvt.is_some() {
                    *edge_uv.entry((key, ulo, uhi)).or_insert_with(|| {
                        let (cl, ch) = (uv_coords[ulo as usize], uv_coords[uhi as usize]);
                        uv_coords.push(cl + (ch - cl) * w as f32);
                        (uv_coords.len() - 1) as u32
                    })
                } else {
                    0
                };
                poly[len] = (v, uv);
                len += 1;
            }
        }
        let tris: &[[usize; 3]] = if len == 4 { &[[0, 1, 2], [0, 2, 3]] } else { &[[0, 1, 2]] };
        for tri in tris {
            faces.push(tri.map(|i| poly[i].0));
            if uvt.is_some() {
                uv_faces.push(tri.map(|i| poly[i].1));
            }
            source_face.push(f as u32);
        }
    }

    let mut out = Mesh::new(positions, faces);
    out.texture = mesh.texture.clone();
    out.keypoints = mesh.keypoints.clone();
    if uvs_in.is_some() {
        out.uvs = Some(Uvs { coords: uv_coords, faces: uv_faces });
    }
    if let Some(c) = &mesh.colors {
        let mut c = c.clone();
        let extra: Vec<_> =
            blends.iter().map(|&(a, b, w)| c[a as usize].lerp(c[b as usize], w as f32)).collect();
        c.extend(extra);
        out.colors = Some(c);
    }
    if let Some(nr) = &mesh.normals {
        let mut nr = nr.clone();
        let extra: Vec<_> = blends
            .iter()
            .map(|&(a, b, w)| nr[a as usize].lerp(nr[b as usize], w as f32).normalize_or_zero())
            .collect();
        nr.extend(extra);
        out.normals = Some(nr);
    }
    let nv = mesh.positions.len() as u32;
    let sources: Vec<[(u32, f32); 3]> = (0..nv)
        .map(|v| [(v, 1.0), (v, 0.0), (v, 0.0)])
        .chain(blends.iter().map(|&(a, b, w)| [(a, 1.0 - w as f32), (b, w as f32), (a, 0.0)]))
        .collect();
    for (name, a) in &mesh.vertex_attributes {
        out.vertex_attributes.insert(name.clone(), a.blend(&sources));
    }
    for (name, a) in &mesh.face_attributes {
        out.face_attributes.insert(name.clone(), a.gather(&source_face));
    }
    let remap = out.remove_unreferenced_vertices();
    let mut kept_on_plane = vec![false; out.positions.len()];
    for (old, &new) in remap.iter().enumerate() {
        if new != u32::MAX {
            kept_on_plane[new as usize] = on_plane[old];
        }
    }
    Ok(Cut { mesh: out, on_plane: kept_on_plane, source_face })
}
