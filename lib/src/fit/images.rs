//! Fitting to multi-view silhouettes (paper §3.3, §4.2): the shape, pose and texture codes
//! and the 9-DoF registration, with the network frozen, so that the model's soft
//! silhouette (cap faces left out) matches a foreground mask in every camera.
//!
//! The loss is `w_sil · mean over views of mean over pixels (A − M)²` (FIND: weight 5,
//! SoftRas silhouettes at σ = 1e-4) plus `w_prior · Σ_kinds mean_k c_k²`, where `c_k` is a
//! code's coordinate along the k-th principal direction of the model's code distribution
//! (`latents.json`) in units of its σ: two views cannot then drive the codes to absurd
//! feet.
//!
//! Gradients: the soft rasterizer's analytic vertex gradients `G = ∂L/∂X`
//! ([`SoftRasterizer::backward`]) go through the registration by hand (`X = M (s ⊙ P) + t`,
//! [`Params::linear_derivatives`]) and into the network through the surrogate
//! `Σ D · (∂L/∂P)`, whose candle gradient with respect to the codes is `∂L/∂z`. The trunk
//! does not see the codes, so its features for the template are computed once per fit
//! ([`Network::heads`]), and the backward pass runs through the heads only — never into
//! the weights. Verified against finite differences end to end (codes and registration →
//! loss) on an f64 network (tests below).
//!
//! Frames: the registration maps the template file's coordinates, displaced by the
//! network, into the cameras' frame: `X = M (s ⊙ (T + D)) + t` in the row-vector
//! convention of `find-register` (the identity leaves the model in the template's frame);
//! a right foot is mirrored in y after it.
//!
//! The start ([`Start::Search`], [`super::start`]): every orientation on a 30° grid, the
//! mean foot put on the masks' centre, scaled to their area and shifted onto their
//! centroids, scored by the hard-silhouette IoU; the best distinct few aligned further. A
//! registration-only stage runs from each of them, the lowest loss goes on, then
//! everything together.

use std::path::{Path, PathBuf};

use candle_core::{DType, Tensor, Var};
use glam::{DVec3, Vec3};

use super::MeshFile;
use crate::error::{Error, Result};
use crate::mesh::{Mesh, CAP_ATTRIBUTE};
use crate::model::Network;
use crate::register::{Adam, Convention, Params};
use crate::render::raster::rasterize;
use crate::render::{BlendOptions, Camera, Light, SoftOptions, SoftRasterizer};
use crate::train::latents::KindPrior;
use crate::train::{CodeSet, TrainedModel};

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

/// Where the registration starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// Searched from the masks (the foot may be anywhere in the cameras' view).
    Search,
    /// From these parameters (e.g. the identity when the cameras are in the template's frame).
    Given(Params),
}

/// How to fit to images.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageFitOptions {
    /// Registration-only steps first (codes at their means).
    pub register_steps: usize,
    /// Steps over codes and registration together.
    pub steps: usize,
    /// Adam's rate for the codes.
    pub lr_codes: f64,
    /// Adam's rate for the registration (radians, scale units and metres alike).
    pub lr_registration: f64,
    /// The soft silhouette's σ at the first step (NDC²; FIND 1e-4 throughout).
    pub sigma: f64,
    /// σ at the last step: σ falls geometrically from [`ImageFitOptions::sigma`] to this
    /// (coarse to fine: a wide basin first, then a silhouette that is not dilated — at
    /// σ = 1e-4 the true foot's own soft silhouette has IoU 0.91 with its mask at 128²,
    /// and the MSE optimum is a shrunken foot).
    pub sigma_end: f64,
    /// Weight of the silhouette MSE (FIND 5).
    pub weight_silhouette: f64,
    /// Faces whose coverage `D` of a pixel is below this are left out of it (PyTorch3D's
    /// and FIND's 1e-4; the blur radius is `ln(1/cut − 1)·σ`). A cut-off is a small jump in
    /// the part loss (its mask factor and the blend's normalisation see the face arrive).
    pub blur_cutoff: f64,
    /// Weight of the RGB loss (used when the target has images).
    pub weight_rgb: f64,
    /// Weight of the part loss (used when the target has part labels; FIND 1).
    pub weight_parts: f64,
    /// Weight of the perceptual term (used with [`Problem::with_perceptual`]).
    pub weight_perceptual: f64,
    /// Whether the part loss's mask factor `A` passes gradients to the silhouette (FIND:
    /// yes — high-CE pixels then pull the silhouette in); without, `A` only weighs pixels.
    pub parts_mask_gradient: bool,
    /// The light the target images were lit by (find-render's Lambertian model: the
    /// network's colours times `ambient + diffuse·|n·l|`, per vertex).
    pub light: Light,
    /// The soft colour blend's depth temperature and range.
    pub blend: BlendOptions,
    /// Weight of the code prior.
    pub weight_prior: f64,
    /// Weight of the scale's anisotropy `Σ (ln s_i − mean ln s)²` (in the prior term).
    pub weight_anisotropy: f64,
    /// Keep the registration at its start.
    pub fix_registration: bool,
    /// Keep the scale at its start.
    pub fix_scale: bool,
    /// The registration's start.
    pub start: Start,
    /// With [`Start::Search`]: how many distinct orientations (40° apart) each run the
    /// first [`PROBE_STEPS`] registration steps; the one with the lowest loss goes on (two
    /// silhouettes often fit a flipped foot nearly as well at the start).
    pub starts: usize,
    /// The foot is a right foot: the left-foot model is mirrored in y into the cameras' frame.
    pub right: bool,
    /// Coarse to fine in image size: the start search and the first
    /// [`ImageFitOptions::coarse_until`] of the steps run on the target at `1/coarse` the
    /// resolution ([`ImageTarget::downsampled`]); 1: every step at the target's size.
    pub coarse: usize,
    /// The fraction of the steps (registration and codes together) at the coarse level.
    /// The part and perceptual terms need labels and features at the target's own size:
    /// they join at the fine level.
    pub coarse_until: f64,
}

impl Default for ImageFitOptions {
    fn default() -> Self {
        ImageFitOptions {
            register_steps: 100,
            steps: 300,
            lr_codes: 0.01,
            lr_registration: 0.001,
            sigma: 1e-4,
            sigma_end: 1e-6,
            weight_silhouette: 5.0,
            blur_cutoff: 1e-4,
            weight_rgb: 1.0,
            weight_parts: 1.0,
            parts_mask_gradient: true,
            weight_perceptual: 1.0,
            light: Light::default(),
            blend: BlendOptions::default(),
            weight_prior: 1e-2,
            weight_anisotropy: 1.0,
            fix_registration: false,
            fix_scale: false,
            start: Start::Search,
            starts: 4,
            right: false,
            coarse: 1,
            coarse_until: 0.5,
        }
    }
}

/// The loss terms at one point.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Terms {
    /// `w_sil · mean (A − M)²`.
    pub silhouette: f64,
    /// `w_rgb · mean over views of the masked mean squared colour error` (0 without images).
    pub rgb: f64,
    /// `w_parts · mean over views and pixels of A · CE(parts)` (0 without parts).
    pub parts: f64,
    /// `w_perc · mean over views of the mean squared feature distance over the target's
    /// foreground` (0 without the perceptual term).
    pub perceptual: f64,
    /// `w_prior · Σ mean c²` plus the scale's anisotropy term.
    pub prior: f64,
    /// Their sum.
    pub total: f64,
    /// Mean over views of FIND's soft IoU `Σ A·M / Σ max(A, M)`.
    pub soft_iou: f64,
}

/// One optimiser step of an image fit.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ImageLogRow {
    /// Step number, from 1, over both stages.
    pub step: usize,
    /// 1 registration only, 2 everything.
    pub stage: u8,
    /// The terms before the step.
    #[serde(flatten)]
    pub terms: Terms,
}

/// What a fit reports as it goes.
#[derive(Debug, Clone)]
pub enum FitEvent {
    /// The start search scored this many orientations.
    Searched(usize),
    /// A start was chosen after the registration stage: its IoU at the start, and among
    /// how many starts.
    Started(f64, usize),
    /// A step finished: the row, the steps in all (every start's registration stage
    /// counted) and the steps done.
    Step(ImageLogRow, usize, usize),
}

/// Registration steps each start runs before the best goes on.
pub const PROBE_STEPS: usize = 40;

/// One start of the registration stage.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StartScore {
    /// Its mean hard IoU before the stage.
    pub iou: f64,
    /// The loss after the probe steps.
    pub loss: f64,
    /// Its parameters.
    #[serde(serialize_with = "params_array")]
    pub params: Params,
}

fn params_array<S: serde::Serializer>(p: &Params, s: S) -> std::result::Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&p.to_f32_array(), s)
}

/// A start after its probe steps: its loss, where it got to, its optimiser and log.
struct Probed {
    loss: f64,
    theta: Vec<f64>,
    adam: Adam,
    log: Vec<ImageLogRow>,
    index: usize,
}

fn check_gradient(e: &Evaluation, step: usize) -> Result<()> {
    if e.grad.iter().any(|g| !g.is_finite()) {
        return Err(Error::invalid_data(format!("the gradient is not finite at step {}", step + 1))
            .with_fix("check the cameras and masks; try a larger --sigma"));
    }
    Ok(())
}

/// Per-view agreement of the fitted silhouette and the mask.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ViewScore {
    /// Hard IoU: the rasterized silhouette (cap left out) against the mask.
    pub iou: f64,
    /// FIND's soft IoU at the fit's σ.
    pub soft_iou: f64,
}

