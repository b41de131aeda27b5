//! Mesh operations: resampling, slicing, registration, evaluation, measurements and the
//! procedural foot. Options mirror the tools' flags and default to the same values, so a
//! call gives what the tool gives on the same input.

use std::collections::BTreeMap;

use find::mesh::Mesh;
use find::register::{self, ChamferOptions, Convention, Distance, OptimiserKind, Params, RegisterOptions};
use find::remesh::{self, DecimateOptions, Plan, SubdivisionScheme};
use find::slice::{self, HeightFrom, Plane, SliceOptions};
use glam::DVec3;
use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays;
use crate::mesh::PyMesh;
use crate::{bad, OrPy};

/// A 4×4 matrix (row-major, acting on column vectors) as a numpy array.
fn matrix_out<'py>(py: Python<'py>, m: glam::DMat4) -> Bound<'py, PyAny> {
    let rows: Vec<f64> = (0..4).flat_map(|r| (0..4).map(move |c| m.col(c)[r])).collect();
    Array2::from_shape_vec((4, 4), rows).expect("4×4").into_pyarray(py).into_any()
}

fn dvec3(v: &[f64], what: &str) -> PyResult<DVec3> {
    match v {
        [x, y, z] if v.iter().all(|x| x.is_finite()) => Ok(DVec3::new(*x, *y, *z)),
        _ => Err(bad(format!("{what} must be three finite numbers"))),
    }
}

/// resample(mesh, faces=None, method="auto", iterations=None, preserve_boundary=False,
/// boundary_weight=1.0, preserve_normal=False, optimal_placement=True, planar_quadric=False,
/// planar_weight=0.001, quality_threshold=0.3, exact=True)
/// -> (Mesh, map_faces (N,) int64, map_barycentric (N, 3) float64)
#[pyfunction]
#[pyo3(signature = (mesh, faces=None, method="auto", iterations=None, preserve_boundary=false,
    boundary_weight=1.0, preserve_normal=false, optimal_placement=true, planar_quadric=false,
    planar_weight=0.001, quality_threshold=0.3, exact=true))]
#[allow(clippy::too_many_arguments)]
fn resample<'py>(
    py: Python<'py>,
    mesh: PyRef<'py, PyMesh>,
    faces: Option<usize>,
    method: &str,
    iterations: Option<usize>,
    preserve_boundary: bool,
    boundary_weight: f64,
    preserve_normal: bool,
    optimal_placement: bool,
    planar_quadric: bool,
    planar_weight: f64,
    quality_threshold: f64,
    exact: bool,
) -> PyResult<(PyMesh, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let plan = match (method, faces, iterations) {
        (_, Some(0), _) => return Err(bad("faces must be at least 1")),
        ("auto" | "qem", _, Some(_)) => return Err(bad("iterations goes with method='loop' or 'midpoint'")),
        (_, None, None) => return Err(bad("say how many faces with faces=N (or iterations=K)")),
        ("qem", Some(n), None) => Plan::Decimate(n),
        ("auto", Some(n), None) => Plan::Faces(n),
        ("loop" | "midpoint", f, i) => {
            if f.is_some() && i.is_some() {
                return Err(bad("give faces or iterations, not both"));
            }
            let scheme = if method == "loop" { SubdivisionScheme::Loop } else { SubdivisionScheme::Midpoint };
            Plan::Subdivide { scheme, iterations: i.unwrap_or(0), min_faces: f.unwrap_or(0) }
        }
        _ => return Err(bad(format!("method must be 'auto', 'qem', 'loop' or 'midpoint', not '{method}'"))),
    };
    let options = DecimateOptions {
        preserve_boundary,
        boundary_weight,
        preserve_normal,
        optimal_placement,
        planar_quadric,
        planar_weight,
        quality_threshold,
        exact,
        ..DecimateOptions::DEFAULT
    };
    let m = &mesh.inner;
    let r = py.detach(|| remesh::resample(m, plan, &options)).py_err()?;
    let face: Vec<i64> = r.map.face.iter().map(|&f| f as i64).collect();
    let bary: Vec<f64> = r.map.bary.iter().flat_map(|b| b.to_array().map(f64::from)).collect();
    let n = face.len();
    Ok((
        PyMesh::of(r.mesh),
        numpy::ndarray::Array1::from_vec(face).into_pyarray(py).into_any(),
        Array2::from_shape_vec((n, 3), bary).expect("N×3").into_pyarray(py).into_any(),
    ))
}

