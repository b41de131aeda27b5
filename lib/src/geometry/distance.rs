//! Point-to-surface and Hausdorff distances between meshes, measured the way MeshLab's
//! "Hausdorff Distance" filter does (vertex and face samples of one mesh against the
//! surface of the other).

use crate::mesh::Mesh;

/// Summary statistics of a set of distances.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DistanceStats {
    /// Smallest distance.
    pub min: f64,
    /// Largest distance.
    pub max: f64,
    /// Mean distance.
    pub mean: f64,
    /// Root mean square distance.
    pub rms: f64,
    /// Number of samples.
    pub samples: usize,
}

/// How to sample for [`hausdorff`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HausdorffOptions {
    /// Use every vertex as a sample. Default value: true.
    pub sample_vertices: bool,
    /// Number of area-weighted random face samples. Default value: 0.
    pub face_samples: usize,
    /// Seed for the face samples. Default value: 0.
    pub seed: u64,
}

impl HausdorffOptions {
    /// The defaults.
    pub const DEFAULT: Self = HausdorffOptions { sample_vertices: true, face_samples: 0, seed: 0 };
}

impl Default for HausdorffOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Distances in both directions between two meshes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HausdorffReport {
    /// Samples of `a` against the surface of `b`.
    pub a_to_b: DistanceStats,
    /// Samples of `b` against the surface of `a`.
    pub b_to_a: DistanceStats,
}

impl HausdorffReport {
    /// The symmetric Hausdorff distance: the larger of the two maxima.
    pub fn max(&self) -> f64 {
        self.a_to_b.max.max(self.b_to_a.max)
    }

    /// The mean over both directions' samples.
    pub fn mean(&self) -> f64 {
        let n = (self.a_to_b.samples + self.b_to_a.samples).max(1) as f64;
        (self.a_to_b.mean * self.a_to_b.samples as f64 + self.b_to_a.mean * self.b_to_a.samples as f64) / n
    }
}

/// Two-sided distances between `a` and `b`.
pub fn hausdorff(a: &Mesh, b: &Mesh, options: &HausdorffOptions) -> HausdorffReport {
    let _ = (a, b, options);
    unimplemented!("hausdorff")
}
