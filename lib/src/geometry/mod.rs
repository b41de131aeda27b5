//! Geometric queries on meshes: closest points through a bounding-volume hierarchy, and
//! point-to-surface and Hausdorff distances built on them.

pub mod bvh;
pub mod distance;

pub use bvh::{ClosestHit, TriangleBvh};
pub use distance::{hausdorff, point_to_surface, DistanceStats, HausdorffOptions, HausdorffReport};
