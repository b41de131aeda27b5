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

/// How to bring a mesh to another resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plan {
    /// To about this many faces: decimate when the input has more, else midpoint-subdivide
    /// past the target and decimate back to it.
    Faces(usize),
    /// Decimate to the target.
    Decimate(usize),
    /// Subdivide by a scheme: `iterations` times, or until at least `min_faces` (when > 0).
    Subdivide {
        /// Loop or midpoint.
        scheme: SubdivisionScheme,
        /// Fixed iterations (used when `min_faces` is 0).
        iterations: usize,
        /// Subdivide until at least this many faces.
        min_faces: usize,
    },
}

/// Resamples `mesh` as `plan` says; decimations use `decimate_options` (its
/// `target_faces` is set from the plan). Going up to a face count, the midpoint mesh lies on
/// the input surface, so the vertex map of the result is taken straight onto the input.
pub fn resample(
    mesh: &Mesh,
    plan: Plan,
    decimate_options: &DecimateOptions,
) -> crate::error::Result<Resampled> {
    let down = |m: &Mesh, n: usize| decimate(m, &DecimateOptions { target_faces: n, ..*decimate_options });
    match plan {
        Plan::Decimate(n) => down(mesh, n),
        Plan::Faces(n) if n <= mesh.face_count() => down(mesh, n),
        Plan::Subdivide { scheme, iterations, min_faces } => subdivide(
            mesh,
            &SubdivideOptions { scheme, iterations: if min_faces > 0 { 0 } else { iterations }, min_faces },
        ),
        Plan::Faces(n) => {
            let up = subdivide(
                mesh,
                &SubdivideOptions { scheme: SubdivisionScheme::Midpoint, iterations: 0, min_faces: n },
            )?;
            if up.mesh.face_count() * 100 <= n * 101 {
                return Ok(up);
            }
            let d = down(&up.mesh, n)?;
            let map = transfer::map_by_closest_point(mesh, &d.mesh.positions);
            Ok(Resampled { map, mesh: d.mesh })
        }
    }
}
