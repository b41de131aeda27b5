//! A fine template's coarse copy to fit on: FIND is a field over the template's surface,
//! so the codes and registration fitted on a decimation of the template describe the same
//! foot at the template's own resolution, where the network is then evaluated once. The
//! scan and image fits share it ([`crate::fit::ScanFitOptions::fit_faces`],
//! [`crate::fit::ImageFitOptions::fit_faces`]).

use crate::error::Result;
use crate::mesh::Mesh;

/// A template with more than this many times the faces asked for is fitted on a
/// decimation of itself.
pub const COARSE_SHARE: usize = 2;

/// The template decimated to about `fit_faces` faces when it has more than
/// [`COARSE_SHARE`] times as many (`None`: fit at its own resolution; `fit_faces` 0: always
/// its own). Made without the template's keypoints: the decimation would keep their
/// vertices, and they are labels, not shape (a fit is the same with keypoints or without).
/// Face attributes (the cap mask) are carried across.
pub fn coarse_template(template: &Mesh, fit_faces: usize) -> Result<Option<Mesh>> {
    if fit_faces == 0 || template.faces.len() <= COARSE_SHARE * fit_faces {
        return Ok(None);
    }
    let o = crate::remesh::DecimateOptions {
        exact: false,
        ..crate::remesh::DecimateOptions::with_target(fit_faces)
    };
    let mut unlabelled = template.clone();
    unlabelled.keypoints.clear();
    Ok(Some(crate::remesh::decimate(&unlabelled, &o)?.mesh))
}
