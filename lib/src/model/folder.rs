//! The model folder: what `find-train` writes and `find-train sample` reads.
//!
//! ```text
//! MODEL/config.json          the network (find::model::ModelConfig)
//! MODEL/weights.safetensors  its weights (names as find::model::network)
//! MODEL/template.json        the template's frame: in which frame the network reads points
//!                            (network_input: centred or raw), the offset, vertex count, bounds
//! MODEL/latents.json         the code distribution (mean, principal directions, σ; pose examples)
//! MODEL/train.json           the training config (find::train::TrainConfig)
//! MODEL/shape.npy            float32 [rows, shape_code]   (one row per foot or per scan)
//! MODEL/pose.npy             float32 [scans, pose_code]   (absent for a T-pose-only model)
//! MODEL/texture.npy          float32 [rows, texture_code]
//! MODEL/registration.npy     float32 [scans, 9]           (tx ty tz rx ry rz sx sy sz, row-vector convention)
//! MODEL/codes.json           which rows belong to which scan and foot
//! MODEL/log.csv              step, stage, every loss term, total
//! MODEL/curves.png           the log drawn: each term against the step, log scale
//! MODEL/checkpoints/         stage<S>-step<K>/ folders (state.safetensors, state.json, log.csv)
//! ```

use std::path::{Path, PathBuf};

use candle_core::Device;
use glam::Vec3;
use serde::{Deserialize, Serialize};

pub use super::codes::{Codes, CodesFile, Footedness, ScanCodes, Supervision, Table};
use super::latents::Latents;
use crate::error::{Error, Result};

use crate::mesh::Mesh;
use crate::model::{ModelConfig, Network};

use crate::io::atomic::{write_atomic, write_text};

/// In which frame a model's network reads template points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NetworkInput {
    /// The template's coordinates minus its vertex mean (our training).
    Centred,
    /// The template's own coordinates (the official network).
    Raw,
}

/// The frame of the template a model was trained on (`template.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TemplateFrame {
    /// The frame the network reads points in.
    pub network_input: NetworkInput,
    /// The template file.
    pub path: PathBuf,
    /// Its vertex count.
    pub vertices: usize,
    /// Its face count.
    pub faces: usize,
    /// What is subtracted from template coordinates before the network reads them
    /// (metres): the vertex mean for `centred`, zero for `raw`.
    pub offset: [f32; 3],
    /// Bounding box of the template minus the offset, lower corner.
    pub min: [f32; 3],
    /// Bounding box of the template minus the offset, upper corner.
    pub max: [f32; 3],
}

impl TemplateFrame {
    /// The frame of `mesh` (read from `path`) for a network reading points as `input`.
    pub fn of(mesh: &Mesh, path: &Path, input: NetworkInput) -> Self {
        let offset = match input {
            NetworkInput::Centred => crate::mesh::vertex_mean(mesh),
            NetworkInput::Raw => Vec3::ZERO,
        };
        let (lo, hi) = mesh.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
        TemplateFrame {
            network_input: input,
            path: path.to_path_buf(),
            vertices: mesh.vertex_count(),
            faces: mesh.face_count(),
            offset: offset.to_array(),
            min: (lo - offset).to_array(),
            max: (hi - offset).to_array(),
        }
    }

    /// Fails unless `mesh` lies in this frame: its bounding box (after subtracting the
    /// offset) within 1 cm and 10 % of the training template's. Any resolution passes.
    pub fn check(&self, mesh: &Mesh, path: &Path) -> Result<()> {
        let off = Vec3::from_array(self.offset);
        let (lo, hi) = mesh.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
        let (lo, hi) = (lo - off, hi - off);
        let (tlo, thi) = (Vec3::from_array(self.min), Vec3::from_array(self.max));
        let size = (thi - tlo).length();
        let d = (lo - tlo).abs().max((hi - thi).abs()).max_element();
        if !(d <= 0.01f32.max(0.1 * size)) {
            return Err(Error::invalid_argument(format!(
                "the template is not in the model's frame: its bounding box is {:.1} mm off the training template's \
                 ({} vertices, {})",
                d * 1e3,
                self.vertices,
                self.path.display()
            ))
            .with_path(path)
            .with_fix("give the training template or a resampling of it (find-template-resample) in the same place"));
        }
        Ok(())
    }

    /// Reads `template.json`. A file without `network_input` comes from before the frame
    /// was stated: in a trained model folder (with `train.json`) it is `centred`, as our
    /// training always was; otherwise it was written by an older `import-onnx`, whose
    /// centring offset is wrong for the official network, and it is refused with the fix.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(e).with_path(path))?;
        let parse = |e: serde_json::Error| Error::parse(format!("template frame: {e}")).with_path(path);
        let mut v: serde_json::Value = serde_json::from_str(&text).map_err(parse)?;
        if let Some(obj) = v.as_object_mut() {
            if !obj.contains_key("network_input") {
                if !path.with_file_name("train.json").is_file() {
                    return Err(Error::invalid_data(
                        "the file does not say in which frame the network reads points (network_input); \
                         it was written by an older find-train import-onnx, whose centring is wrong for the official network",
                    )
                    .with_path(path)
                    .with_fix("import the network again: find-train import-onnx model.onnx -t template.obj -o NEW_MODEL"));
                }
                obj.insert("network_input".into(), serde_json::json!("centred"));
            }
        }
        serde_json::from_value(v).map_err(parse)
    }
}

