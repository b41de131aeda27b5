//! Times the training losses of `find::loss` at training sizes (F32, CPU), each with its
//! backward pass: chamfer between 5000 ↔ 5000 surface samples placed on a ~20K-vertex
//! template, the cotangent and uniform Laplacian and the edge loss on it, 1000 texture
//! samples, and the contrastive loss on a batch of 8.
//!
//! Usage: `cargo bench -p find --bench loss -- [REPEATS]`. Prints one JSON object (seconds).

mod common;
use candle_core::{DType, Device, Tensor, Var};
use common::median;
use find::loss::{self, ChamferDistance, LaplacianWeights, Smoothness};
use rand::SeedableRng;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let repeats: usize = args.first().map_or(5, |s| s.parse().expect("REPEATS is a number"));
    let template = find::shapes::foot(58);
    let mut scan = find::shapes::foot(40);
    scan.positions.iter_mut().for_each(|p| p.z *= 1.04);
    let flat: Vec<f32> = template.positions.iter().flat_map(|p| p.to_array()).collect();
    let var =
        Var::from_tensor(&Tensor::from_slice(&flat, (template.vertex_count(), 3), &Device::Cpu).unwrap())
            .unwrap();
    let v = var.as_tensor();
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let scan_t = {
        let f: Vec<f32> = scan.positions.iter().flat_map(|p| p.to_array()).collect();
        Tensor::from_slice(&f, (scan.vertex_count(), 3), &Device::Cpu).unwrap()
    };

    let (draw, _) = median(repeats, || {
        find::mesh::draw_surface_samples(&template.positions, &template.faces, None, 5000, &mut rng).unwrap()
    });
    let st =
        find::mesh::draw_surface_samples(&template.positions, &template.faces, None, 5000, &mut rng).unwrap();
    let ss = find::mesh::draw_surface_samples(&scan.positions, &scan.faces, None, 5000, &mut rng).unwrap();
    let target = loss::sample_points(&scan_t, &scan.faces, &ss).unwrap();
    let (chamfer_fwd, _) = median(repeats, || {
        let p = loss::sample_points(v, &template.faces, &st).unwrap();
        loss::chamfer(&p, &target, ChamferDistance::Squared).unwrap()
    });
    let (chamfer_fb, _) = median(repeats, || {
        let p = loss::sample_points(v, &template.faces, &st).unwrap();
        loss::chamfer(&p, &target, ChamferDistance::Squared).unwrap().backward().unwrap()
    });
    let (smooth_new, sm) =
        median(repeats, || Smoothness::new(&template.faces, template.vertex_count()).unwrap());
    let (cot_fb, _) = median(repeats, || sm.laplacian(v).unwrap().backward().unwrap());
    let su = sm.clone().with_weights(LaplacianWeights::Uniform);
    let (uniform_fb, _) = median(repeats, || su.laplacian(v).unwrap().backward().unwrap());
    let (edge_fb, _) = median(repeats, || sm.edge_length(v).unwrap().backward().unwrap());
    let (tex_sample, _) = median(repeats, || loss::sample_texture(&scan, 1000, &mut rng).unwrap());
    let codes = Var::from_tensor(&Tensor::zeros((8, 100), DType::F32, &Device::Cpu).unwrap()).unwrap();
    let labels = vec![vec![1f32; 8]; 8];
    let pairs = loss::contrastive_pairs(8, 28, &mut rng);
    let o = loss::ContrastiveOptions::default();
    let (contr_fb, _) = median(repeats, || {
        loss::contrastive(codes.as_tensor(), &labels, &pairs, 0.5, &o).unwrap().backward().unwrap()
    });
    println!(
        "{}",
        serde_json::json!({
            "template_vertices": template.vertex_count(),
            "template_faces": template.face_count(),
            "samples": 5000,
            "draw_surface_samples_s": draw,
            "chamfer_forward_s": chamfer_fwd,
            "chamfer_forward_backward_s": chamfer_fb,
            "smoothness_new_s": smooth_new,
            "laplacian_cot_forward_backward_s": cot_fb,
            "laplacian_uniform_forward_backward_s": uniform_fb,
            "edge_forward_backward_s": edge_fb,
            "sample_texture_1000_s": tex_sample,
            "contrastive_b8_forward_backward_s": contr_fb,
        })
    );
}
