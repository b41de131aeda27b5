//! The label-free feature network: a small convolutional autoencoder trained on renders of
//! the model (`../shared/reference/render-parts.md` §4.3), with an optional second output
//! that regresses each pixel's point on the template (the renderer knows it for free).
//!
//! Input: 4 channels at `size`² — RGB multiplied by the mask (background 0) and the mask.
//! Encoder: three 3×3 stride-2 convolutions `4 → w → 2w → 4w` (to `size/8`); decoder: three
//! nearest-neighbour 2× upsamplings, each followed by a 3×3 convolution `4w → 2w → w → w/2`,
//! and a 1×1 output convolution to 3 RGB + 3 template-coordinate channels. Leaky ReLU (0.1)
//! after every hidden layer. Training masks out random `size/8` cells of the input's colour
//! (a masked autoencoder: the net cannot copy its input) and jitters brightness.
//!
//! Features are a hypercolumn: the encoder's last map and the three decoder maps, each
//! resized bilinearly to `size`² (`7.5w` channels), then standardised and projected onto
//! their principal directions ([`Projection`]).
//!
//! Weights are drawn from a seeded `StdRng` (candle's CPU generator cannot be seeded) with
//! PyTorch's default bound `1/√fan_in`; batches and masks come from the same kind of seeded
//! draws, so a seed gives the same network on every run on one machine.

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var, D};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::error::{Error, Result};

/// Layer names in order, with (in, out, kernel) given the width `w`.
fn layers(w: usize) -> [(&'static str, usize, usize, usize); 7] {
    [
        ("e1", 4, w, 3),
        ("e2", w, 2 * w, 3),
        ("e3", 2 * w, 4 * w, 3),
        ("d1", 4 * w, 2 * w, 3),
        ("d2", 2 * w, w, 3),
        ("d3", w, w / 2, 3),
        ("out", w / 2, 6, 1),
    ]
}

/// Channels of the hypercolumn for width `w`: the four hidden maps and the 3 predicted
/// template coordinates.
pub fn hypercolumn_channels(w: usize) -> usize {
    hypercolumn_groups(w).iter().sum()
}

/// Channels of each group of the hypercolumn (e3, d1, d2, d3, coordinates).
pub fn hypercolumn_groups(w: usize) -> [usize; 5] {
    [4 * w, 2 * w, w, w / 2, 3]
}

/// The convolutional network and its weights.
#[derive(Debug)]
pub struct FeatureNet {
    /// Input and label resolution (square).
    pub size: usize,
    /// Base width `w`.
    pub width: usize,
    weights: Vec<(String, Var)>,
}

/// One batch of network inputs with their targets, as tensors.
pub struct Batch {
    /// (B, 4, S, S): RGB·mask and mask.
    pub input: Tensor,
    /// (B, 3, S, S): the RGB to reconstruct.
    pub rgb: Tensor,
    /// (B, 3, S, S): template coordinates in [0, 1].
    pub coords: Tensor,
    /// (B, 1, S, S): the mask.
    pub mask: Tensor,
}

/// The training options of the network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainOptions {
    /// Optimiser steps.
    pub steps: usize,
    /// Images per step.
    pub batch: usize,
    /// Adam's rate.
    pub lr: f64,
    /// Weight of the template-coordinate output (0: the autoencoder alone).
    pub weight_coords: f64,
    /// Probability that a `size/8` cell of the input's colour is masked out.
    pub mask_ratio: f64,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions { steps: 2000, batch: 16, lr: 2e-3, weight_coords: 5.0, mask_ratio: 0.3 }
    }
}

fn leaky(x: &Tensor) -> Result<Tensor> {
    Ok(candle_nn::ops::leaky_relu(x, 0.1)?)
}

/// A bilinear resize of (B, C, h, w) maps to (B, C, s, s) by two interpolation matrices
/// (align_corners = false, as PyTorch's `interpolate`); differentiable.
pub fn resize_bilinear(x: &Tensor, s: usize) -> Result<Tensor> {
    let (_, _, h, w) = x.dims4()?;
    let matrix = |n: usize| -> Result<Tensor> {
        let mut m = vec![0f32; s * n];
        for i in 0..s {
            let c = ((i as f64 + 0.5) * n as f64 / s as f64 - 0.5).clamp(0.0, (n - 1) as f64);
            let k = (c.floor() as usize).min(n - 1);
            let f = c - k as f64;
            m[i * n + k] += (1.0 - f) as f32;
            if k + 1 < n {
                m[i * n + k + 1] += f as f32;
            }
        }
        Ok(Tensor::from_vec(m, (s, n), x.device())?.to_dtype(x.dtype())?)
    };
    if h == s && w == s {
        return Ok(x.clone());
    }
    let uy = matrix(h)?;
    let ux = matrix(w)?;
    let t = x.broadcast_matmul(&ux.t()?)?; // (B, C, h, s)
    Ok(uy.broadcast_matmul(&t)?) // (B, C, s, s)
}

