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

use super::obj::{check_keypoint_name, parse_keypoint_comment, KEYPOINT_COMMENT};
use super::PlyEncoding;
use crate::error::{Error, Result};
use crate::mesh::{Attribute, AttributeValues, Mesh, Uvs};
use glam::{Vec2, Vec3};
use ply_rs_bw::parser::{Parser as HeaderParser, Reader as HeaderReader};
use ply_rs_bw::ply::{
    Addable, DefaultElement, ElementDef, Encoding, Header, PropertyDef, PropertyType, ScalarType,
};
use std::collections::{BTreeMap, HashMap};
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
#[derive(Clone, Copy, PartialEq, Debug)]
enum Ty {
    Char,
    UChar,
    Short,
    UShort,
    Int,
    UInt,
    Float,
    Double,
}

/// A property's type: a scalar or a list (count type, item type).
#[derive(Clone, Copy, PartialEq, Debug)]
enum PType {
    Scalar(Ty),
    List(Ty, Ty),
}

fn ty(t: &ScalarType) -> Ty {
    match t {
        ScalarType::Char => Ty::Char,
        ScalarType::UChar => Ty::UChar,
        ScalarType::Short => Ty::Short,
        ScalarType::UShort => Ty::UShort,
        ScalarType::Int => Ty::Int,
        ScalarType::UInt => Ty::UInt,
        ScalarType::Float => Ty::Float,
        ScalarType::Double => Ty::Double,
    }
}

fn ptype(p: &PropertyType) -> PType {
    match p {
        PropertyType::Scalar(t) => PType::Scalar(ty(t)),
        PropertyType::List(c, t) => PType::List(ty(c), ty(t)),
    }
}

/// Where one scalar of the payload comes from: binary bytes or ascii tokens.
trait Source {
    fn f32(&mut self, t: Ty) -> Result<f32>;
    fn i64(&mut self, t: Ty) -> Result<i64>;
    fn skip(&mut self, t: Ty) -> Result<()>;
    /// The place of element `i` of `element` for error messages.
    fn place(&self, element: &str, i: usize) -> String;
    /// For binary payloads: the unread bytes and whether they are big-endian.
    fn binary_rest(&self) -> Option<(&[u8], bool)> {
        None
    }
    /// Skips `n` bytes of a binary payload (after [`Source::binary_rest`] decoded them).
    fn advance(&mut self, _n: usize) {}
    /// After a record: the values left on its line (ASCII; binary records have no lines).
    fn end_record(&mut self) -> usize {
        0
    }
}

fn size_of(t: Ty) -> usize {
    match t {
        Ty::Char | Ty::UChar => 1,
        Ty::Short | Ty::UShort => 2,
        Ty::Int | Ty::UInt | Ty::Float => 4,
        Ty::Double => 8,
    }
}

fn is_float(t: Ty) -> bool {
    matches!(t, Ty::Float | Ty::Double)
}

struct Binary<'a, const BE: bool> {
    data: &'a [u8],
    pos: usize,
}

impl<const BE: bool> Binary<'_, BE> {
    #[inline(always)]
    fn take<const N: usize>(&mut self) -> Result<[u8; N]> {
        match self.data.get(self.pos..self.pos + N) {
            Some(b) => {
                self.pos += N;
                Ok(b.try_into().unwrap())
            }
            None => Err(truncated()),
        }
    }
}

fn truncated() -> Error {
    Error::parse("the file ends early: the payload is shorter than the header says")
        .with_fix("the file is truncated; export it again")
}

macro_rules! bin_read {
    ($self:ident, $t:ident, $conv:ty) => {
        match $t {
            Ty::Char => i8::from_ne_bytes($self.take::<1>()?) as $conv,
            Ty::UChar => $self.take::<1>()?[0] as $conv,
            Ty::Short => {
                let b = $self.take::<2>()?;
                (if BE { i16::from_be_bytes(b) } else { i16::from_le_bytes(b) }) as $conv
            }
            Ty::UShort => {
                let b = $self.take::<2>()?;
                (if BE { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) }) as $conv
            }
            Ty::Int => {
                let b = $self.take::<4>()?;
                (if BE { i32::from_be_bytes(b) } else { i32::from_le_bytes(b) }) as $conv
            }
            Ty::UInt => {
                let b = $self.take::<4>()?;
                (if BE { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) }) as $conv
            }
            Ty::Float => {
                let b = $self.take::<4>()?;
                (if BE { f32::from_be_bytes(b) } else { f32::from_le_bytes(b) }) as $conv
            }
            Ty::Double => {
                let b = $self.take::<8>()?;
                (if BE { f64::from_be_bytes(b) } else { f64::from_le_bytes(b) }) as $conv
            }
        }
    };
}

