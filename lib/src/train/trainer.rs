//! The three training stages, checkpoints and resuming.
//!
//! - Stage 1: the template (displacement zero) is registered to every scan with
//!   [`crate::register::register`] (9-DoF, official row-vector convention); the parameters
//!   are rounded to f32 and frozen.
//! - Stage 2: Adam over the network and the code tables on
//!   `λchamf·chamfer + λsmooth·(λlap·laplacian + λedge·edge) + λtex·texture [+ λcontr·contrastive]`,
//!   a batch of scans per step.
//! - Stage 3: Adam over the code tables only, the network frozen (the same loss): the
//!   paper's latent refinement, and the way to fit held-out scans ([`Plan::fit`]).
//!
//! Every random draw of a step (the batch, the surface samples, the contrastive pairs) is
//! seeded by `(seed, stage, step, …)`, so nothing random needs saving: a checkpoint holds
//! the weights, the codes, the registrations, Adam's moments and step, and the position;
//! a resumed run continues exactly as an uninterrupted one.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use glam::Vec3;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::config::{CodeInit, TrainConfig};
use super::dataset::{CodeIndex, Supervision};
use crate::error::{Error, ErrorKind, Result};
use crate::geometry::overlap::{self, Role};
use crate::loss;
use crate::mesh::Mesh;
use crate::model::folder::{Codes, CodesFile, ScanCodes, Table};
use crate::model::latents::KindPrior;
use crate::model::{init, Head, ModelConfig, Network, Prepared};
use crate::optim::{AdamConfig, VarAdam};
use crate::register::{self, Convention, Params, RegisterOptions};

use crate::seed::mix;

/// The seed of one draw: a function of the run's seed, the stage, the step, what is drawn
/// and for which item.
pub fn step_seed(seed: u64, stage: u8, step: usize, what: u64, item: usize) -> u64 {
    mix(mix(mix(mix(mix(seed) ^ stage as u64) ^ step as u64) ^ what) ^ item as u64)
}

const DRAW_BATCH: u64 = 1;
const DRAW_PRED: u64 = 2;
const DRAW_GT: u64 = 3;
const DRAW_TEXTURE: u64 = 4;
const DRAW_PAIRS: u64 = 5;
const DRAW_CODES: u64 = 6;
const DRAW_WEIGHTS: u64 = 7;
const DRAW_REGISTER: u64 = 8;
const DRAW_TEXTURE_POOL: u64 = 9;

/// Where a run is: `stage` is the stage in progress or next, `step` the steps of it done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Position {
    /// 1, 2 or 3; 4 when everything is done.
    pub stage: u8,
    /// Steps of `stage` done.
    pub step: usize,
}

pub use log::{log_csv, loss_curves, write_curves, LogRow};

/// What happened, for progress displays.
#[derive(Debug, Clone)]
pub enum Event {
    /// Stage 1 is starting on this many scans.
    RegisterStart(usize),
    /// One more scan is registered (the mean distance in metres).
    Registered(String, f64),
    /// A stage of optimisation starts: stage, steps done, steps in all.
    StageStart(u8, usize, usize),
    /// A step finished.
    Step(LogRow),
    /// A checkpoint was written.
    Checkpoint(PathBuf),
    /// A stage finished: the mean over the scans of [`Trainer::fit_error`] (metres).
    StageDone(u8, f64),
}

/// Which stages to run and how.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The stages, in order (a subset of 1, 2, 3).
    pub stages: Vec<u8>,
    /// Stop (as if killed) after this many steps in this process; for tests.
    pub stop_after: Option<usize>,
    /// Make the loss of this (stage, step) NaN; for tests of the NaN stop.
    pub nan_at: Option<(u8, usize)>,
    /// The run's folder is scratch, deleted when the run ends (a fit's): a failure names no
    /// checkpoint in it and offers no `--resume`.
    pub scratch: bool,
}

impl Plan {
    /// All three stages.
    pub fn all() -> Self {
        Plan { stages: vec![1, 2, 3], stop_after: None, nan_at: None, scratch: false }
    }

    /// Fitting new scans to a trained network: registration, then latent refinement, in a
    /// scratch folder.
    pub fn fit() -> Self {
        Plan { stages: vec![1, 3], stop_after: None, nan_at: None, scratch: true }
    }

