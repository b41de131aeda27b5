//! Parts learned without labels (paper §3.3 "Learning part segmentation";
//! `../shared/reference/render-parts.md` §4): renders of random feet from a model → a small
//! convolutional feature network trained on them without labels ([`net`]) → k-means of
//! foreground pixel features into [`PARTS`] clusters ([`kmeans`]) → a linear head from
//! features to clusters → the image labels lifted onto the template as per-vertex logits
//! ([`lift`]), which `find-fit --parts` renders through the soft blend and compares with the
//! labels of the target images (cross-entropy × soft mask, FIND's part loss).
//!
//! Class 0 is the background (from the mask, as FIND takes it from the white background);
//! classes 1…20 are the clusters. The parts folder holds `parts.json` ([`PartsInfo`]),
//! `network.safetensors` (network, projection and head) and `vertex_logits.npy` (V×21 f32,
//! template vertex order, channel 0 zero as FIND forces it inside the silhouette).

pub mod kmeans;
pub mod lift;
pub mod net;
pub mod refine;
pub mod renders;

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use candle_core::{DType, Device, Tensor, Var};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::io::NpyArray;
use crate::mesh::Mesh;
use crate::model::TrainedModel;
use crate::optim::{AdamConfig, VarAdam};
use net::{FeatureNet, Projection, TrainOptions};
use renders::{Picture, Renders};

/// Foreground parts (FIND: 20 k-means clusters).
pub const PARTS: usize = 20;
/// Classes: background + parts.
pub const CLASSES: usize = PARTS + 1;
/// The largest picture side a parts network works at (a 1024² picture's labels and
/// features fit in memory; `"size": 1e9` in a tampered parts.json had overflowed).
pub const MAX_SIZE: usize = 1024;
/// The widest parts network (its weights are `O(width²)`).
pub const MAX_WIDTH: usize = 512;

/// Checks a picture side and network width: the side a multiple of 8 from 16 to
/// [`MAX_SIZE`], the width even from 2 to [`MAX_WIDTH`] (an invalid-argument error naming
/// what is wrong).
pub fn check_size_width(size: usize, width: usize) -> Result<()> {
    if !(16..=MAX_SIZE).contains(&size) || !size.is_multiple_of(8) {
        return Err(Error::invalid_argument(format!(
            "the picture side must be a multiple of 8 from 16 to {MAX_SIZE}, not {size}"
        )));
    }
    if !(2..=MAX_WIDTH).contains(&width) || !width.is_multiple_of(2) {
        return Err(Error::invalid_argument(format!(
            "the network width must be even, from 2 to {MAX_WIDTH}, not {width}"
        )));
    }
    Ok(())
}

/// ε of the vertex logits `ln((p + ε)/ε)`: a sure vertex has logit ≈ 6.9 against the
/// background's 0.
const LOGIT_EPS: f64 = 1e-3;

/// serde's default of a weight recorded later than the format: 1.
fn one() -> f64 {
    1.0
}

/// How to build a parts folder.
#[derive(Debug, Clone, PartialEq)]
pub struct PartsOptions {
    /// Picture side (a multiple of 8).
    pub size: usize,
    /// Network width `w`.
    pub width: usize,
    /// Random feet rendered for training.
    pub feet: usize,
    /// Views of each training foot.
    pub views: usize,
    /// The network's training.
    pub train: TrainOptions,
    /// Feature dimensions kept after the projection.
    pub dims: usize,
    /// Share of the predicted template coordinates in the clustered features, against 1 for
    /// each of the network's four hidden maps: large values cut the template into regions
    /// (the same place on every foot and view), 1 lets shading and outline weigh as much.
    pub cluster_coords: f64,
    /// Pictures whose pixels are clustered.
    pub cluster_pictures: usize,
    /// Foreground pixels sampled per clustered picture.
    pub pixels_per_picture: usize,
    /// Lloyd iterations.
    pub kmeans_iterations: usize,
    /// Adam steps of the head.
    pub head_steps: usize,
    /// Views of the mean foot voted onto the template.
    pub lift_views: usize,
    /// Smoothing passes of the lifted probabilities.
    pub smoothing: usize,
    /// Random feet whose labelled renders refine the lifted logits (FIND's per-vertex
    /// features trained through the soft blend); 0 skips the refinement.
    pub refine_feet: usize,
    /// Views of each refining foot.
    pub refine_views: usize,
    /// The refinement's optimiser.
    pub refine: refine::RefineOptions,
    /// Other random feet lifted on their own to measure cross-foot consistency.
    pub check_feet: usize,
    /// Seed of every draw.
    pub seed: u64,
}

