//! Gradients of every loss against central finite differences (F64), values against
//! brute-force computations, and the behaviour of the contrastive loss under descent.

use super::*;
use crate::mesh::draw_surface_samples;
use crate::shapes;
use candle_core::{DType, Device, Var};
use rand::{Rng, SeedableRng};

type LossFn<'a> = &'a dyn Fn(&Tensor) -> crate::Result<Tensor>;

fn rng(seed: u64) -> rand::rngs::StdRng {
    rand::rngs::StdRng::seed_from_u64(seed)
}

fn random(n: usize, lo: f64, hi: f64, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    (0..n).map(|_| r.random_range(lo..hi)).collect()
}

fn tensor(x: &[f64], rows: usize) -> Tensor {
    Tensor::from_slice(x, (rows, x.len() / rows), &Device::Cpu).unwrap()
}

fn scalar(t: &Tensor) -> f64 {
    t.to_dtype(DType::F64).unwrap().to_scalar::<f64>().unwrap()
}

/// The loss and its autodiff gradient at `x` (an `[rows, x.len()/rows]` tensor).
fn analytic(f: LossFn, x: &[f64], rows: usize) -> (f64, Vec<f64>) {
    let var = Var::from_tensor(&tensor(x, rows)).unwrap();
    let l = f(var.as_tensor()).unwrap();
    assert_eq!(l.dims(), &[] as &[usize], "the loss is a scalar");
    let g = l.backward().unwrap();
    let grad = match g.get(var.as_tensor()) {
        Some(g) => g.flatten_all().unwrap().to_vec1::<f64>().unwrap(),
        None => vec![0.0; x.len()],
    };
    (scalar(&l), grad)
}

use crate::testing::central_differences as numeric;

/// Asserts autodiff = central differences to `tol` relative to the largest component.
fn check_gradient(f: LossFn, x: &[f64], rows: usize, h: f64, tol: f64) -> Vec<f64> {
    let (_, a) = analytic(f, x, rows);
    let n = numeric(&|y| scalar(&f(&tensor(y, rows)).unwrap()), x, h);
    let scale = n.iter().fold(0f64, |m, v| m.max(v.abs())).max(1e-12);
    for (i, (a, n)) in a.iter().zip(&n).enumerate() {
        assert!(
            (a - n).abs() <= tol * scale,
            "component {i}: autodiff {a} vs finite differences {n} (scale {scale})"
        );
    }
    a
}

fn flat(points: &[Vec3]) -> Vec<f64> {
    points.iter().flat_map(|p| [p.x as f64, p.y as f64, p.z as f64]).collect()
}

#[test]
fn sample_points_gradient_is_the_barycentric_weights() {
    let m = shapes::cube_sphere(2);
    let s = draw_surface_samples(&m.positions, &m.faces, None, 50, &mut rng(1)).unwrap();
    let r = tensor(&random(150, -1.0, 1.0, 2), 50);
    let faces = m.faces.clone();
    let f = |v: &Tensor| -> crate::Result<Tensor> {
        let p = sample_points(v, &faces, &s)?;
        Ok((p * &r).unwrap().sum_all().unwrap())
    };
    check_gradient(&f, &flat(&m.positions), m.vertex_count(), 1e-6, 1e-7);
    // Values: the tensor points equal the CPU positions.
    let p = sample_points(&tensor(&flat(&m.positions), m.vertex_count()), &m.faces, &s).unwrap();
    let p = p.to_vec2::<f64>().unwrap();
    for (a, b) in p.iter().zip(s.positions(&m.positions, &m.faces)) {
        assert!((a[0] - b.x as f64).abs() + (a[1] - b.y as f64).abs() + (a[2] - b.z as f64).abs() < 1e-6);
    }
}

