//! STL, binary and ASCII: triangles only, no shared vertices, no attributes.
//!
//! # Reading
//!
//! - **Which encoding**: a file whose length is exactly `84 + 50·n` for the triangle count
//!   `n` in bytes 80–83 is binary, whatever its 80-byte header says (CAD exporters write
//!   binary files whose header begins with `solid`); otherwise it is ASCII when it begins
//!   with `solid` (any case, with or without a name), and an error otherwise.
//! - **ASCII**: `facet normal … outer loop vertex x y z ×3 endloop endfacet`, keywords in any
//!   case, any whitespace; several `solid … endsolid` blocks are read one after another
//!   into one mesh. A facet with other than three vertices, a truncated file or a number
//!   that does not parse is an error naming the line.
//! - **Welding**: STL repeats every corner, so vertices with bit-identical coordinates are
//!   merged (tolerance 0: exporters write a shared corner as the same float; trimesh's
//!   default merge rounds to 1e-8 and gives the same counts on such files). Stored normals
//!   are ignored (they are recomputed from the winding where needed).
//! - Non-finite coordinates are errors naming the facet.
//!
//! # Writing
//!
//! Binary little-endian: an 80-byte header (`binary STL written by find`), the count, and
//! per face its unit normal (from the winding), three corners and a zero attribute word.
//!
//! Hand-written rather than `stl_io`: that crate's reader takes a binary file whose header
//! starts with `solid ` for ASCII (and fails), takes an ASCII file starting `solid` without
//! a name for binary, and stops at the first `endsolid`; its readers are private, so the
//! detection cannot be done around it. The format is 50 bytes a face.

use std::collections::HashMap;
use std::io::{BufRead, Write};
use std::path::Path;

use glam::Vec3;

use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// Reads an STL file.
pub fn read_stl(path: &Path) -> Result<Mesh> {
    let bytes = super::input::read_file(path, super::MeshFormat::Stl)?;
    parse_stl(&bytes).map_err(|e| e.with_path(path))
}

/// Reads STL from a stream (the whole stream is read).
pub fn read_stl_from(reader: &mut dyn BufRead) -> Result<Mesh> {
    let bytes = super::input::read_stream(reader, super::MeshFormat::Stl)?;
    parse_stl(&bytes)
}

/// Parses STL bytes (binary or ASCII, see the module doc).
pub fn parse_stl(bytes: &[u8]) -> Result<Mesh> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        if 84 + 50 * n == bytes.len() as u64 {
            return parse_binary(bytes, n as usize);
        }
    }
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(5)]).to_ascii_lowercase();
    // A "solid" file that is not text is a binary one whose size is off: say that.
    if head == "solid" && std::str::from_utf8(bytes).is_ok() {
        return parse_ascii(bytes);
    }
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        return Err(Error::parse(format!(
            "a binary STL declaring {n} triangles must be {} bytes long, this one is {}",
            84 + 50 * n,
            bytes.len()
        ))
        .with_fix("the file may be truncated (or it is not STL)"));
    }
    Err(Error::parse("not an STL file (too short for binary, and it does not begin with 'solid')")
        .with_fix("give a binary or ASCII STL file"))
}

/// Merges corners with bit-identical coordinates into shared vertices.
#[derive(Default)]
struct Welder {
    index: HashMap<[u32; 3], u32>,
    positions: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
}

impl Welder {
    fn vertex(&mut self, p: Vec3) -> u32 {
        *self.index.entry(crate::mesh::position_key(p)).or_insert_with(|| {
            self.positions.push(p);
            (self.positions.len() - 1) as u32
        })
    }

    fn triangle(&mut self, corners: [Vec3; 3], facet: usize) -> Result<()> {
        if let Some(c) = corners.iter().find(|c| !c.is_finite()) {
            return Err(
                Error::invalid_data(format!("a corner {c} is not finite")).at(format!("facet {facet}"))
            );
        }
        let f = corners.map(|c| self.vertex(c));
        self.faces.push(f);
        Ok(())
    }

    fn finish(self) -> Result<Mesh> {
        if self.faces.is_empty() {
            return Err(Error::invalid_data("the STL file holds no triangles").with_fix("give a mesh file"));
        }
        Ok(Mesh::new(self.positions, self.faces))
    }
}

fn parse_binary(bytes: &[u8], n: usize) -> Result<Mesh> {
    let mut w = Welder::default();
    let f32_at = |o: usize| f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    for i in 0..n {
        let base = 84 + 50 * i + 12; // skip the stored normal
        let c =
            |k: usize| Vec3::new(f32_at(base + 12 * k), f32_at(base + 12 * k + 4), f32_at(base + 12 * k + 8));
        w.triangle([c(0), c(1), c(2)], i)?;
    }
    w.finish()
}

