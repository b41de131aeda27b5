//! Tests of the image fit: finite-difference gradients end to end, starts, fits.

use crate::testing::{central_difference, relative_error};
use candle_core::{DType, Tensor};
use glam::{DVec3, Vec3};

use super::{options::*, problem::*, target::*};
use crate::mesh::Mesh;
use crate::model::latents::KindPrior;
use crate::model::CodeSet;
use crate::model::ModelConfig;
use crate::model::Network;
use crate::register::Params;
use crate::render::raster::rasterize;
use crate::render::{Camera, Light};
use candle_nn::VarBuilder;

/// A small f64 network with random weights and larger displacements, so the codes move
/// the silhouette visibly.
fn network() -> Network {
    let mut c = ModelConfig::paper();
    c.width = 32;
    c.trunk_layers = 2;
    c.head_layers = 1;
    c.shape_code = 4;
    c.pose_code = 3;
    c.texture_code = 2;
    c.displacement_scale = 0.02;
    // Seeded weights, so the check is the same on every run.
    let vm = crate::model::init::init_weights(&c, 11, &candle_core::Device::Cpu).unwrap();
    let mut tensors: std::collections::HashMap<String, Tensor> = vm
        .data()
        .lock()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_tensor().to_dtype(DType::F64).unwrap()))
        .collect();
    // The displacement output starts at zero (an untrained network displaces nothing):
    // give it seeded weights, so the codes move the surface and their gradients are
    // checked too.
    for (k, t) in tensors.iter_mut() {
        if k.starts_with("displacement.") && t.dims().len() == 2 && t.dims()[0] == 3 {
            let n = t.elem_count();
            let v: Vec<f64> = (0..n).map(|i| ((i * 7919 % 61) as f64 / 30.0 - 1.0) * 0.3).collect();
            *t = Tensor::from_vec(v, t.dims(), &candle_core::Device::Cpu).unwrap();
        }
    }
    let vb = VarBuilder::from_tensors(tensors, DType::F64, &candle_core::Device::Cpu);
    Network::new(&c, vb).unwrap()
}

fn sphere() -> Mesh {
    let mut m = crate::shapes::cube_sphere(6);
    for p in &mut m.positions {
        *p *= Vec3::new(0.1, 0.04, 0.035);
    }
    m
}

/// Two 32² views (seeded by `seed`) of `template` scaled by 1.1, its moved positions and
/// their masks: the target of the gradient checks.
fn two_view_target(template: &Mesh, seed: u64) -> (Vec<Camera>, Vec<Vec3>, Vec<Mask>) {
    let cams = crate::render::camera::random_views(2, 32, 0.35, DVec3::ZERO, seed);
    let moved: Vec<Vec3> = template.positions.iter().map(|p| *p * 1.1).collect();
    let masks = cams.iter().map(|c| Mask::rendered(&moved, &template.faces, c).unwrap()).collect();
    (cams, moved, masks)
}

/// ∂L/∂θ from the analytic chain (rasterizer → registration → heads) against central
/// differences of the loss, in f64, for codes and every registration parameter.
#[test]
fn gradients_match_finite_differences_end_to_end() {
    let net = network();
    let template = sphere();
    let cams = crate::render::camera::random_views(2, 40, 0.35, DVec3::ZERO, 5);
    // Targets: the silhouettes of the template moved a little, so the loss is not zero.
    let moved: Vec<Vec3> = template.positions.iter().map(|p| *p * 1.1 + Vec3::new(0.01, 0.0, 0.0)).collect();
    let masks: Vec<Mask> = cams.iter().map(|c| Mask::rendered(&moved, &template.faces, c).unwrap()).collect();
    // A wide σ so the loss is smooth at the differences' scale.
    let options = ImageFitOptions { sigma: 1e-3, weight_prior: 0.0, ..ImageFitOptions::default() };
    for right in [false, true] {
        let options = ImageFitOptions { right, ..options.clone() };
        let problem = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options).unwrap();
        let codes =
            CodeSet { shape: vec![0.3, -0.2, 0.5, 0.1], pose: vec![0.2, 0.4, -0.3], texture: vec![0.1, 0.2] };
        let reg = Params::from_array([0.004, -0.003, 0.002, 0.05, -0.04, 0.1, 1.02, 0.97, 1.01]);
        let theta = problem.theta(&codes, &reg);
        let e = problem.evaluate(&theta, true).unwrap();
        assert!(e.terms.silhouette > 1e-3, "the loss should not vanish: {:?}", e.terms);
        assert!(e.grad[..7].iter().all(|g| g.abs() > 1e-6), "the codes move the loss: {:?}", &e.grad[..7]);
        let loss = |t: &[f64]| problem.evaluate(t, false).unwrap().terms.total;
        let mut worst: f64 = 0.0;
        for i in 0..theta.len() {
            let fd = central_difference(&loss, &theta, i, 1e-7);
            let g = e.grad[i];
            let err = relative_error(g, fd, 1e-6);
            // The texture code does not move the silhouette: both vanish.
            if (7..9).contains(&i) {
                assert!(g.abs() < 1e-12 && fd.abs() < 1e-9, "texture {i}: {g} {fd}");
                continue;
            }
            assert!(err < 1e-5, "right={right} θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
            worst = worst.max(err);
        }
        eprintln!("right={right}: worst relative error {worst:.2e}");
    }
}

