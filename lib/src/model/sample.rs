//! Evaluating a model on a template at given codes: the one place where the network's input
//! frame is applied ([`TrainedModel::sample`]), shared by `find-train sample`, the trainer's
//! fitted meshes and every tool that turns codes into a mesh.
//!
//! A model's network reads template points in the frame its `template.json` states
//! ([`NetworkInput`](super::folder::NetworkInput)): our own training subtracts the training template's vertex mean
//! (`centred`); the official network reads the template's raw coordinates (`raw`).

use glam::Vec3;

use candle_core::Tensor;

use super::folder::{Footedness, ScanCodes, TrainedModel};
use crate::error::{Error, Result};
use crate::mesh::mirror_y;
use crate::mesh::Mesh;
use crate::model::{Head, Network, Prepared};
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

/// A model evaluated again and again on one template at changing codes (the browser
/// viewer's sliders): the trunk depends only on the template, so its features and both
/// heads' first-layer products are computed once ([`Network::prepare`]); each
/// [`OnTemplate::eval`] runs only the heads. The same values as [`TrainedModel::sample`]
/// with [`Placement::Template`].
#[derive(Debug)]
pub struct OnTemplate {
    input: Vec<Vec3>,
    offset: Vec3,
    displacement: Prepared,
    colour: Prepared,
}

impl OnTemplate {
    /// Prepares `model` on `template` (checked against the model's frame; `path` names it).
    pub fn new(model: &TrainedModel, template: &Mesh, path: &std::path::Path) -> Result<Self> {
        Self::part(model, template, path, 0..template.positions.len())
    }

    /// [`OnTemplate::new`] for the template's vertices `range` only (the whole template
    /// checked): the browser viewer splits the vertices among its workers.
    pub fn part(
        model: &TrainedModel,
        template: &Mesh,
        path: &std::path::Path,
        range: std::ops::Range<usize>,
    ) -> Result<Self> {
        model.check_template(template, path)?;
        let n = template.positions.len();
        if range.start >= range.end || range.end > n {
            return Err(Error::invalid_argument(format!(
                "vertices {}..{} are not a part of a template of {n}",
                range.start, range.end
            )));
        }
        let offset = model.input_offset();
        let input: Vec<Vec3> = template.positions[range].iter().map(|p| *p - offset).collect();
        let device = model.network.device();
        let flat: Vec<f32> = input.iter().flat_map(|p| p.to_array()).collect();
        let x = Tensor::from_vec(flat, (input.len(), 3), &device)?;
        let g = model.network.feature(&x)?;
        let displacement = model.network.prepare(Head::Displacement, &g)?;
        let colour = model.network.prepare(Head::Colour, &g)?;
        Ok(OnTemplate { input, offset, displacement, colour })
    }

    /// The template's vertices moved by the network at `codes` (in the template's frame) and
    /// the network's colours (RGB in [0, 1]).
    pub fn eval(&self, model: &TrainedModel, codes: &CodeSet) -> Result<(Vec<Vec3>, Vec<Vec3>)> {
        Ok((self.positions(model, codes)?, self.colours(model, codes)?))
    }

    /// The displacement head alone: the moved vertices at `codes`' shape and pose (a slider
    /// of those kinds leaves the colours as they were).
    pub fn positions(&self, model: &TrainedModel, codes: &CodeSet) -> Result<Vec<Vec3>> {
        model.check_codes(codes)?;
        let t = |v: &[f32]| Tensor::from_slice(v, v.len(), &model.network.device()).map_err(Error::from);
        let pose = if codes.pose.is_empty() { None } else { Some(t(&codes.pose)?) };
        let d = model.network.displacement_prepared(&self.displacement, &t(&codes.shape)?, pose.as_ref())?;
        let d = d.to_vec2::<f32>()?;
        Ok(self.input.iter().zip(d).map(|(q, d)| *q + Vec3::new(d[0], d[1], d[2]) + self.offset).collect())
    }

