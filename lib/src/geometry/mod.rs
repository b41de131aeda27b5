//! Geometric queries: closest points on meshes through a bounding-volume hierarchy,
//! chamfer distances between point sets (with pairs and gradients),
//! point-to-surface and Hausdorff distances built on them, nearest neighbours in point sets
//! (KD-tree), oriented planes and rigid frames, symmetric eigen-decomposition (3×3 and n×n) and similarity Procrustes.

pub mod bvh;
pub mod chamfer;
pub mod distance;
pub mod eigen;
pub mod frame;
pub mod kdtree;
pub mod overlap;
pub mod plane;
pub mod procrustes;

pub use bvh::{ClosestHit, TriangleBvh};
pub use distance::{
    hausdorff, point_to_surface, ChamferDistance, DistanceStats, HausdorffOptions, HausdorffReport,
};
pub use eigen::{solve_spd, symmetric_eigen, symmetric_eigen_n};
pub use frame::Frame;
pub use kdtree::{kept_by_distance, Nearest, PointTree};
pub use plane::{fit_loop_plane, surface_centroid, Plane};
pub use procrustes::{procrustes, Similarity};
