//! Ground-truth colours at surface samples, and the masked colour loss.

use super::check_float;
use crate::error::{Error, Result};
use crate::mesh::draw_surface_samples;
use crate::mesh::{Mesh, CAP_ATTRIBUTE};
use candle_core::{DType, Tensor};
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// Samples on a ground-truth surface with their colours.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureSamples {
    /// Sample positions on the ground-truth mesh (its frame, metres).
    pub points: Vec<Vec3>,
    /// RGB colours in `[0, 1]` (0 where the sample is masked for lack of a colour).
    pub colours: Vec<[f32; 3]>,
    /// False for samples that must not count: uncoloured, on a cap face, or (with
    /// [`TextureSampling::mask_white`]) pure white.
    pub mask: Vec<bool>,
}

impl TextureSamples {
    /// The samples as tensors in `dtype` on `device`: points `[n, 3]`, colours `[n, 3]` and
    /// the mask `[n]` as 0/1, ready for the network and [`texture`].
    pub fn tensors(&self, dtype: DType, device: &candle_core::Device) -> Result<(Tensor, Tensor, Tensor)> {
        let points = super::points_tensor(&self.points, dtype, device)?;
        let colours: Vec<Vec3> = self.colours.iter().map(|c| Vec3::from_array(*c)).collect();
        let colours = super::points_tensor(&colours, dtype, device)?;
        let mask: Vec<f32> = self.mask.iter().map(|&m| m as u8 as f32).collect();
        let mask = Tensor::from_slice(&mask, mask.len(), device).and_then(|t| t.to_dtype(dtype))?;
        Ok((points, colours, mask))
    }

    /// `n` of these samples drawn uniformly with replacement: a step's samples from a pool
    /// drawn once (find-train's texture pool, which keeps no texture in memory). Empty when
    /// the pool is.
    pub fn draw(&self, n: usize, rng: &mut rand::rngs::StdRng) -> TextureSamples {
        self.draw_indexed(n, rng).0
    }

    /// [`TextureSamples::draw`] with the pool's index of every sample drawn (the same draws
    /// from the same generator): a frozen network's trunk features of the pool, computed
    /// once, are gathered at them.
    pub fn draw_indexed(&self, n: usize, rng: &mut rand::rngs::StdRng) -> (TextureSamples, Vec<u32>) {
        use rand::Rng;
        let len = self.points.len();
        let mut out = TextureSamples {
            points: Vec::with_capacity(n),
            colours: Vec::with_capacity(n),
            mask: Vec::with_capacity(n),
        };
        let mut drawn = Vec::with_capacity(n);
        if len == 0 {
            return (out, drawn);
        }
        for _ in 0..n {
            let i = rng.random_range(0..len);
            out.points.push(self.points[i]);
            out.colours.push(self.colours[i]);
            out.mask.push(self.mask[i]);
            drawn.push(i as u32);
        }
        (out, drawn)
    }
}

/// Options of [`sample_texture_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TextureSampling {
    /// Mask samples on faces flagged in the mesh's `cap` face attribute (default true).
    pub mask_cap: bool,
    /// The official rule: mask samples whose colour is pure white (every channel ≥ 1),
    /// meant for cap faces whose UV reads white (default false).
    pub mask_white: bool,
}

impl Default for TextureSampling {
    fn default() -> Self {
        TextureSampling { mask_cap: true, mask_white: false }
    }
}

/// [`sample_texture_with`] with the default options (cap faces masked, white kept).
pub fn sample_texture(mesh: &Mesh, n: usize, rng: &mut rand::rngs::StdRng) -> Result<TextureSamples> {
    sample_texture_with(mesh, n, rng, &TextureSampling::default())
}

