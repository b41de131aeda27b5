//! NPY arrays (numpy's `.npy`) of f32, f64, i32, i64, u8 and bool.
//!
//! Reading accepts format versions 1.0, 2.0 and 3.0, both byte orders (`<`, `>`, `|`,
//! `=`), and C or Fortran order: a Fortran-order array is transposed into C order on
//! reading, so [`NpyArray::data`] is always row-major for [`NpyArray::shape`]. Writing is
//! always version 1.0 (2.0 only when a header would not fit 1.0's 16-bit length, which
//! takes thousands of dimensions), little-endian, C order, with the header padded to a
//! multiple of 64 bytes as numpy does.
//!
//! The format is small (a magic string, a Python-dict header, raw values), so it is
//! written by hand rather than through `npyz`: that gives errors that say which part of
//! the file is wrong and how many bytes were expected, bounds the allocation by what the
//! file really holds (a corrupt shape cannot make us allocate gigabytes), and rejects bool
//! bytes other than 0 and 1.
//!
//! ```
//! use find::io::NpyArray;
//! let a = NpyArray::from_i64(vec![3, 1, 4, 1, 5, 9], &[2, 3]).unwrap();
//! let mut bytes = Vec::new();
//! find::io::npy::write_npy_to(&mut bytes, &a).unwrap();
//! let b = find::io::npy::read_npy_from(&mut &bytes[..]).unwrap();
//! assert_eq!(a, b);
//! assert_eq!(b.to_f64_vec().unwrap(), vec![3.0, 1.0, 4.0, 1.0, 5.0, 9.0]);
//! ```

use crate::error::{Error, Result};
use glam::Vec3;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

const MAGIC: &[u8; 6] = b"\x93NUMPY";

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

impl NpyData {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            NpyData::F32(v) => v.len(),
            NpyData::F64(v) => v.len(),
            NpyData::I32(v) => v.len(),
            NpyData::I64(v) => v.len(),
            NpyData::U8(v) => v.len(),
            NpyData::Bool(v) => v.len(),
        }
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// numpy's name of the element type (`float32`, `float64`, `int32`, `int64`, `uint8`, `bool`).
    pub fn dtype_name(&self) -> &'static str {
        match self {
            NpyData::F32(_) => "float32",
            NpyData::F64(_) => "float64",
            NpyData::I32(_) => "int32",
            NpyData::I64(_) => "int64",
            NpyData::U8(_) => "uint8",
            NpyData::Bool(_) => "bool",
        }
    }

    /// The little-endian descriptor written in the header (`<f4`, `|b1`, …).
    fn descr(&self) -> &'static str {
        match self {
            NpyData::F32(_) => "<f4",
            NpyData::F64(_) => "<f8",
            NpyData::I32(_) => "<i4",
            NpyData::I64(_) => "<i8",
            NpyData::U8(_) => "|u1",
            NpyData::Bool(_) => "|b1",
        }
    }
}

/// An n-dimensional array as numpy stores it.
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// The shape; the product of its entries is the number of values.
    pub shape: Vec<usize>,
    /// The values.
    pub data: NpyData,
}

macro_rules! constructor {
    ($name:ident, $t:ty, $variant:ident, $doc:literal) => {
        #[doc = $doc]
        pub fn $name(values: Vec<$t>, shape: &[usize]) -> Result<NpyArray> {
            NpyArray::new(shape.to_vec(), NpyData::$variant(values))
        }
    };
}

impl NpyArray {
    /// An array of `data` with `shape`; fails when the shape's product is not the number
    /// of values.
    pub fn new(shape: Vec<usize>, data: NpyData) -> Result<NpyArray> {
        let n = shape_product(&shape)
            .ok_or_else(|| Error::invalid_argument(format!("the shape {shape:?} is too large")))?;
        if n != data.len() {
            return Err(Error::invalid_argument(format!(
                "the shape {shape:?} holds {n} values but {} were given",
                data.len()
            )));
        }
        Ok(NpyArray { shape, data })
    }

