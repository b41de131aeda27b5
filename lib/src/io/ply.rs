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
//!   Textures are not read from PLY (MeshLab's `TextureFile` comment is ignored): use OBJ.
//!
//! # What is written
//!
//! `x y z` float, `nx ny nz` float, `red green blue` uchar (colours are rounded to
//! 1/255), UVs as per-vertex `s t` when every vertex has one UV, else as a per-corner
//! `texcoord` list; `vertex_indices` as `list uchar int`; every attribute as a float, int
//! or uchar property (`name_0 … name_{dim−1}` for `dim > 1`); keypoints as comments.

use super::obj::{check_finite, check_keypoint_name, parse_keypoint_comment, KEYPOINT_COMMENT};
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
    let bytes = std::fs::read(path).map_err(|e| Error::io(e).with_path(path))?;
    parse_ply(&bytes).map_err(|e| e.with_path(path))
}

/// Reads PLY from a stream.
pub fn read_ply_from(reader: &mut dyn BufRead) -> Result<Mesh> {
    let mut bytes = Vec::new();
    reader.read_to_end(&mut bytes)?;
    parse_ply(&bytes)
}

/// Writes a PLY file.
pub fn write_ply(path: &Path, mesh: &Mesh, encoding: PlyEncoding) -> Result<()> {
    let mut file = std::fs::File::create(path).map_err(|e| Error::io(e).with_path(path))?;
    write_ply_to(&mut file, mesh, encoding).map_err(|e| e.with_path(path))?;
    file.flush().map_err(|e| Error::io(e).with_path(path))
}

// ---------------------------------------------------------------------------------------
// Reading