/// Draws `n` samples uniformly by area on `mesh` (as [`draw_surface_samples`]) and reads
/// their colours: from the texture through the per-corner UVs (barycentric UV, bilinear
/// lookup as `grid_sample(align_corners=True, padding_mode="border")`, `v = 0` the
/// image's bottom row), or else from the vertex colours (barycentric). Without either,
/// every sample is masked.
///
/// Fails for an empty or zero-area mesh, a texture without UVs, or UVs / colours / cap mask
/// of the wrong length.
pub fn sample_texture_with(
    mesh: &Mesh,
    n: usize,
    rng: &mut rand::rngs::StdRng,
    options: &TextureSampling,
) -> Result<TextureSamples> {
    let faces = mesh.face_count();
    if let Some(tex) = &mesh.texture {
        let Some(uvs) = &mesh.uvs else {
            return Err(Error::invalid_data(format!(
                "the mesh has a texture ({}) but no texture coordinates",
                tex.path.display()
            ))
            .with_fix("give the mesh per-corner UVs (OBJ vt) or drop the texture"));
        };
        if uvs.faces.len() != faces {
            return Err(Error::invalid_data(format!(
                "the mesh has UV indices for {} faces but {faces} faces",
                uvs.faces.len()
            ))
            .with_fix("re-export the mesh with one UV triple per face"));
        }
        if let Some((f, &i)) = uvs
            .faces
            .iter()
            .enumerate()
            .find_map(|(f, t)| t.iter().find(|&&i| i as usize >= uvs.coords.len()).map(|i| (f, i)))
        {
            return Err(Error::invalid_data(format!(
                "UV index {i} is out of range (the mesh has {} UVs)",
                uvs.coords.len()
            ))
            .at(format!("face {f}")));
        }
        if tex.image.width() == 0 || tex.image.height() == 0 {
            return Err(Error::invalid_data(format!("the texture {} is empty", tex.path.display())));
        }
    }
    if let Some(c) = &mesh.colors {
        if c.len() != mesh.vertex_count() {
            return Err(Error::invalid_data(format!(
                "the mesh has {} vertex colours for {} vertices",
                c.len(),
                mesh.vertex_count()
            )));
        }
    }
    let cap = if options.mask_cap { mesh.face_mask(CAP_ATTRIBUTE) } else { None };
    if let Some(c) = &cap {
        if c.len() != faces {
            return Err(Error::invalid_data(format!(
                "the cap mask has {} entries for {faces} faces",
                c.len()
            )));
        }
    }
    let s = draw_surface_samples(&mesh.positions, &mesh.faces, None, n, rng)?;
    let points = s.positions(&mesh.positions, &mesh.faces);
    let mut colours = Vec::with_capacity(n);
    let mut mask = Vec::with_capacity(n);
    for (&f, w) in s.face.iter().zip(&s.bary) {
        let f = f as usize;
        let w = Vec3::from_array(*w);
        let colour = match (&mesh.texture, &mesh.uvs, &mesh.colors) {
            (Some(tex), Some(uvs), _) => {
                let [a, b, c] = uvs.faces[f];
                let uv = uvs.coords[a as usize] * w.x
                    + uvs.coords[b as usize] * w.y
                    + uvs.coords[c as usize] * w.z;
                Some(bilinear(&tex.image, uv))
            }
            (None, _, Some(cols)) => {
                let [a, b, c] = mesh.faces[f];
                Some(cols[a as usize] * w.x + cols[b as usize] * w.y + cols[c as usize] * w.z)
            }
            _ => None,
        };
        let keep = colour.is_some()
            && !cap.as_ref().is_some_and(|c| c[f])
            && !(options.mask_white && colour.is_some_and(|c| c.min_element() >= 1.0));
        colours.push(colour.unwrap_or(Vec3::ZERO).to_array());
        mask.push(keep);
    }
    Ok(TextureSamples { points, colours, mask })
}

/// The colour of `image` at `uv`, as PyTorch's `grid_sample` on the vertically flipped
/// image with `align_corners=True` and border padding: `x = u·(W−1)` from the left,
/// `y = (1−v)·(H−1)` from the top, clamped to the image, bilinear between the four pixels.
pub fn bilinear(image: &image::RgbImage, uv: Vec2) -> Vec3 {
    let (w, h) = (image.width(), image.height());
    let x = (uv.x * (w - 1) as f32).clamp(0.0, (w - 1) as f32);
    let y = ((1.0 - uv.y) * (h - 1) as f32).clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x.floor() as u32, y.floor() as u32);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let px = |x: u32, y: u32| {
        let p = image.get_pixel(x, y).0;
        Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / 255.0
    };
    let top = px(x0, y0) * (1.0 - fx) + px(x1, y0) * fx;
    let bottom = px(x0, y1) * (1.0 - fx) + px(x1, y1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// How [`texture_with`] averages the masked squared errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TextureReduction {
    /// Mean over the unmasked samples' 3 channels (the default: the loss does not shrink
    /// as more samples are masked).
    #[default]
    Masked,
    /// Mean over all N×3 elements, masked ones counted as 0 (the official code).
    All,
}

/// [`texture_with`] with [`TextureReduction::Masked`].
pub fn texture(pred: &Tensor, target: &Tensor, mask: &Tensor) -> Result<Tensor> {
    texture_with(pred, target, mask, TextureReduction::Masked)
}

/// Masked mean squared colour error between `pred` and `target` `[N, 3]` with `mask` `[N]`
/// (1 = counts, 0 = masked; any float or integer dtype). Returns a scalar in the colour
/// unit squared; 0 (with a graph to `pred`) when every sample is masked.
pub fn texture_with(
    pred: &Tensor,
    target: &Tensor,
    mask: &Tensor,
    reduction: TextureReduction,
) -> Result<Tensor> {
    check_float(pred, "the predicted colours")?;
    let shape = pred.dims().to_vec();
    let n = match shape.as_slice() {
        [n, 3] => *n,
        d => {
            return Err(Error::invalid_argument(format!(
                "the predicted colours have shape {d:?}, not [n, 3]"
            )))
        }
    };
    if target.dims() != shape.as_slice() {
        return Err(Error::invalid_argument(format!(
            "the predicted colours have shape {shape:?} but the target colours {:?}",
            target.dims()
        ))
        .with_fix("pass one target colour per predicted colour"));
    }
    if mask.dims() != [n] {
        return Err(Error::invalid_argument(format!(
            "the colour mask has shape {:?}, not [{n}]",
            mask.dims()
        ))
        .with_fix("pass one 0/1 mask entry per sample"));
    }
    if n == 0 {
        return Err(Error::invalid_argument("no colour samples").with_fix("sample at least one colour"));
    }
    (|| {
        let target = target.to_dtype(pred.dtype())?;
        let m = mask.to_dtype(pred.dtype())?;
        let se = (pred - target)?.sqr()?.broadcast_mul(&m.unsqueeze(1)?)?.sum_all()?;
        let count = match reduction {
            TextureReduction::All => (3 * n) as f64,
            TextureReduction::Masked => 3.0 * m.to_dtype(DType::F64)?.sum_all()?.to_scalar::<f64>()?,
        };
        se.affine(1.0 / count.max(1.0), 0.0)
    })()
    .map_err(Error::from)
}
