//! Area-weighted surface samples, and differentiable points at them.

use super::{check_float, indices, vector};
use crate::error::{Error, Result};
use candle_core::{Tensor, D};
use glam::Vec3;
use rand::Rng;

/// Points on a mesh's surface as faces and barycentric coordinates, independent of where
/// the vertices are (so the same samples can be placed on moving vertices).
#[derive(Debug, Clone, PartialEq)]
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

    /// The sample positions on a mesh with vertices `positions` (no gradient).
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

/// Checks face indices against `vertex_count`.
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

/// Draws `n` samples uniformly by area: faces with probability proportional to their area
/// (from `positions`, no gradient), barycentrics `w0 = 1−√u, w1 = √u(1−v), w2 = √u·v` with
/// `u, v` uniform in `[0, 1)` (PyTorch3D's `sample_points_from_meshes`). `exclude`, when
/// given, has one flag per face; flagged faces are never sampled (e.g. cap faces).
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
    let mut face = Vec::with_capacity(n);
    let mut bary = Vec::with_capacity(n);
    for _ in 0..n {
        let x = rng.random::<f64>() * total;
        let f = cdf.partition_point(|&c| c <= x).min(faces.len() - 1);
        let su = rng.random::<f32>().sqrt();
        let v = rng.random::<f32>();
        face.push(f as u32);
        bary.push([1.0 - su, su * (1.0 - v), su * v]);
    }
    Ok(SurfaceSamples { face, bary })
}

/// The sample points `w0·v_a + w1·v_b + w2·v_c` on a mesh whose vertices are the tensor
/// `vertices` `[V, 3]` (F32 or F64): an `[n, 3]` tensor through which gradients reach the
/// vertices. One `index_select` of the `3n` corners and one weighted sum.
pub fn sample_points(vertices: &Tensor, faces: &[[u32; 3]], samples: &SurfaceSamples) -> Result<Tensor> {
    let v = super::check_points(vertices, "the vertices")?;
    check_float(vertices, "the vertices")?;
    check_faces(faces, v)?;
    if samples.face.len() != samples.bary.len() {
        return Err(Error::invalid_argument(format!(
            "the surface samples have {} faces but {} barycentric coordinates",
            samples.face.len(),
            samples.bary.len()
        )));
    }
    let n = samples.len();
    let mut corner = Vec::with_capacity(3 * n);
    let mut w = Vec::with_capacity(3 * n);
    for (i, (&f, b)) in samples.face.iter().zip(&samples.bary).enumerate() {
        let t = faces.get(f as usize).ok_or_else(|| {
            Error::invalid_argument(format!(
                "sample {i} lies on face {f}, but the mesh has {} faces",
                faces.len()
            ))
            .with_fix("draw the samples on the same faces")
        })?;
        corner.extend_from_slice(t);
        w.extend(b.iter().map(|&x| x as f64));
    }
    let idx = indices(&corner, vertices)?;
    let w = vector(&w, vertices)?;
    (|| {
        let corners = vertices.index_select(&idx, 0)?.reshape((n, 3, 3))?;
        let w = w.reshape((n, 3, 1))?;
        corners.broadcast_mul(&w)?.sum(D::Minus2)
    })()
    .map_err(Error::from)
}