/// slice(mesh, height=None, at_plane=False, from_="heel", plane=None, tolerance=1e-7,
/// refine=False, keep_all=False) -> (Mesh, dict); `height=None` is find-slice's default (8 cm,
/// or the scan's own top where it ends lower).
#[pyfunction]
#[pyo3(signature = (mesh, height=None, at_plane=false, from_="heel", plane=None,
    tolerance=slice::DEFAULT_TOLERANCE, refine=false, keep_all=false))]
#[allow(clippy::too_many_arguments)]
fn slice_mesh<'py>(
    py: Python<'py>,
    mesh: PyRef<'py, PyMesh>,
    height: Option<f64>,
    at_plane: bool,
    from_: &str,
    plane: Option<(Vec<f64>, Vec<f64>)>,
    tolerance: f64,
    refine: bool,
    keep_all: bool,
) -> PyResult<(PyMesh, Bound<'py, PyDict>)> {
    let from = match from_ {
        "lowest" => HeightFrom::Lowest,
        "heel" => HeightFrom::Heel,
        _ => return Err(bad(format!("from_ must be 'lowest' or 'heel', not '{from_}'"))),
    };
    let lower_to_top = height.is_none();
    let height = height.unwrap_or(slice::DEFAULT_HEIGHT);
    let in_metres = height > 0.0 && height < 1.0;
    if !at_plane && !in_metres {
        return Err(bad(format!(
            "height is in metres above the foot's lowest point (0.08 is 8 cm), not {height}"
        )));
    }
    let plane = match plane {
        Some((p, n)) => Some(Plane::new(dvec3(&p, "plane point")?, dvec3(&n, "plane normal")?).py_err()?),
        None => None,
    };
    let options = SliceOptions {
        plane,
        height: if at_plane { None } else { Some(height) },
        lower_to_top,
        from,
        tolerance,
        refine,
        keep_all_components: keep_all,
        ..SliceOptions::default()
    };
    let m = &mesh.inner;
    crate::check_metres(m, "mesh")?;
    let s = py.detach(|| slice::slice(m, &options)).py_err()?;
    // The report as find-slice's --transform sidecar writes it (one schema), and the matrix.
    let d = PyDict::new(py);
    d.set_item("matrix", matrix_out(py, s.matrix()))?;
    d.set_item("report", s.report().to_string())?;
    Ok((PyMesh::of(s.mesh), d))
}

fn convention(name: &str) -> PyResult<Convention> {
    match name {
        "row" | "official" => Ok(Convention::RowVector),
        "column" => Ok(Convention::ColumnVector),
        _ => Err(bad(format!("convention must be 'row' (FIND's, the default) or 'column', not '{name}'"))),
    }
}

/// register(template, scan, steps, lr, samples, distance, trim, init, candidates, init_steps,
/// optimiser, momentum, seed, convention, max_mean_distance, start, warmup_samples, warmup,
/// whole) -> dict; every argument given (the package's defaults are the library's,
/// `defaults()`).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn register_mesh<'py>(
    py: Python<'py>,
    template: PyRef<'py, PyMesh>,
    scan: PyRef<'py, PyMesh>,
    steps: usize,
    lr: Option<f64>,
    samples: usize,
    distance: &str,
    trim: f32,
    init: bool,
    candidates: usize,
    init_steps: usize,
    optimiser: &str,
    momentum: f64,
    seed: u64,
    convention: &str,
    max_mean_distance: Option<f64>,
    start: Option<Vec<f64>>,
    warmup_samples: usize,
    warmup: f64,
    whole: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let distance = match distance {
        "squared" => Distance::Squared,
        "euclidean" => Distance::Euclidean,
        _ => return Err(bad(format!("distance must be 'squared' or 'euclidean', not '{distance}'"))),
    };
    let optimiser = match optimiser {
        "adam" => OptimiserKind::Adam,
        "sgd" => OptimiserKind::Sgd { momentum },
        _ => return Err(bad(format!("optimiser must be 'adam' or 'sgd', not '{optimiser}'"))),
    };
    let start = start.map(|v| Params::from_values(&v)).transpose().py_err()?;
    let options = RegisterOptions {
        steps,
        lr: lr.unwrap_or(RegisterOptions::default_lr(optimiser)),
        optimiser,
        samples,
        warmup_samples,
        warmup,
        chamfer: ChamferOptions { distance, trim },
        init: init && start.is_none(),
        init_candidates: candidates,
        init_steps,
        convention: self::convention(convention)?,
        seed,
        start,
        max_mean_distance,
        partial: !whole,
        ..RegisterOptions::DEFAULT
    };
    let (t, s) = (&template.inner, &scan.inner);
    crate::check_metres(s, "scan")?;
    let r = py.detach(|| register::register(t, s, &options, &|| {})).py_err()?;
    // The mesh from the parameters as find-register writes them (float32), so they agree.
    let written = r.params.as_written().py_err()?;
    let moved = written.apply_mesh(options.convention, t);
    let d = PyDict::new(py);
    d.set_item("params", arrays::f32_out(py, &r.params.to_f32_array()))?;
    d.set_item("convention", r.convention.name())?;
    d.set_item("chamfer_mm", r.chamfer.mean_distance * 1e3)?;
    d.set_item("chamfer_squared_mm2", r.chamfer.squared * 1e6)?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("registered", Py::new(py, PyMesh::of(moved))?)?;
    Ok(d)
}