    /// One stage.
    pub fn only(stage: u8) -> Self {
        Plan { stages: vec![stage], stop_after: None, nan_at: None, scratch: false }
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every planned stage is done and the model folder is written.
    Finished,
    /// Stopped early ([`Plan::stop_after`]); the last checkpoint is where to resume.
    Stopped,
}

/// A training run: the data, the network, the codes, the registrations, the position.
pub struct Trainer {
    /// The training config.
    pub config: TrainConfig,
    /// The network's config.
    pub model: ModelConfig,
    data: Data,
    device: Device,
    varmap: VarMap,
    network: Network,
    net_vars: Vec<(String, Var)>,
    shape: Var,
    pose: Option<Var>,
    texture: Var,
    registrations: Option<Vec<Params>>,
    smoothness: loss::Smoothness,
    template_t: Tensor,
    /// Where the run is.
    pub position: Position,
    log: Vec<LogRow>,
    adam: Option<VarAdam>,
    /// Whether the network is trained here (false for fitting a trained network).
    train_network: bool,
    /// Stage 3's frozen network and template features, made at its first step (emptied
    /// whenever the weights may change: a stage-2 step, a restore).
    frozen: std::sync::OnceLock<Frozen>,
    /// Stage 3's prior on the codes (none: no prior term).
    code_prior: Option<CodePrior>,
    /// The faces' roles of the template and of every scan ([`TrainConfig::partial`]).
    roles: Option<(Vec<Role>, Vec<Vec<Role>>)>,
}

/// A prior on the codes of stage 3: `weight · Σ_kinds mean_k c_k²`, with `c_k` a code's
/// coordinate along the k-th principal direction of the code distribution, in units of its
/// σ (`latents.json`, or the trained codes' distribution; [`KindPrior`], the prior of
/// `find-fit images`). At the mean it is 0; a code one σ out along every direction gives 1
/// per kind. It keeps a fit to a partial scan, whose missing part the chamfer does not see,
/// among the feet the model was trained on.
pub struct CodePrior {
    weight: f64,
    /// Per kind: shape, pose, texture.
    kinds: [Option<KindPrior>; 3],
}

impl CodePrior {
    /// The prior of `latents` with `weight`.
    pub fn new(latents: &crate::model::latents::Latents, weight: f64) -> CodePrior {
        let kinds = [
            Some(KindPrior::of(&latents.shape)),
            latents.pose.as_ref().map(KindPrior::of),
            Some(KindPrior::of(&latents.tex)),
        ];
        CodePrior { weight, kinds }
    }

    /// `Σ_kinds mean_k c_k²` of one scan's codes (each `[len]`, `None` for a kind the model
    /// does not have), as a scalar whose gradient with respect to the codes is the prior's:
    /// `KindPrior` gives the value and gradient `g`, and `Σ z·g − detach(Σ z·g) + value`
    /// carries them into the graph.
    fn value(&self, codes: [Option<&Tensor>; 3]) -> Result<Option<Tensor>> {
        let mut total: Option<Tensor> = None;
        for (prior, z) in self.kinds.iter().zip(codes) {
            let (Some(prior), Some(z)) = (prior, z) else { continue };
            let zv: Vec<f64> = z.to_dtype(DType::F64)?.to_vec1()?;
            let mut g = vec![0.0; zv.len()];
            let value = prior.add(&zv, 1.0, &mut g);
            let g = Tensor::from_vec(g, zv.len(), z.device())?.to_dtype(z.dtype())?;
            let s = (z * g)?.sum_all()?;
            let v = (&s - s.detach())?.affine(1.0, value)?;
            total = Some(match total {
                None => v,
                Some(t) => (t + v)?,
            });
        }
        Ok(total)
    }
}

/// The network as stage 3 uses it: frozen weights as constants (the backward pass computes
/// no weight gradients) and the trunk features of the template, computed once (the trunk
/// does not see the codes).
struct Frozen {
    network: Network,
    /// The template's trunk features, prepared for the displacement head.
    template: Prepared,
    /// The trunk features of each scan's texture pool prepared for the colour head, when
    /// it is at most [`FROZEN_POOL_MAX`] samples (a fit's: [`FIT_TEXTURE_POOL`]), made on
    /// its first use.
    pools: Vec<std::sync::OnceLock<Option<Prepared>>>,
}

/// The largest texture pool whose trunk features stage 3 keeps (`width` floats a sample:
/// 32 MB at 256 wide). Training's pools (100,000 samples a scan, for every scan) are drawn
/// through the trunk at each step instead.
pub const FROZEN_POOL_MAX: usize = 32_768;

/// The texture pool a fit draws its steps' texture samples from (drawn once on the scan;
/// its trunk features computed once): 300 steps of 1,000 samples draw each about 15 times.
pub const FIT_TEXTURE_POOL: usize = 20_000;

/// A fit's texture pool on `mesh` ([`FIT_TEXTURE_POOL`] samples, seeded by `seed`).
pub fn fit_texture_pool(mesh: &crate::mesh::Mesh, seed: u64) -> Result<loss::TextureSamples> {
    let mut rng = StdRng::seed_from_u64(step_seed(seed, 0, 0, DRAW_TEXTURE_POOL, 0));
    loss::sample_texture(mesh, FIT_TEXTURE_POOL, &mut rng)
}

fn zeros_or_normal(init: CodeInit, rows: usize, width: usize, seed: u64) -> Vec<f32> {
    match init {
        CodeInit::Zeros => vec![0.0; rows * width],
        CodeInit::Normal { sigma } => {
            let mut rng = StdRng::seed_from_u64(seed);
            (0..rows * width)
                .map(|_| {
                    let u1: f64 = 1.0 - rng.random::<f64>();
                    let u2: f64 = rng.random::<f64>();
                    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos() * sigma) as f32
                })
                .collect()
        }
    }
}