/// A finished image fit.
#[derive(Debug, Clone)]
pub struct ImageFit {
    /// The model's mesh at the fitted codes, with its colours, in the cameras' frame.
    pub mesh: Mesh,
    /// The fitted codes.
    pub codes: CodeSet,
    /// The registration (row-vector convention) from the template's frame.
    pub registration: Params,
    /// The registration the fit started from (the chosen start).
    pub start: Params,
    /// Every start tried: its IoU and its loss after the probe steps.
    pub starts: Vec<StartScore>,
    /// Which of them went on.
    pub chosen: usize,
    /// The terms at the start (after the start was chosen) and at the end.
    pub first: Terms,
    /// The terms at the end.
    pub last: Terms,
    /// Per view at the end.
    pub views: Vec<ViewScore>,
    /// Every step.
    pub log: Vec<ImageLogRow>,
    /// The hard silhouettes of the fitted mesh, one per view (0/1, row-major).
    pub silhouettes: Vec<Vec<f32>>,
}

/// The perceptual term (the stand-in for FIND's VGG term, Table 2's "Sil + VGG"): the
/// parts network's projected features of the rendered image against those of the target
/// image, squared distance averaged over the target's foreground at the network's size.
/// The rendered image (the soft colour blend) and its soft silhouette are box-filtered to
/// the network's size; the gradient comes back through candle's autodiff of the network
/// and the filter's adjoint into the colour map and the silhouette.
pub struct Perceptual<'a> {
    model: &'a crate::parts::PartsModel,
    footprints: Vec<Vec<Vec<usize>>>,
    targets: Vec<Tensor>,
    fg: Vec<Tensor>,
    counts: Vec<f64>,
}

impl Perceptual<'_> {
    /// Adds the term of view `v` (`map` its W×H×3 soft colours, `transmittance` its soft
    /// silhouette's) times `weight`; with `grad`, adds into the map's and the alpha's
    /// gradients.
    #[allow(clippy::too_many_arguments)]
    fn term(
        &self,
        v: usize,
        map: &[f64],
        transmittance: &[f64],
        weight: f64,
        grad_map: &mut [f64],
        grad_alpha: &mut [f64],
        grad: bool,
    ) -> Result<f64> {
        let fp = &self.footprints[v];
        let alpha: Vec<f64> = transmittance.iter().map(|t| 1.0 - t).collect();
        let rgb_s = crate::parts::resample_with(fp, map, 3);
        let a_s = crate::parts::resample_with(fp, &alpha, 1);
        let x = Var::from_tensor(&self.model.input_of(&rgb_s, &a_s)?)?;
        let f = self.model.features_of(x.as_tensor())?;
        let dims = f.dims()[1] as f64;
        let d = (f - &self.targets[v])?.sqr()?.broadcast_mul(&self.fg[v])?;
        let l = (d.sum_all()? * (weight / (self.counts[v] * dims)))?;
        let value = l.to_scalar::<f32>()? as f64;
        if grad {
            let g = l.backward()?;
            let Some(gx) = g.get(x.as_tensor()) else { return Ok(value) };
            let gx = gx.flatten_all()?.to_vec1::<f32>()?;
            let n = a_s.len();
            let mut g_rgb = vec![0.0; n * 3];
            let mut g_a = vec![0.0; n];
            for k in 0..n {
                g_a[k] = gx[3 * n + k] as f64;
                for c in 0..3 {
                    let gi = gx[c * n + k] as f64;
                    g_rgb[3 * k + c] = gi * a_s[k];
                    g_a[k] += gi * rgb_s[3 * k + c];
                }
            }
            for (a, b) in grad_map.iter_mut().zip(crate::parts::resample_adjoint(fp, &g_rgb, alpha.len(), 3))
            {
                *a += b;
            }
            // ∂/∂A = −∂/∂T is what grad_alpha holds (∂L/∂A).
            for (a, b) in grad_alpha.iter_mut().zip(crate::parts::resample_adjoint(fp, &g_a, alpha.len(), 1))
            {
                *a += b;
            }
        }
        Ok(value)
    }
}

/// The image terms of one evaluation and their gradients ([`Problem::image_terms`]).
struct ImageTerms {
    silhouette: f64,
    rgb: f64,
    parts: f64,
    perceptual: f64,
    ious: Vec<f64>,
    g_world: Vec<DVec3>,
    g_albedo: Vec<f64>,
}

/// The fitting problem: everything fixed during a fit, and the loss with its gradient at
/// any parameter vector `θ = [shape | pose | texture | t, r, s]`.
pub struct Problem<'a> {
    network: &'a Network,
    features: Tensor,
    template: Vec<DVec3>,
    faces: Vec<[u32; 3]>,
    skip: Option<Vec<bool>>,
    cameras: &'a [Camera],
    masks: &'a [Mask],
    sizes: [usize; 3],
    priors: [Option<KindPrior>; 3],
    sigma: f64,
    blur_cutoff: f64,
    weight_silhouette: f64,
    weight_prior: f64,
    weight_anisotropy: f64,
    images: Option<&'a [Vec<f64>]>,
    weight_rgb: f64,
    parts: Option<&'a TargetParts>,
    weight_parts: f64,
    perceptual: Option<Perceptual<'a>>,
    weight_perceptual: f64,
    parts_mask_gradient: bool,
    light: Light,
    blend: BlendOptions,
    mirror: bool,
}

/// The loss, its terms and gradient at one `θ`.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The terms.
    pub terms: Terms,
    /// `∂L/∂θ` (empty unless asked for).
    pub grad: Vec<f64>,
    /// Per view soft IoU.
    pub soft_iou: Vec<f64>,
}

