//! The parts model and its folder (`parts.json`, `network.safetensors`,
//! `vertex_logits.npy`): reading, writing, checking against a template, labelling an image.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor};
use serde::{Deserialize, Serialize};

use super::check_size_width;
use super::net::{self, FeatureNet, Projection};
use super::renders::Picture;
use super::resample::resample;
use super::{CLASSES, PARTS};
use crate::error::{Error, Result};
use crate::io::NpyArray;
use crate::mesh::Mesh;

/// serde's default of a weight recorded later than the format: 1.
fn one() -> f64 {
    1.0
}

/// What was measured while building.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Measures {
    /// The network's masked RGB reconstruction MSE over the last 10 % of its steps.
    pub reconstruction_mse: f64,
    /// Its template-coordinate MSE over the same steps.
    pub coordinate_mse: f64,
    /// k-means inertia per clustered pixel.
    pub inertia_per_pixel: f64,
    /// Share of the clustered pixels whose head label is their cluster.
    pub head_accuracy: f64,
    /// Mean over the template's seen vertices of the share of their votes naming their
    /// label (oracle 14 of `render-parts.md`; aim ≥ 0.8).
    pub lift_agreement: f64,
    /// Vertices the lift's views saw.
    pub seen_vertices: usize,
    /// Per check foot: the share of vertices (seen on both) whose label, lifted from that
    /// foot's own renders, is the template's label.
    pub cross_foot_agreement: Vec<f64>,
    /// The refinement's loss (mean A·CE per pixel) at its first and last step.
    pub refine_loss: [f64; 2],
    /// Per check foot: the share of its foreground pixels where the template's logits,
    /// rendered hard on the foot, give the network's label of the foot's picture (after
    /// the refinement; `pixel_agreement_votes` before it).
    pub pixel_agreement: Vec<f64>,
    /// The same with the logits of the votes alone.
    pub pixel_agreement_votes: Vec<f64>,
    /// Wall-clock seconds per stage.
    pub seconds: HashMap<String, f64>,
}

/// `parts.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartsInfo {
    /// Always "find-parts".
    pub format: String,
    /// Format version (1).
    pub version: u32,
    /// Picture side the network works at.
    pub size: usize,
    /// Network width.
    pub width: usize,
    /// Projected feature dimensions.
    pub dims: usize,
    /// Classes (background + parts).
    pub classes: usize,
    /// Template vertices.
    pub vertices: usize,
    /// Template faces.
    pub faces: usize,
    /// FNV-1a of the template's face indices (hex): the topology the logits belong to.
    pub topology: String,
    /// Weight of the template-coordinate output in training.
    pub weight_coords: f64,
    /// Share of the template coordinates in the clustered features (1 in folders written
    /// before it was recorded).
    #[serde(default = "one")]
    pub cluster_coords: f64,
    /// The seed.
    pub seed: u64,
    /// What was measured.
    pub measures: Measures,
}

/// A parts model: the feature network, its projection and head, and the per-vertex part
/// probabilities on the template.
#[derive(Debug)]
pub struct PartsModel {
    /// `parts.json`.
    pub info: PartsInfo,
    /// The network.
    pub net: FeatureNet,
    /// The hypercolumn projection.
    pub projection: Projection,
    /// Head weights, (PARTS, dims) row-major.
    pub head_weight: Vec<f32>,
    /// Head biases (PARTS).
    pub head_bias: Vec<f32>,
    /// Per-vertex logits, V×CLASSES row-major (channel 0, the background, 0).
    pub vertex_logits: Vec<f64>,
}

