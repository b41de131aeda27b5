//! Resampling a mesh to another resolution — quadric edge-collapse decimation and Loop /
//! midpoint subdivision — carrying colours, UVs (seam-aware), face masks and labels, and
//! keypoints across, with a [`VertexMap`] from every new vertex to the input surface.

pub mod decimate;
pub mod subdivide;
pub mod transfer;

pub use decimate::{decimate, DecimateOptions};
pub use subdivide::{subdivide, SubdivideOptions, SubdivisionScheme};
pub use transfer::VertexMap;

use crate::mesh::Mesh;

/// A resampled mesh and where each of its vertices comes from in the input.
#[derive(Debug, Clone)]
pub struct Resampled {
    /// The new mesh, with the input's attributes carried across.
    pub mesh: Mesh,
    /// For every vertex of `mesh`, a face of the input and barycentric coordinates on it.
    pub map: VertexMap,
}
