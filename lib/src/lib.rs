//! `find`: the library behind the FIND command-line tools.
//!
//! FIND (Foot Implicit Neural Deformation field, Boyne, Charles & Cipolla, BMVC 2022)
//! deforms and colours a template foot mesh with a coordinate-based network. This crate
//! holds all the real work of the `find-*` tools; a binary parses its arguments, calls the
//! library and writes the results.
//!
//! - [`mesh::Mesh`]: the one mesh type (metres, +X heel→toe, +Z up), with optional
//!   colours, normals, per-corner UVs, texture, keypoints and named attributes;
//!   validation, topology, sampling, normals.
//! - [`io`]: OBJ (+MTL, texture), PLY (ascii and binary), NPY.
//! - [`geometry`]: closest points on a mesh (BVH), point-to-surface and Hausdorff distances.
//! - [`remesh`]: quadric edge-collapse decimation and Loop / midpoint subdivision that
//!   carry attributes across, with a map from every new vertex to the input surface.
//! - [`slice`](mod@slice): FIND's scan preprocessing: shin-plane fit, canonical frame, uniform-height
//!   cut, constrained-Delaunay cap with the `cap` face mask.
//! - [`register`]: 9-DoF registration (translation, XYZ Euler rotation, per-axis scale)
//!   of a template to a scan by chamfer distance, FIND's stage 1.
//! - [`render`]: perspective cameras and view sets, a hard rasterizer (silhouette, depth,
//!   normals, face ids, RGB, attribute maps) and the differentiable soft silhouette with
//!   analytic vertex gradients.
//! - [`model`]: the FIND network (candle): config (paper or official variant), encoding,
//!   trunk and the displacement and colour heads; safetensors weights, the official demo
//!   network by conversion.
//! - [`train`]: the training data (Foot3D layout, pose labels, identity keys) and FIND's
//!   three training stages with checkpoints.
//! - [`loss`]: FIND's training losses in candle (chamfer on differentiable surface samples,
//!   cotangent Laplacian and edge length, texture, contrastive on pose codes) and their weights.
//! - [`shapes`]: procedural meshes (cube-spheres, tori, grids, a foot-like closed surface)
//!   for demos, tests and benchmarks.
//! - [`synth`]: Foot3D-like synthetic scans with ground truth (sampled anatomy, the Foot3D
//!   pose vocabulary, implicit surface meshed at an exact face count, open shin cut, UV skin
//!   texture, loose placement) and whole datasets in Foot3D's layout.
//! - [`fit`]: a trained model fitted (network frozen) to a scan (registration, codes, a
//!   detail stage) or to multi-view silhouettes; a fit's output folder; a folder of targets.
//! - [`pca`]: the paper's PCA baseline: built from registered templates, fitted to scans.
//! - [`shape_model`]: one interface over FIND and PCA ([`shape_model::ShapeModel`]) for the
//!   tools that sample or fit either.
//! - [`optim`]: Adam (over candle variables and over `f64` parameters) and SGD with
//!   momentum, one update rule, and the learning-rate schedule.
//! - [`parts`]: the part-based loss's pieces: per-vertex parts, a pixel labeller, labels.
//! - [`eval`]: a prediction against a truth (chamfer, point-to-surface, keypoints,
//!   pictures of the errors), the paper's metrics.
//! - [`units`]: millimetres, centimetres or metres, told from a mesh's size or given.
//! - [`foot`]: a foot found in a mesh from its geometry (pieces, leg cut, sole, heel → toe,
//!   side, the scanner's convention), for scans in any placement.
//! - [`measure`]: foot measurements (lengths, breadths, girths, heights, toe shape) and shoe
//!   sizes from a mesh, landmarks found from the geometry.
//! - [`foot3d`]: Foot3D's conventions (annotation file, keypoint names, pose vocabulary)
//!   shared by `synth` and `train`.
//! - [`seed`]: seeds derived from seeds (SplitMix64), the one home of reproducible draws.
//! - [`error::Error`]: the one error type; messages name the file, the place and the fix.
//!
//! ```
//! use find::mesh::{Mesh, Topology};
//! use glam::Vec3;
//! // A tetrahedron: closed, four faces, Euler characteristic 2.
//! let m = Mesh::new(
//!     vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z],
//!     vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
//! );
//! let t = Topology::of(&m);
//! assert!(t.is_watertight());
//! assert_eq!(t.euler_characteristic(&m), 2);
//! assert!((m.volume() - 1.0 / 6.0).abs() < 1e-9);
//! ```
#![deny(missing_docs)]

pub mod error;
pub mod eval;
pub mod fit;
pub mod foot;
pub mod foot3d;
pub mod geometry;
pub mod io;
pub mod loss;
pub mod measure;
pub mod mesh;
pub mod model;
pub mod optim;
pub mod parts;
pub mod pca;
pub mod register;
pub mod remesh;
pub mod render;
pub mod seed;
pub mod shape_model;
pub mod shapes;
pub mod slice;
pub mod synth;
#[cfg(test)]
pub(crate) mod testing;
pub mod train;
pub mod units;

pub use error::{Error, ErrorKind, Result};
pub use mesh::Mesh;
