//! Adam and SGD with momentum over plain `f64` parameters, and the learning-rate schedule.
//!
//! Registration has nine scalars whose gradient is written in closed form (see
//! `register/mod.rs`); the image and part fits chain their gradients by hand too. Both
//! optimisers follow PyTorch's update rules exactly, so that runs can be compared with the
//! official code:
//!
//! - **Adam**: the rule of [`crate::optim`], written `θ ← θ − (lr / (1−β₁ᵏ)) · m / (√v /
//!   √(1−β₂ᵏ) + ε)`;
//! - **SGD with momentum** (`torch.optim.SGD(momentum=μ)`, no dampening, not Nesterov):
//!   `b ← g` on the first step, then `b ← μb + g`; `θ ← θ − lr·b` (the official stage 1
//!   uses `μ = 0.9`, `lr = 1e-5` on a loss weighted by 1e4).

use super::{ADAM_BETA1, ADAM_BETA2, ADAM_EPS};

/// Which optimiser, with its own constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OptimiserKind {
    /// Adam with PyTorch's default betas and epsilon.
    Adam,
    /// SGD with momentum `μ`.
    Sgd {
        /// The momentum `μ` (the official code uses 0.9).
        momentum: f64,
    },
}

impl OptimiserKind {
    /// `adam` or `sgd`.
    pub fn name(&self) -> &'static str {
        match self {
            OptimiserKind::Adam => "adam",
            OptimiserKind::Sgd { .. } => "sgd",
        }
    }
}

/// The state of one optimiser over `N` parameters.
#[derive(Debug, Clone)]
pub struct Optimiser<const N: usize> {
    kind: OptimiserKind,
    step: u32,
    m: [f64; N],
    v: [f64; N],
}

impl<const N: usize> Optimiser<N> {
    /// A fresh optimiser (zero moments, step 0).
    pub fn new(kind: OptimiserKind) -> Self {
        Optimiser { kind, step: 0, m: [0.0; N], v: [0.0; N] }
    }

    /// How many steps have been taken.
    pub fn steps(&self) -> u32 {
        self.step
    }

    /// One update of `theta` against gradient `g` with learning rate `lr`.
    pub fn step(&mut self, theta: &mut [f64; N], g: &[f64; N], lr: f64) {
        self.step += 1;
        match self.kind {
            OptimiserKind::Adam => adam_update(self.step, &mut self.m, &mut self.v, theta, g, |_| lr),
            OptimiserKind::Sgd { momentum } => {
                for i in 0..N {
                    self.m[i] = if self.step == 1 { g[i] } else { momentum * self.m[i] + g[i] };
                    theta[i] -= lr * self.m[i];
                }
            }
        }
    }
}

/// One Adam update (PyTorch's form) at step `step` (1-based) of `theta` against `g`, with a
/// learning rate per parameter.
fn adam_update(
    step: u32,
    m: &mut [f64],
    v: &mut [f64],
    theta: &mut [f64],
    g: &[f64],
    lr: impl Fn(usize) -> f64,
) {
    let k = step as i32;
    let bc1 = 1.0 - ADAM_BETA1.powi(k);
    let bc2 = 1.0 - ADAM_BETA2.powi(k);
    for i in 0..theta.len() {
        m[i] = ADAM_BETA1 * m[i] + (1.0 - ADAM_BETA1) * g[i];
        v[i] = ADAM_BETA2 * v[i] + (1.0 - ADAM_BETA2) * g[i] * g[i];
        let denom = v[i].sqrt() / bc2.sqrt() + ADAM_EPS;
        theta[i] -= lr(i) / bc1 * m[i] / denom;
    }
}

/// Adam over any number of parameters, each with its own learning rate (the fits'
/// optimiser: codes and registration in one vector). The same update as [`Optimiser`].
#[derive(Debug, Clone)]
pub struct Adam {
    step: u32,
    m: Vec<f64>,
    v: Vec<f64>,
}