impl<const BE: bool> Source for Binary<'_, BE> {
    #[inline(always)]
    fn f32(&mut self, t: Ty) -> Result<f32> {
        Ok(bin_read!(self, t, f32))
    }
    #[inline(always)]
    fn i64(&mut self, t: Ty) -> Result<i64> {
        if is_float(t) {
            return Err(Error::parse("expected an integer property, the header declares a float one"));
        }
        Ok(bin_read!(self, t, i64))
    }
    #[inline(always)]
    fn skip(&mut self, t: Ty) -> Result<()> {
        let n = size_of(t);
        if self.pos + n > self.data.len() {
            return Err(truncated());
        }
        self.pos += n;
        Ok(())
    }
    fn place(&self, element: &str, i: usize) -> String {
        format!("{element} {i}")
    }
    fn binary_rest(&self) -> Option<(&[u8], bool)> {
        Some((&self.data[self.pos..], BE))
    }
    fn advance(&mut self, n: usize) {
        self.pos += n;
    }
}

struct Ascii<'a> {
    data: &'a [u8],
    pos: usize,
    /// The line of the token read last (1-based).
    line: usize,
}

impl Ascii<'_> {
    fn token(&mut self) -> Result<&str> {
        let d = self.data;
        let mut p = self.pos;
        while p < d.len() && d[p].is_ascii_whitespace() {
            if d[p] == b'\n' {
                self.line += 1;
            }
            p += 1;
        }
        let start = p;
        while p < d.len() && !d[p].is_ascii_whitespace() {
            p += 1;
        }
        self.pos = p;
        if start == p {
            return Err(truncated());
        }
        std::str::from_utf8(&d[start..p]).map_err(|_| Error::parse("expected a number, found binary data"))
    }
}

impl Source for Ascii<'_> {
    fn f32(&mut self, t: Ty) -> Result<f32> {
        let tok = self.token()?;
        let v =
            if t == Ty::Float { tok.parse::<f32>().ok() } else { tok.parse::<f64>().ok().map(|x| x as f32) };
        v.ok_or_else(|| Error::parse(format!("expected a number, found '{tok}'")))
    }
    fn i64(&mut self, t: Ty) -> Result<i64> {
        if is_float(t) {
            return Err(Error::parse("expected an integer property, the header declares a float one"));
        }
        let tok = self.token()?;
        tok.parse::<i64>().map_err(|_| Error::parse(format!("expected an integer, found '{tok}'")))
    }
    fn skip(&mut self, _: Ty) -> Result<()> {
        self.token().map(|_| ())
    }
    fn place(&self, element: &str, i: usize) -> String {
        format!("line {} ({element} {i})", self.line.max(1))
    }
    fn end_record(&mut self) -> usize {
        // The values after the last one the header lists, up to the end of the line.
        let d = self.data;
        let mut p = self.pos;
        let mut extra = 0;
        loop {
            while p < d.len() && d[p] != b'\n' && d[p].is_ascii_whitespace() {
                p += 1;
            }
            if p >= d.len() || d[p] == b'\n' {
                break;
            }
            extra += 1;
            while p < d.len() && !d[p].is_ascii_whitespace() {
                p += 1;
            }
        }
        if extra > 0 {
            self.pos = p;
        }
        extra
    }
}

#[derive(Clone, Copy, PartialEq)]
enum VTarget {
    Pos(usize),
    Normal(usize),
    Color(usize),
    Uv(usize),
    Attr(usize),
    Skip,
}

#[derive(Clone, Copy, PartialEq)]
enum FTarget {
    Indices,
    TexCoord,
    Attr(usize),
    Skip,
}

/// An attribute being read: its PLY type decides the stored variant.
/// The most elements reserved ahead from a count a header declares: a lying header (a
/// face count of 4·10⁹) must fail on its missing data, not abort on an allocation.
/// Larger meshes grow their buffers as the data actually arrives.
const RESERVE_LIMIT: usize = 1 << 24;

