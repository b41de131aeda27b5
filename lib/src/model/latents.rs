//! A model's code distribution (`MODEL/latents.json`): for each kind of code (shape, pose,
//! texture) its mean, principal directions and the standard deviation along each, and the
//! pose examples — the way people explore a latent space (the paper's latent figures, the
//! official web demo's sliders).
//!
//! The file has the official demo's schema (`../shared/data/find-demo-model/latents.json`):
//!
//! ```text
//! { "shape": {"mean": [C], "V": [K][C], "stddev": [K]},  "pose": {…},  "tex": {…},
//!   "pose_examples": [ {"pose": ["T-Pose"], "pca": [K]}, … ] }
//! ```
//!
//! `V`'s rows are orthonormal principal directions, `stddev` the standard deviation of the
//! codes along each, and a pose example's `pca` its coordinates in units of σ: the code is
//! `mean + Σₖ pcaₖ·stddevₖ·Vₖ` ([`Distribution::at_sigma`]). `find-train import-onnx` reads
//! the official file; `find-train train` writes one computed from the trained code tables
//! ([`Latents::from_codes`]).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::codes::{Codes, Table};
use crate::error::{Error, Result};
use crate::io::write_text;
use crate::model::ModelConfig;

/// The distribution of one kind of code.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    /// The mean code.
    pub mean: Vec<f32>,
    /// Principal directions, one unit row of the code's length each, by decreasing σ.
    #[serde(rename = "V")]
    pub directions: Vec<Vec<f32>>,
    /// The standard deviation along each direction.
    pub stddev: Vec<f32>,
}

/// One pose example: its labels and its coordinates along the pose directions, in σ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseExample {
    /// The pose labels of the scan it came from.
    #[serde(default)]
    pub pose: Vec<String>,
    /// Coordinates along the pose directions, in units of their σ.
    pub pca: Vec<f32>,
}

/// `latents.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Latents {
    /// Shape codes.
    pub shape: Distribution,
    /// Pose codes (`None` for a T-pose-only model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<Distribution>,
    /// Texture codes.
    pub tex: Distribution,
    /// Pose examples (the official demo's slider presets; our training's scans).
    #[serde(default)]
    pub pose_examples: Vec<PoseExample>,
}

/// One kind's code prior (the one home of its formula, for `find-fit images` and stage 3 of
/// the trainer): `mean_k c_k²` with `c_k = v_k·(z − mean)/σ_k` over the directions whose σ
/// is positive; mean, unit directions and their σ in f64.
#[derive(Debug, Clone)]
pub struct KindPrior {
    mean: Vec<f64>,
    directions: Vec<Vec<f64>>,
    stddev: Vec<f64>,
}

impl KindPrior {
    /// The prior of a code distribution.
    pub fn of(d: &Distribution) -> KindPrior {
        let f = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
        KindPrior {
            mean: f(&d.mean),
            directions: d.directions.iter().map(|v| f(v)).collect(),
            stddev: f(&d.stddev),
        }
    }

    /// `mean_k c_k²` and its gradient, added into `grad` scaled by `w`.
    pub fn add(&self, z: &[f64], w: f64, grad: &mut [f64]) -> f64 {
        let usable: Vec<usize> = (0..self.directions.len()).filter(|&k| self.stddev[k] > 0.0).collect();
        if usable.is_empty() {
            return 0.0;
        }
        let n = usable.len() as f64;
        let mut value = 0.0;
        for &k in &usable {
            let (v, sd) = (&self.directions[k], self.stddev[k]);
            let c = v.iter().zip(z).zip(&self.mean).map(|((d, z), m)| d * (z - m)).sum::<f64>() / sd;
            value += c * c / n;
            for (g, d) in grad.iter_mut().zip(v) {
                *g += w * 2.0 * c / (sd * n) * d;
            }
        }
        value
    }
}

impl Distribution {
    /// Fails unless the sizes agree with a code of length `len` and every value is finite.
    fn check(&self, len: usize, what: &str) -> Result<()> {
        let bad = |m: String| Err(Error::invalid_data(format!("{what}: {m}")));
        if self.mean.len() != len {
            return bad(format!(
                "the mean has {} values; the network's {what} code has {len}",
                self.mean.len()
            ));
        }
        if self.directions.len() != self.stddev.len() {
            return bad(format!(
                "{} principal directions but {} standard deviations",
                self.directions.len(),
                self.stddev.len()
            ));
        }
        if let Some(k) = self.directions.iter().position(|v| v.len() != len) {
            return bad(format!(
                "principal direction {k} has {} values; the network's {what} code has {len}",
                self.directions[k].len()
            ));
        }
        let all = self.mean.iter().chain(self.directions.iter().flatten()).chain(&self.stddev);
        if all.clone().any(|v| !v.is_finite()) || self.stddev.iter().any(|&s| s < 0.0) {
            return bad("a value is not finite (or a standard deviation is negative)".into());
        }
        Ok(())
    }

    /// `mean + Σₖ sigmas[k]·stddev[k]·V[k]`: the code `sigmas` standard deviations along the
    /// principal directions from the mean. Fails when more offsets are given than there are
    /// directions.
    pub fn at_sigma(&self, sigmas: &[f32]) -> Result<Vec<f32>> {
        if sigmas.len() > self.directions.len() {
            return Err(Error::invalid_argument(format!(
                "{} offsets given, but the distribution has {} principal directions",
                sigmas.len(),
                self.directions.len()
            )));
        }
        let mut code = self.mean.clone();
        for ((s, sd), v) in sigmas.iter().zip(&self.stddev).zip(&self.directions) {
            for (c, d) in code.iter_mut().zip(v) {
                *c += s * sd * d;
            }
        }
        Ok(code)
    }

