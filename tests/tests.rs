//! Integration tests: the library against independent implementations (numpy, trimesh,
//! pymeshlab in the test venv) and the binaries driven as a user would.

mod util;

// Mesh core on real and procedural meshes.
mod mesh_core;

// Registration of a template to scans (library and find-register).
mod register;

// The binaries: exit codes, pipes, errors, atomic outputs.
mod cli;