impl FeatureNet {
    /// A new network of resolution `size` (a multiple of 8) and width `w` (even), its
    /// weights drawn from `seed`.
    pub fn new(size: usize, width: usize, seed: u64) -> Result<FeatureNet> {
        if size < 16 || !size.is_multiple_of(8) || width < 2 || !width.is_multiple_of(2) {
            return Err(Error::invalid_argument(format!(
                "a feature network needs a size that is a multiple of 8 (at least 16) and an even width; got {size} and {width}"
            )));
        }
        let mut rng = StdRng::seed_from_u64(seed);
        let mut weights = Vec::new();
        for (name, cin, cout, k) in layers(width) {
            let fan_in = cin * k * k;
            let bound = 1.0 / (fan_in as f32).sqrt();
            let w: Vec<f32> = (0..cout * fan_in).map(|_| rng.random_range(-bound..bound)).collect();
            let b: Vec<f32> = (0..cout).map(|_| rng.random_range(-bound..bound)).collect();
            weights.push((
                format!("{name}.weight"),
                Var::from_tensor(&Tensor::from_vec(w, (cout, cin, k, k), &Device::Cpu)?)?,
            ));
            weights
                .push((format!("{name}.bias"), Var::from_tensor(&Tensor::from_vec(b, cout, &Device::Cpu)?)?));
        }
        Ok(FeatureNet { size, width, weights })
    }

    /// The network from tensors named as [`FeatureNet::tensors`] writes them.
    pub fn from_tensors(size: usize, width: usize, t: &HashMap<String, Tensor>) -> Result<FeatureNet> {
        let mut weights = Vec::new();
        for (name, cin, cout, k) in layers(width) {
            for (suffix, shape) in [("weight", vec![cout, cin, k, k]), ("bias", vec![cout])] {
                let key = format!("{name}.{suffix}");
                let v = t
                    .get(&key)
                    .ok_or_else(|| Error::invalid_data(format!("the weights have no tensor {key}")))?;
                if v.dims() != shape.as_slice() {
                    return Err(Error::invalid_data(format!(
                        "tensor {key} has shape {:?}; a width-{width} network needs {:?}",
                        v.dims(),
                        shape
                    )));
                }
                weights.push((key, Var::from_tensor(&v.to_dtype(DType::F32)?)?));
            }
        }
        Ok(FeatureNet { size, width, weights })
    }

    /// The weights by name.
    pub fn tensors(&self) -> HashMap<String, Tensor> {
        self.weights.iter().map(|(n, v)| (n.clone(), v.as_tensor().clone())).collect()
    }

    fn w(&self, layer: usize) -> (&Tensor, &Tensor) {
        (self.weights[2 * layer].1.as_tensor(), self.weights[2 * layer + 1].1.as_tensor())
    }

    fn conv(&self, x: &Tensor, layer: usize, stride: usize) -> Result<Tensor> {
        let (w, b) = self.w(layer);
        let k = w.dims()[2];
        let y = x.conv2d(w, k / 2, stride, 1, 1)?;
        Ok(y.broadcast_add(&b.reshape((1, b.dims()[0], 1, 1))?)?)
    }

    /// The hidden maps (e3, d1, d2, d3) and the 6-channel output of a (B, 4, S, S) input.
    fn maps(&self, x: &Tensor) -> Result<([Tensor; 4], Tensor)> {
        let e1 = leaky(&self.conv(x, 0, 2)?)?;
        let e2 = leaky(&self.conv(&e1, 1, 2)?)?;
        let e3 = leaky(&self.conv(&e2, 2, 2)?)?;
        let up = |t: &Tensor| -> Result<Tensor> {
            let (_, _, h, w) = t.dims4()?;
            Ok(t.upsample_nearest2d(2 * h, 2 * w)?)
        };
        let d1 = leaky(&self.conv(&up(&e3)?, 3, 1)?)?;
        let d2 = leaky(&self.conv(&up(&d1)?, 4, 1)?)?;
        let d3 = leaky(&self.conv(&up(&d2)?, 5, 1)?)?;
        let out = self.conv(&d3, 6, 1)?;
        Ok(([e3, d1, d2, d3], out))
    }

