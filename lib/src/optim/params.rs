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
    for i in 0..theta.len() {
        adam_one(step, &mut m[i], &mut v[i], &mut theta[i], g[i], lr(i));
    }
}

/// Adam's update of one parameter at its step `step` (1-based).
#[inline]
fn adam_one(step: u32, m: &mut f64, v: &mut f64, theta: &mut f64, g: f64, lr: f64) {
    let k = step as i32;
    let bc1 = 1.0 - ADAM_BETA1.powi(k);
    let bc2 = 1.0 - ADAM_BETA2.powi(k);
    *m = ADAM_BETA1 * *m + (1.0 - ADAM_BETA1) * g;
    *v = ADAM_BETA2 * *v + (1.0 - ADAM_BETA2) * g * g;
    let denom = v.sqrt() / bc2.sqrt() + ADAM_EPS;
    *theta -= lr / bc1 * *m / denom;
}

/// Adam over any number of parameters, each with its own learning rate (the fits'
/// optimiser: codes and registration in one vector). The same update as [`Optimiser`],
/// with a step count per parameter: a parameter at rate 0 is held, not stepped (its moments
/// and count stay where they are), as a parameter left out of a PyTorch optimiser's groups.
/// A fit that frees its codes after registration-only steps starts their Adam fresh, and
/// their gradients are not needed while they are held.
#[derive(Debug, Clone)]
pub struct Adam {
    steps: Vec<u32>,
    m: Vec<f64>,
    v: Vec<f64>,
}

impl Adam {
    /// Fresh state for `n` parameters.
    pub fn new(n: usize) -> Adam {
        Adam { steps: vec![0; n], m: vec![0.0; n], v: vec![0.0; n] }
    }

    /// One update; `lr[i]` is parameter `i`'s rate (0 holds it: not stepped).
    pub fn step(&mut self, theta: &mut [f64], g: &[f64], lr: &[f64]) {
        assert!(theta.len() == self.m.len() && g.len() == theta.len() && lr.len() == theta.len());
        for i in 0..theta.len() {
            if lr[i] != 0.0 {
                self.steps[i] += 1;
                adam_one(self.steps[i], &mut self.m[i], &mut self.v[i], &mut theta[i], g[i], lr[i]);
            }
        }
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

    /// A parameter held at rate 0 for some steps, then freed, moves as a fresh Adam would
    /// from there (its first step exactly its rate, as PyTorch's first step), whatever
    /// gradients it was given while held; the parameter stepped all along is unaffected.
    #[test]
    fn a_held_parameter_starts_fresh_when_freed() {
        let mut adam = Adam::new(2);
        let mut fresh = Optimiser::<1>::new(OptimiserKind::Adam);
        let mut alone = Optimiser::<1>::new(OptimiserKind::Adam);
        let (mut x, mut y, mut z) = ([1.0, 1.0], [1.0], [1.0]);
        for step in 0..20 {
            let held = step < 8;
            let g = [2.0 * x[0], if held { 1e3 } else { 2.0 * x[1] }];
            adam.step(&mut x, &g, &[0.1, if held { 0.0 } else { 0.1 }]);
            let gz = 2.0 * z[0];
            alone.step(&mut z, &[gz], 0.1);
            if held {
                assert_eq!(x[1], 1.0, "held at step {step}");
            } else {
                let g = 2.0 * y[0];
                fresh.step(&mut y, &[g], 0.1);
                assert!((x[1] - y[0]).abs() < 1e-15, "step {step}: {} against a fresh Adam's {}", x[1], y[0]);
            }
            assert!((x[0] - z[0]).abs() < 1e-15);
        }
        assert!((1.0 - 0.1 - y[0]).abs() > 0.1, "it went on moving");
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