struct AttrBuf {
    name: String,
    values: AttributeValues,
}

impl AttrBuf {
    fn new(name: &str, t: Ty, n: usize) -> AttrBuf {
        let values = match t {
            Ty::Float | Ty::Double => AttributeValues::F32(Vec::with_capacity(n.min(RESERVE_LIMIT))),
            Ty::UChar => AttributeValues::U8(Vec::with_capacity(n.min(RESERVE_LIMIT))),
            _ => AttributeValues::I32(Vec::with_capacity(n.min(RESERVE_LIMIT))),
        };
        AttrBuf { name: name.to_string(), values }
    }

    /// Reads this attribute's column of `count` fixed-stride elements.
    fn column(
        &mut self,
        data: &[u8],
        stride: usize,
        off: usize,
        t: Ty,
        be: bool,
        count: usize,
    ) -> Result<()> {
        let mut overflow = None;
        match &mut self.values {
            AttributeValues::F32(v) => column(data, stride, off, t, be, |_, x| v.push(x as f32)),
            AttributeValues::U8(v) => column(data, stride, off, t, be, |_, x| v.push(x as u8)),
            AttributeValues::I32(v) => column(data, stride, off, t, be, |i, x| {
                if x > i32::MAX as f64 && overflow.is_none() {
                    overflow = Some((i, x));
                }
                v.push(x as i32)
            }),
        }
        debug_assert_eq!(self.values.len() % count.max(1), 0);
        if let Some((i, x)) = overflow {
            return Err(Error::invalid_data(format!(
                "property '{}' value {x} does not fit a 32-bit integer",
                self.name
            ))
            .at(format!("element {i}")));
        }
        Ok(())
    }

    #[inline]
    fn read<S: Source>(&mut self, src: &mut S, t: Ty) -> Result<()> {
        match &mut self.values {
            AttributeValues::F32(v) => v.push(src.f32(t)?),
            AttributeValues::U8(v) => v.push(src.i64(t)? as u8),
            AttributeValues::I32(v) => {
                let x = src.i64(t)?;
                v.push(i32::try_from(x).map_err(|_| {
                    Error::invalid_data(format!(
                        "property '{}' value {x} does not fit a 32-bit integer",
                        self.name
                    ))
                })?);
            }
        }
        Ok(())
    }
}

struct MeshReader {
    nv: usize,
    v_layout: Vec<(PType, VTarget)>,
    f_layout: Vec<(PType, FTarget)>,
    v_attrs: Vec<AttrBuf>,
    f_attrs: Vec<AttrBuf>,
    color_scale: f32,
    has_normals: bool,
    has_colors: bool,
    has_vertex_uv: bool,
    has_texcoord: bool,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    colors: Vec<Vec3>,
    vertex_uv: Vec<Vec2>,
    faces: Vec<[u32; 3]>,
    /// For every triangle, the file face it came from (only kept when polygons occur).
    face_source: Vec<u32>,
    polygons: bool,
    corner_uv: Vec<[Vec2; 3]>,
    /// Lenient: values past the end of an ASCII record are skipped with a warning.
    lenient: bool,
    /// First place (and count) of records with values past their end.
    long_records: Option<(String, usize, usize)>,
    warnings: Vec<super::Warning>,
}

fn color_channel(name: &str) -> Option<usize> {
    match name {
        "red" | "r" | "diffuse_red" => Some(0),
        "green" | "g" | "diffuse_green" => Some(1),
        "blue" | "b" | "diffuse_blue" => Some(2),
        _ => None,
    }
}

const UV_NAMES: [(&str, &str); 4] =
    [("s", "t"), ("u", "v"), ("texture_u", "texture_v"), ("texture_s", "texture_t")];