    /// The hypercolumn of a (B, 4, S, S) input: (B, 7.5w + 3, S, S) — the hidden maps
    /// resized to S and the predicted template coordinates.
    pub fn hypercolumn(&self, x: &Tensor) -> Result<Tensor> {
        let (maps, out) = self.maps(x)?;
        let s = x.dims4()?.2;
        let mut up: Vec<Tensor> = maps.iter().map(|m| resize_bilinear(m, s)).collect::<Result<_>>()?;
        up.push(candle_nn::ops::sigmoid(&out.narrow(1, 3, 3)?)?);
        Ok(Tensor::cat(&up, 1)?)
    }

    /// The training loss of a batch: masked MSE of the RGB reconstruction plus
    /// `weight_coords` × masked MSE of the template coordinates.
    pub fn loss(&self, b: &Batch, weight_coords: f64) -> Result<(Tensor, f64, f64)> {
        let (_, out) = self.maps(&b.input)?;
        let rgb = out.narrow(1, 0, 3)?;
        let coords = candle_nn::ops::sigmoid(&out.narrow(1, 3, 3)?)?;
        let fg = (b.mask.sum_all()?.to_scalar::<f32>()? as f64 * 3.0).max(1.0);
        let e_rgb = ((rgb - &b.rgb)?.sqr()?.broadcast_mul(&b.mask)?.sum_all()? / fg)?;
        let e_co = ((coords - &b.coords)?.sqr()?.broadcast_mul(&b.mask)?.sum_all()? / fg)?;
        let (a, c) = (e_rgb.to_scalar::<f32>()? as f64, e_co.to_scalar::<f32>()? as f64);
        let total = (e_rgb + (e_co * weight_coords)?)?;
        Ok((total, a, c))
    }

    /// The variables, for an optimiser.
    pub fn vars(&self) -> Vec<Var> {
        self.weights.iter().map(|(_, v)| v.clone()).collect()
    }
}

/// Seeded masking and brightness jitter of a batch's input colour: each `cell`² block of a
/// picture loses its colour (kept in the mask channel) with probability `ratio`.
pub fn corrupt(rgb: &mut [f32], mask: &[f32], size: usize, ratio: f64, rng: &mut StdRng) {
    let n = rgb.len() / (3 * size * size);
    let cell = size / 8;
    for k in 0..n {
        let gain: f32 = rng.random_range(0.8..1.2);
        let drop: Vec<bool> = (0..64).map(|_| rng.random_bool(ratio)).collect();
        for y in 0..size {
            for x in 0..size {
                let d = drop[(y / cell) * 8 + x / cell];
                let p = k * size * size + y * size + x;
                for c in 0..3 {
                    let v = &mut rgb[(k * 3 + c) * size * size + y * size + x];
                    *v = if d { 0.0 } else { (*v * gain).min(1.0) * mask[p] };
                }
            }
        }
    }
}

/// Per-pixel features after [`FeatureNet::hypercolumn`]: standardised per channel, each
/// channel then divided by √(channels of its group / the group's weight) so that every
/// group (each hidden map, the coordinates) carries the variance its weight gives it —
/// else the encoder's 4w coarse channels outweigh the rest — and projected onto the
/// leading principal directions of the training pixels' features.
#[derive(Debug, Clone)]
pub struct Projection {
    /// Mean per hypercolumn channel.
    pub mean: Vec<f32>,
    /// Standard deviation per hypercolumn channel (floored) times √(its group's channels).
    pub scale: Vec<f32>,
    /// Rows: unit principal directions (of the standardised features), by decreasing variance.
    pub components: Vec<Vec<f32>>,
}

