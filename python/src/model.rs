//! A trained FIND model (a model folder of `find-train train` or `find-train
//! import-onnx`): sampling meshes at codes, and fitting it, frozen, to a scan or to
//! multi-view silhouettes.

use std::path::PathBuf;

use find::fit::{self, ImageFitOptions, ImageTarget, Mask, MeshFile, ScanFitOptions};
use find::model::{CodeSet, Placement, TrainedModel};
use find::register::Params;
use find::render::Camera;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use find::fit::images::FitEvent;
use find::train::Event;

use crate::arrays;
use crate::mesh::PyMesh;
use crate::{bad, OrPy};

/// A trained FIND model, loaded from its folder (config.json, weights.safetensors,
/// template.json and the codes or latents.json), on the CPU.
#[pyclass(name = "Model", module = "findfoot")]
pub struct PyModel {
    inner: TrainedModel,
}

fn codes_dict<'py>(py: Python<'py>, c: &CodeSet) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("shape", arrays::f32_out(py, &c.shape))?;
    d.set_item("pose", arrays::f32_out(py, &c.pose))?;
    d.set_item("texture", arrays::f32_out(py, &c.texture))?;
    Ok(d)
}

/// What every fit returns: its codes, its mesh and its registration (9 float32).
fn fitted<'py>(
    py: Python<'py>,
    codes: &CodeSet,
    mesh: find::Mesh,
    registration: &Params,
) -> PyResult<Bound<'py, PyDict>> {
    let d = codes_dict(py, codes)?;
    d.set_item("mesh", Py::new(py, PyMesh::of(mesh))?)?;
    d.set_item("registration", arrays::f32_out(py, &registration.to_f32_array()))?;
    Ok(d)
}

/// A temporary folder for a scan fit's checkpoints, removed when dropped.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch() -> Scratch {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    Scratch(std::env::temp_dir().join(format!("findfoot-fit-{}-{k}", std::process::id())))
}

