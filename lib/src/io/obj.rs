//! Wavefront OBJ with MTL and texture.
//!
//! # Reading
//!
//! The OBJ text is parsed by hand; `tobj` reads only the MTL files. `tobj` cannot read
//! the geometry for us even with `single_index: false`: it renumbers the vertices of
//! each object in the order the faces first use them (and drops unused ones), so vertex
//! `i` of the file would not be vertex `i` of the mesh — fatal for the FIND template,
//! whose keypoints and masks are vertex and face indices — and it gives every `o`/`g`
//! its own copy of the vertices it uses, which would split a mesh along group borders.
//! Its errors also carry no line numbers. Our parser keeps the file's order exactly:
//!
//! - `v x y z [w]` and `v x y z r g b [a]`: vertex `i` of the mesh is the `i`-th `v` line.
//!   Colours are kept when any vertex has them (vertices without get white); when a
//!   component exceeds 1 the file is taken to use 0–255 and every colour is divided by 255.
//!   `w` and alpha are dropped.
//! - `vt u [v [w]]`: [`Mesh::uvs`] holds every `vt` in file order and, per triangle, the
//!   three `vt` indices, apart from the vertex indices, so UV seams survive. Faces
//!   without UVs in a file where others have them point at one extra coordinate
//!   (0.5, 0.5) appended after the file's own.
//! - `vn`: per-corner normals become per-vertex [`Mesh::normals`]: when every corner of a
//!   vertex names the same normal it is used as is; otherwise (flat-shaded exports) the
//!   corner normals are averaged and renormalised. When only some faces have normals,
//!   normals are dropped. Vertices no face uses get a zero normal.
//! - `f` with `v`, `v/t`, `v//n` or `v/t/n` corners, negative (relative) indices
//!   included; polygons are fan-triangulated (corner 0 with each following edge), so
//!   non-convex polygons may triangulate badly. `l` and `p` elements are ignored.
//! - `o`, `g`, `s`, `usemtl` and the other grouping statements are accepted and all
//!   groups form one mesh over the one vertex list. Unknown statements are an error, so
//!   that a file that is not OBJ is not read as an empty mesh.
//! - `mtllib`: the MTL is read (relative to the OBJ's folder) and the `map_Kd` of the
//!   first material that faces use (or else the first with one) is loaded as
//!   [`Mesh::texture`], looked up beside the MTL and then beside the OBJ. A mesh carries
//!   one texture: further textures are not loaded. A missing MTL or texture file is an
//!   error naming it.
//! - FIND's cap convention: when the last `vt` is exactly (0, 0) and some faces have all
//!   three UV corners on it, those faces get the [`CAP_ATTRIBUTE`] face mask.
//! - `# find-keypoint <vertex> <name>` comments (0-based vertex index, as in
//!   `keypoints.csv`) become [`Mesh::keypoints`].
//!
//! # Writing
//!
//! `v x y z [r g b]` (shortest round-trip decimal, so f32 values read back exactly),
//! `vt`, `vn` (per vertex, referenced with the vertex's index), `f a/t/n`, one
//! `usemtl` and an `mtllib` naming `<stem>.mtl` with `map_Kd <stem>.png` written beside
//! the OBJ when the mesh has UVs and a texture. A [`CAP_ATTRIBUTE`] mask on a mesh with
//! UVs is written the FIND way: the cap faces' corners all point at a final `vt 0 0`
//! (their own UVs are replaced, as in FIND's files). OBJ has no place for other
//! attributes (e.g. the `sole` mask, labels), nor for a cap mask on a mesh without UVs
//! unless [`add_cap_carrier_uvs`] gives it placeholder UVs (`find-slice` does): write PLY
//! to keep those. Keypoints are written as `# find-keypoint` comments.

use super::Warning;
use crate::error::{Error, Result};
use crate::mesh::{Mesh, Texture, Uvs, CAP_ATTRIBUTE};
use glam::{Vec2, Vec3};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// The comment prefix that carries a keypoint in OBJ (and, as `comment find-keypoint`, in PLY).
pub const KEYPOINT_COMMENT: &str = "find-keypoint";

/// Reads an OBJ file and, when it names one, its MTL and `map_Kd` texture.
pub fn read_obj(path: &Path) -> Result<Mesh> {
    read_obj_with(path, false).map(|(m, _)| m)
}

/// [`read_obj`], lenient with attributes when `lenient` (see `io::read_mesh_lenient`).
pub fn read_obj_with(path: &Path, lenient: bool) -> Result<(Mesh, Vec<Warning>)> {
    let bytes = super::input::read_file(path, super::MeshFormat::Obj)?;
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    parse_obj_with(&bytes, Some(&folder), lenient).map_err(|e| e.with_path(path))
}