    constructor!(from_f32, f32, F32, "An f32 array of `shape` (C order).");
    constructor!(from_f64, f64, F64, "An f64 array of `shape` (C order).");
    constructor!(from_i32, i32, I32, "An i32 array of `shape` (C order).");
    constructor!(from_i64, i64, I64, "An i64 array of `shape` (C order).");
    constructor!(from_u8, u8, U8, "A u8 array of `shape` (C order).");
    constructor!(from_bool, bool, Bool, "A bool array of `shape` (C order).");

    /// An `(n, 3)` f32 array of points.
    pub fn from_vec3s(points: &[Vec3]) -> NpyArray {
        let values = points.iter().flat_map(|p| p.to_array()).collect();
        NpyArray { shape: vec![points.len(), 3], data: NpyData::F32(values) }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// numpy's name of the element type.
    pub fn dtype_name(&self) -> &'static str {
        self.data.dtype_name()
    }

    /// Checks the shape against `expected`, where `None` accepts any length on that axis.
    /// `what` names the array in the error, e.g. `"cap face indices"`.
    pub fn check_shape(&self, expected: &[Option<usize>], what: &str) -> Result<()> {
        let ok = self.shape.len() == expected.len()
            && self.shape.iter().zip(expected).all(|(&s, e)| e.is_none_or(|e| e == s));
        if ok {
            return Ok(());
        }
        let want: Vec<String> = expected.iter().map(|e| e.map_or("N".into(), |e| e.to_string())).collect();
        Err(Error::invalid_data(format!(
            "{what}: expected an array of shape ({}), found shape {}",
            want.join(", "),
            shape_string(&self.shape)
        )))
    }

    /// The values as f64. Every dtype converts; int64 values beyond ±2⁵³ (which f64 cannot
    /// hold exactly) are an error.
    pub fn to_f64_vec(&self) -> Result<Vec<f64>> {
        Ok(match &self.data {
            NpyData::F32(v) => v.iter().map(|&x| x as f64).collect(),
            NpyData::F64(v) => v.clone(),
            NpyData::I32(v) => v.iter().map(|&x| x as f64).collect(),
            NpyData::I64(v) => {
                const LIMIT: i64 = 1 << 53;
                if let Some(i) = v.iter().position(|x| x.abs() > LIMIT) {
                    return Err(Error::invalid_data(format!(
                        "int64 value {} at index {i} cannot be represented exactly as a float",
                        v[i]
                    )));
                }
                v.iter().map(|&x| x as f64).collect()
            }
            NpyData::U8(v) => v.iter().map(|&x| x as f64).collect(),
            NpyData::Bool(v) => v.iter().map(|&x| x as u8 as f64).collect(),
        })
    }

    /// The values as f32: float arrays are cast (f64 rounds to the nearest f32), integer
    /// arrays convert when every value is exactly representable (|x| ≤ 2²⁴).
    pub fn to_f32_vec(&self) -> Result<Vec<f32>> {
        const LIMIT: i64 = 1 << 24;
        let check = |v: &mut dyn Iterator<Item = i64>| -> Result<()> {
            for (i, x) in v.enumerate() {
                if x.abs() > LIMIT {
                    return Err(Error::invalid_data(format!(
                        "{} value {x} at index {i} cannot be represented exactly as an f32",
                        self.dtype_name()
                    )));
                }
            }
            Ok(())
        };
        Ok(match &self.data {
            NpyData::F32(v) => v.clone(),
            NpyData::F64(v) => v.iter().map(|&x| x as f32).collect(),
            NpyData::I32(v) => {
                check(&mut v.iter().map(|&x| x as i64))?;
                v.iter().map(|&x| x as f32).collect()
            }
            NpyData::I64(v) => {
                check(&mut v.iter().copied())?;
                v.iter().map(|&x| x as f32).collect()
            }
            NpyData::U8(v) => v.iter().map(|&x| x as f32).collect(),
            NpyData::Bool(v) => v.iter().map(|&x| x as u8 as f32).collect(),
        })
    }