impl MeshReader {
    fn new(header: &Header) -> Result<MeshReader> {
        let vertex = header.elements.get("vertex").ok_or_else(|| {
            Error::invalid_data("the PLY file has no 'vertex' element")
                .with_fix("give a PLY mesh or point cloud")
        })?;
        let nv = vertex.count;
        let mut v_layout: Vec<(PType, VTarget)> = Vec::new();
        let mut v_attrs = Vec::new();
        let mut found = [false; 3];
        let mut color_types = Vec::new();
        let names: Vec<&str> = vertex.properties.keys().map(String::as_str).collect();
        let uv_pair = UV_NAMES.iter().find(|(a, b)| names.contains(a) && names.contains(b));
        for (name, p) in &vertex.properties {
            let pt = ptype(&p.data_type);
            let target = match (&pt, name.as_str()) {
                (PType::List(..), _) => VTarget::Skip,
                (_, "x") => VTarget::Pos(0),
                (_, "y") => VTarget::Pos(1),
                (_, "z") => VTarget::Pos(2),
                (_, "nx") => VTarget::Normal(0),
                (_, "ny") => VTarget::Normal(1),
                (_, "nz") => VTarget::Normal(2),
                (_, "alpha" | "a" | "diffuse_alpha") => VTarget::Skip,
                (PType::Scalar(t), n) if color_channel(n).is_some() => {
                    color_types.push(*t);
                    VTarget::Color(color_channel(n).unwrap())
                }
                (_, n) if uv_pair.is_some_and(|(a, _)| *a == n) => VTarget::Uv(0),
                (_, n) if uv_pair.is_some_and(|(_, b)| *b == n) => VTarget::Uv(1),
                (PType::Scalar(t), n) => {
                    v_attrs.push(AttrBuf::new(n, *t, nv));
                    VTarget::Attr(v_attrs.len() - 1)
                }
            };
            if let VTarget::Pos(k) = target {
                found[k] = true;
            }
            v_layout.push((pt, target));
        }
        if found != [true; 3] {
            return Err(Error::invalid_data("the vertex element lacks x, y or z").at("header"));
        }
        let has = |f: &dyn Fn(&VTarget) -> bool, n: usize| v_layout.iter().filter(|t| f(&t.1)).count() == n;
        let has_normals = has(&|t| matches!(t, VTarget::Normal(_)), 3);
        let has_colors = has(&|t| matches!(t, VTarget::Color(_)), 3);
        let color_scale = match color_types.first() {
            Some(Ty::Float | Ty::Double) => 1.0,
            Some(Ty::UShort) => 1.0 / 65535.0,
            _ => 1.0 / 255.0,
        };
        let mut f_layout: Vec<(PType, FTarget)> = Vec::new();
        let mut f_attrs = Vec::new();
        let mut has_indices = false;
        let mut has_texcoord = false;
        let nf = header.elements.get("face").map_or(0, |f| f.count);
        if let Some(face) = header.elements.get("face") {
            for (name, p) in &face.properties {
                let pt = ptype(&p.data_type);
                let target = match (&pt, name.as_str()) {
                    (PType::List(_, t), "vertex_indices" | "vertex_index") if !has_indices => {
                        if is_float(*t) {
                            return Err(Error::invalid_data(format!("face {name} are floats, not integers"))
                                .at("header"));
                        }
                        has_indices = true;
                        FTarget::Indices
                    }
                    (PType::List(_, t), "texcoord") if is_float(*t) => {
                        has_texcoord = true;
                        FTarget::TexCoord
                    }
                    (PType::List(..), _) => FTarget::Skip,
                    (PType::Scalar(t), n) => {
                        f_attrs.push(AttrBuf::new(n, *t, nf));
                        FTarget::Attr(f_attrs.len() - 1)
                    }
                };
                f_layout.push((pt, target));
            }
            if !has_indices && face.count > 0 {
                return Err(Error::invalid_data("the face element has no vertex_indices list")
                    .at("header")
                    .with_fix("name the face list property vertex_indices"));
            }
        }
        let cap = nv.min(RESERVE_LIMIT);
        Ok(MeshReader {
            nv,
            v_layout,
            f_layout,
            v_attrs,
            f_attrs,
            color_scale,
            has_normals,
            has_colors,
            has_vertex_uv: uv_pair.is_some(),
            has_texcoord,
            positions: Vec::with_capacity(cap),
            normals: Vec::with_capacity(if has_normals { cap } else { 0 }),
            colors: Vec::with_capacity(if has_colors { cap } else { 0 }),
            vertex_uv: Vec::new(),
            faces: Vec::with_capacity(nf.min(2 * RESERVE_LIMIT)),
            face_source: Vec::new(),
            polygons: false,
            corner_uv: Vec::new(),
            lenient: false,
            long_records: None,
            warnings: Vec::new(),
        })
    }