/// Reads OBJ text from a stream; `folder` is where an `mtllib` would be looked for (`None`: ignored).
pub fn read_obj_from(reader: &mut dyn BufRead, folder: Option<&Path>) -> Result<Mesh> {
    let bytes = super::input::read_stream(reader, super::MeshFormat::Obj)?;
    parse_obj(&bytes, folder)
}

/// Parses OBJ text held in memory; `folder` as for [`read_obj_from`].
pub fn parse_obj(bytes: &[u8], folder: Option<&Path>) -> Result<Mesh> {
    parse_obj_with(bytes, folder, false).map(|(m, _)| m)
}

/// [`parse_obj`], lenient with attributes when `lenient`: what it dropped comes back as warnings.
pub fn parse_obj_with(bytes: &[u8], folder: Option<&Path>, lenient: bool) -> Result<(Mesh, Vec<Warning>)> {
    Parser { lenient, ..Parser::default() }.run(bytes, folder)
}

#[derive(Default)]
struct Parser {
    positions: Vec<Vec3>,
    /// Per vertex; NaN marks a vertex without colour.
    colors: Vec<Vec3>,
    colored: usize,
    vts: Vec<Vec2>,
    vns: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    face_vt: Vec<[u32; 3]>,
    face_vn: Vec<[u32; 3]>,
    faces_with_vt: usize,
    faces_with_vn: usize,
    mtllibs: Vec<(String, usize)>,
    current_material: Option<String>,
    used_materials: Vec<String>,
    keypoints: Vec<(String, u32, usize)>,
    /// Lenient with attributes (see `io::read_mesh_lenient`).
    lenient: bool,
    /// The line being read.
    line: usize,
    /// First line (and count) of texture-coordinate indices past the file's `vt`s.
    bad_vt: Option<(usize, usize)>,
    /// The last line counted in each of `bad_vt`, `bad_vn`, `bad_color`, `short_faces`,
    /// `unknown`.
    counted: [usize; 5],
    /// The same for normal indices.
    bad_vn: Option<(usize, usize)>,
    /// First line (and count) of non-finite vertex colours.
    bad_color: Option<(usize, usize)>,
    /// First line (and count) of face lines with fewer than three corners.
    short_faces: Option<(usize, usize)>,
    /// First line (and count) of statements no OBJ reader we know of defines (an exporter's
    /// own, like OpenMesh's `vc`), and the first one's keyword.
    unknown: Option<(usize, usize)>,
    unknown_kw: String,
    warnings: Vec<Warning>,
}

/// Counts a lenient drop: the first line and how many lines (a line counts once).
fn note(slot: &mut Option<(usize, usize)>, line: usize, last: &mut usize) {
    if *last == line && slot.is_some() {
        return;
    }
    *last = line;
    match slot {
        Some((_, n)) => *n += 1,
        None => *slot = Some((line, 1)),
    }
}

const NO_INDEX: u32 = u32::MAX;

fn at_line(n: usize) -> String {
    format!("line {n}")
}

fn parse_f32(tok: &str, what: &str) -> Result<f32> {
    let x: f32 =
        tok.parse().map_err(|_| Error::parse(format!("expected a number for {what}, found '{tok}'")))?;
    if !x.is_finite() {
        return Err(Error::invalid_data(format!("{what} '{tok}' is not finite"))
            .with_fix("remove or repair NaN/Inf values before processing"));
    }
    Ok(x)
}

