//! The FIND library in the browser (`make web`; the page is `web/page/`): a model on its
//! template evaluated at codes set by sliders, and meshes read from dropped files. Glue
//! only: the model, its code distribution and the mesh readers are the library's own
//! ([`find::model::OnTemplate`], [`find::model::Latents`], [`find::io::read_mesh_from`]).
//!
//! Codes are given as offsets in σ along each kind's principal directions (`latents.json`),
//! the way the official demo's sliders move; [`Info::codes_json`] gives the codes
//! themselves, for checking the page against `find-train sample`. The page's main thread
//! holds an [`Info`] (no network); each of its workers a [`Viewer`] on a share of the
//! template's vertices, so that a slider's update runs on every core.

use std::path::Path;

use find::mesh::Mesh;
use find::model::{CodeKind, CodeSet, Latents, OnTemplate, TrainedModel};
use glam::Vec3;
use wasm_bindgen::prelude::*;

fn js(e: find::Error) -> JsError {
    JsError::new(&e.to_string())
}

fn flat(v: &[Vec3]) -> Vec<f32> {
    v.iter().flat_map(|p| p.to_array()).collect()
}

fn read_template(template_obj: &[u8]) -> Result<Mesh, JsError> {
    let name = Path::new(TEMPLATE);
    find::io::read_mesh_from(&mut &template_obj[..], find::io::MeshFormat::Obj, name).map_err(js)
}

const TEMPLATE: &str = "model/template.obj";

/// The codes at σ offsets along each kind's principal directions (fewer offsets than
/// directions: the rest are 0), by `Distribution::at_sigma` as `find-train sample
/// --shape-sigma` takes them.
fn codes_at(latents: &Latents, shape: &[f32], pose: &[f32], texture: &[f32]) -> Result<CodeSet, JsError> {
    let code = |kind: CodeKind, s: &[f32]| match kind.distribution(latents) {
        Some(d) => d.at_sigma(s).map_err(js),
        None => Ok(Vec::new()),
    };
    Ok(CodeSet {
        shape: code(CodeKind::Shape, shape)?,
        pose: code(CodeKind::Pose, pose)?,
        texture: code(CodeKind::Texture, texture)?,
    })
}

/// What the page shows of a model without evaluating it: the template's triangles, the
/// code distribution's directions and pose examples, the codes at given σ offsets.
#[wasm_bindgen]
pub struct Info {
    latents: Latents,
    template: Mesh,
}

#[wasm_bindgen]
impl Info {
    /// From `model/config.json`, `latents.json` and `template.obj`'s contents.
    #[wasm_bindgen(constructor)]
    pub fn new(config: &str, latents: &str, template_obj: &[u8]) -> Result<Info, JsError> {
        let config = find::model::ModelConfig::from_json(config).map_err(js)?;
        let latents = Latents::from_json(latents, &config).map_err(js)?;
        Ok(Info { latents, template: read_template(template_obj)? })
    }

    /// The number of principal directions of `kind` (shape, pose, texture).
    pub fn directions(&self, kind: &str) -> usize {
        CodeKind::ALL
            .into_iter()
            .find(|k| k.name() == kind)
            .and_then(|k| k.distribution(&self.latents))
            .map_or(0, |d| d.directions.len())
    }

    /// The pose examples as JSON: `[{"label": "T-Pose", "sigmas": [..]}, ..]`.
    pub fn pose_examples(&self) -> String {
        let v: Vec<_> = self
            .latents
            .pose_examples
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let label = if e.pose.is_empty() { format!("example {i}") } else { e.pose.join(", ") };
                serde_json::json!({ "label": label, "sigmas": e.pca })
            })
            .collect();
        serde_json::Value::Array(v).to_string()
    }

    /// The codes at these σ offsets as JSON: `{"shape": [..], "pose": [..], "texture": [..]}`.
    pub fn codes_json(&self, shape: &[f32], pose: &[f32], texture: &[f32]) -> Result<String, JsError> {
        let c = codes_at(&self.latents, shape, pose, texture)?;
        Ok(serde_json::json!({ "shape": c.shape, "pose": c.pose, "texture": c.texture }).to_string())
    }

    /// The template's vertex count.
    pub fn vertices(&self) -> usize {
        self.template.positions.len()
    }

    /// The template's triangles, `[a, b, c, ..]`.
    pub fn faces(&self) -> Vec<u32> {
        self.template.faces.iter().flat_map(|f| f.iter().copied()).collect()
    }
}

/// A model on vertices `start..end` of its template, evaluated at the sliders' codes (the
/// page runs one in each of its workers, each on its share of the vertices).
#[wasm_bindgen]
pub struct Viewer {
    model: TrainedModel,
    on: OnTemplate,
    codes: CodeSet,
    positions: Vec<f32>,
    colours: Vec<f32>,
}