    fn read_all<S: Source>(&mut self, header: &Header, src: &mut S) -> Result<()> {
        for (name, el) in &header.elements {
            match name.as_str() {
                "vertex" => {
                    if self.fixed_vertices(src, el.count)? {
                        continue;
                    }
                    for i in 0..el.count {
                        self.vertex(src).map_err(|e| e.at(src.place("vertex", i)))?;
                        self.end_record(src, "vertex", i)?;
                    }
                }
                "face" => {
                    if self.fixed_faces(src, el.count)? {
                        continue;
                    }
                    let mut corners = Vec::with_capacity(8);
                    let mut uvs = Vec::with_capacity(16);
                    for i in 0..el.count {
                        self.face(src, i, &mut corners, &mut uvs).map_err(|e| e.at(src.place("face", i)))?;
                        self.end_record(src, "face", i)?;
                    }
                }
                other => {
                    let layout: Vec<PType> = el.properties.values().map(|p| ptype(&p.data_type)).collect();
                    for i in 0..el.count {
                        skip_element(&layout, src).map_err(|e| e.at(src.place(other, i)))?;
                        self.end_record(src, other, i)?;
                    }
                }
            }
        }
        if let Some((place, extra, n)) = self.long_records.take() {
            let more = if n > 1 { format!(" (and {} more records)", n - 1) } else { String::new() };
            self.warnings.push(super::Warning {
                place: Some(place),
                message: format!(
                    "{extra} values past the end of the record the header describes{more}: skipped"
                ),
            });
        }
        Ok(())
    }

    /// Checks that an ASCII record ended with its line: values past the header's last
    /// property fail the file, or (lenient) are skipped and counted.
    fn end_record<S: Source>(&mut self, src: &mut S, element: &str, i: usize) -> Result<()> {
        let place = src.place(element, i);
        let extra = src.end_record();
        if extra == 0 {
            return Ok(());
        }
        if !self.lenient {
            return Err(Error::parse(format!(
                "the record has {extra} values more than the header lists for a {element}"
            ))
            .at(place)
            .with_fix("fix the header or the record (the tools read such files without --strict)"));
        }
        match &mut self.long_records {
            Some((_, _, n)) => *n += 1,
            None => self.long_records = Some((place, extra, 1)),
        }
        Ok(())
    }

