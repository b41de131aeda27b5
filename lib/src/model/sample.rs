//! Evaluating a model on a template at given codes: the one place where the network's input
//! frame is applied ([`TrainedModel::sample`]), shared by `find-train sample`, the trainer's
//! fitted meshes and every tool that turns codes into a mesh.
//!
//! A model's network reads template points in the frame its `template.json` states
//! ([`NetworkInput`](super::folder::NetworkInput)): our own training subtracts the training template's vertex mean
//! (`centred`); the official network reads the template's raw coordinates (`raw`).

use glam::Vec3;

use super::folder::{Footedness, ScanCodes, TrainedModel};
use crate::error::{Error, Result};
use crate::mesh::mirror_y;
use crate::mesh::Mesh;
use crate::model::Network;
use crate::register::{Convention, Params};

/// One code of each kind (`pose` empty for a T-pose-only model).
#[derive(Debug, Clone, PartialEq)]
pub struct CodeSet {
    /// Shape code.
    pub shape: Vec<f32>,
    /// Pose code (empty without a pose code).
    pub pose: Vec<f32>,
    /// Texture code.
    pub texture: Vec<f32>,
}

/// Where a sampled mesh is put.
#[derive(Debug, Clone)]
pub enum Placement {
    /// In the template's own frame: the template plus the network's displacements.
    Template,
    /// Onto a training scan's file: the scan's registration (row-vector convention) in the
    /// centred training frame, then the scan's centre added back and a right foot mirrored
    /// back (winding kept outward).
    Scan {
        /// The scan's entry in `codes.json`.
        scan: Box<ScanCodes>,
        /// Its registration.
        registration: Params,
    },
}

/// The network's displacements and colours at `points` (already in its input frame).
pub fn displace(network: &Network, points: &[Vec3], codes: &CodeSet) -> Result<(Vec<Vec3>, Vec<Vec3>)> {
    let (d, c) = network.evaluate(points, &codes.shape, &codes.pose, &codes.texture)?;
    Ok((d, c.into_iter().map(Vec3::from_array).collect()))
}

impl TrainedModel {
    /// What is subtracted from template coordinates before the network reads them.
    pub fn input_offset(&self) -> Vec3 {
        Vec3::from_array(self.frame.offset)
    }

    /// Fails unless `template` (read from `path`) is a usable mesh in the model's frame.
    pub fn check_template(&self, template: &Mesh, path: &std::path::Path) -> Result<()> {
        crate::register::check_mesh(template).map_err(|e| e.at("template").with_path(path))?;
        self.frame.check(template, path)
    }

    /// Fails unless `codes` has the network's code lengths and only finite values.
    pub fn check_codes(&self, codes: &CodeSet) -> Result<()> {
        let c = &self.config;
        for (what, v, len) in [
            ("shape", &codes.shape, c.shape_code),
            ("pose", &codes.pose, c.pose_code),
            ("texture", &codes.texture, c.texture_code),
        ] {
            if v.len() != len {
                return Err(Error::invalid_argument(format!(
                    "the {what} code has {} values; this model needs {len}",
                    v.len()
                )));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(Error::invalid_argument(format!(
                    "the {what} code holds a value that is not finite"
                )));
            }
        }
        Ok(())
    }

    /// The template deformed by the network at `codes`, with the network's vertex colours,
    /// the template's keypoints and face attributes, put where `placement` says.
    pub fn sample(&self, template: &Mesh, codes: &CodeSet, placement: &Placement) -> Result<Mesh> {
        self.check_codes(codes)?;
        let offset = self.input_offset();
        let input: Vec<Vec3> = template.positions.iter().map(|p| *p - offset).collect();
        let (d, colours) = displace(&self.network, &input, codes)?;
        let moved = input.iter().zip(&d).map(|(q, d)| *q + *d);
        let positions = match placement {
            Placement::Template => moved.map(|q| q + offset).collect(),
            Placement::Scan { scan, registration } => {
                let centre = Vec3::from_array(scan.centre);
                moved.map(|q| registration.apply(Convention::RowVector, q) + centre).collect()
            }
        };
        let mut mesh = Mesh::new(positions, template.faces.clone());
        mesh.colors = Some(colours);
        mesh.keypoints = template.keypoints.clone();
        mesh.face_attributes = template.face_attributes.clone();
        if let Placement::Scan { scan, .. } = placement {
            if scan.footedness == Footedness::Right {
                mirror_y(&mut mesh);
            }
        }
        Ok(mesh)
    }

    /// The codes and placement of training scan `id` ("0001-A").
    pub fn scan_codes(&self, id: &str) -> Result<(CodeSet, Placement)> {
        let c = self.trained_codes()?;
        let Some(s) = c.scan(id) else {
            let names: Vec<&str> = c.index.scans.iter().take(5).map(|s| s.name.as_str()).collect();
            return Err(Error::invalid_argument(format!(
                "the model has no scan {id} (it has {}…)",
                names.join(", ")
            ))
            .with_path(&self.dir));
        };
        let pose = match (&c.pose, s.pose) {
            (Some(p), Some(r)) => p.row(r).to_vec(),
            _ => Vec::new(),
        };
        let codes = CodeSet {
            shape: c.shape.row(s.shape).to_vec(),
            pose,
            texture: c.texture.row(s.texture).to_vec(),
        };
        let reg: Vec<f64> = c.registration.row(s.registration).iter().map(|&v| v as f64).collect();
        let registration = Params::from_values(&reg).map_err(|e| {
            e.within(format!("row {} ({id})", s.registration)).with_path(self.dir.join("registration.npy"))
        })?;
        Ok((codes, Placement::Scan { scan: Box::new(s.clone()), registration }))
    }

    /// The mean code of each kind: from `latents.json` or the trained code tables.
    pub fn mean_codes(&self) -> Result<CodeSet> {
        let l = self.latents()?;
        Ok(CodeSet {
            shape: l.shape.mean.clone(),
            pose: l.pose.as_ref().map(|p| p.mean.clone()).unwrap_or_default(),
            texture: l.tex.mean.clone(),
        })
    }

    /// The model's code distribution; fails with a fix when it has none.
    pub fn latents(&self) -> Result<&super::latents::Latents> {
        self.latents.as_ref().ok_or_else(|| {
            Error::invalid_argument("the model has neither trained codes (codes.json) nor latent statistics (latents.json)")
                .with_path(&self.dir)
                .with_fix("give the codes as NPY files, or import the network with its latents.json (find-train import-onnx --latents)")
        })
    }

    /// The trained codes; fails with a fix when the folder has none (an imported network).
    pub fn trained_codes(&self) -> Result<&super::folder::Codes> {
        self.codes.as_ref().ok_or_else(|| {
            Error::invalid_argument("the model has no trained codes (codes.json)")
                .with_path(&self.dir)
                .with_fix("give --mean, --shape/--pose/--texture NPY files or σ offsets")
        })
    }
}
