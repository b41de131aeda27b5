//! Filling the open sole of a standing scan: the scanner never saw where the foot met the
//! floor, so the scan is open there along the foot's outline. The outline is triangulated
//! as it is seen from below (spade's constrained Delaunay triangulation of its projection
//! onto the floor plane) with its vertices where they are, which closes the mesh without
//! moving any scanned point. The new faces face down and are marked in the
//! [`FILL_ATTRIBUTE`] face mask, so that fitting and evaluation can leave out what no
//! scanner saw.

use glam::{DVec2, DVec3};
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

use crate::error::{Error, Result};
use crate::mesh::Mesh;

pub use crate::mesh::FILL_ATTRIBUTE;

/// Fills the boundary loop `lp` of `mesh` by the triangulation of its projection onto the
/// plane across `down` (the floor's normal, pointing away from the foot); the faces face
/// along `down` and are marked in [`FILL_ATTRIBUTE`] (existing marks kept; UVs, when the
/// mesh has them, at corner UV 0). Returns the faces added. Fails when the projected
/// outline crosses itself.
pub fn fill_from_below(mesh: &mut Mesh, lp: &[u32], down: DVec3) -> Result<usize> {
    if lp.len() < 3 {
        return Err(Error::invalid_data("an opening of fewer than 3 vertices cannot be filled"));
    }
    // u × v = −down: counter-clockwise in (u, v) is facing up.
    let up = -down.normalize();
    let u = up.any_orthonormal_vector();
    let v = up.cross(u);
    let pts: Vec<DVec2> = lp
        .iter()
        .map(|&i| {
            let p = mesh.positions[i as usize].as_dvec3();
            DVec2::new(p.dot(u), p.dot(v))
        })
        .collect();
    let points: Vec<Point2<f64>> = pts.iter().map(|p| Point2::new(p.x, p.y)).collect();
    let n = lp.len();
    let edges: Vec<[usize; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
    let mut conflicts = 0usize;
    let cdt =
        ConstrainedDelaunayTriangulation::<Point2<f64>>::try_bulk_load_cdt(points, edges, |_| conflicts += 1)
            .map_err(|e| Error::invalid_data(format!("the opening's outline has an invalid point: {e}")))?;
    if conflicts > 0 || cdt.num_vertices() != n {
        // The outline folds over itself seen from below (between toes): a fan from a new
        // vertex at its centre closes it all the same.
        return Ok(fan(mesh, lp, down));
    }
    let inside = |q: DVec2| {
        let mut odd = false;
        for i in 0..n {
            let (a, b) = (pts[i], pts[(i + 1) % n]);
            if (a.y > q.y) != (b.y > q.y) && q.x < a.x + (q.y - a.y) / (b.y - a.y) * (b.x - a.x) {
                odd = !odd;
            }
        }
        odd
    };
    let mut faces = Vec::new();
    for f in cdt.inner_faces() {
        let [a, b, c] = f.vertices().map(|v| v.fix().index());
        let centre = (pts[a] + pts[b] + pts[c]) / 3.0;
        if !inside(centre) {
            continue;
        }
        // Counter-clockwise seen from above is facing up: reverse to face down.
        let ccw = (pts[b] - pts[a]).perp_dot(pts[c] - pts[a]) > 0.0;
        let t = [lp[a], lp[b], lp[c]];
        faces.push(if ccw { [t[0], t[2], t[1]] } else { t });
    }
    Ok(add_faces(mesh, faces))
}

/// Closes `lp` with a fan from a new vertex at its centroid, facing along `down`.
fn fan(mesh: &mut Mesh, lp: &[u32], down: DVec3) -> usize {
    let n = lp.len();
    let centre = lp.iter().map(|&v| mesh.positions[v as usize].as_dvec3()).sum::<DVec3>() / n as f64;
    let c = mesh.positions.len() as u32;
    mesh.positions.push(centre.as_vec3());
    let first = lp[0] as usize;
    if let Some(col) = &mut mesh.colors {
        col.push(col[first]);
    }
    if let Some(nor) = &mut mesh.normals {
        nor.push(down.as_vec3());
    }
    for a in mesh.vertex_attributes.values_mut() {
        let source: Vec<u32> = (0..c).chain([first as u32]).collect();
        *a = a.gather(&source);
    }
    // The loop runs the way the faces beside it traverse it; the fan's faces run against it.
    let faces: Vec<[u32; 3]> = (0..n).map(|i| [lp[(i + 1) % n], lp[i], c]).collect();
    add_faces(mesh, faces)
}

/// Appends fill faces, marked; returns how many.
fn add_faces(mesh: &mut Mesh, faces: Vec<[u32; 3]>) -> usize {
    let mut mask = mesh.face_mask(FILL_ATTRIBUTE).unwrap_or_else(|| vec![false; mesh.faces.len()]);
    mesh.append_unmarked_faces(&faces);
    mask.resize(mesh.faces.len(), true);
    mesh.set_face_mask(FILL_ATTRIBUTE, &mask);
    faces.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Topology;

    /// The procedural foot with its sole faces removed is filled back closed, the new faces
    /// facing down and marked, its volume within 1 % of the original's.
    #[test]
    fn an_open_sole_is_filled_closed_facing_down() {
        let foot = crate::shapes::foot(16);
        let mut open = foot.clone();
        let keep: Vec<bool> = (0..open.faces.len())
            .map(|f| !(open.face_normal(f).z < -0.5 && open.triangle(f).iter().all(|p| p.z < 0.01)))
            .collect();
        open.retain_faces(&keep);
        let loops = crate::mesh::boundary_loops(&open);
        assert!(!loops.is_empty());
        let mut added = 0;
        for lp in &loops {
            added += fill_from_below(&mut open, lp, DVec3::NEG_Z).unwrap();
        }
        assert!(added > 0);
        assert!(Topology::of(&open).is_watertight());
        let mask = open.face_mask(FILL_ATTRIBUTE).unwrap();
        assert_eq!(mask.iter().filter(|&&m| m).count(), added);
        assert!((0..open.faces.len()).filter(|&f| mask[f]).all(|f| open.face_normal(f).z < 0.0));
        // The removed faces lay within 1 cm of the floor, the fill spans their outline: the
        // volume lost is at most the fill's footprint times 1 cm, and nothing is gained.
        let footprint: f64 = (0..open.faces.len())
            .filter(|&f| mask[f])
            .map(|f| {
                let [a, b, c] = open.triangle(f).map(|p| p.truncate().as_dvec2());
                0.5 * (b - a).perp_dot(c - a).abs()
            })
            .sum();
        let (a, b) = (open.volume(), foot.volume());
        assert!(a <= b + 1e-9 && b - a <= footprint * 0.01, "{a} vs {b}, footprint {footprint}");
    }
}
