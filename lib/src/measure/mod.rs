//! Foot measurements from a mesh, as a foot scanner's software reports them, for shoe
//! fitting and orthotics: `find-measure`'s library.
//!
//! [`measure`] puts the mesh in the [foot frame](frame) (sole levelled, foot axis from the
//! heel centre to the second toe tip along +X, pternion at x = 0, a left foot's
//! orientation), finds the landmarks from the geometry (pternion, toe tips, the medial and
//! lateral metatarsal heads, heel sides, instep and arch points, malleoli), and measures
//! between them: lengths and breadths along and across the axis, heights above the sole
//! plane, girths as a tape laid around a [section]. [`sizes`] turns length and breadth
//! into shoe sizes. [`mod@picture`] draws where each number comes from (`--landmarks-ply`,
//! `--picture`). Every definition, with its standard, is in `docs/find-measure.md`.
//!
//! Lengths are in metres inside and millimetres in the [`Measurements`] (named `_mm`).

mod extremes;
pub mod frame;
pub mod noise;
pub mod picture;
pub mod scale;
pub mod section;
pub mod sizes;

pub use extremes::EXTREME_TOLERANCE;
pub use frame::FootFrame;
pub use picture::{landmarks_mesh, picture};
pub use scale::scale_to_foot_length;
pub use section::TapeLoop;
pub use sizes::{Loading, ShoeSizes};

mod measures;
mod report;
pub use measures::*;
pub use report::*;