fn parse_ascii(bytes: &[u8]) -> Result<Mesh> {
    let text = std::str::from_utf8(bytes).expect("checked by parse_stl");
    let mut w = Welder::default();
    let mut corners: Vec<Vec3> = Vec::with_capacity(3);
    let mut in_facet = false;
    let mut facet = 0;
    for (i, line) in text.lines().enumerate() {
        let at = || format!("line {}", i + 1);
        let mut tok = line.split_whitespace();
        let Some(key) = tok.next() else { continue };
        match key.to_ascii_lowercase().as_str() {
            "solid" | "endsolid" | "outer" | "endloop" => {}
            "facet" => {
                in_facet = true;
                corners.clear();
            }
            "vertex" => {
                if !in_facet {
                    return Err(Error::parse("a vertex outside a facet").at(at()));
                }
                let mut xyz = [0f32; 3];
                for c in &mut xyz {
                    let t =
                        tok.next().ok_or_else(|| Error::parse("a vertex needs three numbers").at(at()))?;
                    *c = t
                        .parse()
                        .map_err(|_| Error::parse(format!("expected a number, found '{t}'")).at(at()))?;
                }
                corners.push(Vec3::from_array(xyz));
            }
            "endfacet" => {
                if corners.len() != 3 {
                    return Err(Error::parse(format!(
                        "a facet with {} vertices (STL facets have 3)",
                        corners.len()
                    ))
                    .at(at()));
                }
                w.triangle([corners[0], corners[1], corners[2]], facet).map_err(|e| e.at(at()))?;
                facet += 1;
                in_facet = false;
            }
            other => return Err(Error::parse(format!("unexpected '{other}' in an ASCII STL")).at(at())),
        }
    }
    if in_facet {
        return Err(Error::parse("the file ends inside a facet").with_fix("the file may be truncated"));
    }
    w.finish()
}

/// Writes binary STL to a file.
pub fn write_stl(path: &Path, mesh: &Mesh) -> Result<()> {
    let mut file =
        std::io::BufWriter::new(std::fs::File::create(path).map_err(|e| Error::io(e).with_path(path))?);
    write_stl_to(&mut file, mesh).map_err(|e| e.with_path(path))?;
    file.flush().map_err(|e| Error::io(e).with_path(path))
}

/// Writes binary STL to a stream.
pub fn write_stl_to(writer: &mut dyn Write, mesh: &Mesh) -> Result<()> {
    mesh.check_writable()?;
    let n = u32::try_from(mesh.face_count())
        .map_err(|_| Error::invalid_argument("STL holds at most 2^32 − 1 triangles"))?;
    let mut buf = Vec::with_capacity(84 + 50 * mesh.face_count());
    let mut header = [b' '; 80];
    header[..27].copy_from_slice(b"binary STL written by find\0");
    buf.extend_from_slice(&header);
    buf.extend_from_slice(&n.to_le_bytes());
    for f in 0..mesh.face_count() {
        let normal = mesh.face_normal(f);
        for v in std::iter::once(normal).chain(mesh.triangle(f)) {
            for c in v.to_array() {
                buf.extend_from_slice(&c.to_le_bytes());
            }
        }
        buf.extend_from_slice(&[0, 0]);
    }
    writer.write_all(&buf).map_err(Error::io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_round_trip_welds_and_keeps_winding() {
        let m = crate::shapes::cube_sphere(3);
        let mut buf = Vec::new();
        write_stl_to(&mut buf, &m).unwrap();
        assert_eq!(buf.len(), 84 + 50 * m.face_count());
        let r = parse_stl(&buf).unwrap();
        assert_eq!((r.vertex_count(), r.face_count()), (m.vertex_count(), m.face_count()));
        assert!((r.volume() - m.volume()).abs() < 1e-9 * m.volume().abs().max(1.0));
        // A binary file whose header starts with "solid" is still binary.
        buf[..6].copy_from_slice(b"solid ");
        assert_eq!(parse_stl(&buf).unwrap().face_count(), m.face_count());
        // Truncated.
        let e = parse_stl(&buf[..buf.len() - 7]).unwrap_err().to_string();
        assert!(e.contains("truncated") || e.contains("line"), "{e}");
    }

    #[test]
    fn ascii_with_two_solids_and_mixed_case() {
        let text = "solid\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 1 0\n  endloop\n endfacet\nendsolid\n\
                    SOLID b\nFACET NORMAL 0 0 1\nOUTER LOOP\nVERTEX 1 0 0\nVERTEX 1 1 0\nVERTEX 0 1 0\nENDLOOP\nENDFACET\nENDSOLID b\n";
        let m = parse_stl(text.as_bytes()).unwrap();
        assert_eq!((m.vertex_count(), m.face_count()), (4, 2));
        let bad = text.replace("   vertex 0 1 0\n", "");
        assert!(parse_stl(bad.as_bytes()).unwrap_err().to_string().contains("2 vertices"));
        let nan = text.replace("vertex 1 0 0", "vertex nan 0 0");
        assert!(parse_stl(nan.as_bytes()).unwrap_err().to_string().contains("not finite"));
    }
}
