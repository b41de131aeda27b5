//! Building a PCA model ([`build`]): the template registered and deformed onto every training
//! scan, the shapes brought back to the template's frame, their principal components.

use crate::error::{Error, Result};
use crate::io::npy::NpyArray;
use crate::mesh::Mesh;
use crate::register::nonrigid::{self, NonRigidOptions};
use crate::register::{Convention, Params, RegisterOptions};
use glam::{DMat3, DVec3, Vec3};
use rayon::prelude::*;
use std::path::Path;

use super::{PcaInfo, PcaModel};

/// The share of the template's diagonal a training scan's registration may end from it
/// when [`BuildOptions::register`] sets no bound (a deformable template starts far from
/// feet of other proportions: the registration's own default, 2 %, would refuse them).
pub const TRAINING_DISTANCE_SHARE: f64 = 0.1;

/// How [`build`] runs.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildOptions {
    /// At most this many components (`None`: every one with variance, at most N − 1).
    pub components: Option<usize>,
    /// The rigid step (defaults: `find-register`'s). Its `max_mean_distance` unset, a
    /// training scan whose registration ends farther than [`TRAINING_DISTANCE_SHARE`] of the
    /// template's bounding-box diagonal is refused (a scan of something else, or flipped).
    pub register: RegisterOptions,
    /// The non-rigid step.
    pub nonrigid: NonRigidOptions,
    /// `"all"` or `"tpose"`, recorded in `pca.json`.
    pub trained_on: String,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            components: None,
            register: RegisterOptions::WHOLE,
            nonrigid: NonRigidOptions::default(),
            trained_on: "all".into(),
        }
    }
}

impl BuildOptions {
    /// Refuses options that build no model, naming find-train pca's flag (a usage error):
    /// no components, a non-rigid trim outside [0, 0.5), and the two steps' own checks.
    pub fn check(&self) -> Result<()> {
        if self.components == Some(0) {
            return Err(Error::usage("--components must be at least 1"));
        }
        if !(0.0..0.5).contains(&self.nonrigid.trim) {
            return Err(Error::usage(format!("--trim must be in [0, 0.5), got {}", self.nonrigid.trim)));
        }
        self.register.check()
    }
}

/// A built model and the training scans' coefficients and registrations.
#[derive(Debug, Clone)]
pub struct Built {
    /// The model.
    pub model: PcaModel,
    /// Coefficients per training scan.
    pub codes: Vec<Vec<f32>>,
    /// Registration per training scan (template → scan, row vectors).
    pub registrations: Vec<Params>,
}

/// `x` brought back through the registration: `p = M⁻¹(x − t) / s` for `x = M(s ⊙ p) + t`.
pub fn unapply(params: &Params, x: Vec3) -> Vec3 {
    let m: DMat3 = params.linear(Convention::RowVector);
    ((m.inverse() * (x.as_dvec3() - params.translation)) / params.scale).as_vec3()
}

