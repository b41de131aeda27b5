//! Previews: one shaded view of a mesh framed on its own bounding box, and contact sheets of
//! many — how `find-synth --preview` and `find-train sample --contact-sheet` show meshes.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::{camera::Camera, png, raster};
use crate::error::{Error, Result};
use crate::mesh::{Mesh, CAP_ATTRIBUTE};

/// One `size`² RGB view (8-bit, row-major) of `mesh` from above its −Y side (the medial
/// side of a right foot, the lateral side of a left one), framed on its bounding box,
/// lit from the eye, shaded with its texture or vertex colours (white without either); the
/// `cap` faces are left out.
pub fn preview(mesh: &Mesh, size: u32) -> Result<(usize, usize, Vec<u8>)> {
    shaded_view(mesh, size, DVec3::new(0.35, -0.8, 0.55), DVec3::Z)
}

/// One `size`² view of `mesh` from direction `dir` (towards the eye from the bounding box
/// centre) with `up`, framed on its bounding box, lit from the eye, without the cap faces.
fn shaded_view(mesh: &Mesh, size: u32, dir: DVec3, up: DVec3) -> Result<(usize, usize, Vec<u8>)> {
    let (lo, hi) = mesh.bounds().ok_or_else(|| Error::invalid_data("an empty mesh has no preview"))?;
    let at = ((lo + hi) * 0.5).as_dvec3();
    let extent = (hi - lo).length() as f64;
    let eye = at + dir.normalize() * extent * 0.95;
    let cam = Camera::look_at(size, size, eye, at, up);
    let frags = raster::rasterize_mesh(mesh, &cam, Some(CAP_ATTRIBUTE))?;
    let light = raster::Light { direction: Some(eye - at), ..raster::Light::default() };
    let rgb = raster::shade_rgb(mesh, &cam, &frags, &light, Vec3::ONE)?;
    let px = rgb.iter().flat_map(|c| c.to_array()).map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8).collect();
    Ok((size as usize, size as usize, px))
}

/// Three `size`² views of one mesh side by side (width, height, RGB bytes): from above its
/// −Y side, from above its +Y side, and from straight above, framed on its bounding box and
/// shaded as [`preview`] — both sides of a foot and its outline, e.g. to check where
/// `find-measure` took its landmarks.
pub fn views_around(mesh: &Mesh, size: u32) -> Result<(usize, usize, Vec<u8>)> {
    let eyes = [
        (DVec3::new(0.35, -0.8, 0.55), DVec3::Z),
        (DVec3::new(0.35, 0.8, 0.55), DVec3::Z),
        (DVec3::Z, DVec3::X),
    ];
    let views: Vec<_> =
        eyes.par_iter().map(|&(dir, up)| shaded_view(mesh, size, dir, up)).collect::<Result<_>>()?;
    let (w, h) = (views.iter().map(|v| v.0).sum(), size as usize);
    let mut out = vec![0u8; w * h * 3];
    let mut x0 = 0;
    for (vw, vh, px) in &views {
        for y in 0..*vh {
            out[(y * w + x0) * 3..(y * w + x0 + vw) * 3].copy_from_slice(&px[y * vw * 3..(y + 1) * vw * 3]);
        }
        x0 += vw;
    }
    Ok((w, h, out))
}

/// [`preview`] of every mesh (in parallel), tiled into one contact sheet (width, height,
/// RGB bytes; [`png::write_png8`] writes it).
pub fn preview_sheet(meshes: &[Mesh], size: u32) -> Result<(usize, usize, Vec<u8>)> {
    let views: Vec<_> = meshes.par_iter().map(|m| preview(m, size)).collect::<Result<_>>()?;
    Ok(png::contact_sheet(&views))
}