#[pymethods]
impl PyModel {
    /// Model(path): loads a model folder.
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let inner = py.detach(|| TrainedModel::load(&path, &candle_core::Device::Cpu)).py_err()?;
        Ok(PyModel { inner })
    }

    /// The folder it was loaded from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.dir.clone()
    }

    /// Code lengths as a dict: {"shape": n, "pose": n (0 for a T-pose-only model), "texture": n}.
    #[getter]
    fn code_sizes(&self) -> std::collections::BTreeMap<&'static str, usize> {
        let c = &self.inner.config;
        [("shape", c.shape_code), ("pose", c.pose_code), ("texture", c.texture_code)].into_iter().collect()
    }

    /// The names of the training scans whose codes the folder holds (empty for an imported network).
    #[getter]
    fn scans(&self) -> Vec<String> {
        self.inner
            .codes
            .as_ref()
            .map(|c| c.index.scans.iter().map(|s| s.name.clone()).collect())
            .unwrap_or_default()
    }

    /// The mean code of each kind, {"shape", "pose", "texture"} → float32 arrays.
    fn mean_codes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        codes_dict(py, &self.inner.mean_codes().py_err()?)
    }

    /// The code distribution of each kind: {"shape", "pose", "texture"} → {"mean": (n,),
    /// "directions": (k, n) unit rows by decreasing σ, "stddev": (k,)} float32 arrays (pose
    /// absent for a T-pose-only model). A code at σ offsets `a` is `mean + a @ (stddev[:, None] * directions)`.
    fn code_distribution<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let l = self.inner.latents().py_err()?;
        let d = PyDict::new(py);
        for kind in find::model::CodeKind::ALL {
            let Some(dist) = kind.distribution(l) else { continue };
            let e = PyDict::new(py);
            e.set_item("mean", arrays::f32_out(py, &dist.mean))?;
            let n = dist.mean.len();
            let rows: Vec<f32> = dist.directions.iter().flatten().copied().collect();
            e.set_item("directions", arrays::f32_rows_out(py, rows, n))?;
            e.set_item("stddev", arrays::f32_out(py, &dist.stddev))?;
            d.set_item(kind.name(), e)?;
        }
        Ok(d)
    }

    /// The codes of training scan `name` ("0001-A") and its registration (9 float32).
    fn scan_codes<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
        let (codes, placement) = self.inner.scan_codes(name).py_err()?;
        let d = codes_dict(py, &codes)?;
        if let Placement::Scan { registration, .. } = placement {
            d.set_item("registration", arrays::f32_out(py, &registration.to_f32_array()))?;
        }
        Ok(d)
    }

    /// sample(template, shape=None, pose=None, texture=None, scan=None) -> Mesh
    #[pyo3(signature = (template, shape=None, pose=None, texture=None, scan=None))]
    fn sample(
        &self,
        py: Python<'_>,
        template: PyRef<'_, PyMesh>,
        shape: Option<&Bound<'_, PyAny>>,
        pose: Option<&Bound<'_, PyAny>>,
        texture: Option<&Bound<'_, PyAny>>,
        scan: Option<&str>,
    ) -> PyResult<PyMesh> {
        let t = &template.inner;
        self.inner.check_template(t, std::path::Path::new("template")).py_err()?;
        let (codes, placement) = match scan {
            Some(name) => {
                if shape.is_some() || pose.is_some() || texture.is_some() {
                    return Err(bad("give scan= or codes, not both"));
                }
                self.inner.scan_codes(name).py_err()?
            }
            None => {
                let mean = if [shape, pose, texture].iter().all(|c| c.is_some_and(|c| !c.is_none())) {
                    None
                } else {
                    Some(self.inner.mean_codes().py_err()?)
                };
                let pick = |given: Option<Vec<f32>>, m: fn(&CodeSet) -> &Vec<f32>| {
                    given.unwrap_or_else(|| m(mean.as_ref().expect("mean codes")).clone())
                };
                let codes = CodeSet {
                    shape: pick(arrays::f32_in(shape, "shape")?, |c| &c.shape),
                    pose: pick(arrays::f32_in(pose, "pose")?, |c| &c.pose),
                    texture: pick(arrays::f32_in(texture, "texture")?, |c| &c.texture),
                };
                (codes, Placement::Template)
            }
        };
        let model = &self.inner;
        let mesh = py.detach(|| model.sample(t, &codes, &placement)).py_err()?;
        Ok(PyMesh::of(mesh))
    }

    /// fit_scan(template, scan, steps, lr, samples, register_steps, register_init, side, smooth, trim, weight_prior, seed, locate, partial, fit_faces,
    /// refine, progress) -> dict; every argument given (the package's defaults are the library's,
    /// `defaults()`).
    #[allow(clippy::too_many_arguments)]
    fn fit_scan<'py>(
        &self,
        py: Python<'py>,
        template: PyRef<'py, PyMesh>,
        scan: PyRef<'py, PyMesh>,
        steps: usize,
        lr: f64,
        samples: usize,
        register_steps: usize,
        register_init: bool,
        side: &str,
        smooth: f64,
        trim: f32,
        weight_prior: f64,
        seed: u64,
        locate: bool,
        partial: bool,
        fit_faces: usize,
        refine: usize,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let Some(side) = find::measure::Side::from_name(side) else {
            return Err(crate::bad(format!("side must be 'auto', 'left' or 'right', not {side:?}")));
        };
        let options = ScanFitOptions {
            steps,
            lr,
            samples,
            register_steps,
            register_init,
            side,
            locate,
            partial,
            smooth,
            trim,
            weight_prior,
            fit_faces,
            refine,
            seed,
            ..ScanFitOptions::default()
        };
        let (t, s) = (&template.inner, &scan.inner);
        crate::check_metres(s, "scan")?;
        let model = &self.inner;
        let work = scratch();
        let w = &work.0;
        let started = std::time::Instant::now();
        let mut report = Progress::new(progress);
        let fit = py
            .detach(|| {
                let mut codes_total = 0;
                fit::fit_scan(
                    model,
                    MeshFile { mesh: t, path: std::path::Path::new("template") },
                    MeshFile { mesh: s, path: std::path::Path::new("scan") },
                    &options,
                    w,
                    &mut |e| match e {
                        Event::RegisterStart(_) => report.call("register", 0, 1),
                        Event::Registered(..) => report.call("register", 1, 1),
                        Event::StageStart(3, done, total) => {
                            codes_total = total;
                            report.call("codes", done, total)
                        }
                        Event::Step(row) if row.stage == 3 => report.call("codes", row.step, codes_total),
                        _ => {}
                    },
                )
            })
            .py_err()?;
        report.finish()?;
        let d = fitted(py, &fit.codes, fit.mesh, &fit.registration)?;
        d.set_item("centre", fit.centre.to_array().to_vec())?;
        d.set_item("canonical", PyMesh::of(fit.canonical))?;
        d.set_item("right", fit.right)?;
        d.set_item("notes", fit.notes)?;
        d.set_item("registered_mm", fit.registered * 1e3)?;
        d.set_item("fitted_mm", fit.fitted * 1e3)?;
        d.set_item("refined_mm", fit.refined.map(|r| r * 1e3))?;
        d.set_item("fitted_faces", fit.fitted_faces)?;
        d.set_item("model_canonical", fit.model.map(PyMesh::of))?;
        d.set_item("seconds", started.elapsed().as_secs_f64())?;
        d.set_item("log", json(&fit.log)?)?;
        Ok(d)
    }

    /// fit_images(template, cameras, masks, images, steps, …, right) -> dict; `cameras` is
    /// the JSON text of find-render's camera list; every argument given (the defaults are
    /// the library's, `defaults()`).
    #[allow(clippy::too_many_arguments)]
    fn fit_images<'py>(
        &self,
        py: Python<'py>,
        template: PyRef<'py, PyMesh>,
        cameras: &str,
        masks: Vec<Bound<'py, PyAny>>,
        images: Option<Vec<Bound<'py, PyAny>>>,
        steps: usize,
        register_steps: usize,
        lr_codes: f64,
        lr_registration: f64,
        sigma: f64,
        sigma_end: f64,
        weight_silhouette: f64,
        weight_rgb: f64,
        weight_prior: f64,
        starts: usize,
        start: Option<Vec<f64>>,
        fix_scale: bool,
        fix_registration: bool,
        right: bool,
        coarse: &str,
        fit_faces: usize,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let coarse: fit::images::Coarse = coarse.parse().py_err()?;
        let cams: Vec<Camera> =
            find::render::camera::parse_cameras(cameras, std::path::Path::new("cameras")).py_err()?;
        let mut mask_list = Vec::with_capacity(masks.len());
        for (i, m) in masks.iter().enumerate() {
            mask_list.push(mask_of(m, &format!("masks[{i}]"))?);
        }
        let images = match images {
            Some(list) => {
                let mut out = Vec::with_capacity(list.len());
                for (i, im) in list.iter().enumerate() {
                    let img = arrays::image_rgb(im, &format!("images[{i}]"))?;
                    out.push(img.as_raw().iter().map(|&b| b as f64 / 255.0).collect::<Vec<f64>>());
                }
                Some(out)
            }
            None => None,
        };
        if images.as_ref().is_some_and(|v| v.len() != cams.len()) {
            return Err(bad(format!(
                "{} images for {} cameras",
                images.as_ref().map_or(0, |v| v.len()),
                cams.len()
            )));
        }
        let target = ImageTarget {
            mask_files: (0..mask_list.len()).map(|i| PathBuf::from(format!("masks[{i}]"))).collect(),
            cameras: cams,
            masks: mask_list,
            images,
            parts: None,
        };
        let options = ImageFitOptions {
            register_steps,
            steps,
            lr_codes,
            lr_registration,
            sigma,
            sigma_end,
            weight_silhouette,
            weight_rgb,
            weight_prior,
            starts,
            start: match start {
                Some(v) => fit::images::Start::Given(Params::from_values(&v).py_err()?),
                None => fit::images::Start::Search,
            },
            fix_scale,
            fix_registration,
            right,
            coarse,
            fit_faces,
            ..ImageFitOptions::default()
        };
        let t = &template.inner;
        let model = &self.inner;
        let started = std::time::Instant::now();
        let mut report = Progress::new(progress);
        let fit = py
            .detach(|| {
                fit::fit_images(
                    model,
                    MeshFile { mesh: t, path: std::path::Path::new("template") },
                    &target,
                    None,
                    &options,
                    &mut |e| match e {
                        FitEvent::Searched(_) => report.call("search", 1, 1),
                        FitEvent::Step(_, total, done) => report.call("fit", done, total),
                        FitEvent::Started(..) => {}
                    },
                )
            })
            .py_err()?;
        report.finish()?;
        let d = fitted(py, &fit.codes, fit.mesh, &fit.registration)?;
        d.set_item("views", json(&fit.views)?)?;
        d.set_item("first", json(&fit.first)?)?;
        d.set_item("last", json(&fit.last)?)?;
        d.set_item("log", json(&fit.log)?)?;
        d.set_item("seconds", started.elapsed().as_secs_f64())?;
        let sil: Vec<Bound<'py, PyAny>> = fit
            .silhouettes
            .iter()
            .zip(&target.cameras)
            .map(|(s, c)| {
                numpy::ndarray::Array2::from_shape_vec(
                    (c.height as usize, c.width as usize),
                    s.iter().map(|&v| v > 0.5).collect(),
                )
                .map(|a| numpy::IntoPyArray::into_pyarray(a, py).into_any())
                .map_err(|e| bad(e.to_string()))
            })
            .collect::<PyResult<_>>()?;
        d.set_item("silhouettes", sil)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let c = &self.inner.config;
        format!(
            "findfoot.Model('{}', shape {}, pose {}, texture {})",
            self.inner.dir.display(),
            c.shape_code,
            c.pose_code,
            c.texture_code
        )
    }
}