impl Parser {
    fn run(mut self, bytes: &[u8], folder: Option<&Path>) -> Result<(Mesh, Vec<Warning>)> {
        let mut corners: Vec<[u32; 3]> = Vec::with_capacity(8);
        // A statement continued on the next line with a trailing `\` (the OBJ spec allows it).
        let mut joined: Vec<u8> = Vec::new();
        let mut first_line = 0;
        for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
            let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
            if let Some(head) = raw.trim_ascii_end().strip_suffix(b"\\") {
                if joined.is_empty() {
                    first_line = i + 1;
                }
                joined.extend_from_slice(head);
                joined.push(b' ');
                continue;
            }
            let (n, whole);
            if joined.is_empty() {
                n = i + 1;
                whole = raw;
            } else {
                n = first_line;
                joined.extend_from_slice(raw);
                whole = &joined[..];
            }
            let raw = whole.trim_ascii();
            self.line = n;
            if raw.is_empty() {
                joined.clear();
                continue;
            }
            if raw[0] == b'#' {
                self.comment(raw, n)?;
                joined.clear();
                continue;
            }
            let line = std::str::from_utf8(raw).map_err(|_| {
                Error::parse("the line is not text (invalid UTF-8)")
                    .at(at_line(n))
                    .with_fix("give a text OBJ file; is this a binary file?")
            })?;
            self.statement(line, &mut corners).map_err(|e| e.at(at_line(n)))?;
            joined.clear();
        }
        self.finish(folder)
    }

    fn comment(&mut self, raw: &[u8], n: usize) -> Result<()> {
        let Ok(text) = std::str::from_utf8(&raw[1..]) else { return Ok(()) };
        let Some(rest) = text.trim_start().strip_prefix(KEYPOINT_COMMENT) else { return Ok(()) };
        let (v, name) = parse_keypoint_comment(rest).map_err(|e| e.at(at_line(n)))?;
        self.keypoints.push((name, v, n));
        Ok(())
    }

    fn statement(&mut self, line: &str, corners: &mut Vec<[u32; 3]>) -> Result<()> {
        let mut it = line.split_ascii_whitespace();
        let kw = it.next().unwrap_or("");
        match kw {
            "v" => {
                let mut c = [0f32; 7];
                let mut k = 0;
                let mut bad_color = false;
                for tok in it {
                    if k == 7 {
                        return Err(Error::parse("too many numbers on a vertex line (at most 7)"));
                    }
                    c[k] = match parse_f32(tok, if k < 3 { "a coordinate" } else { "a colour or weight" }) {
                        // A colour that parses but is not finite (NaN, inf): the colours go,
                        // the vertex stays. Text that is no number at all stays an error.
                        Err(_) if k >= 3 && self.lenient && tok.parse::<f32>().is_ok() => {
                            bad_color = true;
                            0.0
                        }
                        r => r?,
                    };
                    k += 1;
                }
                if bad_color {
                    note(&mut self.bad_color, self.line, &mut self.counted[2]);
                }
                let color = match k {
                    3 | 4 => None,
                    6 | 7 => Some(Vec3::new(c[3], c[4], c[5])),
                    _ => {
                        return Err(Error::parse(format!(
                            "a vertex needs 3 coordinates (x y z), optionally followed by r g b; found {k} numbers"
                        ))
                        .with_fix("the file may be truncated or not an OBJ file"))
                    }
                };
                self.positions.push(Vec3::new(c[0], c[1], c[2]));
                if let Some(col) = color {
                    if self.colors.len() + 1 < self.positions.len() {
                        self.colors.resize(self.positions.len() - 1, Vec3::NAN);
                    }
                    self.colors.push(col);
                    self.colored += 1;
                }
            }
            "vt" => {
                let mut c = [0f32; 2];
                let mut k = 0;
                for tok in it {
                    let x = parse_f32(tok, "a texture coordinate")?;
                    if k < 2 {
                        c[k] = x;
                    }
                    k += 1;
                }
                if !(1..=3).contains(&k) {
                    return Err(Error::parse(format!(
                        "a texture coordinate needs 1 to 3 numbers (u v), found {k}"
                    )));
                }
                self.vts.push(Vec2::new(c[0], c[1]));
            }
            "vn" => {
                let mut c = [0f32; 3];
                let mut k = 0;
                for tok in it {
                    if k == 3 {
                        return Err(Error::parse("a normal needs 3 numbers, found more"));
                    }
                    c[k] = parse_f32(tok, "a normal component")?;
                    k += 1;
                }
                if k != 3 {
                    return Err(Error::parse(format!("a normal needs 3 numbers (x y z), found {k}")));
                }
                self.vns.push(Vec3::from_array(c));
            }
            "f" | "fo" => {
                corners.clear();
                for tok in it {
                    let c = self.corner(tok)?;
                    corners.push(c);
                }
                if corners.len() < 3 && self.lenient {
                    note(&mut self.short_faces, self.line, &mut self.counted[3]);
                    return Ok(());
                }
                self.face(corners)?;
            }
            "mtllib" => {
                let rest = line[kw.len()..].trim();
                if rest.is_empty() {
                    return Err(Error::parse("mtllib names no file"));
                }
                self.mtllibs.push((rest.to_string(), 0));
            }
            "usemtl" => {
                self.current_material = Some(line[kw.len()..].trim().to_string());
            }
            // Grouping, smoothing and free-form statements carry nothing a mesh keeps.
            "o" | "g" | "s" | "mg" | "l" | "p" | "vp" | "cstype" | "deg" | "bmat" | "step" | "curv"
            | "curv2" | "surf" | "parm" | "trim" | "hole" | "scrv" | "sp" | "end" | "con" | "bevel"
            | "c_interp" | "d_interp" | "lod" | "usemap" | "maplib" | "shadow_obj" | "trace_obj"
            | "ctech" | "stech" | "call" | "csh" => {}
            // An exporter's own statement (a keyword, not garbage) carries nothing the geometry
            // needs: lenient reads skip it with one warning.
            _ if self.lenient
                && kw.len() <= 32
                && kw.starts_with(|c: char| c.is_ascii_alphabetic())
                && kw.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') =>
            {
                if self.unknown.is_none() {
                    self.unknown_kw = kw.to_string();
                }
                note(&mut self.unknown, self.line, &mut self.counted[4]);
            }
            _ => {
                let shown: String = kw.chars().take(20).collect();
                return Err(Error::parse(format!("unknown OBJ statement '{shown}'"))
                    .with_fix("is this an OBJ file? remove or comment out (#) the line"));
            }
        }
        Ok(())
    }

    /// One face corner `v`, `v/t`, `v//n` or `v/t/n` as 0-based indices (`NO_INDEX` when absent).
    fn corner(&mut self, tok: &str) -> Result<[u32; 3]> {
        let mut parts = tok.split('/');
        let mut out = [NO_INDEX; 3];
        let limits = [
            (self.positions.len(), "vertex", "vertices"),
            (self.vts.len(), "texture coordinate", "texture coordinates"),
            (self.vns.len(), "normal", "normals"),
        ];
        for (k, &(len, what, plural)) in limits.iter().enumerate() {
            let Some(p) = parts.next() else { break };
            if p.is_empty() {
                if k == 0 {
                    return Err(Error::parse(format!("face corner '{tok}' has no vertex index")));
                }
                continue;
            }
            let i: i64 = p.parse().map_err(|_| {
                Error::parse(format!("expected an index in face corner '{tok}', found '{p}'"))
                    .with_fix("the file may be truncated or not an OBJ file")
            })?;
            let idx = if i > 0 { i - 1 } else { len as i64 + i };
            if i == 0 || idx < 0 || idx >= len as i64 {
                // A texture coordinate or normal that is not there: lenient reads drop the
                // attribute (for the whole mesh) and keep the face.
                if k > 0 && self.lenient {
                    if k == 1 {
                        note(&mut self.bad_vt, self.line, &mut self.counted[0]);
                    } else {
                        note(&mut self.bad_vn, self.line, &mut self.counted[1]);
                    }
                    out[k] = 0;
                    continue;
                }
                return Err(Error::invalid_data(format!(
                    "{what} index {i} is out of range (the file has {len} {plural} before this line)"
                )));
            }
            out[k] = idx as u32;
        }
        if parts.next().is_some() {
            return Err(Error::parse(format!("face corner '{tok}' has more than three indices")));
        }
        Ok(out)
    }

    fn face(&mut self, corners: &[[u32; 3]]) -> Result<()> {
        if corners.len() < 3 {
            return Err(Error::parse(format!("a face needs at least 3 vertices, found {}", corners.len()))
                .with_fix("the file may be truncated"));
        }
        let has = |k: usize| corners[0][k] != NO_INDEX;
        let (has_vt, has_vn) = (has(1), has(2));
        if corners.iter().any(|c| (c[1] != NO_INDEX) != has_vt || (c[2] != NO_INDEX) != has_vn) {
            return Err(Error::parse("the corners of a face mix formats (v, v/t, v//n, v/t/n)")
                .with_fix("give every corner of a face the same form"));
        }
        if let Some(m) = &self.current_material {
            if !self.used_materials.contains(m) {
                self.used_materials.push(m.clone());
            }
        }
        for i in 1..corners.len() - 1 {
            let (a, b, c) = (corners[0], corners[i], corners[i + 1]);
            self.faces.push([a[0], b[0], c[0]]);
            self.face_vt.push([a[1], b[1], c[1]]);
            self.face_vn.push([a[2], b[2], c[2]]);
            self.faces_with_vt += has_vt as usize;
            self.faces_with_vn += has_vn as usize;
        }
        Ok(())
    }

    fn finish(mut self, folder: Option<&Path>) -> Result<(Mesh, Vec<Warning>)> {
        let mut warnings = std::mem::take(&mut self.warnings);
        let mut warn = |slot: Option<(usize, usize)>, what: &str, dropped: &str| {
            if let Some((line, n)) = slot {
                let more = if n > 1 { format!(" (and {} more lines)", n - 1) } else { String::new() };
                warnings.push(Warning {
                    place: Some(at_line(line)),
                    message: format!("{what}{more}: {dropped}"),
                });
            }
        };
        warn(
            self.bad_vt,
            &format!("a texture coordinate index past the file's {} texture coordinates", self.vts.len()),
            "the UVs (and texture) dropped",
        );
        warn(
            self.bad_vn,
            &format!("a normal index past the file's {} normals", self.vns.len()),
            "the normals dropped",
        );
        warn(self.bad_color, "a vertex colour that is not finite", "the vertex colours dropped");
        warn(self.short_faces, "a face line with fewer than 3 corners", "the line skipped");
        warn(
            self.unknown,
            &format!("a statement OBJ does not define ('{}')", self.unknown_kw),
            "the line skipped",
        );
        if self.bad_vt.is_some() {
            self.faces_with_vt = 0;
        }
        if self.bad_vn.is_some() {
            self.faces_with_vn = 0;
        }
        if self.bad_color.is_some() {
            self.colored = 0;
        }
        let lenient = self.lenient;
        if self.positions.is_empty() {
            return Err(Error::invalid_data("the file holds no vertices (no 'v' lines)")
                .with_fix("give an OBJ mesh file"));
        }
        let nv = self.positions.len();
        let nf = self.faces.len();
        let mut mesh = Mesh::new(self.positions, self.faces);
        if self.colored > 0 {
            let mut colors = self.colors;
            colors.resize(nv, Vec3::NAN);
            let byte_scale = colors.iter().any(|c| c.max_element() > 1.0);
            for c in &mut colors {
                if c.is_nan() {
                    *c = Vec3::ONE;
                } else if byte_scale {
                    *c /= 255.0;
                }
            }
            mesh.colors = Some(colors);
        }
        if self.faces_with_vt > 0 {
            let mut coords = self.vts;
            let mut faces = self.face_vt;
            // FIND's cap convention, on the file's own last vt.
            let last = coords.len() as u32 - 1;
            if coords[last as usize] == Vec2::ZERO {
                let cap: Vec<bool> = faces.iter().map(|t| *t == [last; 3]).collect();
                if cap.iter().any(|&c| c) {
                    mesh.set_face_mask(CAP_ATTRIBUTE, &cap);
                }
            }
            if self.faces_with_vt < nf {
                let filler = coords.len() as u32;
                coords.push(Vec2::splat(0.5));
                for t in faces.iter_mut().filter(|t| t[0] == NO_INDEX) {
                    *t = [filler; 3];
                }
            }
            mesh.uvs = Some(Uvs { coords, faces });
        }
        if self.faces_with_vn == nf && nf > 0 {
            mesh.normals = Some(vertex_normals(nv, &mesh.faces, &self.face_vn, &self.vns));
        }
        for (name, v, line) in self.keypoints {
            if v as usize >= nv {
                return Err(Error::invalid_data(format!(
                    "keypoint '{name}' names vertex {v} but the file has {nv} vertices"
                ))
                .at(at_line(line)));
            }
            mesh.keypoints.insert(name, v);
        }
        if let (Some(folder), false) = (folder, self.mtllibs.is_empty()) {
            match load_texture(folder, &self.mtllibs, &self.used_materials) {
                Ok(t) => mesh.texture = t,
                // A missing MTL or texture file: the geometry is whole, the texture goes.
                Err(e) if lenient && e.kind() == crate::error::ErrorKind::Io => {
                    let what = match e.path() {
                        Some(p) => format!("{} cannot be read ({})", p.display(), e.message()),
                        None => e.message().to_string(),
                    };
                    warnings.push(Warning {
                        place: None,
                        message: format!("{what}: the material and texture dropped"),
                    });
                }
                Err(e) => return Err(e),
            }
        }
        Ok((mesh, warnings))
    }
}

