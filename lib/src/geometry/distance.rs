//! Point-to-surface and Hausdorff distances between meshes, measured the way MeshLab's
//! "Hausdorff Distance" filter does (vertex and face samples of one mesh against the
//! surface of the other).

use super::TriangleBvh;
use crate::mesh::Mesh;
use glam::Vec3;
use rayon::prelude::*;

/// What a chamfer averages over its nearest-neighbour distances: registration
/// (`find::register`) and the training loss (`find::loss::chamfer`) both take this.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChamferDistance {
    /// Squared distances, m² (PyTorch3D's `chamfer_distance`, the official FIND loss).
    /// The default: λ_chamf = 1e4 was tuned with it (with plain distances the same weight
    /// makes chamfer ~1000× larger against smoothness).
    #[default]
    Squared,
    /// Plain Euclidean distances, m (the paper's Eq. 1 writes ‖·‖₂); less pulled by outliers.
    Euclidean,
}

impl ChamferDistance {
    /// `squared` or `euclidean`.
    pub fn name(self) -> &'static str {
        match self {
            ChamferDistance::Squared => "squared",
            ChamferDistance::Euclidean => "euclidean",
        }
    }
}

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

/// The statistics of `distances` (all zero for none).
pub fn distance_stats(distances: &[f64]) -> DistanceStats {
    if distances.is_empty() {
        return DistanceStats::default();
    }
    let (mut min, mut max, mut sum, mut sum_sq) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0.0);
    for &d in distances {
        min = min.min(d);
        max = max.max(d);
        sum += d;
        sum_sq += d * d;
    }
    let n = distances.len() as f64;
    DistanceStats { min, max, mean: sum / n, rms: (sum_sq / n).sqrt(), samples: distances.len() }
}

/// The points of `mesh` that [`hausdorff`] measures from: every vertex (when
/// `sample_vertices`), then `face_samples` area-weighted random points drawn with `seed`.
pub fn sample_points(mesh: &Mesh, options: &HausdorffOptions) -> Vec<Vec3> {
    let mut pts = Vec::new();
    if options.sample_vertices {
        pts.extend_from_slice(&mesh.positions);
    }
    if options.face_samples > 0 {
        pts.extend(mesh.sample_surface_points(options.face_samples, options.seed));
    }
    pts
}

/// The distance from every point of `points` to the surface in `bvh` (infinite when the
/// BVH has no faces), in parallel.
pub fn point_to_surface(bvh: &TriangleBvh, points: &[Vec3]) -> Vec<f64> {
    points
        .par_iter()
        .with_min_len(256)
        .map(|&p| bvh.closest_point(p).map_or(f64::INFINITY, |h| (h.distance_sq as f64).sqrt()))
        .collect()
}

/// Two-sided distances between `a` and `b`: the samples of each (see [`sample_points`];
/// all vertices, unreferenced ones included, as MeshLab's vertex sampling takes them)
/// measured against the other's surface with exact closest points. A side whose target
/// has no faces reports infinite distances; a side without samples reports zeros.
pub fn hausdorff(a: &Mesh, b: &Mesh, options: &HausdorffOptions) -> HausdorffReport {
    let one_way = |from: &Mesh, to: &Mesh| {
        let bvh = TriangleBvh::new(to);
        distance_stats(&point_to_surface(&bvh, &sample_points(from, options)))
    };
    HausdorffReport { a_to_b: one_way(a, b), b_to_a: one_way(b, a) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_against_scaled_sphere() {
        // Vertices of the unit sphere lie at distance ≈ 0.2 inside the sphere of radius
        // 1.2 (up to the chord error of the coarser mesh, well under 1 %), and the other
        // way round exactly 0.2 away from a surface that lies inside radius 1.
        let a = crate::shapes::cube_sphere(16);
        let mut b = crate::shapes::cube_sphere(16);
        b.positions.iter_mut().for_each(|p| *p *= 1.2);
        let opts = HausdorffOptions { sample_vertices: true, face_samples: 2000, seed: 3 };
        let r = hausdorff(&a, &b, &opts);
        assert_eq!(r.a_to_b.samples, a.vertex_count() + 2000);
        // Face samples of a lie inside the unit sphere, so at ≥ 0.2 from b's vertices' sphere
        // minus b's chord error (≤ 1.2 · 0.01).
        for s in [r.a_to_b, r.b_to_a] {
            assert!(s.min > 0.2 - 0.013 && s.max < 0.2 + 0.013, "{s:?}");
            assert!(s.min <= s.mean && s.mean <= s.rms && s.rms <= s.max);
        }
        // With vertex samples only: b's vertices are 1.2 from the origin and a's surface lies
        // within radius 1, so b→a distances are at least 0.2 (up to f32 rounding).
        let v = hausdorff(&a, &b, &HausdorffOptions::DEFAULT);
        assert!(v.b_to_a.min >= 0.2 - 1e-5, "{v:?}");
        assert_eq!(v.b_to_a.samples, b.vertex_count());
        assert!((r.max() - r.a_to_b.max.max(r.b_to_a.max)).abs() < 1e-12);
        // Identical meshes: zero both ways for vertex samples.
        let z = hausdorff(&a, &a, &HausdorffOptions::DEFAULT);
        assert!(z.max() < 1e-6, "{z:?}");
        assert_eq!(z.a_to_b.samples, a.vertex_count());
    }

    #[test]
    fn stats_and_empty_cases() {
        let s = distance_stats(&[3.0, 4.0]);
        assert_eq!((s.min, s.max, s.mean, s.samples), (3.0, 4.0, 3.5, 2));
        assert!((s.rms - 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(distance_stats(&[]), DistanceStats::default());
        let a = crate::shapes::grid(2, 0.0);
        let empty = Mesh::new(vec![Vec3::ZERO], vec![]);
        let r = hausdorff(&a, &empty, &HausdorffOptions::DEFAULT);
        assert!(r.a_to_b.max.is_infinite());
        assert_eq!(r.b_to_a.samples, 1);
        assert!((r.b_to_a.max - 0.0).abs() < 1e-9, "the origin is a corner of the grid");
    }
}
