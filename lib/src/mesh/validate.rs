//! Checks that a mesh is usable: indices in range, finite coordinates, per-element data
//! of the right length; degenerate faces are reported, not rejected.

use super::Mesh;
use crate::error::{Error, Result};

/// What [`Mesh::validate`] found that is legal but worth knowing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ValidationReport {
    /// Faces with a repeated vertex index.
    pub repeated_index_faces: Vec<u32>,
    /// Faces with three distinct vertices but (numerically) zero area.
    pub zero_area_faces: Vec<u32>,
    /// Vertices that no face references.
    pub unreferenced_vertices: usize,
}

impl ValidationReport {
    /// Total number of degenerate faces.
    pub fn degenerate_faces(&self) -> usize {
        self.repeated_index_faces.len() + self.zero_area_faces.len()
    }
}

/// The largest coordinate magnitude a mesh may have: cubes of it (volumes, moments) stay
/// within f32 (10³⁶ < 3.4·10³⁸). A foot is 0.3 m, or 300,000 µm.
pub const MAX_COORDINATE: f64 = 1e12;

/// The coarsest rounding a mesh is taken with, as a share of its size: the step between
/// neighbouring 32-bit floats at its farthest coordinate must be at most this share of its
/// largest side (a foot 0.27 m long may lie up to about 220 m from the origin; at 1 km its
/// girths were 0.5 mm off, at 10 km its cuts crossed themselves, at 10,000 km its area read 0).
pub const PRECISION_SHARE: f64 = 1e-4;

/// What a computation needs of a mesh beyond what [`Mesh::validate`] checks
/// ([`Mesh::check_usable`]): the one usability check, its requirements the caller's.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Needs {
    /// At least one face (a point cloud is refused).
    pub faces: bool,
    /// A positive, finite surface area (not every face degenerate).
    pub area: bool,
}

impl Needs {
    /// Faces and a positive area: what sampling a surface, registering and evaluating need.
    pub const SURFACE: Needs = Needs { faces: true, area: true };
    /// Faces: what cutting needs.
    pub const FACES: Needs = Needs { faces: true, area: false };
}

impl Mesh {
    /// [`Mesh::validate`], then what `needs` asks for, each refusal with its fix.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail the area check too
    pub fn check_usable(&self, needs: Needs) -> Result<ValidationReport> {
        let report = self.validate()?;
        if needs.faces && self.faces.is_empty() {
            return Err(Error::invalid_data("the mesh has no faces")
                .with_fix("give a triangle mesh, not a point cloud"));
        }
        if needs.area {
            let area = self.area();
            if !(area > 0.0) || !area.is_finite() {
                return Err(Error::invalid_data("the mesh has zero surface area (every face is degenerate)")
                    .with_fix("give a mesh with non-degenerate triangles"));
            }
        }
        Ok(report)
    }

    /// Refuses a mesh whose coordinates cannot hold its shape: one past [`MAX_COORDINATE`],
    /// or one so far from the origin for its size that 32-bit rounding (the mesh's and the
    /// file's storage) moves its points by more than [`PRECISION_SHARE`] of its size.
    pub fn check_precision(&self) -> Result<()> {
        let Some((lo, hi)) = self.bounds() else { return Ok(()) };
        let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
        let far = lo.abs().max(hi.abs()).max_element();
        if far > MAX_COORDINATE {
            return Err(Error::invalid_data(format!(
                "a coordinate is {far:.3e}; at most {MAX_COORDINATE:e} is taken (its volume would overflow)"
            ))
            .with_fix("scale the mesh to metres (or give --units for millimetres or centimetres)"));
        }
        let size = (hi - lo).max_element();
        // The gap between neighbouring f32 values at `far`: 2^(exponent − 23).
        let step = if far > 0.0 { 2f64.powi(far.log2().floor() as i32 - 23) } else { 0.0 };
        if size > 0.0 && step > PRECISION_SHARE * size {
            return Err(Error::invalid_data(format!(
                "the mesh lies {far:.3e} from the origin, where 32-bit coordinates step by {step:.2e}, \
                 {:.2} % of its {size:.3e} size (at most {} % keeps its shape)",
                100.0 * step / size,
                100.0 * PRECISION_SHARE
            ))
            .with_fix(
                "move the mesh near the origin (subtract its centre, in 64-bit, in the program that wrote it) \
                 before saving it",
            ));
        }
        Ok(())
    }