#[test]
fn chamfer_gradient_in_both_clouds_and_both_distances() {
    // Well-separated random clouds (30 and 40 points in a unit cube): no nearest-neighbour
    // switch within the step.
    let a = random(90, 0.0, 1.0, 3);
    let b = random(120, 0.0, 1.0, 4);
    for distance in [ChamferDistance::Squared, ChamferDistance::Euclidean] {
        let bt = tensor(&b, 40);
        let fa = |x: &Tensor| chamfer(x, &bt, distance);
        check_gradient(&fa, &a, 30, 1e-7, 1e-5);
        let at = tensor(&a, 30);
        let fb = |x: &Tensor| chamfer(&at, x, distance);
        check_gradient(&fb, &b, 40, 1e-7, 1e-5);
    }
}

/// A trimmed chamfer against a brute-force one over the kept pairs: `a` is `b` moved a
/// little plus 10 far outliers; trimming 10 % drops exactly those (known answer), and its
/// gradient matches differences.
#[test]
fn trimmed_chamfer_drops_the_largest_distances() {
    let b = random(270, 0.0, 1.0, 8);
    let mut a: Vec<f64> = b.iter().map(|v| v + 0.001).collect();
    a.extend((0..30).map(|k| 5.0 + k as f64));
    let (at, bt) = (tensor(&a, 100), tensor(&b, 90));
    let full = chamfer(&at, &bt, ChamferDistance::Squared).unwrap().to_scalar::<f64>().unwrap();
    let trimmed =
        chamfer_trimmed(&at, &bt, ChamferDistance::Squared, 0.1).unwrap().to_scalar::<f64>().unwrap();
    // Kept: the 90 moved points, each 0.001 off per coordinate both ways.
    let want = 2.0 * 3.0 * 1e-6;
    assert!((trimmed - want).abs() < 1e-9, "trimmed {trimmed} vs {want}");
    assert!(full > 10.0, "the outliers count untrimmed: {full}");
    assert_eq!(
        chamfer_trimmed(&at, &bt, ChamferDistance::Squared, 0.0).unwrap().to_scalar::<f64>().unwrap(),
        full
    );
    // The gradient, on offsets that differ from point to point (so no distance ties decide
    // which pairs are kept).
    let noise = random(270, -0.01, 0.01, 9);
    let mut a: Vec<f64> = b.iter().zip(&noise).map(|(v, n)| v + n).collect();
    a.extend((0..30).map(|k| 5.0 + k as f64));
    let f = |x: &Tensor| chamfer_trimmed(x, &bt, ChamferDistance::Squared, 0.1);
    check_gradient(&f, &a, 100, 1e-7, 1e-5);
}