/// A registration-only step with the codes held gives the full evaluation's loss and
/// registration gradient, 0 for the codes' entries, at any registration (the network's
/// outputs reused while the codes stay), and follows the codes when they change; with RGB
/// images too (both heads held).
#[test]
fn held_codes_give_the_registration_gradient_of_the_full_evaluation() {
    let net = network();
    let template = sphere();
    let (cams, _, masks) = two_view_target(&template, 9);
    let images: Vec<Vec<f64>> = cams.iter().map(|c| vec![0.5; (c.width * c.height * 3) as usize]).collect();
    let options = ImageFitOptions { sigma: 1e-3, ..ImageFitOptions::default() };
    for rgb in [false, true] {
        let mut problem = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options).unwrap();
        if rgb {
            problem = problem.with_images(&images);
        }
        let n = problem.codes_len();
        let mut codes =
            CodeSet { shape: vec![0.3, -0.2, 0.5, 0.1], pose: vec![0.2, 0.4, -0.3], texture: vec![0.1, 0.2] };
        for k in 0..3 {
            let reg = Params::from_array([
                0.004 * k as f64,
                -0.003,
                0.002,
                0.05,
                -0.04,
                0.1 * k as f64,
                1.02,
                0.97,
                1.01,
            ]);
            if k == 2 {
                codes.shape[0] = -0.4;
            }
            let theta = problem.theta(&codes, &reg);
            let (full, held) =
                (problem.evaluate(&theta, true).unwrap(), problem.evaluate_held(&theta).unwrap());
            assert_eq!(full.terms, held.terms, "rgb {rgb}, call {k}");
            assert!(held.grad[..n].iter().all(|&g| g == 0.0));
            assert_eq!(&full.grad[n..], &held.grad[n..], "rgb {rgb}, call {k}: the registration's gradient");
            assert!(full.grad[..n].iter().any(|&g| g != 0.0));
        }
    }
}

