//! Reading and writing meshes (OBJ with MTL and texture, PLY ascii/binary) and arrays (NPY).
//!
//! The format is chosen from the file extension (`.obj`, `.ply`, `.npy`); for streams
//! (`-` on the command line) the caller names it with [`MeshFormat`]. Every error names
//! the file and the line (OBJ, ascii PLY) or element (binary PLY: `vertex 1234`,
//! `face 17`) where reading failed.
//!
//! What each format keeps: OBJ carries positions, colours, normals, per-corner UVs, the
//! texture, keypoints (as `# find-keypoint` comments) and the `cap` mask (through FIND's
//! UV convention, when the mesh has UVs); PLY carries all of that except the texture,
//! plus every named per-vertex and per-face attribute. See [`obj`] and [`ply`].

pub mod atomic;
pub mod folder;
pub mod input;
pub mod keypoints;
pub mod names;
pub mod npy;
pub mod obj;
pub mod paths;
pub mod ply;
pub mod sidecar;
pub mod site;
pub mod stl;

pub use atomic::{write_atomic, write_text, Outputs};
/// The `image` crate, whose `RgbImage` holds a [`crate::mesh::Texture`]'s pixels.
pub use image;
pub use keypoints::read_keypoints_csv;
pub use npy::{read_npy, write_npy, NpyArray, NpyData};

mod mesh_files;
pub use mesh_files::*;
