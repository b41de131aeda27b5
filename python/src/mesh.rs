//! The `Mesh` class and mesh files: reading (lenient with attributes, warnings through
//! Python's `warnings`; units checked as the tools check them) and writing (atomic, with
//! the texture and, on request, the sidecars beside the mesh).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use find::io::{self, MeshFormat};
use find::mesh::{Mesh, Texture, Uvs};
use find::units::Units;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::arrays;
use crate::{bad, OrPy};

/// A triangle mesh in metres, with everything the find tools carry: vertex colours,
/// normals, per-corner UVs and a texture, keypoints (name → vertex) and named per-vertex
/// and per-face attributes (the `cap` and `sole` face masks, part labels, …).
///
/// Array properties return copies (numpy arrays); assign a whole array to change one.
#[pyclass(name = "Mesh", module = "findfoot")]
#[derive(Clone)]
pub struct PyMesh {
    pub inner: Mesh,
}

impl PyMesh {
    pub fn of(inner: Mesh) -> Self {
        PyMesh { inner }
    }
}

#[pymethods]
impl PyMesh {
    /// Mesh(vertices, faces, colors=None, normals=None)
    ///
    /// `vertices` (N, 3) in metres, `faces` (M, 3) vertex indices, counter-clockwise seen
    /// from outside; `colors` (N, 3|4) uint8 or floats in [0, 1]; `normals` (N, 3).
    #[new]
    #[pyo3(signature = (vertices, faces, colors=None, normals=None))]
    fn new(
        vertices: &Bound<'_, PyAny>,
        faces: &Bound<'_, PyAny>,
        colors: Option<&Bound<'_, PyAny>>,
        normals: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let positions = arrays::points(vertices, "vertices")?;
        let faces = arrays::faces(faces, positions.len(), "faces")?;
        let mut mesh = Mesh::new(positions, faces);
        if let Some(c) = colors.filter(|c| !c.is_none()) {
            mesh.colors = Some(arrays::colours(c, mesh.vertex_count(), "colors")?);
        }
        if let Some(n) = normals.filter(|n| !n.is_none()) {
            mesh.normals = Some(checked_rows(arrays::points(n, "normals")?, mesh.vertex_count(), "normals")?);
        }
        Ok(PyMesh { inner: mesh })
    }

