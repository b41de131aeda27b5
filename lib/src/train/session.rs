//! A run's folder over its life (`find-train train`, `find-train fit`): a fresh run refuses
//! a folder that holds a model, a resumed one reads its `train.json` back and restores the
//! last checkpoint; either way the data are loaded (bad scans left out on request) and the
//! run's `train.json` written before the first step.

use std::path::Path;

use super::config::{Overrides, TrainConfig};
use super::trainer::{checkpoints, Data, Trainer};
use crate::error::{Error, Result};

/// A run opened on its folder.
pub struct Opened {
    /// The trainer, restored from the last checkpoint when resumed and one exists.
    pub trainer: Trainer,
    /// The scans left out as unreadable (with `skip_bad`), each as its error says it.
    pub skipped: Vec<String>,
    /// What a person should be told: a stale `train.json` replaced, no checkpoint to resume.
    pub notes: Vec<String>,
}

/// Fails when `out` holds a model already (a checkpoint or trained weights): nothing is
/// overwritten silently. A folder holding only the `train.json` of a run that failed
/// before its first checkpoint is no model: `Some(note)` says it will be replaced.
pub fn check_fresh(out: &Path) -> Result<Option<String>> {
    if !checkpoints(out).is_empty() || out.join("weights.safetensors").exists() {
        return Err(Error::invalid_argument("the folder already holds a model")
            .with_path(out)
            .with_fix("add --resume to continue it, or choose another -o"));
    }
    Ok(out
        .join("train.json")
        .exists()
        .then(|| format!("{}: the train.json of a run that saved no checkpoint is replaced", out.display())))
}

/// The config of the run in `out` when it has one (`train.json`), with the data and
/// template given now (a template of another vertex count is refused when the checkpoint
/// is restored); `None` for a folder without one.
pub fn resumed_config(out: &Path, data: &Path, template: &Path) -> Result<Option<TrainConfig>> {
    let path = out.join("train.json");
    if !path.exists() {
        return Ok(None);
    }
    let mut c = TrainConfig::read(&path)?;
    c.data = data.to_path_buf();
    c.template = template.to_path_buf();
    Ok(Some(c))
}

/// A run's settings, and whether they are a resumed run's: `out`'s own when `resume` and it
/// holds a `train.json` ([`resumed_config`]) with the changes a resumed run takes
/// ([`Overrides::apply_resumed`]), else `fresh()`'s with every change ([`Overrides::apply`]).
pub fn settings(
    out: &Path,
    data: &Path,
    template: &Path,
    resume: bool,
    changes: &Overrides,
    fresh: impl FnOnce() -> Result<TrainConfig>,
) -> Result<(TrainConfig, bool)> {
    let resumed = if resume { resumed_config(out, data, template)? } else { None };
    match resumed {
        Some(mut c) => {
            changes.apply_resumed(&mut c)?;
            Ok((c, true))
        }
        None => {
            let mut c = fresh()?;
            changes.apply(&mut c)?;
            Ok((c, false))
        }
    }
}

/// The settings of a fresh training run from `stage` (`find-train train --stage`): a run
/// from stage 2 or 3 needs the earlier stages' folder, so with no `train.json` to resume
/// it is refused.
pub fn fresh_from_stage(
    out: &Path,
    data: &Path,
    template: &Path,
    stage: Option<usize>,
) -> Result<TrainConfig> {
    if let Some(s) = stage.filter(|&s| s > 1) {
        return Err(Error::invalid_argument(format!(
            "--stage {s} needs the earlier stages in this model folder, and it holds no train.json"
        ))
        .with_path(out)
        .with_fix("run without --stage, or --stage 1 first"));
    }
    Ok(TrainConfig::new(data.to_path_buf(), template.to_path_buf()))
}

/// Opens the run in `out`: a fresh one checked with [`check_fresh`], the data loaded
/// ([`Data::load_with`]), the trainer made by `make`, the last checkpoint restored when
/// `resume`, the folder created and `train.json` written.
pub fn open(
    out: &Path,
    config: TrainConfig,
    resume: bool,
    skip_bad: bool,
    make: impl FnOnce(TrainConfig, Data) -> Result<Trainer>,
) -> Result<Opened> {
    let mut notes = Vec::new();
    if !resume {
        notes.extend(check_fresh(out)?);
    }
    let (data, skipped) = Data::load_with(&config, skip_bad)?;
    let skipped = skipped.iter().map(|e| e.to_string()).collect();
    let mut trainer = make(config, data)?;
    if resume {
        match checkpoints(out).last() {
            Some((_, dir)) => trainer.restore(dir)?,
            None => notes.push(format!("{}: no checkpoint yet, starting afresh", out.display())),
        }
    }
    std::fs::create_dir_all(out)
        .map_err(|e| Error::io(e).with_path(out).with_fix("check that the folder can be created"))?;
    crate::io::write_text(&out.join("train.json"), &(trainer.config.to_json() + "\n"))?;
    Ok(Opened { trainer, skipped, notes })
}
