//! Times the FIND network in candle (`make bench-model`, beside `scripts/bench_model.py`'s
//! PyTorch run of the same network): the paper's config (γ with N = 10, a 4×256 tanh trunk,
//! heads of 3×256, codes of 100), f32 on the CPU, random points in a foot-sized box.
//!
//! For each point count: the forward pass, forward + backward (gradients of every weight;
//! loss = mean(d²) + mean((c − ½)²)), and one training step (forward, backward and an Adam
//! update, lr 5e-5, of every weight and of the three codes), and the peak resident memory
//! of the process (`VmHWM`, reset before each size through `/proc/self/clear_refs`).
//!
//! Usage: `cargo bench -p find --bench model -- [--points N[,N…]] [--repeats R]`; prints one
//! JSON object per point count on stdout. `RAYON_NUM_THREADS` sets candle's threads. mimalloc
//! is the allocator, told to keep freed memory (`common::keep_freed_memory`).

mod common;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarBuilder, VarMap};
use find::model::{ModelConfig, Network};
use rand::{Rng, SeedableRng};

/// The process's resident set: (current, peak) in MiB, from /proc/self/status.
fn rss_mib() -> (f64, f64) {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<f64>().ok())
            .map_or(f64::NAN, |kib| kib / 1024.0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// Resets the peak resident set to the current one (Linux ≥ 4.0).
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn loss(net: &Network, x: &Tensor, s: &Tensor, p: &Tensor, t: &Tensor) -> Tensor {
    let out = net.forward(x, s, Some(p), t).unwrap();
    let d = out.displacement.sqr().unwrap().mean_all().unwrap();
    let c = (out.colour - 0.5).unwrap().sqr().unwrap().mean_all().unwrap();
    (d + c).unwrap()
}

fn main() {
    common::keep_freed_memory();
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let mut sizes = vec![1_000usize, 10_000, 100_000];
    let mut repeats = 5usize;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--points" => {
                sizes = it.next().expect("--points N[,N…]").split(',').map(|s| s.parse().unwrap()).collect()
            }
            "--repeats" => repeats = it.next().expect("--repeats R").parse().unwrap(),
            other => panic!("unknown argument {other}"),
        }
    }
    let dev = Device::Cpu;
    let config = ModelConfig::paper();
    let vm = VarMap::new();
    let net = Network::new(&config, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
    let params: usize = vm.all_vars().iter().map(|v| v.elem_count()).sum();
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let mut code = |len: usize| {
        let v: Vec<f32> = (0..len).map(|_| rng.random_range(-0.1f32..0.1)).collect();
        Tensor::from_vec(v, len, &dev).unwrap()
    };
    let (s, p, t) = (code(100), code(100), code(100));
    for &n in &sizes {
        let pts: Vec<f32> = (0..3 * n).map(|_| rng.random_range(-0.15f32..0.15)).collect();
        let x = Tensor::from_vec(pts, (n, 3), &dev).unwrap();
        // Fewer repeats where one pass takes seconds.
        let r = if n >= 100_000 { repeats.min(3) } else { repeats };
        let (base, _) = rss_mib();
        reset_peak();
        let (fwd, _) = common::median(r, || {
            let out = net.forward(&x, &s, Some(&p), &t).unwrap();
            out.displacement.sum_all().unwrap().to_scalar::<f32>().unwrap()
        });
        let (fwd_bwd, _) = common::median(r, || {
            let grads = loss(&net, &x, &s, &p, &t).backward().unwrap();
            grads.get(net_first_weight(&vm).as_tensor()).is_some()
        });
        let (_, peak_fb) = rss_mib();
        // One training step: the codes are trained too (auto-decoder).
        let codes =
            [Var::from_tensor(&s).unwrap(), Var::from_tensor(&p).unwrap(), Var::from_tensor(&t).unwrap()];
        let mut vars = vm.all_vars();
        vars.extend(codes.iter().cloned());
        let mut opt =
            AdamW::new(vars, ParamsAdamW { lr: 5e-5, weight_decay: 0.0, ..Default::default() }).unwrap();
        let (step, _) = common::median(r, || {
            let l = loss(&net, &x, codes[0].as_tensor(), codes[1].as_tensor(), codes[2].as_tensor());
            opt.backward_step(&l).unwrap();
            l.to_scalar::<f32>().unwrap()
        });
        let (_, peak) = rss_mib();
        let o = serde_json::json!({
            "side": "candle", "allocator": "mimalloc, purge delay -1", "points": n, "threads": candle_core::utils::get_num_threads(),
            "params": params, "repeats": r,
            "forward_ms": fwd * 1e3, "forward_backward_ms": fwd_bwd * 1e3, "train_step_ms": step * 1e3,
            "base_rss_mib": base, "peak_rss_forward_backward_mib": peak_fb, "peak_rss_mib": peak,
        });
        println!("{o}");
    }
}

/// A weight whose gradient every backward pass computes (the first trunk layer's).
fn net_first_weight(vm: &VarMap) -> Var {
    vm.data().lock().unwrap().get("trunk.0.weight").expect("trunk.0.weight").clone()
}