impl Default for PartsOptions {
    fn default() -> Self {
        PartsOptions {
            size: 64,
            width: 16,
            feet: 400,
            views: 20,
            train: TrainOptions::default(),
            dims: 32,
            cluster_coords: 100.0,
            cluster_pictures: 1000,
            pixels_per_picture: 64,
            kmeans_iterations: 50,
            head_steps: 300,
            lift_views: 300,
            smoothing: 2,
            refine_feet: 8,
            refine_views: 5,
            refine: refine::RefineOptions::default(),
            check_feet: 4,
            seed: 0,
        }
    }
}

impl PartsOptions {
    /// Sizes for tests and demos (a few minutes on 2 cores).
    pub fn quick() -> Self {
        PartsOptions {
            size: 32,
            width: 16,
            feet: 60,
            views: 10,
            train: TrainOptions { steps: 400, ..TrainOptions::default() },
            cluster_pictures: 200,
            pixels_per_picture: 64,
            kmeans_iterations: 30,
            head_steps: 150,
            lift_views: 100,
            refine_feet: 4,
            refine: refine::RefineOptions { steps: 40, ..Default::default() },
            check_feet: 2,
            ..PartsOptions::default()
        }
    }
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
    /// ([`refine::PartTargets::Soft`]). The network runs once for both.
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

/// The input pixels each output pixel of a `w`×`h` → `s`×`s` box filter averages: those
/// whose centres fall in its footprint, or the nearest one when none does.
pub fn footprints(w: usize, h: usize, s: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::with_capacity(s * s);
    for oy in 0..s {
        let (y0, y1) = (oy as f64 * h as f64 / s as f64, (oy + 1) as f64 * h as f64 / s as f64);
        for ox in 0..s {
            let (x0, x1) = (ox as f64 * w as f64 / s as f64, (ox + 1) as f64 * w as f64 / s as f64);
            let ys = ((y0 - 0.5).ceil().max(0.0) as usize)..((y1 - 0.5).ceil().min(h as f64) as usize);
            let xs = ((x0 - 0.5).ceil().max(0.0) as usize)..((x1 - 0.5).ceil().min(w as f64) as usize);
            let mut f: Vec<usize> = ys.flat_map(|y| xs.clone().map(move |x| y * w + x)).collect();
            if f.is_empty() {
                let y = (((y0 + y1) / 2.0) as usize).min(h - 1);
                let x = (((x0 + x1) / 2.0) as usize).min(w - 1);
                f.push(y * w + x);
            }
            out.push(f);
        }
    }
    out
}

/// Resamples an image of `c` channels (W×H×c, row-major) to `s`×`s` by the box filter of
/// [`footprints`].
pub fn resample(values: &[f64], w: usize, h: usize, c: usize, s: usize) -> Vec<f64> {
    resample_with(&footprints(w, h, s), values, c)
}

/// [`resample`] through precomputed footprints.
pub fn resample_with(footprints: &[Vec<usize>], values: &[f64], c: usize) -> Vec<f64> {
    let mut out = vec![0.0; footprints.len() * c];
    for (o, f) in out.chunks_exact_mut(c).zip(footprints) {
        for &i in f {
            for (k, v) in o.iter_mut().enumerate() {
                *v += values[i * c + k];
            }
        }
        o.iter_mut().for_each(|v| *v /= f.len() as f64);
    }
    out
}

/// The adjoint of [`resample_with`]: the gradient of the input image (`n` pixels of `c`)
/// from the gradient of the output.
pub fn resample_adjoint(footprints: &[Vec<usize>], grad_out: &[f64], n: usize, c: usize) -> Vec<f64> {
    let mut g = vec![0.0; n * c];
    for (o, f) in grad_out.chunks_exact(c).zip(footprints) {
        let wgt = 1.0 / f.len() as f64;
        for &i in f {
            for k in 0..c {
                g[i * c + k] += o[k] * wgt;
            }
        }
    }
    g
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

/// Where a build is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Rendering training feet.
    Render,
    /// Training the network.
    Train,
    /// Features and k-means.
    Cluster,
    /// Training the head.
    Head,
    /// Voting onto the template and checking other feet.
    Lift,
}

impl Stage {
    /// Its name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Render => "rendering feet",
            Stage::Train => "training the feature network",
            Stage::Cluster => "clustering pixel features",
            Stage::Head => "training the head",
            Stage::Lift => "lifting parts onto the template",
        }
    }
}