    /// Binary vertices whose properties are all scalars have a fixed stride: each
    /// property is decoded as one column, as numpy would. Returns false (nothing read)
    /// when the layout or the remaining length does not allow it.
    fn fixed_vertices<S: Source>(&mut self, src: &mut S, count: usize) -> Result<bool> {
        let Some((data, be)) = src.binary_rest() else { return Ok(false) };
        let mut cols = Vec::new();
        let mut stride = 0;
        for &(pt, target) in &self.v_layout {
            let PType::Scalar(t) = pt else { return Ok(false) };
            cols.push((stride, t, target));
            stride += size_of(t);
        }
        if stride == 0 || data.len() / stride < count {
            return Ok(false); // truncated: the element-wise path names the element
        }
        let data = &data[..count * stride];
        self.positions.resize(count, Vec3::ZERO);
        if self.has_normals {
            self.normals.resize(count, Vec3::ZERO);
        }
        if self.has_colors {
            self.colors.resize(count, Vec3::ZERO);
        }
        if self.has_vertex_uv {
            self.vertex_uv.resize(count, Vec2::ZERO);
        }
        for (off, t, target) in cols {
            // Normals, colours and UVs are kept only when all their channels are there (two
            // of three colour channels are read past, as in the element-wise path).
            match target {
                VTarget::Pos(k) => column(data, stride, off, t, be, |i, x| self.positions[i][k] = x as f32),
                VTarget::Normal(k) if self.has_normals => {
                    column(data, stride, off, t, be, |i, x| self.normals[i][k] = x as f32)
                }
                VTarget::Color(k) if self.has_colors => {
                    let s = self.color_scale;
                    column(data, stride, off, t, be, |i, x| self.colors[i][k] = x as f32 * s)
                }
                VTarget::Uv(k) if self.has_vertex_uv => {
                    column(data, stride, off, t, be, |i, x| self.vertex_uv[i][k] = x as f32)
                }
                VTarget::Normal(_) | VTarget::Color(_) | VTarget::Uv(_) => {}
                VTarget::Attr(a) => self.v_attrs[a].column(data, stride, off, t, be, count)?,
                VTarget::Skip => {}
            }
        }
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid_data(format!("coordinate {} is not finite", self.positions[i]))
                .at(src.place("vertex", i))
                .with_fix("remove or repair NaN/Inf vertices before processing"));
        }
        src.advance(count * stride);
        Ok(true)
    }

    /// Binary triangles (every list count 3) with scalar face properties have a fixed
    /// stride too; decoded by columns. Returns false (nothing read) otherwise.
    fn fixed_faces<S: Source>(&mut self, src: &mut S, count: usize) -> Result<bool> {
        let Some((data, be)) = src.binary_rest() else { return Ok(false) };
        let mut cols = Vec::new();
        let mut stride = 0;
        let mut list = None;
        for &(pt, target) in &self.f_layout {
            match (pt, target) {
                (PType::List(ct, it), FTarget::Indices) if list.is_none() && !is_float(ct) => {
                    list = Some((stride, ct, it));
                    stride += size_of(ct) + 3 * size_of(it);
                }
                (PType::Scalar(t), target) => {
                    cols.push((stride, t, target));
                    stride += size_of(t);
                }
                _ => return Ok(false),
            }
        }
        let Some((loff, ct, it)) = list else { return Ok(false) };
        if data.len() / stride < count {
            return Ok(false);
        }
        let data = &data[..count * stride];
        // Every count must be 3, or the stride is not fixed.
        let mut all_three = true;
        column(data, stride, loff, ct, be, |_, n| all_three &= n == 3.0);
        if !all_three {
            return Ok(false);
        }
        let start = self.faces.len();
        self.faces.resize(start + count, [0; 3]);
        let faces = &mut self.faces[start..];
        let nv = self.nv as f64;
        let mut bad = None;
        for k in 0..3 {
            let off = loff + size_of(ct) + k * size_of(it);
            column(data, stride, off, it, be, |i, v| {
                if v >= 0.0 && v < nv {
                    faces[i][k] = v as u32;
                } else if bad.is_none() {
                    bad = Some((i, v));
                }
            });
        }
        if let Some((i, v)) = bad {
            return Err(Error::invalid_data(format!(
                "vertex index {v} is out of range (the file has {} vertices)",
                self.nv
            ))
            .at(src.place("face", i)));
        }
        if self.polygons {
            self.face_source.extend(start as u32..(start + count) as u32);
        }
        for (off, t, target) in cols {
            if let FTarget::Attr(a) = target {
                self.f_attrs[a].column(data, stride, off, t, be, count)?;
            }
        }
        src.advance(count * stride);
        Ok(true)
    }

    #[inline]
    fn vertex<S: Source>(&mut self, src: &mut S) -> Result<()> {
        let (mut p, mut n, mut c, mut uv) = ([0f32; 3], [0f32; 3], [0f32; 3], [0f32; 2]);
        for &(ptype, target) in &self.v_layout {
            match ptype {
                PType::Scalar(t) => match target {
                    VTarget::Pos(k) => p[k] = src.f32(t)?,
                    VTarget::Normal(k) => n[k] = src.f32(t)?,
                    VTarget::Color(k) => c[k] = src.f32(t)?,
                    VTarget::Uv(k) => uv[k] = src.f32(t)?,
                    VTarget::Attr(a) => self.v_attrs[a].read(src, t)?,
                    VTarget::Skip => src.skip(t)?,
                },
                PType::List(ct, it) => skip_list(src, ct, it)?,
            }
        }
        let p = Vec3::from_array(p);
        if !p.is_finite() {
            return Err(Error::invalid_data(format!("coordinate {p} is not finite"))
                .with_fix("remove or repair NaN/Inf vertices before processing"));
        }
        self.positions.push(p);
        if self.has_normals {
            self.normals.push(Vec3::from_array(n));
        }
        if self.has_colors {
            self.colors.push(Vec3::from_array(c) * self.color_scale);
        }
        if self.has_vertex_uv {
            self.vertex_uv.push(Vec2::from_array(uv));
        }
        Ok(())
    }

    #[inline]
    fn face<S: Source>(
        &mut self,
        src: &mut S,
        index: usize,
        corners: &mut Vec<u32>,
        uvs: &mut Vec<f32>,
    ) -> Result<()> {
        corners.clear();
        uvs.clear();
        for &(ptype, target) in &self.f_layout {
            match (ptype, target) {
                (PType::List(ct, it), FTarget::Indices) => {
                    let count = list_count(src, ct)?;
                    if count == 3 {
                        let (a, b, c) = (src.i64(it)?, src.i64(it)?, src.i64(it)?);
                        let nv = self.nv as u64;
                        if (a as u64) < nv && (b as u64) < nv && (c as u64) < nv {
                            corners.extend_from_slice(&[a as u32, b as u32, c as u32]);
                            continue;
                        }
                        let bad = [a, b, c].into_iter().find(|&v| v < 0 || v as u64 >= nv).unwrap();
                        return Err(Error::invalid_data(format!(
                            "vertex index {bad} is out of range (the file has {} vertices)",
                            self.nv
                        )));
                    }
                    for _ in 0..count {
                        let v = src.i64(it)?;
                        if v < 0 || v as u64 >= self.nv as u64 {
                            return Err(Error::invalid_data(format!(
                                "vertex index {v} is out of range (the file has {} vertices)",
                                self.nv
                            )));
                        }
                        corners.push(v as u32);
                    }
                }
                (PType::List(ct, it), FTarget::TexCoord) => {
                    let count = list_count(src, ct)?;
                    for _ in 0..count {
                        uvs.push(src.f32(it)?);
                    }
                }
                (PType::List(ct, it), _) => skip_list(src, ct, it)?,
                (PType::Scalar(t), FTarget::Attr(a)) => self.f_attrs[a].read(src, t)?,
                (PType::Scalar(t), _) => src.skip(t)?,
            }
        }
        if corners.len() < 3 {
            return Err(Error::invalid_data(format!(
                "a face needs at least 3 vertices, found {}",
                corners.len()
            )));
        }
        if self.has_texcoord && uvs.len() != 2 * corners.len() {
            return Err(Error::invalid_data(format!(
                "texcoord has {} values but the face has {} corners (expected u v per corner)",
                uvs.len(),
                corners.len()
            )));
        }
        if corners.len() > 3 && !self.polygons {
            self.polygons = true;
            self.face_source = (0..self.faces.len() as u32).collect();
        }
        for i in 1..corners.len() - 1 {
            self.faces.push([corners[0], corners[i], corners[i + 1]]);
            if self.polygons {
                self.face_source.push(index as u32);
            }
            if self.has_texcoord {
                let uv = |k: usize| Vec2::new(uvs[2 * k], uvs[2 * k + 1]);
                self.corner_uv.push([uv(0), uv(i), uv(i + 1)]);
            }
        }
        Ok(())
    }

    fn finish(self, header: &Header) -> Result<Mesh> {
        let nv = self.positions.len();
        let mut mesh = Mesh::new(self.positions, self.faces);
        if self.has_normals {
            mesh.normals = Some(self.normals);
        }
        if self.has_colors {
            mesh.colors = Some(self.colors);
        }
        if self.has_texcoord {
            // Distinct corner UVs (by exact value) form the table, in order of first use.
            let mut table: HashMap<[u32; 2], u32> = HashMap::new();
            let mut coords = Vec::new();
            let faces = self
                .corner_uv
                .iter()
                .map(|t| {
                    t.map(|c| {
                        *table.entry([c.x.to_bits(), c.y.to_bits()]).or_insert_with(|| {
                            coords.push(c);
                            coords.len() as u32 - 1
                        })
                    })
                })
                .collect();
            mesh.uvs = Some(Uvs { coords, faces });
        } else if self.has_vertex_uv {
            mesh.uvs = Some(Uvs { coords: self.vertex_uv, faces: mesh.faces.clone() });
        }
        mesh.vertex_attributes = group_attributes(self.v_attrs);
        let mut face_attrs = group_attributes(self.f_attrs);
        if self.polygons {
            for a in face_attrs.values_mut() {
                *a = a.gather(&self.face_source);
            }
        }
        mesh.face_attributes = face_attrs;
        for c in &header.comments {
            if let Some(rest) = c.trim_start().strip_prefix(KEYPOINT_COMMENT) {
                let (v, name) = parse_keypoint_comment(rest).map_err(|e| e.at("header"))?;
                if v as usize >= nv {
                    return Err(Error::invalid_data(format!(
                        "keypoint '{name}' names vertex {v} but the file has {nv} vertices"
                    ))
                    .at("header"));
                }
                mesh.keypoints.insert(name, v);
            }
        }
        Ok(mesh)
    }
}

