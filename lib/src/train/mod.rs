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
//! - [`model_folder`]: the model folder (config, weights, frame, codes as NPY with a JSON index, log).
//! - [`latents`]: a model's code distribution (`latents.json`: mean, principal directions,
//!   σ, pose examples), read from the official file or computed from trained codes.
//! - [`sample`]: a model evaluated on a template at given codes, placed in the template's
//!   frame or onto a training scan: where the network's input frame is applied.
//! - [`adam`]: Adam over candle variables with its moments in the open, for checkpoints.

pub mod adam;
pub mod config;
pub mod dataset;
pub mod latents;
pub mod model_folder;
pub mod sample;
pub mod trainer;

pub use adam::{Adam, AdamConfig};
pub use config::{CodeInit, RegisterSettings, StageSettings, TrainConfig};
pub use dataset::{Annotations, CodeIndex, Entry, Footedness, Scan, Selection, Supervision};
pub use latents::{Distribution, Latents, PoseExample};
pub use model_folder::{Codes, CodesFile, NetworkInput, TemplateFrame, TrainedModel};
pub use sample::{CodeSet, Placement};
pub use trainer::{checkpoints, Data, Event, LogRow, Outcome, Plan, Position, Trainer};