/// A model folder, loaded.
#[derive(Debug)]
pub struct TrainedModel {
    /// The folder.
    pub dir: PathBuf,
    /// The network's config.
    pub config: ModelConfig,
    /// The network.
    pub network: Network,
    /// The template's frame (`template.json`).
    pub frame: TemplateFrame,
    /// The trained codes, when the folder has them (an imported network has none).
    pub codes: Option<Codes>,
    /// The code distribution: `latents.json`, else computed from the trained codes; `None`
    /// for an imported network without its statistics.
    pub latents: Option<Latents>,
}

impl TrainedModel {
    /// Loads `config.json`, `weights.safetensors`, `template.json` and, when present, the
    /// codes and `latents.json`. Fails, naming the file, when one is missing, corrupt or inconsistent.
    pub fn load(dir: &Path, device: &Device) -> Result<Self> {
        let onnx = dir.extension().is_some_and(|e| e.eq_ignore_ascii_case("onnx"));
        if dir.is_file() || onnx {
            return Err(Error::invalid_argument(format!(
                "a model is a folder, and this is {}",
                if onnx { "an ONNX network" } else { "a file" }
            ))
            .with_path(dir)
            .with_fix(format!(
                "import the network first: find-train import-onnx {} -t TEMPLATE -o MODEL, then give --model MODEL",
                dir.display()
            )));
        }
        if !dir.is_dir() {
            return Err(Error::invalid_argument("the model folder does not exist")
                .with_path(dir)
                .with_fix("give a folder written by find-train train or find-train import-onnx"));
        }
        if !dir.join("config.json").exists() && dir.join("model.onnx").exists() {
            return Err(Error::invalid_argument(
                "the folder holds model.onnx, not an imported model (no config.json)",
            )
            .with_path(dir)
            .with_fix(format!(
                "import it: find-train import-onnx {} -t TEMPLATE -o MODEL, then give --model MODEL",
                dir.join("model.onnx").display()
            )));
        }
        let config = ModelConfig::read(&dir.join("config.json"))?;
        let weights = dir.join("weights.safetensors");
        if !weights.is_file() {
            return Err(Error::invalid_data("the model folder has no weights.safetensors")
                .with_path(dir)
                .with_fix("finish the training (or find-train import-onnx) first"));
        }
        let network = Network::load(&config, &weights, device)?;
        let frame_path = dir.join("template.json");
        if !frame_path.is_file() {
            return Err(Error::invalid_data(
                "the model folder has no template.json (the template frame its network reads points in)",
            )
            .with_path(dir)
            .with_fix(
                "train the model with find-train train, or import it again with find-train import-onnx",
            ));
        }
        let frame = TemplateFrame::read(&frame_path)?;
        let index_path = dir.join("codes.json");
        let codes = if index_path.is_file() {
            let text =
                std::fs::read_to_string(&index_path).map_err(|e| Error::io(e).with_path(&index_path))?;
            let index: CodesFile = serde_json::from_str(&text)
                .map_err(|e| Error::parse(format!("codes index: {e}")).with_path(&index_path))?;
            let shape = Table::read(&dir.join("shape.npy"), config.shape_code, index.shape_rows.len())?;
            let texture =
                Table::read(&dir.join("texture.npy"), config.texture_code, index.texture_rows.len())?;
            let pose = if config.pose_code > 0 {
                Some(Table::read(&dir.join("pose.npy"), config.pose_code, index.pose_rows.len())?)
            } else {
                None
            };
            let registration = Table::read(&dir.join("registration.npy"), 9, index.scans.len())?;
            for s in &index.scans {
                let bad = s.shape >= shape.rows()
                    || s.texture >= texture.rows()
                    || s.registration >= registration.rows()
                    || match (&pose, s.pose) {
                        (Some(p), Some(r)) => r >= p.rows(),
                        (None, None) => false,
                        _ => true,
                    };
                if bad {
                    return Err(Error::invalid_data(format!(
                        "scan {} points at rows the tables do not have",
                        s.name
                    ))
                    .with_path(&index_path));
                }
            }
            Some(Codes { index, shape, pose, texture, registration })
        } else {
            // A trained folder (find-train writes train.json and the code tables beside
            // codes.json) without its index would load as a network alone, its training
            // scans' codes silently gone.
            let trained: Vec<&str> = ["train.json", "shape.npy", "texture.npy", "registration.npy"]
                .into_iter()
                .filter(|f| dir.join(f).is_file())
                .collect();
            if !trained.is_empty() {
                return Err(Error::invalid_data(format!(
                    "the model folder holds {} of a trained model but no codes.json (the index of its \
                     training scans' codes)",
                    trained.join(", ")
                ))
                .with_path(dir)
                .with_fix(
                    "copy codes.json back from where the model was trained (find-train train writes it), or \
                     train again",
                ));
            }
            None
        };
        let latents_path = dir.join("latents.json");
        let latents = if latents_path.is_file() {
            Some(Latents::read(&latents_path, &config)?)
        } else {
            codes.as_ref().map(Latents::from_codes)
        };
        Ok(TrainedModel { dir: dir.to_path_buf(), config, network, frame, codes, latents })
    }
}

