//! Geometric queries: closest points on meshes through a bounding-volume hierarchy,
//! point-to-surface and Hausdorff distances built on them, nearest neighbours in point sets
//! (KD-tree), symmetric eigen-decomposition (3×3 and n×n) and similarity Procrustes.

pub mod bvh;
pub mod distance;
pub mod eigen;
pub mod kdtree;
pub mod procrustes;

pub use bvh::{ClosestHit, TriangleBvh};
pub use distance::{
    hausdorff, point_to_surface, ChamferDistance, DistanceStats, HausdorffOptions, HausdorffReport,
};
pub use eigen::{symmetric_eigen, symmetric_eigen_n};
pub use kdtree::{kept_by_distance, Nearest, PointTree};
pub use procrustes::{procrustes, Similarity};
