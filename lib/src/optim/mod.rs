//! The optimisers: one home for Adam's update rule and PyTorch's constants, over candle
//! variables and over plain `f64` parameters, and SGD with momentum.
//!
//! Adam is `torch.optim.Adam` with its defaults (β₁ = 0.9, β₂ = 0.999, ε = 1e-8, no weight
//! decay, `amsgrad=False`), step `t = 1, 2, …`:
//!
//! ```text
//! m ← β₁m + (1−β₁)g      v ← β₂v + (1−β₂)g²
//! θ ← θ − lr · (m / (1−β₁ᵗ)) / (√(v / (1−β₂ᵗ)) + ε)
//! ```
//!
//! - [`tensors`]: [`VarAdam`], over named candle variables (the network, the code tables,
//!   the parts network), its moments in the open so that a checkpoint holds them; f32, as
//!   the tensors are.
//! - [`params`]: [`Adam`] over a vector of `f64` parameters with a rate each (the image and
//!   part fits' codes and registration), [`Optimiser`] over `N` of them (registration's
//!   nine: Adam or SGD with momentum, [`OptimiserKind`]), and the learning-rate
//!   [`Schedule`]. Registration's gradient is written in closed form over nine numbers, so a
//!   candle graph would only wrap them in tensors.
//!
//! The two Adams compute the same rule in their own arithmetic (f32 tensors, f64 scalars)
//! and are each tested against the rule worked out by hand.

pub mod params;
pub mod tensors;

pub use params::{Adam, Optimiser, OptimiserKind, Schedule};
pub use tensors::VarAdam;

/// Adam's `β₁` (PyTorch default).
pub const ADAM_BETA1: f64 = 0.9;
/// Adam's `β₂` (PyTorch default).
pub const ADAM_BETA2: f64 = 0.999;
/// Adam's `ε` (PyTorch default).
pub const ADAM_EPS: f64 = 1e-8;

/// SGD's default momentum μ (the official stage 1's).
pub const SGD_MOMENTUM: f64 = 0.9;

/// Adam's hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    /// Learning rate.
    pub lr: f64,
    /// β₁.
    pub beta1: f64,
    /// β₂.
    pub beta2: f64,
    /// ε.
    pub eps: f64,
}

impl AdamConfig {
    /// PyTorch's defaults at learning rate `lr`.
    pub fn with_lr(lr: f64) -> Self {
        AdamConfig { lr, beta1: ADAM_BETA1, beta2: ADAM_BETA2, eps: ADAM_EPS }
    }
}
