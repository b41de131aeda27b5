//! Parts learned without labels (paper §3.3 "Learning part segmentation";
//! `../shared/reference/render-parts.md` §4): renders of random feet from a model → a small
//! convolutional feature network trained on them without labels ([`net`]) → k-means of
//! foreground pixel features into [`PARTS`] clusters ([`kmeans`]) → a linear head from
//! features to clusters → the image labels lifted onto the template as per-vertex logits
//! ([`lift`]), which `find-fit --parts` renders through the soft blend and compares with the
//! labels of the target images (cross-entropy × soft mask, FIND's part loss).
//!
//! Class 0 is the background (from the mask, as FIND takes it from the white background);
//! classes 1…20 are the clusters. The parts folder holds `parts.json` ([`PartsInfo`]),
//! `network.safetensors` (network, projection and head) and `vertex_logits.npy` (V×21 f32,
//! template vertex order, channel 0 zero as FIND forces it inside the silhouette).

pub mod build;
pub mod kmeans;
pub mod lift;
pub mod model;
pub mod net;
pub mod refine;
pub mod renders;
pub mod resample;

use crate::error::{Error, Result};

pub use build::{build, logits_of, pictures, train_network, PartsOptions, Stage};
pub use model::{
    input_tensor, legacy_layout, part_colour, topology_hash, Measures, NamedPicture, PartsInfo, PartsModel,
    WRITER,
};
pub use resample::{footprints, resample, resample_adjoint, resample_with};

/// Foreground parts (FIND: 20 k-means clusters).
pub const PARTS: usize = 20;
/// Classes: background + parts.
pub const CLASSES: usize = PARTS + 1;
/// The largest picture side a parts network works at (a 1024² picture's labels and
/// features fit in memory; `"size": 1e9` in a tampered parts.json had overflowed).
pub const MAX_SIZE: usize = 1024;
/// The widest parts network (its weights are `O(width²)`).
pub const MAX_WIDTH: usize = 512;

/// Checks a picture side and network width: the side a multiple of 8 from 16 to
/// [`MAX_SIZE`], the width even from 2 to [`MAX_WIDTH`] (an invalid-argument error naming
/// what is wrong).
pub fn check_size_width(size: usize, width: usize) -> Result<()> {
    if !(16..=MAX_SIZE).contains(&size) || !size.is_multiple_of(8) {
        return Err(Error::invalid_argument(format!(
            "the picture side must be a multiple of 8 from 16 to {MAX_SIZE}, not {size}"
        )));
    }
    if !(2..=MAX_WIDTH).contains(&width) || !width.is_multiple_of(2) {
        return Err(Error::invalid_argument(format!(
            "the network width must be even, from 2 to {MAX_WIDTH}, not {width}"
        )));
    }
    Ok(())
}
#[cfg(test)]
mod tests;
