//! Geometric queries on meshes: closest points through a bounding-volume hierarchy, and
//! point-to-surface and Hausdorff distances built on them, and symmetric eigen-decomposition (3×3 and n×n).

pub mod bvh;
pub mod distance;
pub mod eigen;

pub use bvh::{ClosestHit, TriangleBvh};
pub use distance::{hausdorff, point_to_surface, DistanceStats, HausdorffOptions, HausdorffReport};
pub use eigen::{symmetric_eigen, symmetric_eigen_n};
