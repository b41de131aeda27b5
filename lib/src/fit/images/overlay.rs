//! Pictures of a fit against its target: the silhouette on the mask, the part labels
//! side by side.

use super::target::*;
use crate::error::Result;
use crate::mesh::{Mesh, CAP_ATTRIBUTE};
use crate::render::raster::rasterize;
use crate::render::Camera;

/// Per view, the target's part labels beside the fitted mesh's (hard-rendered, each pixel
/// the arg-max of its interpolated vertex logits), in the parts' colours: `(2W, H, RGB)`.
pub fn part_overlay(
    mesh: &Mesh,
    cameras: &[Camera],
    labels: &[Vec<u8>],
    vertex_logits: &[f64],
) -> Result<Vec<(usize, usize, Vec<u8>)>> {
    let c = crate::parts::CLASSES;
    let logits: Vec<f32> = vertex_logits.iter().map(|&v| v as f32).collect();
    let skip = mesh.face_mask(CAP_ATTRIBUTE);
    cameras
        .iter()
        .zip(labels)
        .map(|(cam, lab)| {
            let f = rasterize(&mesh.positions, &mesh.faces, cam, skip.as_deref())?;
            let z = crate::render::raster::interpolate(&f, &mesh.faces, &logits, c);
            let (w, h) = (f.width, f.height);
            let mut px = vec![0u8; 2 * w * h * 3];
            for y in 0..h {
                for x in 0..w {
                    let k = y * w + x;
                    let fitted = if f.face[k] < 0 {
                        0
                    } else {
                        1 + crate::parts::lift::argmax(&z[k * c + 1..(k + 1) * c]).unwrap_or(0)
                    };
                    let o = (y * 2 * w + x) * 3;
                    px[o..o + 3].copy_from_slice(&crate::parts::part_colour(lab[k] as usize));
                    px[o + w * 3..o + w * 3 + 3].copy_from_slice(&crate::parts::part_colour(fitted));
                }
            }
            Ok((2 * w, h, px))
        })
        .collect()
}

/// The overlay of a fitted silhouette on its mask, RGB: both white, mask only red (the
/// fit misses it), fit only blue (the fit spills over), neither black.
pub fn overlay(mask: &Mask, silhouette: &[f32]) -> Vec<u8> {
    let mut px = Vec::with_capacity(mask.values.len() * 3);
    for (m, s) in mask.values.iter().zip(silhouette) {
        px.extend_from_slice(match (*m > 0.5, *s > 0.5) {
            (true, true) => &[230, 230, 230],
            (true, false) => &[220, 40, 40],
            (false, true) => &[40, 90, 230],
            (false, false) => &[0, 0, 0],
        });
    }
    px
}