#[test]
fn chamfer_matches_brute_force_in_f32_and_f64() {
    let a = random(300, -0.1, 0.1, 5);
    let b = random(450, -0.1, 0.1, 6);
    let pts = |x: &[f64]| x.chunks(3).map(|c| [c[0], c[1], c[2]]).collect::<Vec<_>>();
    let (pa, pb) = (pts(&a), pts(&b));
    let nn = |p: [f64; 3], q: &[[f64; 3]]| {
        q.iter()
            .map(|q| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
            .fold(f64::MAX, f64::min)
    };
    let mean = |v: Vec<f64>| v.iter().sum::<f64>() / v.len() as f64;
    let sq = mean(pa.iter().map(|&p| nn(p, &pb)).collect()) + mean(pb.iter().map(|&p| nn(p, &pa)).collect());
    let eu = mean(pa.iter().map(|&p| nn(p, &pb).sqrt()).collect())
        + mean(pb.iter().map(|&p| nn(p, &pa).sqrt()).collect());
    for dtype in [DType::F64, DType::F32] {
        let (ta, tb) = (tensor(&a, 100).to_dtype(dtype).unwrap(), tensor(&b, 150).to_dtype(dtype).unwrap());
        let s = scalar(&chamfer(&ta, &tb, ChamferDistance::Squared).unwrap());
        let e = scalar(&chamfer(&ta, &tb, ChamferDistance::Euclidean).unwrap());
        assert!((s - sq).abs() < 1e-5 * sq, "{dtype:?}: squared {s} vs brute force {sq}");
        assert!((e - eu).abs() < 1e-5 * eu, "{dtype:?}: euclidean {e} vs brute force {eu}");
    }
    // Identical clouds: zero, with a finite (zero) gradient even for plain distances.
    let f = |x: &Tensor| chamfer(x, &tensor(&a, 100), ChamferDistance::Euclidean);
    let (v, g) = analytic(&f, &a, 100);
    assert!(v.abs() < 1e-9 && g.iter().all(|g| g.is_finite() && g.abs() < 1e-9), "{v}");
}

#[test]
fn chamfer_through_sample_points_reaches_the_vertices() {
    let m = shapes::cube_sphere(2);
    let s = draw_surface_samples(&m.positions, &m.faces, None, 40, &mut rng(7)).unwrap();
    let target = tensor(&random(60, -1.5, 1.5, 8), 20);
    let faces = m.faces.clone();
    let f = |v: &Tensor| chamfer(&sample_points(v, &faces, &s)?, &target, ChamferDistance::Squared);
    let g = check_gradient(&f, &flat(&m.positions), m.vertex_count(), 1e-7, 1e-5);
    assert!(g.iter().any(|g| g.abs() > 1e-3));
}

/// The cotangent Laplacian loss with its weights held at `w` (per directed edge, as built
/// from `Smoothness::cotangent_weights`), in plain f64: the reference of the FD check.
fn laplacian_fixed(x: &[f64], edges: &[[u32; 2]], edge_w: &[f64], row_w: &[f64]) -> f64 {
    let n = x.len() / 3;
    let mut lv = vec![[0f64; 3]; n];
    for (e, &[a, b]) in edges.iter().enumerate() {
        for k in 0..3 {
            lv[a as usize][k] += edge_w[e] * x[3 * b as usize + k];
            lv[b as usize][k] += edge_w[e] * x[3 * a as usize + k];
        }
    }
    (0..n)
        .map(|i| (0..3).map(|k| (lv[i][k] * row_w[i] - x[3 * i + k]).powi(2)).sum::<f64>().sqrt())
        .sum::<f64>()
        / n as f64
}

#[test]
fn laplacian_gradient_with_weights_held_fixed() {
    let mut m = shapes::cube_sphere(3);
    let mut r = rng(9);
    for p in &mut m.positions {
        *p +=
            Vec3::new(r.random_range(-0.05..0.05), r.random_range(-0.05..0.05), r.random_range(-0.05..0.05));
    }
    let x = flat(&m.positions);
    let sm = Smoothness::new(&m.faces, m.vertex_count()).unwrap();
    let (edge_w, row_w) = sm.cotangent_weights(&tensor(&x, m.vertex_count())).unwrap();
    let reference = |y: &[f64]| laplacian_fixed(y, sm.edges(), &edge_w, &row_w);
    let f = |v: &Tensor| sm.laplacian(v);
    let (value, a) = analytic(&f, &x, m.vertex_count());
    assert!((value - reference(&x)).abs() < 1e-12, "{value} vs {}", reference(&x));
    let n = numeric(&reference, &x, 1e-6);
    let scale = n.iter().fold(0f64, |m, v| m.max(v.abs()));
    for (a, n) in a.iter().zip(&n) {
        assert!((a - n).abs() < 1e-6 * scale, "{a} vs {n}");
    }
    // Uniform weights are constant: plain finite differences.
    let su = Smoothness::new(&m.faces, m.vertex_count()).unwrap().with_weights(LaplacianWeights::Uniform);
    check_gradient(&|v: &Tensor| su.laplacian(v), &x, m.vertex_count(), 1e-6, 1e-6);
}

#[test]
fn cotangent_laplacian_vanishes_on_a_jittered_plane_uniform_does_not() {
    // Cotangent: zero on a flat sheet (interior rows; boundary rows are not), whatever the triangles.
    let mut g = shapes::grid(6, 0.0);
    let mut r = rng(10);
    for p in &mut g.positions {
        if p.x > 0.01 && p.x < 0.99 && p.y > 0.01 && p.y < 0.99 {
            *p += Vec3::new(r.random_range(-0.03..0.03), r.random_range(-0.03..0.03), 0.0);
        }
    }
    let sm = Smoothness::new(&g.faces, g.vertex_count()).unwrap();
    let d = sm
        .laplacian_offsets(&tensor(&flat(&g.positions), g.vertex_count()))
        .unwrap()
        .to_vec2::<f64>()
        .unwrap();
    for (i, p) in g.positions.iter().enumerate() {
        if p.x > 0.01 && p.x < 0.99 && p.y > 0.01 && p.y < 0.99 {
            let n = (d[i][0].powi(2) + d[i][1].powi(2) + d[i][2].powi(2)).sqrt();
            assert!(n < 1e-6, "interior vertex {i}: |δ| = {n}");
        }
    }
    // Uniform: not zero on the jittered sheet (it also evens the triangles).
    let su = Smoothness::new(&g.faces, g.vertex_count()).unwrap().with_weights(LaplacianWeights::Uniform);
    let d = su
        .laplacian_offsets(&tensor(&flat(&g.positions), g.vertex_count()))
        .unwrap()
        .to_vec2::<f64>()
        .unwrap();
    assert!(d.iter().any(|d| d[0].abs() > 1e-3));
}

#[test]
fn edge_length_gradient_and_value() {
    let m = shapes::cube_sphere(2);
    let x = flat(&m.positions);
    let sm = Smoothness::new(&m.faces, m.vertex_count()).unwrap();
    check_gradient(&|v: &Tensor| sm.edge_length(v), &x, m.vertex_count(), 1e-6, 1e-7);
    let em = crate::mesh::EdgeMap::new(&m);
    let brute = em
        .edges
        .iter()
        .map(|&[a, b]| (m.positions[a as usize] - m.positions[b as usize]).length_squared() as f64)
        .sum::<f64>()
        / em.edges.len() as f64;
    let v = scalar(&sm.edge_length(&tensor(&x, m.vertex_count())).unwrap());
    assert!((v - brute).abs() < 1e-6 * brute, "{v} vs {brute}");
}

#[test]
fn texture_gradient_and_reductions() {
    let pred = random(60, 0.0, 1.0, 11);
    let target = tensor(&random(60, 0.0, 1.0, 12), 20);
    let mask_v: Vec<f64> = (0..20).map(|i| (i % 3 != 0) as u8 as f64).collect();
    let mask = Tensor::from_slice(&mask_v, 20, &Device::Cpu).unwrap();
    for red in [TextureReduction::Masked, TextureReduction::All] {
        let g = check_gradient(&|p: &Tensor| texture_with(p, &target, &mask, red), &pred, 20, 1e-6, 1e-7);
        // Masked samples get no gradient.
        for i in (0..20).step_by(3) {
            assert!(g[3 * i..3 * i + 3].iter().all(|&g| g == 0.0));
        }
    }
    let t = target.to_vec2::<f64>().unwrap();
    let (mut se, mut k) = (0.0, 0.0);
    for i in 0..20 {
        for c in 0..3 {
            se += mask_v[i] * (pred[3 * i + c] - t[i][c]).powi(2);
            k += mask_v[i];
        }
    }
    let masked = scalar(&texture(&tensor(&pred, 20), &target, &mask).unwrap());
    let all = scalar(&texture_with(&tensor(&pred, 20), &target, &mask, TextureReduction::All).unwrap());
    assert!((masked - se / k).abs() < 1e-12 && (all - se / 60.0).abs() < 1e-12);
    // Everything masked: 0, not NaN.
    let none = Tensor::zeros(20, DType::F64, &Device::Cpu).unwrap();
    assert_eq!(scalar(&texture(&tensor(&pred, 20), &target, &none).unwrap()), 0.0);
}

fn labels() -> Vec<Vec<f32>> {
    // T-Pose, T-Pose, Dorsiflex, Plantarflex, Lateral + Toe Flexion, Lateral.
    let mut l = vec![vec![0f32; 8]; 6];
    l[0][0] = 1.0;
    l[1][0] = 1.0;
    l[2][1] = 1.0;
    l[3][1] = -1.0;
    l[4][3] = -1.0;
    l[4][4] = -1.0;
    l[5][3] = -1.0;
    l
}

#[test]
fn contrastive_gradient_on_both_sides_of_the_margin() {
    let l = labels();
    let mut r = rng(13);
    let pairs = contrastive_pairs(6, 15, &mut r);
    assert_eq!(pairs.len(), 15);
    // Codes in 4-d spread so that some pair distances are below the margin and some above.
    let codes = random(24, -0.4, 0.4, 14);
    let t = tensor(&codes, 6).to_vec2::<f64>().unwrap();
    let dist = |i: usize, j: usize| t[i].iter().zip(&t[j]).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    let ds: Vec<f64> = pairs.iter().map(|&(i, j)| dist(i, j)).collect();
    assert!(ds.iter().any(|&d| d < 0.5) && ds.iter().any(|&d| d > 0.5), "{ds:?}");
    assert!(ds.iter().any(|&d| d * d < 0.5) && ds.iter().any(|&d| d * d > 0.5));
    for similarity in [Similarity::Dot, Similarity::Clamped, Similarity::Cosine] {
        for hinge in [Hinge::Distance, Hinge::SquaredDistance] {
            let o = ContrastiveOptions { similarity, hinge };
            check_gradient(&|c: &Tensor| contrastive(c, &l, &pairs, 0.5, &o), &codes, 6, 1e-6, 1e-6);
        }
    }
    // The value against the formula.
    let o = ContrastiveOptions::default();
    let v = scalar(&contrastive(&tensor(&codes, 6), &l, &pairs, 0.5, &o).unwrap());
    let expect = pairs
        .iter()
        .map(|&(i, j)| {
            let (y, d) = (o.similarity(&l[i], &l[j]), dist(i, j));
            y * d * d + (1.0 - y) * (0.5 - d).max(0.0).powi(2)
        })
        .sum::<f64>()
        / pairs.len() as f64;
    assert!((v - expect).abs() < 1e-12, "{v} vs {expect}");
    // Equal codes (d = 0): a finite gradient.
    let same = vec![0.1; 24];
    let (v, g) = analytic(&|c: &Tensor| contrastive(c, &l, &pairs, 0.5, &o), &same, 6);
    assert!(v.is_finite() && g.iter().all(|g| g.is_finite()), "{v} {g:?}");
}

#[test]
fn similarity_options() {
    let l = labels();
    let (dot, clamp, cos) = (
        ContrastiveOptions { similarity: Similarity::Dot, ..Default::default() },
        ContrastiveOptions { similarity: Similarity::Clamped, ..Default::default() },
        ContrastiveOptions::default(),
    );
    assert_eq!(dot.similarity(&l[2], &l[3]), -1.0); // Dorsiflex vs Plantarflex
    assert_eq!(clamp.similarity(&l[2], &l[3]), 0.0);
    assert_eq!(cos.similarity(&l[2], &l[3]), 0.0);
    assert_eq!(dot.similarity(&l[4], &l[4]), 2.0); // two shared labels
    assert_eq!(clamp.similarity(&l[4], &l[4]), 1.0);
    assert!((cos.similarity(&l[4], &l[4]) - 1.0).abs() < 1e-12);
    assert!((cos.similarity(&l[4], &l[5]) - 0.5f64.sqrt()).abs() < 1e-9);
    assert_eq!(cos.similarity(&[0.0; 8], &l[0]), 0.0);
}

/// Plain gradient descent on the contrastive loss alone.
fn descend(
    codes: &[f64],
    labels: &[Vec<f32>],
    o: &ContrastiveOptions,
    steps: usize,
    lr: f64,
) -> Vec<Vec<f64>> {
    let b = labels.len();
    let var = Var::from_tensor(&tensor(codes, b)).unwrap();
    let pairs = contrastive_pairs(b, usize::MAX, &mut rng(0));
    for _ in 0..steps {
        let l = contrastive(var.as_tensor(), labels, &pairs, 0.5, o).unwrap();
        let g = l.backward().unwrap();
        let step = (g.get(var.as_tensor()).unwrap() * lr).unwrap();
        var.set(&(var.as_tensor() - step).unwrap()).unwrap();
    }
    var.as_tensor().to_vec2::<f64>().unwrap()
}

#[test]
fn contrastive_descent_pulls_equal_labels_together_and_pushes_others_to_the_margin() {
    // Three pose groups of three scans each: T-Pose, Dorsiflex, Plantarflex.
    let mut labels = vec![vec![0f32; 8]; 9];
    for i in 0..3 {
        labels[i][0] = 1.0;
        labels[3 + i][1] = 1.0;
        labels[6 + i][1] = -1.0;
    }
    let codes = random(9 * 8, -0.05, 0.05, 15);
    let z = descend(&codes, &labels, &ContrastiveOptions::default(), 3000, 0.5);
    let dist = |i: usize, j: usize| z[i].iter().zip(&z[j]).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    let (mut within, mut between) = (0f64, f64::MAX);
    for i in 0..9 {
        for j in i + 1..9 {
            if i / 3 == j / 3 {
                within = within.max(dist(i, j));
            } else {
                between = between.min(dist(i, j));
            }
        }
    }
    eprintln!("contrastive descent: max distance within label groups {within:.2e}, min between {between:.4}");
    assert!(within < 1e-3, "largest distance between equal-label codes {within}");
    assert!(between > 0.5 - 1e-3, "smallest distance between different-label codes {between}");
}

#[test]
fn dot_similarity_is_unbounded_below_for_opposite_poses() {
    // Dorsiflex vs Plantarflex under the paper's y = l_i·l_j = −1: the loss −d² + 2·hinge
    // keeps falling as the codes separate; the default (cosine, y = 0) stops at the margin.
    let mut labels = vec![vec![0f32; 8]; 2];
    labels[0][1] = 1.0;
    labels[1][1] = -1.0;
    let codes = random(16, -0.05, 0.05, 16);
    let far = |o: &ContrastiveOptions| {
        let z = descend(&codes, &labels, o, 100, 0.1);
        z[0].iter().zip(&z[1]).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt()
    };
    let d_dot = far(&ContrastiveOptions::paper());
    let d_cos = far(&ContrastiveOptions::default());
    eprintln!("opposite poses after descent: dot similarity d = {d_dot:.2}, cosine d = {d_cos:.4}");
    assert!(d_dot > 10.0, "dot similarity: distance after descent {d_dot}");
    assert!((d_cos - 0.5).abs() < 0.02, "cosine similarity: distance after descent {d_cos}");
}

#[test]
fn surface_samples_follow_area_and_exclusion() {
    // Two faces with areas 1 and 3 (ratio 1:3): chi-square with one degree of freedom.
    let p = vec![
        Vec3::ZERO,
        Vec3::new(2.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(5.0, 0.0, 0.0),
        Vec3::new(8.0, 0.0, 0.0),
        Vec3::new(5.0, 2.0, 0.0),
    ];
    let f = vec![[0, 1, 2], [3, 4, 5]];
    let n = 40000;
    let s = draw_surface_samples(&p, &f, None, n, &mut rng(17)).unwrap();
    let big = s.face.iter().filter(|&&f| f == 1).count() as f64;
    let (e0, e1) = (n as f64 * 0.25, n as f64 * 0.75);
    let chi2 = (n as f64 - big - e0).powi(2) / e0 + (big - e1).powi(2) / e1;
    assert!(chi2 < 10.83, "chi-square {chi2} (p < 0.001)");
    // Uniform inside a face: each barycentric coordinate has mean 1/3 and P(w < 1/2) = 3/4.
    for k in 0..3 {
        let mean = s.bary.iter().map(|w| w[k] as f64).sum::<f64>() / n as f64;
        let below = s.bary.iter().filter(|w| w[k] < 0.5).count() as f64 / n as f64;
        assert!((mean - 1.0 / 3.0).abs() < 0.005 && (below - 0.75).abs() < 0.01, "w{k}: {mean} {below}");
    }
    assert!(s.bary.iter().all(|w| w.iter().all(|&x| x >= 0.0) && (w[0] + w[1] + w[2] - 1.0).abs() < 1e-6));
    let s = draw_surface_samples(&p, &f, Some(&[false, true]), 1000, &mut rng(18)).unwrap();
    assert!(s.face.iter().all(|&f| f == 0));
    // Seeded: the same stream gives the same samples.
    assert_eq!(
        draw_surface_samples(&p, &f, None, 100, &mut rng(3)).unwrap(),
        draw_surface_samples(&p, &f, None, 100, &mut rng(3)).unwrap()
    );
}

#[test]
fn loss_weights_defaults_and_json() {
    let w = LossWeights::default();
    assert_eq!(
        (w.chamfer, w.smooth, w.laplacian, w.edge, w.texture, w.contrastive),
        (1e4, 1e3, 0.1, 10.0, 1.0, 1.0)
    );
    let j = serde_json::to_string(&w).unwrap();
    assert_eq!(serde_json::from_str::<LossWeights>(&j).unwrap(), w);
    let partial: LossWeights = serde_json::from_str(r#"{"texture": 2}"#).unwrap();
    assert_eq!(partial, LossWeights { texture: 2.0, ..w });
    assert!(serde_json::from_str::<LossWeights>(r#"{"chamf": 1}"#).is_err());
    assert!(LossWeights { edge: -1.0, ..w }.check().is_err());
    assert!(w.check().is_ok());
}

#[test]
fn texture_sample_tensors() {
    let s = TextureSamples {
        points: vec![Vec3::X, Vec3::Y],
        colours: vec![[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]],
        mask: vec![true, false],
    };
    let (p, c, m) = s.tensors(DType::F64, &Device::Cpu).unwrap();
    assert_eq!((p.dims(), c.dims(), m.dims()), (&[2, 3][..], &[2, 3][..], &[2][..]));
    assert_eq!(m.to_vec1::<f64>().unwrap(), vec![1.0, 0.0]);
    assert!((c.to_vec2::<f64>().unwrap()[1][2] - 0.6).abs() < 1e-7);
}

#[test]
fn adam_on_chamfer_recovers_a_translation_in_f32() {
    use candle_nn::{AdamW, Optimizer, ParamsAdamW};
    // The template moved by (6, −4, 3) mm; Adam on a translation with fresh samples on the
    // moved template every step, as training does.
    let foot = shapes::foot(8);
    let shift = Vec3::new(0.006, -0.004, 0.003);
    let moved: Vec<Vec3> = foot.positions.iter().map(|&p| p + shift).collect();
    let dev = Device::Cpu;
    let template = points_tensor(&moved, DType::F32, &dev).unwrap();
    let mut r = rng(19);
    let ts = draw_surface_samples(&foot.positions, &foot.faces, None, 3000, &mut r).unwrap();
    let target = points_tensor(&ts.positions(&foot.positions, &foot.faces), DType::F32, &dev).unwrap();
    let t = Var::zeros((1, 3), DType::F32, &dev).unwrap();
    let params = ParamsAdamW { lr: 5e-4, weight_decay: 0.0, ..Default::default() };
    let mut adam = AdamW::new(vec![t.clone()], params).unwrap();
    let mut first = None;
    let mut last = 0.0;
    for _ in 0..150 {
        let s = draw_surface_samples(&moved, &foot.faces, None, 3000, &mut r).unwrap();
        let v = template.broadcast_add(t.as_tensor()).unwrap();
        let l =
            chamfer(&sample_points(&v, &foot.faces, &s).unwrap(), &target, ChamferDistance::Squared).unwrap();
        last = scalar(&l);
        first.get_or_insert(last);
        adam.backward_step(&l).unwrap();
    }
    let got = t.as_tensor().to_vec2::<f32>().unwrap()[0].clone();
    let err = (Vec3::new(got[0], got[1], got[2]) + shift).length();
    eprintln!(
        "translation error after 150 Adam steps: {:.3} mm; chamfer {:.3e} → {:.3e} m²",
        err * 1e3,
        first.unwrap(),
        last
    );
    assert!(err < 0.5e-3, "translation error {err} m");
}