impl<'a> Problem<'a> {
    /// Sets up the fit of `network` (reading template points minus `input_offset`) on
    /// `template` to `cameras`/`masks`. `latents` gives the prior (none: no prior).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        network: &'a Network,
        template: &Mesh,
        input_offset: Vec3,
        cameras: &'a [Camera],
        masks: &'a [Mask],
        latents: Option<&crate::train::latents::Latents>,
        options: &ImageFitOptions,
    ) -> Result<Problem<'a>> {
        let c = network.config();
        let dtype = network.dtype();
        let flat: Vec<f64> =
            template.positions.iter().flat_map(|p| (*p - input_offset).as_dvec3().to_array()).collect();
        let points = Tensor::from_vec(flat, (template.positions.len(), 3), &candle_core::Device::Cpu)?
            .to_dtype(dtype)?;
        let features = network.feature(&points)?.detach();
        let priors = match latents {
            Some(l) => [
                Some(KindPrior::of(&l.shape)),
                l.pose.as_ref().map(KindPrior::of),
                Some(KindPrior::of(&l.tex)),
            ],
            None => [None, None, None],
        };
        Ok(Problem {
            network,
            features,
            template: template.positions.iter().map(|p| p.as_dvec3()).collect(),
            faces: template.faces.clone(),
            skip: template.face_mask(CAP_ATTRIBUTE),
            cameras,
            masks,
            sizes: [c.shape_code, c.pose_code, c.texture_code],
            priors,
            sigma: options.sigma,
            blur_cutoff: options.blur_cutoff,
            weight_silhouette: options.weight_silhouette,
            weight_prior: options.weight_prior,
            weight_anisotropy: options.weight_anisotropy,
            images: None,
            weight_rgb: options.weight_rgb,
            parts: None,
            weight_parts: options.weight_parts,
            perceptual: None,
            weight_perceptual: options.weight_perceptual,
            parts_mask_gradient: options.parts_mask_gradient,
            light: options.light,
            blend: options.blend,
            mirror: options.right,
        })
    }

    /// Adds RGB images (one per camera, H×W×3 in [0, 1]) to fit, through the soft colour
    /// blend of the network's shaded colours.
    pub fn with_images(mut self, images: &'a [Vec<f64>]) -> Self {
        self.images = Some(images);
        self
    }

    /// Adds the part loss (FIND's cluster loss): the parts' vertex logits rendered through
    /// the soft blend (channel 0, the background, held at 0 as FIND forces it inside the
    /// silhouette), cross-entropy against the target's labels per pixel, times the soft
    /// silhouette, averaged over pixels and views. Fails unless there are labels for every
    /// view, of its size, and logits for every template vertex.
    pub fn with_parts(mut self, parts: &'a TargetParts) -> Result<Self> {
        let c = crate::parts::CLASSES;
        if parts.vertex_logits.len() != self.template.len() * c {
            return Err(Error::invalid_argument(format!(
                "{} vertex logits for {} template vertices of {c} classes",
                parts.vertex_logits.len(),
                self.template.len()
            )));
        }
        if parts.labels.len() != self.masks.len()
            || parts.labels.iter().zip(self.masks).any(|(l, m)| l.len() != m.values.len())
        {
            return Err(Error::invalid_argument("part labels are needed for every view, one per pixel"));
        }
        if let Some(q) = &parts.soft {
            let n = crate::parts::PARTS;
            if q.len() != self.masks.len()
                || q.iter().zip(self.masks).any(|(q, m)| q.len() != m.values.len() * n)
            {
                return Err(Error::invalid_argument(format!(
                    "part probabilities are needed for every view, {n} per pixel"
                )));
            }
        }
        self.parts = Some(parts);
        Ok(self)
    }

    /// Adds the perceptual term through `model`'s network (needs the RGB images of
    /// [`Problem::with_images`]).
    pub fn with_perceptual(mut self, model: &'a crate::parts::PartsModel) -> Result<Self> {
        let Some(images) = self.images else {
            return Err(Error::invalid_argument("the perceptual term needs the target's RGB images")
                .with_fix("give --images DIR with --perceptual"));
        };
        let s = model.info.size;
        let mut p = Perceptual {
            model,
            footprints: Vec::new(),
            targets: Vec::new(),
            fg: Vec::new(),
            counts: Vec::new(),
        };
        for (img, m) in images.iter().zip(self.masks) {
            let fp = crate::parts::footprints(m.width, m.height, s);
            let rgb = crate::parts::resample_with(&fp, img, 3);
            let mask: Vec<f64> = crate::parts::resample_with(&fp, &m.values, 1)
                .iter()
                .map(|&v| (v > 0.5) as u8 as f64)
                .collect();
            p.targets.push(model.features_of(&model.input_of(&rgb, &mask)?)?.detach());
            p.counts.push(mask.iter().sum::<f64>().max(1.0));
            let fg: Vec<f32> = mask.iter().map(|&v| v as f32).collect();
            p.fg.push(Tensor::from_vec(fg, (s * s, 1), &candle_core::Device::Cpu)?);
            p.footprints.push(fp);
        }
        self.perceptual = Some(p);
        Ok(self)
    }

    /// Sets σ of the soft silhouette.
    pub fn set_sigma(&mut self, sigma: f64) {
        self.sigma = sigma;
    }

    /// Length of `θ`.
    pub fn len(&self) -> usize {
        self.codes_len() + 9
    }

    /// Whether `θ` is empty (never: it holds the registration).
    pub fn is_empty(&self) -> bool {
        false
    }

    fn codes_len(&self) -> usize {
        self.sizes.iter().sum()
    }

    /// `θ` from codes and a registration.
    pub fn theta(&self, codes: &CodeSet, registration: &Params) -> Vec<f64> {
        let mut t: Vec<f64> =
            codes.shape.iter().chain(&codes.pose).chain(&codes.texture).map(|&x| x as f64).collect();
        t.extend(registration.to_array());
        t
    }

    /// Codes and registration from `θ`.
    pub fn split(&self, theta: &[f64]) -> (CodeSet, Params) {
        let [a, b, _] = self.sizes;
        let n = self.codes_len();
        let f = |r: std::ops::Range<usize>| theta[r].iter().map(|&x| x as f32).collect::<Vec<f32>>();
        let codes = CodeSet { shape: f(0..a), pose: f(a..a + b), texture: f(a + b..n) };
        let mut reg = [0.0; 9];
        reg.copy_from_slice(&theta[n..n + 9]);
        (codes, Params::from_array(reg))
    }

    /// The code variables of `θ` (for gradients).
    fn vars(&self, theta: &[f64]) -> Result<Vec<Var>> {
        let dtype = self.features.dtype();
        let mut vars = Vec::new();
        let mut at = 0;
        for &len in &self.sizes {
            let t = Tensor::from_vec(theta[at..at + len].to_vec(), len, &candle_core::Device::Cpu)?
                .to_dtype(dtype)?;
            vars.push(Var::from_tensor(&t)?);
            at += len;
        }
        Ok(vars)
    }

    /// The displacements at the codes of `θ` (the displacement head only: the silhouette
    /// does not see colours), with the code variables.
    fn displacement(&self, theta: &[f64]) -> Result<(Tensor, Vec<Var>)> {
        let vars = self.vars(theta)?;
        let pose = (self.sizes[1] > 0).then(|| vars[1].as_tensor());
        let d = self.network.displacement_head(&self.features, vars[0].as_tensor(), pose)?;
        Ok((d, vars))
    }

    /// Displaced template points `P = T + D` (template frame).
    fn displaced(&self, d: &Tensor) -> Result<Vec<DVec3>> {
        let d = d.to_dtype(DType::F64)?.to_vec2::<f64>()?;
        Ok(self.template.iter().zip(&d).map(|(t, d)| *t + DVec3::new(d[0], d[1], d[2])).collect())
    }

    /// `P` at the codes of `θ`.
    fn points(&self, theta: &[f64]) -> Result<Vec<DVec3>> {
        self.displaced(&self.displacement(theta)?.0)
    }

    /// World positions `F (M (s ⊙ P) + t)` (`F` the mirror of a right foot).
    fn world(&self, p: &[DVec3], reg: &Params) -> Vec<DVec3> {
        let m = reg.linear(Convention::RowVector);
        let f = if self.mirror { DVec3::new(1.0, -1.0, 1.0) } else { DVec3::ONE };
        p.iter().map(|q| (m * (reg.scale * *q) + reg.translation) * f).collect()
    }

    /// The loss at `θ`; with `grad`, also `∂L/∂θ`.
    pub fn evaluate(&self, theta: &[f64], grad: bool) -> Result<Evaluation> {
        assert_eq!(theta.len(), self.len(), "θ has the problem's length");
        // Both heads when colours are fitted; else the displacement head alone.
        let (d, colour, vars) = match self.images {
            Some(_) => {
                let vars = self.vars(theta)?;
                let pose = (self.sizes[1] > 0).then(|| vars[1].as_tensor());
                let out =
                    self.network.heads(&self.features, vars[0].as_tensor(), pose, vars[2].as_tensor())?;
                (out.displacement, Some(out.colour), vars)
            }
            None => {
                let (d, vars) = self.displacement(theta)?;
                (d, None, vars)
            }
        };
        let p = self.displaced(&d)?;
        let (_, reg) = self.split(theta);
        let x = self.world(&p, &reg);
        // The network's colours, shaded per vertex as the target was lit (normals constant).
        let shaded = match &colour {
            Some(c) => {
                let albedo = c.to_dtype(DType::F64)?.to_vec2::<f64>()?;
                let mesh = Mesh::new(x.iter().map(|q| q.as_vec3()).collect(), self.faces.clone());
                let normals = mesh.compute_vertex_normals();
                Some((albedo, normals))
            }
            None => None,
        };
        let ImageTerms { silhouette: sil, rgb, parts, perceptual, ious, g_world, g_albedo } =
            self.image_terms(&x, shaded.as_ref(), grad)?;
        let mut gradient = Vec::new();
        let mut prior = 0.0;
        let n = self.codes_len();
        let mut gcodes = vec![0.0; n];
        {
            let mut at = 0;
            for (k, len) in self.sizes.iter().enumerate() {
                if let Some(pr) = &self.priors[k] {
                    prior += pr.add(&theta[at..at + len], self.weight_prior, &mut gcodes[at..at + len]);
                }
                at += len;
            }
        }
        prior *= self.weight_prior;
        // Anisotropy of the registration's scale: Σ (ln s_i − mean ln s)², which the shape
        // codes, not the scale, should explain.
        let ls = DVec3::new(reg.scale.x.abs().ln(), reg.scale.y.abs().ln(), reg.scale.z.abs().ln());
        let dev = ls - DVec3::splat((ls.x + ls.y + ls.z) / 3.0);
        let aniso = self.weight_anisotropy * dev.length_squared();
        // ∂/∂s_i = 2w·dev_i / s_i (the mean's own derivative cancels: Σ dev = 0).
        let g_aniso = 2.0 * self.weight_anisotropy * dev / reg.scale;
        prior += aniso;
        if grad {
            let m = reg.linear(Convention::RowVector);
            let dm = reg.linear_derivatives(Convention::RowVector);
            let f = if self.mirror { DVec3::new(1.0, -1.0, 1.0) } else { DVec3::ONE };
            let (mut gt, mut gr, mut gs) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
            let mt = m.transpose();
            let mut gp = Vec::with_capacity(p.len() * 3);
            for (q, gw) in p.iter().zip(&g_world) {
                let g = *gw * f;
                gt += g;
                let sq = reg.scale * *q;
                for (j, d) in dm.iter().enumerate() {
                    gr[j] += g.dot(*d * sq);
                }
                let back = mt * g;
                gs += back * *q;
                let dp = back * reg.scale;
                gp.extend_from_slice(&[dp.x, dp.y, dp.z]);
            }
            // ∂L/∂z through the heads: the surrogate Σ D · ∂L/∂P.
            let dtype = self.features.dtype();
            let gpt = Tensor::from_vec(gp, (p.len(), 3), &candle_core::Device::Cpu)?.to_dtype(dtype)?;
            let mut surrogate = (&d * &gpt)?.sum_all()?;
            if let Some(c) = &colour {
                let gc =
                    Tensor::from_vec(g_albedo, (p.len(), 3), &candle_core::Device::Cpu)?.to_dtype(dtype)?;
                surrogate = (surrogate + (c * &gc)?.sum_all()?)?;
            }
            let grads = surrogate.backward()?;
            let mut at = 0;
            for (k, len) in self.sizes.iter().enumerate() {
                if *len > 0 {
                    if let Some(g) = grads.get(vars[k].as_tensor()) {
                        for (acc, v) in
                            gcodes[at..at + len].iter_mut().zip(g.to_dtype(DType::F64)?.to_vec1::<f64>()?)
                        {
                            *acc += v;
                        }
                    }
                }
                at += len;
            }
            gradient = gcodes;
            gradient.extend(gt.to_array());
            gradient.extend(gr.to_array());
            gradient.extend((gs + g_aniso).to_array());
        }
        let soft_iou = ious.iter().sum::<f64>() / self.cameras.len() as f64;
        Ok(Evaluation {
            terms: Terms {
                silhouette: sil,
                rgb,
                parts,
                perceptual,
                prior,
                total: sil + rgb + parts + perceptual + prior,
                soft_iou,
            },
            grad: gradient,
            soft_iou: ious,
        })
    }

    /// The image terms of the mesh at world positions `x` (the template's faces), with the
    /// shaded network colours `shaded` (albedo per vertex, normals) for the RGB and
    /// perceptual terms (none: those terms are 0), and with `grad` their gradients with
    /// respect to `x` and the albedo.
    fn image_terms(
        &self,
        x: &[DVec3],
        shaded: Option<&(Vec<Vec<f64>>, Vec<Vec3>)>,
        grad: bool,
    ) -> Result<ImageTerms> {
        let mut g_albedo = vec![0.0; if shaded.is_some() { x.len() * 3 } else { 0 }];
        let mut rgb = 0.0;
        let mut parts = 0.0;
        let mut perceptual = 0.0;
        let opts = SoftOptions {
            sigma: self.sigma,
            blur_radius: Some((1.0 / self.blur_cutoff - 1.0).ln() * self.sigma),
        };
        let nv = self.cameras.len() as f64;
        let mut g_world = vec![DVec3::ZERO; x.len()];
        let (mut sil, mut ious) = (0.0, Vec::with_capacity(self.cameras.len()));
        for (v, (cam, mask)) in self.cameras.iter().zip(self.masks).enumerate() {
            let r = SoftRasterizer::new(x, &self.faces, cam, &opts, self.skip.as_deref())?;
            let s = r.forward();
            let np = s.transmittance.len() as f64;
            let (mut l, mut inter, mut union) = (0.0, 0.0, 0.0);
            let mut ga = Vec::with_capacity(s.transmittance.len());
            for (t, m) in s.transmittance.iter().zip(&mask.values) {
                let a = 1.0 - t;
                l += (a - m) * (a - m);
                inter += a * m;
                union += a.max(*m);
                ga.push(self.weight_silhouette / nv * 2.0 * (a - m) / np);
            }
            sil += self.weight_silhouette * l / np / nv;
            ious.push(if union > 0.0 { inter / union } else { 1.0 });
            if let Some(pt) = self.parts {
                let targets = match &pt.soft {
                    Some(q) => crate::parts::refine::PartTargets::Soft(&q[v]),
                    None => crate::parts::refine::PartTargets::Hard(&pt.labels[v]),
                };
                let c = crate::parts::CLASSES;
                if grad {
                    // The blend once: its map goes to the loss, whose map gradient comes
                    // straight back; the logits are fixed, so no gradient for them.
                    let mut l = 0.0;
                    let ag = r.soft_attributes_with_backward(
                        &pt.vertex_logits,
                        c,
                        &[0.0; crate::parts::CLASSES],
                        &self.blend,
                        false,
                        &mut |map| {
                            let (v, g) = self.part_loss(map, &s, targets, &mut ga, true);
                            l = v;
                            Ok(g)
                        },
                    )?;
                    parts += l;
                    for (acc, g) in g_world.iter_mut().zip(&ag.positions) {
                        *acc += *g;
                    }
                } else {
                    let map =
                        r.soft_attributes(&pt.vertex_logits, c, &[0.0; crate::parts::CLASSES], &self.blend)?;
                    parts += self.part_loss(&map, &s, targets, &mut ga, false).0;
                }
            }
            if let (Some((albedo, normals)), Some(images)) = (shaded, self.images) {
                let view = cam.view()?;
                let l = self.light.direction.unwrap_or(-view.z).normalize();
                let shade: Vec<f64> = normals
                    .iter()
                    .map(|n| {
                        self.light.ambient as f64 + self.light.diffuse as f64 * n.as_dvec3().dot(l).abs()
                    })
                    .collect();
                let values: Vec<f64> =
                    albedo.iter().zip(&shade).flat_map(|(c, s)| [c[0] * s, c[1] * s, c[2] * s]).collect();
                let map = r.soft_attributes(&values, 3, &[0.0; 3], &self.blend)?;
                let target = &images[v];
                let fg = mask.values.iter().sum::<f64>().max(1.0);
                let mut gm = vec![0.0; map.len()];
                let mut e = 0.0;
                for (k, m) in mask.values.iter().enumerate() {
                    if *m > 0.5 {
                        for c in 0..3 {
                            let d = map[3 * k + c] - target[3 * k + c];
                            e += d * d;
                            gm[3 * k + c] = self.weight_rgb / nv * 2.0 * d / (3.0 * fg);
                        }
                    }
                }
                rgb += self.weight_rgb * e / (3.0 * fg) / nv;
                if let Some(pc) = &self.perceptual {
                    perceptual += pc.term(
                        v,
                        &map,
                        &s.transmittance,
                        self.weight_perceptual / nv,
                        &mut gm,
                        &mut ga,
                        grad,
                    )?;
                }
                if grad {
                    let ag = r.soft_attributes_backward(&values, 3, &[0.0; 3], &self.blend, &gm)?;
                    for (acc, g) in g_world.iter_mut().zip(&ag.positions) {
                        *acc += *g;
                    }
                    for (k, sh) in shade.iter().enumerate() {
                        for c in 0..3 {
                            g_albedo[3 * k + c] += ag.values[3 * k + c] * sh;
                        }
                    }
                }
            }
            if grad {
                for (acc, g) in g_world.iter_mut().zip(r.backward(&s, &ga)) {
                    *acc += g;
                }
            }
        }
        Ok(ImageTerms { silhouette: sil, rgb, parts, perceptual, ious, g_world, g_albedo })
    }

    /// The loss terms of a mesh with the template's faces at world positions `x` (the
    /// cameras' frame) against the target, at the problem's σ: silhouette and parts; the
    /// RGB and perceptual terms need the network's colours and are 0, and so is the prior,
    /// which needs codes. Per view soft IoU beside. A diagnostic: is a given foot (the
    /// truth, another fit) scored lower than the fit's?
    pub fn mesh_terms(&self, x: &[DVec3]) -> Result<Evaluation> {
        if x.len() != self.template.len() {
            return Err(Error::invalid_argument(format!(
                "the mesh has {} vertices and the template {}",
                x.len(),
                self.template.len()
            ))
            .with_fix("give a mesh of the template's topology (a fit.ply, find-train sample's output)"));
        }
        let t = self.image_terms(x, None, false)?;
        let nv = self.cameras.len() as f64;
        Ok(Evaluation {
            terms: Terms {
                silhouette: t.silhouette,
                rgb: 0.0,
                parts: t.parts,
                perceptual: 0.0,
                prior: 0.0,
                total: t.silhouette + t.parts,
                soft_iou: t.ious.iter().sum::<f64>() / nv,
            },
            grad: Vec::new(),
            soft_iou: t.ious,
        })
    }

    /// One view's part loss `w/(N·HW) Σ_p A_p·CE_p` with `CE_p = logsumexp(z_p) − z_p[L_p]`,
    /// `z_p` the soft-blended logits `map` with channel 0 at 0; adds `∂/∂A` into
    /// `grad_alpha` and returns the loss with `∂/∂z` (H×W×C, channel 0 zero: it is held
    /// constant).
    fn part_loss(
        &self,
        map: &[f64],
        s: &crate::render::SoftSilhouette,
        targets: crate::parts::refine::PartTargets,
        grad_alpha: &mut [f64],
        grad: bool,
    ) -> (f64, Vec<f64>) {
        let scale = self.weight_parts / (s.transmittance.len() * self.cameras.len()) as f64;
        if self.parts_mask_gradient {
            crate::parts::refine::masked_cross_entropy(
                map,
                &s.transmittance,
                targets,
                scale,
                grad_alpha,
                grad,
            )
        } else {
            let mut unused = vec![0.0; grad_alpha.len()];
            crate::parts::refine::masked_cross_entropy(
                map,
                &s.transmittance,
                targets,
                scale,
                &mut unused,
                grad,
            )
        }
    }

    /// The mesh at `θ`: the template displaced, with colours, keypoints and face attributes,
    /// in the cameras' frame (a right foot mirrored, winding kept outward).
    pub fn mesh(&self, theta: &[f64], template: &Mesh) -> Result<Mesh> {
        let vars = self.vars(theta)?;
        let pose = (self.sizes[1] > 0).then(|| vars[1].as_tensor());
        let out = self.network.heads(&self.features, vars[0].as_tensor(), pose, vars[2].as_tensor())?;
        let p = self.displaced(&out.displacement)?;
        let colours: Vec<Vec3> = out
            .colour
            .to_dtype(DType::F32)?
            .to_vec2::<f32>()?
            .into_iter()
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect();
        let (_, reg) = self.split(theta);
        let m = reg.linear(Convention::RowVector);
        let positions = p.iter().map(|q| (m * (reg.scale * *q) + reg.translation).as_vec3()).collect();
        let mut mesh = Mesh::new(positions, template.faces.clone());
        mesh.colors = Some(colours);
        mesh.keypoints = template.keypoints.clone();
        mesh.face_attributes = template.face_attributes.clone();
        if self.mirror {
            crate::train::dataset::mirror_y(&mut mesh);
        }
        Ok(mesh)
    }

    /// Hard silhouettes (cap left out) of the mesh at world positions `x`, per camera.
    fn hard(&self, x: &[DVec3]) -> Result<Vec<Vec<f32>>> {
        let pos: Vec<Vec3> = x.iter().map(|p| p.as_vec3()).collect();
        self.cameras
            .iter()
            .map(|c| Ok(rasterize(&pos, &self.faces, c, self.skip.as_deref())?.silhouette()))
            .collect()
    }

    /// Mean hard IoU of the mesh at world positions `x` against the masks, and each view's.
    fn hard_iou(&self, x: &[DVec3]) -> Result<(f64, Vec<f64>, Vec<Vec<f32>>)> {
        let sils = self.hard(x)?;
        let ious: Vec<f64> = sils.iter().zip(self.masks).map(|(s, m)| iou(s, &m.values)).collect();
        Ok((ious.iter().sum::<f64>() / ious.len() as f64, ious, sils))
    }

    /// The registration start from the masks alone, at the codes of `theta`: every rotation
    /// of a 30° grid, the mean foot's centroid put on the masks' centre
    /// ([`super::start::foreground_centre`]), scaled and shifted once to the masks' area and
    /// centroids and scored by the mean hard IoU; the best few aligned twice more. Returns
    /// the best start, its IoU and how many starts were scored.
    fn search_start(&self, theta: &[f64], keep: usize) -> Result<(Vec<(Params, f64)>, usize)> {
        use super::start::{foreground_centre, rotation_grid};
        let f = if self.mirror { DVec3::new(1.0, -1.0, 1.0) } else { DVec3::ONE };
        let centre = foreground_centre(self.cameras, self.masks)? * f;
        let p = self.points(theta)?;
        let pbar = p.iter().copied().sum::<DVec3>() / p.len().max(1) as f64;
        let grid = rotation_grid(30.0);
        use rayon::prelude::*;
        let mut scored: Vec<(f64, Params)> = grid
            .par_iter()
            .map(|m| {
                let reg = Params::from_linear(*m, DVec3::ONE, centre - *m * pbar, Convention::RowVector);
                let reg = self.aligned(&p, pbar, &reg, 1)?;
                Ok((self.hard_iou(&self.world(&p, &reg))?.0, reg))
            })
            .collect::<Result<_>>()?;
        let tried = scored.len();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        // The best of each orientation at least 60° from every better one, aligned further.
        let mut distinct: Vec<(f64, Params)> = Vec::new();
        for (i, r) in scored {
            let m = r.linear(Convention::RowVector);
            let far = distinct.iter().all(|(_, d)| {
                crate::register::params::rotation_angle_between(d.linear(Convention::RowVector), m)
                    > 40f64.to_radians()
            });
            if far {
                distinct.push((i, r));
                if distinct.len() == keep.max(1) * 2 {
                    break;
                }
            }
        }
        // Each refined on a finer grid about it (±15°, 27 rotations), then aligned further.
        let local = rotation_grid(15.0)
            .into_iter()
            .filter(|m| {
                crate::register::params::rotation_angle_between(*m, glam::DMat3::IDENTITY)
                    < 27f64.to_radians()
            })
            .collect::<Vec<_>>();
        let mut best: Vec<(Params, f64)> = distinct
            .par_iter()
            .map(|(_, reg)| {
                let m0 = reg.linear(Convention::RowVector);
                let mut top = (0.0, *reg);
                for d in &local {
                    let m = m0 * *d;
                    let r = Params::from_linear(
                        m,
                        reg.scale,
                        centre - m * (reg.scale * pbar),
                        Convention::RowVector,
                    );
                    let r = self.aligned(&p, pbar, &r, 1)?;
                    let i = self.hard_iou(&self.world(&p, &r))?.0;
                    if i > top.0 {
                        top = (i, r);
                    }
                }
                let reg = self.aligned(&p, pbar, &top.1, 2)?;
                Ok((reg, self.hard_iou(&self.world(&p, &reg))?.0))
            })
            .collect::<Result<Vec<_>>>()?;
        best.sort_by(|a, b| b.1.total_cmp(&a.1));
        best.truncate(keep.max(1));
        Ok((best, tried))
    }

    /// `reg` rescaled about the foot's centroid `pbar` (template frame) so its silhouettes
    /// cover the masks' area, and shifted so their centroids land on the masks', `rounds`
    /// times.
    fn aligned(&self, p: &[DVec3], pbar: DVec3, reg: &Params, rounds: usize) -> Result<Params> {
        let f = if self.mirror { DVec3::new(1.0, -1.0, 1.0) } else { DVec3::ONE };
        let mut r = *reg;
        let want: f64 = self.masks.iter().map(|m| m.foreground() as f64).sum();
        for _ in 0..rounds {
            let sils = self.hard(&self.world(p, &r))?;
            let drawn: f64 = sils.iter().map(|s| s.iter().map(|&v| v as f64).sum::<f64>()).sum();
            if drawn <= 0.0 {
                break;
            }
            let k = (want / drawn).sqrt().clamp(0.5, 2.0);
            let m = r.linear(Convention::RowVector);
            let at = m * (r.scale * pbar) + r.translation;
            let shift = super::start::centroid_shift(self.cameras, &sils, self.masks, at * f)?;
            r.translation += (1.0 - k) * (m * (r.scale * pbar)) + shift * f;
            r.scale *= k;
        }
        Ok(r)
    }
}

