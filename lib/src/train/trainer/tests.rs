use super::*;
use crate::model::folder::{NetworkInput, TemplateFrame};
use crate::train::dataset::{Entry, Footedness, Scan};

/// A scan for the test: the procedural foot scaled, with or without vertex colours.
fn scan(index: usize, scale: f32, coloured: bool) -> Scan {
    let mut mesh = crate::shapes::foot(8);
    for p in &mut mesh.positions {
        *p *= scale;
    }
    if !coloured {
        mesh.colors = None;
    }
    mesh.texture = None;
    let centre = crate::mesh::vertex_mean(&mesh);
    for p in &mut mesh.positions {
        *p -= centre;
    }
    let entry = Entry {
        index,
        foot: format!("{index:04}"),
        scan: "A".into(),
        obj: PathBuf::from(format!("{index}.obj")),
        mtl: None,
        png: None,
        footedness: Footedness::Left,
        pose: Vec::new(),
        pose_vector: [0.0; 8],
        keypoints: None,
    };
    Scan { entry, mesh, centre }
}

/// The code prior is the mean squared σ-coordinate per kind (directions with σ = 0 left
/// out), summed over the kinds; 0 at the mean; its gradient (candle's backward) matches
/// central differences.
#[test]
fn the_code_prior_is_the_mean_squared_sigma_coordinate() {
    use crate::model::latents::{Distribution, Latents};
    let (c, s) = (0.6f32, 0.8f32);
    let shape = Distribution {
        mean: vec![0.5, -1.0],
        directions: vec![vec![c, s], vec![-s, c], vec![1.0, 0.0]],
        stddev: vec![2.0, 0.5, 0.0],
    };
    let tex = Distribution { mean: vec![1.0], directions: vec![vec![1.0]], stddev: vec![4.0] };
    let latents = Latents { shape, pose: None, tex, pose_examples: Vec::new() };
    let prior = CodePrior::new(&latents, 1.0);
    let by_hand = |z: [f64; 2], t: f64| {
        let d = [z[0] - 0.5, z[1] + 1.0];
        let c1 = (c as f64 * d[0] + s as f64 * d[1]) / 2.0;
        let c2 = (-(s as f64) * d[0] + c as f64 * d[1]) / 0.5;
        (c1 * c1 + c2 * c2) / 2.0 + ((t - 1.0) / 4.0).powi(2)
    };
    let value = |z: [f64; 2], t: f64| -> f64 {
        let zt = Tensor::from_vec(z.map(|v| v as f32).to_vec(), 2, &Device::Cpu).unwrap();
        let tt = Tensor::from_vec(vec![t as f32], 1, &Device::Cpu).unwrap();
        let v = prior.value([Some(&zt), None, Some(&tt)]).unwrap().unwrap();
        v.to_scalar::<f32>().unwrap() as f64
    };
    assert!(value([0.5, -1.0], 1.0).abs() < 1e-12, "0 at the mean");
    for (z, t) in [([1.3, 0.2], 3.0), ([-2.0, -1.5], -1.0)] {
        assert!((value(z, t) - by_hand(z, t)).abs() < 1e-5 * by_hand(z, t), "{z:?} {t}");
    }
    let z = Var::from_tensor(&Tensor::from_vec(vec![1.3f32, 0.2], 2, &Device::Cpu).unwrap()).unwrap();
    let g = prior.value([Some(z.as_tensor()), None, None]).unwrap().unwrap().backward().unwrap();
    let g: Vec<f32> = g.get(z.as_tensor()).unwrap().to_vec1().unwrap();
    for i in 0..2 {
        let fd =
            crate::testing::central_difference(&|v: &[f64]| by_hand([v[0], v[1]], 1.0), &[1.3, 0.2], i, 1e-3);
        assert!((fd - g[i] as f64).abs() < 1e-4 * fd.abs().max(1.0), "{i}: {fd} vs {}", g[i]);
    }
}

/// Stage 3 through the frozen network (trunk features once, codes as vectors, no weight
/// gradients, uncoloured samples skipped) gives the loss and the code gradients of the
/// whole network's forward and backward, on a batch of a coloured and an uncoloured scan:
/// with texture samples drawn afresh, and drawn from a fit's pools (the frozen path then
/// gathers the pool's trunk features, computed once, at the drawn samples).
#[test]
fn the_frozen_network_gives_the_whole_networks_loss_and_code_gradients() {
    frozen_against_whole(false);
    frozen_against_whole(true);
}

