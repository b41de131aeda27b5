//! The training losses of FIND (paper §3.4), as candle tensor code with autodiff.
//!
//! Every loss takes candle tensors (F32 or F64, any device candle supports; the
//! nearest-neighbour searches and the Laplacian weights are computed on the CPU from the
//! tensors' values) and returns a scalar tensor whose [`Tensor::backward`] reaches the
//! inputs. `docs/find-train-losses.md` gives each formula, its units and the official
//! code's variants in one page.
//!
//! - [`chamfer`]: symmetric chamfer between point clouds, squared (official, m²) or plain
//!   (m) distances, on points drawn with [`crate::mesh::draw_surface_samples`] and placed
//!   differentiably with [`sample_points`].
//! - [`Smoothness`]: the Laplacian term (cotangent weights as PyTorch3D's `"cot"` method,
//!   or uniform weights) and the mean squared edge length.
//! - [`sample_texture`] and [`texture`]: ground-truth colours read through the UVs at
//!   surface samples, and the masked mean squared colour error.
//! - [`contrastive`] and [`contrastive_pairs`]: the contrastive loss on pose codes.
//! - [`LossWeights`]: the weights λ with the paper's defaults, for the training config.

mod chamfer;
mod contrastive;
mod sample;
mod smooth;
mod texture;

pub use chamfer::{chamfer, chamfer_partial, chamfer_trimmed, ChamferDistance};
pub use contrastive::{contrastive, contrastive_pairs, ContrastiveOptions, Hinge, Similarity};
pub use sample::sample_points;
pub use smooth::{LaplacianWeights, Smoothness, HERON_CLAMP};
pub use texture::{
    bilinear, sample_texture, sample_texture_with, texture, texture_with, TextureReduction, TextureSamples,
    TextureSampling,
};

use crate::error::{Error, Result};
use candle_core::{DType, Tensor};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// The weights of the training loss
/// `λ_chamf·L_chamf + λ_smooth·(λ_lap·L_lap + λ_edge·L_edge) + λ_tex·L_tex + λ_contr·L_contr`.
///
/// Defaults: the paper's λ_chamf = 1e4, λ_smooth = 1e3, λ_tex = 1; inside the smoothness
/// term the official code's λ_lap = 0.1 and λ_edge = 10; λ_contr = 1, the official code's
/// `--weight_cont_pose` default (the paper gives no value). Missing fields in JSON take
/// these defaults; unknown fields are an error (a misspelt weight must not pass silently).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LossWeights {
    /// λ_chamf, on [`chamfer`].
    pub chamfer: f64,
    /// λ_smooth, on the whole smoothness term.
    pub smooth: f64,
    /// λ_lap, on [`Smoothness::laplacian`] inside the smoothness term.
    pub laplacian: f64,
    /// λ_edge, on [`Smoothness::edge_length`] inside the smoothness term.
    pub edge: f64,
    /// λ_tex, on [`texture`].
    pub texture: f64,
    /// λ_contr, on [`contrastive`] (only used with pose supervision).
    pub contrastive: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights { chamfer: 1e4, smooth: 1e3, laplacian: 0.1, edge: 10.0, texture: 1.0, contrastive: 1.0 }
    }
}

impl LossWeights {
    /// Fails unless every weight is finite and non-negative.
    pub fn check(&self) -> Result<()> {
        let all = [
            ("chamfer", self.chamfer),
            ("smooth", self.smooth),
            ("laplacian", self.laplacian),
            ("edge", self.edge),
            ("texture", self.texture),
            ("contrastive", self.contrastive),
        ];
        for (name, w) in all {
            if !(w >= 0.0) || !w.is_finite() {
                return Err(Error::invalid_argument(format!(
                    "loss weight {name} = {w} is not a finite number ≥ 0"
                ))
                .with_fix("give every loss weight as a number ≥ 0"));
            }
        }
        Ok(())
    }
}

/// Squared norms below this are treated as zero by [`safe_sqrt`] (a distance of 1e-12).
const SQRT_FLOOR: f64 = 1e-24;

/// `√x` with a finite gradient everywhere: `√max(x, 1e-24)`, whose gradient is 0 where
/// `x < 1e-24` (the subgradient 0 of a norm at the origin) and `1/(2√x)` elsewhere.
pub(crate) fn safe_sqrt(x: &Tensor) -> candle_core::Result<Tensor> {
    x.maximum(SQRT_FLOOR)?.sqrt()
}

/// The squared norms `[n]` of the rows of an `[n, 3]` tensor, as three column additions
/// (candle's CPU `sum` over a last dimension of 3 is ~20× slower).
pub(crate) fn row_norm2(x: &Tensor) -> candle_core::Result<Tensor> {
    let s = x.sqr()?;
    ((s.narrow(1, 0, 1)? + s.narrow(1, 1, 1)?)? + s.narrow(1, 2, 1)?)?.squeeze(1)
}

/// An `[n, 3]` tensor of `points` in `dtype` on `device` (no gradient).
pub fn points_tensor(points: &[Vec3], dtype: DType, device: &candle_core::Device) -> Result<Tensor> {
    let flat: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
    Tensor::from_slice(&flat, (points.len(), 3), device).and_then(|t| t.to_dtype(dtype)).map_err(Error::from)
}

/// Checks that `t` is an `[n, 3]` floating-point tensor and returns `n`.
pub(crate) fn check_points(t: &Tensor, what: &str) -> Result<usize> {
    check_float(t, what)?;
    match t.dims() {
        [n, 3] => Ok(*n),
        d => Err(Error::invalid_argument(format!("{what} has shape {d:?}, not [n, 3]"))
            .with_fix(format!("pass {what} as an [n, 3] tensor of points"))),
    }
}

/// Checks that `t` is F32 or F64.
pub(crate) fn check_float(t: &Tensor, what: &str) -> Result<()> {
    match t.dtype() {
        DType::F32 | DType::F64 => Ok(()),
        d => Err(Error::invalid_argument(format!("{what} has dtype {d:?}; the losses take F32 or F64"))
            .with_fix(format!("convert {what} with to_dtype(DType::F32)"))),
    }
}

/// The values of an `[n, 3]` tensor as points (f32), without gradient.
pub(crate) fn points_of(t: &Tensor) -> Result<Vec<Vec3>> {
    let v: Vec<f32> =
        t.detach().to_dtype(DType::F32).and_then(|t| t.flatten_all()).and_then(|t| t.to_vec1())?;
    Ok(v.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
}

/// The values of an `[n, 3]` tensor as f64 triples, without gradient.
pub(crate) fn values_f64(t: &Tensor) -> Result<Vec<[f64; 3]>> {
    let v: Vec<f64> =
        t.detach().to_dtype(DType::F64).and_then(|t| t.flatten_all()).and_then(|t| t.to_vec1())?;
    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// A 1-D tensor of `values` in `dtype` on `like`'s device.
pub(crate) fn vector(values: &[f64], like: &Tensor) -> Result<Tensor> {
    Tensor::from_slice(values, values.len(), like.device())
        .and_then(|t| t.to_dtype(like.dtype()))
        .map_err(Error::from)
}

/// A 1-D u32 index tensor on `like`'s device.
pub(crate) fn indices(values: &[u32], like: &Tensor) -> Result<Tensor> {
    Tensor::from_slice(values, values.len(), like.device()).map_err(Error::from)
}

#[cfg(test)]
mod tests;
