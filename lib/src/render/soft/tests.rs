//! Tests of `soft` (kept beside it to keep the module readable).

use super::super::camera::random_views;
use super::super::raster::rasterize;
use super::*;
use crate::shapes;
use crate::testing::central_difference;
use rand::{Rng, SeedableRng};

/// Central differences (h = 1e-7) of `loss` on the 24 largest coordinates of `grad`:
/// the worst relative error, and the largest |coordinate|.
fn worst_coordinate_error(pos: &[DVec3], grad: &[DVec3], loss: &dyn Fn(&[DVec3]) -> f64) -> (f64, f64) {
    let mut coords: Vec<(usize, usize, f64)> =
        grad.iter().enumerate().flat_map(|(v, g)| (0..3).map(move |c| (v, c, g[c]))).collect();
    coords.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));
    let mut worst: f64 = 0.0;
    for &(v, c, g) in coords.iter().take(24) {
        let along = |x: &[f64]| {
            let mut p = pos.to_vec();
            p[v][c] = x[0];
            loss(&p)
        };
        let fd = central_difference(&along, &[pos[v][c]], 0, 1e-7);
        worst = worst.max((fd - g).abs() / g.abs());
    }
    (worst, coords.first().map_or(0.0, |c| c.2.abs()))
}

/// The derivative of `loss` along a random direction through every vertex: analytic
/// (from `grad`) and by central differences (h = 1e-7).
fn directional(
    pos: &[DVec3],
    grad: &[DVec3],
    loss: &dyn Fn(&[DVec3]) -> f64,
    rng: &mut rand::rngs::StdRng,
) -> (f64, f64) {
    let dir: Vec<DVec3> = (0..pos.len())
        .map(|_| {
            DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
        })
        .collect();
    let shifted = |s: &[f64]| loss(&pos.iter().zip(&dir).map(|(p, d)| *p + *d * s[0]).collect::<Vec<_>>());
    let fd = central_difference(&shifted, &[0.0], 0, 1e-7);
    (grad.iter().zip(&dir).map(|(g, d)| g.dot(*d)).sum(), fd)
}

fn ellipsoid(n: usize) -> Mesh {
    let mut m = shapes::cube_sphere(n);
    for p in &mut m.positions {
        *p *= glam::Vec3::new(0.13, 0.05, 0.07);
    }
    m
}

fn iou(a: &[bool], b: &[bool]) -> f64 {
    let i = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let u = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    i as f64 / u as f64
}

/// Analytic gradients against f64 central differences (h = 1e-7 m) of L = Σ w_p A_p:
/// ≤ 1e-6 relative on the 24 largest coordinates and along a random direction.
#[test]
fn gradients_match_finite_differences() {
    let m = ellipsoid(6);
    let pos: Vec<DVec3> = m.positions.iter().map(|p| p.as_dvec3()).collect();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    for (size, sigma) in [(64u32, 1e-4), (48, 1e-5)] {
        let cam = &random_views(1, size, 0.3, DVec3::ZERO, size as u64)[0];
        let opts = SoftOptions { sigma, blur_radius: None };
        let wts: Vec<f64> = (0..size * size).map(|_| rng.random_range(0.0..1.0)).collect();
        let loss = |p: &[DVec3]| -> f64 {
            let s = SoftRasterizer::new(p, &m.faces, cam, &opts, None).unwrap().forward();
            s.alpha().iter().zip(&wts).map(|(a, w)| a * w).sum()
        };
        let r = SoftRasterizer::new(&pos, &m.faces, cam, &opts, None).unwrap();
        let sil = r.forward();
        let grad = r.backward(&sil, &wts);
        let (worst, largest) = worst_coordinate_error(&pos, &grad, &loss);
        assert!(largest > 1.0, "gradients are not trivial: {largest}");
        assert!(worst <= 1e-6, "{size}² σ={sigma}: worst relative error {worst:e}");
        // A random direction through every vertex.
        let (an, fd) = directional(&pos, &grad, &loss, &mut rng);
        assert!((fd - an).abs() <= 1e-6 * an.abs(), "{size}²: directional {an} vs {fd}");
        eprintln!(
            "{size}² σ={sigma}: worst relative error {worst:e}, directional {:e}",
            (fd - an).abs() / an.abs()
        );
    }
}