fn var(values: Vec<f32>, rows: usize, width: usize, device: &Device) -> Result<Var> {
    let t = Tensor::from_vec(values, (rows, width), device)?;
    Var::from_tensor(&t).map_err(Error::from)
}

fn table(v: &Var) -> Result<Table> {
    let width = v.dims()[1];
    let values = v.as_tensor().flatten_all().and_then(|t| t.to_vec1::<f32>())?;
    Ok(Table { width, values })
}

mod checkpoint;
mod data;
mod log;
pub use checkpoint::checkpoints;
pub use data::Data;

impl Trainer {
    /// A fresh run: seeded initial weights (`model`) and codes; stage 1 not yet done.
    pub fn new(config: TrainConfig, model: ModelConfig, data: Data, device: &Device) -> Result<Self> {
        config.check()?;
        let varmap = init::init_weights(&model, step_seed(config.seed, 0, 0, DRAW_WEIGHTS, 0), device)?;
        Self::assemble(config, model, data, device, varmap, true)
    }

    /// Fitting `data` to a trained network (its weights in `weights`, frozen): fresh codes.
    pub fn for_fit(
        config: TrainConfig,
        model: ModelConfig,
        data: Data,
        weights: &Path,
        device: &Device,
    ) -> Result<Self> {
        config.check()?;
        let tensors = candle_core::safetensors::load(weights, device).map_err(|e| {
            Error::from(e).with_path(weights).with_fix("give a model folder written by find-train")
        })?;
        let varmap = VarMap::new();
        {
            let mut data = varmap.data().lock().expect("the var map is not poisoned");
            for (name, t) in tensors {
                data.insert(name, Var::from_tensor(&t)?);
            }
        }
        Self::assemble(config, model, data, device, varmap, false)
    }

    fn assemble(
        config: TrainConfig,
        model: ModelConfig,
        data: Data,
        device: &Device,
        varmap: VarMap,
        train_network: bool,
    ) -> Result<Self> {
        if config.supervision == Supervision::Pose && model.pose_code == 0 {
            return Err(Error::invalid_argument(
                "pose supervision needs a pose code, and this model has none (--tpose-only, --no-pose-code)",
            )
            .with_fix("use --supervision identity"));
        }
        let before = varmap.all_vars().len();
        let network = Network::new(&model, VarBuilder::from_varmap(&varmap, DType::F32, device))?;
        if varmap.all_vars().len() != before {
            return Err(Error::invalid_data("the weights do not hold every variable of the network config"));
        }
        let mut net_vars: Vec<(String, Var)> = varmap
            .data()
            .lock()
            .expect("the var map is not poisoned")
            .iter()
            .filter(|(n, _)| init::is_trainable(n))
            .map(|(n, v)| (n.clone(), v.clone()))
            .collect();
        net_vars.sort_by(|a, b| a.0.cmp(&b.0));
        let ix = &data.index;
        let s = config.seed;
        // One code table per kind: rows × size, zeros or a seeded normal (k: which table).
        let table = |rows: usize, size: usize, k: usize| {
            var(
                zeros_or_normal(config.code_init, rows, size, step_seed(s, 0, 0, DRAW_CODES, k)),
                rows,
                size,
                device,
            )
        };
        let shape = table(ix.shape_keys.len(), model.shape_code, 0)?;
        let pose =
            if model.pose_code > 0 { Some(table(ix.pose_keys.len(), model.pose_code, 1)?) } else { None };
        let texture = table(ix.texture_keys.len(), model.texture_code, 2)?;
        let smoothness = loss::Smoothness::new(&data.template.faces, data.template.vertex_count())
            .map_err(|e| e.at("template").with_path(&config.template))?;
        let flat: Vec<f32> = data.template.positions.iter().flat_map(|p| p.to_array()).collect();
        let template_t = Tensor::from_vec(flat, (data.template.vertex_count(), 3), device)?;
        let roles = config.partial.then(|| {
            (
                overlap::face_roles(&data.template),
                data.scans.iter().map(|s| overlap::face_roles(&s.mesh)).collect(),
            )
        });
        Ok(Trainer {
            config,
            model,
            data,
            device: device.clone(),
            varmap,
            network,
            net_vars,
            shape,
            pose,
            texture,
            registrations: None,
            smoothness,
            template_t,
            position: Position { stage: 1, step: 0 },
            log: Vec::new(),
            adam: None,
            train_network,
            frozen: std::sync::OnceLock::new(),
            code_prior: None,
            roles,
        })
    }

    /// The code index.
    pub fn index(&self) -> &CodeIndex {
        &self.data.index
    }

    /// The log so far.
    pub fn log(&self) -> &[LogRow] {
        &self.log
    }

