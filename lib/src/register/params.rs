//! The nine registration parameters and exactly how they move a template point.
//!
//! A registration is `[tx, ty, tz, rx, ry, rz, sx, sy, sz]`: a translation `t` (metres),
//! XYZ Euler angles `r` (radians) and a per-axis scale `s` (template axes), in the order of
//! the official FIND code (`reg[..., 0:3]`, `reg[..., 3:6]`, `reg[..., 6:9]`). With
//! `R = Rx(rx)·Ry(ry)·Rz(rz)`, where `Rx`, `Ry`, `Rz` are the usual right-handed
//! rotations about the axes (PyTorch3D's `euler_angles_to_matrix(r, "XYZ")`):
//!
//! - [`Convention::RowVector`] (the default, the official code's PyTorch3D
//!   `Transform3d().scale(s).rotate(R).translate(t)`, row vectors):
//!   `p' = ((p ⊙ s) · R) + t`, i.e. in column-vector form `p' = Rᵀ (s ⊙ p) + t`;
//! - [`Convention::ColumnVector`]: `p' = R (s ⊙ p) + t`.
//!
//! Either way a point is scaled first (in the template frame, about the origin), then
//! rotated about the origin, then translated. [`Params::linear`] gives the 3×3 matrix `M`
//! such that `p' = M (s ⊙ p) + t` for either convention (`M = Rᵀ` or `M = R`).

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use glam::{DMat3, DVec3, Vec3};

/// How the nine parameters are turned into a transform (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Convention {
    /// `p' = ((p ⊙ s) · R) + t` with row vectors and `R = Rx·Ry·Rz`: the official FIND code
    /// (PyTorch3D `Transform3d`). Column-vector form: `p' = Rᵀ (s ⊙ p) + t`.
    #[default]
    RowVector,
    /// `p' = R (s ⊙ p) + t` with column vectors and `R = Rx·Ry·Rz`.
    ColumnVector,
}

impl Convention {
    /// The short name used on the command line and in JSON: `row` or `column`.
    pub fn name(self) -> &'static str {
        match self {
            Convention::RowVector => "row",
            Convention::ColumnVector => "column",
        }
    }

    /// The transform written out as a formula, for people and sidecar files.
    pub fn formula(self) -> &'static str {
        match self {
            Convention::RowVector => {
                "p' = ((p * s) . R) + t with row vectors, R = Rx(rx).Ry(ry).Rz(rz) \
                 (official FIND / PyTorch3D Transform3d; column form p' = R^T (s * p) + t)"
            }
            Convention::ColumnVector => "p' = R (s * p) + t with column vectors, R = Rx(rx).Ry(ry).Rz(rz)",
        }
    }

    /// Parses `row` or `column`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "row" => Ok(Convention::RowVector),
            "column" => Ok(Convention::ColumnVector),
            _ => {
                Err(Error::invalid_argument(format!("unknown convention '{name}'"))
                    .with_fix("use row or column"))
            }
        }
    }
}

/// A 9-DoF registration: translation, XYZ Euler angles, per-axis scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Translation `(tx, ty, tz)` in metres.
    pub translation: DVec3,
    /// XYZ Euler angles `(rx, ry, rz)` in radians.
    pub rotation: DVec3,
    /// Per-axis scale `(sx, sy, sz)` along the template's axes.
    pub scale: DVec3,
}

impl Default for Params {
    fn default() -> Self {
        Params::IDENTITY
    }
}

/// `R = Rx(r.x) · Ry(r.y) · Rz(r.z)`.
pub fn euler_xyz_matrix(r: DVec3) -> DMat3 {
    DMat3::from_rotation_x(r.x) * DMat3::from_rotation_y(r.y) * DMat3::from_rotation_z(r.z)
}

