//! The PCA shape model, the paper's baseline (Table 1; `../shared/reference/find-code.md`
//! §9.1): a mean shape on the template's vertices plus a linear combination of principal
//! components, `X(z) = mean + Σ_b z_b · c_b`, under the same 9-DoF registration as FIND,
//! with a flat 0.5 grey colour. The components are scaled by their standard deviations, so a
//! coefficient of 1 is one σ along its direction and the training coefficients are about
//! N(0, 1) (the official `PCAModel` stores the variances but does not scale by them; with
//! unit-σ coefficients a prior is simply `‖z‖²`).
//!
//! Built ([`build`]) from registered templates: the template is registered to each training
//! scan (9 DoF, [`crate::register::register`], as FIND's stage 1), deformed onto the scan
//! with weak nearest-point correspondences ([`crate::register::nonrigid`]; FIND's PCA used
//! FoldingNet correspondences, which we do not have), and mapped back through the inverse
//! registration, so the components hold what 9 DoF cannot explain, as FIND's displacements
//! do. Fitted to scans by [`fit::fit_scan`].
//!
//! ```text
//! MODEL/pca.json          kind "pca", counts, the training scans, variances, build options
//! MODEL/template.ply      the template (faces, cap and sole masks, keypoints)
//! MODEL/mean.npy          float32 [V, 3]     the mean shape, template frame
//! MODEL/components.npy    float32 [B, V, 3]  the components, each scaled by its σ
//! MODEL/stddev.npy        float32 [B]        σ of each component, metres (RMS over 3V coordinates × √(3V))
//! MODEL/shape.npy         float32 [N, B]     the training scans' coefficients
//! MODEL/registration.npy  float32 [N, 9]     their registrations (official order, row vectors)
//! ```

pub mod fit;

mod build;
mod model;
pub use build::*;
pub use model::*;

#[cfg(test)]
mod tests;
