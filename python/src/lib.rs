//! `findfoot._findfoot`: the find library for Python, over numpy arrays.
//!
//! The native half of the package. Each function takes and returns numpy arrays, the
//! `Mesh` class (the library's one mesh type, whole: colours, normals, UVs,
//! texture, keypoints, named attributes) or JSON text of the library's reports; the pure
//! Python half (`findfoot/__init__.py`) gives them keyword defaults, docstrings and result
//! classes. Long work runs with the interpreter released (other Python threads go on).
//! Errors are the library's own messages (file, place, fix): `FindError` (a `ValueError`)
//! for bad data or arguments, `OSError` (`FileNotFoundError`, `PermissionError`) for the
//! file system.

mod arrays;
mod mesh;
mod model;
mod ops;

use pyo3::prelude::*;

/// The tools' allocator for every allocation the library makes here (Python's own objects
/// keep Python's allocator; numpy arrays made from our buffers are freed through ours).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

pyo3::create_exception!(
    findfoot,
    FindError,
    pyo3::exceptions::PyValueError,
    "A problem with the data or the arguments, as the find library reports it: what went wrong, where, and how to fix it."
);

/// The library's error as a Python exception: file-system failures as `OSError` (the
/// subclass the operating system's error names), everything else as [`FindError`].
pub(crate) fn to_py(e: find::Error) -> PyErr {
    use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError};
    let text = keyword_arguments(&e.to_string());
    if e.kind() == find::error::ErrorKind::Io {
        let io =
            std::error::Error::source(&e).and_then(|s| s.downcast_ref::<std::io::Error>()).map(|s| s.kind());
        return match io {
            Some(std::io::ErrorKind::NotFound) => PyFileNotFoundError::new_err(text),
            Some(std::io::ErrorKind::PermissionDenied) => PyPermissionError::new_err(text),
            _ => PyOSError::new_err(text),
        };
    }
    FindError::new_err(text)
}

/// Words that go on a sentence after a flag's name, never its value.
const SENTENCE_WORDS: &[&str] = &[
    "must", "and", "or", "takes", "expects", "needs", "goes", "cannot", "is", "are", "writes", "reads",
    "with", "to", "for", "of", "in", "not", "only", "puts",
];

/// The library's fixes name the tools' flags (`pass --units mm`); here they name the
/// keyword arguments that do the same (`pass units=mm`): `--name VALUE` → `name=VALUE`,
/// `--name` before anything else → `name`, with `-` → `_` (and `from` → `from_`: every
/// keyword is its flag's name).
fn keyword_arguments(text: &str) -> String {
    let text = text.replace("--plane px,py,pz,nx,ny,nz", "plane=(point, normal)");
    let mut out = String::with_capacity(text.len());
    let mut rest = text.as_str();
    while let Some(i) = rest.find("--") {
        let (before, after) = rest.split_at(i);
        out.push_str(before);
        let after = &after[2..];
        let len = after.find(|c: char| !(c.is_ascii_alphanumeric() || c == '-')).unwrap_or(after.len());
        if len == 0 || !after.starts_with(|c: char| c.is_ascii_lowercase()) {
            out.push_str("--");
            rest = after;
            continue;
        }
        let name = after[..len].replace('-', "_");
        out.push_str(match name.as_str() {
            "from" => "from_",
            n => n,
        });
        let tail = &after[len..];
        // A word the sentence goes on with is no value: "--trim must be …", "--steps and
        // --samples …" (a value follows in "--units mm", "--height 0.1").
        let next_word =
            |t: &str| t.split(|c: char| !c.is_ascii_alphabetic()).next().unwrap_or("").to_string();
        let value = tail
            .strip_prefix(' ')
            .filter(|t| t.starts_with(|c: char| c.is_ascii_alphanumeric() || c == '\''))
            .filter(|t| !SENTENCE_WORDS.contains(&next_word(t).as_str()));
        match value {
            Some(v) => {
                out.push('=');
                rest = v;
            }
            None => rest = tail,
        }
    }
    out.push_str(rest);
    out
}

/// A `FindError` with a message of our own (an argument the Python layer checks).
pub(crate) fn bad(message: impl Into<String>) -> PyErr {
    FindError::new_err(message.into())
}

/// Refuses a mesh made in memory that looks like millimetres or centimetres, as the tools
/// refuse such a file; `what` names it ("scan").
pub(crate) fn check_metres(mesh: &find::Mesh, what: &str) -> PyResult<()> {
    find::units::check_metres(mesh).map_err(|e| {
        // A mesh made in memory is given its units as the functions' `units=` (the tools'
        // `--units`).
        let e = match find::units::guess(find::units::extent(mesh)) {
            Some(u) => {
                e.with_fix(format!("pass --units {} to this function, or scale it to metres", u.name()))
            }
            None => e,
        };
        to_py(e.at(what))
    })
}

/// Result of a library call, as Python sees it.
pub(crate) trait OrPy<T> {
    fn py_err(self) -> PyResult<T>;
}

impl<T> OrPy<T> for find::error::Result<T> {
    fn py_err(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// defaults() -> str: the library's option defaults, as JSON keyed by the package's
/// function and argument names (`register`, `fit_scan`, `fit_images`): the one home the
/// package's signatures read theirs from, as the tools' flags do.
#[pyfunction]
fn defaults() -> PyResult<String> {
    use find::fit::{ImageFitOptions, ScanFitOptions};
    use find::register::RegisterOptions;
    let (r, s, i) = (RegisterOptions::DEFAULT, ScanFitOptions::default(), ImageFitOptions::default());
    let d = serde_json::json!({
        "register": {
            "steps": r.steps, "samples": r.samples, "distance": r.chamfer.distance.name(),
            "trim": r.chamfer.trim, "init": r.init, "init_candidates": r.init_candidates,
            "init_steps": r.init_steps, "optimiser": r.optimiser.name(),
            "momentum": find::optim::SGD_MOMENTUM, "seed": r.seed, "convention": r.convention.name(),
            "warmup_samples": r.warmup_samples, "warmup": r.warmup, "whole": !r.partial,
        },
        "fit_scan": {
            "steps": s.steps, "lr": s.lr, "samples": s.samples, "register_steps": s.register_steps,
            "register_init": s.register_init, "side": s.side.name(), "weight_smooth": s.smooth, "trim": s.trim,
            "weight_prior": s.weight_prior, "seed": s.seed, "locate": s.locate, "whole": !s.partial,
            "fit_faces": s.fit_faces, "refine": s.refine,
        },
        "fit_images": {
            "steps": i.steps, "register_steps": i.register_steps, "lr": i.lr_codes,
            "lr_registration": i.lr_registration, "sigma": i.sigma, "sigma_end": i.sigma_end,
            "weight_silhouette": i.weight_silhouette, "weight_rgb": i.weight_rgb,
            "weight_prior": i.weight_prior, "starts": i.starts, "fix_scale": i.fix_scale,
            "fix_registration": i.fix_registration, "right": i.right,
            "coarse": i.coarse.to_string(), "fit_faces": i.fit_faces,
        },
    });
    Ok(d.to_string())
}

#[pymodule]
fn _findfoot(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("FindError", m.py().get_type::<FindError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    mesh::register(m)?;
    ops::register(m)?;
    model::register(m)?;
    m.add_function(wrap_pyfunction!(defaults, m)?)?;
    Ok(())
}
