//! The smoothness term: a Laplacian of the predicted mesh and its mean squared edge length.

use super::{check_points, indices, row_norm2, safe_sqrt, values_f64, vector};
use crate::error::{Error, Result};
use crate::mesh::check_faces;
use crate::mesh::{EdgeMap, Mesh};
use candle_core::Tensor;
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The Heron clamp of PyTorch3D's `cot_laplacian`: squared areas below this count as this.
pub const HERON_CLAMP: f64 = 1e-12;

/// Which weights [`Smoothness::laplacian`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LaplacianWeights {
    /// Cotangent weights, row-normalised (PyTorch3D `mesh_laplacian_smoothing(method="cot")`,
    /// what the official FIND code trains with). The default: the trained demo network and
    /// the official λ_lap = 0.1 go with it, and unlike the uniform Laplacian it is (nearly)
    /// zero on a smooth surface with irregular triangles, so it penalises bending rather
    /// than the template's triangle layout.
    #[default]
    Cotangent,
    /// Uniform weights: δ_i = mean of the neighbours − v_i (PyTorch3D `method="uniform"`).
    /// Needs no weights from the current shape; also evens out the triangles.
    Uniform,
}

/// The smoothness losses of one mesh topology, built once from the faces: the unique
/// edges and the adjacency for the Laplacian.
#[derive(Debug, Clone)]
pub struct Smoothness {
    vertex_count: usize,
    faces: Vec<[u32; 3]>,
    /// Unique edges `[low, high]`.
    edges: Vec<[u32; 2]>,
    /// Per face, the edge index of its sides `(c0,c1)`, `(c1,c2)`, `(c2,c0)`.
    face_edges: Vec<[u32; 3]>,
    /// Directed edges for the Laplacian: row `rows[k]` gathers from `cols[k]`; the first
    /// half is `low → high`, the second `high → low`.
    rows: Vec<u32>,
    cols: Vec<u32>,
    /// Per directed edge, 1 / (number of neighbours of its row vertex).
    uniform: Vec<f64>,
    edge_a: Vec<u32>,
    edge_b: Vec<u32>,
    weights: LaplacianWeights,
}

impl Smoothness {
    /// Builds the edge and adjacency tables of a mesh with these faces and `vertex_count`
    /// vertices; the Laplacian uses [`LaplacianWeights::Cotangent`]. Fails for an empty
    /// mesh or out-of-range indices.
    pub fn new(faces: &[[u32; 3]], vertex_count: usize) -> Result<Self> {
        check_faces(faces, vertex_count)?;
        let em = EdgeMap::new(&Mesh::new(vec![Vec3::ZERO; vertex_count], faces.to_vec()));
        let e = em.edges.len();
        let mut rows = Vec::with_capacity(2 * e);
        let mut cols = Vec::with_capacity(2 * e);
        rows.extend(em.edges.iter().map(|p| p[0]));
        rows.extend(em.edges.iter().map(|p| p[1]));
        cols.extend(em.edges.iter().map(|p| p[1]));
        cols.extend(em.edges.iter().map(|p| p[0]));
        let mut degree = vec![0u32; vertex_count];
        for &r in &rows {
            degree[r as usize] += 1;
        }
        let uniform = rows.iter().map(|&r| 1.0 / degree[r as usize] as f64).collect();
        Ok(Smoothness {
            vertex_count,
            faces: faces.to_vec(),
            edge_a: em.edges.iter().map(|p| p[0]).collect(),
            edge_b: em.edges.iter().map(|p| p[1]).collect(),
            edges: em.edges,
            face_edges: em.face_edges,
            rows,
            cols,
            uniform,
            weights: LaplacianWeights::Cotangent,
        })
    }

    /// The same tables with other Laplacian weights.
    pub fn with_weights(mut self, weights: LaplacianWeights) -> Self {
        self.weights = weights;
        self
    }

    /// The Laplacian weights in use.
    pub fn weights(&self) -> LaplacianWeights {
        self.weights
    }

    /// Number of vertices the tables were built for.
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// The unique edges `[low, high]`.
    pub fn edges(&self) -> &[[u32; 2]] {
        &self.edges
    }

    fn check(&self, vertices: &Tensor) -> Result<()> {
        let n = check_points(vertices, "the vertices")?;
        if n != self.vertex_count {
            return Err(Error::invalid_argument(format!(
                "the vertex tensor has {n} rows but the smoothness tables were built for {} vertices",
                self.vertex_count
            ))
            .with_fix("build the Smoothness from the same mesh as the vertices"));
        }
        Ok(())
    }

