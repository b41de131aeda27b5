//! The payload's scalars as a stream: binary (either endianness) and ascii sources behind
//! one trait, with the scalar types of the header.

use crate::error::{Error, Result};
use ply_rs_bw::ply::{PropertyType, ScalarType};

#[derive(Clone, Copy, PartialEq, Debug)]
pub(super) enum Ty {
    Char,
    UChar,
    Short,
    UShort,
    Int,
    UInt,
    Float,
    Double,
}

/// A property's type: a scalar or a list (count type, item type).
#[derive(Clone, Copy, PartialEq, Debug)]
pub(super) enum PType {
    Scalar(Ty),
    List(Ty, Ty),
}

pub(super) fn ty(t: &ScalarType) -> Ty {
    match t {
        ScalarType::Char => Ty::Char,
        ScalarType::UChar => Ty::UChar,
        ScalarType::Short => Ty::Short,
        ScalarType::UShort => Ty::UShort,
        ScalarType::Int => Ty::Int,
        ScalarType::UInt => Ty::UInt,
        ScalarType::Float => Ty::Float,
        ScalarType::Double => Ty::Double,
    }
}

pub(super) fn ptype(p: &PropertyType) -> PType {
    match p {
        PropertyType::Scalar(t) => PType::Scalar(ty(t)),
        PropertyType::List(c, t) => PType::List(ty(c), ty(t)),
    }
}

/// Where one scalar of the payload comes from: binary bytes or ascii tokens.
pub(super) trait Source {
    fn f32(&mut self, t: Ty) -> Result<f32>;
    fn i64(&mut self, t: Ty) -> Result<i64>;
    fn skip(&mut self, t: Ty) -> Result<()>;
    /// The place of element `i` of `element` for error messages.
    fn place(&self, element: &str, i: usize) -> String;
    /// For binary payloads: the unread bytes and whether they are big-endian.
    fn binary_rest(&self) -> Option<(&[u8], bool)> {
        None
    }
    /// Skips `n` bytes of a binary payload (after [`Source::binary_rest`] decoded them).
    fn advance(&mut self, _n: usize) {}
    /// After a record: the values left on its line (ASCII; binary records have no lines).
    fn end_record(&mut self) -> usize {
        0
    }
}

pub(super) fn size_of(t: Ty) -> usize {
    match t {
        Ty::Char | Ty::UChar => 1,
        Ty::Short | Ty::UShort => 2,
        Ty::Int | Ty::UInt | Ty::Float => 4,
        Ty::Double => 8,
    }
}

pub(super) fn is_float(t: Ty) -> bool {
    matches!(t, Ty::Float | Ty::Double)
}

pub(super) struct Binary<'a, const BE: bool> {
    pub(super) data: &'a [u8],
    pub(super) pos: usize,
}

impl<const BE: bool> Binary<'_, BE> {
    #[inline(always)]
    fn take<const N: usize>(&mut self) -> Result<[u8; N]> {
        match self.data.get(self.pos..self.pos + N) {
            Some(b) => {
                self.pos += N;
                Ok(b.try_into().unwrap())
            }
            None => Err(truncated()),
        }
    }
}

pub(super) fn truncated() -> Error {
    Error::parse("the file ends early: the payload is shorter than the header says")
        .with_fix("the file is truncated; export it again")
}

macro_rules! bin_read {
    ($self:ident, $t:ident, $conv:ty) => {
        match $t {
            Ty::Char => i8::from_ne_bytes($self.take::<1>()?) as $conv,
            Ty::UChar => $self.take::<1>()?[0] as $conv,
            Ty::Short => {
                let b = $self.take::<2>()?;
                (if BE { i16::from_be_bytes(b) } else { i16::from_le_bytes(b) }) as $conv
            }
            Ty::UShort => {
                let b = $self.take::<2>()?;
                (if BE { u16::from_be_bytes(b) } else { u16::from_le_bytes(b) }) as $conv
            }
            Ty::Int => {
                let b = $self.take::<4>()?;
                (if BE { i32::from_be_bytes(b) } else { i32::from_le_bytes(b) }) as $conv
            }
            Ty::UInt => {
                let b = $self.take::<4>()?;
                (if BE { u32::from_be_bytes(b) } else { u32::from_le_bytes(b) }) as $conv
            }
            Ty::Float => {
                let b = $self.take::<4>()?;
                (if BE { f32::from_be_bytes(b) } else { f32::from_le_bytes(b) }) as $conv
            }
            Ty::Double => {
                let b = $self.take::<8>()?;
                (if BE { f64::from_be_bytes(b) } else { f64::from_le_bytes(b) }) as $conv
            }
        }
    };
}

