//! Stanford PLY through `ply-rs-bw`: ascii and binary (both endiannesses) read; any
//! encoding written (binary little-endian by default).

use super::PlyEncoding;
use crate::error::Result;
use crate::mesh::Mesh;
use std::io::{BufRead, Write};
use std::path::Path;

/// Reads a PLY file.
pub fn read_ply(path: &Path) -> Result<Mesh> {
    let _ = path;
    unimplemented!("read_ply")
}

/// Reads PLY from a stream.
pub fn read_ply_from(reader: &mut dyn BufRead) -> Result<Mesh> {
    let _ = reader;
    unimplemented!("read_ply_from")
}

/// Writes a PLY file.
pub fn write_ply(path: &Path, mesh: &Mesh, encoding: PlyEncoding) -> Result<()> {
    let _ = (path, mesh, encoding);
    unimplemented!("write_ply")
}

/// Writes PLY to a stream.
pub fn write_ply_to(writer: &mut dyn Write, mesh: &Mesh, encoding: PlyEncoding) -> Result<()> {
    let _ = (writer, mesh, encoding);
    unimplemented!("write_ply_to")
}
