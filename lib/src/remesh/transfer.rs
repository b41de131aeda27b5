//! Carrying attributes from a mesh to its resampled version, and the vertex map.
//!
//! A [`VertexMap`] says, for every vertex of a new mesh, which point of the input surface
//! it stands for (a face and barycentric coordinates). From it,
//! [`interpolate_vertex_data`] computes the new mesh's per-vertex data: colours and float
//! attributes are interpolated barycentrically on that face, integer attributes (labels)
//! are copied from the face corner with the largest weight, never averaged.
//! [`map_by_closest_point`] builds a map for any point set by projecting it onto the
//! input surface with a [`TriangleBvh`].

use crate::geometry::TriangleBvh;
use crate::io::{NpyArray, NpyData};
use crate::mesh::{Attribute, Mesh};
use glam::Vec3;
use std::collections::BTreeMap;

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

    /// Number of mapped vertices.
    pub fn len(&self) -> usize {
        self.face.len()
    }

    /// True when no vertex is mapped.
    pub fn is_empty(&self) -> bool {
        self.face.is_empty()
    }

    /// The point of `source` that vertex `i` maps to.
    pub fn point(&self, source: &Mesh, i: usize) -> Vec3 {
        let [a, b, c] = source.triangle(self.face[i] as usize);
        let w = self.bary[i];
        a * w.x + b * w.y + c * w.z
    }

    /// For every mapped vertex, the three source vertices of its face with their weights
    /// (the form [`Attribute::blend`] takes).
    pub fn blend_sources(&self, source: &Mesh) -> Vec<[(u32, f32); 3]> {
        self.face
            .iter()
            .zip(&self.bary)
            .map(|(&f, w)| {
                let t = source.faces[f as usize];
                [(t[0], w.x), (t[1], w.y), (t[2], w.z)]
            })
            .collect()
    }
}

/// Per-vertex data of a resampled mesh, computed from its source through a [`VertexMap`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VertexData {
    /// Colours, when the source has them: barycentric interpolation of the source's.
    pub colors: Option<Vec<Vec3>>,
    /// Every named per-vertex attribute of the source: floats interpolated, integers
    /// copied from the corner with the largest weight.
    pub vertex_attributes: BTreeMap<String, Attribute>,
}

impl VertexData {
    /// Puts the data on `mesh` (replacing its colours and per-vertex attributes).
    pub fn apply_to(self, mesh: &mut Mesh) {
        mesh.colors = self.colors;
        mesh.vertex_attributes = self.vertex_attributes;
    }
}

/// Maps every point of `positions` to the closest point of `source`'s surface (its face and
/// barycentric coordinates there), through a [`TriangleBvh`], in parallel.
///
/// # Panics
/// When `source` has no faces (there is no surface to map to).
pub fn map_by_closest_point(source: &Mesh, positions: &[Vec3]) -> VertexMap {
    assert!(!source.faces.is_empty(), "map_by_closest_point: the source mesh has no faces");
    let bvh = TriangleBvh::new(source);
    let hits = bvh.closest_points(positions);
    let mut map = VertexMap { face: Vec::with_capacity(hits.len()), bary: Vec::with_capacity(hits.len()) };
    for h in hits {
        let h = h.expect("a BVH over a non-empty face set always has a closest point");
        map.face.push(h.face);
        map.bary.push(h.bary);
    }
    map
}

/// The per-vertex colours and attributes of `source` at the points `map` names:
/// colours and float attributes interpolated barycentrically, integer attributes (labels,
/// masks) copied from the face corner with the largest weight (the first such corner on
/// a tie).
pub fn interpolate_vertex_data(source: &Mesh, map: &VertexMap) -> VertexData {
    let sources = map.blend_sources(source);
    let colors = source.colors.as_ref().map(|c| {
        sources
            .iter()
            .map(|s| s.iter().map(|&(v, w)| c[v as usize] * w).fold(Vec3::ZERO, |a, b| a + b))
            .collect()
    });
    let vertex_attributes =
        source.vertex_attributes.iter().map(|(k, a)| (k.clone(), a.blend(&sources))).collect();
    VertexData { colors, vertex_attributes }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::AttributeValues;

    #[test]
    fn closest_point_map_reproduces_positions_and_interpolates() {
        let mut m = crate::shapes::grid(4, 0.2);
        let n = m.vertex_count();
        m.colors = Some(m.positions.iter().map(|p| Vec3::new(p.x, p.y, 0.5)).collect());
        m.vertex_attributes.insert(
            "w".into(),
            Attribute::scalar(AttributeValues::F32(m.positions.iter().map(|p| 2.0 * p.x + p.y).collect())),
        );
        m.vertex_attributes.insert(
            "label".into(),
            Attribute::scalar(AttributeValues::I32((0..n as i32).map(|i| i % 3).collect())),
        );
        // Points on the surface: face centroids and the vertices themselves.
        let mut pts: Vec<Vec3> =
            (0..m.face_count()).map(|f| m.triangle(f).iter().sum::<Vec3>() / 3.0).collect();
        pts.extend_from_slice(&m.positions);
        let map = map_by_closest_point(&m, &pts);
        for (i, &p) in pts.iter().enumerate() {
            assert!((map.point(&m, i) - p).length() < 1e-5);
        }
        let d = interpolate_vertex_data(&m, &map);
        let colors = d.colors.unwrap();
        let AttributeValues::F32(w) = &d.vertex_attributes["w"].values else { panic!("float stays float") };
        let AttributeValues::I32(l) = &d.vertex_attributes["label"].values else { panic!("label stays i32") };
        for (i, &p) in pts.iter().enumerate() {
            // The colour and the weight are linear in x, y: interpolation is exact on a face.
            let q = map.point(&m, i);
            assert!((colors[i] - Vec3::new(q.x, q.y, 0.5)).length() < 1e-5);
            assert!((w[i] - (2.0 * q.x + q.y)).abs() < 1e-5);
            if i >= m.face_count() {
                // At a vertex, the label is that vertex's own.
                let v = i - m.face_count();
                assert_eq!(l[i], (v % 3) as i32, "vertex {v} at {p}");
            }
        }
    }
}
