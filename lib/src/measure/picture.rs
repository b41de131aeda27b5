//! What `find-measure` draws: the landmarks mesh (`--landmarks-ply`: the foot with its
//! landmarks as red markers, its girth tapes as blue tubes and its length as a yellow
//! ruler on the floor beside it) and the picture a person reads (`--picture`: that mesh
//! from the medial side, the lateral side and above, in the foot's own frame, under a title,
//! a legend and the key measurements).

use glam::DVec3;

use super::Report;
use crate::error::Result;
use crate::mesh::Mesh;

/// The landmarks' colour (red).
pub const LANDMARK: [f32; 3] = [0.9, 0.1, 0.1];
/// The girth tapes' colour (blue).
pub const TAPE: [f32; 3] = [0.1, 0.3, 0.95];
/// The length ruler's colour (yellow).
pub const RULER: [f32; 3] = [0.95, 0.75, 0.05];

/// The foot with its landmarks, girth tapes and length ruler, as one coloured mesh in the
/// input's coordinates. The ruler runs along the foot axis from the heel's back to the
/// longest toe's tip, on the floor, 15 mm outside the foot's most lateral point, with a tick at
/// each end. No UVs, texture or attributes: the drawing is for looking at.
pub fn landmarks_mesh(mesh: &Mesh, report: &Report) -> Mesh {
    let mut positions = mesh.positions.clone();
    let mut faces = mesh.faces.clone();
    let mut colors = vec![glam::Vec3::splat(0.8); positions.len()];
    let colour = |c: [f32; 3]| glam::Vec3::from_array(c);
    for p in report.landmarks.values() {
        marker(&mut positions, &mut faces, &mut colors, DVec3::from_array(*p), 0.003, colour(LANDMARK));
    }
    for g in report.girths.values() {
        let n = g.polygon.len();
        for i in 0..n {
            let (a, b) = (DVec3::from_array(g.polygon[i]), DVec3::from_array(g.polygon[(i + 1) % n]));
            tube(&mut positions, &mut faces, &mut colors, a, b, 0.0007, colour(TAPE));
        }
    }
    let f = &report.frame;
    let (o, x, y, z) =
        (DVec3::from_array(f.origin), DVec3::from_array(f.x), DVec3::from_array(f.y), DVec3::from_array(f.z));
    // Frame +Y is lateral for a left foot, medial for a right one.
    let lateral = if report.side == "right" { -y } else { y };
    let m = &report.measurements;
    let reach = mesh.positions.iter().map(|p| (p.as_dvec3() - o).dot(lateral)).fold(0.0, f64::max);
    let start = o + lateral * (reach + 0.015);
    let end = start + x * m.foot_length_mm * 1e-3;
    let ruler = colour(RULER);
    tube(&mut positions, &mut faces, &mut colors, start, end, 0.001, ruler);
    for p in [start, end] {
        tube(&mut positions, &mut faces, &mut colors, p, p + z * 0.012, 0.001, ruler);
    }
    let mut out = Mesh::new(positions, faces);
    out.colors = Some(colors);
    out
}

/// The side of each of [`picture`]'s views, left to right.
pub const VIEWS: [&str; 3] = ["medial side", "lateral side", "from above"];

/// `find-measure --picture`: [`landmarks_mesh`] turned into the foot's frame and seen from
/// the medial side, the lateral side and above (`size`² each), under a title (`title`, the
/// side and the length), a legend of the colours and the key measurements, each view
/// captioned. RGB, `(width, height, pixels)`.
pub fn picture(mesh: &Mesh, report: &Report, title: &str, size: u32) -> Result<(usize, usize, Vec<u8>)> {
    let f = &report.frame;
    let (o, x, z) = (DVec3::from_array(f.origin), DVec3::from_array(f.x), DVec3::from_array(f.z));
    // A proper rotation (never a mirror) into the foot's frame, +Y = Z × X.
    let y = z.cross(x);
    let medial = if report.side == "right" { DVec3::from_array(f.y) } else { -DVec3::from_array(f.y) };
    let mut drawing = landmarks_mesh(mesh, report);
    for p in &mut drawing.positions {
        let d = p.as_dvec3() - o;
        *p = DVec3::new(d.dot(x), d.dot(y), d.dot(z)).as_vec3();
    }
    // views_around looks from −Y, then +Y, then above: a half turn about Z puts the medial
    // side towards −Y (a turn, not a mirror: the foot stays the foot it is).
    if medial.dot(y) > 0.0 {
        for p in &mut drawing.positions {
            p.x = -p.x;
            p.y = -p.y;
        }
    }
    let (vw, vh, views) = crate::render::preview::views_around(&drawing, size)?;
    let m = &report.measurements;
    let to8 = |c: [f32; 3]| c.map(|v| (v * 255.0).round() as u8);
    let header = crate::render::text::Header {
        title: format!("{title}: {} foot, {:.1} mm long", report.side, m.foot_length_mm),
        legend: vec![
            (to8(LANDMARK), "landmarks"),
            (to8(TAPE), "girth tapes (ball, instep)"),
            (to8(RULER), "foot length: heel to longest toe"),
        ],
        notes: vec![format!(
            "length {:.1}  ball breadth {:.1}  heel breadth {:.1}  ball girth {:.1}  instep girth {:.1}  instep height {:.1} mm",
            m.foot_length_mm, m.ball_breadth_mm, m.heel_breadth_mm, m.ball_girth_mm, m.instep_girth_mm, m.instep_height_mm
        )],
        captions: VIEWS.to_vec(),
    };
    Ok(crate::render::text::with_header((vw, vh, &views), &header))
}

fn marker(
    positions: &mut Vec<glam::Vec3>,
    faces: &mut Vec<[u32; 3]>,
    colors: &mut Vec<glam::Vec3>,
    c: DVec3,
    r: f64,
    color: glam::Vec3,
) {
    let base = positions.len() as u32;
    for d in [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z] {
        positions.push((c + d * r).as_vec3());
        colors.push(color);
    }
    // Octahedron: corners +X 0, −X 1, +Y 2, −Y 3, +Z 4, −Z 5; faces counter-clockwise outside.
    for [a, b, t] in [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    {
        faces.push([base + a, base + b, base + t]);
    }
}

fn tube(
    positions: &mut Vec<glam::Vec3>,
    faces: &mut Vec<[u32; 3]>,
    colors: &mut Vec<glam::Vec3>,
    a: DVec3,
    b: DVec3,
    r: f64,
    color: glam::Vec3,
) {
    let d = b - a;
    if d.length() < 1e-9 {
        return;
    }
    let u = d.normalize().any_orthonormal_vector();
    let v = d.normalize().cross(u);
    let base = positions.len() as u32;
    for end in [a, b] {
        for k in 0..3 {
            let t = std::f64::consts::TAU * k as f64 / 3.0;
            positions.push((end + (u * t.cos() + v * t.sin()) * r).as_vec3());
            colors.push(color);
        }
    }
    for k in 0..3u32 {
        let (i, j) = (k, (k + 1) % 3);
        faces.push([base + i, base + j, base + 3 + j]);
        faces.push([base + i, base + 3 + j, base + 3 + i]);
    }
}