    /// Vertex positions, (N, 3) float64, metres.
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        arrays::points_out(py, &self.inner.positions)
    }

    #[setter]
    fn set_vertices(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        let p = arrays::points(v, "vertices")?;
        self.inner.positions = checked_rows(p, self.inner.vertex_count(), "vertices")?;
        Ok(())
    }

    /// Triangles, (M, 3) int64 vertex indices.
    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        arrays::faces_out(py, &self.inner.faces)
    }

    /// Per-vertex colours, (N, 3) float32 in [0, 1], or None.
    #[getter]
    fn colors<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        let c = self.inner.colors.as_ref()?;
        Some(arrays::f32_rows_out(py, c.iter().flat_map(|v| v.to_array()).collect(), 3))
    }

    #[setter]
    fn set_colors(&mut self, c: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        self.inner.colors = match c.filter(|c| !c.is_none()) {
            Some(c) => Some(arrays::colours(c, self.inner.vertex_count(), "colors")?),
            None => None,
        };
        Ok(())
    }

    /// Per-vertex unit normals, (N, 3) float32, or None.
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        let n = self.inner.normals.as_ref()?;
        Some(arrays::f32_rows_out(py, n.iter().flat_map(|v| v.to_array()).collect(), 3))
    }

    #[setter]
    fn set_normals(&mut self, n: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        self.inner.normals = match n.filter(|n| !n.is_none()) {
            Some(n) => {
                Some(checked_rows(arrays::points(n, "normals")?, self.inner.vertex_count(), "normals")?)
            }
            None => None,
        };
        Ok(())
    }

    /// Per-corner texture coordinates as `(uv, uv_faces)`: uv (K, 2) float32 with v up
    /// (OBJ's convention) and uv_faces (M, 3) int64 indices into it, one row per face; or None.
    #[getter]
    fn uvs<'py>(&self, py: Python<'py>) -> Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let u = self.inner.uvs.as_ref()?;
        Some((
            arrays::f32_rows_out(py, u.coords.iter().flat_map(|v| v.to_array()).collect(), 2),
            arrays::faces_out(py, &u.faces),
        ))
    }

    #[setter]
    fn set_uvs(&mut self, uvs: Option<(Bound<'_, PyAny>, Bound<'_, PyAny>)>) -> PyResult<()> {
        let Some((coords, faces)) = uvs else {
            self.inner.uvs = None;
            self.inner.texture = None;
            return Ok(());
        };
        let (k, v) = arrays::rows_f64(&coords, 2, "uv")?;
        let coords: Vec<glam::Vec2> =
            (0..k).map(|i| glam::Vec2::new(v[2 * i] as f32, v[2 * i + 1] as f32)).collect();
        let faces = arrays::faces(&faces, k, "uv_faces")?;
        if faces.len() != self.inner.face_count() {
            return Err(bad(format!(
                "uv_faces has {} rows; the mesh has {} faces",
                faces.len(),
                self.inner.face_count()
            )));
        }
        self.inner.uvs = Some(Uvs { coords, faces });
        Ok(())
    }

    /// The texture the UVs index, (H, W, 3) uint8 (first row at the top, v = 1), or None.
    #[getter]
    fn texture<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        Some(arrays::image_out(py, &self.inner.texture.as_ref()?.image))
    }

    #[setter]
    fn set_texture(&mut self, t: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        self.inner.texture = match t.filter(|t| !t.is_none()) {
            Some(t) => {
                if self.inner.uvs.is_none() {
                    return Err(bad("a texture needs UVs: set mesh.uvs first"));
                }
                let path = self
                    .inner
                    .texture
                    .as_ref()
                    .map(|t| t.path.clone())
                    .unwrap_or_else(|| "texture.png".into());
                Some(Texture { path, image: arrays::image_rgb(t, "texture")? })
            }
            None => None,
        };
        Ok(())
    }

    /// Named vertices, name → vertex index (the 12 FIND keypoints `big toe` … `arch3`).
    #[getter]
    fn keypoints(&self) -> BTreeMap<String, u32> {
        self.inner.keypoints.clone()
    }

    #[setter]
    fn set_keypoints(&mut self, k: BTreeMap<String, i64>) -> PyResult<()> {
        let n = self.inner.vertex_count();
        let mut out = BTreeMap::new();
        for (name, i) in k {
            if i < 0 || i as usize >= n {
                return Err(bad(format!("keypoint '{name}' is vertex {i}, but the mesh has {n} vertices")));
            }
            out.insert(name, i as u32);
        }
        self.inner.keypoints = out;
        Ok(())
    }

    /// Named per-face attributes, name → array (M,) or (M, dim): uint8 for masks, int32
    /// for labels, float32 for values. A copy: change them with `set_face_attribute`.
    #[getter]
    fn face_attributes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        attribute_dict(py, &self.inner.face_attributes)
    }

    /// Named per-vertex attributes, name → array (N,) or (N, dim).
    #[getter]
    fn vertex_attributes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        attribute_dict(py, &self.inner.vertex_attributes)
    }

    /// Sets a per-face attribute from an array of (M,) or (M, dim) booleans, integers or floats.
    fn set_face_attribute(&mut self, name: &str, values: &Bound<'_, PyAny>) -> PyResult<()> {
        let a = arrays::attribute(values, self.inner.face_count(), &format!("face attribute '{name}'"))?;
        self.inner.face_attributes.insert(name.to_string(), a);
        Ok(())
    }

    /// Sets a per-vertex attribute from an array of (N,) or (N, dim) values.
    fn set_vertex_attribute(&mut self, name: &str, values: &Bound<'_, PyAny>) -> PyResult<()> {
        let a = arrays::attribute(values, self.inner.vertex_count(), &format!("vertex attribute '{name}'"))?;
        self.inner.vertex_attributes.insert(name.to_string(), a);
        Ok(())
    }

    /// Removes a named attribute (per-face or per-vertex); KeyError when there is none.
    fn remove_attribute(&mut self, name: &str) -> PyResult<()> {
        let a = self.inner.face_attributes.remove(name);
        let b = self.inner.vertex_attributes.remove(name);
        if a.is_none() && b.is_none() {
            return Err(pyo3::exceptions::PyKeyError::new_err(name.to_string()));
        }
        Ok(())
    }

    /// The face mask `name` (e.g. "cap", "sole") as an (M,) bool array; KeyError when absent.
    fn face_mask<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        match self.inner.face_mask(name) {
            Some(m) => Ok(arrays::mask_out(py, &m)),
            None => Err(pyo3::exceptions::PyKeyError::new_err(format!(
                "the mesh has no face attribute '{name}' (it has: {})",
                names(&self.inner.face_attributes)
            ))),
        }
    }

    /// Sets the face mask `name` from (M,) booleans.
    fn set_face_mask(&mut self, name: &str, mask: &Bound<'_, PyAny>) -> PyResult<()> {
        let m = arrays::mask(mask, self.inner.face_count(), &format!("face mask '{name}'"))?;
        self.inner.set_face_mask(name, &m);
        Ok(())
    }

    /// Number of vertices.
    #[getter]
    fn vertex_count(&self) -> usize {
        self.inner.vertex_count()
    }

    /// Number of faces.
    #[getter]
    fn face_count(&self) -> usize {
        self.inner.face_count()
    }

    /// Surface area, m².
    #[getter]
    fn area(&self) -> f64 {
        self.inner.area()
    }

    /// Enclosed volume, m³ (signed; meaningful for a closed mesh).
    #[getter]
    fn volume(&self) -> f64 {
        self.inner.volume()
    }

    /// Axis-aligned bounds as a (2, 3) array `[min, max]`, or None without vertices.
    #[getter]
    fn bounds<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        let (lo, hi) = self.inner.bounds()?;
        Some(arrays::points_out(py, &[lo, hi]))
    }

    /// Validates the mesh (indices in range, finite values, per-element data of the right
    /// length: FindError otherwise) and returns what is legal but worth knowing:
    /// `{"repeated_index_faces": [...], "zero_area_faces": [...], "unreferenced_vertices": n}`.
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = self.inner.validate().py_err()?;
        let d = PyDict::new(py);
        d.set_item("repeated_index_faces", r.repeated_index_faces)?;
        d.set_item("zero_area_faces", r.zero_area_faces)?;
        d.set_item("unreferenced_vertices", r.unreferenced_vertices)?;
        Ok(d)
    }

    /// in_metres(units="auto") -> Mesh
    ///
    /// A copy in metres, every attribute kept, as the tools' `--units` reads a file:
    /// "mm" or "cm" scaled (refused when the result is not foot-sized), "m" as it is, "auto"
    /// as it is when it can be metres, else refused naming the units it looks like.
    #[pyo3(signature = (units="auto"))]
    fn in_metres(&self, units: &str) -> PyResult<PyMesh> {
        let mut m = self.inner.clone();
        find::units::to_metres(&mut m, self::units(units)?).map_err(crate::to_py)?;
        Ok(PyMesh { inner: m })
    }

    /// The mesh as the bytes of a file: `format` "ply" (binary, every attribute but the
    /// texture image), "obj" (positions, UVs, normals; no MTL) or "stl".
    #[pyo3(signature = (format="ply"))]
    fn to_bytes<'py>(&self, py: Python<'py>, format: &str) -> PyResult<Bound<'py, PyBytes>> {
        let fmt = MeshFormat::from_name(format).py_err()?;
        self.inner.check_writable().py_err()?;
        let mut buf = Vec::new();
        io::write_mesh_to(&mut buf, fmt, &self.inner).py_err()?;
        Ok(PyBytes::new(py, &buf))
    }

    /// Pickling (multiprocessing, joblib): every array and attribute as it is, exactly.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyDict>,))> {
        let restore = py.import("findfoot._findfoot")?.getattr("_restore_mesh")?;
        let d = PyDict::new(py);
        d.set_item("vertices", self.vertices(py))?;
        d.set_item("faces", self.faces(py))?;
        d.set_item("colors", self.colors(py))?;
        d.set_item("normals", self.normals(py))?;
        d.set_item("uvs", self.uvs(py))?;
        d.set_item("texture", self.texture(py))?;
        d.set_item("texture_path", self.inner.texture.as_ref().map(|t| t.path.clone()))?;
        d.set_item("keypoints", self.keypoints())?;
        d.set_item("face_attributes", self.face_attributes(py)?)?;
        d.set_item("vertex_attributes", self.vertex_attributes(py)?)?;
        Ok((restore, (d,)))
    }

    /// A copy.
    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    fn __repr__(&self) -> String {
        let m = &self.inner;
        let mut parts = vec![format!("{} vertices", m.vertex_count()), format!("{} faces", m.face_count())];
        if m.colors.is_some() {
            parts.push("colors".into());
        }
        if m.uvs.is_some() {
            parts.push(if m.texture.is_some() { "uvs + texture".into() } else { "uvs".into() });
        }
        if !m.keypoints.is_empty() {
            parts.push(format!("{} keypoints", m.keypoints.len()));
        }
        if !m.face_attributes.is_empty() {
            parts.push(format!("face attributes: {}", names(&m.face_attributes)));
        }
        if !m.vertex_attributes.is_empty() {
            parts.push(format!("vertex attributes: {}", names(&m.vertex_attributes)));
        }
        format!("findfoot.Mesh({})", parts.join(", "))
    }
}