/// The XYZ Euler angles of a rotation matrix: the inverse of [`euler_xyz_matrix`], with
/// `ry` in `[-π/2, π/2]` (at gimbal lock, `rz = 0`).
pub fn euler_xyz_from_matrix(m: DMat3) -> DVec3 {
    // R = Rx Ry Rz has row 0 = [cb cc, -cb sc, sb], row 1 = [.., .., -sa cb], row 2 = [.., .., ca cb].
    let r = |i: usize, j: usize| m.col(j)[i];
    let sb = r(0, 2).clamp(-1.0, 1.0);
    let b = sb.asin();
    if sb.abs() < 1.0 - 1e-9 {
        DVec3::new((-r(1, 2)).atan2(r(2, 2)), b, (-r(0, 1)).atan2(r(0, 0)))
    } else {
        // cos b = 0: only a ± c is determined; take c = 0, then R's column 1 is (0, ca, sa).
        DVec3::new(r(2, 1).atan2(r(1, 1)), b, 0.0)
    }
}

/// The angle (radians, in `[0, π]`) of the rotation taking `a` to `b`: `|angle(aᵀ b)|`.
pub fn rotation_angle_between(a: DMat3, b: DMat3) -> f64 {
    let m = a.transpose() * b;
    let c = ((m.x_axis.x + m.y_axis.y + m.z_axis.z - 1.0) / 2.0).clamp(-1.0, 1.0);
    c.acos()
}

/// A matrix from its three rows.
fn rows(r0: [f64; 3], r1: [f64; 3], r2: [f64; 3]) -> DMat3 {
    DMat3::from_cols_array_2d(&[r0, r1, r2]).transpose()
}

impl Params {
    /// No motion: `t = 0`, `r = 0`, `s = 1` (the official code's initial `reg`).
    pub const IDENTITY: Params =
        Params { translation: DVec3::ZERO, rotation: DVec3::ZERO, scale: DVec3::ONE };

    /// The parameters in file order `[tx, ty, tz, rx, ry, rz, sx, sy, sz]`.
    pub fn to_array(&self) -> [f64; 9] {
        let (t, r, s) = (self.translation, self.rotation, self.scale);
        [t.x, t.y, t.z, r.x, r.y, r.z, s.x, s.y, s.z]
    }

    /// The parameters as the 9 float32 values of a parameter file.
    pub fn to_f32_array(&self) -> [f32; 9] {
        self.to_array().map(|v| v as f32)
    }

    /// The parameters as a parameter file holds them: every value rounded to float32 (what
    /// reading the file back gives), so that what they place agrees with the file exactly.
    /// Fails, as [`Params::from_values`], when a value does not survive the rounding.
    pub fn as_written(&self) -> Result<Params> {
        Params::from_values(&self.to_f32_array().map(f64::from))
    }

    /// The parameter file's array: 9 float32 values, shape `[9]`.
    pub fn to_npy(&self) -> crate::io::NpyArray {
        crate::io::NpyArray::from_f32(self.to_f32_array().to_vec(), &[9]).expect("9 values of shape [9]")
    }

    /// From file order `[tx, ty, tz, rx, ry, rz, sx, sy, sz]`.
    pub fn from_array(a: [f64; 9]) -> Params {
        Params {
            translation: DVec3::new(a[0], a[1], a[2]),
            rotation: DVec3::new(a[3], a[4], a[5]),
            scale: DVec3::new(a[6], a[7], a[8]),
        }
    }

    /// Reads a parameter file: an NPY of 9 values, shape `[9]` (what `find-register`
    /// writes) or `[1, 9]`. A `[3, 3]` matrix or any other shape is refused, not flattened.
    pub fn read_npy(path: &std::path::Path) -> Result<Params> {
        let a = crate::io::npy::read_npy(path)?;
        if !matches!(a.shape.as_slice(), [9] | [1, 9]) {
            return Err(Error::invalid_data(format!(
                "the parameter array has shape {:?}; a registration is 9 values [tx, ty, tz, rx, ry, rz, sx, sy, sz]",
                a.shape
            ))
            .with_path(path)
            .with_fix("give a parameter file written by find-register (9 float32 values)"));
        }
        let values = a.to_f64_vec().map_err(|e| e.with_path(path))?;
        Params::from_values(&values).map_err(|e| e.with_path(path))
    }

