//! A bounding-volume hierarchy over a mesh's triangles for closest-point queries.

use crate::mesh::Mesh;
use glam::Vec3;

/// The closest point on a mesh to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestHit {
    /// The face the closest point lies on.
    pub face: u32,
    /// Its barycentric coordinates on that face (they sum to 1).
    pub bary: Vec3,
    /// The closest point.
    pub point: Vec3,
    /// Squared distance from the query to `point`.
    pub distance_sq: f32,
}

/// A BVH over all faces of a mesh, or over a chosen subset.
#[derive(Debug, Clone)]
pub struct TriangleBvh {
    _private: (),
}

impl TriangleBvh {
    /// A BVH over every face of `mesh`.
    pub fn new(mesh: &Mesh) -> Self {
        let _ = mesh;
        unimplemented!("TriangleBvh::new")
    }

    /// A BVH over the faces of `mesh` listed in `faces`; hits report the original face index.
    pub fn with_faces(mesh: &Mesh, faces: &[u32]) -> Self {
        let _ = (mesh, faces);
        unimplemented!("TriangleBvh::with_faces")
    }

    /// The closest point on the faces to `p` (`None` when the BVH has no faces).
    pub fn closest_point(&self, p: Vec3) -> Option<ClosestHit> {
        let _ = p;
        unimplemented!("TriangleBvh::closest_point")
    }
}
