//! The training configuration, stored as `train.json` in a model folder.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::dataset::{Selection, Supervision};
use crate::error::{Error, Result};
use crate::loss::LossWeights;

/// How the codes start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CodeInit {
    /// All zero (the official code).
    Zeros,
    /// Independent N(0, σ²) entries from the seed.
    Normal {
        /// σ.
        sigma: f64,
    },
}

/// Steps and learning rate of one optimisation stage.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageSettings {
    /// Optimiser steps (each on a batch of scans).
    pub steps: usize,
    /// Adam's learning rate.
    pub lr: f64,
}

/// Stage 1, the registration of the template to every scan (`find::register`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegisterSettings {
    /// Adam steps after the robust initialisation.
    pub steps: usize,
    /// Surface samples per side per step.
    pub samples: usize,
    /// Run `find::register`'s robust initialisation (principal axes, flips) before the
    /// steps; off by default: scans sliced into the canonical frame (find-slice) start from
    /// the identity, as the official code's registrations do.
    pub init: bool,
    /// With `init`: try only starts turned at most this far (radians) from the identity
    /// ([`crate::register::RegisterOptions::max_turn`]); `None`: every candidate.
    /// `find-fit scan` sets it for a scan placed by its geometry.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_turn: Option<f64>,
}

/// Everything that decides a training run besides the data and the network config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Seed of everything random: weights, codes, batches, samples. Every step's draws are
    /// a function of (seed, stage, step), so a resumed run repeats an uninterrupted one.
    pub seed: u64,
    /// Level of supervision.
    pub supervision: Supervision,
    /// The dataset folder (Foot3D layout).
    pub data: PathBuf,
    /// Which of its scans.
    pub selection: Selection,
    /// The template mesh file.
    pub template: PathBuf,
    /// Scans per step (at least 2 with pose supervision, so the contrastive loss has pairs).
    pub batch: usize,
    /// Loss weights.
    pub weights: LossWeights,
    /// Surface samples per side for the chamfer term, redrawn every step (5000 in the paper).
    pub chamfer_samples: usize,
    /// The fraction of the largest nearest distances dropped in each direction of the
    /// chamfer (registration and codes): 0 for whole scans; `find-fit scan --trim` for
    /// partial ones.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub chamfer_trim: f32,
    /// Compare only where the scans have surface ([`crate::geometry::overlap`]): their caps,
    /// fills and openings and the template's cap left out of the chamfer (registration and
    /// codes). `find-fit scan` sets it; training compares whole sliced meshes, as FIND does.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub partial: bool,
    /// Weight of the code prior in stage 3 of a fit ([`crate::train::trainer::CodePrior`]:
    /// the mean squared σ-distance of the codes from the model's code distribution, per
    /// kind); 0: none. Set by [`crate::fit::fit_trainer`] (`find-fit scan`, `find-train fit`).
    #[serde(default, skip_serializing_if = "is_zero_f64")]
    pub code_prior: f64,
    /// Ground-truth surface samples for the texture term, drawn every step (1000): from the
    /// scan's texture pool ([`TrainConfig::texture_pool`]) or, without one, afresh.
    pub texture_samples: usize,
    /// Textured surface samples drawn once per scan when the data is loaded (100,000), from
    /// which every step draws its `texture_samples`; the textures themselves are then
    /// dropped, so memory no longer grows by a 4K texture (50 MB) a scan. 0 draws afresh
    /// from the full texture every step and keeps every texture (the official code's way,
    /// and a `train.json` written before the pool existed).
    #[serde(default)]
    pub texture_pool: usize,
    /// The contrastive margin M (0.5).
    pub contrastive_margin: f64,
    /// At most this many pairs per step for the contrastive loss (10, as the official code).
    pub contrastive_pairs: usize,
    /// How the contrastive loss forms y and its hinge. The default is bounded (y the clamped
    /// cosine of the label vectors, hinge on d): with the paper's y = l₁·l₂ two opposite
    /// poses give y = −1 and a loss unbounded below, which drives their codes apart without
    /// limit (docs/find-train-losses.md); `ContrastiveOptions::paper()` is that form.
    #[serde(default)]
    pub contrastive: crate::loss::ContrastiveOptions,
    /// Stage 1.
    pub register: RegisterSettings,
    /// Stage 2: network and codes.
    pub network: StageSettings,
    /// Stage 3: codes only, the network frozen.
    pub refine: StageSettings,
    /// How codes start.
    pub code_init: CodeInit,
    /// A checkpoint every this many steps (and at the end of every stage).
    pub checkpoint_every: usize,
}