/// Per-vertex normals from per-corner ones: the shared normal where all corners agree,
/// else the renormalised mean.
fn vertex_normals(nv: usize, faces: &[[u32; 3]], face_vn: &[[u32; 3]], vns: &[Vec3]) -> Vec<Vec3> {
    let mut chosen = vec![NO_INDEX; nv];
    let mut consistent = true;
    'outer: for (t, n) in faces.iter().zip(face_vn) {
        for k in 0..3 {
            let v = t[k] as usize;
            if chosen[v] == NO_INDEX {
                chosen[v] = n[k];
            } else if chosen[v] != n[k] && vns[chosen[v] as usize] != vns[n[k] as usize] {
                consistent = false;
                break 'outer;
            }
        }
    }
    if consistent {
        return chosen.iter().map(|&n| if n == NO_INDEX { Vec3::ZERO } else { vns[n as usize] }).collect();
    }
    let mut sum = vec![Vec3::ZERO; nv];
    for (t, n) in faces.iter().zip(face_vn) {
        for k in 0..3 {
            sum[t[k] as usize] += vns[n[k] as usize];
        }
    }
    sum.iter().map(|s| s.normalize_or_zero()).collect()
}

/// Parses the text after `find-keypoint`: `<vertex> <name>`.
pub(crate) fn parse_keypoint_comment(rest: &str) -> Result<(u32, String)> {
    let rest = rest.trim();
    let (idx, name) = rest.split_once(|c: char| c.is_ascii_whitespace()).unwrap_or((rest, ""));
    let v: u32 = idx.parse().map_err(|_| {
        Error::parse(format!("a {KEYPOINT_COMMENT} comment needs '<vertex index> <name>', found '{rest}'"))
    })?;
    let name = name.trim();
    if name.is_empty() {
        return Err(Error::parse(format!("the {KEYPOINT_COMMENT} comment for vertex {v} has no name")));
    }
    Ok((v, name.to_string()))
}

