//! Differentiable points at surface samples drawn by [`crate::mesh::draw_surface_samples`].

use super::{check_float, indices, vector};
use crate::error::{Error, Result};
use crate::mesh::{check_faces, SurfaceSamples};
use candle_core::{Tensor, D};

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
