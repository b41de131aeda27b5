//! `find-train fit`: a model trained by `find-train train` fitted to a dataset folder of
//! held-out scans, its network frozen: stage 3 of training on new data ([`fit_trainer`]).

use std::path::Path;

use candle_core::Device;
use glam::Vec3;

use super::scan::fit_trainer;
use crate::error::{Error, Result};
use crate::model::{NetworkInput, TrainedModel};
use crate::train::{Data, Selection, Supervision, TrainConfig, Trainer};

/// The config of a held-out fit: the trained model's own settings (its `train.json`, else
/// the defaults) on the new data and template, every scan selected, the codes tied per
/// identity where the model tied them per pose (held-out poses have no labels), T-pose
/// scans only for a model trained on T-poses only (`--tpose-only`; without a train.json, a
/// model without a pose code), every match kept and no code prior (the fit's own choices:
/// `find-train fit --trim`, `--weight-prior`).
pub fn held_out_config(model: &TrainedModel, data: &Path, template: &Path) -> Result<TrainConfig> {
    let base = model.dir.join("train.json");
    let (mut c, tposes) = if base.is_file() {
        let c = TrainConfig::read(&base)?;
        let tposes = c.selection.tpose_only;
        (c, tposes)
    } else {
        (TrainConfig::new(data.to_path_buf(), template.to_path_buf()), model.config.pose_code == 0)
    };
    c.data = data.to_path_buf();
    c.template = template.to_path_buf();
    c.selection = Selection::default();
    c.chamfer_trim = 0.0;
    c.code_prior = 0.0;
    if c.supervision == Supervision::Pose {
        c.supervision = Supervision::Identity;
    }
    c.selection.tpose_only = tposes;
    Ok(c)
}

/// The trainer of a held-out fit: fails for a network that reads template points raw (an
/// imported one: its codes were never trained here) and for a template outside the model's
/// frame; else [`fit_trainer`].
pub fn held_out_trainer(
    model: &TrainedModel,
    config: TrainConfig,
    data: Data,
    device: &Device,
) -> Result<Trainer> {
    if model.frame.network_input != NetworkInput::Centred {
        return Err(Error::invalid_argument(
            "the network reads template points raw (an imported network); find-train fit refines codes of \
             networks trained by find-train (centred input)",
        )
        .with_path(&model.dir)
        .with_fix("give a model folder written by find-train train"));
    }
    // The template back in its file's frame, to hold against the model's.
    let mut t = data.template.clone();
    for p in &mut t.positions {
        *p += Vec3::from_array(data.frame.offset);
    }
    model.frame.check(&t, &config.template)?;
    fit_trainer(model, config, data, device)
}