/// IoU of a 0/1 silhouette and a 0/1 mask.
fn iou(s: &[f32], m: &[f64]) -> f64 {
    let (mut i, mut u) = (0usize, 0usize);
    for (a, b) in s.iter().zip(m) {
        let (a, b) = (*a > 0.5, *b > 0.5);
        i += (a && b) as usize;
        u += (a || b) as usize;
    }
    if u == 0 {
        1.0
    } else {
        i as f64 / u as f64
    }
}

/// The problem of fitting `model` on `template` to `cameras`/`masks`, with the prior of
/// its code distribution when `prior`.
fn model_problem<'a>(
    model: &'a TrainedModel,
    template: &Mesh,
    cameras: &'a [Camera],
    masks: &'a [Mask],
    prior: bool,
    options: &ImageFitOptions,
) -> Result<Problem<'a>> {
    let latents = if prior { Some(model.latents()?) } else { None };
    Problem::new(&model.network, template, model.input_offset(), cameras, masks, latents, options)
}

/// Fits `model` (frozen) on `template` (in the model's frame) to `target`; with
/// `perceptual`, adds the perceptual term through that parts model's network (the target
/// needs its images).
pub fn fit_images(
    model: &TrainedModel,
    template: MeshFile,
    target: &ImageTarget,
    perceptual: Option<&crate::parts::PartsModel>,
    options: &ImageFitOptions,
    events: &mut dyn FnMut(FitEvent),
) -> Result<ImageFit> {
    model.check_template(template.mesh, template.path)?;
    target.check()?;
    let mut problem = model_problem(model, template.mesh, &target.cameras, &target.masks, true, options)?;
    // The images cost both heads and the colour blend at every step: only when a term
    // uses them (the part loss's labels were taken from them before).
    if let Some(images) = target.images.as_ref().filter(|_| options.weight_rgb > 0.0 || perceptual.is_some())
    {
        problem = problem.with_images(images);
    }
    if let Some(parts) = &target.parts {
        problem = problem.with_parts(parts)?;
    }
    if let Some(p) = perceptual {
        problem = problem.with_perceptual(p)?;
    }
    if options.coarse == 0 || !(0.0..=1.0).contains(&options.coarse_until) {
        return Err(Error::invalid_argument(format!(
            "a coarse factor of {} until {} of the steps is not a factor ≥ 1 and a fraction in [0, 1]",
            options.coarse, options.coarse_until
        )));
    }
    // The coarse level: the same fit on the target at 1/coarse the resolution (silhouette,
    // RGB and prior; the part and perceptual terms join at the fine level).
    let coarse_target = (options.coarse > 1).then(|| target.downsampled(options.coarse));
    if let Some(c) = &coarse_target {
        c.check().map_err(|e| {
            e.at(format!("the target at 1/{} its size", options.coarse))
                .with_fix("give a smaller coarse factor (--coarse): at this size a mask is lost")
        })?;
    }
    let mut coarse = match &coarse_target {
        Some(c) => {
            let mut p = model_problem(model, template.mesh, &c.cameras, &c.masks, true, options)?;
            if let Some(images) = c.images.as_ref().filter(|_| options.weight_rgb > 0.0) {
                p = p.with_images(images);
            }
            Some(p)
        }
        None => None,
    };
    let codes = model.mean_codes()?;
    let theta = problem.theta(&codes, &Params::IDENTITY);
    let n = problem.codes_len();
    let starts: Vec<(Params, f64)> = match &options.start {
        Start::Given(p) => {
            let pts = problem.points(&theta)?;
            vec![(*p, problem.hard_iou(&problem.world(&pts, p))?.0)]
        }
        Start::Search => {
            let keep = if options.fix_registration { 1 } else { options.starts };
            let (s, tried) = coarse.as_ref().unwrap_or(&problem).search_start(&theta, keep)?;
            events(FitEvent::Searched(tried));
            s
        }
    };
    let reg_steps = if options.fix_registration { 0 } else { options.register_steps };
    // Every start runs the first `probe` registration steps; the lowest loss goes on.
    let probe = if starts.len() > 1 { reg_steps.min(PROBE_STEPS) } else { reg_steps };
    let total = starts.len() * probe + (reg_steps - probe) + options.steps;
    let schedule = |step: usize| {
        let frac = if reg_steps + options.steps > 1 {
            step as f64 / (reg_steps + options.steps - 1) as f64
        } else {
            1.0
        };
        options.sigma * (options.sigma_end / options.sigma).powf(frac)
    };
    // Steps before this run at the coarse level.
    let fine_from = if coarse.is_some() {
        (options.coarse_until * (reg_steps + options.steps) as f64).round() as usize
    } else {
        0
    };
    // The problem of a step, its σ set.
    macro_rules! level {
        ($step:expr) => {{
            let step = $step;
            let p = match coarse.as_mut() {
                Some(c) if step < fine_from => c,
                _ => &mut problem,
            };
            p.set_sigma(schedule(step));
            &*p
        }};
    }
    let mut lr = vec![0.0; theta.len()];
    if !options.fix_registration {
        lr[n..].fill(options.lr_registration);
        if options.fix_scale {
            lr[n + 6..].fill(0.0);
        }
    }
    let mut done = 0;
    let mut best: Option<Probed> = None;
    let mut tried = Vec::with_capacity(starts.len());
    for (k, (start, iou)) in starts.iter().enumerate() {
        let mut t = theta.clone();
        t[n..].copy_from_slice(&start.to_array());
        let mut adam = Adam::new(t.len());
        let mut log = Vec::with_capacity(reg_steps + options.steps);
        for step in 0..probe {
            let e = level!(step).evaluate(&t, true)?;
            check_gradient(&e, step)?;
            let row = ImageLogRow { step: step + 1, stage: 1, terms: e.terms };
            log.push(row);
            done += 1;
            events(FitEvent::Step(row, total, done));
            adam.step(&mut t, &e.grad, &lr);
        }
        let after = level!(probe).evaluate(&t, false)?.terms;
        tried.push(StartScore { iou: *iou, loss: after.total, params: *start });
        if best.as_ref().is_none_or(|b| after.total < b.loss) {
            best = Some(Probed { loss: after.total, theta: t, adam, log, index: k });
        }
    }
    let Probed { mut theta, mut adam, mut log, index: chosen, .. } = best.expect("at least one start");
    let start = starts[chosen].0;
    events(FitEvent::Started(starts[chosen].1, starts.len()));
    for step in probe..reg_steps + options.steps {
        let stage = if step < reg_steps { 1 } else { 2 };
        if step == reg_steps {
            lr[..n].fill(options.lr_codes);
        }
        let e = level!(step).evaluate(&theta, true)?;
        check_gradient(&e, step)?;
        let row = ImageLogRow { step: step + 1, stage, terms: e.terms };
        log.push(row);
        done += 1;
        events(FitEvent::Step(row, total, done));
        adam.step(&mut theta, &e.grad, &lr);
    }
    let first = log.first().map(|r| r.terms);
    // The end at the fine level and the last step's σ (the fine problem never ran when
    // every step was coarse).
    problem.set_sigma(schedule((reg_steps + options.steps).saturating_sub(1)));
    let end = problem.evaluate(&theta, false)?;
    let mesh = problem.mesh(&theta, template.mesh)?;
    // The fitted mesh's own positions (a right foot's winding flip does not change a silhouette).
    let world: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    let (_, hard, silhouettes) = problem.hard_iou(&world)?;
    let views = hard.iter().zip(&end.soft_iou).map(|(&iou, &soft_iou)| ViewScore { iou, soft_iou }).collect();
    let (codes, registration) = problem.split(&theta);
    Ok(ImageFit {
        mesh,
        codes,
        registration,
        start,
        starts: tried,
        chosen,
        first: first.unwrap_or(end.terms),
        last: end.terms,
        views,
        log,
        silhouettes,
    })
}

