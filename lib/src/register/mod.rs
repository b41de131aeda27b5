//! 9-DoF registration of a template mesh to a scan by chamfer distance: FIND's stage 1,
//! and everyday preprocessing for folders of scans.
//!
//! The template is moved by nine parameters `[tx, ty, tz, rx, ry, rz, sx, sy, sz]`
//! (translation, XYZ Euler angles, per-axis scale; [`params`] says exactly how, in the
//! official code's row-vector convention by default) to minimise the chamfer distance
//! ([`crate::geometry::chamfer`]) between area-weighted samples of the moved template and of the scan:
//!
//! - every step draws fresh samples ([`RegisterOptions::samples`] per side, 5000 as in the
//!   official code, seeded) on the moved template and on the scan, finds nearest
//!   neighbours both ways with KD-trees, and computes the gradient of the chamfer with
//!   respect to the nine parameters in closed form with the pairs held fixed (the same
//!   gradient autodiff gives through PyTorch3D's `chamfer_distance`, whose `knn` indices
//!   carry no gradient; face areas for sampling carry none either);
//! - the update is Adam or SGD with momentum ([`crate::optim`]);
//! - a robust initialisation ([`init`]: centroids, principal axes, axis flips and swaps,
//!   a short refinement of the best few candidates) makes arbitrary starting rotations
//!   converge.
//!
//! A sample `x = w₀a + w₁b + w₂c` on a face of the moved template is the moved image of
//! the template-space point `p = w₀a₀ + w₁b₀ + w₂c₀` (the transform is affine), so with
//! `p' = M (s ⊙ p) + t` and `g = ∂L/∂x` per sample:
//!
//! ```text
//! ∂L/∂t  = Σ g
//! ∂L/∂sₖ = Σₐ Mₐₖ Hₐₖ                 with H = Σ g pᵀ
//! ∂L/∂rⱼ = Σₐ,ᵦ (H diag(s))ₐᵦ (∂M/∂rⱼ)ₐᵦ
//! ```

pub mod init;
pub mod jobs;
pub mod nonrigid;
pub mod params;

pub use crate::geometry::chamfer::{self, Chamfer, ChamferOptions, Distance};
pub use crate::optim::{OptimiserKind, Schedule};
pub use params::{Convention, Params};

mod rigid;
pub use rigid::*;