/// The model files the browser viewer reads (`find-view build` writes them under the
/// page's `model/`): the network, its frame, its code distribution and the template; no
/// code tables or checkpoints.
pub const VIEW_FILES: [&str; 5] =
    ["config.json", "weights.safetensors", "template.json", "latents.json", "template.obj"];

impl TrainedModel {
    /// A model from the contents of the [`VIEW_FILES`] (the browser, which has no file
    /// system): the same checks as [`TrainedModel::load`] on the config, the weights and the
    /// code distribution. `name` stands for the folder in messages.
    pub fn from_memory(name: &str, config: &str, weights: &[u8], frame: &str, latents: &str) -> Result<Self> {
        let dir = PathBuf::from(name);
        let config = ModelConfig::from_json(config).map_err(|e| e.with_path(dir.join("config.json")))?;
        let network = Network::from_bytes(&config, weights, &Device::Cpu)
            .map_err(|e| e.with_path(dir.join("weights.safetensors")))?;
        let frame: TemplateFrame = serde_json::from_str(frame)
            .map_err(|e| Error::parse(format!("template frame: {e}")).with_path(dir.join("template.json")))?;
        let latents =
            Latents::from_json(latents, &config).map_err(|e| e.with_path(dir.join("latents.json")))?;
        Ok(TrainedModel { dir, config, network, frame, codes: None, latents: Some(latents) })
    }

    /// Writes the [`VIEW_FILES`] into `out` (an existing folder): the weights copied, the
    /// frame and the code distribution as loaded (computed from the trained codes when the
    /// folder has no `latents.json`), `template` as OBJ. Fails, with the fix, for a model
    /// without a code distribution (the sliders move along its principal directions) or a
    /// template that is not the model's.
    pub fn write_view(&self, template: &Mesh, template_path: &Path, out: &Path) -> Result<()> {
        self.check_template(template, template_path)?;
        let latents = self.latents()?;
        let weights = self.dir.join("weights.safetensors");
        write_atomic(&out.join("weights.safetensors"), |tmp| {
            std::fs::copy(&weights, tmp).map(|_| ()).map_err(|e| Error::io(e).with_path(&weights))
        })?;
        write_text(
            &out.join("template.json"),
            &(serde_json::to_string_pretty(&self.frame).expect("serialises") + "\n"),
        )?;
        latents.write(&out.join("latents.json"))?;
        crate::io::write_mesh(&out.join("template.obj"), template)?;
        self.config.write(&out.join("config.json"))
    }
}

/// The files [`import_official`] writes into its model folder.
pub const IMPORTED_FILES: [&str; 4] = ["weights.safetensors", "template.json", "latents.json", "config.json"];

/// Imports the official network (`model.onnx`) as a model folder `out`: `config.json`,
/// `weights.safetensors`, `template.json` (the template's frame, read raw, as the official
/// network does) and, when given, `latents.json` (checked against the network's code
/// sizes). Everything is read and checked before anything is written.
pub fn import_official(
    onnx: &Path,
    template: &Mesh,
    template_path: &Path,
    latents: Option<&Path>,
    out: &Path,
) -> Result<ModelConfig> {
    if out.join("config.json").exists() || out.join("train.json").exists() {
        return Err(Error::invalid_argument("the folder already holds a model")
            .with_path(out)
            .with_fix("choose another -o"));
    }
    crate::register::check_mesh(template).map_err(|e| e.at("template").with_path(template_path))?;
    let (config, tensors) = crate::model::import_onnx(onnx)?;
    let latents = latents.map(|p| Latents::read(p, &config)).transpose()?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(e).with_path(out))?;
    let weights = out.join("weights.safetensors");
    write_atomic(&weights, |tmp| {
        candle_core::safetensors::save(&tensors, tmp).map_err(|e| Error::from(e).with_path(tmp))
    })?;
    let frame = TemplateFrame::of(template, template_path, NetworkInput::Raw);
    write_text(
        &out.join("template.json"),
        &(serde_json::to_string_pretty(&frame).expect("serialises") + "\n"),
    )?;
    if let Some(l) = &latents {
        l.write(&out.join("latents.json"))?;
    }
    // The config last: a folder without it is not a model (an interrupted import is redone).
    config.write(&out.join("config.json"))?;
    Ok(config)
}
