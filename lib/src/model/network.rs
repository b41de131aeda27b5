//! The FIND network as a candle module.
//!
//! ```text
//! x [N,3] ──γ──► trunk (trunk_layers × Linear+act) ──► g [N,width]
//! [g, shape, pose] ──► head_layers × (Linear+act) ──► Linear→3 ──► displacement_scale·tanh  = displacement [N,3]
//! [g, texture]     ──► head_layers × (Linear+act) ──► Linear→3 ──► 0.5·(1 + tanh)           = colour [N,3]
//! ```
//!
//! Codes are one vector each (`[C]`, broadcast to every point) or one per point (`[N,C]`).
//!
//! The trunk and each head (its Linear→3 with its tanh included) are one
//! [`linear_chain`] node each on the CPU (fused layers, a
//! hand-written backward); one-vector codes are folded
//! into the first head layer's bias rather than concatenated to every point; a fixed
//! template's encoding can be computed once ([`Network::encode`], then
//! [`Network::forward_encoded`]). docs/find-model.md has the details and the tests.
//!
//! Weight names in the safetensors file (every `weight` is `[out, in]`, as in PyTorch, so
//! a layer computes x·Wᵀ + b):
//!
//! | name | shape |
//! |---|---|
//! | `encoding.b` (Gaussian Fourier features only) | `[3, M]` |
//! | `trunk.{i}.weight`, `trunk.{i}.bias`, i = 0 … trunk_layers−1 | `[width, in]`, `[width]` |
//! | `displacement.{i}.weight`, `.bias`, i = 0 … head_layers (the last is the output layer) | `[…, width + shape + pose]` … `[3, width]` |
//! | `colour.{i}.weight`, `.bias`, i = 0 … head_layers | `[…, width + texture]` … `[3, width]` |
//!
//! The official demo network maps onto these as `base.{2i}` → `trunk.{i}`, `mlp_disp.{2i}` →
//! `displacement.{i}`, `mlp_col.{2i}` → `colour.{i}` and its Constant `B` → `encoding.b`
//! (`scripts/onnx_to_safetensors.py`).

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::{Linear, VarBuilder};
use glam::Vec3;

use super::chain::{linear_chain, prepared_chain, ChainLayer};
use super::config::{Activation, Encoding, ModelConfig};
use super::ops::Act;
use crate::error::{Error, Result};

/// What the network gives for a batch of points.
#[derive(Debug, Clone)]
pub struct Output {
    /// Displacements `[N,3]`, metres, each component within ±`displacement_scale`.
    pub displacement: Tensor,
    /// Colours `[N,3]`, RGB in `[0, 1]`.
    pub colour: Tensor,
}

/// One of the network's two heads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Head {
    /// The displacement head (shape and pose codes).
    Displacement,
    /// The colour head (texture code).
    Colour,
}

/// Trunk features prepared for one head ([`Network::prepare`]): its first layer's product
/// `g·W_gᵀ`, computed once for points whose head runs at many codes.
#[derive(Debug, Clone)]
pub struct Prepared {
    head: Head,
    pre: Tensor,
}

impl Prepared {
    /// The prepared rows at `rows` (indices `[M]`, u32), in that order: a step's draw from
    /// a prepared pool.
    pub fn rows(&self, rows: &Tensor) -> Result<Prepared> {
        Ok(Prepared { head: self.head, pre: self.pre.index_select(rows, 0)? })
    }

    /// The number of points prepared.
    pub fn len(&self) -> usize {
        self.pre.dim(0).unwrap_or(0)
    }

    /// Whether no point is prepared.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The FIND network: encoding, trunk and the two heads.
#[derive(Debug, Clone)]
pub struct Network {
    config: ModelConfig,
    /// The encoding's 3×M matrix (without the 2π), or `None` for no encoding.
    b: Option<Tensor>,
    trunk: Vec<Linear>,
    displacement: Vec<Linear>,
    colour: Vec<Linear>,
}

/// The paper's positional-encoding matrix B (3 × 3N, row-major): column 3(k−1)+j is k·e_j.
pub fn positional_matrix(frequencies: usize) -> Vec<f32> {
    let m = 3 * frequencies;
    let mut b = vec![0.0f32; 3 * m];
    for k in 1..=frequencies {
        for j in 0..3 {
            b[j * m + 3 * (k - 1) + j] = k as f32;
        }
    }
    b
}

fn layer(vb: &VarBuilder, name: &str, i: usize, inp: usize, out: usize) -> candle_core::Result<Linear> {
    candle_nn::linear(inp, out, vb.pp(name).pp(i.to_string()))
}

/// A layer and its activation as a link of a [`linear_chain`].
fn chain_layer(l: &Linear, act: Act) -> ChainLayer<'_> {
    ChainLayer { weight: l.weight(), bias: l.bias().expect("every layer has a bias"), act }
}

