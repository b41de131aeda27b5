//! NPY arrays (numpy's `.npy`, version 1.0–3.0, C order) of f32, f64, i32, i64, u8 and bool.

use crate::error::Result;
use std::io::{Read, Write};
use std::path::Path;

/// The typed values of an [`NpyArray`], in C (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub enum NpyData {
    /// `<f4`
    F32(Vec<f32>),
    /// `<f8`
    F64(Vec<f64>),
    /// `<i4`
    I32(Vec<i32>),
    /// `<i8`
    I64(Vec<i64>),
    /// `|u1`
    U8(Vec<u8>),
    /// `|b1`
    Bool(Vec<bool>),
}

/// An n-dimensional array as numpy stores it.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// The shape; the product of its entries is the number of values.
    pub shape: Vec<usize>,
    /// The values.
    pub data: NpyData,
}

/// Reads an NPY file.
pub fn read_npy(path: &Path) -> Result<NpyArray> {
    let _ = path;
    unimplemented!("read_npy")
}

/// Reads NPY from a stream.
pub fn read_npy_from(reader: &mut dyn Read) -> Result<NpyArray> {
    let _ = reader;
    unimplemented!("read_npy_from")
}

/// Writes an NPY file (format version 1.0, little-endian, C order).
pub fn write_npy(path: &Path, array: &NpyArray) -> Result<()> {
    let _ = (path, array);
    unimplemented!("write_npy")
}

/// Writes NPY to a stream.
pub fn write_npy_to(writer: &mut dyn Write, array: &NpyArray) -> Result<()> {
    let _ = (writer, array);
    unimplemented!("write_npy_to")
}

impl NpyArray {
    /// STUB (replaced by the io branch).
    pub fn to_i64_vec(&self) -> Result<Vec<i64>> {
        unimplemented!()
    }
}
