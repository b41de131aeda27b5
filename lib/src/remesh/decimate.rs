//! Quadric edge-collapse decimation (Garland–Heckbert) with MeshLab's controls.

use super::Resampled;
use crate::error::Result;
use crate::mesh::Mesh;

/// Options of [`decimate`], named after MeshLab's "Quadric Edge Collapse Decimation".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecimateOptions {
    /// Target number of faces. Default value: 0 (must be set).
    pub target_faces: usize,
    /// Keep boundary vertices where they are. Default value: false.
    pub preserve_boundary: bool,
    /// Weight of the boundary-preserving quadrics. Default value: 1.0.
    pub boundary_weight: f64,
    /// Refuse collapses that flip face normals. Default value: false.
    pub preserve_normal: bool,
    /// Refuse collapses that change the topology (genus, manifoldness). Default value: true.
    pub preserve_topology: bool,
    /// Place the merged vertex at the quadric's minimum, not at an endpoint. Default value: true.
    pub optimal_placement: bool,
    /// Add small planar quadrics so flat regions keep well-shaped triangles. Default value: false.
    pub planar_quadric: bool,
    /// Weight of the planar quadrics. Default value: 0.001.
    pub planar_weight: f64,
    /// Penalise collapses that make triangles worse than this quality (0–1). Default value: 0.3.
    pub quality_threshold: f64,
}

impl DecimateOptions {
    /// MeshLab's defaults (target to be set).
    pub const DEFAULT: Self = DecimateOptions {
        target_faces: 0,
        preserve_boundary: false,
        boundary_weight: 1.0,
        preserve_normal: false,
        preserve_topology: true,
        optimal_placement: true,
        planar_quadric: false,
        planar_weight: 0.001,
        quality_threshold: 0.3,
    };
}

impl Default for DecimateOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Decimates `mesh` towards `options.target_faces` faces.
pub fn decimate(mesh: &Mesh, options: &DecimateOptions) -> Result<Resampled> {
    let _ = (mesh, options);
    unimplemented!("decimate")
}
