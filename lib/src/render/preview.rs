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
    let bounds = mesh.bounds().ok_or_else(|| Error::invalid_data("an empty mesh has no preview"))?;
    let (px, _) = shaded_view_in(mesh, size, dir, up, bounds, None)?;
    Ok((size as usize, size as usize, px))
}

/// The camera of a view from `dir` with `up` framed on `bounds`.
fn framing(size: u32, dir: DVec3, up: DVec3, (lo, hi): (Vec3, Vec3)) -> (Camera, DVec3) {
    let at = ((lo + hi) * 0.5).as_dvec3();
    let extent = (hi - lo).length() as f64;
    let eye = at + dir.normalize() * extent * 0.95;
    (Camera::look_at(size, size, eye, at, up), eye - at)
}

/// [`shaded_view`] framed on `bounds`, in flat `tint` instead of the mesh's colours when
/// given; also which pixels the mesh covers.
fn shaded_view_in(
    mesh: &Mesh,
    size: u32,
    dir: DVec3,
    up: DVec3,
    bounds: (Vec3, Vec3),
    tint: Option<Vec3>,
) -> Result<(Vec<u8>, Vec<bool>)> {
    let (cam, towards_eye) = framing(size, dir, up, bounds);
    let frags = raster::rasterize_mesh(mesh, &cam, Some(CAP_ATTRIBUTE))?;
    let light = raster::Light { direction: Some(towards_eye), ..raster::Light::default() };
    let rgb = match tint {
        Some(c) => {
            let mut flat = Mesh::new(mesh.positions.clone(), mesh.faces.clone());
            flat.face_attributes = mesh.face_attributes.clone();
            flat.colors = Some(vec![c; mesh.vertex_count()]);
            raster::shade_rgb(&flat, &cam, &frags, &light, Vec3::ONE)?
        }
        None => raster::shade_rgb(mesh, &cam, &frags, &light, Vec3::ONE)?,
    };
    let px = rgb.iter().flat_map(|c| c.to_array()).map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8).collect();
    Ok((px, frags.face.iter().map(|&f| f >= 0).collect()))
}

/// The three directions (with their up vectors) of [`views_around`].
const AROUND: [(DVec3, DVec3); 3] =
    [(DVec3::new(0.35, -0.8, 0.55), DVec3::Z), (DVec3::new(0.35, 0.8, 0.55), DVec3::Z), (DVec3::Z, DVec3::X)];

/// Views of `size` pixels side by side into one picture (width, height, RGB bytes).
fn side_by_side(views: &[Vec<u8>], size: usize) -> (usize, usize, Vec<u8>) {
    let (w, h) = (size * views.len(), size);
    let mut out = vec![0u8; w * h * 3];
    for (k, px) in views.iter().enumerate() {
        for y in 0..h {
            let at = (y * w + k * size) * 3;
            out[at..at + size * 3].copy_from_slice(&px[y * size * 3..(y + 1) * size * 3]);
        }
    }
    (w, h, out)
}

/// Three `size`² views of one mesh side by side (width, height, RGB bytes): from above its
/// −Y side, from above its +Y side, and from straight above, framed on its bounding box and
/// shaded as [`preview`] — both sides of a foot and its outline, e.g. to check where
/// `find-measure` took its landmarks.
pub fn views_around(mesh: &Mesh, size: u32) -> Result<(usize, usize, Vec<u8>)> {
    let views: Vec<Vec<u8>> = AROUND
        .par_iter()
        .map(|&(dir, up)| shaded_view(mesh, size, dir, up).map(|v| v.2))
        .collect::<Result<_>>()?;
    Ok(side_by_side(&views, size as usize))
}

/// [`views_around`] of two meshes at once, framed on both (the `cap` faces left out): each
/// rendered alone, shaded, `first` in grey and `second` in orange, then laid over each
/// other — half and half where both cover a pixel, one colour where only that mesh does.
/// How closely one lies on the other (a template registered to a scan): a close fit is
/// an even blend with thin fringes; a band of one colour shows where that surface sticks
/// out of the other's outline.
pub fn pair_views(first: &Mesh, second: &Mesh, size: u32) -> Result<(usize, usize, Vec<u8>)> {
    let (Some(a), Some(b)) = (first.bounds(), second.bounds()) else {
        return Err(Error::invalid_data("an empty mesh has no preview"));
    };
    let bounds = (a.0.min(b.0), a.1.max(b.1));
    let grey = Vec3::splat(0.8);
    let orange = Vec3::new(1.0, 0.55, 0.15);
    let views: Vec<Vec<u8>> = AROUND
        .par_iter()
        .map(|&(dir, up)| {
            let (pa, ca) = shaded_view_in(first, size, dir, up, bounds, Some(grey))?;
            let (pb, cb) = shaded_view_in(second, size, dir, up, bounds, Some(orange))?;
            let mut out = vec![0u8; pa.len()];
            for (i, (&ia, &ib)) in ca.iter().zip(&cb).enumerate() {
                for k in 0..3 {
                    let (x, y) = (pa[3 * i + k] as u16, pb[3 * i + k] as u16);
                    out[3 * i + k] = match (ia, ib) {
                        (true, true) => ((x + y) / 2) as u8,
                        (true, false) => x as u8,
                        (false, true) => y as u8,
                        (false, false) => 0,
                    };
                }
            }
            Ok(out)
        })
        .collect::<Result<_>>()?;
    Ok(side_by_side(&views, size as usize))
}

/// [`preview`] of every mesh (in parallel), tiled into one contact sheet (width, height,
/// RGB bytes; [`png::write_png8`] writes it), each view labelled with its entry of
/// `labels` (a scan ID, a file name).
pub fn preview_sheet(meshes: &[Mesh], labels: &[String], size: u32) -> Result<(usize, usize, Vec<u8>)> {
    let views: Vec<_> = meshes.par_iter().map(|m| preview(m, size)).collect::<Result<_>>()?;
    Ok(png::labelled_sheet(&views, labels))
}