/// Settings a command line gives over a run's own (its `train.json`, or the defaults),
/// each `None` keeping the setting. A fresh run takes every one ([`Overrides::apply`]); a
/// resumed run only the step counts, the chamfer trim and the code prior
/// ([`Overrides::apply_resumed`]): the rest would change a run half done.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// The seed of everything random.
    pub seed: Option<u64>,
    /// Scans per step.
    pub batch: Option<usize>,
    /// Stage 1's registration steps per scan.
    pub register_steps: Option<usize>,
    /// Stage 1 starts from the robust initialisation (`true` sets it; `false` keeps the run's).
    pub register_init: bool,
    /// Surface samples per side, for the chamfer and the registration alike.
    pub samples: Option<usize>,
    /// Textured samples drawn once per scan.
    pub texture_pool: Option<usize>,
    /// Texture samples drawn every step.
    pub texture_samples: Option<usize>,
    /// Stage 2's steps.
    pub steps: Option<usize>,
    /// Stage 2's learning rate.
    pub lr: Option<f64>,
    /// Stage 3's steps.
    pub refine_steps: Option<usize>,
    /// Stage 3's learning rate.
    pub refine_lr: Option<f64>,
    /// λchamf.
    pub weight_chamfer: Option<f64>,
    /// λsmooth.
    pub weight_smooth: Option<f64>,
    /// λtex.
    pub weight_texture: Option<f64>,
    /// λcontr.
    pub weight_contrastive: Option<f64>,
    /// The contrastive loss's form.
    pub contrastive: Option<crate::loss::ContrastiveOptions>,
    /// A checkpoint every this many steps.
    pub checkpoint_every: Option<usize>,
    /// Codes start from N(0, σ²).
    pub code_sigma: Option<f64>,
    /// The chamfer's trimmed fraction.
    pub trim: Option<f32>,
    /// The code prior's weight.
    pub code_prior: Option<f64>,
    /// Which scans (its `tpose_only` kept from the run's).
    pub selection: Option<Selection>,
}

impl Overrides {
    /// Every setting given, then the run's check, whose refusal is a usage error (the
    /// values came from the caller).
    pub fn apply(&self, c: &mut TrainConfig) -> Result<()> {
        fn set<T: Copy>(to: &mut T, from: Option<T>) {
            if let Some(v) = from {
                *to = v;
            }
        }
        set(&mut c.seed, self.seed);
        set(&mut c.batch, self.batch);
        set(&mut c.register.steps, self.register_steps);
        c.register.init |= self.register_init;
        set(&mut c.chamfer_samples, self.samples);
        set(&mut c.register.samples, self.samples);
        set(&mut c.texture_pool, self.texture_pool);
        set(&mut c.texture_samples, self.texture_samples);
        set(&mut c.network.lr, self.lr);
        set(&mut c.refine.lr, self.refine_lr);
        set(&mut c.weights.chamfer, self.weight_chamfer);
        set(&mut c.weights.smooth, self.weight_smooth);
        set(&mut c.weights.texture, self.weight_texture);
        set(&mut c.weights.contrastive, self.weight_contrastive);
        set(&mut c.contrastive, self.contrastive);
        set(&mut c.checkpoint_every, self.checkpoint_every);
        if let Some(sigma) = self.code_sigma {
            c.code_init = CodeInit::Normal { sigma };
        }
        if let Some(selection) = &self.selection {
            c.selection = Selection { tpose_only: c.selection.tpose_only, ..selection.clone() };
        }
        self.apply_resumed(c)
    }

    /// The settings a resumed run may change: the step counts of stages 2 and 3, the
    /// chamfer trim and the code prior; then the run's check (a usage error).
    pub fn apply_resumed(&self, c: &mut TrainConfig) -> Result<()> {
        if let Some(t) = self.trim.filter(|t| !(0.0..0.5).contains(t)) {
            return Err(Error::usage(format!(
                "--trim takes a fraction in [0, 0.5): the share of the worst matches to drop, not {t}"
            )));
        }
        if let Some(w) = self.code_prior.filter(|w| !(*w >= 0.0 && w.is_finite())) {
            return Err(Error::usage(format!("--weight-prior must be a finite number ≥ 0, not {w}")));
        }
        if let Some(v) = self.steps {
            c.network.steps = v;
        }
        if let Some(v) = self.refine_steps {
            c.refine.steps = v;
        }
        if let Some(v) = self.trim {
            c.chamfer_trim = v;
        }
        if let Some(v) = self.code_prior {
            c.code_prior = v;
        }
        c.check().map_err(Error::into_usage)
    }
}

impl TrainConfig {
    /// The paper's settings for `data` and `template`: identity supervision, batch 1,
    /// λ defaults, 5000/1000 samples, Adam lr 5e-5 for stage 2 and the official 1e-4 for
    /// stage 3, codes from zero.
    pub fn new(data: PathBuf, template: PathBuf) -> Self {
        TrainConfig {
            seed: 0,
            supervision: Supervision::Identity,
            data,
            selection: Selection::default(),
            template,
            batch: 1,
            weights: LossWeights::default(),
            chamfer_samples: 5000,
            chamfer_trim: 0.0,
            partial: false,
            code_prior: 0.0,
            texture_samples: 1000,
            texture_pool: 100_000,
            contrastive_margin: 0.5,
            contrastive_pairs: 10,
            contrastive: crate::loss::ContrastiveOptions::default(),
            register: RegisterSettings { steps: 400, samples: 5000, init: false, max_turn: None },
            network: StageSettings { steps: 2000, lr: 5e-5 },
            refine: StageSettings { steps: 500, lr: 1e-4 },
            code_init: CodeInit::Zeros,
            checkpoint_every: 100,
        }
    }

