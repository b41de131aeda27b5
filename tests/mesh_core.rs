//! The mesh core on procedural meshes: topology and measures against trimesh.
