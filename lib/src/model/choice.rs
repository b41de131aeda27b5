//! Which codes to evaluate a model at: the kind of code ([`CodeKind`], one name for
//! shape, pose and texture everywhere) and where the values of one kind come from
//! ([`CodeChoice`]: an NPY file, σ offsets along the principal directions of the model's
//! code distribution, its pose examples, or its mean). `find-train sample` and the package
//! choose codes through [`TrainedModel::code_sets`].

use std::path::Path;

use super::latents::{Distribution, Latents};
use super::{CodeSet, ModelConfig, TrainedModel};
use crate::error::{Error, Result};

/// A kind of code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CodeKind {
    /// The shape code.
    Shape,
    /// The pose code (of length 0 in a T-pose-only model).
    Pose,
    /// The texture code.
    Texture,
}

impl CodeKind {
    /// Every kind, in the order the files and the network take them.
    pub const ALL: [CodeKind; 3] = [CodeKind::Shape, CodeKind::Pose, CodeKind::Texture];

    /// Its name (`shape`, `pose`, `texture`), as file names and flags spell it.
    pub fn name(self) -> &'static str {
        match self {
            CodeKind::Shape => "shape",
            CodeKind::Pose => "pose",
            CodeKind::Texture => "texture",
        }
    }

    /// Its length in a model of `config`.
    pub fn width(self, config: &ModelConfig) -> usize {
        match self {
            CodeKind::Shape => config.shape_code,
            CodeKind::Pose => config.pose_code,
            CodeKind::Texture => config.texture_code,
        }
    }

    /// Its values in `codes`.
    pub fn of(self, codes: &CodeSet) -> &[f32] {
        match self {
            CodeKind::Shape => &codes.shape,
            CodeKind::Pose => &codes.pose,
            CodeKind::Texture => &codes.texture,
        }
    }

    /// Its distribution in `latents` (`None`: a model without a pose code has no pose one).
    pub fn distribution(self, latents: &Latents) -> Option<&Distribution> {
        match self {
            CodeKind::Shape => Some(&latents.shape),
            CodeKind::Pose => latents.pose.as_ref(),
            CodeKind::Texture => Some(&latents.tex),
        }
    }
}

/// Where the codes of one kind come from: the first given of an NPY file, σ offsets (one
/// code per list) and pose examples (one code each, after the σ offsets); none given, the
/// mean.
#[derive(Debug, Clone, Default)]
pub struct CodeChoice<'a> {
    /// An NPY of one code (`[L]`) or of N (`[N, L]`).
    pub file: Option<&'a Path>,
    /// σ offsets along the leading principal directions, one list per code.
    pub sigmas: Vec<Vec<f32>>,
    /// Pose examples by index (pose codes only).
    pub examples: Vec<usize>,
}

impl CodeChoice<'_> {
    /// True when it names no code (the kind's mean is then taken).
    pub fn is_empty(&self) -> bool {
        self.file.is_none() && self.sigmas.is_empty() && self.examples.is_empty()
    }
}

/// Reads codes of length `width` from an NPY of shape `[width]` (one code) or
/// `[N, width]`; every value finite. `what` names the kind in messages.
pub fn read_code_rows(path: &Path, width: usize, what: &str) -> Result<Vec<Vec<f32>>> {
    let a = crate::io::read_npy(path)?;
    let rows = match a.shape.as_slice() {
        [l] if *l == width => 1,
        [n, l] if *l == width && *n > 0 => *n,
        s => {
            return Err(Error::invalid_data(format!(
                "the {what} codes have shape {s:?}; this model needs [{width}] or [N, {width}]"
            ))
            .with_path(path))
        }
    };
    let values = a.to_f32_vec().map_err(|e| e.with_path(path))?;
    if values.iter().any(|v| !v.is_finite()) {
        return Err(
            Error::invalid_data(format!("the {what} codes hold a value that is not finite")).with_path(path)
        );
    }
    Ok(values.chunks(width).take(rows).map(<[f32]>::to_vec).collect())
}

/// σ offsets as a flag spells them (`1,-0.5`).
fn spelled(sigmas: &[f32]) -> String {
    sigmas.iter().map(f32::to_string).collect::<Vec<_>>().join(",")
}

impl TrainedModel {
    /// The codes of `kind` that `choice` names (see [`CodeChoice`]). A T-pose-only model
    /// takes no pose code: one empty code, or an error when one was given.
    pub fn codes_of(&self, kind: CodeKind, choice: &CodeChoice) -> Result<Vec<Vec<f32>>> {
        let width = kind.width(&self.config);
        if width == 0 {
            if !choice.is_empty() {
                return Err(Error::invalid_argument(format!(
                    "this model is T-pose only: it takes no {} code",
                    kind.name()
                ))
                .with_fix("leave out the pose code, or sample a model trained with poses"));
            }
            return Ok(vec![Vec::new()]);
        }
        if let Some(p) = choice.file {
            return read_code_rows(p, width, kind.name());
        }
        if choice.sigmas.is_empty() && choice.examples.is_empty() {
            return Ok(vec![kind.of(&self.mean_codes()?).to_vec()]);
        }
        let l = self.latents()?;
        let dist = kind.distribution(l).expect("a model with a pose code has pose statistics");
        let mut out = Vec::new();
        for s in &choice.sigmas {
            let at = |e: Error| e.at(format!("the {} σ offsets {}", kind.name(), spelled(s)));
            out.push(dist.at_sigma(s).map_err(at)?);
        }
        for &k in &choice.examples {
            out.push(l.pose_example(k).map_err(|e| e.at(format!("pose example {k}")))?);
        }
        Ok(out)
    }

    /// The code sets that three choices name: each kind gives one code or N, and one code
    /// goes with every one of the others' N (N sets in all).
    pub fn code_sets(
        &self,
        shape: &CodeChoice,
        pose: &CodeChoice,
        texture: &CodeChoice,
    ) -> Result<Vec<CodeSet>> {
        let s = self.codes_of(CodeKind::Shape, shape)?;
        let p = self.codes_of(CodeKind::Pose, pose)?;
        let t = self.codes_of(CodeKind::Texture, texture)?;
        let n = s.len().max(p.len()).max(t.len());
        for (kind, l) in [(CodeKind::Shape, s.len()), (CodeKind::Pose, p.len()), (CodeKind::Texture, t.len())]
        {
            if l != 1 && l != n {
                return Err(Error::invalid_argument(format!(
                    "the codes given hold different numbers of codes ({}: {l}, others: {n})",
                    kind.name()
                ))
                .with_fix("give one code of a kind, or as many as of the others"));
            }
        }
        let pick = |v: &[Vec<f32>], i: usize| v[if v.len() == 1 { 0 } else { i }].clone();
        Ok((0..n).map(|i| CodeSet { shape: pick(&s, i), pose: pick(&p, i), texture: pick(&t, i) }).collect())
    }
}