/// Calls `f(i, value)` for the scalar of type `t` at byte `off` of each `stride`-byte
/// element of `data` (one loop per type, so the type test is outside the loop).
#[inline(always)]
fn column(data: &[u8], stride: usize, off: usize, t: Ty, be: bool, mut f: impl FnMut(usize, f64)) {
    macro_rules! run {
        ($ty:ty, $n:expr) => {
            for (i, e) in data.chunks_exact(stride).enumerate() {
                let b: [u8; $n] = e[off..off + $n].try_into().unwrap();
                f(i, if be { <$ty>::from_be_bytes(b) } else { <$ty>::from_le_bytes(b) } as f64);
            }
        };
    }
    match t {
        Ty::Char => run!(i8, 1),
        Ty::UChar => run!(u8, 1),
        Ty::Short => run!(i16, 2),
        Ty::UShort => run!(u16, 2),
        Ty::Int => run!(i32, 4),
        Ty::UInt => run!(u32, 4),
        Ty::Float => run!(f32, 4),
        Ty::Double => run!(f64, 8),
    }
}

#[inline]
fn list_count<S: Source>(src: &mut S, ct: Ty) -> Result<usize> {
    let n = src.i64(ct)?;
    usize::try_from(n).map_err(|_| Error::parse(format!("a list has the negative length {n}")))
}