    /// Per unique edge the symmetric cotangent weight `L_ij` (the sum over the faces of the
    /// edge of the cotangent of the opposite angle, each computed as PyTorch3D does:
    /// `(B² + C² − A²) / (4·area)`, Heron area² clamped to ≥ 1e-12), and per vertex the
    /// row factor `w_i`: `1 / Σ_j L_ij` where that sum is > 0, else the raw sum (the
    /// PyTorch3D quirk: such rows are not inverted). Computed from the values of
    /// `vertices`, without gradient.
    pub fn cotangent_weights(&self, vertices: &Tensor) -> Result<(Vec<f64>, Vec<f64>)> {
        self.check(vertices)?;
        let v = values_f64(vertices)?;
        Ok(self.cotangent_weights_of(&v))
    }

    fn cotangent_weights_of(&self, v: &[[f64; 3]]) -> (Vec<f64>, Vec<f64>) {
        let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let cots: Vec<[f64; 3]> = self
            .faces
            .par_iter()
            .with_min_len(1024)
            .map(|&[i0, i1, i2]| {
                let (v0, v1, v2) = (v[i0 as usize], v[i1 as usize], v[i2 as usize]);
                let a = norm(sub(v1, v2));
                let b = norm(sub(v0, v2));
                let c = norm(sub(v0, v1));
                let s = 0.5 * (a + b + c);
                let area = (s * (s - a) * (s - b) * (s - c)).max(HERON_CLAMP).sqrt();
                let (a2, b2, c2) = (a * a, b * b, c * c);
                [(b2 + c2 - a2) / area / 4.0, (a2 + c2 - b2) / area / 4.0, (a2 + b2 - c2) / area / 4.0]
            })
            .collect();
        let mut edge = vec![0f64; self.edges.len()];
        for (f, c) in cots.iter().enumerate() {
            let fe = self.face_edges[f];
            // The angle at corner 0 faces side (c1,c2), at corner 1 side (c2,c0), at corner 2 side (c0,c1).
            edge[fe[1] as usize] += c[0];
            edge[fe[2] as usize] += c[1];
            edge[fe[0] as usize] += c[2];
        }
        let mut row = vec![0f64; self.vertex_count];
        for (e, &[a, b]) in self.edges.iter().enumerate() {
            row[a as usize] += edge[e];
            row[b as usize] += edge[e];
        }
        for w in &mut row {
            if *w > 0.0 {
                *w = 1.0 / *w;
            }
        }
        (edge, row)
    }

    /// The Laplacian offsets `δ_i = w_i·Σ_j L_ij·v_j − v_i` `[V, 3]` (cotangent) or
    /// `δ_i = (1/deg_i)·Σ_j v_j − v_i` (uniform), differentiable in `vertices` with the
    /// weights held fixed at the current values (as PyTorch3D's `torch.no_grad()` block).
    /// Vertices on no face get `δ_i = −v_i`, as in PyTorch3D.
    pub fn laplacian_offsets(&self, vertices: &Tensor) -> Result<Tensor> {
        self.check(vertices)?;
        let coef: Vec<f64> = match self.weights {
            LaplacianWeights::Uniform => self.uniform.clone(),
            LaplacianWeights::Cotangent => {
                let (edge, row) = self.cotangent_weights_of(&values_f64(vertices)?);
                let e = edge.len();
                (0..2 * e).map(|k| edge[k % e] * row[self.rows[k] as usize]).collect()
            }
        };
        let rows = indices(&self.rows, vertices)?;
        let cols = indices(&self.cols, vertices)?;
        // One coefficient per element (no broadcast: candle's broadcast multiply and its
        // backward are several times slower than the plain elementwise one).
        let coef: Vec<f64> = coef.iter().flat_map(|&c| [c, c, c]).collect();
        let coef = vector(&coef, vertices)?;
        (|| {
            let coef = coef.reshape((self.rows.len(), 3))?;
            let gathered = (vertices.index_select(&cols, 0)? * coef)?;
            vertices.zeros_like()?.index_add(&rows, &gathered, 0)? - vertices
        })()
        .map_err(Error::from)
    }

    /// The Laplacian loss: the mean over vertices of the plain norm ‖δ_i‖ (not squared; m)
    /// of [`Smoothness::laplacian_offsets`].
    pub fn laplacian(&self, vertices: &Tensor) -> Result<Tensor> {
        let delta = self.laplacian_offsets(vertices)?;
        (|| safe_sqrt(&row_norm2(&delta)?)?.mean_all())().map_err(Error::from)
    }

    /// The edge-length loss: the mean over unique edges of the squared edge length (m²),
    /// PyTorch3D's `mesh_edge_loss(target_length=0)`.
    pub fn edge_length(&self, vertices: &Tensor) -> Result<Tensor> {
        self.check(vertices)?;
        let a = indices(&self.edge_a, vertices)?;
        let b = indices(&self.edge_b, vertices)?;
        let e = self.edge_a.len() as f64;
        (|| {
            (vertices.index_select(&a, 0)? - vertices.index_select(&b, 0)?)?
                .sqr()?
                .sum_all()?
                .affine(1.0 / e, 0.0)
        })()
        .map_err(Error::from)
    }
}