    /// Refuses to write what cannot be read back: non-finite values, out-of-range indices,
    /// per-element data of the wrong length. (What [`Mesh::validate`] checks, without its
    /// degenerate-face scan, which a writer does not need.)
    pub fn check_writable(&self) -> Result<()> {
        let mesh = self;
        let nv = mesh.positions.len() as u32;
        let cheap_ok = mesh.positions.iter().all(|p| p.is_finite())
            && mesh.faces.iter().all(|t| t[0] < nv && t[1] < nv && t[2] < nv)
            && mesh.colors.as_ref().is_none_or(|c| c.len() == nv as usize && c.iter().all(|c| c.is_finite()))
            && mesh
                .normals
                .as_ref()
                .is_none_or(|n| n.len() == nv as usize && n.iter().all(|n| n.is_finite()))
            && mesh.uvs.as_ref().is_none_or(|uv| {
                let nuv = uv.coords.len() as u32;
                uv.faces.len() == mesh.faces.len()
                    && uv.coords.iter().all(|c| c.is_finite())
                    && uv.faces.iter().all(|t| t[0] < nuv && t[1] < nuv && t[2] < nuv)
            })
            && mesh.vertex_attributes.values().all(|a| a.element_count() == nv as usize)
            && mesh.face_attributes.values().all(|a| a.element_count() == mesh.faces.len())
            && mesh.keypoints.values().all(|&v| v < nv);
        if cheap_ok {
            return Ok(());
        }
        // Let validate name the problem.
        mesh.validate().map(|_| ()).map_err(|e| {
            Error::invalid_argument(format!("cannot write an invalid mesh: {}", e.message()))
                .at(e.place().unwrap_or("mesh").to_string())
        })
    }

