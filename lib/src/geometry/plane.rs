//! Oriented planes: a point and a unit normal, the least-squares plane of a closed
//! polyline, and the area-weighted centroid of a surface (what slicing, the foot frame and
//! the girths all build on).

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use glam::{DMat3, DVec3};

/// An oriented plane: a point on it (its centre) and a unit normal. In the slicing
/// functions the normal points away from the foot (towards the leg): the part of the mesh
/// on the side the normal points to is cut off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// A point on the plane; for a fitted plane, the length-weighted centroid of the loop.
    pub point: DVec3,
    /// Unit normal, pointing away from the foot.
    pub normal: DVec3,
}

impl Plane {
    /// A plane through `point` with normal `normal` (normalised here). Fails for a zero or
    /// non-finite normal or a non-finite point.
    pub fn new(point: DVec3, normal: DVec3) -> Result<Plane> {
        if !point.is_finite() || !normal.is_finite() || normal.length() < 1e-12 {
            return Err(Error::invalid_argument(format!(
                "the plane ({:?}, normal {:?}) needs a finite point and a non-zero finite normal",
                point.to_array(),
                normal.to_array()
            ))
            .with_fix("give px,py,pz,nx,ny,nz with a non-zero normal"));
        }
        Ok(Plane { point, normal: normal.normalize() })
    }

    /// A plane from `px,py,pz,nx,ny,nz` (find-slice's `--plane`): six finite numbers, a
    /// non-zero normal; anything else is a usage error naming the flag.
    pub fn parse(text: &str) -> Result<Plane> {
        let v: Vec<f64> =
            match text.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<Vec<_>, _>>() {
                Ok(v) if v.len() == 6 && v.iter().all(|x| x.is_finite()) => v,
                _ => {
                    return Err(Error::usage(format!(
                        "--plane expects six finite numbers px,py,pz,nx,ny,nz, got '{text}'"
                    )))
                }
            };
        Plane::new(DVec3::new(v[0], v[1], v[2]), DVec3::new(v[3], v[4], v[5]))
            .map_err(|e| Error::usage(format!("--plane: {}", e.message())))
    }

    /// Signed distance of `p` from the plane (positive on the side the normal points to).
    pub fn distance(&self, p: DVec3) -> f64 {
        (p - self.point).dot(self.normal)
    }
}

/// The least-squares plane through a closed polyline (the loop's edges weighted by length,
/// so uneven sampling does not tilt it): centre at the length-weighted centroid, normal
/// the direction of least spread, not yet oriented. Fails for fewer than three points or
/// a loop with no spread in two directions (all points on a line).
pub fn fit_loop_plane(points: &[DVec3]) -> Result<Plane> {
    let n = points.len();
    if n < 3 {
        return Err(Error::invalid_data(format!("a boundary loop of {n} vertices is degenerate")));
    }
    let mut total = 0.0;
    let mut centre = DVec3::ZERO;
    for i in 0..n {
        let (a, b) = (points[i], points[(i + 1) % n]);
        let w = (b - a).length();
        total += w;
        centre += w * 0.5 * (a + b);
    }
    if total <= 0.0 {
        return Err(Error::invalid_data("a boundary loop has zero length (all its vertices coincide)"));
    }
    centre /= total;
    // Second moments of each edge as a uniform segment: w (m mᵀ + d dᵀ / 12).
    let mut c = [[0.0f64; 3]; 3];
    for i in 0..n {
        let (a, b) = (points[i] - centre, points[(i + 1) % n] - centre);
        let w = (b - a).length();
        let (m, d) = (0.5 * (a + b), b - a);
        for r in 0..3 {
            for s in 0..3 {
                c[r][s] += w * (m[r] * m[s] + d[r] * d[s] / 12.0);
            }
        }
    }
    // Eigenvalues in decreasing order: the normal is the axis of least spread.
    let (vals, vecs) = crate::geometry::symmetric_eigen(DMat3::from_cols_array_2d(&c));
    if vals.y <= 1e-9 * vals.x.max(1e-300) {
        return Err(Error::invalid_data("a boundary loop is degenerate: its vertices lie on a line"));
    }
    Plane::new(centre, vecs.z_axis)
}

/// Area-weighted centroid of a mesh's surface (the mean vertex when the area is zero).
pub fn surface_centroid(mesh: &Mesh) -> DVec3 {
    let mut total = 0.0;
    let mut sum = DVec3::ZERO;
    for f in 0..mesh.faces.len() {
        let [a, b, c] = mesh.triangle(f).map(|p| p.as_dvec3());
        let w = 0.5 * (b - a).cross(c - a).length();
        total += w;
        sum += w * (a + b + c) / 3.0;
    }
    if total > 0.0 {
        sum / total
    } else {
        let n = mesh.positions.len().max(1) as f64;
        mesh.positions.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plane_parses_from_six_numbers_and_nothing_else() {
        let p = Plane::parse("0, 0, 0.1, 0, 0, -2").unwrap();
        assert_eq!((p.point, p.normal), (DVec3::new(0.0, 0.0, 0.1), DVec3::NEG_Z));
        for bad in ["1,2,3", "0,0,0,0,0,0", "0,0,nan,0,0,1", "a,b,c,d,e,f", "1,2,3,4,5,6,7"] {
            let e = Plane::parse(bad).unwrap_err();
            assert_eq!(e.kind(), crate::ErrorKind::Usage, "{bad}: {e}");
            assert!(e.to_string().contains("--plane"), "{bad}: {e}");
        }
    }

    #[test]
    fn tilted_circle_gives_its_plane_and_collinear_points_fail() {
        let n = DVec3::new(0.3, -0.2, 0.9).normalize();
        let u = n.any_orthonormal_vector();
        let v = n.cross(u);
        let c = DVec3::new(1.0, 2.0, 3.0);
        // Uneven sampling must not tilt the plane.
        let pts: Vec<DVec3> = (0..40)
            .map(|i| {
                let t = (i as f64 / 40.0).powi(2) * std::f64::consts::TAU;
                c + 0.1 * (t.cos() * u + t.sin() * v)
            })
            .collect();
        let p = fit_loop_plane(&pts).unwrap();
        assert!(p.normal.dot(n).abs() > 1.0 - 1e-12);
        assert!(p.distance(c).abs() < 1e-12);
        let line: Vec<DVec3> = (0..5).map(|i| DVec3::X * i as f64).collect();
        assert!(fit_loop_plane(&line).is_err());
        assert!(fit_loop_plane(&line[..2]).is_err());
    }
}