/// Parses a PLY file held in memory.
pub fn parse_ply(bytes: &[u8]) -> Result<Mesh> {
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
    match header.encoding {
        Encoding::Ascii => reader.read_all(&header, &mut Ascii { data: payload, pos: 0, line: header_lines }),
        Encoding::BinaryLittleEndian => {
            reader.read_all(&header, &mut Binary::<false> { data: payload, pos: 0 })
        }
        Encoding::BinaryBigEndian => reader.read_all(&header, &mut Binary::<true> { data: payload, pos: 0 }),
    }?;
    reader.finish(&header)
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
struct AttrBuf {
    name: String,
    values: AttributeValues,
}

impl AttrBuf {
    fn new(name: &str, t: Ty, n: usize) -> AttrBuf {
        let values = match t {
            Ty::Float | Ty::Double => AttributeValues::F32(Vec::with_capacity(n)),
            Ty::UChar => AttributeValues::U8(Vec::with_capacity(n)),
            _ => AttributeValues::I32(Vec::with_capacity(n)),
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
        let cap = nv.min(1 << 24);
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
            faces: Vec::with_capacity(nf.min(1 << 25)),
            face_source: Vec::new(),
            polygons: false,
            corner_uv: Vec::new(),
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
                    }
                }
                other => {
                    let layout: Vec<PType> = el.properties.values().map(|p| ptype(&p.data_type)).collect();
                    for i in 0..el.count {
                        skip_element(&layout, src).map_err(|e| e.at(src.place(other, i)))?;
                    }
                }
            }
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
            match target {
                VTarget::Pos(k) => column(data, stride, off, t, be, |i, x| self.positions[i][k] = x as f32),
                VTarget::Normal(k) => column(data, stride, off, t, be, |i, x| self.normals[i][k] = x as f32),
                VTarget::Color(k) => {
                    let s = self.color_scale;
                    column(data, stride, off, t, be, |i, x| self.colors[i][k] = x as f32 * s)
                }
                VTarget::Uv(k) => column(data, stride, off, t, be, |i, x| self.vertex_uv[i][k] = x as f32),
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

/// The property names an attribute is written as.
fn attribute_columns(name: &str, a: &Attribute, reserved: &[&str], element: &str) -> Result<Vec<String>> {
    let valid = !name.is_empty()
        && name.bytes().all(|b| b.is_ascii_alphanumeric() || b"_-.:".contains(&b))
        && !reserved.contains(&name);
    if !valid {
        return Err(Error::invalid_argument(format!(
            "the {element} attribute name '{name}' cannot be a PLY property (reserved, empty or with spaces)"
        ))
        .with_fix("rename the attribute (letters, digits and _ only)"));
    }
    let cols: Vec<String> =
        if a.dim == 1 { vec![name.to_string()] } else { (0..a.dim).map(|k| format!("{name}_{k}")).collect() };
    if let Some(c) = cols.iter().find(|c| reserved.contains(&c.as_str())) {
        return Err(Error::invalid_argument(format!(
            "the {element} attribute column '{c}' is a reserved name"
        )));
    }
    Ok(cols)
}

fn scalar_of(v: &AttributeValues) -> ScalarType {
    match v {
        AttributeValues::F32(_) => ScalarType::Float,
        AttributeValues::I32(_) => ScalarType::Int,
        AttributeValues::U8(_) => ScalarType::UChar,
    }
}

/// Where one scalar of the payload goes.
trait Sink {
    fn f32(&mut self, x: f32);
    fn i32(&mut self, x: i32);
    fn u8(&mut self, x: u8);
    fn end(&mut self);
    fn buf(&mut self) -> &mut Vec<u8>;
}

struct BinSink<const BE: bool>(Vec<u8>);

impl<const BE: bool> Sink for BinSink<BE> {
    #[inline(always)]
    fn f32(&mut self, x: f32) {
        self.0.extend_from_slice(&if BE { x.to_be_bytes() } else { x.to_le_bytes() });
    }
    #[inline(always)]
    fn i32(&mut self, x: i32) {
        self.0.extend_from_slice(&if BE { x.to_be_bytes() } else { x.to_le_bytes() });
    }
    #[inline(always)]
    fn u8(&mut self, x: u8) {
        self.0.push(x);
    }
    #[inline(always)]
    fn end(&mut self) {}
    fn buf(&mut self) -> &mut Vec<u8> {
        &mut self.0
    }
}

struct AsciiSink {
    out: Vec<u8>,
    first: bool,
    f: zmij::Buffer,
    i: itoa::Buffer,
}

impl AsciiSink {
    #[inline]
    fn sep(&mut self) {
        if !self.first {
            self.out.push(b' ');
        }
        self.first = false;
    }
}

impl Sink for AsciiSink {
    fn f32(&mut self, x: f32) {
        self.sep();
        let s = self.f.format_finite(x);
        self.out.extend_from_slice(s.strip_suffix(".0").unwrap_or(s).as_bytes());
    }
    fn i32(&mut self, x: i32) {
        self.sep();
        self.out.extend_from_slice(self.i.format(x).as_bytes());
    }
    fn u8(&mut self, x: u8) {
        self.sep();
        self.out.extend_from_slice(self.i.format(x).as_bytes());
    }
    fn end(&mut self) {
        self.out.push(b'\n');
        self.first = true;
    }
    fn buf(&mut self) -> &mut Vec<u8> {
        &mut self.out
    }
}

/// Per-vertex UVs when every vertex has one UV value (seamless), else `None`.
fn per_vertex_uvs(mesh: &Mesh, uv: &Uvs) -> Option<Vec<Vec2>> {
    let mut out: Vec<Option<Vec2>> = vec![None; mesh.positions.len()];
    for (t, u) in mesh.faces.iter().zip(&uv.faces) {
        for k in 0..3 {
            let c = uv.coords[u[k] as usize];
            match out[t[k] as usize] {
                None => out[t[k] as usize] = Some(c),
                Some(old) if old == c => {}
                Some(_) => return None,
            }
        }
    }
    Some(out.into_iter().map(|c| c.unwrap_or(Vec2::ZERO)).collect())
}

/// Writes PLY to a stream.
pub fn write_ply_to(writer: &mut dyn Write, mesh: &Mesh, encoding: PlyEncoding) -> Result<()> {
    check_finite(mesh)?;
    let float = || PropertyType::Scalar(ScalarType::Float);
    let mut header = Header::new();
    header.encoding = match encoding {
        PlyEncoding::Ascii => Encoding::Ascii,
        PlyEncoding::BinaryLittleEndian => Encoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian => Encoding::BinaryBigEndian,
    };
    header.comments.push("written by find".into());
    for (name, v) in &mesh.keypoints {
        check_keypoint_name(name)?;
        header.comments.push(format!("{KEYPOINT_COMMENT} {v} {name}"));
    }
    let vertex_uv = mesh.uvs.as_ref().and_then(|uv| per_vertex_uvs(mesh, uv));
    let corner_uv = mesh.uvs.is_some() && vertex_uv.is_none();
    let mut vertex = ElementDef::new("vertex".into());
    vertex.count = mesh.positions.len();
    let mut names: Vec<&str> = vec!["x", "y", "z"];
    if mesh.normals.is_some() {
        names.extend(["nx", "ny", "nz"]);
    }
    for n in &names {
        vertex.properties.add(PropertyDef::new(n.to_string(), float()));
    }
    if mesh.colors.is_some() {
        for n in ["red", "green", "blue"] {
            vertex.properties.add(PropertyDef::new(n.into(), PropertyType::Scalar(ScalarType::UChar)));
        }
    }
    if vertex_uv.is_some() {
        vertex.properties.add(PropertyDef::new("s".into(), float()));
        vertex.properties.add(PropertyDef::new("t".into(), float()));
    }
    let mut seen = std::collections::HashSet::new();
    for (name, a) in &mesh.vertex_attributes {
        for c in attribute_columns(name, a, VERTEX_RESERVED, "vertex")? {
            if !seen.insert(c.clone()) {
                return Err(Error::invalid_argument(format!(
                    "two vertex attributes are both written as '{c}'"
                )));
            }
            vertex.properties.add(PropertyDef::new(c, PropertyType::Scalar(scalar_of(&a.values))));
        }
    }
    header.elements.add(vertex);
    let mut face = ElementDef::new("face".into());
    face.count = mesh.faces.len();
    face.properties.add(PropertyDef::new(
        "vertex_indices".into(),
        PropertyType::List(ScalarType::UChar, ScalarType::Int),
    ));
    if corner_uv {
        face.properties.add(PropertyDef::new(
            "texcoord".into(),
            PropertyType::List(ScalarType::UChar, ScalarType::Float),
        ));
    }
    seen.clear();
    for (name, a) in &mesh.face_attributes {
        for c in attribute_columns(name, a, FACE_RESERVED, "face")? {
            if !seen.insert(c.clone()) {
                return Err(Error::invalid_argument(format!(
                    "two face attributes are both written as '{c}'"
                )));
            }
            face.properties.add(PropertyDef::new(c, PropertyType::Scalar(scalar_of(&a.values))));
        }
    }
    header.elements.add(face);
    let mut head = Vec::new();
    ply_rs_bw::writer::Writer::<DefaultElement>::new()
        .write_header(&mut head, &header)
        .map_err(|e| Error::new(crate::error::ErrorKind::Io, format!("cannot write the PLY header: {e}")))?;
    writer.write_all(&head)?;
    let cap = 1 << 20;
    match encoding {
        PlyEncoding::Ascii => payload(
            writer,
            mesh,
            &vertex_uv,
            corner_uv,
            &mut AsciiSink {
                out: Vec::with_capacity(cap),
                first: true,
                f: zmij::Buffer::new(),
                i: itoa::Buffer::new(),
            },
        ),
        PlyEncoding::BinaryLittleEndian => {
            payload(writer, mesh, &vertex_uv, corner_uv, &mut BinSink::<false>(Vec::with_capacity(cap)))
        }
        PlyEncoding::BinaryBigEndian => {
            payload(writer, mesh, &vertex_uv, corner_uv, &mut BinSink::<true>(Vec::with_capacity(cap)))
        }
    }
}

fn write_attr<S: Sink>(s: &mut S, a: &Attribute, e: usize) {
    let d = a.dim;
    match &a.values {
        AttributeValues::F32(v) => v[e * d..(e + 1) * d].iter().for_each(|&x| s.f32(x)),
        AttributeValues::I32(v) => v[e * d..(e + 1) * d].iter().for_each(|&x| s.i32(x)),
        AttributeValues::U8(v) => v[e * d..(e + 1) * d].iter().for_each(|&x| s.u8(x)),
    }
}

fn payload<S: Sink>(
    w: &mut dyn Write,
    mesh: &Mesh,
    vertex_uv: &Option<Vec<Vec2>>,
    corner_uv: bool,
    s: &mut S,
) -> Result<()> {
    const FLUSH: usize = (1 << 20) - 1024;
    let v_attrs: Vec<&Attribute> = mesh.vertex_attributes.values().collect();
    let f_attrs: Vec<&Attribute> = mesh.face_attributes.values().collect();
    let to_byte = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    for (i, p) in mesh.positions.iter().enumerate() {
        s.f32(p.x);
        s.f32(p.y);
        s.f32(p.z);
        if let Some(n) = &mesh.normals {
            let n = n[i];
            s.f32(n.x);
            s.f32(n.y);
            s.f32(n.z);
        }
        if let Some(c) = &mesh.colors {
            let c = c[i];
            s.u8(to_byte(c.x));
            s.u8(to_byte(c.y));
            s.u8(to_byte(c.z));
        }
        if let Some(uv) = vertex_uv {
            s.f32(uv[i].x);
            s.f32(uv[i].y);
        }
        for a in &v_attrs {
            write_attr(s, a, i);
        }
        s.end();
        if s.buf().len() > FLUSH {
            w.write_all(s.buf())?;
            s.buf().clear();
        }
    }
    for (f, t) in mesh.faces.iter().enumerate() {
        s.u8(3);
        s.i32(t[0] as i32);
        s.i32(t[1] as i32);
        s.i32(t[2] as i32);
        if corner_uv {
            let uv = mesh.uvs.as_ref().unwrap();
            s.u8(6);
            for &k in &uv.faces[f] {
                let c = uv.coords[k as usize];
                s.f32(c.x);
                s.f32(c.y);
            }
        }
        for a in &f_attrs {
            write_attr(s, a, f);
        }
        s.end();
        if s.buf().len() > FLUSH {
            w.write_all(s.buf())?;
            s.buf().clear();
        }
    }
    w.write_all(s.buf())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;

    fn tetra() -> Mesh {
        let mut m = Mesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        );
        m.colors = Some(vec![Vec3::X, Vec3::Y, Vec3::Z, Vec3::splat(0.2)]);
        m.update_normals();
        m.keypoints.insert("big toe".into(), 3);
        m.vertex_attributes
            .insert("label".into(), Attribute::scalar(AttributeValues::I32(vec![-1, 0, 7, 1 << 30])));
        m.vertex_attributes
            .insert("prob".into(), Attribute { dim: 2, values: AttributeValues::F32(vec![0.25; 8]) });
        m.set_face_mask("cap", &[true, false, false, true]);
        m
    }

    fn bytes(m: &Mesh, enc: PlyEncoding) -> Vec<u8> {
        let mut b = Vec::new();
        write_ply_to(&mut b, m, enc).unwrap();
        b
    }

    fn ascii_ply(body: &str) -> Vec<u8> {
        body.as_bytes().to_vec()
    }

    const HEAD: &str = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                        property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";

    #[test]
    fn every_encoding_round_trips_every_field() {
        let m = tetra();
        for enc in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian] {
            let r = parse_ply(&bytes(&m, enc)).unwrap();
            assert_eq!(r.positions, m.positions, "{enc:?}");
            assert_eq!(r.faces, m.faces);
            assert_eq!(r.normals, m.normals);
            for (a, b) in r.colors.as_ref().unwrap().iter().zip(m.colors.as_ref().unwrap()) {
                assert!((*a - *b).abs().max_element() <= 0.5 / 255.0 + 1e-7, "{a} vs {b}");
            }
            assert_eq!(r.keypoints, m.keypoints);
            assert_eq!(r.vertex_attributes, m.vertex_attributes);
            assert_eq!(r.face_attributes, m.face_attributes);
        }
    }

    #[test]
    fn uvs_are_per_vertex_when_seamless_and_per_corner_otherwise() {
        let mut m = tetra();
        m.uvs = Some(Uvs { coords: vec![Vec2::ZERO, Vec2::X, Vec2::Y, Vec2::ONE], faces: m.faces.clone() });
        let b = bytes(&m, PlyEncoding::BinaryLittleEndian);
        assert!(String::from_utf8_lossy(&b).contains("property float s\n"));
        assert_eq!(parse_ply(&b).unwrap().uvs, m.uvs);
        // A seam: vertex 0 gets a second UV in face 1.
        let uv = m.uvs.as_mut().unwrap();
        uv.coords.push(Vec2::new(0.5, 0.25));
        uv.faces[1] = [4, 1, 3];
        let b = bytes(&m, PlyEncoding::Ascii);
        assert!(String::from_utf8_lossy(&b).contains("property list uchar float texcoord\n"));
        let r = parse_ply(&b).unwrap();
        let corner = |m: &Mesh, f: usize, k: usize| {
            let uv = m.uvs.as_ref().unwrap();
            uv.coords[uv.faces[f][k] as usize]
        };
        for f in 0..4 {
            for k in 0..3 {
                assert_eq!(corner(&r, f, k), corner(&m, f, k));
            }
        }
        assert_eq!(r.uvs.as_ref().unwrap().coords.len(), 5);
    }

    #[test]
    fn polygons_are_fanned_with_their_attributes_copied() {
        let text = "ply\nformat ascii 1.0\nelement vertex 5\nproperty double x\nproperty double y\n\
                    property double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
                    property uchar alpha\nelement face 2\nproperty list uint8 uint32 vertex_index\n\
                    property ushort part\nproperty list uchar float texcoord\nelement edge 1\n\
                    property int vertex1\nproperty int vertex2\nend_header\n\
                    0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n1 1 0 0 0 255 255\n0 1 0 0 0 0 255\n2 0 0 255 255 255 255\n\
                    4 0 1 2 3 9 8 0 0 1 0 1 1 0 1\n3 1 4 2 65535 6 1 0 1 1 1 1\n0 1\n";
        let m = parse_ply(text.as_bytes()).unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3], [1, 4, 2]]);
        assert_eq!(m.face_attributes["part"].values, AttributeValues::I32(vec![9, 9, 65535]));
        assert_eq!(m.colors.as_ref().unwrap()[1], Vec3::Y);
        let uv = m.uvs.unwrap();
        assert_eq!(uv.coords[uv.faces[1][2] as usize], Vec2::new(0.0, 1.0));
        assert_eq!(uv.coords.len(), 4, "distinct corner UVs");
    }

    #[test]
    fn bad_input_is_an_error_naming_the_element() {
        // Out-of-range index, in ascii: line and face.
        let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"))).unwrap_err();
        assert_eq!(e.place(), Some("line 13 (face 0)"), "{e}");
        assert!(e.message().contains("vertex index 3 is out of range"), "{e}");
        // NaN coordinate.
        let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"))).unwrap_err();
        assert_eq!(e.place(), Some("line 11 (vertex 1)"), "{e}");
        assert!(e.message().contains("not finite"), "{e}");
        // Garbage number.
        let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n"))).unwrap_err();
        assert!(e.message().contains("found 'zero'"), "{e}");
        // Truncated ascii.
        let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\n1 0 0\n0 1"))).unwrap_err();
        assert!(e.message().contains("ends early") && e.place().unwrap().contains("vertex 2"), "{e}");
        // A face with two corners.
        let e = parse_ply(&ascii_ply(&format!("{HEAD}0 0 0\n1 0 0\n0 1 0\n2 0 1\n"))).unwrap_err();
        assert!(e.message().contains("at least 3"), "{e}");
        // Truncated binary: element named, no line.
        let m = tetra();
        let b = bytes(&m, PlyEncoding::BinaryLittleEndian);
        let e = parse_ply(&b[..b.len() - 5]).unwrap_err();
        assert_eq!(e.place(), Some("face 3"), "{e}");
        assert!(e.message().contains("ends early"), "{e}");
        let e = parse_ply(&b[..b.len() - 120]).unwrap_err();
        assert!(e.place().unwrap().starts_with("vertex "), "{e}");
        // Binary out-of-range and negative index.
        let mut bad = m.clone();
        bad.faces[2] = [0, 1, 2];
        let mut b = bytes(&bad, PlyEncoding::BinaryBigEndian);
        let n = b.len();
        // Face 3 is the last face; its layout: count, 3 × i32, cap u8. Its last index sits at n-5..n-1.
        b[n - 5..n - 1].copy_from_slice(&(-2i32).to_be_bytes());
        let e = parse_ply(&b).unwrap_err();
        assert_eq!(e.place(), Some("face 3"));
        assert!(e.message().contains("vertex index -2"), "{e}");
        // Garbage and headers.
        let e = parse_ply(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Parse);
        let e = parse_ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n").unwrap_err();
        assert!(e.message().contains("end_header"), "{e}");
        let e = parse_ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n")
            .unwrap_err();
        assert!(e.message().contains("lacks x, y or z"), "{e}");
        let e = parse_ply(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty flaot x\nend_header\n")
            .unwrap_err();
        assert!(e.place().unwrap().starts_with("line 4"), "{e}");
        let e = parse_ply(b"ply\nformat ascii 1.0\nend_header\n").unwrap_err();
        assert!(e.message().contains("no 'vertex' element"), "{e}");
        // A uint attribute above i32::MAX.
        let t =
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                 property uint id\nend_header\n0 0 0 4000000000\n";
        assert!(parse_ply(t.as_bytes()).unwrap_err().message().contains("does not fit"));
        // Keypoint beyond the vertices.
        let t = format!(
            "{}0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
            HEAD.replace("element vertex", "comment find-keypoint 9 heel\nelement vertex")
        );
        assert!(parse_ply(t.as_bytes()).unwrap_err().message().contains("vertex 9"));
    }

    #[test]
    fn nan_in_a_binary_vertex_is_named_by_the_fast_path() {
        let b = bytes(&tetra(), PlyEncoding::BinaryLittleEndian);
        let start = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        // x y z nx ny nz (f32), red green blue (u8), label (i32), prob_0 prob_1 (f32).
        let stride = 6 * 4 + 3 + 4 + 2 * 4;
        let mut b = b.clone();
        b[start + 2 * stride..start + 2 * stride + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        let e = parse_ply(&b).unwrap_err();
        assert_eq!(e.place(), Some("vertex 2"), "{e}");
        assert!(e.message().contains("not finite"), "{e}");
    }

    #[test]
    fn writing_refuses_unstorable_names_and_invalid_meshes() {
        let mut m = tetra();
        m.vertex_attributes.insert("red".into(), Attribute::scalar(AttributeValues::U8(vec![0; 4])));
        assert!(write_ply_to(&mut Vec::new(), &m, PlyEncoding::Ascii).is_err());
        let mut m = tetra();
        m.face_attributes.insert("two words".into(), Attribute::scalar(AttributeValues::U8(vec![0; 4])));
        assert!(write_ply_to(&mut Vec::new(), &m, PlyEncoding::Ascii).is_err());
        let mut m = tetra();
        m.positions[0].x = f32::NAN;
        let e = write_ply_to(&mut Vec::new(), &m, PlyEncoding::Ascii).unwrap_err();
        assert_eq!(e.place(), Some("vertex 0"));
    }
}