/// Checks that a keypoint name can be written on one comment line and read back as is.
pub(crate) fn check_keypoint_name(name: &str) -> Result<()> {
    if name.is_empty() || name.trim() != name || name.contains(['\n', '\r']) {
        return Err(Error::invalid_argument(format!(
            "keypoint name {name:?} cannot be stored in a file comment (empty, surrounding spaces or a line break)"
        ))
        .with_fix("rename the keypoint"));
    }
    Ok(())
}

/// The largest material (MTL) file read: 16 MB, thousands of materials.
pub const MAX_MTL_BYTES: u64 = 16_000_000;

fn load_texture(folder: &Path, mtllibs: &[(String, usize)], used: &[String]) -> Result<Option<Texture>> {
    let mut materials = Vec::new();
    for (names, _) in mtllibs {
        for name in names.split_ascii_whitespace() {
            // A name from the file: never followed outside the OBJ's folder.
            let mtl_path = crate::io::names::join(folder, name, crate::io::names::Name::Relative, "mtllib")
                .map_err(|e| e.at("mtllib"))?;
            crate::io::names::ensure_regular(&mtl_path, "mtllib")?;
            let size = std::fs::metadata(&mtl_path).map(|m| m.len()).unwrap_or(0);
            if size > MAX_MTL_BYTES {
                // A material file is a few lines a material; one of gigabytes is not one.
                return Err(Error::new(
                    crate::error::ErrorKind::Io,
                    format!(
                        "the material file is {} MB; one over {} MB is not read",
                        size / 1_000_000,
                        MAX_MTL_BYTES / 1_000_000
                    ),
                )
                .with_path(&mtl_path)
                .at("mtllib")
                .with_fix("give the OBJ its own small MTL file, or remove the mtllib line"));
            }
            let file = std::fs::File::open(&mtl_path).map_err(|e| {
                Error::io(e)
                    .with_path(&mtl_path)
                    .at("mtllib")
                    .with_fix("put the MTL file beside the OBJ, or remove the mtllib line")
            })?;
            let (mats, _) = tobj::load_mtl_buf(&mut std::io::BufReader::new(file)).map_err(|e| {
                Error::parse(format!("cannot read the material file: {e}")).with_path(&mtl_path)
            })?;
            let dir = mtl_path.parent().map(Path::to_path_buf).unwrap_or_else(|| folder.to_path_buf());
            materials.extend(mats.into_iter().map(|m| (m, dir.clone(), mtl_path.clone())));
        }
    }
    let with_texture = |m: &&(tobj::Material, PathBuf, PathBuf)| m.0.diffuse_texture.is_some();
    let pick = used
        .iter()
        .find_map(|u| materials.iter().filter(with_texture).find(|m| &m.0.name == u))
        .or_else(|| materials.iter().find(with_texture));
    let Some((mat, dir, mtl_path)) = pick else { return Ok(None) };
    let spec = mat.diffuse_texture.as_deref().unwrap_or_default().trim();
    // `map_Kd -s 1 1 1 -o 0 0 0 file.png`: options come first; the file name is last.
    let file =
        if spec.starts_with('-') { spec.split_ascii_whitespace().last().unwrap_or(spec) } else { spec };
    // A name from the file: a relative path below the MTL's (or the OBJ's) folder is
    // followed; an absolute path or one with `..` (Blender writes absolute ones) is not —
    // only its bare file name is looked for beside the MTL, as trimesh does.
    use crate::io::names::{refusal, Name};
    let outside = refusal(file, Name::Relative);
    let candidates: Vec<PathBuf> = match outside {
        None => [dir.as_path(), folder]
            .iter()
            .map(|d| crate::io::names::join(d, file, Name::Relative, "map_Kd"))
            .collect::<Result<_>>()?,
        Some(_) => {
            let bare = file.rsplit(['/', '\\']).next().unwrap_or_default();
            match refusal(bare, Name::Plain) {
                None => vec![dir.join(bare)],
                Some(_) => Vec::new(),
            }
        }
    };
    // The first that is there; a FIFO, device or folder is refused, never opened.
    let found = candidates.iter().find(|p| std::fs::metadata(p).is_ok());
    if let Some(p) = found {
        crate::io::names::ensure_regular(p, "map_Kd").map_err(|e| e.with_path(mtl_path))?;
    }
    let Some(tex_path) = found else {
        let looked = match candidates.first() {
            Some(c) => format!("looked for {}", c.display()),
            None => "no file name to look for".into(),
        };
        let why = outside
            .map(|w| format!("; the name {w}, so only its file name is looked for beside the MTL"))
            .unwrap_or_default();
        return Err(Error::new(
            crate::error::ErrorKind::Io,
            format!(
                "the texture '{}' named by map_Kd of material '{}' in {} is missing ({looked}{why})",
                file.chars().take(200).collect::<String>(),
                mat.name,
                mtl_path.display(),
            ),
        )
        .with_fix("put the texture image beside the MTL file, or remove the map_Kd line"));
    };
    read_texture_image(tex_path).map(Some)
}