impl<const BE: bool> Source for Binary<'_, BE> {
    #[inline(always)]
    fn f32(&mut self, t: Ty) -> Result<f32> {
        Ok(bin_read!(self, t, f32))
    }
    #[inline(always)]
    fn i64(&mut self, t: Ty) -> Result<i64> {
        if is_float(t) {
            return Err(Error::parse("expected an integer property, the header declares a float one"));
        }
        Ok(bin_read!(self, t, i64))
    }
    #[inline(always)]
    fn skip(&mut self, t: Ty) -> Result<()> {
        let n = size_of(t);
        if self.pos + n > self.data.len() {
            return Err(truncated());
        }
        self.pos += n;
        Ok(())
    }
    fn place(&self, element: &str, i: usize) -> String {
        format!("{element} {i}")
    }
    fn binary_rest(&self) -> Option<(&[u8], bool)> {
        Some((&self.data[self.pos..], BE))
    }
    fn advance(&mut self, n: usize) {
        self.pos += n;
    }
}

pub(super) struct Ascii<'a> {
    pub(super) data: &'a [u8],
    pub(super) pos: usize,
    /// The line of the token read last (1-based).
    pub(super) line: usize,
}

impl Ascii<'_> {
    pub(super) fn token(&mut self) -> Result<&str> {
        let d = self.data;
        let mut p = self.pos;
        while p < d.len() && d[p].is_ascii_whitespace() {
            if d[p] == b'\n' {
                self.line += 1;
            }
            p += 1;
        }
        let start = p;
        while p < d.len() && !d[p].is_ascii_whitespace() {
            p += 1;
        }
        self.pos = p;
        if start == p {
            return Err(truncated());
        }
        std::str::from_utf8(&d[start..p]).map_err(|_| Error::parse("expected a number, found binary data"))
    }
}

impl Source for Ascii<'_> {
    fn f32(&mut self, t: Ty) -> Result<f32> {
        let tok = self.token()?;
        let v =
            if t == Ty::Float { tok.parse::<f32>().ok() } else { tok.parse::<f64>().ok().map(|x| x as f32) };
        v.ok_or_else(|| Error::parse(format!("expected a number, found '{tok}'")))
    }
    fn i64(&mut self, t: Ty) -> Result<i64> {
        if is_float(t) {
            return Err(Error::parse("expected an integer property, the header declares a float one"));
        }
        let tok = self.token()?;
        tok.parse::<i64>().map_err(|_| Error::parse(format!("expected an integer, found '{tok}'")))
    }
    fn skip(&mut self, _: Ty) -> Result<()> {
        self.token().map(|_| ())
    }
    fn place(&self, element: &str, i: usize) -> String {
        format!("line {} ({element} {i})", self.line.max(1))
    }
    fn end_record(&mut self) -> usize {
        // The values after the last one the header lists, up to the end of the line.
        let d = self.data;
        let mut p = self.pos;
        let mut extra = 0;
        loop {
            while p < d.len() && d[p] != b'\n' && d[p].is_ascii_whitespace() {
                p += 1;
            }
            if p >= d.len() || d[p] == b'\n' {
                break;
            }
            extra += 1;
            while p < d.len() && !d[p].is_ascii_whitespace() {
                p += 1;
            }
        }
        if extra > 0 {
            self.pos = p;
        }
        extra
    }
}
