//! Area-weighted random sampling of a mesh surface.

use super::Mesh;
use glam::Vec3;
use rand::{Rng, SeedableRng};

/// A point on the surface: the face it lies on, its barycentric coordinates there, and
/// its position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSample {
    /// Index of the face the point lies on.
    pub face: u32,
    /// Barycentric coordinates `(w0, w1, w2)` with respect to the face's corners; they sum to 1.
    pub bary: Vec3,
    /// The point, `w0·a + w1·b + w2·c`.
    pub position: Vec3,
}

impl Mesh {
    /// Draws `n` points uniformly by area (faces chosen with probability proportional to
    /// their area, points uniform inside each face). The same `seed` gives the same points.
    /// Returns no points for a mesh of zero area.
    pub fn sample_surface(&self, n: usize, seed: u64) -> Vec<SurfaceSample> {
        let mut cdf = Vec::with_capacity(self.faces.len());
        let mut total = 0f64;
        for f in 0..self.faces.len() {
            total += self.face_area(f) as f64;
            cdf.push(total);
        }
        if !(total > 0.0) {
            return Vec::new();
        }
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let x = rng.random::<f64>() * total;
                let f = cdf.partition_point(|&c| c <= x).min(self.faces.len() - 1);
                let (mut r1, mut r2) = (rng.random::<f32>(), rng.random::<f32>());
                if r1 + r2 > 1.0 {
                    r1 = 1.0 - r1;
                    r2 = 1.0 - r2;
                }
                let bary = Vec3::new(1.0 - r1 - r2, r1, r2);
                let [a, b, c] = self.triangle(f);
                SurfaceSample { face: f as u32, bary, position: a * bary.x + b * bary.y + c * bary.z }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_follow_area_and_are_seeded() {
        // Two triangles: one with 3x the area of the other.
        let m = Mesh::new(
            vec![
                Vec3::ZERO,
                Vec3::X,
                Vec3::Y,
                Vec3::new(10.0, 0.0, 0.0),
                Vec3::new(13.0, 0.0, 0.0),
                Vec3::new(10.0, 1.0, 0.0),
            ],
            vec![[0, 1, 2], [3, 4, 5]],
        );
        let s = m.sample_surface(20000, 7);
        assert_eq!(s, m.sample_surface(20000, 7));
        let big = s.iter().filter(|p| p.face == 1).count() as f64 / s.len() as f64;
        assert!((big - 0.75).abs() < 0.02, "fraction on big face {big}");
        for p in &s {
            assert!((p.bary.x + p.bary.y + p.bary.z - 1.0).abs() < 1e-5);
            assert!(p.bary.min_element() >= 0.0);
            assert!(p.position.z == 0.0);
        }
    }
}
