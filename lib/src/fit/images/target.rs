//! The target of an image fit: the masks (and images, part labels) per camera.

use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::error::{Error, Result};
use crate::render::raster::rasterize;
use crate::render::Camera;

/// A foreground mask: 1 foreground, 0 background, row-major from the top left.
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Per pixel 0 or 1 as read; the foreground fraction of a block when
    /// [downsampled](Mask::downsampled).
    pub values: Vec<f64>,
}

impl Mask {
    /// Reads a PNG (or any image the `image` crate reads): foreground where the alpha is
    /// above 127 when the image has an alpha channel, else where the grey value is.
    pub fn read(path: &Path) -> Result<Mask> {
        let img = image::open(path).map_err(|e| {
            Error::parse(format!("cannot read the mask image: {e}"))
                .with_path(path)
                .with_fix("give an 8-bit grey or RGBA PNG, foreground > 127 (what find-render --mode silhouette writes)")
        })?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        let values = if img.color().has_alpha() {
            img.to_rgba8().pixels().map(|p| (p.0[3] > 127) as u8 as f64).collect()
        } else {
            img.to_luma8().pixels().map(|p| (p.0[0] > 127) as u8 as f64).collect()
        };
        Ok(Mask { width: w, height: h, values })
    }

    /// The hard silhouette of `positions`/`faces` seen by `camera` (a target with known
    /// truth, for tests and benchmarks).
    pub fn rendered(positions: &[Vec3], faces: &[[u32; 3]], camera: &Camera) -> Result<Mask> {
        let f = rasterize(positions, faces, camera, None)?;
        Ok(Mask {
            width: f.width,
            height: f.height,
            values: f.silhouette().iter().map(|&v| v as f64).collect(),
        })
    }

    /// The mask at `1/factor` the resolution, the pixels of each `f × f` block averaged
    /// (the fraction of the block that is foreground; the remainder past the last whole
    /// block cropped, as [`Camera::downsampled`] does).
    pub fn downsampled(&self, factor: usize) -> Mask {
        let (width, height, values) = block_means(&self.values, self.width, self.height, 1, factor);
        Mask { width, height, values }
    }

    /// Foreground pixels.
    pub fn foreground(&self) -> usize {
        self.values.iter().filter(|&&v| v > 0.5).count()
    }
}

/// `values` (`height × width × channels`, row-major) at `1/factor` the resolution: the mean
/// of each `f × f` block, the remainder past the last whole block cropped.
fn block_means(
    values: &[f64],
    width: usize,
    height: usize,
    channels: usize,
    factor: usize,
) -> (usize, usize, Vec<f64>) {
    let f = factor.max(1);
    let (w, h) = ((width / f).max(1), (height / f).max(1));
    let (fw, fh) = (f.min(width), f.min(height));
    let mut out = vec![0.0; w * h * channels];
    for j in 0..h * fh {
        for i in 0..w * fw {
            let (src, dst) = ((j * width + i) * channels, ((j / fh) * w + i / fw) * channels);
            for c in 0..channels {
                out[dst + c] += values[src + c];
            }
        }
    }
    let k = 1.0 / (fw * fh) as f64;
    out.iter_mut().for_each(|v| *v *= k);
    (w, h, out)
}

/// What an image fit is fitted to: cameras and one mask per camera.
#[derive(Debug, Clone)]
pub struct ImageTarget {
    /// The cameras (find-render's camera JSON).
    pub cameras: Vec<Camera>,
    /// One mask per camera, the same size.
    pub masks: Vec<Mask>,
    /// The mask files (for messages).
    pub mask_files: Vec<PathBuf>,
    /// Optional RGB images, one per camera: H×W×3 values in [0, 1], row-major.
    pub images: Option<Vec<Vec<f64>>>,
    /// Optional part labels of the images and the parts' vertex logits (the part loss).
    pub parts: Option<TargetParts>,
}

/// What the part loss needs: per view, the class of each pixel (0 background, 1…20 parts)
/// from the parts model's network on the target image, and optionally its probabilities;
/// per template vertex, the parts model's logits (V × [`crate::parts::CLASSES`]).
#[derive(Debug, Clone)]
pub struct TargetParts {
    /// Per view, H×W labels.
    pub labels: Vec<Vec<u8>>,
    /// Per view, H×W×[`crate::parts::PARTS`] probabilities: when present the loss's
    /// targets ([`crate::parts::refine::PartTargets::Soft`]); else the labels are.
    pub soft: Option<Vec<Vec<f32>>>,
    /// Per vertex logits, row-major.
    pub vertex_logits: Vec<f64>,
}