/// apply_registration(mesh, params, convention="row") -> Mesh: the 9 parameters (FIND's
/// order tx ty tz rx ry rz sx sy sz) applied to a mesh.
#[pyfunction]
#[pyo3(signature = (mesh, params, convention="row"))]
fn apply_registration(mesh: PyRef<'_, PyMesh>, params: Vec<f64>, convention: &str) -> PyResult<PyMesh> {
    let p = Params::from_values(&params).py_err()?;
    Ok(PyMesh::of(p.apply_mesh(self::convention(convention)?, &mesh.inner)))
}

fn keypoint_positions(
    mesh: &Mesh,
    given: Option<BTreeMap<String, Vec<f64>>>,
    what: &str,
) -> PyResult<BTreeMap<String, glam::Vec3>> {
    match given {
        Some(k) => k
            .into_iter()
            .map(|(name, p)| Ok((name.clone(), dvec3(&p, &format!("{what} keypoint '{name}'"))?.as_vec3())))
            .collect(),
        None => find::eval::keypoint_positions(mesh, &mesh.keypoints).map_err(|e| crate::to_py(e.at(what))),
    }
}

/// evaluate(pred, truth, samples=10000, seed=0, z_cutoff=None, views=50, view_size=128,
/// view_distance=0.3, sigma=1e-4, keypoints=None, pred_keypoints=None, truth_keypoints=None,
/// mask=True) -> JSON text of the metrics (find-eval's)
#[pyfunction]
#[pyo3(signature = (pred, truth, samples=find::eval::FIND_SAMPLES, seed=0, z_cutoff=None, views=50,
    view_size=128, view_distance=0.3, sigma=1e-4, keypoints=None, pred_keypoints=None,
    truth_keypoints=None, mask=true))]
#[allow(clippy::too_many_arguments)]
fn evaluate(
    py: Python<'_>,
    pred: PyRef<'_, PyMesh>,
    truth: PyRef<'_, PyMesh>,
    samples: usize,
    seed: u64,
    z_cutoff: Option<f64>,
    views: usize,
    view_size: u32,
    view_distance: f64,
    sigma: f64,
    keypoints: Option<Vec<String>>,
    pred_keypoints: Option<BTreeMap<String, Vec<f64>>>,
    truth_keypoints: Option<BTreeMap<String, Vec<f64>>>,
    mask: bool,
) -> PyResult<String> {
    let options = find::eval::EvalOptions {
        samples,
        seed,
        z_cutoff,
        views,
        view_size,
        view_distance,
        sigma,
        keypoint_names: keypoints,
    };
    let (p, t) = (&pred.inner, &truth.inner);
    let cap = |m: &Mesh| if mask { m.face_mask(find::mesh::CAP_ATTRIBUTE) } else { None };
    let ps = find::eval::Subject {
        mesh: p,
        masked: cap(p),
        keypoints: keypoint_positions(p, pred_keypoints, "pred")?,
    };
    let ts = find::eval::Subject {
        mesh: t,
        masked: cap(t),
        keypoints: keypoint_positions(t, truth_keypoints, "truth")?,
    };
    let m = py.detach(|| find::eval::evaluate(&ps, &ts, &options)).py_err()?;
    serde_json::to_string(&m).map_err(|e| bad(e.to_string()))
}