/// Analytic soft-attribute gradients against f64 central differences of
/// L = Σ G·C (random G, 3 channels, random values and background): ≤ 1e-6 relative on the
/// 24 largest position coordinates and along a random direction, and the value gradients.
/// Two settings: FIND's blend (δ clamped to ε, so the z̃max term is live) and a
/// shallow-depth blend (zfar 0.5, γ 0.05: δ unclamped, back surfaces carry weight).
#[test]
fn attribute_gradients_match_finite_differences() {
    let m = ellipsoid(4);
    let pos: Vec<DVec3> = m.positions.iter().map(|p| p.as_dvec3()).collect();
    let mut rng = rand::rngs::StdRng::seed_from_u64(17);
    let dim = 3;
    let vals: Vec<f64> = (0..pos.len() * dim).map(|_| rng.random_range(-1.0..1.0)).collect();
    let bg = [0.3, -0.2, 0.5];
    let settings = [
        (40u32, 1e-4, BlendOptions::default()),
        (32, 1e-4, BlendOptions { gamma: 0.05, znear: 0.1, zfar: 0.5 }),
    ];
    for (size, sigma, blend) in settings {
        let cam = &random_views(1, size, 0.3, DVec3::ZERO, 21 + size as u64)[0];
        let opts = SoftOptions { sigma, blur_radius: None };
        let gmap: Vec<f64> = (0..(size * size) as usize * dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let loss = |p: &[DVec3], v: &[f64]| -> f64 {
            let r = SoftRasterizer::new(p, &m.faces, cam, &opts, None).unwrap();
            r.soft_attributes(v, dim, &bg, &blend).unwrap().iter().zip(&gmap).map(|(a, g)| a * g).sum()
        };
        let r = SoftRasterizer::new(&pos, &m.faces, cam, &opts, None).unwrap();
        let grad = r.soft_attributes_backward(&vals, dim, &bg, &blend, &gmap).unwrap();
        let at_vals = |p: &[DVec3]| loss(p, &vals);
        let (worst, largest) = worst_coordinate_error(&pos, &grad.positions, &at_vals);
        assert!(largest > 1.0, "gradients are not trivial: {largest}");
        let (an, fd) = directional(&pos, &grad.positions, &at_vals, &mut rng);
        let dir_err = (fd - an).abs() / an.abs();
        // Values: L is linear in them, so central differences are exact up to rounding.
        let mut order: Vec<usize> = (0..vals.len()).collect();
        order.sort_by(|a, b| grad.values[*b].abs().total_cmp(&grad.values[*a].abs()));
        let mut worst_v: f64 = 0.0;
        for &q in order.iter().take(24) {
            let fd = central_difference(&|v: &[f64]| loss(&pos, v), &vals, q, 1e-4);
            worst_v = worst_v.max((fd - grad.values[q]).abs() / grad.values[q].abs());
        }
        eprintln!(
            "{size}² γ={}: positions worst {worst:e} (largest {:e}), directional {dir_err:e}, values worst {worst_v:e}",
            blend.gamma, largest
        );
        assert!(worst <= 1e-6, "{size}² γ={}: worst relative error {worst:e}", blend.gamma);
        assert!(dir_err <= 1e-6, "{size}²: directional {an} vs {fd}");
        assert!(worst_v <= 1e-6, "{size}²: values worst relative error {worst_v:e}");
        // Vertices nowhere near the image get nothing; unused values get nothing.
        assert!(grad.values.iter().any(|&g| g != 0.0));
        // The fused pass: the loss sees the forward's map (to rounding) and the gradients
        // are the backward's (bit for bit for the positions, with or without the values).
        let forward = r.soft_attributes(&vals, dim, &bg, &blend).unwrap();
        for with_values in [true, false] {
            let mut seen = Vec::new();
            let fused = r
                .soft_attributes_with_backward(&vals, dim, &bg, &blend, with_values, &mut |map| {
                    seen = map.to_vec();
                    Ok(gmap.clone())
                })
                .unwrap();
            assert!(
                seen.iter().zip(&forward).all(|(a, b)| (a - b).abs() <= 1e-12),
                "the map is the forward's"
            );
            assert_eq!(fused.positions, grad.positions);
            if with_values {
                assert_eq!(fused.values, grad.values);
            } else {
                assert!(fused.values.is_empty());
            }
        }
        // A map gradient of the wrong size is refused.
        assert!(r
            .soft_attributes_with_backward(&vals, dim, &bg, &blend, false, &mut |_| Ok(vec![0.0; 3]))
            .is_err());
    }
}

/// The z̃max term (δ clamped to ε): one face, values 0 on background 1, the loss on one faint band
/// pixel. Moving the face along the eye rays keeps its projection, so C is unchanged and
/// the gradient along that motion is 0; the ordinary depth term alone would give
/// `G·δ·w(c − bg)/(γZ²) ≠ 0`. Lateral motion still has a gradient, matching FD.
#[test]
fn attribute_gradients_include_the_max_depth_term() {
    let eye = DVec3::new(0.0, 0.0, 2.0);
    let cam = Camera::look_at(64, 64, eye, DVec3::ZERO, DVec3::Y);
    let pos = [DVec3::new(-0.4, -0.3, 0.1), DVec3::new(0.4, -0.3, -0.1), DVec3::new(0.0, 0.5, 0.0)];
    let faces = [[0u32, 1, 2]];
    let opts = SoftOptions::default();
    let blend = BlendOptions::default();
    let vals = [0.0, 0.0, 0.0];
    let r = SoftRasterizer::new(&pos, &faces, &cam, &opts, None).unwrap();
    let alpha = r.forward().alpha();
    let band = (0..64 * 64).find(|&q| alpha[q] > 2e-4 && alpha[q] < 1e-3).expect("a faint band pixel");
    let mut gmap = vec![0.0; 64 * 64];
    gmap[band] = 1.0;
    let grad = r.soft_attributes_backward(&vals, 1, &[1.0], &blend, &gmap).unwrap();
    let along: f64 = grad.positions.iter().zip(&pos).map(|(g, p)| g.dot(*p - eye)).sum();
    let norm: f64 = grad.positions.iter().zip(&pos).map(|(g, p)| g.length() * (*p - eye).length()).sum();
    let loss = |p: &[DVec3]| -> f64 {
        let r = SoftRasterizer::new(p, &faces, &cam, &opts, None).unwrap();
        r.soft_attributes(&vals, 1, &[1.0], &blend).unwrap()[band]
    };
    let x2 = |x: &[f64]| {
        let mut p = pos;
        p[2].x = x[0];
        loss(&p)
    };
    let fd = central_difference(&x2, &[pos[2].x], 0, 1e-7);
    eprintln!(
        "band pixel {band}: along the eye rays {along:e} (scale {norm:e}); x₂ {} vs FD {fd}",
        grad.positions[2].x
    );
    assert!(norm > 1e-6, "the band pixel has a gradient: {norm:e}");
    assert!(along.abs() <= 1e-9 * norm, "along the eye rays {along:e} vs {norm:e}");
    assert!((fd - grad.positions[2].x).abs() <= 1e-6 * fd.abs());
}

/// The attribute backward is bit-identical for 1 and 4 threads.
#[test]
fn attribute_gradients_do_not_depend_on_threads() {
    let m = ellipsoid(6);
    let pos: Vec<DVec3> = m.positions.iter().map(|p| p.as_dvec3()).collect();
    let cam = &random_views(1, 48, 0.3, DVec3::ZERO, 2)[0];
    let mut rng = rand::rngs::StdRng::seed_from_u64(8);
    let vals: Vec<f64> = (0..pos.len() * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
    let gmap: Vec<f64> = (0..48 * 48 * 2).map(|_| rng.random_range(-1.0..1.0)).collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let r = SoftRasterizer::new(&pos, &m.faces, cam, &SoftOptions::default(), None).unwrap();
            r.soft_attributes_backward(&vals, 2, &[0.0, 0.0], &BlendOptions::default(), &gmap).unwrap()
        })
    };
    let (a, b) = (run(1), run(4));
    assert_eq!(a.positions, b.positions);
    assert_eq!(a.values, b.values);
}