impl ImageTarget {
    /// Reads `cameras` (a JSON list) and `DIR/000.png, 001.png, …`, one per camera, and
    /// checks them ([`ImageTarget::check`]).
    pub fn read(cameras: &Path, masks: &Path) -> Result<ImageTarget> {
        let cams = crate::render::camera::read_cameras(cameras)?;
        if !masks.is_dir() {
            return Err(Error::invalid_argument("the mask folder does not exist").with_path(masks).with_fix(
                "give the folder find-render --mode silhouette -o DIR wrote (000.png, 001.png, …)",
            ));
        }
        let pngs = std::fs::read_dir(masks)
            .map_err(|e| Error::io(e).with_path(masks))?
            .filter_map(|e| e.ok())
            .filter(|e| e.path().extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
            .count();
        let files: Vec<PathBuf> = (0..cams.len()).map(|i| masks.join(format!("{i:03}.png"))).collect();
        if let Some(missing) = files.iter().find(|f| !f.is_file()) {
            return Err(Error::invalid_argument(format!(
                "{} cameras need {} masks named 000.png…{:03}.png; {} is missing",
                cams.len(),
                cams.len(),
                cams.len().saturating_sub(1),
                missing.display()
            ))
            .with_path(masks)
            .with_fix("give one mask per camera, in the cameras' order"));
        }
        if pngs != cams.len() {
            return Err(Error::invalid_argument(format!(
                "the folder holds {pngs} PNG files for {} cameras",
                cams.len()
            ))
            .with_path(masks)
            .with_fix("give exactly one mask per camera, named 000.png, 001.png, …"));
        }
        let masks = files.iter().map(|f| Mask::read(f)).collect::<Result<Vec<_>>>()?;
        let target = ImageTarget { cameras: cams, masks, mask_files: files, images: None, parts: None };
        target.check()?;
        Ok(target)
    }

    /// Reads `DIR/000.png, 001.png, …` as the target's RGB images (one per camera, each its
    /// camera's size) for the RGB loss.
    pub fn read_images(&mut self, dir: &Path) -> Result<()> {
        let mut images = Vec::with_capacity(self.cameras.len());
        for (i, c) in self.cameras.iter().enumerate() {
            let path = dir.join(format!("{i:03}.png"));
            let (w, h, rgb) = crate::render::png::read_rgb(&path)?;
            if (w, h) != (c.width as usize, c.height as usize) {
                return Err(Error::invalid_argument(format!(
                    "the image is {w}×{h} but camera {i} is {}×{}",
                    c.width, c.height
                ))
                .with_path(&path));
            }
            images.push(rgb);
        }
        self.images = Some(images);
        Ok(())
    }

    /// Labels the target's RGB images by `parts` (the part loss's targets: the arg-max
    /// labels, or with `soft` the network's probabilities); fails without images.
    pub fn label_parts(&mut self, parts: &crate::parts::PartsModel, soft: bool) -> Result<()> {
        let Some(images) = &self.images else {
            return Err(Error::invalid_argument("the part loss needs the target's RGB images")
                .with_fix("give --images DIR (one RGB PNG per camera) with --parts"));
        };
        let (labels, probs): (Vec<_>, Vec<_>) = images
            .iter()
            .zip(&self.masks)
            .map(|(img, m)| parts.image_targets(img, &m.values, m.width, m.height, soft))
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .unzip();
        let soft = if soft { probs.into_iter().collect::<Option<Vec<_>>>() } else { None };
        self.parts = Some(TargetParts { labels, soft, vertex_logits: parts.vertex_logits.clone() });
        Ok(())
    }

    /// The target at `1/factor` the resolution (cameras, masks and images; the part labels,
    /// which do not average, are left out): a coarse level of a coarse-to-fine fit.
    pub fn downsampled(&self, factor: usize) -> ImageTarget {
        let f = factor.max(1);
        ImageTarget {
            cameras: self.cameras.iter().map(|c| c.downsampled(f as u32)).collect(),
            masks: self.masks.iter().map(|m| m.downsampled(f)).collect(),
            mask_files: self.mask_files.clone(),
            images: self.images.as_ref().map(|imgs| {
                imgs.iter()
                    .zip(&self.masks)
                    .map(|(img, m)| block_means(img, m.width, m.height, 3, f).2)
                    .collect()
            }),
            parts: None,
        }
    }

    /// Fails unless there is one mask per camera, each of its camera's size, neither empty
    /// nor all foreground, and every camera finite.
    pub fn check(&self) -> Result<()> {
        if self.cameras.is_empty() {
            return Err(Error::invalid_argument("no cameras to fit to"));
        }
        if self.masks.len() != self.cameras.len() {
            return Err(Error::invalid_argument(format!(
                "{} masks for {} cameras",
                self.masks.len(),
                self.cameras.len()
            )));
        }
        for (i, (c, m)) in self.cameras.iter().zip(&self.masks).enumerate() {
            let file = self.mask_files.get(i).cloned().unwrap_or_else(|| PathBuf::from(format!("mask {i}")));
            c.view().map_err(|e| e.at(format!("camera {i}")))?;
            if (m.width, m.height) != (c.width as usize, c.height as usize) {
                return Err(Error::invalid_argument(format!(
                    "the mask is {}×{} but camera {i} is {}×{}",
                    m.width, m.height, c.width, c.height
                ))
                .with_path(&file)
                .with_fix("render or resize the masks to their cameras' size"));
            }
            let fg = m.foreground();
            if fg == 0 {
                return Err(Error::invalid_argument(format!(
                    "the mask is empty: camera {i} sees no foreground"
                ))
                .with_path(&file)
                .with_fix("leave out views without the foot, or check the threshold (foreground > 127)"));
            }
            if fg == m.values.len() {
                return Err(Error::invalid_argument(
                    "the mask is all foreground: the foot fills the whole view",
                )
                .with_path(&file)
                .with_fix("give a view with background around the foot"));
            }
        }
        Ok(())
    }
}