    /// Checks the mesh and reports degenerate faces.
    ///
    /// Fails (with the offending element named) when a face index is out of range, a
    /// coordinate, colour, normal or UV is not finite, or optional data does not have one
    /// entry per vertex, face or corner.
    pub fn validate(&self) -> Result<ValidationReport> {
        let nv = self.positions.len();
        for (i, p) in self.positions.iter().enumerate() {
            if !p.is_finite() {
                return Err(Error::invalid_data(format!("coordinate {p} is not finite"))
                    .at(format!("vertex {i}"))
                    .with_fix("remove or repair NaN/Inf vertices before processing"));
            }
        }
        self.check_precision()?;
        let mut referenced = vec![false; nv];
        let mut report = ValidationReport::default();
        let diag = self.diagonal().max(f32::MIN_POSITIVE);
        let area_eps = (diag * 1e-7) * (diag * 1e-7);
        for (f, t) in self.faces.iter().enumerate() {
            for &v in t {
                if v as usize >= nv {
                    return Err(Error::invalid_data(format!(
                        "vertex index {v} is out of range (the mesh has {nv} vertices)"
                    ))
                    .at(format!("face {f}")));
                }
                referenced[v as usize] = true;
            }
            if t[0] == t[1] || t[1] == t[2] || t[2] == t[0] {
                report.repeated_index_faces.push(f as u32);
            } else if self.face_area(f) <= area_eps {
                report.zero_area_faces.push(f as u32);
            }
        }
        report.unreferenced_vertices = referenced.iter().filter(|&&r| !r).count();
        let check_len = |what: &str, len: usize, want: usize, per: &str| -> Result<()> {
            if len != want {
                return Err(Error::invalid_data(format!(
                    "{what} has {len} entries but the mesh has {want} {per}"
                )));
            }
            Ok(())
        };
        if let Some(c) = &self.colors {
            check_len("vertex colours", c.len(), nv, "vertices")?;
            if let Some(i) = c.iter().position(|c| !c.is_finite()) {
                return Err(Error::invalid_data("colour is not finite").at(format!("vertex {i}")));
            }
        }
        if let Some(n) = &self.normals {
            check_len("vertex normals", n.len(), nv, "vertices")?;
            if let Some(i) = n.iter().position(|n| !n.is_finite()) {
                return Err(Error::invalid_data("normal is not finite").at(format!("vertex {i}")));
            }
        }
        if let Some(uv) = &self.uvs {
            check_len("UV faces", uv.faces.len(), self.faces.len(), "faces")?;
            let nuv = uv.coords.len();
            for (f, t) in uv.faces.iter().enumerate() {
                if let Some(&bad) = t.iter().find(|&&i| i as usize >= nuv) {
                    return Err(Error::invalid_data(format!(
                        "UV index {bad} is out of range (the mesh has {nuv} UVs)"
                    ))
                    .at(format!("face {f}")));
                }
            }
            if let Some(i) = uv.coords.iter().position(|c| !c.is_finite()) {
                return Err(Error::invalid_data("UV is not finite").at(format!("UV {i}")));
            }
        }
        for (name, a) in &self.vertex_attributes {
            check_len(&format!("vertex attribute '{name}'"), a.element_count(), nv, "vertices")?;
        }
        for (name, a) in &self.face_attributes {
            check_len(&format!("face attribute '{name}'"), a.element_count(), self.faces.len(), "faces")?;
        }
        for (name, &v) in &self.keypoints {
            if v as usize >= nv {
                return Err(Error::invalid_data(format!(
                    "keypoint '{name}' names vertex {v} but the mesh has {nv} vertices"
                )));
            }
        }
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use crate::mesh::{Attribute, AttributeValues, Mesh, Needs};
    use glam::Vec3;

    #[test]
    fn out_of_range_and_nan_are_errors_naming_the_element() {
        let m = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 3]]);
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("face 0") && e.contains("index 3"), "{e}");
        let m = Mesh::new(vec![Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Y], vec![[0, 1, 2]]);
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("vertex 1") && e.contains("not finite"), "{e}");
    }

    #[test]
    fn usability_is_what_the_caller_needs() {
        let tri = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]);
        tri.check_usable(Needs::SURFACE).unwrap();
        let cloud = Mesh::new(vec![Vec3::ZERO, Vec3::X], Vec::new());
        cloud.check_usable(Needs::default()).unwrap();
        let e = cloud.check_usable(Needs::FACES).unwrap_err();
        assert!(e.message().contains("no faces"), "{e}");
        let flat = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0], vec![[0, 1, 2]]);
        flat.check_usable(Needs::FACES).unwrap();
        let e = flat.check_usable(Needs::SURFACE).unwrap_err();
        assert!(e.message().contains("zero surface area"), "{e}");
    }

    #[test]
    fn degenerate_faces_are_reported() {
        let m = Mesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(2.0, 0.0, 0.0), Vec3::Z],
            vec![[0, 1, 2], [0, 0, 1], [0, 1, 3]],
        );
        let r = m.validate().unwrap();
        assert_eq!(r.repeated_index_faces, vec![1]);
        assert_eq!(r.zero_area_faces, vec![2]);
        assert_eq!(r.unreferenced_vertices, 1);
    }

    #[test]
    fn attribute_length_mismatch_is_an_error() {
        let mut m = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]);
        m.face_attributes.insert("cap".into(), Attribute::scalar(AttributeValues::U8(vec![1, 0])));
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("'cap'") && e.contains("2 entries"), "{e}");
    }
}
