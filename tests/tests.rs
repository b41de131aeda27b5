//! Integration tests: the library against independent implementations (numpy, trimesh,
//! pymeshlab in the test venv) and the binaries driven as a user would.

mod util;

// Mesh core on real and procedural meshes.
mod mesh_core;

// Mesh and array I/O: round trips, numpy/trimesh/pymeshlab cross-checks, the FIND template.
mod io;
