//! The pieces of a scan: the foot (or both feet), and what else a scanner leaves in a file
//! (a fragment of the floor or platform, blobs of noise).

use glam::{DMat3, DVec3, Vec3};

use crate::mesh::Mesh;

/// What a piece of a scan is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyKind {
    /// A foot: one of the large pieces that is not flat.
    Foot,
    /// A flat sheet (thinner than [`FLOOR_THICKNESS`]): a piece of the floor or platform.
    Floor,
    /// A small piece beside the feet (less than [`FRAGMENT_SHARE`] of the largest): noise.
    Fragment,
}

impl BodyKind {
    /// How messages name it.
    pub fn name(self) -> &'static str {
        match self {
            BodyKind::Foot => "foot",
            BodyKind::Floor => "floor fragment",
            BodyKind::Fragment => "fragment",
        }
    }
}

/// A connected piece of a (welded) mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Its faces (indices into the mesh).
    pub faces: Vec<u32>,
    /// Its surface area, m².
    pub area: f64,
    /// Its extents along its principal axes, largest first, metres.
    pub extents: [f64; 3],
    /// Its area-weighted centroid.
    pub centroid: DVec3,
    /// What it is.
    pub kind: BodyKind,
}

/// A piece thinner than this (metres) across its thinnest principal axis is a sheet.
pub const FLOOR_THICKNESS: f64 = 0.004;

/// Pieces with less than this share of the largest non-floor piece's area are fragments.
pub const FRAGMENT_SHARE: f64 = 0.25;

/// The connected pieces of `welded` (faces joined through shared vertices), largest area
/// first among the feet, then floor sheets, then fragments, each classified.
pub fn bodies(welded: &Mesh) -> Vec<Body> {
    let (labels, sizes) = crate::mesh::face_components(welded);
    let mut faces: Vec<Vec<u32>> = sizes.iter().map(|&s| Vec::with_capacity(s)).collect();
    for (f, &l) in labels.iter().enumerate() {
        faces[l as usize].push(f as u32);
    }
    let mut out: Vec<Body> = faces
        .into_iter()
        .map(|faces| {
            let (mut area, mut sum) = (0.0, DVec3::ZERO);
            let tri: Vec<([DVec3; 3], f64)> = faces
                .iter()
                .map(|&f| {
                    let t = welded.triangle(f as usize).map(Vec3::as_dvec3);
                    (t, 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length())
                })
                .collect();
            for (t, a) in &tri {
                area += a;
                sum += *a * (t[0] + t[1] + t[2]) / 3.0;
            }
            let centroid =
                if area > 0.0 { sum / area } else { tri.first().map_or(DVec3::ZERO, |(t, _)| t[0]) };
            // Principal axes of the corners, then the extents along them.
            let mut c = [[0.0f64; 3]; 3];
            for (t, _) in &tri {
                for p in t {
                    let d = *p - centroid;
                    for r in 0..3 {
                        for s in 0..3 {
                            c[r][s] += d[r] * d[s];
                        }
                    }
                }
            }
            let (_, axes) = crate::geometry::symmetric_eigen(DMat3::from_cols_array_2d(&c));
            let mut extents = [0.0; 3];
            for (k, axis) in [axes.x_axis, axes.y_axis, axes.z_axis].into_iter().enumerate() {
                let (lo, hi) = tri
                    .iter()
                    .flat_map(|(t, _)| t.iter())
                    .fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p.dot(axis)), hi.max(p.dot(axis))));
                extents[k] = (hi - lo).max(0.0);
            }
            extents.sort_by(|a, b| b.total_cmp(a));
            let kind = if extents[2] < FLOOR_THICKNESS && extents[0] > 10.0 * FLOOR_THICKNESS {
                BodyKind::Floor
            } else {
                BodyKind::Foot
            };
            Body { faces, area, extents, centroid, kind }
        })
        .collect();
    let largest = out.iter().filter(|b| b.kind == BodyKind::Foot).map(|b| b.area).fold(0.0, f64::max);
    for b in &mut out {
        if b.kind == BodyKind::Foot && b.area < FRAGMENT_SHARE * largest {
            b.kind = BodyKind::Fragment;
        }
    }
    let rank = |k: BodyKind| match k {
        BodyKind::Foot => 0,
        BodyKind::Floor => 1,
        BodyKind::Fragment => 2,
    };
    out.sort_by(|a, b| rank(a.kind).cmp(&rank(b.kind)).then(b.area.total_cmp(&a.area)));
    out
}

/// The sub-mesh of `mesh` made of `faces` (positions and faces only), unreferenced
/// vertices dropped.
pub fn submesh(mesh: &Mesh, faces: &[u32]) -> Mesh {
    let mut m = Mesh::new(mesh.positions.clone(), faces.iter().map(|&f| mesh.faces[f as usize]).collect());
    m.remove_unreferenced_vertices();
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A foot, a floor sheet beside it and a small sphere of noise: classified as such,
    /// the foot first.
    #[test]
    fn a_foot_a_floor_sheet_and_a_blob() {
        let mut m = crate::shapes::foot(16);
        let sheet = crate::shapes::grid(8, 0.0); // flat, scaled to 30 cm
        let blob = crate::shapes::cube_sphere(3); // a 2 cm ball
        for (piece, offset, scale) in
            [(sheet, Vec3::new(-0.15, -0.15, -0.01), 0.3), (blob, Vec3::new(0.3, 0.0, 0.0), 0.01)]
        {
            let base = m.positions.len() as u32;
            m.positions.extend(piece.positions.iter().map(|p| *p * scale + offset));
            m.faces.extend(piece.faces.iter().map(|f| f.map(|v| v + base)));
        }
        let b = bodies(&m);
        let kinds: Vec<BodyKind> = b.iter().map(|b| b.kind).collect();
        assert_eq!(kinds, vec![BodyKind::Foot, BodyKind::Floor, BodyKind::Fragment]);
        assert!(b[0].extents[0] > 0.2 && b[0].extents[0] < 0.3, "{:?}", b[0].extents);
    }
}
