//! Comparing a generated foot with a real scan (the FIND template): both sliced at the same
//! height in their canonical frames, the generated one registered onto the real one
//! (rotation, translation, per-axis scale; [`crate::register`]), then the mean symmetric
//! point-to-surface distance on dense area-weighted samples (closest points by BVH).

use crate::error::Result;
use crate::geometry::{point_to_surface, TriangleBvh};
use crate::mesh::Mesh;
use crate::register::{register, RegisterOptions};
use crate::slice::{slice, SliceOptions};
use glam::Vec3;

/// The result of [`compare`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealismReport {
    /// Mean distance from samples of the generated foot to the real surface, metres.
    pub synth_to_real: f64,
    /// Mean distance from samples of the real foot to the generated surface, metres.
    pub real_to_synth: f64,
    /// The mean of the two, metres.
    pub symmetric: f64,
    /// 95th percentile of all distances, metres.
    pub p95: f64,
    /// Registration scale (per axis) applied to the generated foot.
    pub scale: [f64; 3],
}

fn samples(m: &Mesh, n: usize, seed: u64) -> Vec<Vec3> {
    m.sample_surface_points(n, seed)
}

/// Slices `real` (closed with a `cap` mask, or open) and `synth` (open at the shin) at
/// `height` above their lowest points, registers the generated foot onto the real one and
/// measures both ways on `n` samples each.
pub fn compare(real: &Mesh, synth: &Mesh, height: f64, n: usize) -> Result<RealismReport> {
    let opts = SliceOptions { height: Some(height), ..SliceOptions::default() };
    let r = slice(real, &opts)?.mesh;
    let s = slice(synth, &opts)?.mesh;
    let reg_opts = RegisterOptions { samples: 5000, steps: 400, ..RegisterOptions::WHOLE };
    let reg = register(&s, &r, &reg_opts, &|| {})?;
    let moved = reg.params.apply_mesh(reg.convention, &s);
    let (bvh_r, bvh_s) = (TriangleBvh::new(&r), TriangleBvh::new(&moved));
    let a = point_to_surface(&bvh_r, &samples(&moved, n, 11));
    let b = point_to_surface(&bvh_s, &samples(&r, n, 12));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let mut all: Vec<f64> = a.iter().chain(b.iter()).copied().collect();
    all.sort_by(|x, y| x.total_cmp(y));
    let p95 = all.get(all.len() * 95 / 100).copied().unwrap_or(0.0);
    let (ma, mb) = (mean(&a), mean(&b));
    Ok(RealismReport {
        synth_to_real: ma,
        real_to_synth: mb,
        symmetric: 0.5 * (ma + mb),
        p95,
        scale: reg.params.scale.to_array(),
    })
}
