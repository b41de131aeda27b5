//! Loop and midpoint subdivision.

use super::Resampled;
use crate::error::Result;
use crate::mesh::Mesh;

/// Which subdivision rule to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubdivisionScheme {
    /// Loop's approximating scheme (smooths the surface).
    Loop,
    /// Midpoint (1-to-4) split; positions stay on the input surface.
    Midpoint,
}

/// Options of [`subdivide`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubdivideOptions {
    /// The rule. Default value: Loop.
    pub scheme: SubdivisionScheme,
    /// Number of 1-to-4 iterations. Default value: 1.
    pub iterations: usize,
    /// Instead of a fixed count, iterate until at least this many faces (0: use `iterations`).
    /// Default value: 0.
    pub min_faces: usize,
}

impl SubdivideOptions {
    /// The defaults.
    pub const DEFAULT: Self =
        SubdivideOptions { scheme: SubdivisionScheme::Loop, iterations: 1, min_faces: 0 };
}

impl Default for SubdivideOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Subdivides `mesh`.
pub fn subdivide(mesh: &Mesh, options: &SubdivideOptions) -> Result<Resampled> {
    let _ = (mesh, options);
    unimplemented!("subdivide")
}
