//! Seeded initial weights for training a [`Network`](super::Network).
//!
//! candle's CPU random generator cannot be seeded, so the weights are drawn here from
//! `rand`'s `StdRng::seed_from_u64(seed)` into a [`VarMap`] under the names of the weight
//! table in [`network`](super::network); [`Network::new`](super::Network::new) then takes
//! them from `VarBuilder::from_varmap`.
//!
//! The draw follows the official code (`../shared/reference/find-code.md` §1.5): every
//! Linear layer gets PyTorch's default initialisation, weight and bias both uniform in
//! `[−1/√fan_in, 1/√fan_in]` (kaiming-uniform with a = √5 gives exactly that bound for the
//! weight), and the displacement head's output layer is zeroed, weight and bias, so an
//! untrained network displaces nothing and stage 1 registers the bare template. For
//! Gaussian Fourier features, `encoding.b` is drawn N(0, σ²) (a fixed matrix: the trainer
//! never updates it, see [`is_trainable`]); the official network's own B comes with its
//! converted weights instead.
//!
//! The layers are drawn in a fixed order (trunk 0…, displacement 0…, colour 0…, each
//! weight then bias, row-major), so a seed gives the same network on every machine.

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::VarMap;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::config::{Encoding, ModelConfig};
use crate::error::Result;

/// Whether the trainer updates the variable `name` (every weight and bias, not the fixed
/// encoding matrix `encoding.b`).
pub fn is_trainable(name: &str) -> bool {
    name != "encoding.b"
}

/// The names, shapes `[out, in]` and whether each is the zeroed displacement output, of
/// every Linear layer of `config`, in drawing order.
fn layers(config: &ModelConfig) -> Vec<(String, usize, usize, bool)> {
    let c = config;
    let mut out = Vec::new();
    let mut inp = c.encoding.output_dim();
    for i in 0..c.trunk_layers {
        out.push((format!("trunk.{i}"), c.width, inp, false));
        inp = c.width;
    }
    for (name, first) in [("displacement", c.displacement_input()), ("colour", c.colour_input())] {
        let mut inp = first;
        for i in 0..c.head_layers {
            out.push((format!("{name}.{i}"), c.width, inp, false));
            inp = c.width;
        }
        out.push((format!("{name}.{}", c.head_layers), 3, inp, name == "displacement"));
    }
    out
}

/// A standard normal draw (Box–Muller; `rand_distr` is not a dependency for one use).
fn normal(rng: &mut StdRng) -> f32 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// Draws the initial weights of `config` from `seed` into a new [`VarMap`] on `device`
/// (f32), named as [`Network::new`](super::Network::new) expects.
pub fn init_weights(config: &ModelConfig, seed: u64, device: &Device) -> Result<VarMap> {
    config.validate()?;
    let mut rng = StdRng::seed_from_u64(seed);
    let varmap = VarMap::new();
    let add = |name: String, values: Vec<f32>, shape: &[usize]| -> Result<()> {
        let t = Tensor::from_vec(values, shape, device)?;
        let v = Var::from_tensor(&t)?;
        varmap.data().lock().expect("the var map is not poisoned").insert(name, v);
        Ok(())
    };
    if let Encoding::GaussianFourier { features, sigma, .. } = config.encoding {
        let b: Vec<f32> = (0..3 * features).map(|_| normal(&mut rng) * sigma as f32).collect();
        add("encoding.b".into(), b, &[3, features])?;
    }
    for (name, out, inp, zero) in layers(config) {
        let bound = 1.0 / (inp as f32).sqrt();
        let mut draw = |n: usize| -> Vec<f32> {
            if zero {
                vec![0.0; n]
            } else {
                (0..n).map(|_| rng.random_range(-bound..bound)).collect()
            }
        };
        let w = draw(out * inp);
        let b = draw(out);
        add(format!("{name}.weight"), w, &[out, inp])?;
        add(format!("{name}.bias"), b, &[out])?;
    }
    Ok(varmap)
}

/// The dtype every weight is stored in.
pub const DTYPE: DType = DType::F32;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Network;
    use candle_nn::VarBuilder;
    use glam::Vec3;

    fn values(vm: &VarMap, name: &str) -> Vec<f32> {
        let data = vm.data().lock().unwrap();
        data[name].as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap()
    }

    #[test]
    fn seeded_pytorch_like_init_with_a_zero_displacement_output() {
        let config = ModelConfig { width: 32, ..ModelConfig::paper() };
        let a = init_weights(&config, 7, &Device::Cpu).unwrap();
        let b = init_weights(&config, 7, &Device::Cpu).unwrap();
        let c = init_weights(&config, 8, &Device::Cpu).unwrap();
        assert_eq!(values(&a, "trunk.0.weight"), values(&b, "trunk.0.weight"));
        assert_ne!(values(&a, "trunk.0.weight"), values(&c, "trunk.0.weight"));
        // Bounds 1/√fan_in, and the draw fills them (uniform: max close to the bound).
        let w = values(&a, "trunk.1.weight");
        let bound = 1.0 / 32f32.sqrt();
        assert!(w.iter().all(|v| v.abs() <= bound));
        assert!(w.iter().fold(0f32, |m, v| m.max(v.abs())) > 0.95 * bound);
        let mean = w.iter().sum::<f32>() / w.len() as f32;
        let var = w.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / w.len() as f32;
        assert!((var - bound * bound / 3.0).abs() < 0.1 * bound * bound / 3.0, "variance {var}");
        assert!(values(&a, "displacement.3.weight").iter().all(|&v| v == 0.0));
        assert!(values(&a, "displacement.3.bias").iter().all(|&v| v == 0.0));
        assert!(values(&a, "colour.3.weight").iter().any(|&v| v != 0.0));
        // The network takes exactly these variables and displaces nothing.
        let n_before = a.all_vars().len();
        let net = Network::new(&config, VarBuilder::from_varmap(&a, DTYPE, &Device::Cpu)).unwrap();
        assert_eq!(a.all_vars().len(), n_before, "Network::new created variables of its own");
        let pts = [Vec3::new(0.1, 0.0, 0.02), Vec3::new(-0.05, 0.03, 0.07)];
        let (d, col) = net.evaluate(&pts, &[0.3; 100], &[0.1; 100], &[0.0; 100]).unwrap();
        assert!(d.iter().all(|d| *d == Vec3::ZERO));
        assert!(col.iter().flatten().any(|&c| c != 0.5));
    }

    #[test]
    fn official_variant_gets_a_fixed_fourier_matrix() {
        let config = ModelConfig { width: 16, ..ModelConfig::official() };
        let vm = init_weights(&config, 1, &Device::Cpu).unwrap();
        let b = values(&vm, "encoding.b");
        assert_eq!(b.len(), 3 * 256);
        let sd = (b.iter().map(|v| v * v).sum::<f32>() / b.len() as f32).sqrt();
        assert!((sd - 10.0).abs() < 1.0, "σ of B is {sd}");
        assert!(!is_trainable("encoding.b") && is_trainable("trunk.0.weight"));
        let n_before = vm.all_vars().len();
        Network::new(&config, VarBuilder::from_varmap(&vm, DTYPE, &Device::Cpu)).unwrap();
        assert_eq!(vm.all_vars().len(), n_before);
    }
}
