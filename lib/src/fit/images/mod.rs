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
//! ([`crate::render::SoftRasterizer::backward`]) go through the registration by hand (`X = M (s ⊙ P) + t`,
//! [`crate::register::Params::linear_derivatives`]) and into the network through the surrogate
//! `Σ D · (∂L/∂P)`, whose candle gradient with respect to the codes is `∂L/∂z`. The trunk
//! does not see the codes, so its features for the template are computed once per fit
//! ([`crate::model::Network::heads`]), and the backward pass runs through the heads only — never into
//! the weights. Verified against finite differences end to end (codes and registration →
//! loss) on an f64 network (tests below).
//!
//! Frames: the registration maps the template file's coordinates, displaced by the
//! network, into the cameras' frame: `X = M (s ⊙ (T + D)) + t` in the row-vector
//! convention of `find-register` (the identity leaves the model in the template's frame);
//! a right foot is mirrored in y after it.
//!
//! The start ([`Start::Search`], [`start`]): every orientation on a 30° grid, the
//! mean foot put on the masks' centre, scaled to their area and shifted onto their
//! centroids, scored by the hard-silhouette IoU; the best distinct few aligned further. A
//! registration-only stage runs from each of them, the lowest loss goes on, then
//! everything together.
//!
//! - [`target`]: the masks, images and part labels per camera;
//! - [`options`]: the options, starts, loss terms, log rows, events and result;
//! - [`problem`]: the loss and its gradient;
//! - [`run`]: the optimisation ([`fit_images`], [`score_meshes`]);
//! - [`mod@overlay`]: pictures of a fit against its target;
//! - [`start`]: where a foot is from its masks alone.

pub mod options;
pub mod overlay;
pub mod problem;
pub mod run;
pub mod start;
pub mod target;
#[cfg(test)]
mod tests;

pub use options::{
    Coarse, FitEvent, ImageFit, ImageFitOptions, ImageLogRow, Level, Start, StartScore, Terms, ViewScore,
    AUTO_COARSE_SIDE, AUTO_COARSE_UNTIL, AUTO_FULL_FROM, AUTO_SIDE, PROBE_STEPS,
};
pub use overlay::{overlay, overlay_sheet, part_overlay};
pub use problem::{Evaluation, Perceptual, Problem};
pub use run::{fit_images, score_meshes};
pub use target::{ImageTarget, Mask, TargetParts};