fn skip_list<S: Source>(src: &mut S, ct: Ty, it: Ty) -> Result<()> {
    for _ in 0..list_count(src, ct)? {
        src.skip(it)?;
    }
    Ok(())
}

fn skip_element<S: Source>(layout: &[PType], src: &mut S) -> Result<()> {
    for &p in layout {
        match p {
            PType::Scalar(t) => src.skip(t)?,
            PType::List(ct, it) => skip_list(src, ct, it)?,
        }
    }
    Ok(())
}

/// Groups `name_0, name_1, …` (consecutive, same type) into one attribute of that `dim`.
fn group_attributes(attrs: Vec<AttrBuf>) -> BTreeMap<String, Attribute> {
    let mut out = BTreeMap::new();
    let mut i = 0;
    let split = |n: &str| -> Option<(String, usize)> {
        let (base, k) = n.rsplit_once('_')?;
        if base.is_empty() || k.is_empty() || !k.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        Some((base.to_string(), k.parse().ok()?))
    };
    while i < attrs.len() {
        let mut dim = 1;
        if let Some((base, 0)) = split(&attrs[i].name) {
            while i + dim < attrs.len()
                && split(&attrs[i + dim].name) == Some((base.clone(), dim))
                && attrs[i + dim].values.type_name() == attrs[i].values.type_name()
            {
                dim += 1;
            }
            if dim > 1 {
                let n = attrs[i].values.len();
                let group = &attrs[i..i + dim];
                macro_rules! interleave {
                    ($variant:ident) => {{
                        let cols: Vec<&Vec<_>> = group
                            .iter()
                            .map(|a| match &a.values {
                                AttributeValues::$variant(v) => v,
                                _ => unreachable!("same type checked above"),
                            })
                            .collect();
                        AttributeValues::$variant(
                            (0..n).flat_map(|e| cols.iter().map(move |c| c[e])).collect(),
                        )
                    }};
                }
                let values = match &attrs[i].values {
                    AttributeValues::F32(_) => interleave!(F32),
                    AttributeValues::I32(_) => interleave!(I32),
                    AttributeValues::U8(_) => interleave!(U8),
                };
                out.insert(base, Attribute { dim, values });
                i += dim;
                continue;
            }
        }
        out.insert(attrs[i].name.clone(), Attribute::scalar(attrs[i].values.clone()));
        i += 1;
    }
    out
}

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