    /// The colour head alone, at `codes`' texture code.
    pub fn colours(&self, model: &TrainedModel, codes: &CodeSet) -> Result<Vec<Vec3>> {
        model.check_codes(codes)?;
        let t = Tensor::from_slice(&codes.texture, codes.texture.len(), &model.network.device())?;
        let c = model.network.colour_prepared(&self.colour, &t)?.to_vec2::<f32>()?;
        Ok(c.into_iter().map(|r| Vec3::new(r[0], r[1], r[2])).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::latents::{Distribution, Latents, PoseExample};
    use crate::model::{ModelConfig, NetworkInput, TemplateFrame};
    use candle_core::{DType, Device};
    use candle_nn::{VarBuilder, VarMap};

    /// A model folder with a small randomly initialised network, its frame on a procedural
    /// foot (centred) and a two-direction code distribution of each kind.
    fn model_folder(dir: &std::path::Path) -> (TrainedModel, Mesh) {
        let config =
            ModelConfig { width: 16, shape_code: 4, pose_code: 3, texture_code: 5, ..ModelConfig::paper() };
        let vm = VarMap::new();
        Network::new(&config, VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu)).unwrap();
        vm.save(dir.join("weights.safetensors")).unwrap();
        config.write(&dir.join("config.json")).unwrap();
        let template = crate::shapes::foot(4);
        let path = dir.join("template.obj");
        crate::io::write_mesh(&path, &template).unwrap();
        let frame = TemplateFrame::of(&template, &path, NetworkInput::Centred);
        std::fs::write(dir.join("template.json"), serde_json::to_string(&frame).unwrap()).unwrap();
        let dist = |n: usize| Distribution {
            mean: (0..n).map(|i| 0.1 * i as f32).collect(),
            directions: (0..2).map(|k| (0..n).map(|i| (i == k) as u8 as f32).collect()).collect(),
            stddev: vec![0.8, 0.5],
        };
        let latents = Latents {
            shape: dist(4),
            pose: Some(dist(3)),
            tex: dist(5),
            pose_examples: vec![PoseExample { pose: vec!["T-Pose".into()], pca: vec![1.0, -0.5] }],
        };
        latents.write(&dir.join("latents.json")).unwrap();
        (TrainedModel::load(dir, &Device::Cpu).unwrap(), template)
    }

    fn codes(m: &TrainedModel, s: f32) -> CodeSet {
        let l = m.latents().unwrap();
        CodeSet {
            shape: l.shape.at_sigma(&[s, -1.0]).unwrap(),
            pose: l.pose.as_ref().unwrap().at_sigma(&[0.5 * s]).unwrap(),
            texture: l.tex.at_sigma(&[-s, 2.0]).unwrap(),
        }
    }

    /// The viewer's evaluation ([`OnTemplate`], whole or in parts) gives what
    /// [`TrainedModel::sample`] gives, and the model read from its files' contents
    /// ([`TrainedModel::from_memory`], what the page does) what the folder gives.
    #[test]
    fn on_template_in_parts_and_from_memory_equal_sample() {
        let d = tempfile::tempdir().unwrap();
        let (model, template) = model_folder(d.path());
        let path = d.path().join("template.obj");
        let whole = OnTemplate::new(&model, &template, &path).unwrap();
        let n = template.positions.len();
        let parts: Vec<OnTemplate> = [0..n / 3, n / 3..n - 1, n - 1..n]
            .map(|r| OnTemplate::part(&model, &template, &path, r).unwrap())
            .into();
        let read = |f: &str| std::fs::read_to_string(d.path().join(f)).unwrap();
        let weights = std::fs::read(d.path().join("weights.safetensors")).unwrap();
        let memory = TrainedModel::from_memory(
            "m",
            &read("config.json"),
            &weights,
            &read("template.json"),
            &read("latents.json"),
        )
        .unwrap();
        for s in [0.0, 1.5, -2.0] {
            let c = codes(&model, s);
            let want = model.sample(&template, &c, &Placement::Template).unwrap();
            let (p, col) = whole.eval(&model, &c).unwrap();
            let (pm, cm) = OnTemplate::new(&memory, &template, &path).unwrap().eval(&memory, &c).unwrap();
            let joined: Vec<Vec3> = parts.iter().flat_map(|o| o.positions(&model, &c).unwrap()).collect();
            let joined_c: Vec<Vec3> = parts.iter().flat_map(|o| o.colours(&model, &c).unwrap()).collect();
            for (got, what) in [(&p, "whole"), (&pm, "from memory"), (&joined, "in parts")] {
                let e = got
                    .iter()
                    .zip(&want.positions)
                    .map(|(a, b)| (*a - *b).abs().max_element())
                    .fold(0.0, f32::max);
                assert!(e <= 1e-6, "{what} at {s}σ: positions {e} m from sample's");
            }
            let wc = want.colors.as_ref().unwrap();
            for (got, what) in [(&col, "whole"), (&cm, "from memory"), (&joined_c, "in parts")] {
                let e = got.iter().zip(wc).map(|(a, b)| (*a - *b).abs().max_element()).fold(0.0, f32::max);
                assert!(e <= 1e-6, "{what} at {s}σ: colours {e} from sample's");
            }
        }
        // The sliders move something: a shape code changes the positions.
        let (a, _) = whole.eval(&model, &codes(&model, 0.0)).unwrap();
        let (b, _) = whole.eval(&model, &codes(&model, 2.0)).unwrap();
        assert!(a.iter().zip(&b).any(|(x, y)| (*x - *y).length() > 1e-5));
        // Refused: an empty or out-of-range part, wrong code lengths.
        assert!(OnTemplate::part(&model, &template, &path, 3..3).is_err());
        assert!(OnTemplate::part(&model, &template, &path, 0..n + 1).is_err());
        let mut bad = codes(&model, 0.0);
        bad.shape.pop();
        assert!(whole.eval(&model, &bad).unwrap_err().to_string().contains("shape code has 3 values"));
    }

    /// `write_view` writes the page's model files, which read back as the same model; a
    /// damaged weight is refused from bytes as from the file, naming it.
    #[test]
    fn view_files_round_trip_and_damaged_weights_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let (model, template) = model_folder(d.path());
        let out = d.path().join("view");
        std::fs::create_dir(&out).unwrap();
        model.write_view(&template, &d.path().join("template.obj"), &out).unwrap();
        let mut names: Vec<String> =
            std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        names.sort();
        let mut want: Vec<String> = super::super::folder::VIEW_FILES.iter().map(|s| s.to_string()).collect();
        want.sort();
        assert_eq!(names, want);
        let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
        let weights = std::fs::read(out.join("weights.safetensors")).unwrap();
        let m = TrainedModel::from_memory(
            "view",
            &read("config.json"),
            &weights,
            &read("template.json"),
            &read("latents.json"),
        )
        .unwrap();
        let t = crate::io::read_mesh(&out.join("template.obj")).unwrap();
        let c = codes(&model, 1.0);
        let a = model.sample(&template, &c, &Placement::Template).unwrap();
        let b = m.sample(&t, &c, &Placement::Template).unwrap();
        let e = a
            .positions
            .iter()
            .zip(&b.positions)
            .map(|(x, y)| (*x - *y).abs().max_element())
            .fold(0.0, f32::max);
        assert!(e <= 1e-6, "{e}");
        assert_eq!(m.latents().unwrap(), model.latents().unwrap());

        // One weight made NaN in the safetensors bytes: the first f32 of the first tensor's data.
        let header = u64::from_le_bytes(weights[..8].try_into().unwrap()) as usize;
        let mut bad = weights.clone();
        bad[8 + header..8 + header + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        let err = TrainedModel::from_memory(
            "view",
            &read("config.json"),
            &bad,
            &read("template.json"),
            &read("latents.json"),
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("holds NaN") && err.contains("weights.safetensors"), "{err}");
        // Truncated bytes and a latents.json for another model are refused too.
        assert!(TrainedModel::from_memory(
            "v",
            &read("config.json"),
            &weights[..100],
            &read("template.json"),
            &read("latents.json")
        )
        .is_err());
        let other = read("latents.json").replacen("\"mean\":[0.0,0.1,0.2,0.3]", "\"mean\":[0.0,0.1,0.2]", 1);
        assert_ne!(other, read("latents.json"));
        let err =
            TrainedModel::from_memory("v", &read("config.json"), &weights, &read("template.json"), &other)
                .unwrap_err()
                .to_string();
        assert!(err.contains("latents.json"), "{err}");
    }
}