/// The image loss terms of each of `meshes` (the template's topology, in the cameras'
/// frame: a `fit.ply`, or the model fitted to the target's scan) against `target` as a fit
/// of `model` on `template` would score them, at σ = [`ImageFitOptions::sigma_end`] (a
/// fit's last step): the silhouette and, when the target has part labels, the part term
/// ([`Problem::mesh_terms`]). Two feet compared this way say whether the loss prefers the
/// right one. Every mesh's topology is checked before any is scored; the problem is set up
/// once for all of them.
pub fn score_meshes(
    model: &TrainedModel,
    template: MeshFile,
    target: &ImageTarget,
    meshes: &[MeshFile],
    options: &ImageFitOptions,
) -> Result<Vec<Evaluation>> {
    model.check_template(template.mesh, template.path)?;
    target.check()?;
    // A right foot's fit has every face's winding flipped (`mirror_y` swaps two corners).
    let same = |f: &[u32; 3], t: &[u32; 3]| f == t || *f == [t[0], t[2], t[1]];
    let tf = &template.mesh.faces;
    for mesh in meshes {
        let (faces, n) = (&mesh.mesh.faces, mesh.mesh.positions.len());
        if n != template.mesh.positions.len()
            || faces.len() != tf.len()
            || !faces.iter().zip(tf).all(|(f, t)| same(f, t))
        {
            return Err(Error::invalid_argument(format!(
                "the mesh ({n} vertices, {} faces) does not have the template's faces ({} vertices, {} faces)",
                faces.len(),
                template.mesh.positions.len(),
                tf.len()
            ))
            .with_path(mesh.path)
            .with_fix(
                "give a mesh of the template's topology (a fit.ply of this template, find-train sample's output)",
            ));
        }
    }
    let mut problem = model_problem(model, template.mesh, &target.cameras, &target.masks, false, options)?;
    if let Some(parts) = &target.parts {
        problem = problem.with_parts(parts)?;
    }
    problem.set_sigma(options.sigma_end);
    meshes
        .iter()
        .map(|m| problem.mesh_terms(&m.mesh.positions.iter().map(|p| p.as_dvec3()).collect::<Vec<_>>()))
        .collect()
}