    /// Checks the numbers fit together.
    pub fn check(&self) -> Result<()> {
        let bad = |m: String| Err(Error::invalid_argument(m));
        self.weights.check()?;
        if self.batch == 0 {
            return bad("the batch must hold at least 1 scan".into());
        }
        if self.supervision == Supervision::Pose && self.batch < 2 {
            return Err(Error::invalid_argument(
                "pose supervision needs a batch of at least 2 scans (the contrastive loss compares pairs in a step)",
            )
            .with_fix("give --batch 2 or more"));
        }
        if self.chamfer_samples == 0 || self.register.samples == 0 {
            return bad("the number of chamfer samples must be at least 1".into());
        }
        for (name, lr) in [("stage 2", self.network.lr), ("stage 3", self.refine.lr)] {
            if !(lr > 0.0) || !lr.is_finite() {
                return bad(format!("the {name} learning rate must be positive, not {lr}"));
            }
        }
        if !(0.0..0.5).contains(&self.chamfer_trim) {
            return Err(Error::invalid_argument(format!(
                "a chamfer trim of {} is outside [0, 0.5)",
                self.chamfer_trim
            ))
            .with_fix("give the fraction of the worst matches to drop, e.g. 0.1 for a partial scan"));
        }
        if !(self.code_prior >= 0.0 && self.code_prior.is_finite()) {
            return bad(format!("a code prior weight of {} is not a number ≥ 0", self.code_prior));
        }
        if self.checkpoint_every == 0 {
            return bad("checkpoints must come every 1 or more steps".into());
        }
        if let CodeInit::Normal { sigma } = self.code_init {
            if !(sigma >= 0.0) || !sigma.is_finite() {
                return bad(format!("the code init σ must be ≥ 0, not {sigma}"));
            }
        }
        Ok(())
    }

    /// Reads `train.json`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(e).with_path(path))?;
        let c: TrainConfig = serde_json::from_str(&text).map_err(|e| {
            Error::parse(format!("training config: {e}")).with_path(path).with_fix("see docs/find-train.md")
        })?;
        c.check().map_err(|e| e.with_path(path))?;
        Ok(c)
    }

    /// The config as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a training config always serialises")
    }
}

fn is_zero(x: &f32) -> bool {
    *x == 0.0
}

fn is_zero_f64(x: &f64) -> bool {
    *x == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh run takes every setting given; a resumed one only the step counts, trim and
    /// prior; a value the run's check refuses is a usage error.
    #[test]
    fn overrides_change_a_fresh_run_whole_and_a_resumed_one_in_its_counts() {
        let given = Overrides {
            seed: Some(7),
            batch: Some(3),
            samples: Some(900),
            steps: Some(11),
            refine_steps: Some(5),
            lr: Some(0.02),
            weight_smooth: Some(0.5),
            code_sigma: Some(0.1),
            trim: Some(0.1),
            code_prior: Some(0.01),
            selection: Some(Selection { feet: vec!["0003".into()], ..Selection::default() }),
            ..Overrides::default()
        };
        let base = || {
            let mut c = TrainConfig::new("d".into(), "t.ply".into());
            c.selection.tpose_only = true;
            c
        };
        let mut fresh = base();
        given.apply(&mut fresh).unwrap();
        assert_eq!(
            (fresh.seed, fresh.batch, fresh.chamfer_samples, fresh.register.samples),
            (7, 3, 900, 900)
        );
        assert_eq!((fresh.network.steps, fresh.refine.steps, fresh.network.lr), (11, 5, 0.02));
        assert_eq!((fresh.weights.smooth, fresh.code_init), (0.5, CodeInit::Normal { sigma: 0.1 }));
        assert_eq!((fresh.chamfer_trim, fresh.code_prior), (0.1, 0.01));
        assert_eq!(fresh.selection.feet, ["0003"]);
        assert!(fresh.selection.tpose_only, "the run's T-pose choice is kept");
        let mut resumed = base();
        given.apply_resumed(&mut resumed).unwrap();
        let untouched = base();
        assert_eq!((resumed.network.steps, resumed.refine.steps, resumed.chamfer_trim), (11, 5, 0.1));
        assert_eq!(
            (resumed.seed, resumed.batch, resumed.network.lr),
            (untouched.seed, untouched.batch, untouched.network.lr)
        );
        assert_eq!(resumed.selection, untouched.selection);
        for bad in [
            Overrides { batch: Some(0), ..Overrides::default() },
            Overrides { trim: Some(0.5), ..Overrides::default() },
        ] {
            let e = bad.apply(&mut base()).unwrap_err();
            assert_eq!(e.kind(), crate::ErrorKind::Usage, "{e}");
        }
    }
}