    /// The values as i64: integer and bool arrays only (a float array is an error, since
    /// indices and labels must not be silently rounded).
    pub fn to_i64_vec(&self) -> Result<Vec<i64>> {
        Ok(match &self.data {
            NpyData::I32(v) => v.iter().map(|&x| x as i64).collect(),
            NpyData::I64(v) => v.clone(),
            NpyData::U8(v) => v.iter().map(|&x| x as i64).collect(),
            NpyData::Bool(v) => v.iter().map(|&x| x as i64).collect(),
            NpyData::F32(_) | NpyData::F64(_) => {
                return Err(Error::invalid_data(format!(
                    "expected an integer array, found {}",
                    self.dtype_name()
                ))
                .with_fix("save the array with an integer dtype, e.g. arr.astype(np.int64)"))
            }
        })
    }

    /// The values as i32: integer arrays whose values fit.
    pub fn to_i32_vec(&self) -> Result<Vec<i32>> {
        let v = self.to_i64_vec()?;
        v.iter()
            .enumerate()
            .map(|(i, &x)| {
                i32::try_from(x).map_err(|_| {
                    Error::invalid_data(format!("value {x} at index {i} does not fit a 32-bit integer"))
                })
            })
            .collect()
    }

    /// A 1-D integer array of indices, each checked to be in `0..bound`; `what` names the
    /// indices in errors (e.g. `"face index"`).
    pub fn to_indices(&self, bound: usize, what: &str) -> Result<Vec<u32>> {
        self.check_shape(&[None], &format!("{what} array"))?;
        let v = self.to_i64_vec()?;
        v.iter()
            .enumerate()
            .map(|(i, &x)| {
                if x < 0 || x as u64 >= bound as u64 {
                    Err(Error::invalid_data(format!(
                        "{what} {x} at position {i} is out of range (expected 0 to {})",
                        bound as i64 - 1
                    )))
                } else {
                    Ok(x as u32)
                }
            })
            .collect()
    }

    /// A mask of `len` flags from either a 1-D bool (or 0/1 integer) array of length
    /// `len`, or a 1-D integer array of indices in `0..len` (as FIND's
    /// `templ_masked_faces.npy`).
    pub fn to_mask(&self, len: usize, what: &str) -> Result<Vec<bool>> {
        self.check_shape(&[None], &format!("{what} array"))?;
        match &self.data {
            NpyData::Bool(v) if v.len() == len => Ok(v.clone()),
            NpyData::Bool(v) => Err(Error::invalid_data(format!(
                "{what}: a bool mask of {} entries does not match the {len} elements",
                v.len()
            ))),
            _ => {
                let mut mask = vec![false; len];
                for i in self.to_indices(len, what)? {
                    mask[i as usize] = true;
                }
                Ok(mask)
            }
        }
    }

    /// An `(n, 3)` array (any numeric dtype convertible by [`NpyArray::to_f32_vec`]) as points.
    pub fn to_vec3s(&self) -> Result<Vec<Vec3>> {
        self.check_shape(&[None, Some(3)], "points")?;
        Ok(self.to_f32_vec()?.chunks_exact(3).map(Vec3::from_slice).collect())
    }
}

fn shape_product(shape: &[usize]) -> Option<usize> {
    shape.iter().try_fold(1usize, |a, &s| a.checked_mul(s))
}

fn shape_string(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// Reads an NPY file. Bytes past the array's data are an error: the header's shape is not
/// the file's, so the values are not what it says (numpy's `np.load` ignores them).
pub fn read_npy(path: &Path) -> Result<NpyArray> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(e).with_path(path))?;
    let mut r = BufReader::with_capacity(1 << 20, file);
    let a = read_npy_from(&mut r).map_err(|e| e.with_path(path))?;
    let extra = std::io::copy(&mut r, &mut std::io::sink()).map_err(|e| Error::io(e).with_path(path))?;
    if extra > 0 {
        return Err(Error::parse(format!(
            "{extra} bytes past the data of the shape {} the header declares",
            shape_string(&a.shape)
        ))
        .at("data")
        .with_path(path)
        .with_fix("write the array again (one array per file, its shape in the header)"));
    }
    Ok(a)
}

/// Reads a face mask for a mesh of `faces` faces from `path`: FIND's list of face indices
/// (any integer dtype, e.g. `templ_masked_faces.npy`) or a bool array of one entry a face.
pub fn read_face_mask(path: &Path, faces: usize) -> Result<Vec<bool>> {
    read_npy(path)?
        .to_mask(faces, "face mask")
        .map_err(|e| e.with_path(path).with_fix("give a face mask made for this mesh"))
}