    /// The registrations (after stage 1).
    pub fn registrations(&self) -> Option<&[Params]> {
        self.registrations.as_deref()
    }

    /// The code tables as plain rows: shape, pose (if any), texture.
    pub fn codes(&self) -> Result<(Table, Option<Table>, Table)> {
        Ok((table(&self.shape)?, self.pose.as_ref().map(table).transpose()?, table(&self.texture)?))
    }

    /// The network.
    pub fn network(&self) -> &Network {
        &self.network
    }

    /// The steps stage `stage` runs.
    fn stage_steps(&self, stage: u8) -> usize {
        match stage {
            2 => self.config.network.steps,
            3 => self.config.refine.steps,
            _ => 0,
        }
    }

    /// The scans of step `step` of `stage`: `batch` distinct scans, consecutive in a
    /// permutation of all scans drawn per epoch (a function of seed, stage and epoch).
    pub fn batch(&self, stage: u8, step: usize) -> Vec<usize> {
        let n = self.data.scans.len();
        let b = self.config.batch.min(n);
        let per_epoch = n.div_ceil(b);
        let (epoch, j) = (step / per_epoch, step % per_epoch);
        let mut perm: Vec<usize> = (0..n).collect();
        perm.shuffle(&mut StdRng::seed_from_u64(step_seed(self.config.seed, stage, epoch, DRAW_BATCH, 0)));
        (0..b).map(|i| perm[(j * b + i) % n]).collect()
    }

    /// Sets stage 3's prior on the codes (`None`: no prior, the default).
    pub fn set_code_prior(&mut self, prior: Option<CodePrior>) {
        self.code_prior = prior;
    }

    /// Stage 3's frozen network (made on first use, see [`Frozen`]).
    fn frozen(&self) -> Result<&Frozen> {
        if let Some(f) = self.frozen.get() {
            return Ok(f);
        }
        let tensors: HashMap<String, Tensor> = self
            .varmap
            .data()
            .lock()
            .expect("the var map is not poisoned")
            .iter()
            .map(|(n, v)| (n.clone(), v.as_tensor().detach()))
            .collect();
        let network = Network::new(&self.model, VarBuilder::from_tensors(tensors, DType::F32, &self.device))?;
        let template = network.prepare(Head::Displacement, &network.feature(&self.template_t)?)?;
        let pools = (0..self.data.scans.len()).map(|_| std::sync::OnceLock::new()).collect();
        Ok(self.frozen.get_or_init(|| Frozen { network, template, pools }))
    }