/// Per view, the target's part labels beside the fitted mesh's (hard-rendered, each pixel
/// the arg-max of its interpolated vertex logits), in the parts' colours: `(2W, H, RGB)`.
pub fn part_overlay(
    mesh: &Mesh,
    cameras: &[Camera],
    labels: &[Vec<u8>],
    vertex_logits: &[f64],
) -> Result<Vec<(usize, usize, Vec<u8>)>> {
    let c = crate::parts::CLASSES;
    let logits: Vec<f32> = vertex_logits.iter().map(|&v| v as f32).collect();
    let skip = mesh.face_mask(CAP_ATTRIBUTE);
    cameras
        .iter()
        .zip(labels)
        .map(|(cam, lab)| {
            let f = rasterize(&mesh.positions, &mesh.faces, cam, skip.as_deref())?;
            let z = crate::render::raster::interpolate(&f, &mesh.faces, &logits, c);
            let (w, h) = (f.width, f.height);
            let mut px = vec![0u8; 2 * w * h * 3];
            for y in 0..h {
                for x in 0..w {
                    let k = y * w + x;
                    let fitted = if f.face[k] < 0 {
                        0
                    } else {
                        1 + crate::parts::lift::argmax(&z[k * c + 1..(k + 1) * c]).unwrap_or(0)
                    };
                    let o = (y * 2 * w + x) * 3;
                    px[o..o + 3].copy_from_slice(&crate::parts::part_colour(lab[k] as usize));
                    px[o + w * 3..o + w * 3 + 3].copy_from_slice(&crate::parts::part_colour(fitted));
                }
            }
            Ok((2 * w, h, px))
        })
        .collect()
}

