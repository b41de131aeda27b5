//! A PCA model fitted to a scan: the 9-DoF registration and the coefficients.
//!
//! The model is linear in its coefficients, so they are not found by gradient steps (as
//! FIND's codes are) but by alternation, as 3DMM fitting does: register the current shape to
//! the scan (9 DoF by chamfer, [`crate::register::register`]); bring the scan into the
//! model's frame through the inverse registration; pair every model vertex with its closest
//! point on the scan's surface and every scan sample with its nearest model vertex (the
//! worst `trim` fraction of each dropped for partial scans); solve the regularised linear
//! least squares, point to plane, `min_z Σ (n_vᵀ(mean_v + C_v z − target))² + λ n ‖z‖²` (a B×B
//! system; point-to-point pairs would pull vertices along the surface towards targets beside
//! them); repeat, and keep the state with the smallest mean surface distance to the scan
//! (the registered mean shape included: nearest-point alternation is not monotone in it).
//! `λ = prior · (1 mm)²` per pair: a Gaussian prior on unit-σ coefficients, weighing a one-σ
//! coefficient like a residual of `√prior` mm at every pair.

use super::{unapply, PcaModel};
use crate::error::{Error, Result};
use crate::geometry::{kept_by_distance, PointTree, TriangleBvh};
use crate::mesh::Mesh;
use crate::register::{Params, RegisterOptions};
use glam::Vec3;
use rayon::prelude::*;

/// How [`fit_scan`] runs.
#[derive(Debug, Clone, PartialEq)]
pub struct PcaFitOptions {
    /// Alternations of registration and coefficients. Default: 8.
    pub iterations: usize,
    /// The first registration (from the mean shape).
    pub register: RegisterOptions,
    /// Steps of each later registration (from the previous one, no search). Default: 100.
    pub reregister_steps: usize,
    /// Weight of the prior (see the module docs). Default: 0.01 (a one-σ coefficient weighs
    /// like a residual of 0.1 mm): on two held-out synthetic scans (a PCA of 12 scans of 6
    /// feet) it fitted to 0.915 and 1.479 mm from 0.962 and 2.337 mm registered, where 1
    /// gave 0.962 and 2.000 mm and 0.1 gave 0.962 and 1.813 mm.
    pub prior: f64,
    /// Scan surface samples pulling model vertices. Default: 10,000.
    pub scan_samples: usize,
    /// Fraction of the longest pairs dropped in each direction (0 for a whole scan).
    pub trim: f32,
    /// Seed of the samples.
    pub seed: u64,
}

impl PcaFitOptions {
    /// The default number of alternations.
    pub const DEFAULT_ITERATIONS: usize = 8;
    /// The default prior weight (see [`PcaFitOptions::prior`]).
    pub const DEFAULT_PRIOR: f64 = 0.01;
}

impl Default for PcaFitOptions {
    fn default() -> Self {
        PcaFitOptions {
            iterations: Self::DEFAULT_ITERATIONS,
            register: RegisterOptions::WHOLE,
            reregister_steps: 100,
            prior: Self::DEFAULT_PRIOR,
            scan_samples: 10_000,
            trim: 0.0,
            seed: 0,
        }
    }
}

/// A fitted scan.
#[derive(Debug, Clone)]
pub struct PcaFit {
    /// The model's mesh at the fitted coefficients, on the scan (its frame), flat grey.
    pub mesh: Mesh,
    /// The coefficients (unit σ).
    pub codes: Vec<f32>,
    /// The registration (official order, row vectors): model frame → scan.
    pub registration: Params,
    /// Mean point-to-surface distance to the scan after the first registration (metres).
    pub registered: f64,
    /// The same at the returned state: the best alternation (the registered mean shape
    /// when no alternation improves on it).
    pub fitted: f64,
    /// That distance after each alternation (metres).
    pub log: Vec<f64>,
}

/// The symmetric mean point-to-surface distance between two meshes on 4,000 samples each.
fn distance(a: &Mesh, b: &Mesh) -> f64 {
    crate::geometry::hausdorff(
        a,
        b,
        &crate::geometry::HausdorffOptions { sample_vertices: false, face_samples: 4000, seed: 7 },
    )
    .mean()
}