/// Reads NPY from a stream. Exactly one array is consumed: anything after its values is
/// left in the stream.
pub fn read_npy_from(reader: &mut dyn Read) -> Result<NpyArray> {
    let header = read_header(reader).map_err(|e| e.at("header"))?;
    let count = shape_product(&header.shape).ok_or_else(|| {
        Error::parse(format!("the shape {} is too large", shape_string(&header.shape))).at("header")
    })?;
    let nbytes = count.checked_mul(header.kind.size()).ok_or_else(|| {
        Error::parse(format!("the shape {} is too large", shape_string(&header.shape))).at("header")
    })?;
    // Read no more than the file holds: the capacity grows with what arrives.
    let mut raw = Vec::with_capacity(nbytes.min(1 << 26));
    reader.take(nbytes as u64).read_to_end(&mut raw)?;
    if raw.len() < nbytes {
        return Err(Error::parse(format!(
            "the file ends early: the shape {} of {} needs {nbytes} bytes of data but only {} are there",
            shape_string(&header.shape),
            header.kind.name(),
            raw.len()
        ))
        .at("data")
        .with_fix("the file is truncated; write it again"));
    }
    let mut data = decode(&raw, header.kind, header.big_endian)?;
    if header.fortran_order && header.shape.len() > 1 {
        data = fortran_to_c(&data, &header.shape);
    }
    Ok(NpyArray { shape: header.shape, data })
}

/// Writes an NPY file (format version 1.0, little-endian, C order).
pub fn write_npy(path: &Path, array: &NpyArray) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|e| Error::io(e).with_path(path))?;
    let mut w = BufWriter::with_capacity(1 << 20, file);
    write_npy_to(&mut w, array).map_err(|e| e.with_path(path))?;
    w.flush().map_err(|e| Error::io(e).with_path(path))
}

/// Writes NPY to a stream.
pub fn write_npy_to(writer: &mut dyn Write, array: &NpyArray) -> Result<()> {
    let n = shape_product(&array.shape);
    if n != Some(array.data.len()) {
        return Err(Error::invalid_argument(format!(
            "the array's shape {} does not match its {} values",
            shape_string(&array.shape),
            array.data.len()
        )));
    }
    let dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}",
        array.data.descr(),
        shape_string(&array.shape)
    );
    // Pad with spaces and a final newline so that the data starts on a 64-byte boundary.
    let (version, prefix) = if dict.len() + 1 + 10 <= u16::MAX as usize { (1u8, 10) } else { (2u8, 12) };
    let total = (prefix + dict.len() + 1).div_ceil(64) * 64;
    let hlen = total - prefix;
    let mut head = Vec::with_capacity(total);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&[version, 0]);
    if version == 1 {
        head.extend_from_slice(&(hlen as u16).to_le_bytes());
    } else {
        head.extend_from_slice(&(hlen as u32).to_le_bytes());
    }
    head.extend_from_slice(dict.as_bytes());
    head.resize(total - 1, b' ');
    head.push(b'\n');
    writer.write_all(&head)?;
    match &array.data {
        NpyData::F32(v) => write_le(writer, v, |x| x.to_le_bytes())?,
        NpyData::F64(v) => write_le(writer, v, |x| x.to_le_bytes())?,
        NpyData::I32(v) => write_le(writer, v, |x| x.to_le_bytes())?,
        NpyData::I64(v) => write_le(writer, v, |x| x.to_le_bytes())?,
        NpyData::U8(v) => writer.write_all(v)?,
        NpyData::Bool(v) => write_le(writer, v, |x| [x as u8])?,
    }
    Ok(())
}

fn write_le<T: Copy, const N: usize>(
    w: &mut dyn Write,
    values: &[T],
    bytes: impl Fn(T) -> [u8; N],
) -> Result<()> {
    let mut buf = Vec::with_capacity(values.len().min(1 << 16) * N);
    for chunk in values.chunks(1 << 16) {
        buf.clear();
        for &x in chunk {
            buf.extend_from_slice(&bytes(x));
        }
        w.write_all(&buf)?;
    }
    Ok(())
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    F32,
    F64,
    I32,
    I64,
    U8,
    Bool,
}

