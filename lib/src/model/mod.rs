//! The FIND network: a coordinate-based MLP that maps a template point and three codes
//! (shape, pose, texture) to a displacement and a colour (paper §3.2).
//!
//! - [`config`]: the architecture as a JSON config ([`ModelConfig`]), expressing both the
//!   paper's text (positional encoding γ with N frequencies, tanh) and the official code's
//!   variant (Gaussian Fourier features with a fixed B and the raw input, ReLU trunk), which
//!   the trained demo network uses.
//! - [`network`]: the network as a candle module ([`Network`]), with weights in safetensors
//!   under names documented there. `scripts/onnx_to_safetensors.py` converts the official
//!   `model.onnx` into a config and weights (docs/find-model.md).
//! - [`onnx`]: the official demo `model.onnx` read in Rust (a minimal protobuf reader, the
//!   same graph checks as the Python converter) into a config and weights.
//! - [`ops`]: hand-written CPU kernels as candle custom ops (a fast tanh with its backward,
//!   a fused Linear + activation).
//! - [`chain`]: a chain of fused layers as one candle node with a hand-written backward.
//!
//! The trained model, the layer fitting, parts, training and the package share:
//!
//! - [`choice`]: the kind of a code ([`CodeKind`]) and which codes to evaluate the model
//!   at ([`CodeChoice`]: a file, σ offsets, pose examples, the mean);
//! - [`codes`]: which foot a scan is ([`Footedness`]), how its codes are tied
//!   ([`Supervision`]), the code tables and their index ([`Codes`]);
//! - [`folder`]: the model folder (config, weights, frame, codes, log) as
//!   [`TrainedModel`];
//! - [`latents`]: a model's code distribution (`latents.json`: mean, principal directions,
//!   σ, pose examples), read from the official file or computed from trained codes;
//! - [`sample`]: a model evaluated on a template at given codes, placed in the template's
//!   frame or onto a training scan: where the network's input frame is applied.

pub mod chain;
pub mod choice;
pub mod codes;
pub mod config;
pub mod folder;
pub mod init;
pub mod latents;
pub mod network;
pub mod onnx;
pub mod ops;
pub mod sample;

pub use choice::{CodeChoice, CodeKind};
pub use config::{Activation, Encoding, ModelChanges, ModelConfig};
pub use folder::{
    Codes, CodesFile, Footedness, NetworkInput, ScanCodes, Supervision, TemplateFrame, TrainedModel,
};
pub use latents::{Distribution, Latents, PoseExample};
pub use network::{Head, Network, Output, Prepared};
pub use onnx::{import_onnx, import_onnx_to_dir};
pub use sample::{CodeSet, OnTemplate, Placement};