/// Trains the network on `renders`; returns the mean losses over the last 10 % of steps.
pub fn train_network(
    net: &FeatureNet,
    renders: &Renders,
    options: &TrainOptions,
    seed: u64,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(f64, f64)> {
    let s = renders.size;
    let n = renders.pictures.len();
    if n == 0 {
        return Err(Error::invalid_argument("no pictures to train on"));
    }
    let vars: Vec<(String, Var)> =
        net.vars().into_iter().enumerate().map(|(k, v)| (format!("v{k}"), v)).collect();
    let mut adam = VarAdam::new(vars, AdamConfig::with_lr(options.lr))?;
    let mut rng = StdRng::seed_from_u64(seed);
    let tail = (options.steps / 10).max(1);
    let (mut ra, mut rc, mut m) = (0.0, 0.0, 0);
    for step in 0..options.steps {
        let idx: Vec<usize> = (0..options.batch).map(|_| rng.random_range(0..n)).collect();
        let pics: Vec<&Picture> = idx.iter().map(|&i| &renders.pictures[i]).collect();
        let mut rgb: Vec<f32> = pics.iter().flat_map(|p| p.rgb.iter().copied()).collect();
        let mask: Vec<f32> = pics.iter().flat_map(|p| p.mask.iter().copied()).collect();
        let clean = Tensor::from_vec(rgb.clone(), (pics.len(), 3, s, s), &Device::Cpu)?;
        net::corrupt(&mut rgb, &mask, s, options.mask_ratio, &mut rng);
        let mask_t = Tensor::from_vec(mask, (pics.len(), 1, s, s), &Device::Cpu)?;
        let input =
            Tensor::cat(&[Tensor::from_vec(rgb, (pics.len(), 3, s, s), &Device::Cpu)?, mask_t.clone()], 1)?;
        let coords: Vec<f32> = pics.iter().flat_map(|p| p.coords.iter().copied()).collect();
        let batch = net::Batch {
            input,
            rgb: clean,
            coords: Tensor::from_vec(coords, (pics.len(), 3, s, s), &Device::Cpu)?,
            mask: mask_t,
        };
        let (loss, a, c) = net.loss(&batch, options.weight_coords)?;
        let grads = loss.backward()?;
        adam.step(&grads)?;
        if step + tail >= options.steps {
            ra += a;
            rc += c;
            m += 1;
        }
        progress(step + 1, options.steps);
    }
    Ok((ra / m.max(1) as f64, rc / m.max(1) as f64))
}

/// Trains the linear head (multinomial logistic regression) on projected feature rows and
/// their cluster labels with Adam, full batch.
fn train_head(rows: &[f32], labels: &[usize], dims: usize, steps: usize) -> Result<(Vec<f32>, Vec<f32>)> {
    let n = labels.len();
    let x = Tensor::from_vec(rows.to_vec(), (n, dims), &Device::Cpu)?;
    let y = Tensor::from_vec(labels.iter().map(|&l| l as u32).collect::<Vec<u32>>(), n, &Device::Cpu)?;
    let w = Var::from_tensor(&Tensor::zeros((PARTS, dims), DType::F32, &Device::Cpu)?)?;
    let b = Var::from_tensor(&Tensor::zeros((1, PARTS), DType::F32, &Device::Cpu)?)?;
    let mut adam =
        VarAdam::new(vec![("w".into(), w.clone()), ("b".into(), b.clone())], AdamConfig::with_lr(0.05))?;
    for _ in 0..steps {
        let logits = x.matmul(&w.as_tensor().t()?)?.broadcast_add(b.as_tensor())?;
        let loss = candle_nn::loss::cross_entropy(&logits, &y)?;
        adam.step(&loss.backward()?)?;
    }
    Ok((w.as_tensor().flatten_all()?.to_vec1()?, b.as_tensor().flatten_all()?.to_vec1()?))
}

/// Logits `ln((p + ε)/ε)` of per-vertex part probabilities (PARTS per vertex), channel 0
/// at 0 in front: a sure vertex has ≈ 6.9 against the background's 0.
pub fn logits_of(probs: &[f32]) -> Vec<f64> {
    probs
        .chunks_exact(PARTS)
        .flat_map(|r| {
            std::iter::once(0.0).chain(r.iter().map(|&p| ((p as f64 + LOGIT_EPS) / LOGIT_EPS).ln()))
        })
        .collect()
}

/// The network's class labels (0 background, 1…20) of pictures.
fn net_labels(parts: &PartsModel, pictures: &[Picture]) -> Result<Vec<Vec<u8>>> {
    let refs: Vec<&Picture> = pictures.iter().collect();
    Ok(parts
        .label_pictures(&refs)?
        .iter()
        .map(|p| p.chunks_exact(PARTS).map(|r| lift::argmax(r).map_or(0, |l| l as u8 + 1)).collect())
        .collect())
}

/// The share of the foreground pixels of `pictures` (of `mesh`) where the hard-rendered
/// arg-max of the template's logits is the network's label.
fn pixel_agreement(parts: &PartsModel, pictures: &[Picture], mesh: &Mesh) -> Result<f64> {
    let labels = net_labels(parts, pictures)?;
    let z: Vec<f32> = parts.vertex_logits.iter().map(|&v| v as f32).collect();
    let (mut same, mut all) = (0usize, 0usize);
    for (p, l) in pictures.iter().zip(&labels) {
        let m = crate::render::raster::interpolate(&p.frags, &mesh.faces, &z, CLASSES);
        for (k, &f) in p.frags.face.iter().enumerate() {
            if f < 0 || l[k] == 0 {
                continue;
            }
            let r = &m[k * CLASSES..(k + 1) * CLASSES];
            let best = (1..CLASSES).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap_or(1);
            all += 1;
            same += (best == l[k] as usize) as usize;
        }
    }
    Ok(same as f64 / all.max(1) as f64)
}

/// Votes part probabilities of `pictures` (with their fragments on `template`'s faces).
fn vote(model: &PartsModel, pictures: &[Picture], template: &Mesh) -> Result<lift::Votes> {
    let refs: Vec<&Picture> = pictures.iter().collect();
    let probs = model.label_pictures(&refs)?;
    let mut votes = lift::Votes::new(template.vertex_count(), PARTS);
    for (pic, p) in pictures.iter().zip(&probs) {
        votes.add(&pic.frags, &template.faces, p);
    }
    Ok(votes)
}

/// Builds a parts model of `model` on `template` (the whole pipeline). `progress` hears
/// the stage, the work done and the work in all.
pub fn build(
    model: &TrainedModel,
    template: &Mesh,
    options: &PartsOptions,
    progress: &mut dyn FnMut(Stage, usize, usize),
) -> Result<PartsModel> {
    let o = options;
    if o.dims == 0 || o.dims > net::hypercolumn_channels(o.width) || o.feet == 0 || o.views == 0 {
        return Err(Error::invalid_argument(format!(
            "parts: {} feature dimensions (at most {}), {} feet, {} views: all must be positive",
            o.dims,
            net::hypercolumn_channels(o.width),
            o.feet,
            o.views
        )));
    }
    if !(o.cluster_coords.is_finite() && o.cluster_coords > 0.0) {
        return Err(Error::invalid_argument(format!(
            "parts: a coordinate share of {} in the clustered features; it must be a finite number > 0",
            o.cluster_coords
        )));
    }
    let mut seconds = HashMap::new();
    let seed = |k: u64| crate::seed::mix(o.seed ^ (k << 40));
    let t = Instant::now();
    let (renders, _) =
        renders::render_feet(model, template, o.feet, o.views, o.size, seed(1), false, &mut |k| {
            progress(Stage::Render, k, o.feet)
        })?;
    seconds.insert("render".to_string(), t.elapsed().as_secs_f64());

    let t = Instant::now();
    let net = FeatureNet::new(o.size, o.width, seed(2))?;
    let (rec, coo) =
        train_network(&net, &renders, &o.train, seed(3), &mut |k, n| progress(Stage::Train, k, n))?;
    seconds.insert("train".to_string(), t.elapsed().as_secs_f64());

    // Hypercolumn rows of sampled foreground pixels.
    let t = Instant::now();
    let mut rng = StdRng::seed_from_u64(seed(4));
    let hc = net::hypercolumn_channels(o.width);
    let s = o.size;
    let take = o.cluster_pictures.min(renders.pictures.len());
    let chosen: Vec<&Picture> =
        (0..take).map(|_| &renders.pictures[rng.random_range(0..renders.pictures.len())]).collect();
    let mut rows = Vec::new();
    for (c, chunk) in chosen.chunks(16).enumerate() {
        let h = net::pixel_rows(&net.hypercolumn(&input_tensor(chunk, s)?)?)?.to_vec2::<f32>()?;
        for (k, pic) in chunk.iter().enumerate() {
            let fg: Vec<usize> = (0..s * s).filter(|&p| pic.mask[p] > 0.5).collect();
            if fg.is_empty() {
                continue;
            }
            for _ in 0..o.pixels_per_picture {
                rows.extend_from_slice(&h[k * s * s + fg[rng.random_range(0..fg.len())]]);
            }
        }
        progress(Stage::Cluster, (c + 1) * 16, take + 16);
    }
    let n = rows.len() / hc;
    if n < 10 * PARTS {
        return Err(Error::invalid_data(format!(
            "only {n} foreground pixels to cluster: the renders show almost no foot"
        ))
        .with_fix(
            "check that the template is in the model's frame (find-render it from the fitting views)",
        ));
    }
    let groups = net::hypercolumn_groups(o.width);
    let mut weights = vec![1.0; groups.len()];
    *weights.last_mut().expect("the coordinates are the last group") = o.cluster_coords;
    let projection = Projection::fit(&rows, hc, &groups, &weights, o.dims);
    let feats = projection.apply(&rows);
    let (centres, inertia) = kmeans::kmeans(&feats, o.dims, PARTS, o.kmeans_iterations, seed(5));
    let labels: Vec<usize> =
        feats.chunks_exact(o.dims).map(|r| kmeans::nearest(r, &centres, o.dims).0).collect();
    progress(Stage::Cluster, take + 16, take + 16);
    seconds.insert("cluster".to_string(), t.elapsed().as_secs_f64());

    let t = Instant::now();
    progress(Stage::Head, 0, 1);
    let (head_weight, head_bias) = train_head(&feats, &labels, o.dims, o.head_steps)?;
    let correct = feats
        .chunks_exact(o.dims)
        .zip(&labels)
        .filter(|(r, &l)| {
            let scores: Vec<f32> = (0..PARTS)
                .map(|c| {
                    head_weight[c * o.dims..(c + 1) * o.dims].iter().zip(*r).map(|(a, b)| a * b).sum::<f32>()
                        + head_bias[c]
                })
                .collect();
            scores.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|m| m.0) == Some(l)
        })
        .count();
    progress(Stage::Head, 1, 1);
    seconds.insert("head".to_string(), t.elapsed().as_secs_f64());

    let t = Instant::now();
    let mut parts = PartsModel {
        info: PartsInfo {
            format: "find-parts".into(),
            version: 1,
            size: o.size,
            width: o.width,
            dims: o.dims,
            classes: CLASSES,
            vertices: template.vertex_count(),
            faces: template.faces.len(),
            topology: topology_hash(template),
            weight_coords: o.train.weight_coords,
            cluster_coords: o.cluster_coords,
            seed: o.seed,
            measures: Measures::default(),
        },
        net,
        projection,
        head_weight,
        head_bias,
        vertex_logits: Vec::new(),
    };
    let steps = 2 + o.check_feet;
    let (mean_views, _) =
        renders::render_feet(model, template, 1, o.lift_views, s, seed(6), true, &mut |_| {})?;
    let votes = vote(&parts, &mean_views.pictures, template)?;
    let neighbours = crate::mesh::vertex_neighbours(template);
    let probs = votes.probabilities(&neighbours, o.smoothing);
    parts.vertex_logits = logits_of(&probs);
    let vlabels = lift::labels_of(&probs, PARTS);
    let agree: Vec<f64> = votes.agreement(&vlabels).into_iter().flatten().collect();
    progress(Stage::Lift, 1, steps);
    // Check feet: their own lifts (cross-foot consistency) and their pictures (how well the
    // template's logits, rendered on them, say what the network says).
    let mut checks = Vec::new();
    let mut cross = Vec::new();
    for k in 0..o.check_feet {
        let (r, m) = renders::render_feet(
            model,
            template,
            1,
            o.lift_views,
            s,
            seed(100 + k as u64),
            false,
            &mut |_| {},
        )?;
        let v = vote(&parts, &r.pictures, template)?;
        let l = lift::labels_of(&v.probabilities(&neighbours, o.smoothing), PARTS);
        let both: Vec<usize> = (0..template.vertex_count()).filter(|&i| v.seen(i) && votes.seen(i)).collect();
        let same = both.iter().filter(|&&i| l[i] == vlabels[i]).count();
        cross.push(same as f64 / both.len().max(1) as f64);
        checks.push((r, m));
        progress(Stage::Lift, 2 + k, steps);
    }
    let agreement_of = |parts: &PartsModel| -> Result<Vec<f64>> {
        checks
            .iter()
            .map(|(r, m)| pixel_agreement(parts, &r.pictures[..r.pictures.len().min(20)], &m[0]))
            .collect()
    };
    let pixel_votes = agreement_of(&parts)?;
    let mut refine_loss = [0.0; 2];
    if o.refine_feet > 0 {
        let (r, meshes) = renders::render_feet(
            model,
            template,
            o.refine_feet,
            o.refine_views,
            s,
            seed(7),
            false,
            &mut |_| {},
        )?;
        let labels = net_labels(&parts, &r.pictures)?;
        let views: Vec<refine::View> = r
            .pictures
            .iter()
            .zip(labels)
            .enumerate()
            .map(|(k, (p, l))| refine::View {
                mesh: &meshes[k / o.refine_views],
                camera: p.camera.clone().expect("rendered"),
                labels: l,
            })
            .collect();
        let (z, first, last) = refine::refine(&parts.vertex_logits, &views, &o.refine, &mut |_, _| {})?;
        parts.vertex_logits = z;
        refine_loss = [first, last];
    }
    let pixel_refined = agreement_of(&parts)?;
    progress(Stage::Lift, steps, steps);
    seconds.insert("lift".to_string(), t.elapsed().as_secs_f64());
    parts.info.measures = Measures {
        reconstruction_mse: rec,
        coordinate_mse: coo,
        inertia_per_pixel: inertia / n as f64,
        head_accuracy: correct as f64 / n as f64,
        lift_agreement: agree.iter().sum::<f64>() / agree.len().max(1) as f64,
        seen_vertices: agree.len(),
        cross_foot_agreement: cross,
        refine_loss,
        pixel_agreement: pixel_refined,
        pixel_agreement_votes: pixel_votes,
        seconds,
    };
    Ok(parts)
}