impl Projection {
    /// The projection of `samples` (rows of `dim` values in `groups` of channels, summing to
    /// `dim`), each group's total variance set to its entry of `weights` (> 0), keeping
    /// `keep` directions.
    pub fn fit(samples: &[f32], dim: usize, groups: &[usize], weights: &[f64], keep: usize) -> Projection {
        assert_eq!(groups.iter().sum::<usize>(), dim, "the groups cover the channels");
        assert!(weights.len() == groups.len() && weights.iter().all(|w| *w > 0.0), "a weight > 0 per group");
        let n = samples.len() / dim;
        let mut mean = vec![0f64; dim];
        for r in samples.chunks_exact(dim) {
            for (m, v) in mean.iter_mut().zip(r) {
                *m += *v as f64;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0f64; dim];
        for r in samples.chunks_exact(dim) {
            for ((s, v), m) in var.iter_mut().zip(r).zip(&mean) {
                *s += (*v as f64 - m).powi(2);
            }
        }
        let weight: Vec<f64> = groups
            .iter()
            .zip(weights)
            .flat_map(|(&g, &w)| std::iter::repeat_n((g as f64 / w).sqrt(), g))
            .collect();
        let scale: Vec<f64> =
            var.iter().zip(&weight).map(|(s, w)| (s / n as f64).sqrt().max(1e-6) * w).collect();
        let mut cov = vec![0f64; dim * dim];
        let z: Vec<f64> = samples
            .chunks_exact(dim)
            .flat_map(|r| r.iter().zip(&mean).zip(&scale).map(|((v, m), s)| (*v as f64 - m) / s))
            .collect();
        for r in z.chunks_exact(dim) {
            for i in 0..dim {
                let ri = r[i];
                for j in i..dim {
                    cov[i * dim + j] += ri * r[j];
                }
            }
        }
        for i in 0..dim {
            for j in 0..i {
                cov[i * dim + j] = cov[j * dim + i];
            }
        }
        let (values, vectors) = crate::geometry::eigen::symmetric_eigen_n(&cov, dim);
        let mut order: Vec<usize> = (0..dim).collect();
        order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
        let components = order
            .iter()
            .take(keep.min(dim))
            .map(|&k| (0..dim).map(|i| vectors[i * dim + k] as f32).collect())
            .collect();
        Projection {
            mean: mean.iter().map(|&m| m as f32).collect(),
            scale: scale.iter().map(|&s| s as f32).collect(),
            components,
        }
    }

    /// Projected features (rows of `keep`) of hypercolumn rows.
    pub fn apply(&self, rows: &[f32]) -> Vec<f32> {
        let dim = self.mean.len();
        let mut out = Vec::with_capacity(rows.len() / dim * self.components.len());
        let mut z = vec![0f32; dim];
        for r in rows.chunks_exact(dim) {
            for i in 0..dim {
                z[i] = (r[i] - self.mean[i]) / self.scale[i];
            }
            for c in &self.components {
                out.push(c.iter().zip(&z).map(|(a, b)| a * b).sum());
            }
        }
        out
    }

    /// The projection as tensors: (dims) mean and scale, (keep, dims) components.
    pub fn tensors(&self) -> Result<HashMap<String, Tensor>> {
        let d = self.mean.len();
        let k = self.components.len();
        let mut t = HashMap::new();
        t.insert("projection.mean".into(), Tensor::from_vec(self.mean.clone(), d, &Device::Cpu)?);
        t.insert("projection.scale".into(), Tensor::from_vec(self.scale.clone(), d, &Device::Cpu)?);
        t.insert(
            "projection.components".into(),
            Tensor::from_vec(self.components.concat(), (k, d), &Device::Cpu)?,
        );
        Ok(t)
    }

    /// The projection from [`Projection::tensors`]'s names, checked against `dim` channels.
    pub fn from_tensors(t: &HashMap<String, Tensor>, dim: usize) -> Result<Projection> {
        let get = |k: &str| -> Result<Tensor> {
            t.get(k).cloned().ok_or_else(|| Error::invalid_data(format!("the weights have no tensor {k}")))
        };
        let mean = get("projection.mean")?.to_dtype(DType::F32)?.to_vec1::<f32>()?;
        let scale = get("projection.scale")?.to_dtype(DType::F32)?.to_vec1::<f32>()?;
        let comp = get("projection.components")?.to_dtype(DType::F32)?;
        let c2 = comp.to_vec2::<f32>()?;
        if mean.len() != dim || scale.len() != dim || c2.iter().any(|r| r.len() != dim) {
            return Err(Error::invalid_data(format!(
                "the projection is for {} channels; the network's hypercolumn has {dim}",
                mean.len()
            )));
        }
        Ok(Projection { mean, scale, components: c2 })
    }

    /// Projected features as a tensor op on (N, dims) rows: (N, keep), differentiable.
    pub fn apply_tensor(&self, rows: &Tensor) -> Result<Tensor> {
        let d = self.mean.len();
        let mean = Tensor::from_vec(self.mean.clone(), (1, d), rows.device())?;
        let scale = Tensor::from_vec(self.scale.clone(), (1, d), rows.device())?;
        let comp = Tensor::from_vec(self.components.concat(), (self.components.len(), d), rows.device())?;
        let z = rows.broadcast_sub(&mean)?.broadcast_div(&scale)?;
        Ok(z.matmul(&comp.t()?)?)
    }
}

/// (B, C, H, W) maps as (B·H·W, C) rows.
pub fn pixel_rows(maps: &Tensor) -> Result<Tensor> {
    let (b, c, h, w) = maps.dims4()?;
    Ok(maps.permute((0, 2, 3, 1))?.reshape((b * h * w, c))?)
}

/// The softmax over the last axis of a 2-D tensor's rows, as `Vec<Vec<f32>>`-free flat rows.
pub fn softmax_rows(logits: &Tensor) -> Result<Vec<f32>> {
    Ok(candle_nn::ops::softmax(logits, D::Minus1)?.flatten_all()?.to_vec1::<f32>()?)
}