/// Reads a texture image (PNG or JPEG) as RGB.
pub(crate) fn read_texture_image(path: &Path) -> Result<Texture> {
    crate::io::names::ensure_regular(path, "the mesh as its texture")?;
    if !path.is_file() {
        return Err(Error::new(crate::error::ErrorKind::Io, "the texture image is missing").with_path(path));
    }
    let image = image::open(path)
        .map_err(|e| {
            Error::parse(format!("cannot read the texture image: {e}"))
                .with_path(path)
                .with_source(e)
                .with_fix("give a PNG or JPEG texture")
        })?
        .to_rgb8();
    Ok(Texture { path: path.to_path_buf(), image })
}

/// Writes an OBJ file, plus its MTL and texture PNG beside it when the mesh has a texture
/// (all three atomically, renamed into place together).
pub fn write_obj(path: &Path, mesh: &Mesh) -> Result<()> {
    let mut outputs = crate::io::Outputs::new();
    stage_obj(&mut outputs, path, mesh)?;
    outputs.commit()
}

/// Writes OBJ text; `mtllib` names the MTL file to reference (`None`: no material).
pub fn write_obj_to(writer: &mut dyn Write, mesh: &Mesh, mtllib: Option<&str>) -> Result<()> {
    let mut w = ObjWriter { out: writer, buf: Vec::with_capacity(1 << 20), f: zmij::Buffer::new() };
    w.mesh(mesh, mtllib)?;
    w.flush()
}

