//! The image fit's problem: everything fixed during a fit, and the loss with its analytic
//! gradient at any parameter vector (the codes and the registration), the perceptual term
//! and the hard-silhouette IoU.

use candle_core::{DType, Tensor, Var};
use glam::{DVec3, Vec3};

use super::options::*;
use super::target::*;
use crate::error::{Error, Result};
use crate::mesh::{Mesh, CAP_ATTRIBUTE};
use crate::model::latents::KindPrior;
use crate::model::{CodeSet, TrainedModel};
use crate::model::{Head, Network, Prepared};
use crate::optim::Adam;
use crate::register::{Convention, Params};
use crate::render::raster::rasterize;
use crate::render::{BlendOptions, Camera, Light, SoftOptions, SoftRasterizer};

/// A start after its probe steps: its loss, where it got to, its optimiser and log.
pub(super) struct Probed {
    pub(super) loss: f64,
    pub(super) theta: Vec<f64>,
    pub(super) adam: Adam,
    pub(super) log: Vec<ImageLogRow>,
    pub(super) index: usize,
}

pub(super) fn check_gradient(e: &Evaluation, step: usize) -> Result<()> {
    if e.grad.iter().any(|g| !g.is_finite()) {
        return Err(Error::invalid_data(format!("the gradient is not finite at step {}", step + 1))
            .with_fix("check the cameras and masks; try a larger --sigma"));
    }
    Ok(())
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
    pub(super) fn term(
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
pub(super) struct ImageTerms {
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
    /// The template's trunk features prepared for each head (computed once: the trunk
    /// does not see the codes).
    features: [Prepared; 2],
    dtype: DType,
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
    /// The network's outputs at the last held codes ([`Problem::evaluate_held`]): the
    /// codes, the displacements and the colours (when fitted).
    held: std::sync::Mutex<Option<HeldOutputs>>,
}

/// The network's outputs at codes that do not change (a registration-only step).
struct HeldOutputs {
    codes: Vec<f64>,
    displacement: Tensor,
    colour: Option<Tensor>,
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
        latents: Option<&crate::model::latents::Latents>,
        options: &ImageFitOptions,
    ) -> Result<Problem<'a>> {
        let c = network.config();
        let dtype = network.dtype();
        let flat: Vec<f64> =
            template.positions.iter().flat_map(|p| (*p - input_offset).as_dvec3().to_array()).collect();
        let points = Tensor::from_vec(flat, (template.positions.len(), 3), &candle_core::Device::Cpu)?
            .to_dtype(dtype)?;
        let g = network.feature(&points)?.detach();
        let features = [network.prepare(Head::Displacement, &g)?, network.prepare(Head::Colour, &g)?];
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
            dtype,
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
            held: std::sync::Mutex::new(None),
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

    pub(super) fn codes_len(&self) -> usize {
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
    pub(super) fn vars(&self, theta: &[f64]) -> Result<Vec<Var>> {
        let dtype = self.dtype;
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
    pub(super) fn displacement(&self, theta: &[f64]) -> Result<(Tensor, Vec<Var>)> {
        let vars = self.vars(theta)?;
        let pose = (self.sizes[1] > 0).then(|| vars[1].as_tensor());
        let d = self.network.displacement_prepared(&self.features[0], vars[0].as_tensor(), pose)?;
        Ok((d, vars))
    }

    /// Displaced template points `P = T + D` (template frame).
    pub(super) fn displaced(&self, d: &Tensor) -> Result<Vec<DVec3>> {
        let d = d.to_dtype(DType::F64)?.to_vec2::<f64>()?;
        Ok(self.template.iter().zip(&d).map(|(t, d)| *t + DVec3::new(d[0], d[1], d[2])).collect())
    }

    /// `P` at the codes of `θ`.
    pub(super) fn points(&self, theta: &[f64]) -> Result<Vec<DVec3>> {
        self.displaced(&self.displacement(theta)?.0)
    }

    /// World positions `F (M (s ⊙ P) + t)` (`F` the mirror of a right foot).
    pub(super) fn world(&self, p: &[DVec3], reg: &Params) -> Vec<DVec3> {
        let m = reg.linear(Convention::RowVector);
        let f = if self.mirror { DVec3::new(1.0, -1.0, 1.0) } else { DVec3::ONE };
        p.iter().map(|q| (m * (reg.scale * *q) + reg.translation) * f).collect()
    }

    /// The loss at `θ`; with `grad`, also `∂L/∂θ`.
    pub fn evaluate(&self, theta: &[f64], grad: bool) -> Result<Evaluation> {
        self.evaluate_with(theta, grad, true)
    }

    /// The loss at `θ` and its gradient with respect to the registration only, the codes
    /// held (a registration-only step): the network runs once for codes that do not change
    /// between calls and never backward; the codes' entries of the gradient are 0. The
    /// loss is [`Problem::evaluate`]'s, and so is the registration's gradient.
    pub fn evaluate_held(&self, theta: &[f64]) -> Result<Evaluation> {
        self.evaluate_with(theta, true, false)
    }

    /// The network's displacements and colours (when fitted) at the codes of `θ`, held:
    /// from the last call's when the codes are the same.
    fn held_outputs(&self, theta: &[f64]) -> Result<(Tensor, Option<Tensor>)> {
        let codes = &theta[..self.codes_len()];
        let mut held = self.held.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(h) = held.as_ref().filter(|h| h.codes == codes) {
            return Ok((h.displacement.clone(), h.colour.clone()));
        }
        let (d, colour) = self.network_outputs(theta)?;
        let (d, colour) = (d.detach(), colour.map(|c| c.detach()));
        *held = Some(HeldOutputs { codes: codes.to_vec(), displacement: d.clone(), colour: colour.clone() });
        Ok((d, colour))
    }

    /// Both heads when colours are fitted, else the displacement head alone, at the codes
    /// of `θ` as variables.
    fn network_outputs_vars(&self, theta: &[f64]) -> Result<(Tensor, Option<Tensor>, Vec<Var>)> {
        match self.images {
            Some(_) => {
                let vars = self.vars(theta)?;
                let pose = (self.sizes[1] > 0).then(|| vars[1].as_tensor());
                let (d, c) = self.heads(&vars, pose)?;
                Ok((d, Some(c), vars))
            }
            None => {
                let (d, vars) = self.displacement(theta)?;
                Ok((d, None, vars))
            }
        }
    }

    /// Both heads at the code variables `vars` (shape, pose, texture): displacements and
    /// colours.
    fn heads(&self, vars: &[Var], pose: Option<&Tensor>) -> Result<(Tensor, Tensor)> {
        let d = self.network.displacement_prepared(&self.features[0], vars[0].as_tensor(), pose)?;
        let c = self.network.colour_prepared(&self.features[1], vars[2].as_tensor())?;
        Ok((d, c))
    }

    fn network_outputs(&self, theta: &[f64]) -> Result<(Tensor, Option<Tensor>)> {
        self.network_outputs_vars(theta).map(|(d, c, _)| (d, c))
    }

    fn evaluate_with(&self, theta: &[f64], grad: bool, code_grad: bool) -> Result<Evaluation> {
        assert_eq!(theta.len(), self.len(), "θ has the problem's length");
        let (d, colour, vars) = if code_grad {
            self.network_outputs_vars(theta)?
        } else {
            let (d, c) = self.held_outputs(theta)?;
            (d, c, Vec::new())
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
            // ∂L/∂z through the heads: the surrogate Σ D · ∂L/∂P (not when the codes are held:
            // their entries are 0).
            if code_grad {
                let dtype = self.dtype;
                let gpt = Tensor::from_vec(gp, (p.len(), 3), &candle_core::Device::Cpu)?.to_dtype(dtype)?;
                let mut surrogate = (&d * &gpt)?.sum_all()?;
                if let Some(c) = &colour {
                    let gc = Tensor::from_vec(g_albedo, (p.len(), 3), &candle_core::Device::Cpu)?
                        .to_dtype(dtype)?;
                    surrogate = (surrogate + (c * &gc)?.sum_all()?)?;
                }
                let grads = surrogate.backward()?;
                let mut at = 0;
                for (k, len) in self.sizes.iter().enumerate() {
                    if *len > 0 {
                        if let Some(g) = grads.get(vars[k].as_tensor()) {
                            let g = g.to_dtype(DType::F64)?.to_vec1::<f64>()?;
                            for (acc, v) in gcodes[at..at + len].iter_mut().zip(g) {
                                *acc += v;
                            }
                        }
                    }
                    at += len;
                }
            } else {
                gcodes.fill(0.0);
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
    pub(super) fn image_terms(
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
    pub(super) fn part_loss(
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
        let (displacement, colour) = self.heads(&vars, pose)?;
        let p = self.displaced(&displacement)?;
        let colours: Vec<Vec3> = colour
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
            crate::mesh::mirror_y(&mut mesh);
        }
        Ok(mesh)
    }

    /// Hard silhouettes (cap left out) of the mesh at world positions `x`, per camera.
    pub(super) fn hard(&self, x: &[DVec3]) -> Result<Vec<Vec<f32>>> {
        let pos: Vec<Vec3> = x.iter().map(|p| p.as_vec3()).collect();
        self.cameras
            .iter()
            .map(|c| Ok(rasterize(&pos, &self.faces, c, self.skip.as_deref())?.silhouette()))
            .collect()
    }

    /// Mean hard IoU of the mesh at world positions `x` against the masks, and each view's.
    pub(super) fn hard_iou(&self, x: &[DVec3]) -> Result<(f64, Vec<f64>, Vec<Vec<f32>>)> {
        let sils = self.hard(x)?;
        let ious: Vec<f64> = sils.iter().zip(self.masks).map(|(s, m)| iou(s, &m.values)).collect();
        Ok((ious.iter().sum::<f64>() / ious.len() as f64, ious, sils))
    }

    /// The registration start from the masks alone, at the codes of `theta`: every rotation
    /// of a 30° grid, the mean foot's centroid put on the masks' centre
    /// ([`super::start::foreground_centre`]), scaled and shifted once to the masks' area and
    /// centroids and scored by the mean hard IoU; the best few aligned twice more. Returns
    /// the best start, its IoU and how many starts were scored.
    pub(super) fn search_start(&self, theta: &[f64], keep: usize) -> Result<(Vec<(Params, f64)>, usize)> {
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
    pub(super) fn aligned(&self, p: &[DVec3], pbar: DVec3, reg: &Params, rounds: usize) -> Result<Params> {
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
pub(super) fn iou(s: &[f32], m: &[f64]) -> f64 {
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
pub(super) fn model_problem<'a>(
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