fn names<V>(m: &BTreeMap<String, V>) -> String {
    if m.is_empty() {
        "none".into()
    } else {
        m.keys().cloned().collect::<Vec<_>>().join(", ")
    }
}

fn checked_rows(p: Vec<glam::Vec3>, n: usize, what: &str) -> PyResult<Vec<glam::Vec3>> {
    if p.len() != n {
        return Err(bad(format!(
            "{what} has {} rows; the mesh has {n} vertices (make a new Mesh to change the vertex count)",
            p.len()
        )));
    }
    Ok(p)
}

fn attribute_dict<'py>(
    py: Python<'py>,
    attrs: &BTreeMap<String, find::mesh::Attribute>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, a) in attrs {
        d.set_item(name, arrays::attribute_out(py, a)?)?;
    }
    Ok(d)
}

/// Parses `auto|m|cm|mm`.
pub fn units(name: &str) -> PyResult<Units> {
    match name.to_ascii_lowercase().as_str() {
        "auto" => Ok(Units::Auto),
        "m" => Ok(Units::M),
        "cm" => Ok(Units::Cm),
        "mm" => Ok(Units::Mm),
        _ => Err(bad(format!("units must be 'auto', 'm', 'cm' or 'mm', not '{name}'"))),
    }
}

/// Brings a mesh read from `path` to metres as the tools do (their message, the fix said
/// as the keyword argument: `units=mm`).
pub fn to_metres(mesh: &mut Mesh, units: Units, path: &Path) -> PyResult<()> {
    find::units::to_metres(mesh, units).map_err(|e| crate::to_py(e.with_path(path)))
}