    /// From the values of a parameter file: exactly 9 finite numbers with non-zero scales.
    /// The error says what is wrong; the caller names the file.
    pub fn from_values(values: &[f64]) -> Result<Params> {
        if values.len() != 9 {
            return Err(Error::invalid_data(format!(
                "a registration has 9 values [tx, ty, tz, rx, ry, rz, sx, sy, sz], found {}",
                values.len()
            ))
            .with_fix("give a parameter file written by find-register (9 float32 values)"));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(
                Error::invalid_data(format!("value {} is not finite", values[i])).at(format!("entry {i}"))
            );
        }
        if let Some(k) = values[6..].iter().position(|&v| v.abs() < 1e-6) {
            return Err(Error::invalid_data("a scale is zero").at(format!("entry {}", 6 + k)));
        }
        let mut a = [0.0; 9];
        a.copy_from_slice(values);
        Ok(Params::from_array(a))
    }

    /// `M` with `p' = M (s ⊙ p) + t`: `Rᵀ` for the row-vector convention, `R` for the
    /// column-vector one.
    pub fn linear(&self, convention: Convention) -> DMat3 {
        let r = euler_xyz_matrix(self.rotation);
        match convention {
            Convention::RowVector => r.transpose(),
            Convention::ColumnVector => r,
        }
    }

    /// The parameters whose transform has rotation part `m` (`p' = m (s ⊙ p) + t`, `m` a
    /// proper rotation) in `convention`.
    pub fn from_linear(m: DMat3, scale: DVec3, translation: DVec3, convention: Convention) -> Params {
        let r = match convention {
            Convention::RowVector => m.transpose(),
            Convention::ColumnVector => m,
        };
        Params { translation, rotation: euler_xyz_from_matrix(r), scale }
    }

    /// `∂M/∂rx`, `∂M/∂ry`, `∂M/∂rz` for [`Params::linear`].
    pub fn linear_derivatives(&self, convention: Convention) -> [DMat3; 3] {
        let (a, b, c) = (self.rotation.x, self.rotation.y, self.rotation.z);
        let (rx, ry, rz) = (DMat3::from_rotation_x(a), DMat3::from_rotation_y(b), DMat3::from_rotation_z(c));
        let (sa, ca, sb, cb, sc, cc) = (a.sin(), a.cos(), b.sin(), b.cos(), c.sin(), c.cos());
        let drx = rows([0.0, 0.0, 0.0], [0.0, -sa, -ca], [0.0, ca, -sa]);
        let dry = rows([-sb, 0.0, cb], [0.0, 0.0, 0.0], [-cb, 0.0, -sb]);
        let drz = rows([-sc, -cc, 0.0], [cc, -sc, 0.0], [0.0, 0.0, 0.0]);
        let d = [drx * ry * rz, rx * dry * rz, rx * ry * drz];
        match convention {
            Convention::RowVector => d.map(|m| m.transpose()),
            Convention::ColumnVector => d,
        }
    }

    /// Moves one template point into scan space.
    pub fn apply(&self, convention: Convention, p: Vec3) -> Vec3 {
        (self.linear(convention) * (self.scale * p.as_dvec3()) + self.translation).as_vec3()
    }

    /// Moves all points (one matrix for all of them).
    pub fn apply_all(&self, convention: Convention, points: &[Vec3], out: &mut Vec<Vec3>) {
        let a = (self.linear(convention) * DMat3::from_diagonal(self.scale)).as_mat3();
        let t = self.translation.as_vec3();
        out.clear();
        out.extend(points.iter().map(|&p| a * p + t));
    }

