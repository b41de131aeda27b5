//! `find-eval --errors-png`: the prediction coloured by its error ([`super::errors_mesh`])
//! seen from both sides and above, with a colour bar in millimetres and the error's mean
//! and largest values, for a person to see where a fit is wrong.

use super::error_colour;
use crate::error::Result;
use crate::mesh::Mesh;
use crate::render::text::{draw_label, label_size, with_header, Header};

/// The colour bar's length and thickness, pixels.
const BAR: (usize, usize) = (320, 16);

/// The picture of `errors` (a mesh from [`super::errors_mesh`]: coloured, with its
/// `error_mm` vertex attribute) on a scale saturating at `max_mm`: three `size`² views
/// under a title (`title`), the colour bar from 0 to `max_mm` with its ticks, and the
/// errors' mean and largest value over the vertices. RGB, `(width, height, pixels)`.
pub fn errors_picture(errors: &Mesh, max_mm: f64, title: &str, size: u32) -> Result<(usize, usize, Vec<u8>)> {
    let (vw, vh, views) = crate::render::preview::views_around(errors, size)?;
    // The bar over the views: the gradient, then its ticks under it.
    let ticks = [0.0, 0.5 * max_mm, max_mm];
    let tick_h = label_size("0", 1).1;
    let strip = BAR.1 + tick_h + 8;
    let (w, h) = (vw, strip + vh);
    let mut px = vec![255u8; w * h * 3];
    let x0 = 8;
    for x in 0..BAR.0 {
        let mm = max_mm * x as f64 / (BAR.0 - 1) as f64;
        let c = error_colour(mm, max_mm).to_array().map(|v| (v * 255.0).round() as u8);
        for y in 0..BAR.1 {
            px[(y * w + x0 + x) * 3..][..3].copy_from_slice(&c);
        }
    }
    for (k, t) in ticks.iter().enumerate() {
        let text = if k + 1 == ticks.len() { format!("{t:.1} mm and more") } else { format!("{t:.1}") };
        let x = x0 + (t / max_mm * (BAR.0 - 1) as f64) as usize;
        let x = if k == 0 { x } else { x.saturating_sub(label_size(&text, 1).0 / 2).min(w - 1) };
        draw_label(&mut px, w, h, x, BAR.1 + 2, &text, 1, [0, 0, 0], [255, 255, 255]);
    }
    px[strip * w * 3..].copy_from_slice(&views);
    let values: Vec<f64> = match errors.vertex_attributes.get("error_mm").map(|a| &a.values) {
        Some(crate::mesh::AttributeValues::F32(v)) => v.iter().map(|&x| x as f64).collect(),
        _ => Vec::new(),
    };
    let mean = values.iter().sum::<f64>() / values.len().max(1) as f64;
    let largest = values.iter().copied().fold(0.0, f64::max);
    let within = values.iter().filter(|&&v| v <= max_mm).count();
    let header = Header {
        title: format!("{title}: distance to the truth"),
        legend: Vec::new(),
        notes: vec![format!(
            "per vertex: mean {mean:.2} mm, largest {largest:.2} mm, {:.1} % within {max_mm:.1} mm (--errors-max)",
            100.0 * within as f64 / values.len().max(1) as f64
        )],
        captions: vec!["from -Y", "from +Y", "from above"],
    };
    Ok(with_header((w, h, &px), &header))
}