/// measure(mesh, side="auto", sole_plane="auto", loading="auto") -> JSON text of the
/// report (find-measure's)
#[pyfunction]
#[pyo3(signature = (mesh, side="auto", sole_plane="auto", loading="auto"))]
fn measure(
    py: Python<'_>,
    mesh: PyRef<'_, PyMesh>,
    side: &str,
    sole_plane: &str,
    loading: &str,
) -> PyResult<String> {
    use find::measure::{Loading, MeasureOptions, Side, SolePlane};
    let options = MeasureOptions {
        side: match side {
            "auto" => Side::Auto,
            "left" => Side::Left,
            "right" => Side::Right,
            _ => return Err(bad(format!("side must be 'auto', 'left' or 'right', not '{side}'"))),
        },
        sole_plane: match sole_plane {
            "auto" => SolePlane::Auto,
            "z0" => SolePlane::Z0,
            _ => return Err(bad(format!("sole_plane must be 'auto' or 'z0', not '{sole_plane}'"))),
        },
        loading: match loading {
            "auto" => Loading::Auto,
            "unloaded" => Loading::Unloaded,
            "standing" => Loading::Standing,
            _ => {
                return Err(bad(format!("loading must be 'auto', 'unloaded' or 'standing', not '{loading}'")))
            }
        },
        ..MeasureOptions::default()
    };
    let m = &mesh.inner;
    crate::check_metres(m, "mesh")?;
    let r = py.detach(|| find::measure::measure(m, &options)).py_err()?;
    serde_json::to_string(&r).map_err(|e| bad(e.to_string()))
}

/// scale_to_foot_length(mesh, length_mm) -> (Mesh, factor): a copy of a mesh in unknown
/// units (phone photogrammetry) scaled so that its foot measures `length_mm` (the tools'
/// `--foot-length`), and the factor applied.
#[pyfunction]
fn scale_to_foot_length(py: Python<'_>, mesh: PyRef<'_, PyMesh>, length_mm: f64) -> PyResult<(PyMesh, f64)> {
    let mut m = mesh.inner.clone();
    let options = find::measure::MeasureOptions::default();
    let f = py.detach(|| find::measure::scale_to_foot_length(&mut m, length_mm * 1e-3, &options)).py_err()?;
    Ok((PyMesh::of(m), f))
}

/// The grid size `n` of the procedural foot with about `faces` faces (12 n²), as find-shapes.
fn foot_n(faces: usize) -> PyResult<usize> {
    if !(12..=50_000_000).contains(&faces) {
        return Err(bad(format!("faces must be in 12…50,000,000, not {faces}")));
    }
    Ok(((faces as f64 / 12.0).sqrt().round() as usize).max(1))
}

/// procedural_foot(faces=20000) -> Mesh: find-shapes foot.
#[pyfunction]
#[pyo3(signature = (faces=20000))]
fn procedural_foot(faces: usize) -> PyResult<PyMesh> {
    Ok(PyMesh::of(find::shapes::foot(foot_n(faces)?)))
}

/// procedural_scan(faces=20000, seed=0) -> (Mesh, matrix): find-shapes scan, and the 4×4
/// matrix (column vectors) that placed it.
#[pyfunction]
#[pyo3(signature = (faces=20000, seed=0))]
fn procedural_scan<'py>(py: Python<'py>, faces: usize, seed: u64) -> PyResult<(PyMesh, Bound<'py, PyAny>)> {
    let (m, placed) = find::shapes::raw_scan(foot_n(faces)?, seed);
    Ok((PyMesh::of(m), matrix_out(py, placed.as_dmat4())))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(resample, m)?)?;
    m.add_function(wrap_pyfunction!(slice_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(register_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(apply_registration, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(measure, m)?)?;
    m.add_function(wrap_pyfunction!(scale_to_foot_length, m)?)?;
    m.add_function(wrap_pyfunction!(procedural_foot, m)?)?;
    m.add_function(wrap_pyfunction!(procedural_scan, m)?)?;
    Ok(())
}