/// Pictures of a parts model: the mean foot coloured by part from three sides
/// (`parts.png`), and `count` random renders beside their label maps (`labels.png`).
pub fn pictures(
    parts: &PartsModel,
    model: &TrainedModel,
    template: &Mesh,
    count: usize,
    seed: u64,
) -> Result<Vec<NamedPicture>> {
    let mut mean = model.sample(template, &model.mean_codes()?, &crate::model::Placement::Template)?;
    let labels = parts.vertex_labels();
    mean.colors = Some(
        labels
            .iter()
            .map(|&l| {
                let c = part_colour(l);
                glam::Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) / 255.0
            })
            .collect(),
    );
    let sheet = crate::render::preview::views_around(&mean, 256)?;
    let s = parts.info.size;
    let (r, _) = renders::render_feet(model, template, count, 1, s, seed, false, &mut |_| {})?;
    let refs: Vec<&Picture> = r.pictures.iter().collect();
    let probs = parts.label_pictures(&refs)?;
    let mut views = Vec::new();
    for (pic, p) in r.pictures.iter().zip(&probs) {
        let mut px = vec![255u8; 2 * s * s * 3];
        for y in 0..s {
            for x in 0..s {
                let k = y * s + x;
                let o = (y * 2 * s + x) * 3;
                if pic.mask[k] > 0.5 {
                    for c in 0..3 {
                        px[o + c] = (pic.rgb[c * s * s + k].clamp(0.0, 1.0) * 255.0) as u8;
                    }
                    let l = lift::argmax(&p[k * PARTS..(k + 1) * PARTS]).map(|l| l + 1).unwrap_or(0);
                    px[o + s * 3..o + s * 3 + 3].copy_from_slice(&part_colour(l));
                }
            }
        }
        views.push((2 * s, s, px));
    }
    Ok(vec![("parts.png", sheet), ("labels.png", crate::render::png::contact_sheet(&views))])
}

#[cfg(test)]
mod tests;
