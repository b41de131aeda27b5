//! Adam over candle variables, with its state in the open ([`VarAdam`]).
//!
//! candle-nn's `AdamW` keeps its moments and step count private, so a checkpoint could not
//! hold them and a resumed run would restart the moment estimates (and differ from an
//! uninterrupted one). The update is the module's rule ([`crate::optim`]).
//!
//! A variable with no gradient in a step is left alone, moments included (PyTorch skips a
//! parameter whose `.grad` is `None`). A code table is one variable, so its rows that a
//! batch did not use get a zero gradient and still move by their momentum, as in the
//! official code.

use std::collections::HashMap;

use candle_core::backprop::GradStore;
use candle_core::{Tensor, Var};

use super::AdamConfig;
use crate::error::{Error, Result};

/// Adam over named variables.
#[derive(Debug)]
pub struct VarAdam {
    /// The hyper-parameters.
    pub config: AdamConfig,
    /// Steps taken (t in the bias corrections).
    pub step: u64,
    vars: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

impl VarAdam {
    /// Adam over `vars` (name, variable), moments zero.
    pub fn new(vars: Vec<(String, Var)>, config: AdamConfig) -> Result<Self> {
        let zeros = |v: &Var| v.as_tensor().zeros_like().map_err(Error::from);
        let m = vars.iter().map(|(_, v)| zeros(v)).collect::<Result<Vec<_>>>()?;
        let v = vars.iter().map(|(_, v)| zeros(v)).collect::<Result<Vec<_>>>()?;
        Ok(VarAdam { config, step: 0, vars, m, v })
    }

    /// The variables, in order.
    pub fn vars(&self) -> &[(String, Var)] {
        &self.vars
    }

    /// One step with the gradients in `grads`.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step += 1;
        let c = self.config;
        let t = self.step as i32;
        let bc1 = 1.0 - c.beta1.powi(t);
        let bc2 = 1.0 - c.beta2.powi(t);
        for (i, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            // A gradient carries the backward graph (it was computed from the variables):
            // moments built on it would keep every step's graph alive, ~0.5 GB a step at
            // 100K-face scans. Detached, each step's graph is freed with its loss.
            let g = &g.detach();
            let run = || -> candle_core::Result<(Tensor, Tensor)> {
                let m = ((&self.m[i] * c.beta1)? + (g * (1.0 - c.beta1))?)?;
                let v = ((&self.v[i] * c.beta2)? + (g.sqr()? * (1.0 - c.beta2))?)?;
                let denom = ((&v / bc2)?.sqrt()? + c.eps)?;
                let update = ((&m / bc1)? / denom)?;
                var.set(&(var.as_tensor() - (update * c.lr)?)?)?;
                Ok((m, v))
            };
            let (m, v) = run()?;
            self.m[i] = m.detach();
            self.v[i] = v.detach();
        }
        Ok(())
    }

    /// The moments as named tensors (`{prefix}m.{name}`, `{prefix}v.{name}`), for a checkpoint.
    pub fn state(&self, prefix: &str) -> HashMap<String, Tensor> {
        let mut out = HashMap::new();
        for (i, (name, _)) in self.vars.iter().enumerate() {
            out.insert(format!("{prefix}m.{name}"), self.m[i].clone());
            out.insert(format!("{prefix}v.{name}"), self.v[i].clone());
        }
        out
    }

    /// Restores the moments saved by [`VarAdam::state`] and the step count. Fails, naming
    /// the tensor, when one is missing or has the wrong shape.
    pub fn restore(&mut self, tensors: &HashMap<String, Tensor>, prefix: &str, step: u64) -> Result<()> {
        for (i, (name, var)) in self.vars.iter().enumerate() {
            for (which, slot) in [("m", &mut self.m[i]), ("v", &mut self.v[i])] {
                let key = format!("{prefix}{which}.{name}");
                let Some(t) = tensors.get(&key) else {
                    return Err(Error::invalid_data(format!(
                        "the checkpoint has no optimiser state '{key}'"
                    )));
                };
                if t.dims() != var.dims() {
                    return Err(Error::invalid_data(format!(
                        "optimiser state '{key}' is {:?}, the variable is {:?}",
                        t.dims(),
                        var.dims()
                    )));
                }
                *slot = t.clone();
            }
        }
        self.step = step;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn matches_hand_computed_pytorch_adam_steps() {
        // Minimise (x − 3)² from x = 0 with lr 0.1, against the update written out in f64.
        let x = Var::from_tensor(&Tensor::new(&[0.0f32], &Device::Cpu).unwrap()).unwrap();
        let mut adam = VarAdam::new(vec![("x".into(), x.clone())], AdamConfig::with_lr(0.1)).unwrap();
        let (mut xr, mut m, mut v) = (0.0f64, 0.0f64, 0.0f64);
        for t in 1..=5 {
            let loss = (x.as_tensor() - 3.0).unwrap().sqr().unwrap().sum_all().unwrap();
            adam.step(&loss.backward().unwrap()).unwrap();
            let g = 2.0 * (xr - 3.0);
            m = 0.9 * m + 0.1 * g;
            v = 0.999 * v + 0.001 * g * g;
            xr -= 0.1 * (m / (1.0 - 0.9f64.powi(t))) / ((v / (1.0 - 0.999f64.powi(t))).sqrt() + 1e-8);
            let got = x.as_tensor().to_vec1::<f32>().unwrap()[0] as f64;
            assert!((got - xr).abs() < 1e-6, "step {t}: {got} vs {xr}");
        }
        assert!((xr - 0.5).abs() < 0.1, "five steps of about lr each: {xr}");
        // The state round-trips.
        let state = adam.state("adam.");
        let mut b = VarAdam::new(vec![("x".into(), x.clone())], AdamConfig::with_lr(0.1)).unwrap();
        b.restore(&state, "adam.", adam.step).unwrap();
        assert_eq!(b.step, 5);
        assert!(b.restore(&HashMap::new(), "adam.", 3).is_err());
    }

    /// The moments hold values, not graphs: a gradient computed from the variables carries
    /// the backward graph, and moments built on it kept every step's graph alive (find-train
    /// grew by ~0.5 GB a step at 100K-face scans, issue 22).
    #[test]
    fn moments_keep_no_graph_from_step_to_step() {
        let w = Var::from_tensor(&Tensor::new(&[1.0f32, 2.0], &Device::Cpu).unwrap()).unwrap();
        let x = Var::from_tensor(&Tensor::new(&[0.5f32, -1.0], &Device::Cpu).unwrap()).unwrap();
        let mut adam = VarAdam::new(vec![("x".into(), x.clone())], AdamConfig::with_lr(0.1)).unwrap();
        for _ in 0..3 {
            // The gradient of x depends on w (a variable): it tracks ops.
            let loss = (x.as_tensor() * w.as_tensor()).unwrap().sqr().unwrap().sum_all().unwrap();
            let grads = loss.backward().unwrap();
            assert!(grads.get(x.as_tensor()).unwrap().track_op(), "the test needs a graph-carrying gradient");
            adam.step(&grads).unwrap();
            assert!(!adam.m[0].track_op() && !adam.v[0].track_op(), "a moment keeps the step's graph");
        }
    }
}
