//! Meshes in and out by format ([`MeshFormat`]): read leniently (attribute problems as
//! [`Warning`]s) or strictly, from files, streams or stdin; written atomically or staged.

use super::{input, obj, ply, stl, Outputs};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use std::io::{BufRead, Write};
use std::path::Path;

/// A mesh file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ (with MTL and texture beside it when the mesh has one).
    Obj,
    /// Stanford PLY; written as binary little-endian unless [`PlyEncoding`] says otherwise.
    Ply,
    /// STL (read binary or ASCII, written binary): triangles only, corners welded on read.
    Stl,
}

/// How a PLY file is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyEncoding {
    /// Text.
    Ascii,
    /// Binary, little-endian (the default for writing).
    #[default]
    BinaryLittleEndian,
    /// Binary, big-endian.
    BinaryBigEndian,
}

impl MeshFormat {
    /// The format a path's extension names (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("obj") => Ok(MeshFormat::Obj),
            Some("ply") => Ok(MeshFormat::Ply),
            Some("stl") => Ok(MeshFormat::Stl),
            _ => Err(Error::invalid_argument("cannot tell the mesh format from the file name")
                .with_path(path)
                .with_fix("use a .obj, .ply or .stl extension, or name the format with --format")),
        }
    }

    /// Parses `obj` or `ply` (case-insensitive).
    pub fn from_name(name: &str) -> Result<Self> {
        match name.to_ascii_lowercase().as_str() {
            "obj" => Ok(MeshFormat::Obj),
            "ply" => Ok(MeshFormat::Ply),
            "stl" => Ok(MeshFormat::Stl),
            _ => Err(Error::invalid_argument(format!("unknown mesh format '{name}'"))
                .with_fix("use obj, ply or stl")),
        }
    }
}