/// A picture file of the parts folder: its name and (width, height, RGB bytes).
pub type NamedPicture = (&'static str, (usize, usize, Vec<u8>));

/// The writer named in a parts folder's marker ([`crate::io::folder`]).
pub const WRITER: &str = "find-parts build";

/// A parts folder written before markers existed: a `parts.json` of format find-parts and
/// the files [`PartsModel::write`] writes beside it.
pub fn legacy_layout(dir: &Path) -> Option<std::collections::BTreeSet<String>> {
    let text = std::fs::read_to_string(dir.join("parts.json")).ok()?;
    let info: serde_json::Value = serde_json::from_str(&text).ok()?;
    (info["format"].as_str() == Some("find-parts")).then(|| {
        ["parts.json", "network.safetensors", "vertex_logits.npy", "parts.png", "labels.png"]
            .map(String::from)
            .into()
    })
}

/// FNV-1a of a mesh's face indices.
pub fn topology_hash(mesh: &Mesh) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for i in mesh.faces.iter().flatten().flat_map(|i| i.to_le_bytes()) {
        h ^= i as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The network input (B, 4, S, S) of pictures: RGB (background 0) and mask.
pub fn input_tensor(pictures: &[&Picture], size: usize) -> Result<Tensor> {
    let mut v = Vec::with_capacity(pictures.len() * 4 * size * size);
    for p in pictures {
        v.extend_from_slice(&p.rgb);
        v.extend_from_slice(&p.mask);
    }
    Ok(Tensor::from_vec(v, (pictures.len(), 4, size, size), &Device::Cpu)?)
}

/// The colour of part `k` (1-based; 0, the background, is white) in pictures.
pub fn part_colour(k: usize) -> [u8; 3] {
    if k == 0 {
        return [255, 255, 255];
    }
    // Sinebow at spread-out positions, so neighbouring labels differ in hue.
    let c = colorous::SINEBOW.eval_rational(((k - 1) * 7) % PARTS, PARTS);
    [c.r, c.g, c.b]
}

impl PartsModel {
    /// Part probabilities (B·S·S rows of PARTS) of a network input (B, 4, S, S).
    pub fn part_probs(&self, input: &Tensor) -> Result<Vec<f32>> {
        let rows = net::pixel_rows(&self.net.hypercolumn(input)?)?;
        let f = self.projection.apply_tensor(&rows)?;
        let w = Tensor::from_vec(self.head_weight.clone(), (PARTS, self.info.dims), &Device::Cpu)?;
        let b = Tensor::from_vec(self.head_bias.clone(), (1, PARTS), &Device::Cpu)?;
        net::softmax_rows(&f.matmul(&w.t()?)?.broadcast_add(&b)?)
    }

    /// Part probabilities of pictures of the network's size, in batches; background
    /// pixels get all zeros.
    pub fn label_pictures(&self, pictures: &[&Picture]) -> Result<Vec<Vec<f32>>> {
        let s = self.info.size;
        let mut out = Vec::with_capacity(pictures.len());
        for chunk in pictures.chunks(16) {
            let p = self.part_probs(&input_tensor(chunk, s)?)?;
            for (k, pic) in chunk.iter().enumerate() {
                let mut q = p[k * s * s * PARTS..(k + 1) * s * s * PARTS].to_vec();
                for (px, m) in pic.mask.iter().enumerate() {
                    if *m <= 0.5 {
                        q[px * PARTS..(px + 1) * PARTS].iter_mut().for_each(|x| *x = 0.0);
                    }
                }
                out.push(q);
            }
        }
        Ok(out)
    }

    /// Class labels (0 background, 1…20 parts) of an RGB image of any size: `rgb` W×H×3 in
    /// [0, 1] (row-major from the top left) with its mask (> 0.5 foreground). The image is
    /// resampled to the network's size (box filter), labelled, and the labels taken back at
    /// each pixel's centre; the mask decides the background.
    pub fn label_image(&self, rgb: &[f64], mask: &[f64], width: usize, height: usize) -> Result<Vec<u8>> {
        let (s, p) = self.cell_probabilities(rgb, mask, width, height)?;
        Ok(labels_of_cells(s, &p, mask, width, height))
    }

    /// [`PartsModel::label_image`]'s labels and, with `soft`, the part probabilities (W×H
    /// rows of [`PARTS`], parts 1…20) interpolated bilinearly between the network's cells at
    /// each pixel centre (PyTorch's `align_corners=False`) on the foreground of `mask`, all
    /// zeros on the background — the soft targets of the part loss
    /// ([`super::refine::PartTargets::Soft`]). The network runs once for both.
    pub fn image_targets(
        &self,
        rgb: &[f64],
        mask: &[f64],
        width: usize,
        height: usize,
        soft: bool,
    ) -> Result<(Vec<u8>, Option<Vec<f32>>)> {
        let (s, p) = self.cell_probabilities(rgb, mask, width, height)?;
        let labels = labels_of_cells(s, &p, mask, width, height);
        Ok((labels, soft.then(|| probabilities_of_cells(s, &p, mask, width, height))))
    }

    /// The network's part probabilities on each of its S×S cells for an image of any size
    /// (box-filtered to S): `(S, S·S rows of PARTS)`.
    fn cell_probabilities(
        &self,
        rgb: &[f64],
        mask: &[f64],
        width: usize,
        height: usize,
    ) -> Result<(usize, Vec<f32>)> {
        if rgb.len() != width * height * 3 || mask.len() != width * height {
            return Err(Error::invalid_argument(format!(
                "an image of {width}×{height} needs {} colour and {} mask values; got {} and {}",
                width * height * 3,
                width * height,
                rgb.len(),
                mask.len()
            )));
        }
        let s = self.info.size;
        let m = resample(mask, width, height, 1, s);
        let c = resample(rgb, width, height, 3, s);
        let mask_s: Vec<f64> = m.iter().map(|&v| (v > 0.5) as u8 as f64).collect();
        let c: Vec<f64> = c.iter().map(|v| v.clamp(0.0, 1.0)).collect();
        // Every cell's probabilities, inside the low-resolution mask or not: a foreground
        // pixel whose cell fell outside it still gets the head's answer on its features.
        Ok((s, self.part_probs(&self.input_of(&c, &mask_s)?)?))
    }

    /// Per-vertex labels (1…20): the largest part logit.
    pub fn vertex_labels(&self) -> Vec<usize> {
        self.vertex_logits
            .chunks_exact(CLASSES)
            .map(|r| (1..CLASSES).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap_or(1))
            .collect()
    }

    /// Fails unless `template` is the template the parts were built on (vertex and face
    /// counts, topology).
    pub fn check_template(&self, template: &Mesh, path: &Path, parts_dir: &Path) -> Result<()> {
        let i = &self.info;
        if template.vertex_count() != i.vertices
            || template.faces.len() != i.faces
            || topology_hash(template) != i.topology
        {
            return Err(Error::invalid_argument(format!(
                "the parts were built on a template of {} vertices and {} faces (topology {}); {} has {} and {} (topology {})",
                i.vertices,
                i.faces,
                i.topology,
                path.display(),
                template.vertex_count(),
                template.faces.len(),
                topology_hash(template)
            ))
            .with_path(parts_dir)
            .with_fix("give the template the parts folder was built with, or build parts for this template (find-parts build)"));
        }
        Ok(())
    }

    /// Writes the parts folder `dir` (created; files staged and renamed together), with its
    /// pictures of `meshes` (template coloured by part; labelled renders).
    pub fn write(&self, dir: &Path, pictures: &[NamedPicture]) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(e).with_path(dir))?;
        let mut out = crate::io::Outputs::new();
        let json = serde_json::to_string_pretty(&self.info).expect("serialises") + "\n";
        out.stage(&dir.join("parts.json"), |tmp| {
            std::fs::write(tmp, &json).map_err(|e| Error::io(e).with_path(tmp))
        })?;
        let mut t = self.net.tensors();
        t.extend(self.projection.tensors()?);
        t.insert(
            "head.weight".into(),
            Tensor::from_vec(self.head_weight.clone(), (PARTS, self.info.dims), &Device::Cpu)?,
        );
        t.insert("head.bias".into(), Tensor::from_vec(self.head_bias.clone(), PARTS, &Device::Cpu)?);
        out.stage(&dir.join("network.safetensors"), |tmp| {
            candle_core::safetensors::save(&t, tmp).map_err(|e| Error::from(e).with_path(tmp))
        })?;
        let logits: Vec<f32> = self.vertex_logits.iter().map(|&v| v as f32).collect();
        let a = NpyArray::from_f32(logits, &[self.info.vertices, CLASSES])?;
        out.stage(&dir.join("vertex_logits.npy"), |tmp| crate::io::write_npy(tmp, &a))?;
        for (name, (w, h, px)) in pictures {
            out.stage(&dir.join(name), |tmp| crate::render::png::write_png8(tmp, *w, *h, 3, px))?;
        }
        out.commit()
    }

    /// Reads a parts folder.
    pub fn read(dir: &Path) -> Result<PartsModel> {
        let jp = dir.join("parts.json");
        let text = std::fs::read_to_string(&jp)
            .map_err(|e| Error::io(e).with_path(&jp).with_fix("give a folder written by find-parts build"))?;
        let info: PartsInfo = serde_json::from_str(&text)
            .map_err(|e| Error::invalid_data(format!("not a parts description: {e}")).with_path(&jp))?;
        if info.format != "find-parts" || info.version != 1 || info.classes != CLASSES {
            return Err(Error::invalid_data(format!(
                "format {:?} version {} with {} classes; this build reads find-parts version 1 with {CLASSES}",
                info.format, info.version, info.classes
            ))
            .with_path(&jp));
        }
        check_size_width(info.size, info.width).map_err(|e| {
            Error::invalid_data(e.message())
                .with_path(&jp)
                .with_fix("rebuild the parts folder (find-parts build)")
        })?;
        let wp = dir.join("network.safetensors");
        let t = candle_core::safetensors::load(&wp, &Device::Cpu).map_err(|e| {
            Error::from(e).with_path(&wp).with_fix("rebuild the parts folder (find-parts build)")
        })?;
        let bad = |e: Error| e.with_path(&wp);
        let net = FeatureNet::from_tensors(info.size, info.width, &t).map_err(bad)?;
        let projection = Projection::from_tensors(&t, net::hypercolumn_channels(info.width)).map_err(bad)?;
        let get = |k: &str, n: usize| -> Result<Vec<f32>> {
            let v = t
                .get(k)
                .ok_or_else(|| Error::invalid_data(format!("the weights have no tensor {k}")).with_path(&wp))?
                .to_dtype(DType::F32)?
                .flatten_all()?
                .to_vec1::<f32>()?;
            if v.len() != n {
                return Err(
                    Error::invalid_data(format!("tensor {k} has {} values, not {n}", v.len())).with_path(&wp)
                );
            }
            Ok(v)
        };
        let head_weight = get("head.weight", PARTS * info.dims)?;
        let head_bias = get("head.bias", PARTS)?;
        if projection.components.len() != info.dims {
            return Err(Error::invalid_data(format!(
                "the projection keeps {} dimensions; parts.json says {}",
                projection.components.len(),
                info.dims
            ))
            .with_path(&wp));
        }
        let lp = dir.join("vertex_logits.npy");
        let a = crate::io::read_npy(&lp)?;
        a.check_shape(&[Some(info.vertices), Some(CLASSES)], "vertex logits")
            .map_err(|e| e.with_path(&lp))?;
        let logits = a.to_f64_vec().map_err(|e| e.with_path(&lp))?;
        if logits.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid_data("a vertex logit is not finite").with_path(&lp));
        }
        if logits.chunks_exact(CLASSES).any(|r| r[0] != 0.0) {
            return Err(
                Error::invalid_data("a vertex's background logit (channel 0) is not 0").with_path(&lp)
            );
        }
        Ok(PartsModel { info, net, projection, head_weight, head_bias, vertex_logits: logits })
    }
}