#[wasm_bindgen]
impl Viewer {
    /// Loads the model from its files' contents (`model/` of the page: config.json,
    /// weights.safetensors, template.json, latents.json, template.obj), prepares vertices
    /// `start..end` of the template and evaluates them at the mean codes.
    #[wasm_bindgen(constructor)]
    pub fn new(
        config: &str,
        weights: &[u8],
        frame: &str,
        latents: &str,
        template_obj: &[u8],
        start: usize,
        end: usize,
    ) -> Result<Viewer, JsError> {
        let model = TrainedModel::from_memory("model", config, weights, frame, latents).map_err(js)?;
        let template = read_template(template_obj)?;
        let on = OnTemplate::part(&model, &template, Path::new(TEMPLATE), start..end).map_err(js)?;
        let codes = model.mean_codes().map_err(js)?;
        let (p, c) = on.eval(&model, &codes).map_err(js)?;
        Ok(Viewer { model, on, codes, positions: flat(&p), colours: flat(&c) })
    }

    /// Sets the codes `σ` offsets along each kind's principal directions from its mean
    /// (fewer offsets than directions: the rest are 0) and evaluates the model there: only
    /// the head whose codes changed (shape and pose move the vertices, texture colours
    /// them). Returns which changed: 1 the positions, 2 the colours.
    pub fn set_sigmas(&mut self, shape: &[f32], pose: &[f32], texture: &[f32]) -> Result<u32, JsError> {
        let codes = codes_at(self.model.latents().map_err(js)?, shape, pose, texture)?;
        let mut changed = 0;
        if codes.shape != self.codes.shape || codes.pose != self.codes.pose {
            self.positions = flat(&self.on.positions(&self.model, &codes).map_err(js)?);
            changed |= 1;
        }
        if codes.texture != self.codes.texture {
            self.colours = flat(&self.on.colours(&self.model, &codes).map_err(js)?);
            changed |= 2;
        }
        self.codes = codes;
        Ok(changed)
    }

    /// The part's evaluated vertex positions, `[x, y, z, ..]` in metres, in the template's
    /// frame.
    pub fn positions(&self) -> Vec<f32> {
        self.positions.clone()
    }

    /// The colour head's colours of the part's vertices, `[r, g, b, ..]` in [0, 1].
    pub fn colours(&self) -> Vec<f32> {
        self.colours.clone()
    }
}

/// A mesh read from a dropped file.
#[wasm_bindgen]
pub struct DroppedMesh {
    mesh: Mesh,
}

#[wasm_bindgen]
impl DroppedMesh {
    /// Reads `bytes` as the OBJ, PLY or STL file `name` (the format from its extension).
    #[wasm_bindgen(constructor)]
    pub fn new(bytes: &[u8], name: &str) -> Result<DroppedMesh, JsError> {
        let path = Path::new(name);
        let format = find::io::MeshFormat::from_path(path).map_err(js)?;
        let mesh = find::io::read_mesh_from(&mut &bytes[..], format, path).map_err(js)?;
        if mesh.positions.is_empty() {
            return Err(JsError::new(&format!("{name}: the file holds no vertices")));
        }
        Ok(DroppedMesh { mesh })
    }

    /// Vertex positions, `[x, y, z, ..]`.
    pub fn positions(&self) -> Vec<f32> {
        flat(&self.mesh.positions)
    }

    /// Triangles, `[a, b, c, ..]` (empty for a point cloud).
    pub fn faces(&self) -> Vec<u32> {
        self.mesh.faces.iter().flat_map(|f| f.iter().copied()).collect()
    }

    /// Vertex colours `[r, g, b, ..]` in [0, 1], empty when the file has none.
    pub fn colours(&self) -> Vec<f32> {
        self.mesh.colors.as_deref().map(flat).unwrap_or_default()
    }
}

#[wasm_bindgen]
impl DroppedMesh {
    /// Each vertex's error in mm (`find-eval --errors-ply` writes it as `error_mm`), empty
    /// when the file has none.
    pub fn error_mm(&self) -> Vec<f32> {
        match self.mesh.vertex_attributes.get("error_mm") {
            Some(a) if a.dim == 1 => (0..a.values.len()).map(|i| a.values.get_f64(i) as f32).collect(),
            _ => Vec::new(),
        }
    }
}

/// The colours of errors `mm` on find-eval's scale saturating at `max_mm`
/// ([`find::eval::error_colour`]): `[r, g, b, ..]` in [0, 1], for the mesh and its colour bar.
#[wasm_bindgen]
pub fn error_colours(mm: &[f32], max_mm: f64) -> Vec<f32> {
    mm.iter().flat_map(|&e| find::eval::error_colour(e as f64, max_mm).to_array()).collect()
}

/// A 4×4 matrix from an NPY file's bytes (a scan fit's `frame.npy`: scan → canonical frame,
/// for column vectors), row by row.
#[wasm_bindgen]
pub fn read_matrix4(bytes: &[u8], name: &str) -> Result<Vec<f64>, JsError> {
    let a = find::io::npy::read_npy_from(&mut &bytes[..]).map_err(|e| js(e.with_path(name)))?;
    if a.shape != [4, 4] {
        return Err(JsError::new(&format!(
            "{name}: a 4×4 matrix was expected, the file holds {:?}",
            a.shape
        )));
    }
    a.to_f64_vec().map_err(|e| js(e.with_path(name)))
}
