//! Image labels lifted onto the template's vertices: per-pixel class probabilities voted
//! onto the three vertices of the pixel's visible face (weighted by its barycentrics),
//! normalised, smoothed over the surface (uniform Laplacian over the edges), and the
//! vertices no view saw filled in from their neighbours.
//!
//! The votes also give the lift's consistency: per vertex, the share of its (hard) votes
//! that name its final label (`render-parts.md` §5, oracle 14).

use rayon::prelude::*;

use crate::render::raster::Fragments;

/// Accumulated votes of many views.
#[derive(Debug, Clone)]
pub struct Votes {
    /// Classes per vertex.
    pub classes: usize,
    /// Σ b·p per vertex and class.
    soft: Vec<f64>,
    /// Σ b per vertex and the arg-max class of each pixel.
    hard: Vec<f64>,
}

impl Votes {
    /// No votes yet for `vertices` vertices of `classes` classes.
    pub fn new(vertices: usize, classes: usize) -> Votes {
        Votes { classes, soft: vec![0.0; vertices * classes], hard: vec![0.0; vertices * classes] }
    }

    /// Adds one view: `probs` holds `classes` values per pixel (row-major pixels as in
    /// `frags`); pixels where `frags` shows no face, or `probs` is all zero, vote for nothing.
    pub fn add(&mut self, frags: &Fragments, faces: &[[u32; 3]], probs: &[f32]) {
        let c = self.classes;
        for (k, &f) in frags.face.iter().enumerate() {
            if f < 0 {
                continue;
            }
            let p = &probs[k * c..(k + 1) * c];
            let Some(best) = argmax(p) else { continue };
            let b = frags.bary[k];
            for (t, &v) in faces[f as usize].iter().enumerate() {
                let w = b[t].max(0.0) as f64;
                let v = v as usize;
                for (s, q) in self.soft[v * c..(v + 1) * c].iter_mut().zip(p) {
                    *s += w * *q as f64;
                }
                self.hard[v * c + best] += w;
            }
        }
    }

    /// Whether vertex `v` got any vote.
    pub fn seen(&self, v: usize) -> bool {
        self.hard[v * self.classes..(v + 1) * self.classes].iter().sum::<f64>() > 0.0
    }

    /// Per-vertex probabilities (`classes` per vertex, summing to 1): the normalised soft
    /// votes, `passes` smoothing steps over `neighbours` (CSR), unseen vertices filled from
    /// their neighbours (uniform where nothing reaches them).
    pub fn probabilities(&self, neighbours: &(Vec<u32>, Vec<u32>), passes: usize) -> Vec<f32> {
        let c = self.classes;
        let n = self.soft.len() / c;
        let mut p = vec![0f32; n * c];
        let mut known: Vec<bool> = (0..n).map(|v| self.seen(v)).collect();
        for v in 0..n {
            let row = &self.soft[v * c..(v + 1) * c];
            let s: f64 = row.iter().sum();
            if s > 0.0 {
                for (o, x) in p[v * c..(v + 1) * c].iter_mut().zip(row) {
                    *o = (*x / s) as f32;
                }
            }
        }
        // Fill the unseen from their known neighbours, ring by ring.
        let (off, list) = neighbours;
        loop {
            let fill: Vec<(usize, Vec<f32>)> = (0..n)
                .into_par_iter()
                .filter(|&v| !known[v])
                .filter_map(|v| {
                    let nb = &list[off[v] as usize..off[v + 1] as usize];
                    let k: Vec<usize> = nb.iter().map(|&j| j as usize).filter(|&j| known[j]).collect();
                    if k.is_empty() {
                        return None;
                    }
                    let mut row = vec![0f32; c];
                    for j in &k {
                        for (o, x) in row.iter_mut().zip(&p[j * c..(j + 1) * c]) {
                            *o += x / k.len() as f32;
                        }
                    }
                    Some((v, row))
                })
                .collect();
            if fill.is_empty() {
                break;
            }
            for (v, row) in fill {
                p[v * c..(v + 1) * c].copy_from_slice(&row);
                known[v] = true;
            }
        }
        for v in 0..n {
            if !known[v] {
                p[v * c..(v + 1) * c].iter_mut().for_each(|x| *x = 1.0 / c as f32);
            }
        }
        smooth_rows(&mut p, c, neighbours, passes);
        p
    }

    /// Per vertex, the share of its hard votes that name `labels[v]` (`None` for a vertex
    /// no view saw).
    pub fn agreement(&self, labels: &[usize]) -> Vec<Option<f64>> {
        let c = self.classes;
        labels
            .iter()
            .enumerate()
            .map(|(v, &l)| {
                let row = &self.hard[v * c..(v + 1) * c];
                let s: f64 = row.iter().sum();
                (s > 0.0).then(|| row[l] / s)
            })
            .collect()
    }
}

/// The index of the largest value, `None` when all are zero (or there are none).
pub fn argmax(p: &[f32]) -> Option<usize> {
    let (k, best) = p.iter().enumerate().fold((0, f32::MIN), |a, (k, &x)| if x > a.1 { (k, x) } else { a });
    (best > 0.0).then_some(k)
}

/// `passes` Jacobi steps of uniform Laplacian smoothing of rows of `dim` values per vertex:
/// each row becomes the mean of itself and its neighbours' rows.
pub fn smooth_rows(values: &mut Vec<f32>, dim: usize, neighbours: &(Vec<u32>, Vec<u32>), passes: usize) {
    let (off, list) = neighbours;
    let mut next = vec![0f32; values.len()];
    for _ in 0..passes {
        next.par_chunks_mut(dim).enumerate().for_each(|(v, out)| {
            let nb = &list[off[v] as usize..off[v + 1] as usize];
            out.copy_from_slice(&values[v * dim..(v + 1) * dim]);
            for &j in nb {
                for (o, x) in out.iter_mut().zip(&values[j as usize * dim..(j as usize + 1) * dim]) {
                    *o += x;
                }
            }
            let s = 1.0 / (1 + nb.len()) as f32;
            out.iter_mut().for_each(|o| *o *= s);
        });
        std::mem::swap(values, &mut next);
    }
}

/// The arg-max label of each row of `dim` probabilities.
pub fn labels_of(p: &[f32], dim: usize) -> Vec<usize> {
    p.chunks_exact(dim).map(|r| argmax(r).unwrap_or(0)).collect()
}
