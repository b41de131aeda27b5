//! The elements of a PLY payload into a [`Mesh`]: each property resolved to its
//! destination once per file (positions, normals, colours, UVs, faces, attributes), then
//! the elements read from a [`super::source::Source`].

use super::super::obj::{parse_keypoint_comment, KEYPOINT_COMMENT};
use super::source::*;
use crate::error::{Error, Result};
use crate::mesh::{Attribute, AttributeValues, Mesh, Uvs};
use glam::{Vec2, Vec3};
use ply_rs_bw::ply::Header;
use std::collections::{BTreeMap, HashMap};

#[derive(Clone, Copy, PartialEq)]
pub(super) enum VTarget {
    Pos(usize),
    Normal(usize),
    Color(usize),
    Uv(usize),
    Attr(usize),
    Skip,
}

#[derive(Clone, Copy, PartialEq)]
pub(super) enum FTarget {
    Indices,
    TexCoord,
    Attr(usize),
    Skip,
}

/// An attribute being read: its PLY type decides the stored variant.
/// The most elements reserved ahead from a count a header declares: a lying header (a
/// face count of 4·10⁹) must fail on its missing data, not abort on an allocation.
/// Larger meshes grow their buffers as the data actually arrives.
pub(super) const RESERVE_LIMIT: usize = 1 << 24;

pub(super) struct AttrBuf {
    pub(super) name: String,
    pub(super) values: AttributeValues,
}

impl AttrBuf {
    pub(super) fn new(name: &str, t: Ty, n: usize) -> AttrBuf {
        let values = match t {
            Ty::Float | Ty::Double => AttributeValues::F32(Vec::with_capacity(n.min(RESERVE_LIMIT))),
            Ty::UChar => AttributeValues::U8(Vec::with_capacity(n.min(RESERVE_LIMIT))),
            _ => AttributeValues::I32(Vec::with_capacity(n.min(RESERVE_LIMIT))),
        };
        AttrBuf { name: name.to_string(), values }
    }

    /// Reads this attribute's column of `count` fixed-stride elements.
    pub(super) fn column(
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
    pub(super) fn read<S: Source>(&mut self, src: &mut S, t: Ty) -> Result<()> {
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

pub(super) struct MeshReader {
    pub(super) nv: usize,
    pub(super) v_layout: Vec<(PType, VTarget)>,
    pub(super) f_layout: Vec<(PType, FTarget)>,
    pub(super) v_attrs: Vec<AttrBuf>,
    pub(super) f_attrs: Vec<AttrBuf>,
    pub(super) color_scale: f32,
    pub(super) has_normals: bool,
    pub(super) has_colors: bool,
    pub(super) has_vertex_uv: bool,
    pub(super) has_texcoord: bool,
    pub(super) positions: Vec<Vec3>,
    pub(super) normals: Vec<Vec3>,
    pub(super) colors: Vec<Vec3>,
    pub(super) vertex_uv: Vec<Vec2>,
    pub(super) faces: Vec<[u32; 3]>,
    /// For every triangle, the file face it came from (only kept when polygons occur).
    pub(super) face_source: Vec<u32>,
    pub(super) polygons: bool,
    pub(super) corner_uv: Vec<[Vec2; 3]>,
    /// Lenient: values past the end of an ASCII record are skipped with a warning.
    pub(super) lenient: bool,
    /// First place (and count) of records with values past their end.
    pub(super) long_records: Option<(String, usize, usize)>,
    pub(super) warnings: Vec<crate::io::Warning>,
}

pub(super) fn color_channel(name: &str) -> Option<usize> {
    match name {
        "red" | "r" | "diffuse_red" => Some(0),
        "green" | "g" | "diffuse_green" => Some(1),
        "blue" | "b" | "diffuse_blue" => Some(2),
        _ => None,
    }
}

pub(super) const UV_NAMES: [(&str, &str); 4] =
    [("s", "t"), ("u", "v"), ("texture_u", "texture_v"), ("texture_s", "texture_t")];

impl MeshReader {
    pub(super) fn new(header: &Header) -> Result<MeshReader> {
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

    pub(super) fn read_all<S: Source>(&mut self, header: &Header, src: &mut S) -> Result<()> {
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
            self.warnings.push(crate::io::Warning {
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
    pub(super) fn end_record<S: Source>(&mut self, src: &mut S, element: &str, i: usize) -> Result<()> {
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
    pub(super) fn fixed_vertices<S: Source>(&mut self, src: &mut S, count: usize) -> Result<bool> {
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
    pub(super) fn fixed_faces<S: Source>(&mut self, src: &mut S, count: usize) -> Result<bool> {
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
    pub(super) fn vertex<S: Source>(&mut self, src: &mut S) -> Result<()> {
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
    pub(super) fn face<S: Source>(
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

    pub(super) fn finish(self, header: &Header) -> Result<Mesh> {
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
pub(super) fn column(data: &[u8], stride: usize, off: usize, t: Ty, be: bool, mut f: impl FnMut(usize, f64)) {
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
pub(super) fn list_count<S: Source>(src: &mut S, ct: Ty) -> Result<usize> {
    let n = src.i64(ct)?;
    usize::try_from(n).map_err(|_| Error::parse(format!("a list has the negative length {n}")))
}

pub(super) fn skip_list<S: Source>(src: &mut S, ct: Ty, it: Ty) -> Result<()> {
    for _ in 0..list_count(src, ct)? {
        src.skip(it)?;
    }
    Ok(())
}

pub(super) fn skip_element<S: Source>(layout: &[PType], src: &mut S) -> Result<()> {
    for &p in layout {
        match p {
            PType::Scalar(t) => src.skip(t)?,
            PType::List(ct, it) => skip_list(src, ct, it)?,
        }
    }
    Ok(())
}

/// Groups `name_0, name_1, …` (consecutive, same type) into one attribute of that `dim`.
pub(super) fn group_attributes(attrs: Vec<AttrBuf>) -> BTreeMap<String, Attribute> {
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
