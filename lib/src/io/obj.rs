//! Wavefront OBJ with MTL: read with `tobj` (positions, `v x y z r g b` colours, per-corner
//! UVs and normals, polygons triangulated), written by hand (tobj has no writer).

use crate::error::Result;
use crate::mesh::Mesh;
use std::io::{BufRead, Write};
use std::path::Path;

/// Reads an OBJ file and, when it names one, its MTL and `map_Kd` texture.
pub fn read_obj(path: &Path) -> Result<Mesh> {
    let _ = path;
    unimplemented!("read_obj")
}

/// Reads OBJ text from a stream; `folder` is where an `mtllib` would be looked for (`None`: ignored).
pub fn read_obj_from(reader: &mut dyn BufRead, folder: Option<&Path>) -> Result<Mesh> {
    let _ = (reader, folder);
    unimplemented!("read_obj_from")
}

/// Writes an OBJ file, plus its MTL and texture PNG beside it when the mesh has a texture.
pub fn write_obj(path: &Path, mesh: &Mesh) -> Result<()> {
    let _ = (path, mesh);
    unimplemented!("write_obj")
}

/// Writes OBJ text; `mtllib` names the MTL file to reference (`None`: no material).
pub fn write_obj_to(writer: &mut dyn Write, mesh: &Mesh, mtllib: Option<&str>) -> Result<()> {
    let _ = (writer, mesh, mtllib);
    unimplemented!("write_obj_to")
}

/// Writes an OBJ to `path` whose MTL and texture are named after `name_as` (used to write
/// a temporary file that is renamed to `name_as` afterwards). The MTL and texture are
/// written beside `name_as`.
pub fn write_obj_named(path: &Path, name_as: &Path, mesh: &Mesh) -> Result<()> {
    let _ = (path, name_as, mesh);
    unimplemented!("write_obj_named")
}