/// Stages an OBJ at `path` in `outputs`, with its MTL and texture PNG beside it when the
/// mesh has a texture: all three are renamed into place together when `outputs` commits
/// (the OBJ last), so a failure or a kill never leaves an orphan MTL or half a PNG. A
/// `path` that is a device or FIFO ([`crate::io::atomic::is_direct`]) gets the OBJ alone,
/// as stdout does.
pub fn stage_obj(outputs: &mut crate::io::Outputs, path: &Path, mesh: &Mesh) -> Result<()> {
    let mut mtllib = None;
    // A device or FIFO has no folder for the MTL and PNG to go beside it (as stdout has none).
    let files = if crate::io::atomic::is_direct(path) { None } else { material_files(path, mesh) };
    if let Some((mtl_name, mtl_path, mtl, png_path, tex)) = files {
        outputs.stage(&mtl_path, |tmp| std::fs::write(tmp, &mtl).map_err(|e| Error::io(e).with_path(tmp)))?;
        outputs.stage(&png_path, |tmp| save_texture(&tex.image, tmp))?;
        mtllib = Some(mtl_name);
    }
    outputs.stage(path, |tmp| write_obj_file(tmp, mesh, mtllib.as_deref()))
}

/// The MTL name, MTL path, MTL text, PNG path and texture of an OBJ at `path`, when the
/// mesh has a texture and UVs.
fn material_files<'m>(
    path: &Path,
    mesh: &'m Mesh,
) -> Option<(String, PathBuf, String, PathBuf, &'m Texture)> {
    let (Some(tex), Some(_)) = (&mesh.texture, &mesh.uvs) else { return None };
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or("mesh".into());
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let (mtl_name, png_name) = (format!("{stem}.mtl"), format!("{stem}.png"));
    let mtl = format!("# written by find\nnewmtl material_0\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nd 1\nillum 1\nmap_Kd {png_name}\n");
    Some((mtl_name.clone(), dir.join(&mtl_name), mtl, dir.join(&png_name), tex))
}

pub(crate) fn save_texture(image: &image::RgbImage, path: &Path) -> Result<()> {
    image.save_with_format(path, image::ImageFormat::Png).map_err(|e| {
        Error::new(crate::error::ErrorKind::Io, format!("cannot write the texture: {e}"))
            .with_path(path)
            .with_source(e)
    })
}

fn write_obj_file(path: &Path, mesh: &Mesh, mtllib: Option<&str>) -> Result<()> {
    let mut file = std::fs::File::create(path).map_err(|e| Error::io(e).with_path(path))?;
    write_obj_to(&mut file, mesh, mtllib).map_err(|e| e.with_path(path))?;
    file.flush().map_err(|e| Error::io(e).with_path(path))
}

struct ObjWriter<'a> {
    out: &'a mut dyn Write,
    buf: Vec<u8>,
    f: zmij::Buffer,
}