/// A problem in an attribute that a lenient read got past: what was dropped, and where.
/// Geometry is never dropped: a bad vertex index, truncated data or a non-finite position
/// stay errors.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    /// Where in the file (`line 12`), when one place is to blame.
    pub place: Option<String>,
    /// What was wrong and what was dropped.
    pub message: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.place {
            Some(p) => write!(f, "{p}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

/// Like [`read_mesh`], but lenient with attributes: a missing MTL or texture file,
/// texture-coordinate or normal indices past the file's coordinates, a non-finite vertex
/// colour, a face line with fewer than three corners, values past the end of an ASCII PLY
/// record — each drops the attribute (or the line) and adds a [`Warning`], where
/// [`read_mesh`] fails. The tools read this way unless told `--strict`.
pub fn read_mesh_lenient(path: &Path) -> Result<(Mesh, Vec<Warning>)> {
    let (mesh, warnings) = match MeshFormat::from_path(path)? {
        MeshFormat::Obj => obj::read_obj_with(path, true)?,
        MeshFormat::Ply => ply::read_ply_with(path, true)?,
        MeshFormat::Stl => (stl::read_stl(path)?, Vec::new()),
    };
    mesh.validate().map_err(|e| e.with_path(path))?;
    Ok((mesh, warnings))
}

/// [`read_mesh_from`], lenient as [`read_mesh_lenient`].
pub fn read_mesh_from_lenient(
    reader: &mut dyn BufRead,
    format: MeshFormat,
    name: &Path,
) -> Result<(Mesh, Vec<Warning>)> {
    let bytes = input::read_stream(reader, format).map_err(|e| e.with_path(name))?;
    parse_mesh(&bytes, format, true, name)
}

/// Reads the mesh file at `path` in `format`, whatever its extension (an OBJ so read has no
/// folder for an MTL, as from a stream), lenient with attributes when `lenient`. A regular
/// file is read whole, anything else (a FIFO, a device) as a bounded stream
/// ([`input::read_file`]).
pub fn read_mesh_as(path: &Path, format: MeshFormat, lenient: bool) -> Result<(Mesh, Vec<Warning>)> {
    let bytes = input::read_file(path, format)?;
    parse_mesh(&bytes, format, lenient, path)
}

/// How the tools and the package read a mesh file: in `format` when given (whatever its
/// extension, [`read_mesh_as`]), else by its extension; `strict` fails on a problem in an
/// attribute ([`read_mesh`]), otherwise the attribute is dropped and a [`Warning`] returned
/// ([`read_mesh_lenient`]).
pub fn read_mesh_file(path: &Path, format: Option<MeshFormat>, strict: bool) -> Result<(Mesh, Vec<Warning>)> {
    match (format, strict) {
        (Some(f), _) => read_mesh_as(path, f, !strict),
        (None, true) => Ok((read_mesh(path)?, Vec::new())),
        (None, false) => read_mesh_lenient(path),
    }
}

/// [`read_mesh_file`] from a stream (stdin, bytes) in `format`; `name` is used in messages.
pub fn read_mesh_stream(
    reader: &mut dyn BufRead,
    format: MeshFormat,
    name: &Path,
    strict: bool,
) -> Result<(Mesh, Vec<Warning>)> {
    if strict {
        Ok((read_mesh_from(reader, format, name)?, Vec::new()))
    } else {
        read_mesh_from_lenient(reader, format, name)
    }
}

/// A mesh in `format` from its bytes, validated; `name` is used in error messages.
fn parse_mesh(bytes: &[u8], format: MeshFormat, lenient: bool, name: &Path) -> Result<(Mesh, Vec<Warning>)> {
    let (mesh, warnings) = match format {
        MeshFormat::Obj => obj::parse_obj_with(bytes, None, lenient),
        MeshFormat::Ply => ply::parse_ply_with(bytes, lenient),
        MeshFormat::Stl => stl::parse_stl(bytes).map(|m| (m, Vec::new())),
    }
    .map_err(|e| e.with_path(name))?;
    mesh.validate().map_err(|e| e.with_path(name))?;
    Ok((mesh, warnings))
}

/// Reads a mesh from a file, choosing the format from its extension. OBJ files load their
/// MTL and its `map_Kd` texture (resolved against the OBJ's folder) when present.
/// The mesh is validated: out-of-range indices and non-finite values are errors.
pub fn read_mesh(path: &Path) -> Result<Mesh> {
    let mesh = match MeshFormat::from_path(path)? {
        MeshFormat::Obj => obj::read_obj(path)?,
        MeshFormat::Ply => ply::read_ply(path)?,
        MeshFormat::Stl => stl::read_stl(path)?,
    };
    mesh.validate().map_err(|e| e.with_path(path))?;
    Ok(mesh)
}

/// Reads a mesh from a stream in `format`; `name` is used in error messages. An OBJ read
/// from a stream has no folder to find an MTL in, so it loads without texture. At most
/// [`input::STREAM_LIMIT`] bytes are read, checked as they come ([`input::read_stream`]).
pub fn read_mesh_from(reader: &mut dyn BufRead, format: MeshFormat, name: &Path) -> Result<Mesh> {
    let bytes = input::read_stream(reader, format).map_err(|e| e.with_path(name))?;
    parse_mesh(&bytes, format, false, name).map(|(m, _)| m)
}

/// Writes a mesh to a file, choosing the format from its extension. PLY is written as
/// binary little-endian, STL binary. An OBJ with a texture also writes `<stem>.mtl` and the
/// texture image (PNG) beside it, named from the OBJ's stem; a PLY with a texture writes
/// `<stem>.png`, named by its `TextureFile` comment.
pub fn write_mesh(path: &Path, mesh: &Mesh) -> Result<()> {
    write_mesh_as(path, mesh, MeshFormat::from_path(path)?, PlyEncoding::BinaryLittleEndian)
}

/// Stages a mesh at `path` in `outputs` (an OBJ with its MTL and texture), to be renamed
/// into place when `outputs` commits.
pub fn stage_mesh(outputs: &mut Outputs, path: &Path, format: MeshFormat, mesh: &Mesh) -> Result<()> {
    match format {
        MeshFormat::Obj => obj::stage_obj(outputs, path, mesh),
        MeshFormat::Ply => ply::stage_ply(outputs, path, mesh, PlyEncoding::BinaryLittleEndian),
        MeshFormat::Stl => outputs.stage(path, |tmp| stl::write_stl(tmp, mesh)),
    }
    .map_err(|e| e.with_path(path))
}

/// Writes a mesh to a file in `format` with a PLY `encoding` (ignored for OBJ).
pub fn write_mesh_as(path: &Path, mesh: &Mesh, format: MeshFormat, encoding: PlyEncoding) -> Result<()> {
    match format {
        MeshFormat::Obj => obj::write_obj(path, mesh),
        MeshFormat::Ply => ply::write_ply(path, mesh, encoding),
        MeshFormat::Stl => stl::write_stl(path, mesh),
    }
    .map_err(|e| e.with_path(path))
}

/// Writes a mesh to a stream in `format` (OBJ without MTL or texture; PLY binary
/// little-endian).
pub fn write_mesh_to(writer: &mut dyn Write, format: MeshFormat, mesh: &Mesh) -> Result<()> {
    match format {
        MeshFormat::Obj => obj::write_obj_to(writer, mesh, None),
        MeshFormat::Ply => ply::write_ply_to(writer, mesh, PlyEncoding::BinaryLittleEndian),
        MeshFormat::Stl => stl::write_stl_to(writer, mesh),
    }
}
