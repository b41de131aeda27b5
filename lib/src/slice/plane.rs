//! The scan's slice plane: the least-squares plane ([`fit_loop_plane`]) of its open shin
//! boundary, or of the boundary of its cap faces.

use crate::error::{Error, Result};
pub use crate::geometry::plane::{fit_loop_plane, surface_centroid, Plane};
use crate::mesh::{Mesh, CAP_ATTRIBUTE};
use glam::DVec3;

/// The boundary loops of `mesh` ([`crate::mesh::boundary_loops`]) sorted longest by
/// perimeter first.
pub fn loops_by_perimeter(mesh: &Mesh) -> Vec<Vec<u32>> {
    let loops = crate::mesh::boundary_loops(mesh);
    let perimeter = |l: &Vec<u32>| -> f64 {
        (0..l.len())
            .map(|i| {
                let (a, b) = (l[i] as usize, l[(i + 1) % l.len()] as usize);
                (mesh.positions[a] - mesh.positions[b]).length() as f64
            })
            .sum()
    };
    let mut keyed: Vec<(f64, Vec<u32>)> = loops.into_iter().map(|l| (perimeter(&l), l)).collect();
    keyed.sort_by(|a, b| b.0.total_cmp(&a.0));
    keyed.into_iter().map(|(_, l)| l).collect()
}

/// Where a fitted slice plane came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlaneSource {
    /// The plane was given.
    Given,
    /// Fitted to the scan's open leg cut (the longest loop, for a mesh the geometry does not
    /// read as a foot).
    OpenBoundary,
    /// The mesh was closed; fitted to the boundary of its `cap` faces.
    CapMask,
    /// The flat cut that closes a retail scan's leg ([`crate::foot::cues`]).
    FlatCut,
    /// No leg cut: the plane across the top of a standing foot, up from its sole.
    Sole,
}

impl PlaneSource {
    /// The name in the transform sidecar and in messages.
    pub fn name(self) -> &'static str {
        match self {
            PlaneSource::Given => "given",
            PlaneSource::OpenBoundary => "open boundary",
            PlaneSource::CapMask => "cap faces",
            PlaneSource::FlatCut => "flat leg cut",
            PlaneSource::Sole => "sole",
        }
    }
}

/// The slice plane of a raw scan: the least-squares plane of its longest open boundary
/// loop (the shin cut), its normal oriented away from the foot (from the surface centroid).
/// A closed mesh with a `cap` face mask (an already sliced scan) uses the boundary of its
/// cap faces instead. Returns the plane, where it came from and the loop's vertices.
pub fn scan_plane(mesh: &Mesh) -> Result<(Plane, PlaneSource, Vec<u32>)> {
    let mut loops = loops_by_perimeter(mesh);
    let mut source = PlaneSource::OpenBoundary;
    if loops.is_empty() {
        if let Some(cap) = mesh.face_mask(CAP_ATTRIBUTE).filter(|c| c.iter().any(|&x| x)) {
            let mut open = mesh.clone();
            open.retain_faces(&cap.iter().map(|&c| !c).collect::<Vec<_>>());
            loops = loops_by_perimeter(&open);
            source = PlaneSource::CapMask;
        }
    }
    let Some(lp) = loops.into_iter().next() else {
        return Err(Error::invalid_data(
            "the mesh is closed: it has no open boundary (and no cap faces) to fit the slice plane to",
        )
        .with_fix("give the plane with --plane px,py,pz,nx,ny,nz"));
    };
    let pts: Vec<DVec3> = lp.iter().map(|&v| mesh.positions[v as usize].as_dvec3()).collect();
    let mut plane =
        fit_loop_plane(&pts).map_err(|e| e.with_fix("give the plane with --plane px,py,pz,nx,ny,nz"))?;
    let centroid = surface_centroid(mesh);
    if plane.distance(centroid) > 0.0 {
        plane.normal = -plane.normal;
    }
    Ok((plane, source, lp))
}
