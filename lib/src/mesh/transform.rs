//! Whole-mesh moves shared by training, fitting and sampling: a right foot mirrored into a
//! left one, and the vertex mean the official code centres scans on.

use super::Mesh;
use glam::Vec3;

/// Mirrors a mesh in y and flips its winding (a right foot into a left one), keeping
/// UVs, normals and masks consistent.
pub fn mirror_y(mesh: &mut Mesh) {
    for p in &mut mesh.positions {
        p.y = -p.y;
    }
    if let Some(n) = &mut mesh.normals {
        for v in n {
            v.y = -v.y;
        }
    }
    for f in &mut mesh.faces {
        f.swap(1, 2);
    }
    if let Some(uv) = &mut mesh.uvs {
        for f in &mut uv.faces {
            f.swap(1, 2);
        }
    }
}

/// The plain mean of the vertex positions (the official centring).
pub fn vertex_mean(mesh: &Mesh) -> Vec3 {
    let n = mesh.positions.len().max(1) as f64;
    let s = mesh.positions.iter().fold(glam::DVec3::ZERO, |a, p| a + p.as_dvec3());
    (s / n).as_vec3()
}
