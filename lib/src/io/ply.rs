//! Stanford PLY: ascii and binary (both endiannesses) read; any encoding written (binary
//! little-endian by default).
//!
//! The header is parsed and written by `ply-rs-bw`. The payload (the element data after
//! `end_header`) is read and written by hand from the parsed header: `ply-rs-bw` hands
//! every element over property by property, as a map (`DefaultElement`) or through
//! `PropertyAccess` calls keyed by property name, with a heap-allocated `Vec` per face
//! list, which makes reading a 100K-face mesh several times slower than trimesh's numpy
//! path; here each property is resolved to its destination once per file, and the loop
//! over elements reads fixed-size values straight from the bytes. Doing the ascii payload
//! here too gives one code path whose errors name the line and the element.
//!
//! # What is read
//!
//! - `vertex`: `x y z` (float or double); `nx ny nz`; colours `red green blue [alpha]`
//!   (uchar in 0–255, ushort in 0–65535, or float in 0–1; alpha is dropped); per-vertex
//!   UVs `s t`, `u v`, `texture_u texture_v` or `texture_s texture_t`, turned into
//!   per-corner [`Mesh::uvs`] indexed by vertex.
//! - `face`: `vertex_indices` or `vertex_index` (any integer list type; polygons are
//!   fan-triangulated and their attributes copied to every triangle); MeshLab's per-corner
//!   `texcoord` float list (u, v per corner), whose distinct values form the UV table.
//! - Every other scalar property of `vertex` and `face` becomes a named attribute:
//!   float and double → f32, uchar → u8, the other integers → i32 (a uint above
//!   2³¹ − 1 is an error). Properties named `name_0`, `name_1`, … of one type become one
//!   attribute `name` with `dim` components. List properties other than the above and
//!   other elements (`edge`, `material`, …) are skipped.
//! - Header comments `comment find-keypoint <vertex> <name>` become [`Mesh::keypoints`].
//! - `comment TextureFile <name>` (MeshLab's convention): the texture image, read from
//!   beside the file by [`read_ply`] (not from a stream), when the mesh has UVs.
//!
//! # What is written
//!
//! `x y z` float, `nx ny nz` float, `red green blue` uchar (colours are rounded to
//! 1/255), UVs as per-vertex `s t` when every vertex has one UV, else as a per-corner
//! `texcoord` list, with the texture as `<stem>.png` and `comment TextureFile` by
//! [`write_ply`]. UVs are left out when no texture is written with them and the mesh has
//! vertex colours: viewers (trimesh) show a PLY with UVs as textured, grey without its
//! image, instead of its colours; `vertex_indices` as `list uchar int`; every attribute as a float, int
//! or uchar property (`name_0 … name_{dim−1}` for `dim > 1`); keypoints as comments.

use super::obj::{check_keypoint_name, KEYPOINT_COMMENT};
use super::PlyEncoding;
use crate::error::{Error, Result};
use crate::mesh::{Attribute, AttributeValues, Mesh, Uvs};
use glam::Vec2;
use ply_rs_bw::parser::{Parser as HeaderParser, Reader as HeaderReader};
use ply_rs_bw::ply::{
    Addable, DefaultElement, ElementDef, Encoding, Header, PropertyDef, PropertyType, ScalarType,
};
use std::io::{BufRead, Write};
use std::path::Path;

/// Reads a PLY file.
pub fn read_ply(path: &Path) -> Result<Mesh> {
    read_ply_with(path, false).map(|(m, _)| m)
}

