//! The PCA model as a folder holds it ([`PcaModel`], [`PcaInfo`]): reading, writing, sampling
//! at coefficients, the training scans' codes.

use crate::error::{Error, Result};
use crate::io::npy::read_npy;
use crate::mesh::Mesh;
use crate::register::{Convention, Params};
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The colour of a PCA mesh (the official model's flat grey).
pub const GREY: f32 = 0.5;

/// What `pca.json` records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PcaInfo {
    /// Always `"pca"`: how a model folder says it holds a PCA model.
    pub kind: String,
    /// The writer's version.
    pub version: String,
    /// Template vertices (V).
    pub vertices: usize,
    /// Template faces.
    pub faces: usize,
    /// Components (B).
    pub components: usize,
    /// The training scans, in the row order of `shape.npy` and `registration.npy`.
    pub scans: Vec<String>,
    /// Which scans: `"all"` or `"tpose"`.
    pub trained_on: String,
    /// Fraction of the training variance each component explains.
    pub explained_variance: Vec<f64>,
    /// Mean distance from each deformed template to its scan after the non-rigid step
    /// (metres): how faithful the correspondences were.
    pub deformation_mean_distance: Vec<f64>,
}

/// A PCA shape model.
#[derive(Debug, Clone)]
pub struct PcaModel {
    /// The template: faces, masks, keypoints (its positions are the template's own).
    pub template: Mesh,
    /// The mean shape on the template's vertices (template frame).
    pub mean: Vec<Vec3>,
    /// The components, each V vectors scaled by its σ.
    pub components: Vec<Vec<Vec3>>,
    /// σ of each component (metres, the norm of the unscaled unit component times σ).
    pub stddev: Vec<f32>,
    /// `pca.json`.
    pub info: PcaInfo,
}

/// True when `dir` holds a PCA model (`pca.json`).
pub fn is_pca_folder(dir: &Path) -> bool {
    dir.join("pca.json").is_file()
}

/// The writer named in a PCA model folder's marker ([`crate::io::folder`]).
pub const WRITER: &str = "find-train pca";

/// A PCA model folder written before markers existed: `pca.json` and the files
/// [`Built::write`](super::Built::write) writes beside it.
pub fn legacy_layout(dir: &Path) -> Option<std::collections::BTreeSet<String>> {
    let names = ["pca.json", "mean.npy", "components.npy", "stddev.npy", "shape.npy", "registration.npy"];
    let mut set = crate::io::folder::layout_of(dir, "pca.json", &names)?;
    set.extend(["template.ply", "template.png"].map(String::from));
    Some(set)
}

impl PcaModel {
    /// The shape at coefficients `z` (template frame); fails for a wrong length or a
    /// non-finite value.
    pub fn shape(&self, z: &[f32]) -> Result<Vec<Vec3>> {
        self.check_codes(z)?;
        let mut x = self.mean.clone();
        for (c, &w) in self.components.iter().zip(z) {
            if w != 0.0 {
                x.par_iter_mut().zip(c).for_each(|(p, d)| *p += *d * w);
            }
        }
        Ok(x)
    }