/// A library report as JSON text (the Python half parses it).
fn json<T: serde::Serialize>(v: &T) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| bad(e.to_string()))
}

/// A mask from an (H, W) array: bool as is, uint8 foreground above 127, floats above 0.5.
fn mask_of(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Mask> {
    use numpy::{PyArrayDescrMethods, PyUntypedArrayMethods};
    let a = arrays::asarray(obj)?;
    let shape = a.shape().to_vec();
    let [h, w] = shape[..] else {
        return Err(bad(format!("{what} must be an (H, W) array, not shape {shape:?}")));
    };
    let kind = a.dtype().kind();
    let byte = kind == b'u' && a.dtype().itemsize() == 1;
    let flat = a.as_any().call_method1("reshape", (h * w, 1))?;
    let (_, v) = arrays::rows_f64(&flat, 1, what)?;
    let threshold = if byte { 127.0 } else { 0.5 };
    Ok(Mask { width: w, height: h, values: v.iter().map(|&x| (x > threshold) as u8 as f64).collect() })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyModel>()?;
    Ok(())
}

/// A fit's progress reported to a Python callable `progress(stage, done, total)` from the
/// fit's events, which run without the GIL: at most every 0.1 s, and always at a stage's
/// last step. The first exception the callable raises stops the calls and is raised when
/// the fit ends (the fit itself runs to its end: the library has no cancellation).
struct Progress {
    callback: Option<Py<PyAny>>,
    last: Option<std::time::Instant>,
    error: Option<PyErr>,
}

impl Progress {
    fn new(callback: Option<Py<PyAny>>) -> Progress {
        Progress { callback, last: None, error: None }
    }

    fn call(&mut self, stage: &str, done: usize, total: usize) {
        let Some(cb) = &self.callback else { return };
        if self.error.is_some() {
            return;
        }
        let now = std::time::Instant::now();
        if done < total && self.last.is_some_and(|t| now - t < std::time::Duration::from_millis(100)) {
            return;
        }
        self.last = Some(now);
        if let Err(e) = Python::attach(|py| cb.call1(py, (stage, done, total)).map(|_| ())) {
            self.error = Some(e);
        }
    }

    fn finish(self) -> PyResult<()> {
        self.error.map_or(Ok(()), Err)
    }
}
