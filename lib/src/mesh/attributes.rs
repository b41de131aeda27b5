//! Named per-vertex and per-face attributes.

/// The values of an attribute, in one of the element types PLY and NPY both carry.
#[derive(Debug, Clone, PartialEq)]
pub enum AttributeValues {
    /// 32-bit floats (weights, probabilities, quality).
    F32(Vec<f32>),
    /// 32-bit signed integers (labels, ids; -1 for "none").
    I32(Vec<i32>),
    /// Bytes (masks stored as 0/1).
    U8(Vec<u8>),
}

/// A named attribute: `dim` values per element, stored element after element.
#[derive(Debug, Clone, PartialEq)]
pub struct Attribute {
    /// Values per element (1 for a scalar, 3 for a vector, C for C part probabilities).
    pub dim: usize,
    /// `dim × element count` values, element-major.
    pub values: AttributeValues,
}

impl AttributeValues {
    /// Number of stored values (elements × dim).
    pub fn len(&self) -> usize {
        match self {
            AttributeValues::F32(v) => v.len(),
            AttributeValues::I32(v) => v.len(),
            AttributeValues::U8(v) => v.len(),
        }
    }

    /// True when no values are stored.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Value `i` as an `f64`.
    pub fn get_f64(&self, i: usize) -> f64 {
        match self {
            AttributeValues::F32(v) => v[i] as f64,
            AttributeValues::I32(v) => v[i] as f64,
            AttributeValues::U8(v) => v[i] as f64,
        }
    }

    /// Non-zero values as `true`.
    pub fn as_mask(&self) -> Vec<bool> {
        match self {
            AttributeValues::F32(v) => v.iter().map(|&x| x != 0.0).collect(),
            AttributeValues::I32(v) => v.iter().map(|&x| x != 0).collect(),
            AttributeValues::U8(v) => v.iter().map(|&x| x != 0).collect(),
        }
    }

    /// True for the float variant, whose values may be interpolated; integer values are
    /// labels and are copied, never averaged.
    pub fn is_float(&self) -> bool {
        matches!(self, AttributeValues::F32(_))
    }

    /// The name of the element type (`f32`, `i32`, `u8`).
    pub fn type_name(&self) -> &'static str {
        match self {
            AttributeValues::F32(_) => "f32",
            AttributeValues::I32(_) => "i32",
            AttributeValues::U8(_) => "u8",
        }
    }
}

impl Attribute {
    /// A one-value-per-element attribute.
    pub fn scalar(values: AttributeValues) -> Self {
        Attribute { dim: 1, values }
    }

    /// Number of elements (values / dim).
    pub fn element_count(&self) -> usize {
        self.values.len() / self.dim.max(1)
    }

    /// The attribute restricted to the elements whose flag in `keep` is true.
    pub fn select(&self, keep: &[bool]) -> Attribute {
        let d = self.dim;
        fn pick<T: Copy>(v: &[T], keep: &[bool], d: usize) -> Vec<T> {
            keep.iter()
                .enumerate()
                .filter(|(_, &k)| k)
                .flat_map(|(i, _)| v[i * d..(i + 1) * d].iter().copied())
                .collect()
        }
        let values = match &self.values {
            AttributeValues::F32(v) => AttributeValues::F32(pick(v, keep, d)),
            AttributeValues::I32(v) => AttributeValues::I32(pick(v, keep, d)),
            AttributeValues::U8(v) => AttributeValues::U8(pick(v, keep, d)),
        };
        Attribute { dim: d, values }
    }

    /// A new attribute whose element `i` is a copy of element `source[i]` of this one.
    pub fn gather(&self, source: &[u32]) -> Attribute {
        let d = self.dim;
        fn take<T: Copy>(v: &[T], src: &[u32], d: usize) -> Vec<T> {
            src.iter().flat_map(|&s| v[s as usize * d..(s as usize + 1) * d].iter().copied()).collect()
        }
        let values = match &self.values {
            AttributeValues::F32(v) => AttributeValues::F32(take(v, source, d)),
            AttributeValues::I32(v) => AttributeValues::I32(take(v, source, d)),
            AttributeValues::U8(v) => AttributeValues::U8(take(v, source, d)),
        };
        Attribute { dim: d, values }
    }

    /// A new attribute whose element `i` blends elements of this one: floats are the
    /// weighted sum over `sources[i]`, integers and bytes copy the source with the
    /// largest weight (labels are never averaged).
    pub fn blend(&self, sources: &[[(u32, f32); 3]]) -> Attribute {
        match &self.values {
            AttributeValues::F32(v) => {
                let d = self.dim;
                let mut out = Vec::with_capacity(sources.len() * d);
                for s in sources {
                    for k in 0..d {
                        out.push(s.iter().map(|&(j, w)| w * v[j as usize * d + k]).sum());
                    }
                }
                Attribute { dim: d, values: AttributeValues::F32(out) }
            }
            _ => {
                let nearest: Vec<u32> = sources
                    .iter()
                    .map(|s| s.iter().fold(s[0], |b, &x| if x.1 > b.1 { x } else { b }).0)
                    .collect();
                self.gather(&nearest)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blend_interpolates_floats_and_copies_labels() {
        let f = Attribute { dim: 2, values: AttributeValues::F32(vec![0.0, 10.0, 1.0, 20.0, 2.0, 30.0]) };
        let b = f.blend(&[[(0, 0.5), (1, 0.5), (2, 0.0)]]);
        assert_eq!(b.values, AttributeValues::F32(vec![0.5, 15.0]));
        let l = Attribute::scalar(AttributeValues::I32(vec![4, 7, 9]));
        let b = l.blend(&[[(0, 0.2), (1, 0.3), (2, 0.5)], [(0, 0.6), (1, 0.3), (2, 0.1)]]);
        assert_eq!(b.values, AttributeValues::I32(vec![9, 4]));
    }

    #[test]
    fn select_and_gather_respect_dim() {
        let a = Attribute { dim: 2, values: AttributeValues::U8(vec![1, 2, 3, 4, 5, 6]) };
        assert_eq!(a.select(&[true, false, true]).values, AttributeValues::U8(vec![1, 2, 5, 6]));
        assert_eq!(a.gather(&[2, 2, 0]).values, AttributeValues::U8(vec![5, 6, 5, 6, 1, 2]));
        assert_eq!(a.element_count(), 3);
    }
}