/// Builds a PCA model on `template` from `scans` (name, mesh in metres; any placement): each
/// scan registered, deformed onto, brought back into the template's frame; then the
/// principal components of those shapes. `progress` is called once per scan.
pub fn build(
    template: &Mesh,
    scans: &[(String, Mesh)],
    options: &BuildOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Built> {
    options.check()?;
    if scans.len() < 2 {
        return Err(Error::invalid_argument(format!("a PCA needs at least 2 scans, got {}", scans.len()))
            .with_fix("give a dataset with more scans (or leave the T-pose filter off)"));
    }
    crate::register::check_mesh(template).map_err(|e| e.at("template"))?;
    let fitted: Vec<Result<(Params, Vec<Vec3>, f64)>> = scans
        .par_iter()
        .enumerate()
        .map(|(i, (name, scan))| {
            let opts = RegisterOptions {
                seed: crate::seed::mix(options.register.seed ^ i as u64),
                max_mean_distance: options
                    .register
                    .max_mean_distance
                    .or(Some(TRAINING_DISTANCE_SHARE * template.diagonal() as f64)),
                ..options.register.clone()
            };
            let reg = crate::register::register(template, scan, &opts, &|| {})
                .map_err(|e| e.at(format!("registering the template to scan {name}")))?;
            let placed = reg.params.apply_mesh(Convention::RowVector, template);
            let x = nonrigid::deform(&placed, scan, &options.nonrigid)
                .map_err(|e| e.at(format!("deforming the template onto scan {name}")))?;
            let mut moved = placed.clone();
            moved.positions = x.clone();
            let d = crate::geometry::hausdorff(
                scan,
                &moved,
                &crate::geometry::HausdorffOptions { sample_vertices: false, face_samples: 4000, seed: 1 },
            )
            .mean();
            let local: Vec<Vec3> = x.iter().map(|&p| unapply(&reg.params, p)).collect();
            progress();
            Ok((reg.params, local, d))
        })
        .collect();
    let mut regs = Vec::with_capacity(scans.len());
    let mut shapes = Vec::with_capacity(scans.len());
    let mut dists = Vec::with_capacity(scans.len());
    for r in fitted {
        let (p, s, d) = r?;
        regs.push(p);
        shapes.push(s);
        dists.push(d);
    }
    let (n, v) = (shapes.len(), template.vertex_count());
    // Generalised Procrustes: each shape aligned to the mean by a similarity (three rounds,
    // the first against the template), so what the registrations left over (a fraction of a
    // degree, a millimetre, a per-mille of scale: the non-rigid step follows the scan, not
    // the template) does not become principal components of its own.
    let mut reference = template.positions.clone();
    for _ in 0..3 {
        for s in &mut shapes {
            let t = crate::geometry::procrustes(s, &reference, true);
            s.iter_mut().for_each(|p| *p = t.apply(*p));
        }
        let mut m = vec![Vec3::ZERO; v];
        for s in &shapes {
            for (a, p) in m.iter_mut().zip(s) {
                *a += *p / n as f32;
            }
        }
        // Keep the mean in the template's place and size.
        let t = crate::geometry::procrustes(&m, &template.positions, true);
        reference = m.iter().map(|&p| t.apply(p)).collect();
    }
    let dim = 3 * v;
    // Mean and centred data, f64.
    let mut mean = vec![0f64; dim];
    for s in &shapes {
        for (k, p) in s.iter().enumerate() {
            for j in 0..3 {
                mean[3 * k + j] += p[j] as f64 / n as f64;
            }
        }
    }
    let centred: Vec<Vec<f64>> = shapes
        .iter()
        .map(|s| s.iter().flat_map(|p| p.to_array()).zip(&mean).map(|(x, m)| x as f64 - m).collect())
        .collect();
    // The N×N Gram matrix: its eigenvectors give the components (N ≪ 3V).
    let mut gram = vec![0f64; n * n];
    for i in 0..n {
        for j in i..n {
            let g: f64 = centred[i].iter().zip(&centred[j]).map(|(a, b)| a * b).sum::<f64>() / (n - 1) as f64;
            gram[i * n + j] = g;
            gram[j * n + i] = g;
        }
    }
    let (values, vectors) = crate::geometry::symmetric_eigen_n(&gram, n);
    let total: f64 = values.iter().filter(|&&l| l > 0.0).sum();
    let limit = options.components.unwrap_or(n - 1).min(n - 1);
    let kept: Vec<usize> =
        (0..n).filter(|&k| values[k] > 1e-12 * values[0].max(1e-300)).take(limit).collect();
    if kept.is_empty() {
        return Err(Error::invalid_data("the scans do not vary: every deformed template is the same shape")
            .with_fix("give scans of different feet"));
    }
    let mut components = Vec::with_capacity(kept.len());
    let mut stddev = Vec::with_capacity(kept.len());
    let mut unit = Vec::with_capacity(kept.len());
    for &k in &kept {
        let sigma = values[k].sqrt();
        // u = Dᵀ e / √((N−1) λ), unit length in 3V.
        let scale = 1.0 / ((n - 1) as f64 * values[k]).sqrt();
        let mut u = vec![0f64; dim];
        for i in 0..n {
            let w = vectors[i * n + k] * scale;
            for (a, b) in u.iter_mut().zip(&centred[i]) {
                *a += w * b;
            }
        }
        components.push(
            u.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2]) * sigma).map(|c| c.as_vec3()).collect(),
        );
        stddev.push(sigma as f32);
        unit.push(u);
    }
    let codes: Vec<Vec<f32>> = centred
        .iter()
        .map(|d| {
            unit.iter()
                .zip(&stddev)
                .map(|(u, &s)| (u.iter().zip(d).map(|(a, b)| a * b).sum::<f64>() / s as f64) as f32)
                .collect()
        })
        .collect();
    let info = PcaInfo {
        kind: "pca".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        vertices: v,
        faces: template.face_count(),
        components: kept.len(),
        scans: scans.iter().map(|s| s.0.clone()).collect(),
        trained_on: options.trained_on.clone(),
        explained_variance: kept.iter().map(|&k| values[k] / total).collect(),
        deformation_mean_distance: dists,
    };
    let mean = mean.chunks_exact(3).map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)).collect();
    let mut t = template.clone();
    t.colors = None;
    t.normals = None;
    t.uvs = None;
    t.texture = None;
    Ok(Built { model: PcaModel { template: t, mean, components, stddev, info }, codes, registrations: regs })
}

impl Built {
    /// Writes the model folder `dir` (created; its files staged and renamed into place
    /// together).
    pub fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(e).with_path(dir))?;
        let m = &self.model;
        let (b, v) = (m.components.len(), m.template.vertex_count());
        let flat = |x: &[Vec3]| x.iter().flat_map(|p| p.to_array()).collect::<Vec<f32>>();
        let mut out = crate::io::Outputs::new();
        let npy = |out: &mut crate::io::Outputs, name: &str, a: NpyArray| -> Result<()> {
            out.stage(&dir.join(name), |tmp| crate::io::write_npy(tmp, &a))
        };
        npy(&mut out, "mean.npy", NpyArray::from_f32(flat(&m.mean), &[v, 3])?)?;
        npy(
            &mut out,
            "components.npy",
            NpyArray::from_f32(m.components.iter().flat_map(|c| flat(c)).collect(), &[b, v, 3])?,
        )?;
        npy(&mut out, "stddev.npy", NpyArray::from_f32(m.stddev.clone(), &[b])?)?;
        let n = self.codes.len();
        npy(&mut out, "shape.npy", NpyArray::from_f32(self.codes.concat(), &[n, b])?)?;
        let regs: Vec<f32> = self.registrations.iter().flat_map(|p| p.to_f32_array()).collect();
        npy(&mut out, "registration.npy", NpyArray::from_f32(regs, &[n, 9])?)?;
        crate::io::stage_mesh(&mut out, &dir.join("template.ply"), crate::io::MeshFormat::Ply, &m.template)?;
        let json = serde_json::to_string_pretty(&m.info).expect("serialises") + "\n";
        out.stage(&dir.join("pca.json"), |tmp| {
            std::fs::write(tmp, &json).map_err(|e| Error::io(e).with_path(tmp))
        })?;
        out.commit()
    }
}
