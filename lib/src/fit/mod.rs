//! Fitting a trained FIND model to a target, with the network frozen: the job the suite
//! exists for.
//!
//! - [`scan`]: to a scan (a mesh, anywhere): registration, then the codes by chamfer.
//! - [`images`]: to multi-view silhouettes: the codes and the 9-DoF registration by the
//!   soft silhouette's analytic gradients, chained through the network's heads.
//! - [`batch`]: a folder of image targets, listed and fitted on a few threads.
//! - [`held_out`]: a dataset folder of held-out scans (`find-train fit`).
//! - [`folder`]: a fit's output folder, its files and its report, written in one place.
//! - [`coarse`]: a fine template's decimation to fit on (both fits).
//! - [`start`]: where a foot is from its masks alone, the registration start of an image
//!   fit (in [`images`], re-exported here).

pub mod batch;
pub mod coarse;
pub mod folder;
pub mod held_out;
pub mod images;
pub mod scan;

pub use images::start;

pub use images::{fit_images, score_meshes, ImageFit, ImageFitOptions, ImageTarget, Mask};
pub use scan::{fit_scan, fit_trainer, ScanFit, ScanFitOptions};

use crate::mesh::Mesh;
use std::path::Path;

/// A mesh and the file it was read from (for messages).
#[derive(Debug, Clone, Copy)]
pub struct MeshFile<'a> {
    /// The mesh.
    pub mesh: &'a Mesh,
    /// Its file.
    pub path: &'a Path,
}