/// The overlay of a fitted silhouette on its mask, RGB: both white, mask only red (the
/// fit misses it), fit only blue (the fit spills over), neither black.
pub fn overlay(mask: &Mask, silhouette: &[f32]) -> Vec<u8> {
    let mut px = Vec::with_capacity(mask.values.len() * 3);
    for (m, s) in mask.values.iter().zip(silhouette) {
        px.extend_from_slice(match (*m > 0.5, *s > 0.5) {
            (true, true) => &[230, 230, 230],
            (true, false) => &[220, 40, 40],
            (false, true) => &[40, 90, 230],
            (false, false) => &[0, 0, 0],
        });
    }
    px
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelConfig;
    use candle_nn::VarBuilder;

    /// A small f64 network with random weights and larger displacements, so the codes move
    /// the silhouette visibly.
    fn network() -> Network {
        let mut c = ModelConfig::paper();
        c.width = 32;
        c.trunk_layers = 2;
        c.head_layers = 1;
        c.shape_code = 4;
        c.pose_code = 3;
        c.texture_code = 2;
        c.displacement_scale = 0.02;
        // Seeded weights, so the check is the same on every run.
        let vm = crate::model::init::init_weights(&c, 11, &candle_core::Device::Cpu).unwrap();
        let mut tensors: std::collections::HashMap<String, Tensor> = vm
            .data()
            .lock()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), v.as_tensor().to_dtype(DType::F64).unwrap()))
            .collect();
        // The displacement output starts at zero (an untrained network displaces nothing):
        // give it seeded weights, so the codes move the surface and their gradients are
        // checked too.
        for (k, t) in tensors.iter_mut() {
            if k.starts_with("displacement.") && t.dims().len() == 2 && t.dims()[0] == 3 {
                let n = t.elem_count();
                let v: Vec<f64> = (0..n).map(|i| ((i * 7919 % 61) as f64 / 30.0 - 1.0) * 0.3).collect();
                *t = Tensor::from_vec(v, t.dims(), &candle_core::Device::Cpu).unwrap();
            }
        }
        let vb = VarBuilder::from_tensors(tensors, DType::F64, &candle_core::Device::Cpu);
        Network::new(&c, vb).unwrap()
    }

    fn sphere() -> Mesh {
        let mut m = crate::shapes::cube_sphere(6);
        for p in &mut m.positions {
            *p *= Vec3::new(0.1, 0.04, 0.035);
        }
        m
    }

    /// Two 32² views (seeded by `seed`) of `template` scaled by 1.1, its moved positions and
    /// their masks: the target of the gradient checks.
    fn two_view_target(template: &Mesh, seed: u64) -> (Vec<Camera>, Vec<Vec3>, Vec<Mask>) {
        let cams = crate::render::camera::random_views(2, 32, 0.35, DVec3::ZERO, seed);
        let moved: Vec<Vec3> = template.positions.iter().map(|p| *p * 1.1).collect();
        let masks = cams.iter().map(|c| Mask::rendered(&moved, &template.faces, c).unwrap()).collect();
        (cams, moved, masks)
    }

    /// ∂L/∂θ from the analytic chain (rasterizer → registration → heads) against central
    /// differences of the loss, in f64, for codes and every registration parameter.
    #[test]
    fn gradients_match_finite_differences_end_to_end() {
        let net = network();
        let template = sphere();
        let cams = crate::render::camera::random_views(2, 40, 0.35, DVec3::ZERO, 5);
        // Targets: the silhouettes of the template moved a little, so the loss is not zero.
        let moved: Vec<Vec3> =
            template.positions.iter().map(|p| *p * 1.1 + Vec3::new(0.01, 0.0, 0.0)).collect();
        let masks: Vec<Mask> =
            cams.iter().map(|c| Mask::rendered(&moved, &template.faces, c).unwrap()).collect();
        // A wide σ so the loss is smooth at the differences' scale.
        let options = ImageFitOptions { sigma: 1e-3, weight_prior: 0.0, ..ImageFitOptions::default() };
        for right in [false, true] {
            let options = ImageFitOptions { right, ..options.clone() };
            let problem = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options).unwrap();
            let codes = CodeSet {
                shape: vec![0.3, -0.2, 0.5, 0.1],
                pose: vec![0.2, 0.4, -0.3],
                texture: vec![0.1, 0.2],
            };
            let reg = Params::from_array([0.004, -0.003, 0.002, 0.05, -0.04, 0.1, 1.02, 0.97, 1.01]);
            let theta = problem.theta(&codes, &reg);
            let e = problem.evaluate(&theta, true).unwrap();
            assert!(e.terms.silhouette > 1e-3, "the loss should not vanish: {:?}", e.terms);
            assert!(
                e.grad[..7].iter().all(|g| g.abs() > 1e-6),
                "the codes move the loss: {:?}",
                &e.grad[..7]
            );
            let h = 1e-7;
            let mut worst: f64 = 0.0;
            for i in 0..theta.len() {
                let mut a = theta.clone();
                let mut b = theta.clone();
                a[i] += h;
                b[i] -= h;
                let fd = (problem.evaluate(&a, false).unwrap().terms.total
                    - problem.evaluate(&b, false).unwrap().terms.total)
                    / (2.0 * h);
                let g = e.grad[i];
                let err = (g - fd).abs() / (fd.abs().max(g.abs()).max(1e-6));
                // The texture code does not move the silhouette: both vanish.
                if (7..9).contains(&i) {
                    assert!(g.abs() < 1e-12 && fd.abs() < 1e-9, "texture {i}: {g} {fd}");
                    continue;
                }
                assert!(err < 1e-5, "right={right} θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
                worst = worst.max(err);
            }
            eprintln!("right={right}: worst relative error {worst:.2e}");
        }
    }

    /// With RGB images: the colour term's gradient (through the soft colour blend into the
    /// positions, and through the colour head into the texture code) against central
    /// differences. Flat light (ambient 1): every parameter; Lambertian light (normals held
    /// constant in the gradient, so shape and registration are approximate): the texture code.
    #[test]
    fn rgb_gradients_match_finite_differences() {
        let net = network();
        let template = sphere();
        let (cams, _, masks) = two_view_target(&template, 7);
        let images: Vec<Vec<f64>> = masks
            .iter()
            .map(|m| (0..m.values.len() * 3).map(|k| ((k * 37 % 101) as f64) / 100.0).collect())
            .collect();
        let codes = CodeSet {
            shape: vec![0.3, -0.2, 0.5, 0.1],
            pose: vec![0.2, 0.4, -0.3],
            texture: vec![0.6, -0.4],
        };
        let reg = Params::from_array([0.004, -0.003, 0.002, 0.05, -0.04, 0.1, 1.02, 0.97, 1.01]);
        for (flat, check) in [(true, 0..18), (false, 7..9)] {
            let light = if flat {
                Light { direction: Some(DVec3::Z), ambient: 1.0, diffuse: 0.0 }
            } else {
                Light::default()
            };
            let options = ImageFitOptions {
                sigma: 1e-3,
                weight_prior: 0.0,
                weight_silhouette: 0.0,
                weight_anisotropy: 0.0,
                light,
                ..ImageFitOptions::default()
            };
            let problem = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
                .unwrap()
                .with_images(&images);
            let theta = problem.theta(&codes, &reg);
            let e = problem.evaluate(&theta, true).unwrap();
            assert!(e.terms.rgb > 1e-3, "the colour loss should not vanish: {:?}", e.terms);
            let mut worst: f64 = 0.0;
            for i in check {
                let h = 1e-7;
                let (mut a, mut b) = (theta.clone(), theta.clone());
                a[i] += h;
                b[i] -= h;
                let fa = problem.evaluate(&a, false).unwrap().terms.total;
                let fb = problem.evaluate(&b, false).unwrap().terms.total;
                let fd = (fa - fb) / (2.0 * h);
                let g = e.grad[i];
                let err = (g - fd).abs() / fd.abs().max(g.abs()).max(1e-6);
                assert!(err < 1e-4, "flat={flat} θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
                worst = worst.max(err);
            }
            eprintln!("rgb, flat light {flat}: worst relative error {worst:.2e}");
        }
    }

    /// The part loss (FIND's cluster loss: soft-blended vertex logits, CE × soft mask, the
    /// background channel held at 0): its gradient through the blend and the mask factor
    /// into every shape code and registration parameter, against central differences in
    /// f64 (oracle 15 of render-parts.md). Labels: the parts of the moved sphere's own
    /// pixels by the sign of x and z, so both the CE and its mask factor are at work.
    #[test]
    fn part_loss_gradients_match_finite_differences() {
        let net = network();
        let template = sphere();
        let c = crate::parts::CLASSES;
        let (cams, moved, masks) = two_view_target(&template, 9);
        // Four parts by octant signs; logits 0…6 with some spread between vertices.
        let part = |p: Vec3| 1 + (p.x > 0.0) as usize + 2 * (p.z > 0.0) as usize;
        let vertex_logits: Vec<f64> = template
            .positions
            .iter()
            .enumerate()
            .flat_map(|(i, p)| {
                let k = part(*p);
                (0..c).map(move |j| {
                    if j == 0 {
                        0.0
                    } else if j == k {
                        5.0 + (i % 7) as f64 * 0.2
                    } else {
                        (j % 3) as f64 * 0.5
                    }
                })
            })
            .collect();
        let labels: Vec<Vec<u8>> = cams
            .iter()
            .map(|cm| {
                let f = rasterize(&moved, &template.faces, cm, None).unwrap();
                f.face
                    .iter()
                    .zip(&f.bary)
                    .map(|(&fc, b)| {
                        if fc < 0 {
                            return 0;
                        }
                        let t = template.faces[fc as usize];
                        let p = moved[t[0] as usize] * b[0]
                            + moved[t[1] as usize] * b[1]
                            + moved[t[2] as usize] * b[2];
                        part(p) as u8
                    })
                    .collect()
            })
            .collect();
        let parts = TargetParts { labels, soft: None, vertex_logits };
        let options = ImageFitOptions {
            sigma: 1e-3,
            weight_prior: 0.0,
            weight_silhouette: 0.0,
            weight_anisotropy: 0.0,
            blur_cutoff: 1e-13,
            ..ImageFitOptions::default()
        };
        let problem = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
            .unwrap()
            .with_parts(&parts)
            .unwrap();
        // A cut-off far below the differences' scale (at FIND's 1e-4 a face entering a
        // band pixel's blur radius is a jump of ~1e-4 in its loss).
        let codes =
            CodeSet { shape: vec![0.3, -0.2, 0.5, 0.1], pose: vec![0.2, 0.4, -0.3], texture: vec![0.1, 0.2] };
        let reg = Params::from_array([0.004, -0.003, 0.002, 0.15, -0.1, 0.3, 1.02, 0.97, 1.01]);
        let theta = problem.theta(&codes, &reg);
        let e = problem.evaluate(&theta, true).unwrap();
        assert!(e.terms.parts > 1e-3, "the part loss should not vanish: {:?}", e.terms);
        assert_eq!(e.terms.total, e.terms.parts, "only the part term is weighted");
        assert!(e.grad[..7].iter().all(|g| g.abs() > 1e-6), "the codes move the loss: {:?}", &e.grad[..7]);
        /// The relative error of `grad[i]` against central differences at h = 1e-7, with both.
        fn fd_error(p: &Problem, theta: &[f64], grad: &[f64], i: usize) -> (f64, f64, f64) {
            let h = 1e-7;
            let (mut a, mut b) = (theta.to_vec(), theta.to_vec());
            a[i] += h;
            b[i] -= h;
            let fd = (p.evaluate(&a, false).unwrap().terms.total
                - p.evaluate(&b, false).unwrap().terms.total)
                / (2.0 * h);
            let g = grad[i];
            ((g - fd).abs() / fd.abs().max(g.abs()).max(1e-6), g, fd)
        }
        let mut worst: f64 = 0.0;
        for i in (0..7).chain(9..18) {
            let (err, g, fd) = fd_error(&problem, &theta, &e.grad, i);
            // Measured worst 7.6e-6 (the 1e-13 cut-off is still a jump, far smaller).
            assert!(err < 5e-5, "θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
            worst = worst.max(err);
        }
        eprintln!("parts: worst relative error {worst:.2e}");
        // Soft targets: one-hot probabilities give the hard loss and gradient exactly; a
        // spread distribution (0.6 on the label, 0.4 on the next part) matches central
        // differences as well.
        let n = crate::parts::PARTS;
        let soft_of = |spread: f32| -> Vec<Vec<f32>> {
            parts
                .labels
                .iter()
                .map(|l| {
                    let mut q = vec![0f32; l.len() * n];
                    for (p, &k) in l.iter().enumerate() {
                        if k > 0 {
                            let k = k as usize - 1;
                            q[p * n + k] = 1.0 - spread;
                            q[p * n + (k + 1) % n] += spread;
                        }
                    }
                    q
                })
                .collect()
        };
        let soft_problem = |q: &TargetParts| {
            Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
                .unwrap()
                .with_parts(q)
                .unwrap()
                .evaluate(&theta, true)
                .unwrap()
        };
        let one_hot = TargetParts { soft: Some(soft_of(0.0)), ..parts.clone() };
        let eh = soft_problem(&one_hot);
        assert!((eh.terms.parts - e.terms.parts).abs() <= 1e-12 * e.terms.parts, "{:?}", eh.terms);
        assert!(eh.grad.iter().zip(&e.grad).all(|(a, b)| (a - b).abs() <= 1e-10 * b.abs().max(1e-6)));
        let spread = TargetParts { soft: Some(soft_of(0.4)), ..parts.clone() };
        let es = soft_problem(&spread);
        assert!(es.terms.parts > e.terms.parts, "a spread target costs more than its arg-max");
        let sp = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
            .unwrap()
            .with_parts(&spread)
            .unwrap();
        for i in [0, 3, 9, 12, 15] {
            let (err, g, fd) = fd_error(&sp, &theta, &es.grad, i);
            assert!(err < 5e-5, "soft θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
        }
        // Probabilities of the wrong length are refused.
        let bad = TargetParts { soft: Some(vec![vec![0.0; 3]; cams.len()]), ..parts.clone() };
        assert!(Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
            .unwrap()
            .with_parts(&bad)
            .is_err());
        // Labels for the wrong number of views are refused.
        let short = TargetParts {
            labels: parts.labels[..1].to_vec(),
            soft: None,
            vertex_logits: parts.vertex_logits.clone(),
        };
        assert!(Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
            .unwrap()
            .with_parts(&short)
            .is_err());
    }

    /// The perceptual term's gradient (candle's autodiff of the parts network, the box
    /// filter's adjoint, the colour blend and the silhouette) against central differences.
    /// The network runs in f32, so the differences use h = 1e-5, only parameters whose
    /// gradient is above 3e-3 are compared, and the tolerance is 2 % (measured: the
    /// translations and scales within 0.1–0.3 %); a wrong path is off by far more.
    #[test]
    fn perceptual_gradients_match_finite_differences() {
        use crate::parts::{net, PartsInfo, PartsModel, PARTS};
        let net = network();
        let template = sphere();
        let (cams, _, masks) = two_view_target(&template, 4);
        let images: Vec<Vec<f64>> = masks
            .iter()
            .map(|m| (0..m.values.len() * 3).map(|k| 0.2 + 0.6 * ((k * 37 % 101) as f64) / 100.0).collect())
            .collect();
        let width = 4;
        let hc = net::hypercolumn_channels(width);
        let dims = 8;
        let parts = PartsModel {
            info: PartsInfo {
                format: "find-parts".into(),
                version: 1,
                size: 16,
                width,
                dims,
                classes: crate::parts::CLASSES,
                vertices: template.vertex_count(),
                faces: template.faces.len(),
                topology: crate::parts::topology_hash(&template),
                weight_coords: 0.0,
                cluster_coords: 1.0,
                seed: 0,
                measures: Default::default(),
            },
            net: net::FeatureNet::new(16, width, 2).unwrap(),
            projection: net::Projection {
                mean: vec![0.0; hc],
                scale: vec![0.3; hc],
                components: (0..dims)
                    .map(|k| (0..hc).map(|i| ((i * 31 + k * 7) % 13) as f32 / 13.0 - 0.5).collect())
                    .collect(),
            },
            head_weight: vec![0.0; PARTS * dims],
            head_bias: vec![0.0; PARTS],
            vertex_logits: Vec::new(),
        };
        let options = ImageFitOptions {
            sigma: 1e-3,
            weight_prior: 0.0,
            weight_silhouette: 0.0,
            weight_anisotropy: 0.0,
            weight_rgb: 0.0,
            light: Light { direction: Some(DVec3::Z), ambient: 1.0, diffuse: 0.0 },
            ..ImageFitOptions::default()
        };
        let problem = Problem::new(&net, &template, Vec3::ZERO, &cams, &masks, None, &options)
            .unwrap()
            .with_images(&images)
            .with_perceptual(&parts)
            .unwrap();
        let codes = CodeSet {
            shape: vec![0.3, -0.2, 0.5, 0.1],
            pose: vec![0.2, 0.4, -0.3],
            texture: vec![0.6, -0.4],
        };
        let reg = Params::from_array([0.004, -0.003, 0.002, 0.05, -0.04, 0.1, 1.02, 0.97, 1.01]);
        let theta = problem.theta(&codes, &reg);
        let e = problem.evaluate(&theta, true).unwrap();
        assert!(e.terms.perceptual > 1e-4, "the term should not vanish: {:?}", e.terms);
        let mut worst: f64 = 0.0;
        let mut checked = 0;
        for i in 9..18 {
            let h = 1e-5;
            let (mut a, mut b) = (theta.clone(), theta.clone());
            a[i] += h;
            b[i] -= h;
            let fd = (problem.evaluate(&a, false).unwrap().terms.total
                - problem.evaluate(&b, false).unwrap().terms.total)
                / (2.0 * h);
            let g = e.grad[i];
            // Below 3e-3 the f32 network's rounding is a few % of the difference (measured:
            // 2.4 % at 1.3e-3, 9 % at 1e-4).
            if g.abs().max(fd.abs()) < 3e-3 {
                continue;
            }
            let err = (g - fd).abs() / fd.abs().max(g.abs());
            assert!(err < 2e-2, "θ[{i}]: analytic {g:.6e} vs fd {fd:.6e} (rel {err:.2e})");
            worst = worst.max(err);
            checked += 1;
        }
        assert!(checked >= 4, "enough parameters with a clear gradient: {checked}");
        eprintln!("perceptual: worst relative error {worst:.2e}");
    }

    /// The prior's value and gradient: at the mean it is 0; one σ along a direction gives
    /// 1/K; its gradient matches differences.
    #[test]
    fn a_downsampled_mask_holds_block_fractions_and_crops_the_remainder() {
        // 7×5, foreground where (i + 2j) % 3 == 0.
        let (w, h) = (7, 5);
        let values: Vec<f64> =
            (0..h).flat_map(|j| (0..w).map(move |i| ((i + 2 * j) % 3 == 0) as u8 as f64)).collect();
        let m = Mask { width: w, height: h, values: values.clone() };
        assert_eq!(m.downsampled(1), m);
        for f in [2, 3] {
            let d = m.downsampled(f);
            assert_eq!((d.width, d.height), (w / f, h / f));
            for j in 0..d.height {
                for i in 0..d.width {
                    let mut sum = 0.0;
                    for y in f * j..f * j + f {
                        for x in f * i..f * i + f {
                            sum += values[y * w + x];
                        }
                    }
                    assert_eq!(d.values[j * d.width + i], sum / (f * f) as f64, "factor {f} at {i}, {j}");
                }
            }
        }
        // The images of a target average the same blocks per channel.
        let rgb: Vec<f64> = values.iter().flat_map(|&v| [v, 1.0 - v, 0.25]).collect();
        let target = ImageTarget {
            cameras: vec![Camera::look_at(7, 5, DVec3::new(0.0, -0.3, 0.0), DVec3::ZERO, DVec3::Z)],
            masks: vec![m.clone()],
            mask_files: Vec::new(),
            images: Some(vec![rgb]),
            parts: None,
        };
        let d = target.downsampled(2);
        let (dm, di) = (&d.masks[0], &d.images.as_ref().unwrap()[0]);
        assert_eq!((d.cameras[0].width, d.cameras[0].height), (3, 2));
        for (k, v) in dm.values.iter().enumerate() {
            assert!(
                (di[3 * k] - v).abs() < 1e-15
                    && (di[3 * k + 1] - (1.0 - v)).abs() < 1e-15
                    && di[3 * k + 2] == 0.25
            );
        }
    }

    #[test]
    fn the_code_prior_is_the_mean_squared_sigma() {
        let d = crate::train::latents::Distribution {
            mean: vec![1.0, 2.0],
            directions: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            stddev: vec![0.5, 2.0],
        };
        let p = KindPrior::of(&d);
        let mut g = vec![0.0; 2];
        assert_eq!(p.add(&[1.0, 2.0], 1.0, &mut g), 0.0);
        let mut g = vec![0.0; 2];
        assert!((p.add(&[1.5, 2.0], 1.0, &mut g) - 0.5).abs() < 1e-12);
        let z = [1.3, 2.7];
        let mut g = vec![0.0; 2];
        p.add(&z, 1.0, &mut g);
        for i in 0..2 {
            let (mut a, mut b) = (z, z);
            a[i] += 1e-6;
            b[i] -= 1e-6;
            let fd = (p.add(&a, 1.0, &mut [0.0; 2]) - p.add(&b, 1.0, &mut [0.0; 2])) / 2e-6;
            assert!((fd - g[i]).abs() < 1e-6, "{i}: {fd} vs {}", g[i]);
        }
    }
}
