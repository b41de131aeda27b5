//! Carrying attributes from a mesh to its resampled version, and the vertex map.

use crate::io::{NpyArray, NpyData};
use glam::Vec3;

/// For every vertex of a resampled mesh, the input face it maps to and its barycentric
/// coordinates on that face.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VertexMap {
    /// Input face index per output vertex.
    pub face: Vec<u32>,
    /// Barycentric coordinates per output vertex (sum 1).
    pub bary: Vec<Vec3>,
}

impl VertexMap {
    /// The map as an `N × 4` float64 array `[face, w0, w1, w2]` for `--map MAP.npy`
    /// (face indices are exact in f64).
    pub fn to_npy(&self) -> NpyArray {
        let mut v = Vec::with_capacity(self.face.len() * 4);
        for (f, b) in self.face.iter().zip(&self.bary) {
            v.extend_from_slice(&[*f as f64, b.x as f64, b.y as f64, b.z as f64]);
        }
        NpyArray { shape: vec![self.face.len(), 4], data: NpyData::F64(v) }
    }
}

/// STUB (replaced by the geometry branch).
pub fn map_by_closest_point(source: &crate::mesh::Mesh, positions: &[Vec3]) -> VertexMap {
    let _ = (source, positions);
    unimplemented!()
}
