//! A foot found in a mesh from its geometry alone, whatever the scanner and the placement:
//! the one home of "where is the foot, which way is up, heel → toe, left or right".
//!
//! Real scans come in several conventions: open at the shin (Foot3D's non-weight-bearing
//! scans), standing and open at the sole (the scanner never saw it) with the top open or
//! closed, closed with the leg cut flat (retail scanners), in any frame, sometimes with a
//! piece of the floor or both feet in one file. [`survey`] finds every foot and says what
//! else is there; [`locate()`] the one foot a tool works on. `find-slice`, `find-measure`,
//! `find-fit scan` and the Python package build on it.
//!
//! - [`axis`]: heel → toe about a known up, the long axis of the foot's lower part;
//! - [`bodies`]: the connected pieces, classified (feet, floor sheets, fragments);
//! - [`cues`]: open boundary loops and flat regions as planes the body lies against;
//! - [`locate()`](mod@locate): the frame from the cues (or a search for the sole), the
//!   convention, the plausibility check;
//! - [`level`]: the sole levelled along the foot (under the heel and the forefoot);
//! - [`side`]: left or right from the arch, the hallux, the toe tip and the floor contact.

pub mod axis;
pub mod bodies;
pub mod cues;
pub mod level;
pub mod locate;
pub mod side;

pub use bodies::{Body, BodyKind};
pub use cues::{Cue, CueKind};
pub use locate::{locate, plane_at, survey, FootChoice, Located, Sole, Survey, Top};
pub use side::{medial_is_positive_y, side_score};

use glam::DVec3;

use crate::mesh::{Mesh, CAP_ATTRIBUTE};

/// Marks the cap of a closed, capped template that carries no `cap` mask (the FIND
/// template's OBJ: its ankle slice): its flat region facing most nearly +Z, within 25° of
/// it, at the top. Returns the faces marked (0 when there is none).
pub fn mark_flat_top(mesh: &mut Mesh) -> usize {
    let samples: Vec<DVec3> = mesh.sample_surface_points(4000, 7).iter().map(|p| p.as_dvec3()).collect();
    // Faces joined where a writer split them (an OBJ's seams), so the cap is one region.
    let top = cues::flats(&crate::mesh::welded_topology(mesh), &samples)
        .into_iter()
        .filter(|c| c.plane.normal.z > 25f64.to_radians().cos() && c.outside < 0.02)
        .max_by(|a, b| a.plane.normal.z.total_cmp(&b.plane.normal.z));
    let Some(top) = top else { return 0 };
    let mut mask = vec![false; mesh.faces.len()];
    for &f in &top.faces {
        mask[f as usize] = true;
    }
    mesh.set_face_mask(CAP_ATTRIBUTE, &mask);
    top.faces.len()
}

/// Extremes of `points` along `axis` (`(MAX, MIN)` for no points).
pub(crate) fn extent<'a>(
    points: impl IntoIterator<Item = &'a DVec3>,
    axis: impl Fn(&DVec3) -> f64,
) -> (f64, f64) {
    points.into_iter().map(axis).fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)))
}
