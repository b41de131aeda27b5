//! The one mesh type of the project, [`Mesh`], and what it carries.
//!
//! Positions are in metres, in the FIND template's frame (+X heel→toe, +Z up; see
//! `docs/conventions.md`). Faces are counter-clockwise triangles seen from outside.
//! Everything beyond positions and faces is optional and, where present, has exactly one
//! entry per vertex, per face or per face corner: [`Mesh::validate`] checks that.

mod attributes;
mod normals;
mod sample;
mod topology;
mod transform;
mod union_find;
mod validate;

pub use attributes::{Attribute, AttributeValues};
pub(crate) use sample::check_faces;
pub use sample::{draw_surface_samples, SurfaceSampler, SurfaceSamples};
pub(crate) use topology::position_key;
pub use topology::{
    boundary_loops, coincident_vertices, vertex_faces, vertex_neighbours, welded_topology, EdgeMap, Topology,
};
pub use transform::{mirror_y, vertex_mean};
pub use union_find::{face_components, fan_count, UnionFind};
pub use validate::{Needs, ValidationReport, MAX_COORDINATE, PRECISION_SHARE};

use glam::{Vec2, Vec3};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Per-corner texture coordinates: a table of UV points and, for every face, the three
/// indices into it. Kept apart from the vertex indices so that texture seams (one vertex,
/// several UVs) survive a load and save unchanged.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Uvs {
    /// UV points, `(u, v)` with `v` up (OBJ's convention).
    pub coords: Vec<Vec2>,
    /// For every face of the mesh, the indices of its three corners' UVs in `coords`.
    pub faces: Vec<[u32; 3]>,
}

/// A texture image and where it came from.
#[derive(Debug, Clone)]
pub struct Texture {
    /// The file the image was read from, or will be written beside the mesh as.
    pub path: PathBuf,
    /// The image, RGB 8-bit, first row at the top (`v = 1`).
    pub image: image::RgbImage,
}