impl ObjWriter<'_> {
    #[inline]
    fn float(&mut self, x: f32) {
        self.buf.push(b' ');
        let s = self.f.format_finite(x);
        // "1.0" → "1": shorter files, same value.
        self.buf.extend_from_slice(s.strip_suffix(".0").unwrap_or(s).as_bytes());
    }

    #[inline]
    fn index(&mut self, i: u32) {
        self.buf.extend_from_slice(itoa::Buffer::new().format(i as u64 + 1).as_bytes());
    }

    fn maybe_flush(&mut self) -> Result<()> {
        if self.buf.len() >= (1 << 20) - 256 {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        self.out.write_all(&self.buf)?;
        self.buf.clear();
        Ok(())
    }

    fn mesh(&mut self, mesh: &Mesh, mtllib: Option<&str>) -> Result<()> {
        mesh.check_writable()?;
        self.buf.extend_from_slice(b"# written by find\n");
        if let Some(m) = mtllib {
            self.buf.extend_from_slice(format!("mtllib {m}\n").as_bytes());
        }
        for (name, &v) in &mesh.keypoints {
            check_keypoint_name(name)?;
            self.buf.extend_from_slice(format!("# {KEYPOINT_COMMENT} {v} {name}\n").as_bytes());
        }
        let colors = mesh.colors.as_deref();
        for (i, p) in mesh.positions.iter().enumerate() {
            self.buf.push(b'v');
            self.float(p.x);
            self.float(p.y);
            self.float(p.z);
            if let Some(c) = colors {
                let c = c[i];
                self.float(c.x);
                self.float(c.y);
                self.float(c.z);
            }
            self.buf.push(b'\n');
            self.maybe_flush()?;
        }
        // UV corners, with FIND's cap convention.
        let uv_faces: Option<Vec<[u32; 3]>> = mesh.uvs.as_ref().map(|uv| {
            let cap = mesh.face_mask(CAP_ATTRIBUTE).filter(|c| c.iter().any(|&x| x));
            let last = uv.coords.len() as u32 - 1;
            let last_is_zero = uv.coords.last() == Some(&Vec2::ZERO);
            let on_last = |t: &[u32; 3]| *t == [last; 3];
            let mut extra = None;
            let mut faces = uv.faces.clone();
            match &cap {
                Some(cap) => {
                    let already = last_is_zero && uv.faces.iter().zip(cap).all(|(t, &c)| on_last(t) == c);
                    if !already {
                        extra = Some(Vec2::ZERO);
                        for (t, &c) in faces.iter_mut().zip(cap) {
                            if c {
                                *t = [last + 1; 3];
                            }
                        }
                    }
                }
                None => {
                    // Without a cap mask, no face may look like a cap when read back:
                    // an unused final coordinate that is not (0, 0) disables the convention.
                    if last_is_zero && uv.faces.iter().any(on_last) {
                        extra = Some(Vec2::splat(0.5));
                    }
                }
            }
            for c in uv.coords.iter().chain(extra.iter()) {
                self.buf.extend_from_slice(b"vt");
                self.float(c.x);
                self.float(c.y);
                self.buf.push(b'\n');
            }
            faces
        });
        self.maybe_flush()?;
        if let Some(n) = &mesh.normals {
            for v in n {
                self.buf.extend_from_slice(b"vn");
                self.float(v.x);
                self.float(v.y);
                self.float(v.z);
                self.buf.push(b'\n');
                self.maybe_flush()?;
            }
        }
        if mtllib.is_some() {
            self.buf.extend_from_slice(b"usemtl material_0\n");
        }
        let has_n = mesh.normals.is_some();
        let mut ib = itoa::Buffer::new();
        for (f, t) in mesh.faces.iter().enumerate() {
            self.buf.push(b'f');
            for k in 0..3 {
                self.buf.push(b' ');
                self.buf.extend_from_slice(ib.format(t[k] as u64 + 1).as_bytes());
                match (&uv_faces, has_n) {
                    (Some(uv), _) => {
                        self.buf.push(b'/');
                        self.index(uv[f][k]);
                        if has_n {
                            self.buf.push(b'/');
                            self.buf.extend_from_slice(ib.format(t[k] as u64 + 1).as_bytes());
                        }
                    }
                    (None, true) => {
                        self.buf.extend_from_slice(b"//");
                        self.buf.extend_from_slice(ib.format(t[k] as u64 + 1).as_bytes());
                    }
                    (None, false) => {}
                }
            }
            self.buf.push(b'\n');
            self.maybe_flush()?;
        }
        Ok(())
    }
}

/// Lets a [`CAP_ATTRIBUTE`] mask survive OBJ on a mesh without UVs: gives every face a
/// placeholder UV (0.5, 0.5), so that the writer can point the cap faces at a final
/// `vt 0 0` (FIND's convention, the only place OBJ has for the mask). Does nothing to a
/// mesh with UVs or without a cap.
pub fn add_cap_carrier_uvs(mesh: &mut Mesh) {
    let has_cap = mesh.face_mask(CAP_ATTRIBUTE).is_some_and(|c| c.iter().any(|&x| x));
    if mesh.uvs.is_none() && has_cap {
        mesh.uvs = Some(Uvs { coords: vec![Vec2::splat(0.5)], faces: vec![[0; 3]; mesh.face_count()] });
    }
}

#[cfg(test)]
mod tests;
