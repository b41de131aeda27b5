//! `find-synth`'s generator: Foot3D-like synthetic left-foot scans with known ground truth.
//!
//! A subject ([`identity::Identity`], [`texture::TextureParams`]) is sampled with realistic
//! correlations; each scan poses it ([`pose`]) and evaluates the posed implicit surface
//! ([`anatomy::Foot`]), meshes it by marching tetrahedra in a narrow band ([`mesher`]),
//! cuts the leg with a tilted plane (left open), decimates to the requested face count
//! (QEM, [`crate::remesh`]), adds scanner-like noise and optional holes, bakes a UV texture
//! and places the foot loosely in space. [`scan`] does one scan in memory; [`write_dataset`]
//! writes Foot3D's layout (`NNNN/S/NNNN-S.obj` + `.mtl` + `.png`) and one `annotations.json`.
//!
//! ```
//! use find::synth::{scan, template_identity, Pose, ScanOptions};
//! let s = scan(&template_identity(), &find::synth::texture::sample_texture(&mut rand::SeedableRng::seed_from_u64(1)),
//!     &Pose::t_pose(), &ScanOptions { faces: 3000, texture_size: Some(256), ..ScanOptions::default() }, 7).unwrap();
//! assert_eq!(s.mesh.face_count(), 3000);
//! assert_eq!(find::mesh::boundary_loops(&s.mesh).len(), 1); // open at the shin only
//! ```

pub mod anatomy;
pub mod dataset;
pub mod dimensions;
pub mod identity;
pub mod mesher;
pub mod pose;
pub mod realism;
pub mod scanner;
pub mod sdf;
pub mod template;
pub mod texture;

pub use dataset::{slice_dataset, write_dataset, DatasetOptions, DatasetSummary, KEYPOINT_LABELS};
pub use identity::{sample_identity, template_identity, Identity, Sex, ToeType};
pub use pose::{pose_code, JointAngles, Pose};
pub use scanner::{Extras, Scanner};
pub use template::{template, SOLE_ATTRIBUTE};
pub use texture::TextureParams;

/// The generator's version, written into every annotation.
pub const VERSION: &str = "1.0.0";

/// Faces of a scan by default: Foot3D's scans have about 100K.
pub const DEFAULT_FACES: usize = 100_000;

mod scan;
pub use scan::*;