/// Labels (0 background, 1…20) at each pixel centre of a W×H image from the network's
/// S×S cell probabilities `p`: the nearest cell's arg-max on the foreground of `mask`.
fn labels_of_cells(s: usize, p: &[f32], mask: &[f64], width: usize, height: usize) -> Vec<u8> {
    let mut out = vec![0u8; width * height];
    for y in 0..height {
        for x in 0..width {
            if mask[y * width + x] <= 0.5 {
                continue;
            }
            let sx = ((x as f64 + 0.5) * s as f64 / width as f64) as usize;
            let sy = ((y as f64 + 0.5) * s as f64 / height as f64) as usize;
            let k = sy.min(s - 1) * s + sx.min(s - 1);
            let row = &p[k * PARTS..(k + 1) * PARTS];
            let best = (0..PARTS).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap_or(0);
            out[y * width + x] = 1 + best as u8;
        }
    }
    out
}

/// Part probabilities at each pixel centre of a W×H image from the network's S×S cell
/// probabilities `p`, interpolated bilinearly (`align_corners=False`) and renormalised, on the
/// foreground of `mask`; zeros elsewhere.
fn probabilities_of_cells(s: usize, p: &[f32], mask: &[f64], width: usize, height: usize) -> Vec<f32> {
    let axis = |x: usize, n: usize| {
        let u = ((x as f64 + 0.5) * s as f64 / n as f64 - 0.5).clamp(0.0, (s - 1) as f64);
        let i = (u.floor() as usize).min(s - 1);
        (i, (i + 1).min(s - 1), (u - i as f64) as f32)
    };
    let mut out = vec![0f32; width * height * PARTS];
    for y in 0..height {
        let (y0, y1, fy) = axis(y, height);
        for x in 0..width {
            if mask[y * width + x] <= 0.5 {
                continue;
            }
            let (x0, x1, fx) = axis(x, width);
            let o = &mut out[(y * width + x) * PARTS..][..PARTS];
            for (cell, w) in [
                (y0 * s + x0, (1.0 - fx) * (1.0 - fy)),
                (y0 * s + x1, fx * (1.0 - fy)),
                (y1 * s + x0, (1.0 - fx) * fy),
                (y1 * s + x1, fx * fy),
            ] {
                for (a, b) in o.iter_mut().zip(&p[cell * PARTS..(cell + 1) * PARTS]) {
                    *a += w * b;
                }
            }
            let sum: f32 = o.iter().sum();
            o.iter_mut().for_each(|v| *v /= sum.max(f32::MIN_POSITIVE));
        }
    }
    out
}

impl PartsModel {
    /// The projected features (S·S rows of `dims`) of a network input built from an image
    /// at the network's size: `rgb` S×S×3 (background 0) and `mask` S×S, as a tensor graph
    /// from `input` so gradients can flow back to it.
    pub fn features_of(&self, input: &Tensor) -> Result<Tensor> {
        let rows = net::pixel_rows(&self.net.hypercolumn(input)?)?;
        self.projection.apply_tensor(&rows)
    }

    /// The (1, 4, S, S) input of an image already at the network's size (`rgb` S×S×3,
    /// `mask` S×S, row-major): RGB·mask and mask.
    pub fn input_of(&self, rgb: &[f64], mask: &[f64]) -> Result<Tensor> {
        let s = self.info.size;
        let mut v = vec![0f32; 4 * s * s];
        for k in 0..s * s {
            for c in 0..3 {
                v[c * s * s + k] = (rgb[3 * k + c] * mask[k]) as f32;
            }
            v[3 * s * s + k] = mask[k] as f32;
        }
        Ok(Tensor::from_vec(v, (1, 4, s, s), &Device::Cpu)?)
    }
}