    /// Fails unless `z` has one finite value per component.
    pub fn check_codes(&self, z: &[f32]) -> Result<()> {
        if z.len() != self.components.len() {
            return Err(Error::invalid_argument(format!(
                "the shape code has {} values; this PCA model has {} components",
                z.len(),
                self.components.len()
            )));
        }
        if z.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid_argument("the shape code holds a value that is not finite"));
        }
        Ok(())
    }

    /// The mesh at `z`, moved by `registration` (row-vector convention) when given: the
    /// template's faces, masks and keypoints, flat grey colours.
    pub fn mesh(&self, z: &[f32], registration: Option<&Params>) -> Result<Mesh> {
        let mut x = self.shape(z)?;
        if let Some(p) = registration {
            let mut out = Vec::with_capacity(x.len());
            p.apply_all(Convention::RowVector, &x, &mut out);
            x = out;
        }
        let mut m = Mesh::new(x, self.template.faces.clone());
        m.colors = Some(vec![Vec3::splat(GREY); m.vertex_count()]);
        m.keypoints = self.template.keypoints.clone();
        m.face_attributes = self.template.face_attributes.clone();
        Ok(m)
    }

    /// Fails unless `template` has this model's vertices and faces (a PCA model lives on
    /// its template's vertices: it has no value anywhere else).
    pub fn check_template(&self, template: &Mesh, path: &Path) -> Result<()> {
        if template.vertex_count() != self.template.vertex_count() || template.faces != self.template.faces {
            return Err(Error::invalid_argument(format!(
                "the template has {} vertices and {} faces; this PCA model is defined on its own template's \
                 {} vertices and {} faces",
                template.vertex_count(),
                template.face_count(),
                self.template.vertex_count(),
                self.template.face_count()
            ))
            .with_path(path)
            .with_fix("give the model's template (MODEL/template.ply), or leave --template out"));
        }
        Ok(())
    }

    /// Reads a model folder, checking every array against `pca.json`.
    pub fn read(dir: &Path) -> Result<PcaModel> {
        let info_path = dir.join("pca.json");
        let text = std::fs::read_to_string(&info_path).map_err(|e| {
            Error::io(e).with_path(&info_path).with_fix("give a folder written by find-train pca")
        })?;
        let info: PcaInfo = serde_json::from_str(&text)
            .map_err(|e| Error::parse(format!("not a PCA model: {e}")).with_path(&info_path))?;
        if info.kind != "pca" {
            return Err(
                Error::invalid_data(format!("kind is '{}', not 'pca'", info.kind)).with_path(&info_path)
            );
        }
        let tpath = dir.join("template.ply");
        let template = crate::io::read_mesh(&tpath)?;
        let (v, b) = (info.vertices, info.components);
        if template.vertex_count() != v || template.face_count() != info.faces {
            return Err(Error::invalid_data(format!(
                "the template has {} vertices and {} faces; pca.json says {v} and {}",
                template.vertex_count(),
                template.face_count(),
                info.faces
            ))
            .with_path(&tpath));
        }
        let array = |name: &str, shape: &[usize]| -> Result<Vec<f32>> {
            let p = dir.join(name);
            let a = read_npy(&p)?;
            if a.shape != shape {
                return Err(Error::invalid_data(format!(
                    "shape {:?}, but pca.json needs {shape:?}",
                    a.shape
                ))
                .with_path(&p)
                .with_fix("rebuild the model with find-train pca"));
            }
            let values = a.to_f32_vec().map_err(|e| e.with_path(&p))?;
            if values.iter().any(|x| !x.is_finite()) {
                return Err(Error::invalid_data("holds a value that is not finite").with_path(&p));
            }
            Ok(values)
        };
        let vec3s = |f: &[f32]| f.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect::<Vec<_>>();
        let mean = vec3s(&array("mean.npy", &[v, 3])?);
        let comp = array("components.npy", &[b, v, 3])?;
        let components = comp.chunks_exact(3 * v.max(1)).take(b).map(vec3s).collect();
        let stddev = array("stddev.npy", &[b])?;
        Ok(PcaModel { template, mean, components, stddev, info })
    }

    /// The training scans' coefficients and registrations (`shape.npy`, `registration.npy`).
    pub fn training_codes(dir: &Path, info: &PcaInfo) -> Result<(Vec<Vec<f32>>, Vec<Params>)> {
        let n = info.scans.len();
        let read = |name: &str, cols: usize| -> Result<Vec<Vec<f32>>> {
            let p = dir.join(name);
            let a = read_npy(&p)?;
            if a.shape != [n, cols] {
                return Err(Error::invalid_data(format!(
                    "shape {:?}, but pca.json needs [{n}, {cols}]",
                    a.shape
                ))
                .with_path(&p));
            }
            Ok(a.to_f32_vec()
                .map_err(|e| e.with_path(&p))?
                .chunks(cols.max(1))
                .take(n)
                .map(<[f32]>::to_vec)
                .collect())
        };
        let z = read("shape.npy", info.components)?;
        let regs = read("registration.npy", 9)?
            .iter()
            .map(|r| Params::from_values(&r.iter().map(|&v| v as f64).collect::<Vec<_>>()))
            .collect::<Result<_>>()?;
        Ok((z, regs))
    }
}
