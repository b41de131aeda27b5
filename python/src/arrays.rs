//! numpy ⇄ library conversions: points, faces, colours and attributes, with messages
//! that name the argument and the shape it needs.

use find::io::image;
use find::mesh::{Attribute, AttributeValues};
use glam::Vec3;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArrayDescrMethods, PyArrayDyn, PyArrayLike2, PyArrayMethods,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use crate::bad;

/// `numpy.asarray(obj)`.
pub fn asarray<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyUntypedArray>> {
    let np = obj.py().import("numpy")?;
    Ok(np.call_method1("asarray", (obj,))?.cast_into::<PyUntypedArray>()?)
}

/// `obj` as an `(N, k)` float64 array, N × k values row by row.
pub fn rows_f64(obj: &Bound<'_, PyAny>, k: usize, what: &str) -> PyResult<(usize, Vec<f64>)> {
    let a: PyArrayLike2<f64, AllowTypeChange> =
        obj.extract().map_err(|e| bad(format!("{what} must be an (N, {k}) array of numbers: {e}")))?;
    let v = a.as_array();
    if v.ncols() != k {
        return Err(bad(format!("{what} must have shape (N, {k}), not {:?}", v.shape())));
    }
    Ok((v.nrows(), v.iter().copied().collect()))
}

/// `obj` as points: an `(N, 3)` array, finite.
pub fn points(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Vec3>> {
    let (n, v) = rows_f64(obj, 3, what)?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(bad(format!("{what}: row {} holds a value that is not finite", i / 3)));
    }
    Ok((0..n).map(|i| Vec3::new(v[3 * i] as f32, v[3 * i + 1] as f32, v[3 * i + 2] as f32)).collect())
}

/// Points as an `(N, 3)` float64 array.
pub fn points_out<'py>(py: Python<'py>, p: &[Vec3]) -> Bound<'py, PyAny> {
    let flat: Vec<f64> = p.iter().flat_map(|q| [q.x as f64, q.y as f64, q.z as f64]).collect();
    Array2::from_shape_vec((p.len(), 3), flat).expect("N×3").into_pyarray(py).into_any()
}

/// Float rows (`k` per element) as an `(N, k)` float32 array.
pub fn f32_rows_out<'py>(py: Python<'py>, v: Vec<f32>, k: usize) -> Bound<'py, PyAny> {
    let n = v.len() / k.max(1);
    Array2::from_shape_vec((n, k), v).expect("N×k").into_pyarray(py).into_any()
}

/// `obj` as triangles: an `(M, 3)` array of vertex indices below `vertex_count`.
pub fn faces(obj: &Bound<'_, PyAny>, vertex_count: usize, what: &str) -> PyResult<Vec<[u32; 3]>> {
    let a = asarray(obj)?;
    let kind = a.dtype().kind();
    if !matches!(kind, b'i' | b'u') && a.len() > 0 {
        return Err(bad(format!(
            "{what} must be an integer array (vertex indices), not dtype {}",
            a.dtype().str()?
        )));
    }
    let a: PyArrayLike2<i64, AllowTypeChange> = a
        .as_any()
        .extract()
        .map_err(|e| bad(format!("{what} must be an (M, 3) array of vertex indices: {e}")))?;
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(bad(format!("{what} must have shape (M, 3) (triangles), not {:?}", v.shape())));
    }
    let mut out = Vec::with_capacity(v.nrows());
    for (f, row) in v.rows().into_iter().enumerate() {
        let mut t = [0u32; 3];
        for k in 0..3 {
            let i = row[k];
            if i < 0 || i as usize >= vertex_count {
                return Err(bad(format!(
                    "{what}: face {f} names vertex {i}, but there are {vertex_count} vertices"
                )));
            }
            t[k] = i as u32;
        }
        out.push(t);
    }
    Ok(out)
}

/// Triangles as an `(M, 3)` int64 array (numpy's and trimesh's index type).
pub fn faces_out<'py>(py: Python<'py>, f: &[[u32; 3]]) -> Bound<'py, PyAny> {
    let flat: Vec<i64> = f.iter().flat_map(|t| t.map(i64::from)).collect();
    Array2::from_shape_vec((f.len(), 3), flat).expect("M×3").into_pyarray(py).into_any()
}

/// Colours: `(N, 3)` or `(N, 4)` (alpha dropped), uint8 `0…255` or floats in `[0, 1]`.
pub fn colours(obj: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<Vec3>> {
    let a = asarray(obj)?;
    let bytes = a.dtype().kind() == b'u' && a.dtype().itemsize() == 1;
    let shape = a.shape().to_vec();
    if shape.len() != 2 || !(shape[1] == 3 || shape[1] == 4) || shape[0] != n {
        return Err(bad(format!("{what} must have shape ({n}, 3) or ({n}, 4), not {shape:?}")));
    }
    let k = shape[1];
    let (_, v) = rows_f64(a.as_any(), k, what)?;
    let scale = if bytes { 1.0 / 255.0 } else { 1.0 };
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let c = [v[k * i] * scale, v[k * i + 1] * scale, v[k * i + 2] * scale];
        if c.iter().any(|x| !(0.0..=1.0).contains(x)) {
            return Err(bad(format!(
                "{what}: row {i} is {c:?}; colours are floats in [0, 1] or uint8 0…255"
            )));
        }
        out.push(Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32));
    }
    Ok(out)
}