fn frozen_against_whole(pooled: bool) {
    let mut template = crate::shapes::foot(6);
    template.colors = None;
    template.uvs = None;
    let offset = crate::mesh::vertex_mean(&template);
    for p in &mut template.positions {
        *p -= offset;
    }
    let frame = TemplateFrame::of(&template, Path::new("template.ply"), NetworkInput::Centred);
    let scans = vec![scan(0, 1.0, true), scan(1, 1.05, false)];
    let entries: Vec<Entry> = scans.iter().map(|s| s.entry.clone()).collect();
    let index = CodeIndex::new(&entries, Supervision::Unsupervised);
    let texture_pools = match pooled {
        true => scans.iter().map(|s| Some(super::fit_texture_pool(&s.mesh, 3).unwrap())).collect(),
        false => vec![None, None],
    };
    let data = Data { template, frame, scans, texture_pools, index };
    let mut config = TrainConfig::new(PathBuf::from("data"), PathBuf::from("template.ply"));
    config.supervision = Supervision::Unsupervised;
    config.code_init = CodeInit::Normal { sigma: 0.3 };
    config.chamfer_samples = 500;
    config.texture_samples = 300;
    let model = ModelConfig {
        encoding: crate::model::Encoding::Positional { frequencies: 4, include_input: true },
        width: 32,
        shape_code: 8,
        pose_code: 8,
        texture_code: 8,
        ..ModelConfig::paper()
    };
    let mut t = Trainer::new(config, model, data, &Device::Cpu).unwrap();
    t.registrations = Some(vec![Params::IDENTITY; 2]);
    // Weights away from their initialisation (whose last displacement layer gives no
    // gradient to the codes): seeded noise on every trainable tensor.
    let mut rng = StdRng::seed_from_u64(7);
    for (_, v) in &t.net_vars {
        let noise: Vec<f32> = (0..v.elem_count()).map(|_| rng.random::<f32>() * 0.2 - 0.1).collect();
        let noise = Tensor::from_vec(noise, v.shape(), &Device::Cpu).unwrap();
        v.set(&(v.as_tensor() + noise).unwrap()).unwrap();
    }
    let (whole, row_whole) = t.batch_loss_via(3, 4, &[0, 1], false).unwrap();
    let (frozen, row_frozen) = t.batch_loss_via(3, 4, &[0, 1], true).unwrap();
    assert!(row_whole.texture > 0.0, "the coloured scan has a texture term");
    let cached =
        t.frozen.get().unwrap().pools.iter().map(|c| c.get().map(Option::is_some)).collect::<Vec<_>>();
    // Asked for the coloured scan only (the uncoloured one's samples are skipped), kept
    // only when it has a pool.
    assert_eq!(cached, vec![Some(pooled), None], "the pools' trunk features");
    for (a, b, what) in [
        (row_whole.total, row_frozen.total, "total"),
        (row_whole.chamfer, row_frozen.chamfer, "chamfer"),
        (row_whole.texture, row_frozen.texture, "texture"),
    ] {
        assert!((a - b).abs() <= 1e-5 * a.abs(), "{what}: {a} vs {b}");
    }
    let (gw, gf) = (whole.backward().unwrap(), frozen.backward().unwrap());
    let codes = [&t.shape, t.pose.as_ref().unwrap(), &t.texture];
    for (k, v) in codes.into_iter().enumerate() {
        let a: Vec<f32> = gw.get(v.as_tensor()).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        let b: Vec<f32> = gf.get(v.as_tensor()).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        let scale = a.iter().fold(0f32, |m, x| m.max(x.abs()));
        assert!(scale > 0.0, "table {k} has a gradient");
        let worst = a.iter().zip(&b).fold(0f32, |m, (x, y)| m.max((x - y).abs()));
        assert!(worst <= 1e-4 * scale, "table {k}: gradients differ by {worst} (largest {scale})");
    }
    // The weights get gradients through the whole network only.
    let (name, w) = &t.net_vars[0];
    assert!(gw.get(w.as_tensor()).is_some(), "{name}");
    assert!(gf.get(w.as_tensor()).is_none(), "{name}");
}