impl Kind {
    fn size(self) -> usize {
        match self {
            Kind::F32 | Kind::I32 => 4,
            Kind::F64 | Kind::I64 => 8,
            Kind::U8 | Kind::Bool => 1,
        }
    }
    fn name(self) -> &'static str {
        match self {
            Kind::F32 => "float32",
            Kind::F64 => "float64",
            Kind::I32 => "int32",
            Kind::I64 => "int64",
            Kind::U8 => "uint8",
            Kind::Bool => "bool",
        }
    }
}

struct Header {
    kind: Kind,
    big_endian: bool,
    fortran_order: bool,
    shape: Vec<usize>,
}

fn read_header(r: &mut dyn Read) -> Result<Header> {
    let mut pre = [0u8; 8];
    read_exact(r, &mut pre, "the magic string and version")?;
    if &pre[..6] != MAGIC {
        return Err(Error::parse("not an NPY file (it does not start with \\x93NUMPY)")
            .with_fix("give a file written by numpy.save"));
    }
    let (major, minor) = (pre[6], pre[7]);
    let hlen = match major {
        1 => {
            let mut b = [0u8; 2];
            read_exact(r, &mut b, "the header length")?;
            u16::from_le_bytes(b) as usize
        }
        2 | 3 => {
            let mut b = [0u8; 4];
            read_exact(r, &mut b, "the header length")?;
            u32::from_le_bytes(b) as usize
        }
        _ => {
            return Err(Error::parse(format!(
                "NPY format version {major}.{minor} is not supported (1.0, 2.0 and 3.0 are)"
            )))
        }
    };
    if hlen > 1 << 24 {
        return Err(Error::parse(format!("the header length {hlen} is implausibly large (corrupt file?)")));
    }
    let mut text = vec![0u8; hlen];
    read_exact(r, &mut text, "the header")?;
    // Versions 1 and 2 are latin-1, 3 is UTF-8; the keys and values we need are ASCII.
    let text: String = if major == 3 {
        String::from_utf8(text).map_err(|_| Error::parse("the header is not valid UTF-8"))?
    } else {
        text.iter().map(|&b| b as char).collect()
    };
    parse_dict(&text)
}

fn read_exact(r: &mut dyn Read, buf: &mut [u8], what: &str) -> Result<()> {
    r.read_exact(buf).map_err(|e| {
        if e.kind() == std::io::ErrorKind::UnexpectedEof {
            Error::parse(format!("the file ends early, inside {what}"))
                .with_fix("the file is truncated or not an NPY file")
        } else {
            Error::io(e)
        }
    })
}