/// The coefficients best fitting the targets in the point-to-plane sense: per vertex, the
/// sum of its targets, their count and the vertex normal, so that each residual is
/// `nᵀ(mean_v + C_v z − target)` (a vertex is not pulled along the surface by targets that
/// lie beside it), with the prior `λ‖z‖²`.
fn solve_codes(model: &PcaModel, sums: &[Vec3], counts: &[f32], normals: &[Vec3], lambda: f64) -> Vec<f32> {
    let b = model.components.len();
    let mut a = vec![0f64; b * b];
    let mut rhs = vec![0f64; b];
    let mut cn = vec![0f64; b];
    for (v, (&w, s)) in counts.iter().zip(sums).enumerate() {
        if w == 0.0 {
            continue;
        }
        let n = normals[v].as_dvec3();
        let r = n.dot((*s - model.mean[v] * w).as_dvec3());
        for (i, c) in cn.iter_mut().enumerate() {
            *c = model.components[i][v].as_dvec3().dot(n);
        }
        for i in 0..b {
            rhs[i] += cn[i] * r;
            for j in i..b {
                a[i * b + j] += w as f64 * cn[i] * cn[j];
            }
        }
    }
    for i in 0..b {
        for j in 0..i {
            a[i * b + j] = a[j * b + i];
        }
        a[i * b + i] += lambda;
    }
    crate::geometry::solve_spd(&a, &rhs, b).into_iter().map(|x| x as f32).collect()
}

/// Fits `model` to `scan` (metres, anywhere; a left foot, or mirrored by the caller).
pub fn fit_scan(
    model: &PcaModel,
    scan: &Mesh,
    options: &PcaFitOptions,
    progress: &dyn Fn(usize),
) -> Result<PcaFit> {
    crate::register::check_mesh(scan).map_err(|e| e.at("scan"))?;
    if !((0.0..0.5).contains(&options.trim) && options.prior >= 0.0 && options.prior.is_finite()) {
        return Err(Error::invalid_argument(format!(
            "trim {} must be in [0, 0.5) and the prior {} not negative",
            options.trim, options.prior
        )));
    }
    let b = model.components.len();
    let mut z = vec![0f32; b];
    let mean_mesh = model.mesh(&z, None)?;
    let first = crate::register::register(&mean_mesh, scan, &options.register, &|| {})
        .map_err(|e| e.at("registering the PCA mean to the scan"))?;
    let mut reg = first.params;
    let registered = distance(&model.mesh(&z, Some(&reg))?, scan);
    let samples = scan.sample_surface_points(options.scan_samples.max(1), options.seed);
    // The best state seen (the registered mean counts): alternation is not monotone in the
    // surface distance, since its pairs are nearest points, not the distance itself.
    let mut best = (registered, z.clone(), reg);
    let mut log = Vec::with_capacity(options.iterations);
    for it in 0..options.iterations {
        // The scan in the model's frame.
        // (Positions and faces only: a textured scan is not copied every alternation.)
        let local = Mesh::new(scan.positions.iter().map(|&p| unapply(&reg, p)).collect(), scan.faces.clone());
        let local_samples: Vec<Vec3> = samples.iter().map(|&p| unapply(&reg, p)).collect();
        let x = model.shape(&z)?;
        let bvh = TriangleBvh::new(&local);
        let forward: Vec<(Vec3, f32)> = x
            .par_iter()
            .map(|&p| bvh.closest_point(p).map_or((p, f32::INFINITY), |h| (h.point, h.distance_sq)))
            .collect();
        let tree = PointTree::new(&x)?;
        let near = tree.nearest_all(&local_samples);
        let keep_f = kept_by_distance(&forward.iter().map(|f| f.1).collect::<Vec<_>>(), options.trim);
        let keep_b = kept_by_distance(&near.dist2, options.trim);
        let mut sums = vec![Vec3::ZERO; x.len()];
        let mut counts = vec![0f32; x.len()];
        for (v, (c, _)) in forward.iter().enumerate() {
            if keep_f[v] {
                sums[v] += *c;
                counts[v] += 1.0;
            }
        }
        for ((s, &v), &k) in local_samples.iter().zip(&near.index).zip(&keep_b) {
            if k {
                sums[v as usize] += *s;
                counts[v as usize] += 1.0;
            }
        }
        let n: f64 = counts.iter().map(|&c| c as f64).sum();
        let normals = model.mesh(&z, None)?.compute_vertex_normals();
        z = solve_codes(model, &sums, &counts, &normals, options.prior * 1e-6 * n);
        let shaped = model.mesh(&z, None)?;
        let ropts = RegisterOptions {
            init: false,
            start: Some(reg),
            steps: options.reregister_steps,
            // A refinement from a converged start: a fifth of the first registration's rate
            // (Adam moves each parameter by about the rate per step whatever the gradient).
            lr: options.register.lr * 0.2,
            seed: crate::seed::mix(options.register.seed ^ (it as u64 + 1)),
            ..options.register.clone()
        };
        reg = crate::register::register(&shaped, scan, &ropts, &|| {})
            .map_err(|e| e.at(format!("re-registering at alternation {it}")))?
            .params;
        let d = distance(&model.mesh(&z, Some(&reg))?, scan);
        log.push(d);
        if d < best.0 {
            best = (d, z.clone(), reg);
        }
        progress(it + 1);
    }
    let (fitted, z, reg) = best;
    let mesh = model.mesh(&z, Some(&reg))?;
    Ok(PcaFit { mesh, codes: z, registration: reg, registered, fitted, log })
}