/// The same check on the procedural foot with its cap left out, at FIND's σ, from a
/// random FIND view: gradients on masked-only vertices are zero, the rest match FD.
#[test]
fn gradients_match_finite_differences_on_the_masked_foot() {
    let m = shapes::foot(8);
    let cap = m.face_mask("cap").unwrap();
    let pos: Vec<DVec3> = m.positions.iter().map(|p| p.as_dvec3()).collect();
    let (lo, hi) = m.bounds().unwrap();
    let cam = &random_views(1, 64, 0.3, ((lo + hi) / 2.0).as_dvec3(), 9)[0];
    let opts = SoftOptions::default();
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let wts: Vec<f64> = (0..64 * 64).map(|_| rng.random_range(-1.0..1.0)).collect();
    let loss = |p: &[DVec3]| -> f64 {
        let s = SoftRasterizer::new(p, &m.faces, cam, &opts, Some(&cap)).unwrap().forward();
        s.alpha().iter().zip(&wts).map(|(a, w)| a * w).sum()
    };
    let r = SoftRasterizer::new(&pos, &m.faces, cam, &opts, Some(&cap)).unwrap();
    let grad = r.backward(&r.forward(), &wts);
    // Vertices used only by cap faces get nothing.
    let mut used = vec![false; pos.len()];
    for (f, tri) in m.faces.iter().enumerate() {
        if !cap[f] {
            tri.iter().for_each(|&v| used[v as usize] = true);
        }
    }
    assert!(used.iter().any(|u| !u));
    assert!(grad.iter().zip(&used).all(|(g, &u)| u || *g == DVec3::ZERO));
    let (worst, _) = worst_coordinate_error(&pos, &grad, &loss);
    eprintln!("masked foot 64²: worst relative error {worst:e}");
    assert!(worst <= 1e-6, "worst relative error {worst:e}");
}