/// Parses numpy's header dict, e.g. `{'descr': '<f4', 'fortran_order': False, 'shape': (3, 2), }`.
fn parse_dict(text: &str) -> Result<Header> {
    let bad = |what: &str| Error::parse(format!("malformed header {what}: {}", text.trim_end()));
    let t = text.trim();
    let inner = t.strip_prefix('{').and_then(|t| t.strip_suffix('}')).ok_or_else(|| bad("dict"))?;
    let field = |key: &str| -> Result<&str> {
        let pat_a = format!("'{key}'");
        let pat_b = format!("\"{key}\"");
        let at =
            inner.find(&pat_a).or_else(|| inner.find(&pat_b)).ok_or_else(|| bad(&format!("(no '{key}')")))?;
        let rest = inner[at + pat_a.len()..].trim_start();
        let rest = rest.strip_prefix(':').ok_or_else(|| bad(&format!("('{key}' has no value)")))?;
        Ok(rest.trim_start())
    };
    // descr: a quoted string.
    let d = field("descr")?;
    let q = d.chars().next().filter(|c| *c == '\'' || *c == '"').ok_or_else(|| {
        Error::parse("the dtype is not a simple type (structured arrays are not supported)")
            .with_fix("save a plain numeric array")
    })?;
    let end = d[1..].find(q).ok_or_else(|| bad("(unterminated descr)"))?;
    let descr = &d[1..1 + end];
    let (order, code) = match descr.as_bytes().first() {
        Some(b'<' | b'>' | b'|' | b'=') => (descr.as_bytes()[0], &descr[1..]),
        _ => (b'=', descr),
    };
    let kind = match code {
        "f4" => Kind::F32,
        "f8" => Kind::F64,
        "i4" => Kind::I32,
        "i8" => Kind::I64,
        "u1" => Kind::U8,
        "b1" | "?" => Kind::Bool,
        _ => {
            return Err(Error::parse(format!(
                "the dtype '{descr}' is not supported (float32, float64, int32, int64, uint8 and bool are)"
            ))
            .with_fix("convert the array first, e.g. arr.astype(np.float32) or arr.astype(np.int64)"))
        }
    };
    let big_endian = order == b'>' || (order == b'=' && cfg!(target_endian = "big"));
    // fortran_order: True or False.
    let f = field("fortran_order")?;
    let fortran_order = if f.starts_with("True") {
        true
    } else if f.starts_with("False") {
        false
    } else {
        return Err(bad("(fortran_order is neither True nor False)"));
    };
    // shape: a tuple of integers.
    let s = field("shape")?;
    let s = s.strip_prefix('(').ok_or_else(|| bad("(shape is not a tuple)"))?;
    let close = s.find(')').ok_or_else(|| bad("(unterminated shape)"))?;
    let mut shape = Vec::new();
    for part in s[..close].split(',') {
        let part = part.trim().trim_end_matches('L');
        if part.is_empty() {
            continue;
        }
        shape.push(part.parse::<usize>().map_err(|_| bad(&format!("(shape entry '{part}')")))?);
    }
    Ok(Header { kind, big_endian, fortran_order, shape })
}

fn decode(raw: &[u8], kind: Kind, big: bool) -> Result<NpyData> {
    macro_rules! num {
        ($t:ty, $n:expr) => {
            raw.chunks_exact($n)
                .map(|c| {
                    let b: [u8; $n] = c.try_into().unwrap();
                    if big {
                        <$t>::from_be_bytes(b)
                    } else {
                        <$t>::from_le_bytes(b)
                    }
                })
                .collect()
        };
    }
    Ok(match kind {
        Kind::F32 => NpyData::F32(num!(f32, 4)),
        Kind::F64 => NpyData::F64(num!(f64, 8)),
        Kind::I32 => NpyData::I32(num!(i32, 4)),
        Kind::I64 => NpyData::I64(num!(i64, 8)),
        Kind::U8 => NpyData::U8(raw.to_vec()),
        Kind::Bool => {
            if let Some(i) = raw.iter().position(|&b| b > 1) {
                return Err(
                    Error::parse(format!("bool value {i} is the byte {}, not 0 or 1", raw[i])).at("data")
                );
            }
            NpyData::Bool(raw.iter().map(|&b| b == 1).collect())
        }
    })
}