fn format_of(path: &Path, format: Option<&str>) -> PyResult<MeshFormat> {
    match format {
        Some(f) => MeshFormat::from_name(f).py_err(),
        None => MeshFormat::from_path(path).map_err(|_| {
            bad(format!(
                "{}: cannot tell the mesh format from the file name; fix: use a .obj, .ply or .stl name, or pass format='obj'|'ply'|'stl'",
                path.display()
            ))
        }),
    }
}

/// read_mesh(path, format=None, units="auto", strict=False) -> Mesh
#[pyfunction]
#[pyo3(signature = (path, format=None, units="auto", strict=false))]
fn read_mesh(
    py: Python<'_>,
    path: PathBuf,
    format: Option<&str>,
    units: &str,
    strict: bool,
) -> PyResult<PyMesh> {
    let u = self::units(units)?;
    // Checked up front either way; an explicit format overrides the extension.
    let fmt = format_of(&path, format)?;
    let explicit = format.is_some().then_some(fmt);
    let p = path.clone();
    let (mut mesh, warnings) = py.detach(move || io::read_mesh_file(&p, explicit, strict)).py_err()?;
    warn(py, &path, warnings)?;
    to_metres(&mut mesh, u, &path)?;
    Ok(PyMesh { inner: mesh })
}

/// write_mesh(mesh, path, format=None, ascii=False, sidecars=False) -> list of paths written
#[pyfunction]
#[pyo3(signature = (mesh, path, format=None, ascii=false, sidecars=false))]
fn write_mesh(
    py: Python<'_>,
    mesh: PyRef<'_, PyMesh>,
    path: PathBuf,
    format: Option<&str>,
    ascii: bool,
    sidecars: bool,
) -> PyResult<Vec<PathBuf>> {
    let fmt = format_of(&path, format)?;
    if ascii && fmt != MeshFormat::Ply {
        return Err(bad("ascii=True is for PLY only (OBJ is text already; STL is written binary)"));
    }
    let m = &mesh.inner;
    m.check_writable().py_err()?;
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(pyo3::exceptions::PyFileNotFoundError::new_err(format!(
            "{}: the folder {} does not exist; fix: create it first",
            path.display(),
            parent.display()
        )));
    }
    py.detach(|| -> find::error::Result<Vec<PathBuf>> {
        let mut outputs = io::Outputs::new();
        if ascii {
            io::ply::stage_ply(&mut outputs, &path, m, io::PlyEncoding::Ascii)
                .map_err(|e| e.with_path(&path))?;
        } else {
            io::stage_mesh(&mut outputs, &path, fmt, m)?;
        }
        let mut written = vec![path.clone()];
        if sidecars {
            written.extend(find::io::sidecar::stage_sidecars(&mut outputs, &path, m)?);
        }
        outputs.commit()?;
        Ok(written)
    })
    .py_err()
}