/// As σ → 0 the thresholded soft silhouette tends to the hard one (oracle 5), and at
/// FIND's σ = 1e-4 the covered interior saturates (oracle 8).
#[test]
fn soft_tends_to_hard() {
    let m = ellipsoid(20);
    let cam = &random_views(1, 128, 0.3, DVec3::ZERO, 11)[0];
    let hard: Vec<bool> =
        rasterize(&m.positions, &m.faces, cam, None).unwrap().face.iter().map(|&f| f >= 0).collect();
    let mut last = 0.0;
    for (sigma, want) in [(1e-5, 0.97), (1e-6, 0.99), (1e-7, 0.995)] {
        let s = soft_silhouette(&m, cam, &SoftOptions { sigma, blur_radius: None }, None).unwrap();
        let soft: Vec<bool> = s.alpha().iter().map(|&a| a > 0.5).collect();
        let v = iou(&soft, &hard);
        eprintln!("σ = {sigma}: soft > 0.5 vs hard IoU {v:.5}");
        assert!(v >= want && v >= last, "σ = {sigma}: IoU {v}");
        last = v;
    }
    let s = soft_silhouette(&m, cam, &SoftOptions::default(), None).unwrap();
    let min_in = s.alpha().iter().zip(&hard).filter(|(_, h)| **h).map(|(a, _)| *a).fold(1.0, f64::min);
    assert!(min_in >= 0.93, "interior alpha {min_in}");
    // Far from the object the silhouette is exactly 0.
    assert_eq!(s.transmittance[0], 1.0);
}

/// One big triangle with a horizontal edge: a pixel r px outside gets
/// D = sigmoid(−4r²/(S²σ)) (oracle 2).
#[test]
fn single_edge_values() {
    let cam = Camera::look_at(256, 256, DVec3::new(0.0, 0.0, 1.0), DVec3::ZERO, DVec3::Y);
    let v = cam.view().unwrap();
    // World y = 0 is NDC y = 0, the boundary between rows 127 and 128 (0.5 px from each centre).
    let pos = [DVec3::new(-5.0, 0.0, 0.0), DVec3::new(5.0, 0.0, 0.0), DVec3::new(0.0, -5.0, 0.0)];
    let r = SoftRasterizer::new(&pos, &[[0, 1, 2]], &cam, &SoftOptions::default(), None).unwrap();
    let a = r.forward().alpha();
    for (row, px) in [(127usize, 0.5f64), (126, 1.5)] {
        let want = sigmoid(-4.0 * px * px / (256.0 * 256.0 * 1e-4));
        assert!((a[row * 256 + 128] - want).abs() < 1e-9, "row {row}: {} vs {want}", a[row * 256 + 128]);
    }
    let inside = 1.0 - sigmoid(-4.0 * 0.25 / (256.0 * 256.0 * 1e-4));
    assert!((a[128 * 256 + 128] - inside).abs() < 1e-9);
    assert!((v.focal - 3f64.sqrt()).abs() < 1e-12);
}

