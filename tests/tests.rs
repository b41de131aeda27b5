//! Integration tests: the library against independent implementations (numpy, trimesh,
//! pymeshlab in the test venv) and the binaries driven as a user would.

mod util;

// Mesh core on real and procedural meshes.
mod mesh_core;

// Quadric edge-collapse decimation against pymeshlab on procedural meshes and the FIND template.
mod decimate;