impl Adam {
    /// Fresh state for `n` parameters.
    pub fn new(n: usize) -> Adam {
        Adam { step: 0, m: vec![0.0; n], v: vec![0.0; n] }
    }

    /// One update; `lr[i]` is parameter `i`'s rate (0 holds it fixed).
    pub fn step(&mut self, theta: &mut [f64], g: &[f64], lr: &[f64]) {
        assert!(theta.len() == self.m.len() && g.len() == theta.len() && lr.len() == theta.len());
        self.step += 1;
        adam_update(self.step, &mut self.m, &mut self.v, theta, g, |i| lr[i]);
    }
}

/// How the learning rate changes over a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Schedule {
    /// The same rate throughout (the official code).
    Constant,
    /// Cosine decay from `lr` at the first step to `lr / 100` at the last, so the
    /// resampling noise averages out at the end.
    #[default]
    Cosine,
}

impl Schedule {
    /// `constant` or `cosine`.
    pub fn name(self) -> &'static str {
        match self {
            Schedule::Constant => "constant",
            Schedule::Cosine => "cosine",
        }
    }

    /// The rate at step `k` of `n` (0-based).
    pub fn lr(self, lr: f64, k: usize, n: usize) -> f64 {
        match self {
            Schedule::Constant => lr,
            Schedule::Cosine => {
                let t = if n > 1 { k as f64 / (n - 1) as f64 } else { 1.0 };
                let lo = lr * 0.01;
                lo + 0.5 * (lr - lo) * (1.0 + (std::f64::consts::PI * t).cos())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_matches_pytorch_by_hand() {
        // torch.optim.Adam([x], lr=0.1) on f(x) = x² from x = 1: the first step moves by
        // exactly lr (m̂/√v̂ = 1); values below were worked out from PyTorch's formulas.
        let mut o = Optimiser::<1>::new(OptimiserKind::Adam);
        let mut x = [1.0];
        let g = 2.0 * x[0];
        o.step(&mut x, &[g], 0.1);
        assert!((x[0] - 0.9).abs() < 1e-7, "{}", x[0]);
        // Second step: g = 1.8, m = 0.9·0.2 + 0.18 = 0.36, v = 0.999·0.004 + 0.001·3.24 = 0.007236.
        let (x1, g) = (x[0], 2.0 * x[0]);
        o.step(&mut x, &[g], 0.1);
        let (m, v) = (0.9 * 0.2 + 0.1 * g, 0.999 * 0.004 + 0.001 * g * g);
        let want = x1 - 0.1 / (1.0 - 0.81) * m / (v.sqrt() / (1.0f64 - 0.998001).sqrt() + 1e-8);
        assert!((x[0] - want).abs() < 1e-12);
        // And it minimises.
        for _ in 0..500 {
            let g = 2.0 * x[0];
            o.step(&mut x, &[g], 0.05);
        }
        assert!(x[0].abs() < 0.05, "{}", x[0]);
    }

    #[test]
    fn sgd_momentum_matches_pytorch() {
        let mut o = Optimiser::<1>::new(OptimiserKind::Sgd { momentum: 0.9 });
        let mut x = [1.0];
        o.step(&mut x, &[2.0], 0.1); // b = 2, x = 0.8
        assert!((x[0] - 0.8).abs() < 1e-12);
        o.step(&mut x, &[1.6], 0.1); // b = 0.9·2 + 1.6 = 3.4, x = 0.46
        assert!((x[0] - 0.46).abs() < 1e-12);
    }

    #[test]
    fn cosine_schedule_ends_at_a_hundredth() {
        assert_eq!(Schedule::Cosine.lr(1.0, 0, 10), 1.0);
        assert!((Schedule::Cosine.lr(1.0, 9, 10) - 0.01).abs() < 1e-12);
        assert_eq!(Schedule::Constant.lr(0.3, 5, 10), 0.3);
    }
}