    /// The trunk features of scan `i`'s texture pool through the frozen network, when it has
    /// a pool of at most [`FROZEN_POOL_MAX`] samples with some colour.
    fn pool_features<'f>(&self, f: &'f Frozen, i: usize) -> Result<Option<&'f Prepared>> {
        let cell = &f.pools[i];
        if let Some(t) = cell.get() {
            return Ok(t.as_ref());
        }
        let features = match self.data.texture_pools.get(i).and_then(Option::as_ref) {
            Some(pool) if pool.points.len() <= FROZEN_POOL_MAX && pool.mask.iter().any(|&m| m) => {
                let flat: Vec<f32> = pool.points.iter().flat_map(|p| p.to_array()).collect();
                let points = Tensor::from_vec(flat, (pool.points.len(), 3), &self.device)?;
                Some(f.network.prepare(Head::Colour, &f.network.feature(&points)?)?)
            }
            _ => None,
        };
        Ok(cell.get_or_init(|| features).as_ref())
    }

    /// The moved template `[V,3]` of scan `i` for displacements `d` `[V,3]`.
    fn registered(&self, i: usize, local: &Tensor) -> Result<Tensor> {
        let p = self.registrations.as_ref().expect("stage 1 is done")[i];
        // p' = M (s ⊙ q) + t, as rows: p'ᵀ = (q ⊙ s)ᵀ Mᵀ + tᵀ; Mᵀ row-major is M column-major.
        let m = p.linear(Convention::RowVector).to_cols_array().map(|v| v as f32);
        let s = p.scale.as_vec3().to_array();
        let t = p.translation.as_vec3().to_array();
        let d = &self.device;
        let run = || -> candle_core::Result<Tensor> {
            let mt = Tensor::from_slice(&m, (3, 3), d)?;
            let st = Tensor::from_slice(&s, (1, 3), d)?;
            let tt = Tensor::from_slice(&t, (1, 3), d)?;
            local.broadcast_mul(&st)?.matmul(&mt)?.broadcast_add(&tt)
        };
        run().map_err(Error::from)
    }

    /// The loss of one step on `batch` and its terms.
    fn batch_loss(&self, stage: u8, step: usize, batch: &[usize]) -> Result<(Tensor, LogRow)> {
        self.batch_loss_via(stage, step, batch, stage == 3)
    }

    /// [`Trainer::batch_loss`] through the frozen network ([`Frozen`]: the same values up
    /// to rounding, gradients for the codes only) or through the whole network.
    fn batch_loss_via(
        &self,
        stage: u8,
        step: usize,
        batch: &[usize],
        frozen: bool,
    ) -> Result<(Tensor, LogRow)> {
        let c = &self.config;
        let w = &c.weights;
        let ix = &self.data.index;
        let v = self.data.template.vertex_count();
        let seed = c.seed;
        // Texture samples on every scan of the batch (ground truth, no gradient).
        // With each sample's index in the scan's pool, when it has one.
        let (tex, drawn): (Vec<loss::TextureSamples>, Vec<Option<Vec<u32>>>) = batch
            .par_iter()
            .map(|&i| {
                let mut rng = StdRng::seed_from_u64(step_seed(seed, stage, step, DRAW_TEXTURE, i));
                match self.data.texture_pools.get(i).and_then(Option::as_ref) {
                    Some(pool) => {
                        let (t, at) = pool.draw_indexed(c.texture_samples, &mut rng);
                        Ok((t, Some(at)))
                    }
                    None => loss::sample_texture(&self.data.scans[i].mesh, c.texture_samples, &mut rng)
                        .map(|t| (t, None))
                        .map_err(|e| e.at(format!("scan {}", ix.scans[i]))),
                }
            })
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .unzip();
        let d = &self.device;
        // Texture samples that are all masked (a scan without colours) add a loss of 0 and
        // no gradient: the network is not evaluated on them.
        let counted: Vec<usize> =
            tex.iter().map(|t| if t.mask.iter().any(|&m| m) { t.points.len() } else { 0 }).collect();
        let tex_points = |k: usize| -> Result<Tensor> {
            let flat: Vec<f32> = tex[k].points.iter().flat_map(|p| p.to_array()).collect();
            Tensor::from_vec(flat, (counted[k], 3), d).map_err(Error::from)
        };
        let rows = |r: Vec<u32>| {
            let n = r.len();
            Tensor::from_vec(r, n, d).map_err(Error::from)
        };
        let gather = |table: &Var, r: Vec<u32>| -> Result<Tensor> {
            table.as_tensor().index_select(&rows(r)?, 0).map_err(Error::from)
        };
        // Per scan of the batch: the template's displacements [V,3] and the colours of its
        // counted texture samples [nt,3].
        let mut outputs: Vec<(Tensor, Option<Tensor>)> = Vec::with_capacity(batch.len());
        if frozen {
            // The network is frozen: the trunk features of the template are computed once,
            // each scan's codes go in as vectors (folded into the heads' first biases), and
            // the backward pass reaches the codes only.
            let f = self.frozen()?;
            for (k, &i) in batch.iter().enumerate() {
                let zs = self.shape.as_tensor().get(ix.shape_of[i])?;
                let zp = match &self.pose {
                    Some(p) => Some(p.as_tensor().get(ix.pose_of[i])?),
                    None => None,
                };
                let disp = f.network.displacement_prepared(&f.template, &zs, zp.as_ref())?;
                let colour = if counted[k] > 0 {
                    // The trunk features of a small pool are computed (and prepared) once per
                    // fit; a step gathers its samples' rows (the same values as at them).
                    let g = match (self.pool_features(f, i)?, &drawn[k]) {
                        (Some(pool), Some(at)) => pool.rows(&rows(at.clone())?)?,
                        _ => f.network.prepare(Head::Colour, &f.network.feature(&tex_points(k)?)?)?,
                    };
                    Some(f.network.colour_prepared(&g, &self.texture.as_tensor().get(ix.texture_of[i])?)?)
                } else {
                    None
                };
                outputs.push((disp, colour));
            }
        } else {
            // One forward over [template; texture samples] for every scan of the batch.
            let mut points = Vec::new();
            let (mut shape_rows, mut pose_rows, mut tex_rows) = (Vec::new(), Vec::new(), Vec::new());
            for (k, &i) in batch.iter().enumerate() {
                let n = v + counted[k];
                points.push(self.template_t.clone());
                if counted[k] > 0 {
                    points.push(tex_points(k)?);
                }
                shape_rows.extend(std::iter::repeat_n(ix.shape_of[i] as u32, n));
                pose_rows.extend(std::iter::repeat_n(ix.pose_of[i] as u32, n));
                tex_rows.extend(std::iter::repeat_n(ix.texture_of[i] as u32, n));
            }
            let x = Tensor::cat(&points, 0)?;
            let zs = gather(&self.shape, shape_rows)?;
            let zp = match &self.pose {
                Some(p) => Some(gather(p, pose_rows)?),
                None => None,
            };
            let zt = gather(&self.texture, tex_rows)?;
            let out = self.network.forward(&x, &zs, zp.as_ref(), &zt)?;
            let mut offset = 0;
            for &nt in &counted {
                let disp = out.displacement.narrow(0, offset, v)?;
                let colour = if nt > 0 { Some(out.colour.narrow(0, offset + v, nt)?) } else { None };
                outputs.push((disp, colour));
                offset += v + nt;
            }
        }
        let mut row = LogRow {
            stage,
            step: step + 1,
            chamfer: 0.0,
            laplacian: 0.0,
            edge: 0.0,
            texture: 0.0,
            contrastive: 0.0,
            prior: 0.0,
            total: 0.0,
        };
        let mut total: Option<Tensor> = None;
        let add = |acc: Option<Tensor>, t: Tensor| -> Result<Option<Tensor>> {
            Ok(Some(match acc {
                None => t,
                Some(a) => (a + t)?,
            }))
        };
        let scalar = |t: &Tensor| -> Result<f64> {
            t.to_dtype(DType::F64).and_then(|t| t.to_scalar::<f64>()).map_err(Error::from)
        };
        let nb = batch.len() as f64;
        for (k, &i) in batch.iter().enumerate() {
            let (disp, colour) = &outputs[k];
            let mut run = || -> Result<Tensor> {
                let local = (&self.template_t + disp)?;
                let moved = self.registered(i, &local)?;
                let values: Vec<Vec3> = {
                    let flat: Vec<f32> = moved.flatten_all().and_then(|t| t.to_vec1())?;
                    flat.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect()
                };
                let faces = &self.data.template.faces;
                let mut rng = StdRng::seed_from_u64(step_seed(seed, stage, step, DRAW_PRED, i));
                let samples =
                    crate::mesh::draw_surface_samples(&values, faces, None, c.chamfer_samples, &mut rng)?;
                let pred = loss::sample_points(&moved, faces, &samples)?;
                let scan = &self.data.scans[i].mesh;
                let drawn = scan.sample_surface(c.chamfer_samples, step_seed(seed, stage, step, DRAW_GT, i));
                let gt: Vec<f32> =
                    drawn.positions(&scan.positions, &scan.faces).iter().flat_map(|p| p.to_array()).collect();
                let gt_n = gt.len() / 3;
                let gt = Tensor::from_vec(gt, (gt_n, 3), d)?;
                let roles = self.roles.as_ref().map(|(t, s)| {
                    (overlap::sample_roles(t, &samples.face), overlap::sample_roles(&s[i], &drawn.face))
                });
                let ch = loss::chamfer_partial(
                    &pred,
                    &gt,
                    loss::ChamferDistance::Squared,
                    c.chamfer_trim,
                    roles.as_ref().map(|(a, b)| (a.as_slice(), b.as_slice())),
                )?;
                let lap = self.smoothness.laplacian(&moved)?;
                let edge = self.smoothness.edge_length(&moved)?;
                let mut l = ((&ch * w.chamfer).and_then(|a| {
                    let s = ((&lap * w.laplacian)? + (&edge * w.edge)?)?;
                    a + (s * w.smooth)?
                }))?;
                let mut tex_value = 0.0;
                if let Some(pc) = colour {
                    let nt = counted[k];
                    let flat: Vec<f32> = tex[k].colours.iter().flatten().copied().collect();
                    let target = Tensor::from_vec(flat, (nt, 3), d)?;
                    let mask: Vec<f32> = tex[k].mask.iter().map(|&m| m as u8 as f32).collect();
                    let mask = Tensor::from_vec(mask, nt, d)?;
                    let t = loss::texture(pc, &target, &mask)?;
                    tex_value = scalar(&t)?;
                    l = (l + (t * w.texture)?)?;
                }
                row.chamfer += scalar(&ch)? / nb;
                row.laplacian += scalar(&lap)? / nb;
                row.edge += scalar(&edge)? / nb;
                row.texture += tex_value / nb;
                if let (3, Some(prior)) = (stage, &self.code_prior) {
                    let codes = [
                        Some(self.shape.as_tensor().get(ix.shape_of[i])?),
                        self.pose.as_ref().map(|p| p.as_tensor().get(ix.pose_of[i])).transpose()?,
                        Some(self.texture.as_tensor().get(ix.texture_of[i])?),
                    ];
                    if let Some(p) = prior.value([codes[0].as_ref(), codes[1].as_ref(), codes[2].as_ref()])? {
                        row.prior += scalar(&p)? / nb;
                        l = (l + (p * prior.weight)?)?;
                    }
                }
                Ok(l)
            };
            let l =
                run().map_err(
                    |e| if e.place().is_none() { e.at(format!("scan {}", ix.scans[i])) } else { e },
                )?;
            total = add(total, l)?;
        }
        let mut total = (total.expect("a batch is not empty") / nb)?;
        if c.supervision == Supervision::Pose && batch.len() >= 2 {
            let pose = self.pose.as_ref().expect("pose supervision has pose codes");
            let r: Vec<u32> = batch.iter().map(|&i| ix.pose_of[i] as u32).collect();
            let codes = gather(pose, r)?;
            let labels: Vec<Vec<f32>> =
                batch.iter().map(|&i| self.data.scans[i].entry.pose_vector.to_vec()).collect();
            let mut rng = StdRng::seed_from_u64(step_seed(seed, stage, step, DRAW_PAIRS, 0));
            let pairs = loss::contrastive_pairs(batch.len(), c.contrastive_pairs, &mut rng);
            let t = loss::contrastive(&codes, &labels, &pairs, c.contrastive_margin, &c.contrastive)?;
            row.contrastive = scalar(&t)?;
            total = (total + (t * w.contrastive)?)?;
        }
        row.total = scalar(&total)?;
        Ok((total, row))
    }

    /// The loss of `stage`'s step `step` (0-based) without taking it: for tests and reports.
    pub fn evaluate_step(&self, stage: u8, step: usize) -> Result<LogRow> {
        let batch = self.batch(stage, step);
        Ok(self.batch_loss(stage, step, &batch)?.1)
    }

    /// The gradients of the code tables (shape, pose, texture) of the stage-2 loss on the
    /// scans `batch` at step `step`: which rows a batch reaches.
    pub fn code_gradients(&self, step: usize, batch: &[usize]) -> Result<(Table, Option<Table>, Table)> {
        if self.registrations.is_none() {
            return Err(Error::invalid_argument("code gradients need the registrations of stage 1"));
        }
        let (loss, _) = self.batch_loss(2, step, batch)?;
        let grads = loss.backward()?;
        let of = |v: &Var| -> Result<Table> {
            match grads.get(v.as_tensor()) {
                Some(g) => table(&Var::from_tensor(g)?),
                None => Ok(Table { width: v.dims()[1], values: vec![0.0; v.dims()[0] * v.dims()[1]] }),
            }
        };
        Ok((of(&self.shape)?, self.pose.as_ref().map(of).transpose()?, of(&self.texture)?))
    }

    /// How well the codes and network reproduce every scan: the mean point-to-surface
    /// distance (metres) between the fitted mesh ([`Trainer::fitted_mesh`]) and the scan,
    /// over `samples` area-weighted samples on each, both directions averaged. Unlike a
    /// chamfer between two sample sets this has no floor from the sample spacing.
    pub fn fit_error(&self, samples: usize, seed: u64) -> Result<Vec<f64>> {
        (0..self.data.scans.len())
            .map(|i| {
                let m = self.fitted_mesh(i)?;
                let o =
                    crate::geometry::HausdorffOptions { sample_vertices: false, face_samples: samples, seed };
                Ok(crate::geometry::hausdorff(&m, &self.data.scans[i].mesh, &o).mean())
            })
            .collect()
    }

    /// The mean of [`Trainer::fit_error`] over the scans (2000 samples each way, metres).
    pub fn mean_fit_error(&self) -> Result<f64> {
        let e = self.fit_error(2000, step_seed(self.config.seed, 9, 0, 0, 0))?;
        Ok(e.iter().sum::<f64>() / e.len().max(1) as f64)
    }

    /// The template deformed by scan `i`'s codes and moved by its registration, in the
    /// scan's training frame.
    pub fn fitted_mesh(&self, i: usize) -> Result<Mesh> {
        let ix = &self.data.index;
        let (shape, pose, texture) = self.codes()?;
        let pose_row = pose.as_ref().map(|p| p.row(ix.pose_of[i]).to_vec()).unwrap_or_default();
        let codes = crate::model::sample::CodeSet {
            shape: shape.row(ix.shape_of[i]).to_vec(),
            pose: pose_row,
            texture: texture.row(ix.texture_of[i]).to_vec(),
        };
        let (d, _) = crate::model::sample::displace(&self.network, &self.data.template.positions, &codes)?;
        let p = self.registrations.as_ref().expect("stage 1 is done")[i];
        let positions = self
            .data
            .template
            .positions
            .iter()
            .zip(&d)
            .map(|(q, d)| p.apply(Convention::RowVector, *q + *d))
            .collect();
        Ok(Mesh::new(positions, self.data.template.faces.clone()))
    }

    /// Stage 1: registers the template to every scan (in parallel).
    fn register_all(&mut self, events: &mut dyn FnMut(Event)) -> Result<()> {
        let c = &self.config;
        let n = self.data.scans.len();
        events(Event::RegisterStart(n));
        let results: Vec<Result<register::Registration>> = self
            .data
            .scans
            .par_iter()
            .enumerate()
            .map(|(i, s)| {
                let options = RegisterOptions {
                    steps: c.register.steps,
                    samples: c.register.samples,
                    init: c.register.init,
                    max_turn: c.register.max_turn,
                    seed: step_seed(c.seed, 1, 0, DRAW_REGISTER, i),
                    // What 9 DoF cannot fit is the displacements' job: only a gross failure
                    // (10 % of the template's diagonal, ~3 cm) stops training.
                    max_mean_distance: Some(0.1 * self.data.template.diagonal() as f64),
                    chamfer: register::ChamferOptions {
                        trim: c.chamfer_trim,
                        ..RegisterOptions::DEFAULT.chamfer
                    },
                    partial: c.partial,
                    ..RegisterOptions::DEFAULT
                };
                register::register(&self.data.template, &s.mesh, &options, &|| {}).map_err(|e| {
                    e.at(format!("registering the template to scan {}", s.entry.name()))
                        .with_path(&s.entry.obj)
                })
            })
            .collect();
        let mut regs = Vec::with_capacity(n);
        for (i, r) in results.into_iter().enumerate() {
            let r = r?;
            events(Event::Registered(self.data.index.scans[i].clone(), r.chamfer.mean_distance));
            // Frozen as written (float32), so a resumed run sees the same values.
            regs.push(r.params.as_written()?);
        }
        self.registrations = Some(regs);
        Ok(())
    }

    fn code_vars(&self) -> Vec<(String, Var)> {
        let mut v = vec![("codes.shape".to_string(), self.shape.clone())];
        if let Some(p) = &self.pose {
            v.push(("codes.pose".to_string(), p.clone()));
        }
        v.push(("codes.texture".to_string(), self.texture.clone()));
        v
    }

    fn new_adam(&self, stage: u8) -> Result<VarAdam> {
        let (vars, lr) = if stage == 2 {
            let mut v = self.net_vars.clone();
            v.extend(self.code_vars());
            (v, self.config.network.lr)
        } else {
            (self.code_vars(), self.config.refine.lr)
        };
        VarAdam::new(vars, AdamConfig::with_lr(lr))
    }

    /// Runs the plan, writing checkpoints and, when done, the model folder `out`.
    pub fn run(&mut self, out: &Path, plan: &Plan, events: &mut dyn FnMut(Event)) -> Result<Outcome> {
        let mut taken = 0usize;
        for &stage in &plan.stages {
            if stage == 2 && !self.train_network {
                return Err(Error::invalid_argument("this run fits codes to a frozen network: no stage 2"));
            }
            if self.position.stage > stage {
                continue;
            }
            if stage > self.position.stage {
                // Earlier stages skipped (already done elsewhere, or not planned): stage 1 must be done.
                if self.registrations.is_none() {
                    return Err(Error::invalid_argument(format!(
                        "stage {stage} needs the registrations of stage 1, which this model does not have yet"
                    ))
                    .with_path(out)
                    .with_fix("run stage 1 first (find-train train --stage 1, or without --stage)"));
                }
                self.position = Position { stage, step: 0 };
                self.adam = None;
            }
            if stage == 1 {
                self.register_all(events)?;
                events(Event::StageDone(1, self.mean_fit_error()?));
                self.position = Position { stage: 2, step: 0 };
                self.adam = None;
                self.checkpoint(out, events)?;
                self.write_model(out)?;
                continue;
            }
            let steps = self.stage_steps(stage);
            if self.adam.is_none() {
                self.adam = Some(self.new_adam(stage)?);
            }
            events(Event::StageStart(stage, self.position.step, steps));
            while self.position.step < steps {
                if plan.stop_after.is_some_and(|k| taken >= k) {
                    return Ok(Outcome::Stopped);
                }
                let step = self.position.step;
                let batch = self.batch(stage, step);
                let (loss, mut row) = self.batch_loss(stage, step, &batch)?;
                if plan.nan_at == Some((stage, step)) {
                    row.total = f64::NAN;
                }
                if !row.total.is_finite() && plan.scratch {
                    return Err(Error::new(
                        ErrorKind::Unreachable,
                        format!(
                            "the loss is not finite at step {} of the fit (chamfer {:e}); the fit stopped, nothing written",
                            step + 1,
                            row.chamfer,
                        ),
                    )
                    .with_fix("lower the learning rate (--lr) or the loss weights"));
                }
                if !row.total.is_finite() {
                    let last = checkpoints(out).last().map(|c| c.1.display().to_string());
                    return Err(Error::new(
                        ErrorKind::Unreachable,
                        format!(
                            "the loss is not finite at stage {stage} step {} (chamfer {:e}, texture {:e}); training stopped{}",
                            step + 1,
                            row.chamfer,
                            row.texture,
                            match &last {
                                Some(p) => format!(", the last good checkpoint is {p}"),
                                None => String::new(),
                            }
                        ),
                    )
                    .with_path(out)
                    .with_fix("lower the learning rate (--lr) or the loss weights, then --resume"));
                }
                let grads = loss.backward()?;
                self.adam.as_mut().expect("made above").step(&grads)?;
                if stage != 3 {
                    self.frozen.take();
                }
                self.position.step += 1;
                taken += 1;
                self.log.push(row);
                events(Event::Step(row));
                if self.position.step.is_multiple_of(self.config.checkpoint_every)
                    && self.position.step < steps
                {
                    self.checkpoint(out, events)?;
                }
            }
            events(Event::StageDone(stage, self.mean_fit_error()?));
            self.position = Position { stage: stage + 1, step: 0 };
            self.adam = None;
            self.checkpoint(out, events)?;
            self.write_model(out)?;
        }
        Ok(Outcome::Finished)
    }
}

#[cfg(test)]
mod tests;
