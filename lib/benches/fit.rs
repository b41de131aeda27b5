//! Times one step of an image fit (`find-fit images`) and its parts, on the official network
//! (`../shared/data/find-demo-model`, imported into a temporary folder) at its 1,002-vertex
//! template and at a ~10K-vertex midpoint resampling of it: five 128² silhouettes of a foot
//! the network generated at codes away from the mean, from FIND's random views at 0.3 m.
//!
//! Parts, each the median of `--repeats` runs: the trunk features of the template (once per
//! fit), both heads' forward pass, the displacement head's forward pass (every step: the
//! silhouette needs no colours) and its backward pass to the codes through the surrogate
//! `Σ D·G`, the same forward + backward through the whole network (what a fit without the
//! trunk-once split would pay), the soft silhouettes of five views and their
//! backward pass, and a whole step (`Problem::evaluate` with gradients).
//!
//! Usage: `cargo bench -p find --bench fit -- [--repeats R] [--data DIR]`; prints one JSON
//! object per template on stdout. Skips with a message when the data folder is absent.

mod common;

use std::path::PathBuf;

use candle_core::{DType, Device, Tensor, Var};
use find::fit::images::{ImageFitOptions, Mask, Problem};
use find::render::{camera::random_views, SoftOptions, SoftRasterizer};
use find::train::{CodeSet, TrainedModel};
use glam::DVec3;

fn main() {
    common::keep_freed_memory();
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let mut repeats = 5usize;
    let mut data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--repeats" => repeats = it.next().expect("--repeats R").parse().unwrap(),
            "--data" => data = PathBuf::from(it.next().expect("--data DIR")),
            other => panic!("unknown argument {other}"),
        }
    }
    let demo = data.join("find-demo-model");
    if !demo.join("model.onnx").is_file() {
        eprintln!("fit bench: {} is absent; skipped", demo.display());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let model_dir = dir.path().join("demo");
    let template = find::io::read_mesh(&demo.join("template.obj")).unwrap();
    find::train::model_folder::import_official(
        &demo.join("model.onnx"),
        &template,
        &demo.join("template.obj"),
        Some(&demo.join("latents.json")),
        &model_dir,
    )
    .unwrap();
    let model = TrainedModel::load(&model_dir, &Device::Cpu).unwrap();
    let l = model.latents().unwrap();
    let truth_codes = CodeSet {
        shape: l.shape.at_sigma(&[1.5, -1.0, 0.5]).unwrap(),
        pose: l.pose.as_ref().unwrap().at_sigma(&[1.0, -0.5]).unwrap(),
        texture: l.tex.mean.clone(),
    };
    let truth = model.sample(&template, &truth_codes, &find::train::Placement::Template).unwrap();
    let centre = truth.positions.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / truth.positions.len() as f64;
    let cams = random_views(5, 128, 0.3, centre, 3);
    let masks: Vec<Mask> =
        cams.iter().map(|c| Mask::rendered(&truth.positions, &truth.faces, c).unwrap()).collect();
    let fine = find::remesh::resample(&template, find::remesh::Plan::Faces(20_000), &Default::default())
        .unwrap()
        .mesh;
    let mean = model.mean_codes().unwrap();
    for (name, t) in [("template", &template), ("template-10k", &fine)] {
        let options = ImageFitOptions::default();
        let problem =
            Problem::new(&model.network, t, model.input_offset(), &cams, &masks, Some(l), &options).unwrap();
        let theta = problem.theta(&mean, &find::register::Params::IDENTITY);
        let net = &model.network;
        let flat: Vec<f32> = t.positions.iter().flat_map(|p| p.to_array()).collect();
        let points = Tensor::from_vec(flat, (t.positions.len(), 3), &Device::Cpu).unwrap();
        let (trunk, g) = common::median(repeats, || net.feature(&points).unwrap().detach());
        let var = |v: &[f32]| Var::from_tensor(&Tensor::new(v, &Device::Cpu).unwrap()).unwrap();
        let (s, p, x) = (var(&mean.shape), var(&mean.pose), var(&mean.texture));
        let (heads, out) = common::median(repeats, || {
            net.heads(&g, s.as_tensor(), Some(p.as_tensor()), x.as_tensor()).unwrap()
        });
        let gp = Tensor::ones_like(&out.displacement).unwrap();
        let (head_d, _) = common::median(repeats, || {
            net.displacement_head(&g, s.as_tensor(), Some(p.as_tensor())).unwrap()
        });
        let (head_d_back, _) = common::median(repeats, || {
            let d = net.displacement_head(&g, s.as_tensor(), Some(p.as_tensor())).unwrap();
            (d * &gp).unwrap().sum_all().unwrap().backward().unwrap()
        });
        let (full, _) = common::median(repeats, || {
            let out = net.forward(&points, s.as_tensor(), Some(p.as_tensor()), x.as_tensor()).unwrap();
            (out.displacement * &gp).unwrap().sum_all().unwrap().backward().unwrap()
        });
        let pos: Vec<DVec3> = truth_positions(&model, t, &mean);
        let soft = SoftOptions::default();
        let (raster_fwd, sils) = common::median(repeats, || {
            cams.iter()
                .map(|c| {
                    let r = SoftRasterizer::new(&pos, &t.faces, c, &soft, None).unwrap();
                    let s = r.forward();
                    (r, s)
                })
                .collect::<Vec<_>>()
        });
        let (raster_back, _) = common::median(repeats, || {
            sils.iter()
                .zip(&masks)
                .map(|((r, s), m)| {
                    let g: Vec<f64> =
                        s.transmittance.iter().zip(&m.values).map(|(t, m)| 1.0 - t - m).collect();
                    r.backward(s, &g)
                })
                .collect::<Vec<_>>()
        });
        let (step, _) = common::median(repeats, || problem.evaluate(&theta, true).unwrap());
        let ms = |s: f64| (s * 1e4).round() / 10.0;
        println!(
            "{}",
            serde_json::json!({
                "template": name, "vertices": t.positions.len(), "faces": t.face_count(),
                "views": 5, "size": 128, "threads": rayon::current_num_threads(),
                "ms": {
                    "trunk_once": ms(trunk), "both_heads_forward": ms(heads),
                    "displacement_head_forward": ms(head_d), "displacement_head_forward_backward": ms(head_d_back),
                    "whole_network_forward_backward": ms(full),
                    "soft_forward_5_views": ms(raster_fwd), "soft_backward_5_views": ms(raster_back),
                    "step": ms(step),
                },
                "dtype": format!("{:?}", DType::F32),
            })
        );
    }
}

/// The mean foot's positions on template `t` (template frame), f64.
fn truth_positions(model: &TrainedModel, t: &find::Mesh, codes: &CodeSet) -> Vec<DVec3> {
    let m = model.sample(t, codes, &find::train::Placement::Template).unwrap();
    m.positions.iter().map(|p| p.as_dvec3()).collect()
}