/// read_mesh_bytes(data, format, units="auto", strict=False) -> Mesh: a mesh file's bytes
/// (an OBJ so read has no folder for its MTL).
#[pyfunction]
#[pyo3(signature = (data, format, units="auto", strict=false))]
fn read_mesh_bytes(py: Python<'_>, data: &[u8], format: &str, units: &str, strict: bool) -> PyResult<PyMesh> {
    let u = self::units(units)?;
    let fmt = MeshFormat::from_name(format).py_err()?;
    let name = Path::new("<bytes>");
    let (mut mesh, warnings) =
        py.detach(|| io::read_mesh_stream(&mut { data }, fmt, name, strict)).py_err()?;
    warn(py, name, warnings)?;
    to_metres(&mut mesh, u, name)?;
    Ok(PyMesh { inner: mesh })
}

/// Undoes `Mesh.__reduce__`.
#[pyfunction]
fn _restore_mesh(state: &Bound<'_, PyDict>) -> PyResult<PyMesh> {
    let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
        state.get_item(k)?.ok_or_else(|| bad(format!("a pickled Mesh without '{k}'")))
    };
    let mut m =
        PyMesh::new(&get("vertices")?, &get("faces")?, Some(&get("colors")?), Some(&get("normals")?))?;
    m.set_uvs(get("uvs")?.extract()?)?;
    if let Some(t) = Some(get("texture")?).filter(|t| !t.is_none()) {
        let path: Option<PathBuf> = get("texture_path")?.extract()?;
        m.inner.texture = Some(Texture {
            path: path.unwrap_or_else(|| "texture.png".into()),
            image: arrays::image_rgb(&t, "texture")?,
        });
    }
    m.set_keypoints(get("keypoints")?.extract()?)?;
    for (k, v) in get("face_attributes")?.cast_into::<PyDict>()?.iter() {
        m.set_face_attribute(&k.extract::<String>()?, &v)?;
    }
    for (k, v) in get("vertex_attributes")?.cast_into::<PyDict>()?.iter() {
        m.set_vertex_attribute(&k.extract::<String>()?, &v)?;
    }
    Ok(m)
}

/// Each lenient-read warning as a Python `UserWarning` naming the file.
fn warn(py: Python<'_>, path: &Path, warnings: Vec<io::Warning>) -> PyResult<()> {
    for w in warnings {
        let text =
            std::ffi::CString::new(format!("{}: {w} (strict=True makes this an error)", path.display()))
                .unwrap_or_default();
        PyErr::warn(py, &py.get_type::<pyo3::exceptions::PyUserWarning>(), &text, 2)?;
    }
    Ok(())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMesh>()?;
    m.add_function(wrap_pyfunction!(read_mesh_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(_restore_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(write_mesh, m)?)?;
    Ok(())
}