/// Reorders Fortran-order (column-major) values of `shape` into C order.
fn fortran_to_c(data: &NpyData, shape: &[usize]) -> NpyData {
    fn permute<T: Copy>(v: &[T], shape: &[usize]) -> Vec<T> {
        let n = v.len();
        // Fortran strides: axis 0 fastest.
        let mut fstride = vec![1usize; shape.len()];
        for k in 1..shape.len() {
            fstride[k] = fstride[k - 1] * shape[k - 1];
        }
        let mut out = Vec::with_capacity(n);
        let mut idx = vec![0usize; shape.len()];
        for _ in 0..n {
            let off: usize = idx.iter().zip(&fstride).map(|(i, s)| i * s).sum();
            out.push(v[off]);
            // Advance the C-order index (last axis fastest).
            for k in (0..shape.len()).rev() {
                idx[k] += 1;
                if idx[k] < shape[k] {
                    break;
                }
                idx[k] = 0;
            }
        }
        out
    }
    match data {
        NpyData::F32(v) => NpyData::F32(permute(v, shape)),
        NpyData::F64(v) => NpyData::F64(permute(v, shape)),
        NpyData::I32(v) => NpyData::I32(permute(v, shape)),
        NpyData::I64(v) => NpyData::I64(permute(v, shape)),
        NpyData::U8(v) => NpyData::U8(permute(v, shape)),
        NpyData::Bool(v) => NpyData::Bool(permute(v, shape)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;

    fn bytes_of(a: &NpyArray) -> Vec<u8> {
        let mut b = Vec::new();
        write_npy_to(&mut b, a).unwrap();
        b
    }

    fn handmade(version: u8, dict: &str, data: &[u8]) -> Vec<u8> {
        let mut b = MAGIC.to_vec();
        b.extend_from_slice(&[version, 0]);
        if version == 1 {
            b.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        } else {
            b.extend_from_slice(&(dict.len() as u32).to_le_bytes());
        }
        b.extend_from_slice(dict.as_bytes());
        b.extend_from_slice(data);
        b
    }

    fn read(b: &[u8]) -> Result<NpyArray> {
        read_npy_from(&mut &b[..])
    }

    #[test]
    fn every_dtype_round_trips_with_an_aligned_header() {
        let arrays = [
            NpyArray::from_f32(vec![1.5, -2.0, f32::MAX, 1e-30, 0.0, 7.0], &[2, 3]).unwrap(),
            NpyArray::from_f64(vec![std::f64::consts::PI, -1e300], &[2]).unwrap(),
            NpyArray::from_i32(vec![i32::MIN, 0, i32::MAX], &[3, 1]).unwrap(),
            NpyArray::from_i64(vec![i64::MIN, -1, i64::MAX, 4], &[2, 2]).unwrap(),
            NpyArray::from_u8(vec![0, 255, 7], &[3]).unwrap(),
            NpyArray::from_bool(vec![true, false, true, true], &[4]).unwrap(),
            NpyArray::from_f32(vec![], &[0, 3]).unwrap(),
            NpyArray::from_f64(vec![2.5], &[]).unwrap(),
        ];
        for a in arrays {
            let b = bytes_of(&a);
            let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
            assert_eq!((10 + hlen) % 64, 0, "header of {} not aligned", a.dtype_name());
            assert_eq!(b[10 + hlen - 1], b'\n');
            assert_eq!(read(&b).unwrap(), a);
        }
    }

    #[test]
    fn versions_2_and_3_and_big_endian_read() {
        let data: Vec<u8> = [1.0f32, 2.0, 3.0].iter().flat_map(|x| x.to_be_bytes()).collect();
        let b = handmade(2, "{'descr': '>f4', 'fortran_order': False, 'shape': (3,), }\n", &data);
        assert_eq!(read(&b).unwrap(), NpyArray::from_f32(vec![1.0, 2.0, 3.0], &[3]).unwrap());
        let data: Vec<u8> = [-5i64, 6].iter().flat_map(|x| x.to_be_bytes()).collect();
        let b = handmade(3, "{\"descr\": \">i8\", \"fortran_order\": False, \"shape\": (2,)}\n", &data);
        assert_eq!(read(&b).unwrap().to_i64_vec().unwrap(), vec![-5, 6]);
    }

    #[test]
    fn fortran_order_is_transposed_into_c_order() {
        // The 2×3 array [[0,1,2],[3,4,5]] in column-major order is 0 3 1 4 2 5.
        let data: Vec<u8> = [0i32, 3, 1, 4, 2, 5].iter().flat_map(|x| x.to_le_bytes()).collect();
        let b = handmade(1, "{'descr': '<i4', 'fortran_order': True, 'shape': (2, 3), }\n", &data);
        let a = read(&b).unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.data, NpyData::I32(vec![0, 1, 2, 3, 4, 5]));
    }

    #[test]
    fn truncated_data_is_an_error_saying_how_much_is_missing() {
        let a = NpyArray::from_f64(vec![1.0; 10], &[10]).unwrap();
        let b = bytes_of(&a);
        let e = read(&b[..b.len() - 3]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Parse);
        assert_eq!(e.place(), Some("data"));
        assert!(e.message().contains("needs 80 bytes") && e.message().contains("77"), "{e}");
        // Cut inside the header.
        let e = read(&b[..20]).unwrap_err();
        assert_eq!(e.place(), Some("header"));
        assert!(e.message().contains("ends early"), "{e}");
    }

    #[test]
    fn bytes_past_the_data_are_an_error_in_a_file() {
        let dir = std::env::temp_dir().join(format!("find-npy-tail-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.npy");
        let a = NpyArray::from_f32(vec![1.0; 9], &[9]).unwrap();
        let mut b = bytes_of(&a);
        std::fs::write(&p, &b).unwrap();
        assert_eq!(read_npy(&p).unwrap().shape, vec![9]);
        b.extend_from_slice(&[0; 36]);
        std::fs::write(&p, &b).unwrap();
        let e = read_npy(&p).unwrap_err();
        assert!(e.message().contains("36 bytes past the data of the shape (9,)"), "{e}");
        assert!(e.to_string().contains("a.npy"), "{e}");
        // A stream keeps what follows the array for the next reader.
        let mut r = &b[..];
        assert_eq!(read_npy_from(&mut r).unwrap().shape, vec![9]);
        assert_eq!(r.len(), 36);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn garbage_and_unsupported_headers_are_errors() {
        let e = read(b"PK\x03\x04 this is a zip file, not npy").unwrap_err();
        assert!(e.message().contains("not an NPY file"), "{e}");
        let b = handmade(1, "{'descr': '<u2', 'fortran_order': False, 'shape': (1,), }\n", &[0, 0]);
        let e = read(&b).unwrap_err();
        assert!(e.message().contains("'<u2' is not supported"), "{e}");
        assert!(e.to_string().contains("fix: convert"), "{e}");
        let b = handmade(1, "{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (1,), }\n", &[0; 4]);
        assert!(read(&b).unwrap_err().message().contains("structured"));
        let b = handmade(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (1, x), }\n", &[0; 4]);
        assert!(read(&b).unwrap_err().message().contains("shape entry"));
        let b = handmade(4, "{}", &[]);
        assert!(read(&b).unwrap_err().message().contains("version 4.0"));
        // A shape whose size overflows must not allocate or panic.
        let b = handmade(
            1,
            "{'descr': '<f8', 'fortran_order': False, 'shape': (99999999999, 99999999999), }\n",
            &[],
        );
        assert!(read(&b).unwrap_err().message().contains("too large"));
        // A huge but representable shape on a tiny file: truncated, not an allocation failure.
        let b = handmade(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000,), }\n", &[0; 16]);
        assert!(read(&b).unwrap_err().message().contains("ends early"));
    }

    #[test]
    fn bool_bytes_other_than_0_and_1_are_rejected() {
        let b = handmade(1, "{'descr': '|b1', 'fortran_order': False, 'shape': (3,), }\n", &[0, 1, 2]);
        let e = read(&b).unwrap_err();
        assert!(e.message().contains("bool value 2"), "{e}");
    }

    #[test]
    fn conversions_check_dtype_shape_and_range() {
        let f = NpyArray::from_f32(vec![1.0, 2.0, 3.0], &[1, 3]).unwrap();
        let e = f.to_i64_vec().unwrap_err();
        assert!(e.message().contains("expected an integer array, found float32"), "{e}");
        assert_eq!(f.to_vec3s().unwrap(), vec![Vec3::new(1.0, 2.0, 3.0)]);
        assert!(f.to_indices(10, "face index").unwrap_err().message().contains("shape (1, 3)"));
        let i = NpyArray::from_i64(vec![0, 4, 2], &[3]).unwrap();
        assert_eq!(i.to_indices(5, "face index").unwrap(), vec![0, 4, 2]);
        let e = i.to_indices(4, "face index").unwrap_err();
        assert!(e.message().contains("face index 4 at position 1 is out of range"), "{e}");
        assert_eq!(i.to_mask(5, "cap").unwrap(), vec![true, false, true, false, true]);
        assert!(NpyArray::from_i64(vec![1 << 60], &[1]).unwrap().to_f64_vec().is_err());
        assert!(NpyArray::from_i64(vec![1 << 40], &[1]).unwrap().to_i32_vec().is_err());
        assert!(NpyArray::from_f32(vec![1.0; 5], &[2, 3]).is_err());
        let mut bad = NpyArray::from_u8(vec![1, 2], &[2]).unwrap();
        bad.shape = vec![3];
        assert!(write_npy_to(&mut Vec::new(), &bad).is_err());
    }
}