impl Network {
    /// Builds the network from `vb` (a `VarMap` for training, or loaded tensors), taking
    /// every weight under the names in the module doc.
    pub fn new(config: &ModelConfig, vb: VarBuilder) -> Result<Self> {
        config.validate()?;
        let c = config;
        let b = match c.encoding {
            Encoding::Positional { frequencies, .. } => Some(
                Tensor::from_vec(positional_matrix(frequencies), (3, 3 * frequencies), vb.device())
                    .and_then(|t| t.to_dtype(vb.dtype()))?,
            ),
            Encoding::GaussianFourier { features, .. } => Some(vb.pp("encoding").get((3, features), "b")?),
            Encoding::None => None,
        };
        let mut trunk = Vec::new();
        let mut inp = c.encoding.output_dim();
        for i in 0..c.trunk_layers {
            trunk.push(layer(&vb, "trunk", i, inp, c.width)?);
            inp = c.width;
        }
        let head = |name: &str, first: usize| -> Result<Vec<Linear>> {
            let mut layers = Vec::new();
            let mut inp = first;
            for i in 0..c.head_layers {
                layers.push(layer(&vb, name, i, inp, c.width)?);
                inp = c.width;
            }
            layers.push(layer(&vb, name, c.head_layers, inp, 3)?);
            Ok(layers)
        };
        let displacement = head("displacement", c.displacement_input())?;
        let colour = head("colour", c.colour_input())?;
        Ok(Network { config: c.clone(), b, trunk, displacement, colour })
    }

    /// Loads f32 weights from a safetensors file onto `device`.
    pub fn load(config: &ModelConfig, path: &Path, device: &Device) -> Result<Self> {
        let tensors: HashMap<String, Tensor> = candle_core::safetensors::load(path, device).map_err(|e| {
            Error::from(e)
                .with_path(path)
                .with_fix("give a safetensors file written by scripts/onnx_to_safetensors.py or find-train")
        })?;
        Self::from_tensors(config, tensors, device).map_err(|e| e.with_path(path))
    }

    /// [`Network::load`] from the bytes of a safetensors file (the browser viewer, which has
    /// no file system).
    pub fn from_bytes(config: &ModelConfig, bytes: &[u8], device: &Device) -> Result<Self> {
        let tensors = candle_core::safetensors::load_buffer(bytes, device).map_err(|e| {
            Error::from(e)
                .at("weights.safetensors")
                .with_fix("give a safetensors file written by scripts/onnx_to_safetensors.py or find-train")
        })?;
        Self::from_tensors(config, tensors, device)
    }

