//! Girths: a mesh cut by a plane, and the length of a tape laid around the cut.
//!
//! A tape measure bridges every concavity (the arch under the ball, the groove between two
//! toes), so a girth is the perimeter of the convex hull of the section, not the length of
//! the section's own contour. The hull is spade's (the Delaunay triangulation the project
//! already uses for caps), so nothing is hand-written here but the edge crossings.

use glam::{DVec2, DVec3};
use spade::{DelaunayTriangulation, Point2, Triangulation};

/// A girth: the tape's loop in 3D (input coordinates of the points given) and its length.
#[derive(Debug, Clone, PartialEq)]
pub struct TapeLoop {
    /// The loop's corners, in order around it.
    pub polygon: Vec<DVec3>,
    /// Its length (the same units as the points).
    pub perimeter: f64,
}

/// The points where the edges of the triangles cross the plane through `point` with unit
/// `normal`, keeping those `keep` accepts (e.g. only the foot below the ankle).
pub fn crossings(
    positions: &[DVec3],
    faces: &[[u32; 3]],
    point: DVec3,
    normal: DVec3,
    keep: impl Fn(DVec3) -> bool,
) -> Vec<DVec3> {
    let d: Vec<f64> = positions.iter().map(|&p| (p - point).dot(normal)).collect();
    let mut out = Vec::new();
    for t in faces {
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            // An edge shared by two faces is found twice; the hull does not mind.
            let (da, db) = (d[a], d[b]);
            if (da < 0.0) == (db < 0.0) || da == db {
                continue;
            }
            let s = da / (da - db);
            let p = positions[a] + (positions[b] - positions[a]) * s;
            if keep(p) {
                out.push(p);
            }
        }
    }
    out
}

/// The tape loop around `points`, which lie in the plane through `origin` spanned by the
/// orthonormal `u`, `v`: the convex hull of their projections. `None` for fewer than three
/// points or points on one line.
pub fn tape(points: &[DVec3], origin: DVec3, u: DVec3, v: DVec3) -> Option<TapeLoop> {
    let projected: Vec<Point2<f64>> = points
        .iter()
        .map(|p| {
            let q = *p - origin;
            Point2::new(q.dot(u), q.dot(v))
        })
        .collect();
    let t: DelaunayTriangulation<Point2<f64>> = DelaunayTriangulation::bulk_load(projected).ok()?;
    if t.num_inner_faces() == 0 {
        return None;
    }
    let corners: Vec<DVec2> = t
        .convex_hull()
        .map(|e| {
            let p = e.from().position();
            DVec2::new(p.x, p.y)
        })
        .collect();
    let perimeter = (0..corners.len()).map(|i| corners[i].distance(corners[(i + 1) % corners.len()])).sum();
    let polygon = corners.iter().map(|c| origin + u * c.x + v * c.y).collect();
    Some(TapeLoop { polygon, perimeter })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes;

    /// A sphere cut through its centre: the tape is the great circle (2πr, within the
    /// polygon's chord error), and its loop lies in the plane.
    #[test]
    fn a_sphere_section_measures_its_great_circle() {
        let m = shapes::cube_sphere(24);
        let p: Vec<DVec3> = m.positions.iter().map(|q| q.as_dvec3() * 0.05).collect();
        let n = DVec3::new(0.3, 0.2, 1.0).normalize();
        let u = n.any_orthonormal_vector();
        let v = n.cross(u);
        let pts = crossings(&p, &m.faces, DVec3::ZERO, n, |_| true);
        let t = tape(&pts, DVec3::ZERO, u, v).unwrap();
        let exact = std::f64::consts::TAU * 0.05;
        assert!((t.perimeter - exact).abs() / exact < 0.01, "{} vs {exact}", t.perimeter);
        assert!(t.polygon.iter().all(|q| q.dot(n).abs() < 1e-12));
        // A plane that misses gives nothing.
        assert!(crossings(&p, &m.faces, DVec3::new(0.0, 0.0, 0.2), DVec3::Z, |_| true).is_empty());
        assert!(tape(&[], DVec3::ZERO, u, v).is_none());
    }

    /// The tape bridges a concavity: an L-shaped section measures its hull.
    #[test]
    fn the_tape_bridges_concavities() {
        let pts: Vec<DVec3> = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)]
            .iter()
            .map(|&(x, y)| DVec3::new(x, y, 0.0))
            .collect();
        let t = tape(&pts, DVec3::ZERO, DVec3::X, DVec3::Y).unwrap();
        let hull = 2.0 + 1.0 + 2f64.sqrt() + 1.0 + 2.0;
        assert!((t.perimeter - hull).abs() < 1e-12, "{}", t.perimeter);
        assert_eq!(t.polygon.len(), 5);
    }
}
