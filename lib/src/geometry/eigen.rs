//! Eigen-decomposition of symmetric 3×3 matrices (covariances, inertia, plane fits).
//!
//! Written by hand: glam has no eigen solver, and nalgebra or faer would be a large
//! dependency for one 3×3 routine. Cyclic Jacobi rotations converge quadratically and give
//! orthonormal eigenvectors even for repeated eigenvalues.

use glam::{DMat3, DVec3};

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations: eigenvalues
/// in decreasing order and the matching unit eigenvectors as the columns of a rotation
/// matrix (determinant +1).
#[allow(clippy::needless_range_loop)] // index loops mirror the matrix formulas
pub fn symmetric_eigen(m: DMat3) -> (DVec3, DMat3) {
    let mut a = m.to_cols_array_2d(); // a[col][row]; symmetric, so a[i][j] = a[j][i]
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]; // columns are eigenvectors
    for _sweep in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let scale = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * scale.max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            // Rotation zeroing a[p][q] (Numerical Recipes' stable form).
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A ← Jᵀ A J and V ← V J, J the rotation in the (p, q) plane (storage is by columns).
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for k in 0..3 {
                let (vkp, vkq) = (v[p][k], v[q][k]);
                v[p][k] = c * vkp - s * vkq;
                v[q][k] = s * vkp + c * vkq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[j][j].total_cmp(&a[i][i]));
    let values = DVec3::new(a[order[0]][order[0]], a[order[1]][order[1]], a[order[2]][order[2]]);
    let mut vecs = DMat3::from_cols(
        DVec3::from_array(v[order[0]]),
        DVec3::from_array(v[order[1]]),
        DVec3::from_array(v[order[2]]),
    );
    if vecs.determinant() < 0.0 {
        vecs.z_axis = -vecs.z_axis;
    }
    (values, vecs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_diagonalises() {
        let q = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, 1.0, -0.6);
        let d = DMat3::from_diagonal(DVec3::new(2.0, 5.0, 0.5));
        let m = q * d * q.transpose();
        let (vals, vecs) = symmetric_eigen(m);
        assert!((vals - DVec3::new(5.0, 2.0, 0.5)).length() < 1e-12, "{vals}");
        assert!((vecs.determinant() - 1.0).abs() < 1e-12);
        let back = vecs * DMat3::from_diagonal(vals) * vecs.transpose();
        for (x, y) in back.to_cols_array().iter().zip(m.to_cols_array()) {
            assert!((x - y).abs() < 1e-12);
        }
        // Repeated eigenvalues and an already diagonal matrix.
        let (vals, _) = symmetric_eigen(DMat3::from_diagonal(DVec3::new(1.0, 3.0, 1.0)));
        assert_eq!(vals, DVec3::new(3.0, 1.0, 1.0));
    }
}