/// [`read_ply`], lenient when `lenient`: values past the end of an ASCII record (MeshLab
/// writes some) are skipped with a warning instead of failing the file.
pub fn read_ply_with(path: &Path, lenient: bool) -> Result<(Mesh, Vec<super::Warning>)> {
    let bytes = super::input::read_file(path, super::MeshFormat::Ply)?;
    let (mut mesh, mut warnings) = parse_ply_with(&bytes, lenient).map_err(|e| e.with_path(path))?;
    if let (Some(name), Some(_)) = (texture_file(&bytes), &mesh.uvs) {
        let folder = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let texture = crate::io::names::join(folder, &name, crate::io::names::Name::Relative, "TextureFile");
        // A FIFO, device or folder is refused even by a lenient read (never opened).
        if let Ok(p) = &texture {
            crate::io::names::ensure_regular(p, "TextureFile").map_err(|e| e.at("header").with_path(path))?;
        }
        let read = texture.and_then(|p| super::obj::read_texture_image(&p));
        match read {
            Ok(t) => mesh.texture = Some(t),
            // A missing texture file: the geometry is whole, the texture goes.
            Err(e) if lenient => warnings.push(super::Warning {
                place: Some("header".into()),
                message: format!(
                    "the TextureFile '{name}' cannot be read ({}): the texture dropped",
                    e.message()
                ),
            }),
            Err(e) => {
                return Err(e.at("header").with_fix(
                    "put the texture image beside the PLY file, or remove the TextureFile comment",
                ))
            }
        }
    }
    Ok((mesh, warnings))
}

/// The image named by the header's `comment TextureFile <name>` (MeshLab's convention,
/// read by trimesh too), if any.
fn texture_file(bytes: &[u8]) -> Option<String> {
    let end = bytes.windows(10).position(|w| w == b"end_header").unwrap_or(bytes.len().min(1 << 16));
    let header = String::from_utf8_lossy(&bytes[..end]);
    header.lines().find_map(|l| {
        let rest = l.trim().strip_prefix("comment")?.trim_start();
        let (key, name) = rest.split_once(char::is_whitespace)?;
        key.eq_ignore_ascii_case("texturefile").then(|| name.trim().to_string()).filter(|n| !n.is_empty())
    })
}

/// Reads PLY from a stream.
pub fn read_ply_from(reader: &mut dyn BufRead) -> Result<Mesh> {
    let bytes = super::input::read_stream(reader, super::MeshFormat::Ply)?;
    parse_ply(&bytes)
}

/// Writes a PLY file, with its texture beside it as `<stem>.png` (named by a `TextureFile`
/// comment) when the mesh has one; both atomically, renamed into place together.
pub fn write_ply(path: &Path, mesh: &Mesh, encoding: PlyEncoding) -> Result<()> {
    let mut outputs = crate::io::Outputs::new();
    stage_ply(&mut outputs, path, mesh, encoding)?;
    outputs.commit()
}

/// Stages a PLY at `path` in `outputs`, with the mesh's texture as `<stem>.png` beside it
/// (named by a `comment TextureFile`, which MeshLab and trimesh read) when it has one and
/// `path` is a file (not a device or FIFO: [`crate::io::atomic::is_direct`]).
pub fn stage_ply(
    outputs: &mut crate::io::Outputs,
    path: &Path,
    mesh: &Mesh,
    encoding: PlyEncoding,
) -> Result<()> {
    let mut texture_name = None;
    // A device or FIFO has no folder for the texture to go beside it (as stdout has none).
    if let (Some(tex), Some(_), false) = (&mesh.texture, &mesh.uvs, crate::io::atomic::is_direct(path)) {
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or("mesh".into());
        let name = format!("{stem}.png");
        outputs.stage(&path.with_file_name(&name), |tmp| super::obj::save_texture(&tex.image, tmp))?;
        texture_name = Some(name);
    }
    outputs.stage(path, |tmp| {
        let mut file = std::fs::File::create(tmp).map_err(|e| Error::io(e).with_path(tmp))?;
        write::write_ply_with_texture(&mut file, mesh, encoding, texture_name.as_deref())
            .map_err(|e| e.with_path(tmp))?;
        file.flush().map_err(|e| Error::io(e).with_path(tmp))
    })
}

// ---------------------------------------------------------------------------------------
// Reading

/// Parses a PLY file held in memory.
pub fn parse_ply(bytes: &[u8]) -> Result<Mesh> {
    parse_ply_with(bytes, false).map(|(m, _)| m)
}

