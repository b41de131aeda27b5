//! Training the FIND model (paper §3.4–3.5): the dataset, the three stages, checkpoints,
//! the model folder.
//!
//! - [`dataset`]: a Foot3D-layout folder (annotation JSON, OBJ + MTL + PNG per scan), the
//!   pose label vectors, selections (held-out feet, T-pose only) and the code index of
//!   each level of supervision.
//! - [`config`]: the training config (`train.json`): seed, supervision, loss weights,
//!   samples, stages.
//! - [`trainer`]: stage 1 (registration), stage 2 (network + codes), stage 3 (codes only,
//!   also how held-out scans are fitted), checkpoints and resuming.
//! - [`session`]: a run's folder: fresh or resumed, data loaded, `train.json` written.
//!
//! The trained model that training writes (its folder, code tables, code distribution and
//! sampling) is [`crate::model`]'s: fitting, parts and the package read it there without
//! going through training. Its old paths here (`train::model_folder`, `train::latents`,
//! `train::sample`) stay as re-exports.

pub mod config;
pub mod dataset;
pub mod session;
pub mod trainer;

pub use crate::model::{folder as model_folder, latents, sample};

pub use crate::model::{
    CodeSet, Codes, CodesFile, Distribution, Latents, NetworkInput, Placement, PoseExample,
};
pub use crate::model::{TemplateFrame, TrainedModel};
pub use config::{CodeInit, Overrides, RegisterSettings, StageSettings, TrainConfig};
pub use dataset::{Annotations, CodeIndex, Entry, Footedness, Scan, Selection, Supervision};
pub use trainer::{checkpoints, Data, Event, LogRow, Outcome, Plan, Position, Trainer};
