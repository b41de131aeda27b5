//! Eigen-decomposition of symmetric matrices: 3×3 (covariances, inertia, plane fits) and
//! n×n (the principal directions of code tables, `model::latents`).
//!
//! Written by hand: glam has no eigen solver, and nalgebra or faer would be a large
//! dependency for a 3×3 routine and a PCA of at most a few hundred rows. Cyclic Jacobi rotations converge quadratically and give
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

/// Eigen-decomposition of a symmetric n×n matrix `a` (row-major) by cyclic Jacobi
/// rotations: the eigenvalues in decreasing order, and the unit eigenvectors as the columns
/// of a row-major n×n matrix (`vectors[i * n + k]` is entry i of eigenvector k). Meant for
/// small n (a few hundred at most: each sweep is O(n³)).
pub fn symmetric_eigen_n(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    assert_eq!(a.len(), n * n, "symmetric_eigen_n: a must be n×n");
    let mut a = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..100 {
        let (mut off, mut diag) = (0.0, 0.0);
        for i in 0..n {
            diag += a[i * n + i].powi(2);
            for j in i + 1..n {
                off += a[i * n + j].powi(2);
            }
        }
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| a[j * n + j].total_cmp(&a[i * n + i]));
    let values = order.iter().map(|&i| a[i * n + i]).collect();
    let mut vectors = vec![0.0; n * n];
    for (k, &src) in order.iter().enumerate() {
        for i in 0..n {
            vectors[i * n + k] = v[i * n + src];
        }
    }
    (values, vectors)
}

/// Solves `a x = b` for a symmetric positive definite `a` (n×n, row-major) through its
/// eigen-decomposition ([`symmetric_eigen_n`]); directions of
/// zero or negative eigenvalue are left out (a least-squares solution of a singular system).
pub fn solve_spd(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let (values, vectors) = symmetric_eigen_n(a, n);
    let mut x = vec![0f64; n];
    for k in 0..n {
        if values[k] <= 0.0 {
            continue;
        }
        let proj: f64 = (0..n).map(|i| vectors[i * n + k] * b[i]).sum::<f64>() / values[k];
        for i in 0..n {
            x[i] += vectors[i * n + k] * proj;
        }
    }
    x
}

/// Solves the symmetric positive semi-definite 3 × 3 system `a x = rhs` (`a` packed xx xy
/// xz yy yz zz) by cofactors — no iteration, for the decimation's quadric minimisers, solved
/// once per candidate collapse —, when it is well conditioned: `|det a| > relative · trace³`
/// (the trace is the sum of the non-negative eigenvalues; `relative` 1e-10 refuses a
/// smallest-to-largest eigenvalue ratio below about 1e-5, 0 only a singular system).
pub fn solve_symmetric3(a: &[f64; 6], rhs: DVec3, relative: f64) -> Option<DVec3> {
    let [xx, xy, xz, yy, yz, zz] = *a;
    let c00 = yy * zz - yz * yz;
    let c01 = xz * yz - xy * zz;
    let c02 = xy * yz - xz * yy;
    let det = xx * c00 + xy * c01 + xz * c02;
    let norm = xx + yy + zz;
    if !(norm > 0.0) || !(det.abs() > relative * norm * norm * norm) {
        return None;
    }
    let c11 = xx * zz - xz * xz;
    let c12 = xy * xz - xx * yz;
    let c22 = xx * yy - xy * xy;
    let inv = 1.0 / det;
    let x = DVec3::new(
        (c00 * rhs.x + c01 * rhs.y + c02 * rhs.z) * inv,
        (c01 * rhs.x + c11 * rhs.y + c12 * rhs.z) * inv,
        (c02 * rhs.x + c12 * rhs.y + c22 * rhs.z) * inv,
    );
    x.is_finite().then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form agrees with the eigen solver on a well-conditioned system and
    /// refuses a nearly singular one at the decimation's threshold (accepted at 0).
    #[test]
    fn the_closed_form_3x3_solve_matches_the_eigen_solver() {
        let q = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, 1.0, -0.6);
        let solve = |d: DVec3, relative: f64| {
            let m = q * DMat3::from_diagonal(d) * q.transpose();
            let packed = [m.x_axis.x, m.y_axis.x, m.z_axis.x, m.y_axis.y, m.z_axis.y, m.z_axis.z];
            let flat: Vec<f64> = (0..9).map(|i| m.col(i % 3)[i / 3]).collect();
            let b = DVec3::new(0.4, -1.0, 2.5);
            (solve_symmetric3(&packed, b, relative), DVec3::from_slice(&solve_spd(&flat, &b.to_array(), 3)))
        };
        let (x, reference) = solve(DVec3::new(2.0, 5.0, 0.5), 1e-10);
        assert!((x.unwrap() - reference).length() < 1e-12 * reference.length(), "{x:?} vs {reference}");
        let thin = DVec3::new(1.0, 1e-6, 1e-6);
        assert_eq!(solve(thin, 1e-10).0, None, "eigenvalue ratios of 1e-6 are refused");
        assert!(solve(thin, 0.0).0.is_some());
    }

    #[test]
    fn n_by_n_matches_the_3x3_solver_and_reconstructs() {
        let q = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, 1.0, -0.6);
        let m = q * DMat3::from_diagonal(DVec3::new(2.0, 5.0, 0.5)) * q.transpose();
        let flat: Vec<f64> = (0..9).map(|i| m.col(i % 3)[i / 3]).collect();
        let (vals, vecs) = symmetric_eigen_n(&flat, 3);
        for (a, b) in vals.iter().zip([5.0, 2.0, 0.5]) {
            assert!((a - b).abs() < 1e-12, "{vals:?}");
        }
        // A 6×6 matrix B Bᵀ (rank 4): V diag(λ) Vᵀ gives it back and V is orthonormal.
        let n = 6;
        let b: Vec<f64> = (0..n * 4).map(|i| ((i * 7 % 11) as f64 - 5.0) / 3.0).collect();
        let a: Vec<f64> =
            (0..n * n).map(|ij| (0..4).map(|k| b[(ij / n) * 4 + k] * b[(ij % n) * 4 + k]).sum()).collect();
        let (vals, vecs2) = symmetric_eigen_n(&a, n);
        assert!(vals.windows(2).all(|w| w[0] >= w[1]), "{vals:?}");
        assert!(vals[4].abs() < 1e-10 && vals[5].abs() < 1e-10, "rank 4: {vals:?}");
        for i in 0..n {
            for j in 0..n {
                let back: f64 = (0..n).map(|k| vecs2[i * n + k] * vals[k] * vecs2[j * n + k]).sum();
                let dot: f64 = (0..n).map(|k| vecs2[k * n + i] * vecs2[k * n + j]).sum();
                assert!((back - a[i * n + j]).abs() < 1e-10, "({i}, {j})");
                assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-10);
            }
        }
        let _ = vecs;
    }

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

    #[test]
    fn solve_spd_inverts() {
        let a = [4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0];
        let x = [0.3, -1.2, 2.0];
        let b: Vec<f64> = (0..3).map(|i| (0..3).map(|j| a[i * 3 + j] * x[j]).sum()).collect();
        let got = solve_spd(&a, &b, 3);
        for (g, w) in got.iter().zip(x) {
            assert!((g - w).abs() < 1e-10, "{got:?}");
        }
    }
}
