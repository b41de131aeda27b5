//! A robust starting point for registration, so that arbitrary starting rotations
//! converge: centroids, principal axes, the axis flips and swaps, a sweep about the long
//! axis, and a short refinement of the best few.
//!
//! 1. The area-weighted centroid and covariance of each surface are computed exactly
//!    (closed-form triangle moments, no sampling).
//! 2. The eigenvectors of the two covariances (principal axes) are matched in every way
//!    that gives a proper rotation: the 24 signed permutations of the axes, plus, for the
//!    two ways of matching the longest axis, rotations about it in steps of 30° (a
//!    foot's width and height are close, so its two short axes are not reliable). The
//!    scale starts isotropic, `√(tr C_scan / tr C_template)`, and the translation takes
//!    centroid to centroid.
//! 3. Every candidate is scored by chamfer on fixed samples; the caller refines the best
//!    few with a short optimisation and keeps the one that ends lowest.
//!
//! The 3×3 symmetric eigen-problem is solved by cyclic Jacobi rotations written here:
//! glam has no eigen-solver, nalgebra or faer would be a large dependency for one 3×3
//! decomposition, and Jacobi on a 3×3 symmetric matrix converges to machine precision in
//! a handful of sweeps with orthonormal eigenvectors by construction.

use super::params::{Convention, Params};
use crate::geometry::symmetric_eigen;
use crate::mesh::Mesh;
use glam::{DMat3, DVec3};

/// Area, centroid and covariance (about the centroid) of a surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceMoments {
    /// Total area.
    pub area: f64,
    /// Area-weighted centroid.
    pub centroid: DVec3,
    /// Area-weighted covariance about the centroid.
    pub covariance: DMat3,
}

/// Exact area moments of a triangle mesh. For a triangle with corners `v₀, v₁, v₂` and
/// area `A`: `∫ x dA = A (v₀+v₁+v₂)/3` and `∫ x xᵀ dA = A/12 (Σ vᵢvᵢᵀ + (Σvᵢ)(Σvᵢ)ᵀ)`.
/// Corners are taken relative to the first vertex, for precision far from the origin.
pub fn surface_moments(mesh: &Mesh) -> SurfaceMoments {
    let o = mesh.positions.first().map_or(DVec3::ZERO, |p| p.as_dvec3());
    let (mut area, mut first, mut second) = (0.0, DVec3::ZERO, DMat3::ZERO);
    for f in 0..mesh.face_count() {
        let [a, b, c] = mesh.triangle(f).map(|p| p.as_dvec3() - o);
        let ar = 0.5 * (b - a).cross(c - a).length();
        let s = a + b + c;
        area += ar;
        first += ar / 3.0 * s;
        let outer = |u: DVec3| DMat3::from_cols(u * u.x, u * u.y, u * u.z);
        second += (outer(a) + outer(b) + outer(c) + outer(s)) * (ar / 12.0);
    }
    if area <= 0.0 {
        return SurfaceMoments { area: 0.0, centroid: o, covariance: DMat3::ZERO };
    }
    let c = first / area;
    let cov = second * (1.0 / area) - DMat3::from_cols(c * c.x, c * c.y, c * c.z);
    SurfaceMoments { area, centroid: c + o, covariance: cov }
}

/// Starting transforms to try: every proper rotation that matches the template's principal
/// axes to the scan's (see the module documentation), with an isotropic scale and the
/// translation taking centroid to centroid. Duplicates are not removed.
pub fn candidates(template: &SurfaceMoments, scan: &SurfaceMoments, convention: Convention) -> Vec<Params> {
    let (lt, et) = symmetric_eigen(template.covariance);
    let (ls, es) = symmetric_eigen(scan.covariance);
    let tr_t = lt.x + lt.y + lt.z;
    let tr_s = ls.x + ls.y + ls.z;
    let s = if tr_t > 0.0 && tr_s > 0.0 { (tr_s / tr_t).sqrt() } else { 1.0 };
    let scale = DVec3::splat(s);
    let mut rotations = Vec::new();
    // The 24 signed permutations P with det(Es P Etᵀ) = +1.
    let perms = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
    for perm in perms {
        for signs in 0..8u32 {
            let sign = |k: u32| if signs >> k & 1 == 1 { -1.0 } else { 1.0 };
            let cols = [0, 1, 2].map(|k| {
                let mut c = DVec3::ZERO;
                c[perm[k]] = sign(k as u32);
                c
            });
            let p = DMat3::from_cols(cols[0], cols[1], cols[2]);
            if p.determinant() > 0.0 {
                rotations.push(es * p * et.transpose());
            }
        }
    }
    // The longest axes matched either way round, then every 30° about the long axis.
    for flip in [1.0, -1.0] {
        for k in 0..12 {
            let angle = k as f64 * std::f64::consts::PI / 6.0;
            // In the eigen-frames: x ↔ x (signed), a rotation about x, y/z following.
            let p = DMat3::from_diagonal(DVec3::new(flip, flip, 1.0)) * DMat3::from_rotation_x(angle);
            rotations.push(es * p * et.transpose());
        }
    }
    rotations
        .into_iter()
        .map(|m| {
            let t = scan.centroid - m * (scale * template.centroid);
            Params::from_linear(m, scale, t, convention)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::register::params::rotation_angle_between;

    #[test]
    fn moments_of_a_unit_square_are_exact() {
        // Two triangles covering [0,1]²: centroid (½, ½, 0), variance 1/12 along x and y.
        let m = Mesh::new(
            [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y]
                .iter()
                .map(|v| v.as_vec3())
                .collect(),
            vec![[0, 1, 2], [0, 2, 3]],
        );
        let s = surface_moments(&m);
        assert!((s.area - 1.0).abs() < 1e-12);
        assert!((s.centroid - DVec3::new(0.5, 0.5, 0.0)).length() < 1e-12);
        assert!((s.covariance.x_axis.x - 1.0 / 12.0).abs() < 1e-12);
        assert!((s.covariance.y_axis.y - 1.0 / 12.0).abs() < 1e-12);
        assert!(s.covariance.x_axis.y.abs() < 1e-12 && s.covariance.z_axis.z.abs() < 1e-12);
    }

    #[test]
    fn a_candidate_lies_near_any_rotation() {
        // The candidates cover the rotation group coarsely: for a shape whose principal axes
        // are distinct, one candidate is the exact answer.
        let foot = crate::shapes::foot(6);
        let truth = Params {
            translation: DVec3::new(0.02, -0.01, 0.03),
            rotation: DVec3::new(2.0, -0.7, 1.3),
            scale: DVec3::ONE,
        };
        let moved = truth.apply_mesh(Convention::RowVector, &foot);
        let c = candidates(&surface_moments(&foot), &surface_moments(&moved), Convention::RowVector);
        assert_eq!(c.len(), 48);
        let want = truth.linear(Convention::RowVector);
        let best = c
            .iter()
            .map(|p| rotation_angle_between(p.linear(Convention::RowVector), want))
            .fold(f64::INFINITY, f64::min);
        assert!(best < 1e-4, "closest candidate is {best} rad away");
    }
}
