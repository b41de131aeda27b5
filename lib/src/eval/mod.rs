//! How close a predicted foot is to the truth: the metrics of the paper's §4 (Tables 1–3),
//! with FIND's evaluation conventions (`../shared/reference/find-code.md` §8) and their
//! units stated.
//!
//! - **Surface distance** (`chamfer_mm`): area-weighted samples of each mesh (10,000 by
//!   default, seeded), the exact distance from each sample to the *surface* of the other
//!   mesh (closest point on a triangle, [`crate::geometry::TriangleBvh`]), the mean of each
//!   direction, and the average of the two directions: the mean symmetric point-to-surface
//!   distance, mm.
//! - **FIND's chamfer** (`chamfer_sq_mm2`): the same samples, *squared* distances to the
//!   nearest *sample* of the other cloud (PyTorch3D's `chamfer_distance`), the mean per
//!   cloud, both directions summed. FIND reports this ×1e6 as "µm"; it is a mean squared
//!   distance, so the unit is mm². `chamfer_rms_mm` is its square root.
//! - **z-cutoff variant** (optional): FIND's chamfer over the samples with z at most a
//!   height (0.07 m in FIND) above the truth's vertex mean — FIND's evaluation centres
//!   the truth on its vertex mean, and we measure in the meshes' own frame.
//! - **Keypoints** (`keypoint_mm`): the mean distance between the named points the two
//!   meshes have in common (or a chosen list), mm, and each point's distance by name.
//! - **IoU** over FIND's evaluation arc (`iou_soft`, `iou_hard`): `views` cameras at
//!   azimuth 0 from elevation −90° to 90° at 0.3 m around the truth's bounding-box centre
//!   (the official arc is around the origin of a truth centred there), 128² pixels; the soft
//!   IoU `Σ s₁s₂ / Σ max(s₁, s₂)` of the soft silhouettes (σ = 1e-4, FIND's renderer) and the
//!   hard IoU of the z-buffer silhouettes, each averaged over the views. Masked (cap) faces of
//!   both meshes are left out of the renders.
//!
//! [`check_comparable`] refuses meshes that cannot be compared: sizes three times apart (a
//! millimetre mesh against a metre one) or bounding boxes that do not meet (not in one frame).

mod keypoints;
mod pairs;
mod picture;

pub use keypoints::{keypoints_of, read_keypoints_file, KeypointsFile};
pub use pairs::{parse_pairs, read_pairs, Pair};
pub use picture::errors_picture;

mod metrics;
pub use metrics::*;

#[cfg(test)]
mod tests;
