//! Orthogonal Procrustes with scale (Umeyama 1991): the similarity `y ≈ s R x + t` that best
//! maps corresponding points `x` onto `y` in least squares. The rotation is the polar factor
//! of the cross-covariance, through the 3×3 symmetric eigen-solver (no SVD needed), with
//! Umeyama's sign correction so that it is never a reflection.

use super::symmetric_eigen;
use glam::{DMat3, DVec3, Vec3};

/// A similarity transform `y = scale · rotation · x + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// A proper rotation.
    pub rotation: DMat3,
    /// Uniform scale.
    pub scale: f64,
    /// Translation.
    pub translation: DVec3,
}

impl Similarity {
    /// Applies the transform to one point.
    pub fn apply(&self, x: Vec3) -> Vec3 {
        (self.rotation * x.as_dvec3() * self.scale + self.translation).as_vec3()
    }
}

/// The least-squares similarity from `x` to `y` (same length, at least 3 points not on a
/// line); `with_scale: false` fixes the scale at 1 (a rigid motion).
pub fn procrustes(x: &[Vec3], y: &[Vec3], with_scale: bool) -> Similarity {
    assert_eq!(x.len(), y.len(), "procrustes: one target per point");
    let n = x.len().max(1) as f64;
    let mx = x.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n;
    let my = y.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / n;
    // Σ = (1/n) Σ (y − my)(x − mx)ᵀ and the variance of x.
    let mut sigma = DMat3::ZERO;
    let mut var_x = 0.0;
    for (a, b) in x.iter().zip(y) {
        let (a, b) = (a.as_dvec3() - mx, b.as_dvec3() - my);
        sigma += DMat3::from_cols(b * a.x, b * a.y, b * a.z);
        var_x += a.length_squared();
    }
    sigma *= 1.0 / n;
    var_x /= n;
    // Polar decomposition Σ = R P with P = (ΣᵀΣ)^½: R = Σ V D^(−½) Vᵀ over ΣᵀΣ = V D Vᵀ;
    // the smallest singular value's sign is flipped when det Σ < 0 (Umeyama's S).
    let (d, v) = symmetric_eigen(sigma.transpose() * sigma);
    let sv = d.to_array().map(|l| l.max(0.0).sqrt());
    let flip = if sigma.determinant() < 0.0 { -1.0 } else { 1.0 };
    let signs = [1.0, 1.0, flip];
    let mut r = DMat3::ZERO;
    let mut trace_ds = 0.0;
    for k in 0..3 {
        let vk = v.col(k);
        let inv = if sv[k] > 1e-300 { 1.0 / sv[k] } else { 0.0 };
        let uk = sigma * vk * inv;
        r += DMat3::from_cols(uk * vk.x, uk * vk.y, uk * vk.z) * signs[k];
        trace_ds += sv[k] * signs[k];
    }
    let scale = if with_scale && var_x > 0.0 { trace_ds / var_x } else { 1.0 };
    Similarity { rotation: r, scale, translation: my - r * mx * scale }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_similarity_and_never_reflects() {
        let x: Vec<Vec3> = crate::shapes::foot(4).positions;
        let truth = Similarity {
            rotation: DMat3::from_euler(glam::EulerRot::XYZ, 0.4, -1.1, 2.0),
            scale: 1.3,
            translation: DVec3::new(0.1, -0.2, 0.05),
        };
        let y: Vec<Vec3> = x.iter().map(|&p| truth.apply(p)).collect();
        let s = procrustes(&x, &y, true);
        assert!((s.scale - 1.3).abs() < 1e-5, "{s:?}");
        assert!((s.rotation - truth.rotation).to_cols_array().iter().all(|d| d.abs() < 1e-5), "{s:?}");
        assert!((s.translation - truth.translation).length() < 1e-5);
        let rigid = procrustes(&x, &y, false);
        assert_eq!(rigid.scale, 1.0);
        // A mirrored target still gets a proper rotation.
        let m: Vec<Vec3> = x.iter().map(|p| Vec3::new(-p.x, p.y, p.z)).collect();
        assert!((procrustes(&x, &m, true).rotation.determinant() - 1.0).abs() < 1e-9);
    }
}