/// [`parse_ply`], lenient as [`read_ply_with`].
pub fn parse_ply_with(bytes: &[u8], lenient: bool) -> Result<(Mesh, Vec<super::Warning>)> {
    let mut rest: &[u8] = bytes;
    let (header, header_lines) = {
        let mut reader = HeaderReader::new(&mut rest);
        let header = HeaderParser::<DefaultElement>::new().read_header(&mut reader).map_err(|e| {
            let kind = e.kind();
            let line = e.line();
            let text = e.to_string();
            let text = text.split_once(": ").filter(|_| line.is_some()).map_or(text.as_str(), |t| t.1);
            let first = text.lines().next().unwrap_or("").to_string();
            let mut err = if kind == std::io::ErrorKind::InvalidData && first.contains("UTF-8") {
                Error::parse("the header is not text (is this a PLY file?)")
            } else {
                Error::parse(format!("bad PLY header: {first}"))
            };
            if let Some(l) = line {
                err = err.at(format!("line {l}"));
            }
            err.with_fix("give a PLY file (it starts with 'ply' and a 'format' line)")
        })?;
        (header, reader.line())
    };
    let payload = rest;
    let mut reader = MeshReader::new(&header)?;
    reader.lenient = lenient;
    // Data past the elements the header declares means a count that lies (faces dropped
    // without a word): an error, as a short body is. A few bytes of padding (whitespace or
    // NUL) after a binary body are tolerated.
    let past = |what: String, place: Option<String>| {
        let e = Error::parse(format!("{what} past the elements the header declares"))
            .with_fix("correct the element counts in the header (the body holds more than they say)");
        match place {
            Some(p) => e.at(p),
            None => e,
        }
    };
    match header.encoding {
        Encoding::Ascii => {
            let mut src = Ascii { data: payload, pos: 0, line: header_lines };
            reader.read_all(&header, &mut src)?;
            if src.token().is_ok() {
                let line = src.line;
                let start = payload[..src.pos].iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
                let more =
                    payload[start..].split(|&b| b == b'\n').filter(|l| !l.trim_ascii().is_empty()).count();
                let what = format!("{more} more line{}", if more == 1 { "" } else { "s" });
                return Err(past(what, Some(format!("line {line}"))));
            }
        }
        Encoding::BinaryLittleEndian | Encoding::BinaryBigEndian => {
            let pos = if header.encoding == Encoding::BinaryLittleEndian {
                let mut src = Binary::<false> { data: payload, pos: 0 };
                reader.read_all(&header, &mut src)?;
                src.pos
            } else {
                let mut src = Binary::<true> { data: payload, pos: 0 };
                reader.read_all(&header, &mut src)?;
                src.pos
            };
            let tail = &payload[pos.min(payload.len())..];
            if tail.len() > 4 || tail.iter().any(|&b| b != 0 && !b.is_ascii_whitespace()) {
                return Err(past(format!("{} bytes", tail.len()), None));
            }
        }
    }
    let warnings = std::mem::take(&mut reader.warnings);
    Ok((reader.finish(&header)?, warnings))
}

/// A PLY scalar type (ply-rs-bw's `ScalarType` is not `Copy`).
mod reader;
mod source;
use reader::*;
use source::*;

// ---------------------------------------------------------------------------------------
// Writing

const VERTEX_RESERVED: &[&str] = &[
    "x",
    "y",
    "z",
    "nx",
    "ny",
    "nz",
    "red",
    "green",
    "blue",
    "alpha",
    "r",
    "g",
    "b",
    "a",
    "diffuse_red",
    "diffuse_green",
    "diffuse_blue",
    "diffuse_alpha",
    "s",
    "t",
    "u",
    "v",
    "texture_u",
    "texture_v",
    "texture_s",
    "texture_t",
];
const FACE_RESERVED: &[&str] = &["vertex_indices", "vertex_index", "texcoord"];

mod write;
pub use write::write_ply_to;

#[cfg(test)]
mod tests;
