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

/// The colours of [`overlay`]: both, mask only (the fit misses it), fit only (the fit
/// spills over), neither.
pub const BOTH: [u8; 3] = [230, 230, 230];
/// Mask only: the fit misses it.
pub const MISSED: [u8; 3] = [220, 40, 40];
/// Fit only: the fit spills over.
pub const SPILLED: [u8; 3] = [40, 90, 230];

/// The overlay of a fitted silhouette on its mask, RGB: both [`BOTH`] (near white), mask
/// only [`MISSED`] (red), fit only [`SPILLED`] (blue), neither black.
pub fn overlay(mask: &Mask, silhouette: &[f32]) -> Vec<u8> {
    let mut px = Vec::with_capacity(mask.values.len() * 3);
    for (m, s) in mask.values.iter().zip(silhouette) {
        px.extend_from_slice(match (*m > 0.5, *s > 0.5) {
            (true, true) => &BOTH,
            (true, false) => &MISSED,
            (false, true) => &SPILLED,
            (false, false) => &[0, 0, 0],
        });
    }
    px
}

/// The smallest tile side of [`overlay_sheet`], pixels: smaller views are enlarged by a
/// whole factor (each pixel a block) to at least this.
pub const SHEET_TILE: usize = 256;
/// The gap between tiles and around the sheet, pixels.
pub const SHEET_GAP: usize = 8;

/// The picture of an image fit a person reads (`overlay.png`): a title with the mean IoU,
/// a legend of the colours, then one row per view — the target mask, the fitted
/// silhouette and their [`overlay`] (what the fit misses red, where it spills over blue),
/// each enlarged to at least [`SHEET_TILE`] pixels so that a one-pixel fringe shows —
/// with the view's IoU and its missed and spilled pixel counts under the row. RGB,
/// `(width, height, pixels)`.
pub fn overlay_sheet(masks: &[Mask], silhouettes: &[Vec<f32>], ious: &[f64]) -> (usize, usize, Vec<u8>) {
    use crate::render::text::{draw_label, label_size};
    let (ink, paper) = ([0u8, 0, 0], [255u8, 255, 255]);
    let side = masks.iter().map(|m| m.width.max(m.height)).max().unwrap_or(1).max(1);
    let f = SHEET_TILE.div_ceil(side).max(1);
    let tile = side * f;
    let (big, small) = (2, 1);
    let line = |scale: usize| label_size("x", scale).1;
    let width = 3 * tile + 4 * SHEET_GAP;
    let header = SHEET_GAP + line(big) + SHEET_GAP + line(small) + SHEET_GAP + line(big);
    let row = tile + line(big) + line(small) + SHEET_GAP;
    let height = header + masks.len() * row + SHEET_GAP;
    let mut px = vec![255u8; width * height * 3];
    let mean = if ious.is_empty() { 0.0 } else { ious.iter().sum::<f64>() / ious.len() as f64 };
    let title = format!("fit over {} masks: mean IoU {mean:.3}", masks.len());
    draw_label(&mut px, width, height, SHEET_GAP, SHEET_GAP, &title, big, ink, paper);
    // The legend: a swatch of each colour, then what it means.
    let mut x = SHEET_GAP;
    let y = SHEET_GAP + line(big) + SHEET_GAP;
    for (colour, text) in
        [(BOTH, "both"), (MISSED, "mask only: the fit misses it"), (SPILLED, "fit only: it spills over")]
    {
        let s = line(small);
        let border = if colour == BOTH { [120, 120, 120] } else { colour };
        for yy in y..y + s {
            for xx in x..x + s {
                let edge = yy == y || yy == y + s - 1 || xx == x || xx == x + s - 1;
                px[(yy * width + xx) * 3..][..3].copy_from_slice(&if edge { border } else { colour });
            }
        }
        draw_label(&mut px, width, height, x + s + 2, y, text, small, ink, paper);
        x += s + 2 + label_size(text, small).0 + 2 * SHEET_GAP;
    }
    let y = y + line(small) + SHEET_GAP;
    for (c, text) in ["target", "fit", "difference"].iter().enumerate() {
        draw_label(&mut px, width, height, SHEET_GAP + c * (tile + SHEET_GAP), y, text, big, ink, paper);
    }
    for (k, (mask, sil)) in masks.iter().zip(silhouettes).enumerate() {
        let y0 = header + k * row;
        let on = |v: bool| if v { BOTH } else { [0, 0, 0] };
        let target: Vec<[u8; 3]> = mask.values.iter().map(|&m| on(m > 0.5)).collect();
        let fit: Vec<[u8; 3]> = sil.iter().map(|&s| on(s > 0.5)).collect();
        let diff: Vec<[u8; 3]> = overlay(mask, sil).chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        for (c, image) in [target, fit, diff].iter().enumerate() {
            let x0 = SHEET_GAP + c * (tile + SHEET_GAP);
            for y in 0..mask.height * f {
                for x in 0..mask.width * f {
                    let v = image[(y / f) * mask.width + x / f];
                    px[((y0 + y) * width + x0 + x) * 3..][..3].copy_from_slice(&v);
                }
            }
        }
        let (missed, spilled) = mask.values.iter().zip(sil).fold((0, 0), |(m, s), (&a, &b)| {
            (m + (a > 0.5 && b <= 0.5) as usize, s + (a <= 0.5 && b > 0.5) as usize)
        });
        let iou = ious.get(k).copied().unwrap_or(f64::NAN);
        let caption = format!("view {k}: IoU {iou:.3}");
        draw_label(&mut px, width, height, SHEET_GAP, y0 + tile, &caption, big, ink, paper);
        let counts =
            format!("{missed} pixels missed (red), {spilled} spilled over (blue), of {}", mask.values.len());
        draw_label(&mut px, width, height, SHEET_GAP, y0 + tile + line(big), &counts, small, ink, paper);
    }
    (width, height, px)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(px: &[u8], c: [u8; 3]) -> usize {
        px.chunks(3).filter(|p| *p == c).count()
    }

    /// A 64² square mask and a fit shifted by 3 pixels: the sheet shows each missed and
    /// spilled pixel as a 4×4 block (64 px enlarged to 256), its size follows the layout,
    /// and a perfect fit shows no red or blue but the legend's.
    #[test]
    fn the_overlay_sheet_shows_every_missed_and_spilled_pixel_enlarged() {
        let n = 64;
        let square = |shift: usize| -> Vec<f64> {
            (0..n * n)
                .map(|i| {
                    ((20 + shift..40 + shift).contains(&(i % n)) && (20..40).contains(&(i / n))) as u8 as f64
                })
                .collect()
        };
        let mask = Mask { width: n, height: n, values: square(0) };
        let fit: Vec<f32> = square(3).iter().map(|&v| v as f32).collect();
        let exact: Vec<f32> = mask.values.iter().map(|&v| v as f32).collect();
        let (w, h, px) = overlay_sheet(std::slice::from_ref(&mask), &[fit], &[0.7]);
        let (_, _, clean) = overlay_sheet(std::slice::from_ref(&mask), &[exact], &[1.0]);
        assert_eq!(w, 3 * 256 + 4 * SHEET_GAP);
        assert_eq!(px.len(), w * h * 3);
        // 3 columns of 20 rows missed on the left, 3 spilled on the right.
        assert_eq!(count(&px, MISSED) - count(&clean, MISSED), 60 * 16);
        assert_eq!(count(&px, SPILLED) - count(&clean, SPILLED), 60 * 16);
        assert!(count(&clean, MISSED) > 0, "the legend has a red swatch");
    }
}
