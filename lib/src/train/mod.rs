//! Training the FIND model (paper §3.4–3.5): the dataset, the three stages, checkpoints.
//!
//! - [`dataset`]: a Foot3D-layout folder (annotation JSON, OBJ + MTL + PNG per scan), the
//!   pose label vectors, selections (held-out feet, T-pose only) and the code index of
//!   each level of supervision.
//! - [`adam`]: Adam over candle variables with its moments in the open, for checkpoints.

pub mod adam;
pub mod dataset;

pub use adam::{Adam, AdamConfig};
pub use dataset::{Annotations, CodeIndex, Entry, Footedness, Scan, Selection, Supervision};