/// An `(H, W, 3)` uint8 image from uint8 or `[0, 1]` float `(H, W, 3|4)` or grey `(H, W)`.
pub fn image_rgb(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<image::RgbImage> {
    let a = asarray(obj)?;
    let shape = a.shape().to_vec();
    let bytes = a.dtype().kind() == b'u' && a.dtype().itemsize() == 1;
    let (h, w, c) = match shape[..] {
        [h, w] => (h, w, 1),
        [h, w, c] if c == 3 || c == 4 => (h, w, c),
        _ => {
            return Err(bad(format!("{what} must have shape (H, W), (H, W, 3) or (H, W, 4), not {shape:?}")))
        }
    };
    let flat = a.as_any().call_method1("reshape", (h * w, c))?;
    let (_, v) = rows_f64(&flat, c, what)?;
    let scale = if bytes { 1.0 } else { 255.0 };
    let mut img = image::RgbImage::new(w as u32, h as u32);
    for (i, px) in img.pixels_mut().enumerate() {
        for k in 0..3 {
            let x = v[c * i + if c == 1 { 0 } else { k }] * scale;
            if !(0.0..=255.0).contains(&x) {
                return Err(bad(format!("{what}: pixel {i} is out of range (uint8, or floats in [0, 1])")));
            }
            px.0[k] = x.round() as u8;
        }
    }
    Ok(img)
}

/// An image as an `(H, W, 3)` uint8 array.
pub fn image_out<'py>(py: Python<'py>, img: &image::RgbImage) -> Bound<'py, PyAny> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    Array3::from_shape_vec((h, w, 3), img.as_raw().clone()).expect("H×W×3").into_pyarray(py).into_any()
}

/// An attribute from an array of `n` elements: `(n,)` or `(n, dim)`; booleans and uint8 are
/// stored as bytes, other integers as int32, floats as float32.
pub fn attribute(obj: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Attribute> {
    let a = asarray(obj)?;
    let shape = a.shape().to_vec();
    let dim = match shape[..] {
        [m] if m == n => 1,
        [m, d] if m == n && d > 0 => d,
        _ => return Err(bad(format!("{what} must have shape ({n},) or ({n}, dim), not {shape:?}"))),
    };
    let flat = a.as_any().call_method1("reshape", (n * dim,))?;
    let kind = a.dtype().kind();
    let itemsize = a.dtype().itemsize();
    let values = match kind {
        b'b' => AttributeValues::U8(flat.call_method1("astype", ("uint8",))?.extract()?),
        b'u' if itemsize == 1 => AttributeValues::U8(flat.extract()?),
        b'i' | b'u' => {
            let v: Vec<i64> = flat.call_method1("astype", ("int64",))?.extract()?;
            let mut out = Vec::with_capacity(v.len());
            for x in v {
                out.push(
                    i32::try_from(x)
                        .map_err(|_| bad(format!("{what}: {x} does not fit a 32-bit integer")))?,
                );
            }
            AttributeValues::I32(out)
        }
        b'f' => AttributeValues::F32(flat.call_method1("astype", ("float32",))?.extract()?),
        _ => {
            return Err(bad(format!(
                "{what} must hold booleans, integers or floats, not {}",
                a.dtype().str()?
            )))
        }
    };
    Ok(Attribute { dim, values })
}

/// An attribute as an array: `(n,)` for a scalar one, `(n, dim)` otherwise, in its own type.
pub fn attribute_out<'py>(py: Python<'py>, a: &Attribute) -> PyResult<Bound<'py, PyAny>> {
    let n = a.element_count();
    let shape: Vec<usize> = if a.dim == 1 { vec![n] } else { vec![n, a.dim] };
    let arr = match &a.values {
        AttributeValues::F32(v) => Array1::from_vec(v.clone()).into_pyarray(py).reshape(shape)?.into_any(),
        AttributeValues::I32(v) => Array1::from_vec(v.clone()).into_pyarray(py).reshape(shape)?.into_any(),
        AttributeValues::U8(v) => Array1::from_vec(v.clone()).into_pyarray(py).reshape(shape)?.into_any(),
    };
    Ok(arr)
}

/// A boolean mask as a numpy bool array.
pub fn mask_out<'py>(py: Python<'py>, m: &[bool]) -> Bound<'py, PyAny> {
    Array1::from_vec(m.to_vec()).into_pyarray(py).into_any()
}

/// `obj` as one boolean per element (`n` of them).
pub fn mask(obj: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<bool>> {
    let a = asarray(obj)?;
    if a.shape() != [n] {
        return Err(bad(format!("{what} must have shape ({n},), not {:?}", a.shape())));
    }
    let b = a.as_any().call_method1("astype", ("bool",))?;
    let arr = b.cast_into::<PyArrayDyn<bool>>()?;
    Ok(arr.readonly().as_array().iter().copied().collect())
}

/// Values as a 1-D float32 array.
pub fn f32_out<'py>(py: Python<'py>, v: &[f32]) -> Bound<'py, PyAny> {
    Array1::from_vec(v.to_vec()).into_pyarray(py).into_any()
}

/// `obj` as a 1-D list of float32 values (`None` → empty).
pub fn f32_in(obj: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<Vec<f32>>> {
    let Some(obj) = obj else { return Ok(None) };
    if obj.is_none() {
        return Ok(None);
    }
    let a = asarray(obj)?;
    let flat = a.as_any().call_method1("astype", ("float32",))?.call_method0("ravel")?;
    let v: Vec<f32> = flat.extract().map_err(|e| bad(format!("{what} must be an array of numbers: {e}")))?;
    Ok(Some(v))
}