    /// The template moved into scan space: positions transformed, normals recomputed
    /// when it has them, everything else (faces, colours, UVs, attributes, keypoints) kept.
    pub fn apply_mesh(&self, convention: Convention, mesh: &Mesh) -> Mesh {
        let mut out = mesh.clone();
        self.apply_all(convention, &mesh.positions, &mut out.positions);
        if out.normals.is_some() {
            out.update_normals();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_angles_round_trip_and_match_the_xyz_product() {
        let r = DVec3::new(0.3, -1.1, 2.5);
        let m = euler_xyz_matrix(r);
        // Row 0 of Rx Ry Rz is [cb cc, -cb sc, sb].
        let (sb, cb, sc, cc) = (r.y.sin(), r.y.cos(), r.z.sin(), r.z.cos());
        assert!((m.col(0)[0] - cb * cc).abs() < 1e-12);
        assert!((m.col(1)[0] + cb * sc).abs() < 1e-12);
        assert!((m.col(2)[0] - sb).abs() < 1e-12);
        let back = euler_xyz_from_matrix(m);
        assert!((back - r).length() < 1e-9, "{back}");
        // Gimbal lock: the matrix is still reproduced.
        let g = euler_xyz_matrix(DVec3::new(0.4, std::f64::consts::FRAC_PI_2, 0.3));
        let back = euler_xyz_matrix(euler_xyz_from_matrix(g));
        assert!(rotation_angle_between(g, back) < 1e-6);
    }

    #[test]
    fn row_vector_convention_is_the_transpose() {
        // Official: p' = ((p ⊙ s) · R) + t with row vectors.
        let p = Params {
            translation: DVec3::new(0.01, -0.02, 0.03),
            rotation: DVec3::new(0.2, 0.5, -0.7),
            scale: DVec3::new(0.9, 1.1, 1.05),
        };
        let x = Vec3::new(0.1, 0.02, -0.05);
        let r = euler_xyz_matrix(p.rotation);
        let q = p.scale * x.as_dvec3();
        // Row vector times R: component j is Σ_i q_i R_ij, i.e. Rᵀ q.
        let row: DVec3 = DVec3::new(
            (0..3).map(|i| q[i] * r.col(0)[i]).sum(),
            (0..3).map(|i| q[i] * r.col(1)[i]).sum(),
            (0..3).map(|i| q[i] * r.col(2)[i]).sum(),
        ) + p.translation;
        assert!((p.apply(Convention::RowVector, x).as_dvec3() - row).length() < 1e-7);
        let col = r * q + p.translation;
        assert!((p.apply(Convention::ColumnVector, x).as_dvec3() - col).length() < 1e-7);
        // A rotation of 90° about Z (rz = π/2): column form takes +X to +Y; the row form to −Y.
        let z90 = Params { rotation: DVec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2), ..Params::IDENTITY };
        assert!((z90.apply(Convention::ColumnVector, Vec3::X) - Vec3::Y).length() < 1e-6);
        assert!((z90.apply(Convention::RowVector, Vec3::X) + Vec3::Y).length() < 1e-6);
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn linear_derivatives_match_finite_differences() {
        let p = Params { rotation: DVec3::new(0.3, -0.4, 1.2), ..Params::IDENTITY };
        for conv in [Convention::RowVector, Convention::ColumnVector] {
            let d = p.linear_derivatives(conv);
            for j in 0..3 {
                // Each entry of the 3×3 linear part as a function of rotation angle j.
                for e in 0..9 {
                    let entry = |v: &[f64]| {
                        let mut q = p;
                        q.rotation[j] = v[0];
                        q.linear(conv).to_cols_array()[e]
                    };
                    let fd = crate::testing::central_difference(&entry, &[p.rotation[j]], 0, 1e-6);
                    assert!((fd - d[j].to_cols_array()[e]).abs() < 1e-8, "{conv:?} {j} entry {e}");
                }
            }
        }
    }

    #[test]
    fn from_values_rejects_bad_files() {
        assert!(Params::from_values(&[0.0; 8]).unwrap_err().to_string().contains("found 8"));
        let mut v = Params::IDENTITY.to_array().to_vec();
        v[2] = f64::NAN;
        assert!(Params::from_values(&v).unwrap_err().to_string().contains("entry 2"));
        v[2] = 0.0;
        v[7] = 0.0;
        assert!(Params::from_values(&v).unwrap_err().to_string().contains("scale is zero"));
        v[7] = 1.0;
        assert_eq!(Params::from_values(&v).unwrap(), Params::IDENTITY);
    }
}