    fn from_tensors(config: &ModelConfig, tensors: HashMap<String, Tensor>, device: &Device) -> Result<Self> {
        // Damaged weights are refused here: a NaN in a trunk weight gave a plausible foot
        // 2.5 cm off (the ReLU hides it), an infinite bias one moved 12 cm.
        let mut names: Vec<&String> = tensors.keys().collect();
        names.sort();
        for name in names {
            let values = tensors[name].flatten_all()?.to_dtype(DType::F64)?.to_vec1::<f64>()?;
            if let Some(k) = values.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid_data(format!("weight '{name}' holds {} at {k}", values[k]))
                    .with_fix("the weights are damaged: import or train the model again"));
            }
        }
        let vb = VarBuilder::from_tensors(tensors, DType::F32, device);
        Self::new(config, vb)
    }

    /// The device the weights are on.
    pub fn device(&self) -> Device {
        self.trunk[0].weight().device().clone()
    }

    /// The architecture.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The weights' element type (f32 when loaded; f64 for gradient checks).
    pub fn dtype(&self) -> DType {
        self.trunk[0].weight().dtype()
    }

    /// The fused activation of the trunk and the heads' hidden layers.
    fn act(&self) -> Act {
        match self.config.activation {
            Activation::Relu => Act::Relu,
            Activation::Tanh => Act::Tanh,
        }
    }

    /// γ(x) for points `[N,3]`: `[x, sin(2π·xB), cos(2π·xB)]` (x only if the config includes it).
    ///
    /// It depends on the points only: for a fixed template, compute it once and call
    /// [`Network::forward_encoded`].
    pub fn encode(&self, x: &Tensor) -> Result<Tensor> {
        let Some(b) = &self.b else { return Ok(x.clone()) };
        let include = match self.config.encoding {
            Encoding::Positional { include_input, .. } | Encoding::GaussianFourier { include_input, .. } => {
                include_input
            }
            Encoding::None => false,
        };
        let run = || -> candle_core::Result<Tensor> {
            let a = (x.matmul(b)? * std::f64::consts::TAU)?;
            let mut parts = Vec::with_capacity(3);
            if include {
                parts.push(x.clone());
            }
            parts.push(a.sin()?);
            parts.push(a.cos()?);
            Tensor::cat(&parts, 1)
        };
        run().map_err(Error::from)
    }

    /// The trunk feature g `[N,width]` for points `[N,3]`.
    pub fn feature(&self, points: &Tensor) -> Result<Tensor> {
        self.feature_encoded(&self.encode(points)?)
    }

    /// The trunk feature g `[N,width]` from encoded points ([`Network::encode`]).
    pub fn feature_encoded(&self, encoded: &Tensor) -> Result<Tensor> {
        let want = self.config.encoding.output_dim();
        if !matches!(*encoded.dims(), [_, w] if w == want) {
            return Err(Error::invalid_argument(format!(
                "encoded points must be [N,{want}], got {:?}",
                encoded.dims()
            )));
        }
        let act = self.act();
        let layers: Vec<ChainLayer> = self.trunk.iter().map(|l| chain_layer(l, act)).collect();
        Ok(linear_chain(encoded, &layers)?)
    }

    /// One head on g `[N,width]` and its codes (each `[C]` or `[N,C]`), up to the output tanh.
    ///
    /// With every code one vector (the usual case: one scan per evaluation) the first layer
    /// splits its weight as [W_g | W_z] and folds W_z·z into the bias once, instead of
    /// concatenating z to every point: the same values (up to rounding) for N·|z| fewer
    /// multiply-adds per output, and the same gradients for W_z and z.
    fn head(&self, layers: &[Linear], g: &Tensor, codes: &[Tensor]) -> candle_core::Result<Tensor> {
        let last = layers.len() - 1;
        let act = |i: usize| if i == last { Act::Tanh } else { self.act() };
        let first = &layers[0];
        let b0 = first.bias().expect("every layer has a bias");
        let (n, width) = g.dims2()?;
        let rest = layers[1..].iter().enumerate().map(|(i, l)| chain_layer(l, act(i + 1)));
        if codes.iter().all(|c| c.rank() == 1) {
            let w = first.weight();
            let wg = w.narrow(1, 0, width)?;
            let bias = if codes.is_empty() {
                b0.clone()
            } else {
                let z = Tensor::cat(codes, 0)?;
                let wz = w.narrow(1, width, z.dim(0)?)?;
                (b0 + wz.matmul(&z.unsqueeze(1)?)?.squeeze(1)?)?
            };
            let chain: Vec<ChainLayer> =
                std::iter::once(ChainLayer { weight: &wg, bias: &bias, act: act(0) }).chain(rest).collect();
            linear_chain(g, &chain)
        } else {
            let mut parts = vec![g.clone()];
            for c in codes {
                parts.push(match c.rank() {
                    1 => c.unsqueeze(0)?.broadcast_as((n, c.dim(0)?))?.contiguous()?,
                    _ => c.clone(),
                });
            }
            let chain: Vec<ChainLayer> = std::iter::once(chain_layer(first, act(0))).chain(rest).collect();
            linear_chain(&Tensor::cat(&parts, 1)?, &chain)
        }
    }

    /// Evaluates the network on points `[N,3]` with codes `[C]` (broadcast) or `[N,C]`. The pose
    /// code is `None` exactly when the config's `pose_code` is 0.
    pub fn forward(
        &self,
        points: &Tensor,
        shape: &Tensor,
        pose: Option<&Tensor>,
        texture: &Tensor,
    ) -> Result<Output> {
        if !matches!(*points.dims(), [_, 3]) {
            return Err(Error::invalid_argument(format!("points must be [N,3], got {:?}", points.dims())));
        }
        self.forward_encoded(&self.encode(points)?, shape, pose, texture)
    }

    /// [`Network::forward`] on points already encoded by [`Network::encode`] (`[N, encoded
    /// width]`): the encoding of a fixed template is computed once, not at every step.
    pub fn forward_encoded(
        &self,
        encoded: &Tensor,
        shape: &Tensor,
        pose: Option<&Tensor>,
        texture: &Tensor,
    ) -> Result<Output> {
        self.heads(&self.feature_encoded(encoded)?, shape, pose, texture)
    }

    /// The two heads on trunk features `g` `[N,width]` ([`Network::feature`]) and the codes:
    /// the trunk does not see the codes, so a fit with the network frozen computes `g` once
    /// for the template and runs only the heads at each step (and backward through them only).
    pub fn heads(
        &self,
        g: &Tensor,
        shape: &Tensor,
        pose: Option<&Tensor>,
        texture: &Tensor,
    ) -> Result<Output> {
        let displacement = self.displacement_head(g, shape, pose)?;
        let colour = self.colour_head(g, texture)?;
        Ok(Output { displacement, colour })
    }

    /// The colour head alone on trunk features `g` (see [`Network::heads`]): RGB in `[0, 1]`.
    pub fn colour_head(&self, g: &Tensor, texture: &Tensor) -> Result<Tensor> {
        let t_codes = [self.code(g, texture, self.config.texture_code, "texture")?];
        Ok(((self.head(&self.colour, g, &t_codes)? + 1.0)? * 0.5)?)
    }

    /// The displacement head alone on trunk features `g` (see [`Network::heads`]): what a
    /// silhouette fit needs at each step, without the colour head's cost.
    pub fn displacement_head(&self, g: &Tensor, shape: &Tensor, pose: Option<&Tensor>) -> Result<Tensor> {
        let c = &self.config;
        let mut d_codes = vec![self.code(g, shape, c.shape_code, "shape")?];
        match (pose, c.pose_code) {
            (None, 0) => {}
            (Some(p), len) if len > 0 => d_codes.push(self.code(g, p, len, "pose")?),
            (None, len) => {
                return Err(Error::invalid_argument(format!("this model needs a pose code of {len}")))
            }
            (Some(_), _) => return Err(Error::invalid_argument("this model has no pose code (T-pose only)")),
        }
        Ok((self.head(&self.displacement, g, &d_codes)? * c.displacement_scale)?)
    }

    /// A head's first-layer product `g·W_gᵀ` `[N,out₀]` on trunk features `g` `[N,width]`,
    /// made once for a fixed set of points (a fit's template, its texture pool): each step
    /// then runs the head at new codes from it ([`Network::displacement_prepared`],
    /// [`Network::colour_prepared`]) with its first layer's product left out — a third of
    /// the head's forward and backward. No gradient reaches `g` or the weights from it.
    pub fn prepare(&self, head: Head, g: &Tensor) -> Result<Prepared> {
        let width = self.config.width;
        if !matches!(*g.dims(), [_, w] if w == width) {
            return Err(Error::invalid_argument(format!(
                "trunk features must be [N,{width}], got {:?}",
                g.dims()
            )));
        }
        let first = &self.layers(head)[0];
        let wg = first.weight().narrow(1, 0, width)?.t()?.contiguous()?;
        Ok(Prepared { head, pre: g.detach().matmul(&wg)?.detach() })
    }

    fn layers(&self, head: Head) -> &[Linear] {
        match head {
            Head::Displacement => &self.displacement,
            Head::Colour => &self.colour,
        }
    }

    /// A head from its prepared first-layer product and one code vector of each kind it
    /// takes: `act(pre + b₀ + W_z·z)`, then the head's other layers as one chain.
    fn head_prepared(&self, p: &Prepared, head: Head, codes: &[(&Tensor, usize, &str)]) -> Result<Tensor> {
        if p.head != head {
            return Err(Error::invalid_argument(format!(
                "features prepared for the {:?} head were given to the {head:?} head",
                p.head
            )));
        }
        let layers = self.layers(head);
        let mut z = Vec::with_capacity(codes.len());
        for &(t, len, what) in codes {
            if !matches!(*t.dims(), [l] if l == len) {
                return Err(Error::invalid_argument(format!(
                    "the {what} code of a prepared head must be [{len}], got {:?}",
                    t.dims()
                )));
            }
            z.push(t.contiguous()?);
        }
        let width = self.config.width;
        let first = &layers[0];
        let b0 = first.bias().expect("every layer has a bias");
        let bias = if z.is_empty() {
            b0.clone()
        } else {
            let z = Tensor::cat(&z, 0)?;
            let wz = first.weight().narrow(1, width, z.dim(0)?)?;
            (b0 + wz.matmul(&z.unsqueeze(1)?)?.squeeze(1)?)?
        };
        let last = layers.len() - 1;
        let act = |i: usize| if i == last { Act::Tanh } else { self.act() };
        let chain: Vec<ChainLayer> =
            layers[1..].iter().enumerate().map(|(i, l)| chain_layer(l, act(i + 1))).collect();
        Ok(prepared_chain(&p.pre, &bias, act(0), &chain)?)
    }

    /// [`Network::displacement_head`] from features prepared for it ([`Network::prepare`]
    /// with [`Head::Displacement`]), at one shape (and pose) code vector.
    pub fn displacement_prepared(
        &self,
        p: &Prepared,
        shape: &Tensor,
        pose: Option<&Tensor>,
    ) -> Result<Tensor> {
        let c = &self.config;
        let mut codes = vec![(shape, c.shape_code, "shape")];
        match (pose, c.pose_code) {
            (None, 0) => {}
            (Some(t), len) if len > 0 => codes.push((t, len, "pose")),
            (None, len) => {
                return Err(Error::invalid_argument(format!("this model needs a pose code of {len}")))
            }
            (Some(_), _) => return Err(Error::invalid_argument("this model has no pose code (T-pose only)")),
        }
        Ok((self.head_prepared(p, Head::Displacement, &codes)? * c.displacement_scale)?)
    }

    /// [`Network::colour_head`] from features prepared for it ([`Network::prepare`] with
    /// [`Head::Colour`]), at one texture code vector: RGB in `[0, 1]`.
    pub fn colour_prepared(&self, p: &Prepared, texture: &Tensor) -> Result<Tensor> {
        let codes = [(texture, self.config.texture_code, "texture")];
        Ok(((self.head_prepared(p, Head::Colour, &codes)? + 1.0)? * 0.5)?)
    }

    /// Checks that `g` is `[N,width]` and the code `t` is `[len]` or `[N,len]`; returns it
    /// contiguous.
    fn code(&self, g: &Tensor, t: &Tensor, len: usize, what: &str) -> Result<Tensor> {
        let width = self.config.width;
        let [n, w] = *g.dims() else {
            return Err(Error::invalid_argument(format!(
                "trunk features must be [N,{width}], got {:?}",
                g.dims()
            )));
        };
        if w != width {
            return Err(Error::invalid_argument(format!(
                "trunk features must be [N,{width}], got {:?}",
                g.dims()
            )));
        }
        let ok = match *t.dims() {
            [l] => l == len,
            [m, l] => m == n && l == len,
            _ => false,
        };
        if !ok {
            return Err(Error::invalid_argument(format!(
                "the {what} code must be [{len}] or [{n},{len}], got {:?}",
                t.dims()
            )));
        }
        t.contiguous().map_err(Error::from)
    }

    /// [`Network::forward`] on plain data, on the network's device: points, one code of each
    /// kind (`pose` empty for a T-pose-only model); returns displacements and colours.
    pub fn evaluate(
        &self,
        points: &[Vec3],
        shape: &[f32],
        pose: &[f32],
        texture: &[f32],
    ) -> Result<(Vec<Vec3>, Vec<[f32; 3]>)> {
        let device = self.device();
        let flat: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
        let t = |v: Vec<f32>, shape: &[usize]| Tensor::from_vec(v, shape, &device).map_err(Error::from);
        let x = t(flat, &[points.len(), 3])?;
        let s = t(shape.to_vec(), &[shape.len()])?;
        let p = if pose.is_empty() { None } else { Some(t(pose.to_vec(), &[pose.len()])?) };
        let tx = t(texture.to_vec(), &[texture.len()])?;
        let out = self.forward(&x, &s, p.as_ref(), &tx)?;
        let rows = |t: &Tensor| t.to_vec2::<f32>().map_err(Error::from);
        let d = rows(&out.displacement)?.into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect();
        let c = rows(&out.colour)?.into_iter().map(|r| [r[0], r[1], r[2]]).collect();
        Ok((d, c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Var;
    use candle_nn::VarMap;

    #[test]
    fn positional_encoding_matches_hand_computed_values() {
        let config = ModelConfig {
            encoding: Encoding::Positional { frequencies: 2, include_input: true },
            trunk_layers: 1,
            width: 4,
            head_layers: 1,
            shape_code: 2,
            pose_code: 2,
            texture_code: 2,
            ..ModelConfig::paper()
        };
        let vm = VarMap::new();
        let net = Network::new(&config, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu)).unwrap();
        let x = Tensor::new(&[[0.1f32, -0.2, 0.05]], &Device::Cpu).unwrap();
        let got = net.encode(&x).unwrap().to_vec2::<f32>().unwrap().remove(0);
        // x, then sin(2πk·x_j) for k = 1, 2 (frequency-major), then the cosines:
        // sin(0.2π) = 0.587785, sin(−0.4π) = −0.951057, sin(0.1π) = 0.309017, …
        let want = [
            0.1, -0.2, 0.05, //
            0.587785, -0.951057, 0.309017, 0.951057, -0.587785, 0.587785, //
            0.809017, 0.309017, 0.951057, 0.309017, -0.809017, 0.809017,
        ];
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-5, "{got:?}");
        }
    }

    #[test]
    fn outputs_are_bounded_and_codes_act_where_they_should() {
        let config = ModelConfig { width: 16, ..ModelConfig::paper() };
        let vm = VarMap::new();
        let net = Network::new(&config, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu)).unwrap();
        let pts: Vec<Vec3> = (0..50).map(|i| Vec3::new(i as f32 * 0.01 - 0.25, 0.03, -0.02)).collect();
        let zero = vec![0.0f32; 100];
        let one = vec![1.0f32; 100];
        let (d0, c0) = net.evaluate(&pts, &zero, &zero, &zero).unwrap();
        let (d1, c1) = net.evaluate(&pts, &zero, &zero, &one).unwrap();
        assert!(d0.iter().all(|d| d.abs().max_element() <= 0.1));
        assert!(c0.iter().flatten().all(|&c| (0.0..=1.0).contains(&c)));
        // The texture code changes colour only.
        assert_eq!(d0, d1);
        assert!(c0.iter().zip(&c1).any(|(a, b)| a != b));
        // A missing pose code is refused.
        assert!(net.evaluate(&pts, &zero, &[], &zero).is_err());
    }

    /// A tiny f64 network with seeded weights (N(0, 0.5²)-ish uniform), in a VarMap.
    fn tiny(config: &ModelConfig, seed: u64) -> (VarMap, Network) {
        use rand::{Rng, SeedableRng};
        let mut vm = VarMap::new();
        let net = Network::new(config, VarBuilder::from_varmap(&vm, DType::F64, &Device::Cpu)).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut names: Vec<(String, Vec<usize>)> =
            vm.data().lock().unwrap().iter().map(|(k, v)| (k.clone(), v.dims().to_vec())).collect();
        names.sort();
        for (name, dims) in names {
            let n: usize = dims.iter().product();
            let v: Vec<f64> = (0..n).map(|_| rng.random_range(-0.8..0.8)).collect();
            vm.set_one(&name, Tensor::from_vec(v, dims, &Device::Cpu).unwrap()).unwrap();
        }
        (vm, net)
    }

    fn tiny_config(activation: Activation) -> ModelConfig {
        ModelConfig {
            encoding: Encoding::Positional { frequencies: 2, include_input: true },
            activation,
            trunk_layers: 2,
            width: 5,
            head_layers: 2,
            shape_code: 3,
            pose_code: 2,
            texture_code: 3,
            displacement_scale: 0.1,
        }
    }

    fn seeded(n: usize, seed: u64, scale: f64) -> Vec<f64> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n).map(|_| rng.random_range(-scale..scale)).collect()
    }

    #[test]
    fn whole_network_gradient_matches_finite_differences_in_f64() {
        // Every weight and bias and every code, both code layouts (one vector: the folded
        // first layer; one per point: the concatenation).
        let dev = Device::Cpu;
        let config = tiny_config(Activation::Tanh);
        let (vm, net) = tiny(&config, 3);
        let n = 7;
        let x = Tensor::from_vec(seeded(3 * n, 4, 0.2), (n, 3), &dev).unwrap();
        let r = Tensor::from_vec(seeded(6 * n, 5, 1.0), (n, 6), &dev).unwrap();
        for per_point in [false, true] {
            let dims = |len: usize| if per_point { vec![n, len] } else { vec![len] };
            let code = |len: usize, seed| {
                let k = dims(len).iter().product();
                candle_core::Var::from_vec(seeded(k, seed, 0.7), dims(len), &dev).unwrap()
            };
            let (s, p, t) = (code(3, 6), code(2, 7), code(3, 8));
            let loss = || -> Tensor {
                let out = net.forward(&x, &s, Some(&p), &t).unwrap();
                let both = Tensor::cat(&[&(out.displacement * 10.0).unwrap(), &out.colour], 1).unwrap();
                (both * &r).unwrap().sum_all().unwrap()
            };
            let grads = loss().backward().unwrap();
            let mut vars: Vec<(String, candle_core::Var)> =
                vm.data().lock().unwrap().iter().map(|(k, v)| (k.clone(), v.clone())).collect();
            vars.sort_by(|a, b| a.0.cmp(&b.0));
            vars.extend([
                ("shape".into(), s.clone()),
                ("pose".into(), p.clone()),
                ("texture".into(), t.clone()),
            ]);
            let mut checked = 0;
            for (name, var) in &vars {
                let g = grads.get(var).unwrap_or_else(|| panic!("no gradient for {name}"));
                let g = g.flatten_all().unwrap().to_vec1::<f64>().unwrap();
                let v0 = var.flatten_all().unwrap().to_vec1::<f64>().unwrap();
                // A few entries of each tensor, spread over it.
                for k in (0..v0.len()).step_by((v0.len() / 4).max(1)) {
                    let at = |v: &[f64]| {
                        var.set(&Tensor::from_vec(v.to_vec(), var.dims(), &dev).unwrap()).unwrap();
                        loss().to_scalar::<f64>().unwrap()
                    };
                    let fd = crate::testing::central_difference(&at, &v0, k, 1e-6);
                    var.set(&Tensor::from_vec(v0.clone(), var.dims(), &dev).unwrap()).unwrap();
                    let tol = 1e-6 * (1.0 + fd.abs());
                    assert!((g[k] - fd).abs() < tol, "{name}[{k}] (per point {per_point}): {} vs {fd}", g[k]);
                    checked += 1;
                }
            }
            assert!(checked > 60);
        }
    }

    #[test]
    fn fused_layers_and_folded_codes_equal_the_plain_formula() {
        // The network against x·Wᵀ + b, libm tanh / relu and concatenated codes written out
        // with candle's own ops, in f64 (exact tanh): relu and tanh configs.
        let dev = Device::Cpu;
        for act in [Activation::Tanh, Activation::Relu] {
            let config = tiny_config(act);
            let (vm, net) = tiny(&config, 11);
            let w = |name: &str| vm.data().lock().unwrap()[name].as_tensor().clone();
            let n = 9;
            let x = Tensor::from_vec(seeded(3 * n, 12, 0.2), (n, 3), &dev).unwrap();
            let code = |len: usize, seed| Tensor::from_vec(seeded(len, seed, 0.7), len, &dev).unwrap();
            let (s, p, t) = (code(3, 13), code(2, 14), code(3, 15));
            let out = net.forward(&x, &s, Some(&p), &t).unwrap();
            let layer = |h: &Tensor, name: &str| {
                h.matmul(&w(&format!("{name}.weight")).t().unwrap())
                    .unwrap()
                    .broadcast_add(&w(&format!("{name}.bias")))
                    .unwrap()
            };
            let a = |z: Tensor| match act {
                Activation::Tanh => z.tanh().unwrap(),
                Activation::Relu => z.relu().unwrap(),
            };
            let mut h = net.encode(&x).unwrap();
            for i in 0..2 {
                h = a(layer(&h, &format!("trunk.{i}")));
            }
            let rows = |c: &Tensor| c.unsqueeze(0).unwrap().broadcast_as((n, c.dim(0).unwrap())).unwrap();
            let head = |name: &str, mut h: Tensor| {
                for i in 0..2 {
                    h = a(layer(&h, &format!("{name}.{i}")));
                }
                layer(&h, &format!("{name}.2")).tanh().unwrap()
            };
            let d_in = Tensor::cat(&[h.clone(), rows(&s), rows(&p)], 1).unwrap();
            let want_d = (head("displacement", d_in) * 0.1).unwrap();
            let want_c =
                ((head("colour", Tensor::cat(&[h, rows(&t)], 1).unwrap()) + 1.0).unwrap() * 0.5).unwrap();
            for (got, want) in [(&out.displacement, &want_d), (&out.colour, &want_c)] {
                let diff =
                    (got - want).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f64>().unwrap();
                assert!(diff < 1e-14, "{act:?}: {diff}");
            }
            // Per-point codes take the concatenation path: the same values.
            let per = net.forward(&x, &rows(&s), Some(&rows(&p)), &rows(&t)).unwrap();
            let diff = (per.colour - &out.colour).unwrap().abs().unwrap().max_all().unwrap();
            assert!(diff.to_scalar::<f64>().unwrap() < 1e-14);
        }
    }

    #[test]
    fn forward_encoded_equals_forward_and_checks_its_width() {
        let config = ModelConfig { width: 8, ..ModelConfig::paper() };
        let vm = VarMap::new();
        let net = Network::new(&config, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu)).unwrap();
        let x =
            Tensor::from_vec(seeded(30, 1, 0.15).iter().map(|&v| v as f32).collect(), (10, 3), &Device::Cpu)
                .unwrap();
        let z = Tensor::zeros(100, DType::F32, &Device::Cpu).unwrap();
        let a = net.forward(&x, &z, Some(&z), &z).unwrap();
        let b = net.forward_encoded(&net.encode(&x).unwrap(), &z, Some(&z), &z).unwrap();
        assert_eq!(a.displacement.to_vec2::<f32>().unwrap(), b.displacement.to_vec2::<f32>().unwrap());
        assert_eq!(a.colour.to_vec2::<f32>().unwrap(), b.colour.to_vec2::<f32>().unwrap());
        let err = net.forward_encoded(&x, &z, Some(&z), &z).unwrap_err();
        assert!(err.to_string().contains("[N,63]"), "{err}");
    }

    /// The prepared heads (a fit's path: the first layer's product computed once) give the
    /// heads' values and the codes' gradients, f64, relu and tanh, with enough points for
    /// several row blocks; a prepared head refuses the other head's features and per-point
    /// codes.
    #[test]
    fn prepared_heads_equal_the_heads_in_value_and_code_gradients() {
        let dev = Device::Cpu;
        for act in [Activation::Tanh, Activation::Relu] {
            let config = tiny_config(act);
            let (_vm, net) = tiny(&config, 21);
            let n = 700;
            let x = Tensor::from_vec(seeded(3 * n, 22, 0.2), (n, 3), &dev).unwrap();
            let g = net.feature(&x).unwrap();
            let var = |len: usize, seed| Var::from_vec(seeded(len, seed, 0.7), len, &dev).unwrap();
            let (s, p, t) = (var(3, 23), var(2, 24), var(3, 25));
            let r = Tensor::from_vec(seeded(3 * n, 26, 1.0), (n, 3), &dev).unwrap();
            let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f64>().unwrap();
            // Each output, then the gradient of Σ r·output for each code it takes.
            let run = |prepared: bool| {
                let (d, c) = if prepared {
                    let pd = net.prepare(Head::Displacement, &g).unwrap();
                    let pc = net.prepare(Head::Colour, &g).unwrap();
                    (
                        net.displacement_prepared(&pd, s.as_tensor(), Some(p.as_tensor())).unwrap(),
                        net.colour_prepared(&pc, t.as_tensor()).unwrap(),
                    )
                } else {
                    (
                        net.displacement_head(&g, s.as_tensor(), Some(p.as_tensor())).unwrap(),
                        net.colour_head(&g, t.as_tensor()).unwrap(),
                    )
                };
                let loss =
                    ((&d * &r).unwrap().sum_all().unwrap() + (&c * &r).unwrap().sum_all().unwrap()).unwrap();
                let grads = loss.backward().unwrap();
                let mut all = flat(&d);
                all.extend(flat(&c));
                for v in [&s, &p, &t] {
                    all.extend(flat(grads.get(v.as_tensor()).expect("every code has a gradient")));
                }
                all
            };
            let (ours, theirs) = (run(true), run(false));
            assert_eq!(ours.len(), theirs.len());
            for (a, b) in ours.iter().zip(&theirs) {
                assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "{act:?}: {a} vs {b}");
            }
            // A draw of prepared rows equals the head at those points.
            let at = Tensor::new(&[5u32, 699, 0, 5], &dev).unwrap();
            let pc = net.prepare(Head::Colour, &g).unwrap().rows(&at).unwrap();
            assert_eq!(pc.len(), 4);
            let got = net.colour_prepared(&pc, t.as_tensor()).unwrap();
            let want = net.colour_head(&g.index_select(&at, 0).unwrap(), t.as_tensor()).unwrap();
            let diff = (got - want).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f64>().unwrap();
            assert!(diff < 1e-14, "{diff}");
            // The wrong head's features, and a code per point, are refused.
            let pd = net.prepare(Head::Displacement, &g).unwrap();
            let e = net.colour_prepared(&pd, t.as_tensor()).unwrap_err().to_string();
            assert!(e.contains("Displacement") && e.contains("Colour"), "{e}");
            let rows = t.as_tensor().unsqueeze(0).unwrap().broadcast_as((n, 3)).unwrap();
            let e =
                net.colour_prepared(&net.prepare(Head::Colour, &g).unwrap(), &rows).unwrap_err().to_string();
            assert!(e.contains("must be [3]"), "{e}");
            let e = net.prepare(Head::Colour, &x).unwrap_err().to_string();
            assert!(e.contains("[N,5]"), "{e}");
        }
    }
}