    /// The mean, principal directions and standard deviations of the rows of `table` (at
    /// most `max_directions`, and only those with variance), by PCA of the centred rows
    /// (eigen-decomposition of their Gram matrix; σ with the n − 1 normalisation).
    pub fn of_table(table: &Table, max_directions: usize) -> Distribution {
        let (n, c) = (table.rows(), table.width);
        let mean: Vec<f32> = table.mean();
        let x: Vec<f64> =
            (0..n).flat_map(|r| table.row(r).iter().zip(&mean).map(|(v, m)| (*v - *m) as f64)).collect();
        let mut gram = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let d: f64 = (0..c).map(|k| x[i * c + k] * x[j * c + k]).sum();
                gram[i * n + j] = d;
                gram[j * n + i] = d;
            }
        }
        let (values, vectors) = crate::geometry::symmetric_eigen_n(&gram, n);
        let total: f64 = values.iter().map(|v| v.max(0.0)).sum();
        let (mut directions, mut stddev) = (Vec::new(), Vec::new());
        for (k, &lambda) in values.iter().enumerate().take(max_directions) {
            if n < 2 || !(lambda > 1e-12 * total.max(1e-300)) {
                break;
            }
            // The direction in code space: Xᵀu / √λ (unit length for a unit u).
            let s = lambda.sqrt();
            let v: Vec<f32> = (0..c)
                .map(|j| ((0..n).map(|i| x[i * c + j] * vectors[i * n + k]).sum::<f64>() / s) as f32)
                .collect();
            directions.push(v);
            stddev.push((lambda / (n - 1) as f64).sqrt() as f32);
        }
        Distribution { mean, directions, stddev }
    }

    /// The coordinates of `code` along the principal directions, in units of σ.
    pub fn sigmas_of(&self, code: &[f32]) -> Vec<f32> {
        self.directions
            .iter()
            .zip(&self.stddev)
            .map(|(v, sd)| {
                let p: f32 = v.iter().zip(code).zip(&self.mean).map(|((d, c), m)| d * (c - m)).sum();
                if *sd > 0.0 {
                    p / sd
                } else {
                    0.0
                }
            })
            .collect()
    }
}

/// How many principal directions [`Latents::from_codes`] keeps at most.
pub const DIRECTIONS: usize = 10;

impl Latents {
    /// Reads `path` and checks it against `config`'s code sizes: every mean and direction
    /// of the code's length, one σ per direction, every value finite, pose examples with no
    /// more coordinates than there are pose directions.
    pub fn read(path: &Path, config: &ModelConfig) -> Result<Latents> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(e).with_path(path))?;
        Self::from_json(&text, config).map_err(|e| e.with_path(path))
    }

    /// [`Latents::read`] from the file's text.
    pub fn from_json(text: &str, config: &ModelConfig) -> Result<Latents> {
        let l: Latents =
            serde_json::from_str(text).map_err(|e| Error::parse(format!("latent statistics: {e}")))?;
        l.check(config).map_err(|e| e.with_fix("give the latents.json that came with this network"))?;
        Ok(l)
    }

    fn check(&self, config: &ModelConfig) -> Result<()> {
        self.shape.check(config.shape_code, "shape")?;
        self.tex.check(config.texture_code, "texture")?;
        match (&self.pose, config.pose_code) {
            (Some(p), n) if n > 0 => p.check(n, "pose")?,
            (None, 0) => {}
            (Some(_), _) => {
                return Err(Error::invalid_data("pose statistics for a model without a pose code"))
            }
            (None, n) => {
                return Err(Error::invalid_data(format!(
                    "no pose statistics, but the network has a pose code of {n}"
                )))
            }
        }
        let k = self.pose.as_ref().map_or(0, |p| p.directions.len());
        if let Some(i) =
            self.pose_examples.iter().position(|e| e.pca.len() > k || e.pca.iter().any(|v| !v.is_finite()))
        {
            return Err(Error::invalid_data(format!(
                "pose example {i} has {} coordinates (or one not finite); there are {k} pose directions",
                self.pose_examples[i].pca.len()
            )));
        }
        Ok(())
    }

    /// Writes the file (the official schema).
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string(self).map_err(|e| Error::invalid_data(e.to_string()))?;
        write_text(path, &(text + "\n"))
    }

    /// The statistics of a model's trained code tables; every scan becomes a pose example.
    pub fn from_codes(codes: &Codes) -> Latents {
        let pose = codes.pose.as_ref().map(|p| Distribution::of_table(p, DIRECTIONS));
        let pose_examples = match (&pose, &codes.pose) {
            (Some(d), Some(table)) => codes
                .index
                .scans
                .iter()
                .filter_map(|s| s.pose.map(|r| (s, r)))
                .map(|(s, r)| PoseExample { pose: s.pose_labels.clone(), pca: d.sigmas_of(table.row(r)) })
                .collect(),
            _ => Vec::new(),
        };
        Latents {
            shape: Distribution::of_table(&codes.shape, DIRECTIONS),
            pose,
            tex: Distribution::of_table(&codes.texture, DIRECTIONS),
            pose_examples,
        }
    }

    /// Pose example `k`'s code: `mean + Σ pcaᵢ·σᵢ·Vᵢ`.
    pub fn pose_example(&self, k: usize) -> Result<Vec<f32>> {
        let Some(pose) = &self.pose else {
            return Err(Error::invalid_argument("the model has no pose code"));
        };
        let Some(e) = self.pose_examples.get(k) else {
            return Err(Error::invalid_argument(format!(
                "there is no pose example {k}: the model has {} (0 to {})",
                self.pose_examples.len(),
                self.pose_examples.len().saturating_sub(1)
            )));
        };
        pose.at_sigma(&e.pca)
    }
}
