//! FIND's part loss and the refinement of the per-vertex logits through it.
//!
//! The loss (`render-parts.md` §4.1 item 6): per pixel `p`, the soft-blended logits `z_p`
//! of the per-vertex logits (channel 0, the background, held at 0 as FIND overwrites it
//! with `100·[A = 0]` and pixels with `A = 0` do not count), `CE_p = logsumexp(z_p) −
//! z_p[L_p]` against the target label `L_p`, times the soft silhouette `A_p`, summed and
//! scaled (FIND: the mean over pixels). [`masked_cross_entropy`] is the one home of it:
//! fitting (`fit::images`) and the refinement here both call it.
//!
//! The refinement is FIND's own way to the per-vertex logits (`VertexFeaturesModel`): the
//! logits, started from the lifted votes, optimised by Adam on this loss over renders of
//! model feet whose labels come from the parts network — so that the template's logits,
//! rendered on a fitted foot, reproduce what the network says of its images.

use glam::DVec3;

use super::CLASSES;
use crate::error::Result;
use crate::mesh::{Mesh, CAP_ATTRIBUTE};
use crate::render::{BlendOptions, Camera, SoftOptions, SoftRasterizer};

/// The per-pixel targets of the part loss.
#[derive(Debug, Clone, Copy)]
pub enum PartTargets<'a> {
    /// One class per pixel: 0 background, 1…20 a part (FIND's arg-max labels).
    Hard(&'a [u8]),
    /// A distribution over the parts per pixel ([`super::PARTS`] values for parts 1…20,
    /// summing to 1 on the foreground; all 0 on the background): `CE_p = logsumexp(z_p) −
    /// Σ_k q_pk z_pk`, so a pixel the network is unsure of pulls as weakly as it is sure.
    Soft(&'a [f32]),
}

impl PartTargets<'_> {
    /// Pixels covered.
    pub fn len(&self) -> usize {
        match self {
            PartTargets::Hard(l) => l.len(),
            PartTargets::Soft(q) => q.len() / super::PARTS,
        }
    }

    /// Whether there are no pixels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// `scale · Σ_p A_p·CE_p` over a map of [`CLASSES`] logits per pixel; adds `∂/∂A_p =
/// scale·CE_p` into `grad_alpha` and returns the loss with `∂/∂z` (zero in channel 0, held
/// constant; empty unless `grad`).
pub fn masked_cross_entropy(
    map: &[f64],
    transmittance: &[f64],
    targets: PartTargets,
    scale: f64,
    grad_alpha: &mut [f64],
    grad: bool,
) -> (f64, Vec<f64>) {
    let c = CLASSES;
    let mut gmap = if grad { vec![0.0; map.len()] } else { Vec::new() };
    let mut total = 0.0;
    let mut e = [0.0; CLASSES];
    for (p, t) in transmittance.iter().enumerate() {
        let a = 1.0 - t;
        if a <= 0.0 {
            continue;
        }
        let z = &map[p * c..(p + 1) * c];
        let m = z[1..].iter().fold(0.0f64, |m, &v| m.max(v));
        e[0] = (-m).exp();
        let mut sum = e[0];
        for k in 1..c {
            e[k] = (z[k] - m).exp();
            sum += e[k];
        }
        let mut q = [0.0; CLASSES];
        match targets {
            PartTargets::Hard(labels) => q[labels[p] as usize] = 1.0,
            PartTargets::Soft(probs) => {
                let row = &probs[p * (c - 1)..(p + 1) * (c - 1)];
                for k in 1..c {
                    q[k] = row[k - 1] as f64;
                }
            }
        }
        // Channel 0 is held at 0, so a background target adds nothing to Σ q·z.
        let zl: f64 = (1..c).map(|k| q[k] * z[k]).sum();
        let ce = m + sum.ln() - zl;
        total += a * ce;
        grad_alpha[p] += scale * ce;
        if grad {
            // ∂CE/∂z_k = softmax_k − q_k (Σ q = 1 on the foreground; channel 0 is constant).
            for k in 1..c {
                gmap[p * c + k] = scale * a * (e[k] / sum - q[k]);
            }
        }
    }
    (scale * total, gmap)
}

/// One view of the refinement: a foot's mesh, a camera and the network's labels of the
/// foot's picture from it (same size).
pub struct View<'a> {
    /// The foot (template topology, the cap marked).
    pub mesh: &'a Mesh,
    /// The camera.
    pub camera: Camera,
    /// Labels per pixel, 0 background.
    pub labels: Vec<u8>,
}

/// The refinement's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineOptions {
    /// Adam steps (each over every view).
    pub steps: usize,
    /// Adam's rate (logit units).
    pub lr: f64,
    /// σ of the soft silhouette.
    pub sigma: f64,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions { steps: 100, lr: 0.1, sigma: 1e-5 }
    }
}

/// Logits V×[`CLASSES`] (channel 0 kept at 0) refined from `start` on `views`; returns them
/// with the loss at the first and at the last step.
pub fn refine(
    start: &[f64],
    views: &[View],
    options: &RefineOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<(Vec<f64>, f64, f64)> {
    let blend = BlendOptions::default();
    let soft = SoftOptions { sigma: options.sigma, blur_radius: None };
    let rasters: Vec<SoftRasterizer> = views
        .iter()
        .map(|v| {
            let x: Vec<DVec3> = v.mesh.positions.iter().map(|p| p.as_dvec3()).collect();
            let skip = v.mesh.face_mask(CAP_ATTRIBUTE);
            SoftRasterizer::new(&x, &v.mesh.faces, &v.camera, &soft, skip.as_deref())
        })
        .collect::<Result<_>>()?;
    let sils: Vec<_> = rasters.iter().map(|r| r.forward()).collect();
    let mut z = start.to_vec();
    let mut adam = crate::optim::Adam::new(z.len());
    let lr: Vec<f64> = (0..z.len()).map(|i| if i % CLASSES == 0 { 0.0 } else { options.lr }).collect();
    let (mut first, mut last) = (0.0, 0.0);
    for step in 0..=options.steps {
        let mut g = vec![0.0; z.len()];
        let mut loss = 0.0;
        for ((r, s), v) in rasters.iter().zip(&sils).zip(views) {
            let scale = 1.0 / (s.transmittance.len() * views.len()) as f64;
            let mut ga = vec![0.0; s.transmittance.len()];
            let targets = PartTargets::Hard(&v.labels);
            if step < options.steps {
                // One pass over the faces: the blend's map to the loss, its gradient back.
                let mut l = 0.0;
                let ag = r.soft_attributes_with_backward(
                    &z,
                    CLASSES,
                    &[0.0; CLASSES],
                    &blend,
                    true,
                    &mut |map| {
                        let (lv, gm) =
                            masked_cross_entropy(map, &s.transmittance, targets, scale, &mut ga, true);
                        l = lv;
                        Ok(gm)
                    },
                )?;
                loss += l;
                for (a, b) in g.iter_mut().zip(&ag.values) {
                    *a += b;
                }
            } else {
                let map = r.soft_attributes(&z, CLASSES, &[0.0; CLASSES], &blend)?;
                loss += masked_cross_entropy(&map, &s.transmittance, targets, scale, &mut ga, false).0;
            }
        }
        if step == 0 {
            first = loss;
        }
        last = loss;
        if step < options.steps {
            adam.step(&mut z, &g, &lr);
        }
        progress(step + 1, options.steps + 1);
    }
    Ok((z, first, last))
}
