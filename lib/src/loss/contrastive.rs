//! The contrastive loss on pose codes (paper Eq. 3).

use super::{check_float, indices, safe_sqrt, vector};
use crate::error::{Error, Result};
use candle_core::{Tensor, D};
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

/// How the similarity `y` of two label vectors is formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Similarity {
    /// `y = l_i·l_j`, unbounded (paper and official code): −1 for opposite poses makes the
    /// loss unbounded below, 2 for two shared labels gives the hinge a negative weight.
    Dot,
    /// `y = clamp(l_i·l_j, 0, 1)`.
    Clamped,
    /// `y = clamp(l_i·l_j / (‖l_i‖‖l_j‖), 0, 1)` (0 when a vector is zero). The default:
    /// bounded, 1 for equal label vectors whatever their number of entries, and since the
    /// per-pair loss `y d² + (1−y) h(d)` is minimised at `d = (1−y)·M` (paper hinge), a
    /// partial match (e.g. "Lateral" vs "Lateral + Toe Flexion", y = 1/√2) asks for a
    /// distance between equal (0) and different (M).
    #[default]
    Cosine,
}

/// What the margin is applied to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hinge {
    /// `max(M − d, 0)²` (the paper; the default).
    #[default]
    Distance,
    /// `max(M − d², 0)²` (the official code, whose docstring says the paper's form).
    SquaredDistance,
}

/// Options of [`contrastive`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContrastiveOptions {
    /// How `y` is formed from the label vectors.
    pub similarity: Similarity,
    /// The hinge of the dissimilar term.
    pub hinge: Hinge,
}

impl ContrastiveOptions {
    /// The paper's text: `y = l_i·l_j`, hinge on `d`.
    pub fn paper() -> Self {
        ContrastiveOptions { similarity: Similarity::Dot, hinge: Hinge::Distance }
    }

    /// The official code: `y = l_i·l_j`, hinge on `d²`.
    pub fn official() -> Self {
        ContrastiveOptions { similarity: Similarity::Dot, hinge: Hinge::SquaredDistance }
    }

    /// The similarity `y` of two label vectors under these options.
    pub fn similarity(&self, a: &[f32], b: &[f32]) -> f64 {
        let dot: f64 = a.iter().zip(b).map(|(&x, &y)| x as f64 * y as f64).sum();
        match self.similarity {
            Similarity::Dot => dot,
            Similarity::Clamped => dot.clamp(0.0, 1.0),
            Similarity::Cosine => {
                let na = a.iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt();
                let nb = b.iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt();
                if na > 0.0 && nb > 0.0 {
                    (dot / (na * nb)).clamp(0.0, 1.0)
                } else {
                    0.0
                }
            }
        }
    }
}

/// The contrastive loss over `pairs` of rows of `codes` `[B, C]` (F32 or F64) with one
/// label vector per row: the mean over pairs of `y·d² + (1−y)·h`, `d = ‖z_i − z_j‖`,
/// `h = max(M − d, 0)²` or `max(M − d², 0)²` ([`Hinge`]), `y` per [`Similarity`].
/// `d` is `√max(d², 1e-24)`, so the gradient is finite (0) where `z_i = z_j`. Fails for no
/// pairs (a batch of one scan has none: the official code's loss silently never ran),
/// out-of-range pairs, label vectors of different lengths or a count other than `B`.
pub fn contrastive(
    codes: &Tensor,
    labels: &[Vec<f32>],
    pairs: &[(usize, usize)],
    margin: f64,
    options: &ContrastiveOptions,
) -> Result<Tensor> {
    check_float(codes, "the pose codes")?;
    let b = match codes.dims() {
        [b, _] => *b,
        d => {
            return Err(Error::invalid_argument(format!(
                "the pose codes have shape {d:?}, not [batch, code length]"
            )))
        }
    };
    if labels.len() != b {
        return Err(Error::invalid_argument(format!("{} label vectors for {b} pose codes", labels.len()))
            .with_fix("pass one label vector per row of codes"));
    }
    if let Some(l) = labels.iter().find(|l| l.len() != labels[0].len()) {
        return Err(Error::invalid_argument(format!(
            "label vectors of lengths {} and {}",
            labels[0].len(),
            l.len()
        )));
    }
    if pairs.is_empty() {
        return Err(Error::invalid_argument("the contrastive loss got no pairs of codes")
            .with_fix("use a batch of at least two scans (contrastive_pairs makes the pairs)"));
    }
    if let Some(&(i, j)) = pairs.iter().find(|&&(i, j)| i >= b || j >= b) {
        return Err(Error::invalid_argument(format!("pair ({i}, {j}) is out of range for {b} codes")));
    }
    if !(margin >= 0.0) {
        return Err(Error::invalid_argument(format!("contrastive margin {margin} is not ≥ 0")));
    }
    let y: Vec<f64> = pairs.iter().map(|&(i, j)| options.similarity(&labels[i], &labels[j])).collect();
    let one_minus_y: Vec<f64> = y.iter().map(|y| 1.0 - y).collect();
    let ii: Vec<u32> = pairs.iter().map(|p| p.0 as u32).collect();
    let jj: Vec<u32> = pairs.iter().map(|p| p.1 as u32).collect();
    let (ii, jj) = (indices(&ii, codes)?, indices(&jj, codes)?);
    let (y, one_minus_y) = (vector(&y, codes)?, vector(&one_minus_y, codes)?);
    (|| {
        let d2 = (codes.index_select(&ii, 0)? - codes.index_select(&jj, 0)?)?.sqr()?.sum(D::Minus1)?;
        let inside = match options.hinge {
            Hinge::Distance => safe_sqrt(&d2)?.affine(-1.0, margin)?,
            Hinge::SquaredDistance => d2.affine(-1.0, margin)?,
        };
        let hinge = inside.relu()?.sqr()?;
        ((y * d2)? + (one_minus_y * hinge)?)?.mean_all()
    })()
    .map_err(Error::from)
}

/// All unordered pairs `i < j` of `0..b`, shuffled with `rng` and truncated to `max_pairs`.
pub fn contrastive_pairs(b: usize, max_pairs: usize, rng: &mut rand::rngs::StdRng) -> Vec<(usize, usize)> {
    let mut pairs: Vec<(usize, usize)> = (0..b).flat_map(|i| (i + 1..b).map(move |j| (i, j))).collect();
    pairs.shuffle(rng);
    pairs.truncate(max_pairs);
    pairs
}