/// With RGB images: the colour term's gradient (through the soft colour blend into the
/// positions, and through the colour head into the texture code) against central
/// differences. Flat light (ambient 1): every parameter; Lambertian light (normals held
/// constant in the gradient, so shape and registration are approximate): the texture code.
#[test]
fn rgb_gradients_match_finite_differences() {
    let net = network();
    let template = sphere();
    let (cams, _, masks) = two_view_target(&template, 7);
    let images: Vec<Vec<f64>> = masks
        .iter()
        .map(|m| (0..m.values.len() * 3).map(|k| ((k * 37 % 101) as f64) / 100.0).collect())
        .collect();
    let codes =
        CodeSet { shape: vec![0.3, -0.2, 0.5, 0.1], pose: vec![0.2, 0.4, -0.3], texture: vec![0.6, -0.4] };
    let reg = Params::from_array([0.004, -0.003, 0.002, 0.05, -0.04, 0.1, 1.02, 0.97, 1.01]);
    for (flat, check) in [(true, 0..18), (false, 7..9)] {
        let light = if flat {
            Light { direction: Some(DVec3::Z), ambient: 1.0, diffuse: 0.0 }
        } else {
            Light::default()
        };
        let options = ImageFitOptions {
            sigma: 1e-3,
            weight_prior: 0.0,
            weight_silhouette: 0.0,
            weight_anisotropy: 0.0,
            light,
            ..ImageFitOptions::default()
        };
        let problem = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
            .unwrap()
            .with_images(&images);
        let theta = problem.theta(&codes, &reg);
        let e = problem.evaluate(&theta, true).unwrap();
        assert!(e.terms.rgb > 1e-3, "the colour loss should not vanish: {:?}", e.terms);
        let mut worst: f64 = 0.0;
        let loss = |t: &[f64]| problem.evaluate(t, false).unwrap().terms.total;
        for i in check {
            let fd = central_difference(&loss, &theta, i, 1e-7);
            let g = e.grad[i];
            let err = relative_error(g, fd, 1e-6);
            assert!(err < 1e-4, "flat={flat} θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
            worst = worst.max(err);
        }
        eprintln!("rgb, flat light {flat}: worst relative error {worst:.2e}");
    }
}

/// The part loss (FIND's cluster loss: soft-blended vertex logits, CE × soft mask, the
/// background channel held at 0): its gradient through the blend and the mask factor
/// into every shape code and registration parameter, against central differences in
/// f64 (oracle 15 of render-parts.md). Labels: the parts of the moved sphere's own
/// pixels by the sign of x and z, so both the CE and its mask factor are at work.
#[test]
fn part_loss_gradients_match_finite_differences() {
    let net = network();
    let template = sphere();
    let c = crate::parts::CLASSES;
    let (cams, moved, masks) = two_view_target(&template, 9);
    // Four parts by octant signs; logits 0…6 with some spread between vertices.
    let part = |p: Vec3| 1 + (p.x > 0.0) as usize + 2 * (p.z > 0.0) as usize;
    let vertex_logits: Vec<f64> = template
        .positions
        .iter()
        .enumerate()
        .flat_map(|(i, p)| {
            let k = part(*p);
            (0..c).map(move |j| {
                if j == 0 {
                    0.0
                } else if j == k {
                    5.0 + (i % 7) as f64 * 0.2
                } else {
                    (j % 3) as f64 * 0.5
                }
            })
        })
        .collect();
    let labels: Vec<Vec<u8>> = cams
        .iter()
        .map(|cm| {
            let f = rasterize(&moved, &template.faces, cm, None).unwrap();
            f.face
                .iter()
                .zip(&f.bary)
                .map(|(&fc, b)| {
                    if fc < 0 {
                        return 0;
                    }
                    let t = template.faces[fc as usize];
                    let p = moved[t[0] as usize] * b[0]
                        + moved[t[1] as usize] * b[1]
                        + moved[t[2] as usize] * b[2];
                    part(p) as u8
                })
                .collect()
        })
        .collect();
    let parts = TargetParts { labels, soft: None, vertex_logits };
    let options = ImageFitOptions {
        sigma: 1e-3,
        weight_prior: 0.0,
        weight_silhouette: 0.0,
        weight_anisotropy: 0.0,
        blur_cutoff: 1e-13,
        ..ImageFitOptions::default()
    };
    let problem = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
        .unwrap()
        .with_parts(&parts)
        .unwrap();
    // A cut-off far below the differences' scale (at FIND's 1e-4 a face entering a
    // band pixel's blur radius is a jump of ~1e-4 in its loss).
    let codes =
        CodeSet { shape: vec![0.3, -0.2, 0.5, 0.1], pose: vec![0.2, 0.4, -0.3], texture: vec![0.1, 0.2] };
    let reg = Params::from_array([0.004, -0.003, 0.002, 0.15, -0.1, 0.3, 1.02, 0.97, 1.01]);
    let theta = problem.theta(&codes, &reg);
    let e = problem.evaluate(&theta, true).unwrap();
    assert!(e.terms.parts > 1e-3, "the part loss should not vanish: {:?}", e.terms);
    assert_eq!(e.terms.total, e.terms.parts, "only the part term is weighted");
    assert!(e.grad[..7].iter().all(|g| g.abs() > 1e-6), "the codes move the loss: {:?}", &e.grad[..7]);
    /// The relative error of `grad[i]` against central differences at h = 1e-7, with both.
    fn fd_error(p: &Problem, theta: &[f64], grad: &[f64], i: usize) -> (f64, f64, f64) {
        let fd = central_difference(&|t: &[f64]| p.evaluate(t, false).unwrap().terms.total, theta, i, 1e-7);
        (relative_error(grad[i], fd, 1e-6), grad[i], fd)
    }
    let mut worst: f64 = 0.0;
    for i in (0..7).chain(9..18) {
        let (err, g, fd) = fd_error(&problem, &theta, &e.grad, i);
        // Measured worst 7.6e-6 (the 1e-13 cut-off is still a jump, far smaller).
        assert!(err < 5e-5, "θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
        worst = worst.max(err);
    }
    eprintln!("parts: worst relative error {worst:.2e}");
    // Soft targets: one-hot probabilities give the hard loss and gradient exactly; a
    // spread distribution (0.6 on the label, 0.4 on the next part) matches central
    // differences as well.
    let n = crate::parts::PARTS;
    let soft_of = |spread: f32| -> Vec<Vec<f32>> {
        parts
            .labels
            .iter()
            .map(|l| {
                let mut q = vec![0f32; l.len() * n];
                for (p, &k) in l.iter().enumerate() {
                    if k > 0 {
                        let k = k as usize - 1;
                        q[p * n + k] = 1.0 - spread;
                        q[p * n + (k + 1) % n] += spread;
                    }
                }
                q
            })
            .collect()
    };
    let soft_problem = |q: &TargetParts| {
        Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
            .unwrap()
            .with_parts(q)
            .unwrap()
            .evaluate(&theta, true)
            .unwrap()
    };
    let one_hot = TargetParts { soft: Some(soft_of(0.0)), ..parts.clone() };
    let eh = soft_problem(&one_hot);
    assert!((eh.terms.parts - e.terms.parts).abs() <= 1e-12 * e.terms.parts, "{:?}", eh.terms);
    assert!(eh.grad.iter().zip(&e.grad).all(|(a, b)| (a - b).abs() <= 1e-10 * b.abs().max(1e-6)));
    let spread = TargetParts { soft: Some(soft_of(0.4)), ..parts.clone() };
    let es = soft_problem(&spread);
    assert!(es.terms.parts > e.terms.parts, "a spread target costs more than its arg-max");
    let sp = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
        .unwrap()
        .with_parts(&spread)
        .unwrap();
    for i in [0, 3, 9, 12, 15] {
        let (err, g, fd) = fd_error(&sp, &theta, &es.grad, i);
        assert!(err < 5e-5, "soft θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
    }
    // Probabilities of the wrong length are refused.
    let bad = TargetParts { soft: Some(vec![vec![0.0; 3]; cams.len()]), ..parts.clone() };
    assert!(Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
        .unwrap()
        .with_parts(&bad)
        .is_err());
    // Labels for the wrong number of views are refused.
    let short = TargetParts {
        labels: parts.labels[..1].to_vec(),
        soft: None,
        vertex_logits: parts.vertex_logits.clone(),
    };
    assert!(Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
        .unwrap()
        .with_parts(&short)
        .is_err());
}

/// The perceptual term's gradient (candle's autodiff of the parts network, the box
/// filter's adjoint, the colour blend and the silhouette) against central differences.
/// The network runs in f32, so the differences use h = 1e-5, only parameters whose
/// gradient is above 3e-3 are compared, and the tolerance is 2 % (measured: the
/// translations and scales within 0.1–0.3 %); a wrong path is off by far more.
#[test]
fn perceptual_gradients_match_finite_differences() {
    use crate::parts::{net, PartsInfo, PartsModel, PARTS};
    let net = network();
    let template = sphere();
    let (cams, _, masks) = two_view_target(&template, 4);
    let images: Vec<Vec<f64>> = masks
        .iter()
        .map(|m| (0..m.values.len() * 3).map(|k| 0.2 + 0.6 * ((k * 37 % 101) as f64) / 100.0).collect())
        .collect();
    let width = 4;
    let hc = net::hypercolumn_channels(width);
    let dims = 8;
    let parts = PartsModel {
        info: PartsInfo {
            format: "find-parts".into(),
            version: 1,
            size: 16,
            width,
            dims,
            classes: crate::parts::CLASSES,
            vertices: template.vertex_count(),
            faces: template.faces.len(),
            topology: crate::parts::topology_hash(&template),
            weight_coords: 0.0,
            cluster_coords: 1.0,
            seed: 0,
            measures: Default::default(),
        },
        net: net::FeatureNet::new(16, width, 2).unwrap(),
        projection: net::Projection {
            mean: vec![0.0; hc],
            scale: vec![0.3; hc],
            components: (0..dims)
                .map(|k| (0..hc).map(|i| ((i * 31 + k * 7) % 13) as f32 / 13.0 - 0.5).collect())
                .collect(),
        },
        head_weight: vec![0.0; PARTS * dims],
        head_bias: vec![0.0; PARTS],
        vertex_logits: Vec::new(),
    };
    let options = ImageFitOptions {
        sigma: 1e-3,
        weight_prior: 0.0,
        weight_silhouette: 0.0,
        weight_anisotropy: 0.0,
        weight_rgb: 0.0,
        light: Light { direction: Some(DVec3::Z), ambient: 1.0, diffuse: 0.0 },
        ..ImageFitOptions::default()
    };
    let problem = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
        .unwrap()
        .with_images(&images)
        .with_perceptual(&parts)
        .unwrap();
    let codes =
        CodeSet { shape: vec![0.3, -0.2, 0.5, 0.1], pose: vec![0.2, 0.4, -0.3], texture: vec![0.6, -0.4] };
    let reg = Params::from_array([0.004, -0.003, 0.002, 0.05, -0.04, 0.1, 1.02, 0.97, 1.01]);
    let theta = problem.theta(&codes, &reg);
    let e = problem.evaluate(&theta, true).unwrap();
    assert!(e.terms.perceptual > 1e-4, "the term should not vanish: {:?}", e.terms);
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    let loss = |t: &[f64]| problem.evaluate(t, false).unwrap().terms.total;
    for i in 9..18 {
        let fd = central_difference(&loss, &theta, i, 1e-5);
        let g = e.grad[i];
        // Below 3e-3 the f32 network's rounding is a few % of the difference (measured:
        // 2.4 % at 1.3e-3, 9 % at 1e-4).
        if g.abs().max(fd.abs()) < 3e-3 {
            continue;
        }
        let err = relative_error(g, fd, 0.0);
        assert!(err < 2e-2, "θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
        worst = worst.max(err);
        checked += 1;
    }
    assert!(checked >= 4, "enough parameters with a clear gradient: {checked}");
    eprintln!("perceptual: worst relative error {worst:.2e}");
}

/// The prior's value and gradient: at the mean it is 0; one σ along a direction gives
/// 1/K; its gradient matches differences.
#[test]
fn a_downsampled_mask_holds_block_fractions_and_crops_the_remainder() {
    // 7×5, foreground where (i + 2j) % 3 == 0.
    let (w, h) = (7, 5);
    let values: Vec<f64> =
        (0..h).flat_map(|j| (0..w).map(move |i| ((i + 2 * j) % 3 == 0) as u8 as f64)).collect();
    let m = Mask { width: w, height: h, values: values.clone() };
    assert_eq!(m.downsampled(1), m);
    for f in [2, 3] {
        let d = m.downsampled(f);
        assert_eq!((d.width, d.height), (w / f, h / f));
        for j in 0..d.height {
            for i in 0..d.width {
                let mut sum = 0.0;
                for y in f * j..f * j + f {
                    for x in f * i..f * i + f {
                        sum += values[y * w + x];
                    }
                }
                assert_eq!(d.values[j * d.width + i], sum / (f * f) as f64, "factor {f} at {i}, {j}");
            }
        }
    }
    // The images of a target average the same blocks per channel.
    let rgb: Vec<f64> = values.iter().flat_map(|&v| [v, 1.0 - v, 0.25]).collect();
    let target = ImageTarget {
        cameras: vec![Camera::look_at(7, 5, DVec3::new(0.0, -0.3, 0.0), DVec3::ZERO, DVec3::Z)],
        masks: vec![m.clone()],
        mask_files: Vec::new(),
        images: Some(vec![rgb]),
        parts: None,
    };
    let d = target.downsampled(2);
    let (dm, di) = (&d.masks[0], &d.images.as_ref().unwrap()[0]);
    assert_eq!((d.cameras[0].width, d.cameras[0].height), (3, 2));
    for (k, v) in dm.values.iter().enumerate() {
        assert!(
            (di[3 * k] - v).abs() < 1e-15
                && (di[3 * k + 1] - (1.0 - v)).abs() < 1e-15
                && di[3 * k + 2] == 0.25
        );
    }
}

#[test]
fn the_code_prior_is_the_mean_squared_sigma() {
    let d = crate::model::latents::Distribution {
        mean: vec![1.0, 2.0],
        directions: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
        stddev: vec![0.5, 2.0],
    };
    let p = KindPrior::of(&d);
    let mut g = vec![0.0; 2];
    assert_eq!(p.add(&[1.0, 2.0], 1.0, &mut g), 0.0);
    let mut g = vec![0.0; 2];
    assert!((p.add(&[1.5, 2.0], 1.0, &mut g) - 0.5).abs() < 1e-12);
    let z = [1.3, 2.7];
    let mut g = vec![0.0; 2];
    p.add(&z, 1.0, &mut g);
    for i in 0..2 {
        let (mut a, mut b) = (z, z);
        a[i] += 1e-6;
        b[i] -= 1e-6;
        let fd = (p.add(&a, 1.0, &mut [0.0; 2]) - p.add(&b, 1.0, &mut [0.0; 2])) / 2e-6;
        assert!((fd - g[i]).abs() < 1e-6, "{i}: {fd} vs {}", g[i]);
    }
}