/// Softmax blend oracles (render-parts.md oracle 10): no faces → background; deep inside
/// one face → its colour; a band pixel → the colour at full strength while alpha < 0.5;
/// two faces with the same projection Δz̃ apart → weights in the ratio exp(Δz̃/γ).
#[test]
fn soft_attributes_follow_the_softmax_blend() {
    let cam = Camera::look_at(64, 64, DVec3::new(0.0, 0.0, 2.0), DVec3::ZERO, DVec3::Y);
    let tri = [DVec3::new(-0.4, -0.3, 0.0), DVec3::new(0.4, -0.3, 0.0), DVec3::new(0.0, 0.5, 0.0)];
    // A second copy scaled about the eye: the same projection, 1 cm further away.
    let k = 2.01 / 2.0;
    let eye = DVec3::new(0.0, 0.0, 2.0);
    let far: Vec<DVec3> = tri.iter().map(|&p| eye + (p - eye) * k).collect();
    let pos: Vec<DVec3> = tri.iter().copied().chain(far.iter().copied()).collect();
    let vals = [1.0, 1.0, 1.0, 5.0, 5.0, 5.0];
    let opts = SoftOptions::default();
    let blend = BlendOptions::default();
    let one = SoftRasterizer::new(&pos, &[[0, 1, 2]], &cam, &opts, None).unwrap();
    let c = one.soft_attributes(&vals, 1, &[-3.0], &blend).unwrap();
    let alpha = one.forward().alpha();
    let centre = 36 * 64 + 32; // inside, away from the edges
    assert!((c[centre] - 1.0).abs() < 1e-9, "{}", c[centre]);
    assert_eq!(c[0], -3.0, "background");
    let band = (0..64 * 64).find(|&q| alpha[q] > 0.05 && alpha[q] < 0.5).expect("a band pixel");
    assert!((c[band] - 1.0).abs() < 1e-6, "bleed: {}", c[band]);
    let two = SoftRasterizer::new(&pos, &[[0, 1, 2], [3, 4, 5]], &cam, &opts, None).unwrap();
    let c2 = two.soft_attributes(&vals, 1, &[0.0], &blend).unwrap();
    let dzt = (far[0].z - tri[0].z).abs() / (blend.zfar - blend.znear);
    let r = (-dzt / blend.gamma).exp();
    let want = (1.0 + 5.0 * r) / (1.0 + r);
    assert!((c2[centre] - want).abs() < 1e-6, "{} vs {want}", c2[centre]);
}

/// At small σ and γ the soft map of a linear field equals the hard perspective-correct
/// interpolation inside the silhouette.
#[test]
fn soft_attributes_tend_to_hard_interpolation() {
    let m = ellipsoid(10);
    let cam = &random_views(1, 64, 0.3, DVec3::ZERO, 4)[0];
    let pos: Vec<DVec3> = m.positions.iter().map(|p| p.as_dvec3()).collect();
    let vals: Vec<f64> = pos.iter().map(|p| 10.0 * p.x - 5.0 * p.y + p.z).collect();
    let r = SoftRasterizer::new(&pos, &m.faces, cam, &SoftOptions { sigma: 1e-7, blur_radius: None }, None)
        .unwrap();
    let blend = BlendOptions { gamma: 1e-5, ..BlendOptions::default() };
    let soft = r.soft_attributes(&vals, 1, &[0.0], &blend).unwrap();
    let frags = rasterize(&m.positions, &m.faces, cam, None).unwrap();
    let v32: Vec<f32> = vals.iter().map(|&v| v as f32).collect();
    let hard = super::super::raster::interpolate(&frags, &m.faces, &v32, 1);
    let alpha = r.forward().alpha();
    let mut n = 0;
    for q in 0..64 * 64 {
        if frags.face[q] >= 0 && alpha[q] > 0.999 {
            n += 1;
            assert!((soft[q] - hard[q] as f64).abs() < 2e-3, "pixel {q}: {} vs {}", soft[q], hard[q]);
        }
    }
    assert!(n > 300, "{n} interior pixels");
}

#[test]
fn masked_faces_are_left_out() {
    let m = shapes::foot(6);
    let cam = Camera::look_at(64, 64, DVec3::new(-0.05, 0.0, 0.5), DVec3::new(-0.05, 0.0, 0.0), DVec3::X);
    let cap = m.face_mask("cap").unwrap();
    let mut cut = m.clone();
    cut.retain_faces(&cap.iter().map(|c| !c).collect::<Vec<_>>());
    let a = soft_silhouette(&m, &cam, &SoftOptions::default(), Some("cap")).unwrap();
    let b = soft_silhouette(&cut, &cam, &SoftOptions::default(), None).unwrap();
    assert_eq!(a.transmittance, b.transmittance);
    let full = soft_silhouette(&m, &cam, &SoftOptions::default(), None).unwrap();
    assert_ne!(a.transmittance, full.transmittance);
}