/// A triangle mesh with optional colours, normals, UVs, texture, keypoints and named
/// per-vertex and per-face attributes.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    /// Vertex positions in metres.
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`, counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
    /// Per-vertex RGB colours in `[0, 1]`.
    pub colors: Option<Vec<Vec3>>,
    /// Per-vertex unit normals.
    pub normals: Option<Vec<Vec3>>,
    /// Per-corner texture coordinates.
    pub uvs: Option<Uvs>,
    /// The texture the UVs index (OBJ `map_Kd`).
    pub texture: Option<Texture>,
    /// Named vertices (e.g. the 12 FIND keypoints `big toe` … `arch3`), name → vertex index.
    pub keypoints: BTreeMap<String, u32>,
    /// Named per-vertex attributes (e.g. part labels), one value (or `dim` values) per vertex.
    pub vertex_attributes: BTreeMap<String, Attribute>,
    /// Named per-face attributes (e.g. the cap mask `cap`, the sole mask `sole`).
    pub face_attributes: BTreeMap<String, Attribute>,
}

/// The name of the per-face mask of cap faces on the slice plane.
pub const CAP_ATTRIBUTE: &str = "cap";

/// The name of the per-face mask of faces that close an opening no scanner saw (a
/// standing scan's sole, closed by `find-slice`).
pub const FILL_ATTRIBUTE: &str = "fill";

impl Mesh {
    /// A mesh of positions and faces only.
    pub fn new(positions: Vec<Vec3>, faces: Vec<[u32; 3]>) -> Self {
        Mesh { positions, faces, ..Default::default() }
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles.
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// The three corner positions of face `f`.
    #[inline]
    pub fn triangle(&self, f: usize) -> [Vec3; 3] {
        let [a, b, c] = self.faces[f];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }

    /// Axis-aligned bounding box `(min, max)`; `None` for a mesh without vertices.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// Length of the bounding-box diagonal (0 for an empty mesh).
    pub fn diagonal(&self) -> f32 {
        self.bounds().map_or(0.0, |(lo, hi)| (hi - lo).length())
    }

    /// Area of face `f`.
    pub fn face_area(&self, f: usize) -> f32 {
        let [a, b, c] = self.triangle(f);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Total surface area, summed in f64 from f64 products (a mesh of 10²⁰ m had its f32
    /// cross products overflow to an infinite area).
    pub fn area(&self) -> f64 {
        let p = |i: u32| self.positions[i as usize].as_dvec3();
        self.faces.iter().map(|&[a, b, c]| 0.5 * (p(b) - p(a)).cross(p(c) - p(a)).length()).sum()
    }

    /// Signed volume enclosed (positive for a closed, outward-oriented mesh).
    pub fn volume(&self) -> f64 {
        self.faces
            .iter()
            .map(|&[a, b, c]| {
                let (a, b, c) = (
                    self.positions[a as usize].as_dvec3(),
                    self.positions[b as usize].as_dvec3(),
                    self.positions[c as usize].as_dvec3(),
                );
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// The per-face boolean mask called `name` (non-zero values are `true`), if present.
    pub fn face_mask(&self, name: &str) -> Option<Vec<bool>> {
        self.face_attributes.get(name).map(|a| a.values.as_mask())
    }

    /// Sets the per-face mask `name` (stored as `u8` 0/1).
    pub fn set_face_mask(&mut self, name: &str, mask: &[bool]) {
        self.face_attributes.insert(
            name.to_string(),
            Attribute::scalar(AttributeValues::U8(mask.iter().map(|&m| m as u8).collect())),
        );
    }

    /// Keeps only the faces for which `keep` is true, with their corner UVs and face
    /// attributes; vertices are left as they are (see [`Mesh::remove_unreferenced_vertices`]).
    pub fn retain_faces(&mut self, keep: &[bool]) {
        assert_eq!(keep.len(), self.faces.len(), "retain_faces: one flag per face");
        let mut i = 0;
        self.faces.retain(|_| {
            i += 1;
            keep[i - 1]
        });
        if let Some(uv) = &mut self.uvs {
            let mut i = 0;
            uv.faces.retain(|_| {
                i += 1;
                keep[i - 1]
            });
        }
        for a in self.face_attributes.values_mut() {
            *a = a.select(keep);
        }
    }

    /// Drops vertices that no face uses, renumbering faces, keypoints and per-vertex data.
    /// Returns, for each old vertex, its new index (`u32::MAX` for a dropped one).
    pub fn remove_unreferenced_vertices(&mut self) -> Vec<u32> {
        let mut used = vec![false; self.positions.len()];
        for f in &self.faces {
            for &v in f {
                used[v as usize] = true;
            }
        }
        let mut remap = vec![u32::MAX; self.positions.len()];
        let mut next = 0u32;
        for (v, &u) in used.iter().enumerate() {
            if u {
                remap[v] = next;
                next += 1;
            }
        }
        if next as usize == self.positions.len() {
            return remap;
        }
        let keep_vec = |v: &mut Vec<Vec3>| {
            let mut i = 0;
            v.retain(|_| {
                i += 1;
                used[i - 1]
            });
        };
        keep_vec(&mut self.positions);
        if let Some(c) = &mut self.colors {
            keep_vec(c);
        }
        if let Some(n) = &mut self.normals {
            keep_vec(n);
        }
        for a in self.vertex_attributes.values_mut() {
            *a = a.select(&used);
        }
        for f in &mut self.faces {
            for v in f.iter_mut() {
                *v = remap[*v as usize];
            }
        }
        self.keypoints.retain(|_, v| remap[*v as usize] != u32::MAX);
        for v in self.keypoints.values_mut() {
            *v = remap[*v as usize];
        }
        remap
    }

    /// Keeps only the faces listed in `faces` (indices, any order) with their corner UVs
    /// and face attributes, and drops the vertices no face uses any more.
    pub fn keep_faces(&mut self, faces: &[u32]) {
        if faces.len() == self.faces.len() {
            return;
        }
        let mut keep = vec![false; self.faces.len()];
        for &f in faces {
            keep[f as usize] = true;
        }
        self.retain_faces(&keep);
        self.remove_unreferenced_vertices();
    }

    /// Appends faces that carry no marks: every face attribute is 0 for them and, when the
    /// mesh has corner UVs, their corners map to one UV point (0, 0) added for them.
    /// Returns the index of the first new face.
    pub fn append_unmarked_faces(&mut self, faces: &[[u32; 3]]) -> usize {
        let old = self.faces.len();
        for a in self.face_attributes.values_mut() {
            let d = a.dim;
            let zeros = faces.len() * d;
            match &mut a.values {
                AttributeValues::U8(v) => v.extend(std::iter::repeat_n(0, zeros)),
                AttributeValues::I32(v) => v.extend(std::iter::repeat_n(0, zeros)),
                AttributeValues::F32(v) => v.extend(std::iter::repeat_n(0.0, zeros)),
            }
        }
        if let Some(uv) = &mut self.uvs {
            let k = uv.coords.len() as u32;
            uv.coords.push(Vec2::ZERO);
            uv.faces.extend(std::iter::repeat_n([k; 3], faces.len()));
        }
        self.faces.extend_from_slice(faces);
        old
    }

    /// Welds vertices with bit-identical positions ([`coincident_vertices`]): what a triangle
    /// soup (every corner its own vertex, as trimesh writes a textured scan and STL stores
    /// every mesh) needs before anything that follows edges (boundaries, components,
    /// slicing). Faces are renumbered to the first vertex of each position, which keeps its
    /// colour, normal and attributes; corner UVs stay per corner; keypoints move to that
    /// vertex. Faces that collapse (two corners welded) are dropped. Returns the number of
    /// vertices removed.
    pub fn weld_coincident(&mut self) -> usize {
        let first = coincident_vertices(&self.positions);
        if first.iter().enumerate().all(|(i, &f)| f as usize == i) {
            return 0;
        }
        for f in &mut self.faces {
            for v in f.iter_mut() {
                *v = first[*v as usize];
            }
        }
        for v in self.keypoints.values_mut() {
            *v = first[*v as usize];
        }
        let keep: Vec<bool> =
            self.faces.iter().map(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2]).collect();
        if keep.iter().any(|&k| !k) {
            self.retain_faces(&keep);
        }
        let before = self.positions.len();
        self.remove_unreferenced_vertices();
        before - self.positions.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> Mesh {
        Mesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        )
    }

    #[test]
    fn volume_and_area_of_unit_tetrahedron() {
        let m = tetra();
        assert!((m.volume() - 1.0 / 6.0).abs() < 1e-9);
        let expected = 1.5 + 3f64.sqrt() / 2.0;
        assert!((m.area() - expected).abs() < 1e-6);
        assert_eq!(m.bounds(), Some((Vec3::ZERO, Vec3::ONE)));
    }

    /// A soup of the tetrahedron (every corner its own vertex) welds back to it: 4
    /// vertices, the same faces' positions, closed, a keypoint on a duplicate moved to the
    /// kept vertex.
    #[test]
    fn welding_a_soup_gives_the_shared_mesh_back() {
        let t = tetra();
        let mut soup = Mesh::new(
            t.faces.iter().flat_map(|f| f.map(|v| t.positions[v as usize])).collect(),
            (0..4).map(|f| [3 * f, 3 * f + 1, 3 * f + 2]).collect(),
        );
        soup.keypoints.insert("apex".into(), 11); // face 3's last corner: the point Z
        assert_eq!(soup.weld_coincident(), 8);
        assert_eq!(soup.vertex_count(), 4);
        assert!(Topology::of(&soup).is_watertight());
        for (f, g) in soup.faces.iter().zip(&t.faces) {
            assert_eq!(f.map(|v| soup.positions[v as usize]), g.map(|v| t.positions[v as usize]));
        }
        assert_eq!(soup.positions[soup.keypoints["apex"] as usize], Vec3::Z);
        assert_eq!(soup.weld_coincident(), 0, "a welded mesh stays as it is");
    }

    #[test]
    fn retain_and_compact_keep_everything_in_step() {
        let mut m = tetra();
        m.positions.push(Vec3::splat(5.0)); // unreferenced
        m.colors = Some(vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z, Vec3::ONE]);
        m.keypoints.insert("tip".into(), 3);
        m.keypoints.insert("lost".into(), 4);
        m.set_face_mask("cap", &[true, false, false, true]);
        m.retain_faces(&[false, true, true, true]);
        assert_eq!(m.face_mask("cap").unwrap(), vec![false, false, true]);
        let remap = m.remove_unreferenced_vertices();
        assert_eq!(remap[4], u32::MAX);
        assert_eq!(m.vertex_count(), 4);
        assert_eq!(m.colors.as_ref().unwrap().len(), 4);
        assert_eq!(m.keypoints.get("tip"), Some(&3));
        assert!(!m.keypoints.contains_key("lost"));
    }
}
