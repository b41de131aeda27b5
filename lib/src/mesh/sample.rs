//! Area-weighted random sampling of a mesh surface: the project's one sampler.
//!
//! Samples are faces and barycentric coordinates, independent of where the vertices are,
//! so the same samples can be placed on moving vertices (the differentiable placement is
//! `loss::sample_points`) or read on the mesh they were drawn on
//! ([`SurfaceSamples::positions`]).

use super::Mesh;
use crate::error::{Error, Result};
use glam::Vec3;
use rand::{Rng, SeedableRng};

/// Points on a mesh's surface as faces and barycentric coordinates.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SurfaceSamples {
    /// The face of each sample.
    pub face: Vec<u32>,
    /// Barycentric coordinates `(w0, w1, w2)` of each sample on its face; they sum to 1.
    pub bary: Vec<[f32; 3]>,
}

impl SurfaceSamples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.face.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.face.is_empty()
    }

    /// The sample positions on a mesh with vertices `positions` and triangles `faces`
    /// (the faces they were drawn on, or the same faces on moved vertices).
    pub fn positions(&self, positions: &[Vec3], faces: &[[u32; 3]]) -> Vec<Vec3> {
        self.face
            .iter()
            .zip(&self.bary)
            .map(|(&f, w)| {
                let [a, b, c] = faces[f as usize];
                positions[a as usize] * w[0] + positions[b as usize] * w[1] + positions[c as usize] * w[2]
            })
            .collect()
    }
}

/// Checks that there are faces and that their indices are below `vertex_count`.
pub(crate) fn check_faces(faces: &[[u32; 3]], vertex_count: usize) -> Result<()> {
    if faces.is_empty() {
        return Err(
            Error::invalid_data("the mesh has no faces").with_fix("pass a mesh with at least one triangle")
        );
    }
    for (f, t) in faces.iter().enumerate() {
        if let Some(&i) = t.iter().find(|&&i| i as usize >= vertex_count) {
            return Err(Error::invalid_data(format!(
                "vertex index {i} is out of range (the mesh has {vertex_count} vertices)"
            ))
            .at(format!("face {f}"))
            .with_fix("pass faces that index the given vertices"));
        }
    }
    Ok(())
}

/// A mesh's area table, built once, from which any number of sample sets can be drawn:
/// for a mesh that does not move (a scan during registration, a training scan) the table
/// is the same at every step, and rebuilding it (and re-validating the mesh) for 100K faces
/// was a millisecond per step.
#[derive(Debug, Clone)]
pub struct SurfaceSampler {
    /// Cumulative face areas (excluded faces add nothing).
    cdf: Vec<f64>,
    total: f64,
}

impl SurfaceSampler {
    /// The area table of `faces` on `positions`, leaving out faces flagged in `exclude`.
    ///
    /// Fails for an empty mesh, out-of-range indices, non-finite positions, a mask of the
    /// wrong length, or a mesh whose sampled faces have zero total area.
    pub fn new(positions: &[Vec3], faces: &[[u32; 3]], exclude: Option<&[bool]>) -> Result<SurfaceSampler> {
        check_faces(faces, positions.len())?;
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid_data(format!("vertex position {} is not finite", positions[i]))
                .at(format!("vertex {i}")));
        }
        if let Some(m) = exclude {
            if m.len() != faces.len() {
                return Err(Error::invalid_argument(format!(
                    "the face mask has {} entries for {} faces",
                    m.len(),
                    faces.len()
                ))
                .with_fix("pass one flag per face"));
            }
        }
        let mut cdf = Vec::with_capacity(faces.len());
        let mut total = 0f64;
        for (f, &[a, b, c]) in faces.iter().enumerate() {
            if !exclude.is_some_and(|m| m[f]) {
                let (a, b, c) = (
                    positions[a as usize].as_dvec3(),
                    positions[b as usize].as_dvec3(),
                    positions[c as usize].as_dvec3(),
                );
                total += 0.5 * (b - a).cross(c - a).length();
            }
            cdf.push(total);
        }
        if !(total > 0.0) {
            return Err(Error::invalid_data("the mesh surface to sample has zero area")
                .with_fix("pass a mesh with non-degenerate triangles (and not every face excluded)"));
        }
        Ok(SurfaceSampler { cdf, total })
    }

    /// Draws `n` samples: faces with probability proportional to their area, barycentrics
    /// `w0 = 1−√u, w1 = √u(1−v), w2 = √u·v` with `u, v` uniform in `[0, 1)`.
    pub fn draw(&self, n: usize, rng: &mut rand::rngs::StdRng) -> SurfaceSamples {
        let mut face = Vec::with_capacity(n);
        let mut bary = Vec::with_capacity(n);
        let last = self.cdf.len() - 1;
        for _ in 0..n {
            let x = rng.random::<f64>() * self.total;
            let f = self.cdf.partition_point(|&c| c <= x).min(last);
            let su = rng.random::<f32>().sqrt();
            let v = rng.random::<f32>();
            face.push(f as u32);
            bary.push([1.0 - su, su * (1.0 - v), su * v]);
        }
        SurfaceSamples { face, bary }
    }

    /// [`SurfaceSampler::draw`] from a generator seeded with `seed`.
    pub fn draw_seeded(&self, n: usize, seed: u64) -> SurfaceSamples {
        self.draw(n, &mut rand::rngs::StdRng::seed_from_u64(seed))
    }
}

/// Draws `n` samples uniformly by area: faces with probability proportional to their area,
/// barycentrics `w0 = 1−√u, w1 = √u(1−v), w2 = √u·v` with `u, v` uniform in `[0, 1)`
/// (PyTorch3D's `sample_points_from_meshes`). `exclude`, when given, has one flag per face;
/// flagged faces are never sampled (e.g. cap faces). The same as
/// [`SurfaceSampler::new`] then [`SurfaceSampler::draw`].
///
/// Fails for an empty mesh, out-of-range indices, non-finite positions, a mask of the
/// wrong length, or a mesh whose sampled faces have zero total area.
pub fn draw_surface_samples(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    exclude: Option<&[bool]>,
    n: usize,
    rng: &mut rand::rngs::StdRng,
) -> Result<SurfaceSamples> {
    Ok(SurfaceSampler::new(positions, faces, exclude)?.draw(n, rng))
}

impl Mesh {
    /// Draws `n` samples uniformly by area with [`draw_surface_samples`], seeded by `seed`
    /// (the same seed gives the same samples). Returns no samples for a mesh with no faces,
    /// non-finite positions or zero area.
    pub fn sample_surface(&self, n: usize, seed: u64) -> SurfaceSamples {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        draw_surface_samples(&self.positions, &self.faces, None, n, &mut rng).unwrap_or_default()
    }

    /// The positions of [`Mesh::sample_surface`]'s samples.
    pub fn sample_surface_points(&self, n: usize, seed: u64) -> Vec<Vec3> {
        self.sample_surface(n, seed).positions(&self.positions, &self.faces)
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
        assert_ne!(s, m.sample_surface(20000, 8));
        let big = s.face.iter().filter(|&&f| f == 1).count() as f64 / s.len() as f64;
        assert!((big - 0.75).abs() < 0.02, "fraction on big face {big}");
        for w in &s.bary {
            assert!((w[0] + w[1] + w[2] - 1.0).abs() < 1e-5);
            assert!(w.iter().all(|&x| x >= 0.0));
        }
        assert!(m.sample_surface_points(100, 1).iter().all(|p| p.z == 0.0));
        assert!(Mesh::new(vec![Vec3::ZERO; 3], vec![[0, 1, 2]]).sample_surface(10, 1).is_empty());
    }
}
