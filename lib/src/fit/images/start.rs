//! Where a foot is, from its masks alone: the pieces of an image fit's registration start,
//! so that the foot may stand anywhere in the cameras' view.
//!
//! - [`foreground_centre`]: the point nearest (least squares) to every camera's ray through
//!   its mask's foreground centroid — close to the foot's centroid.
//! - [`rotation_grid`]: orientations to try, XYZ Euler angles on a 30° grid.
//! - [`centroid_shift`]: the translation that moves the drawn silhouettes' centroids onto
//!   the masks' (linearised projection, least squares over the views).
//!
//! A visual hull (voxels carved by every mask) was tried first and dropped: from the
//! few views of one hemisphere that fitting uses, its cones reach far behind the foot, so
//! its centroid was 6 cm off and its principal axes matched no orientation of the foot
//! (measured on the demo network's feet: best start IoU 0.34 against 0.87 at the truth's
//! orientation). Scoring every orientation by the silhouette IoU itself works.

use glam::{DMat3, DVec2, DVec3};

use super::target::Mask;
use crate::error::{Error, Result};
use crate::register::params::euler_xyz_matrix;
use crate::render::{Camera, View};

/// The foreground centroid of a mask in NDC, and its pixel count.
fn centroid(view: &View, values: impl Iterator<Item = f64>, width: usize) -> (DVec2, f64) {
    let (mut sum, mut n) = (DVec2::ZERO, 0.0);
    for (k, v) in values.enumerate() {
        if v > 0.5 {
            sum += view.pixel_ndc(k % width, k / width);
            n += 1.0;
        }
    }
    (if n > 0.0 { sum / n } else { DVec2::ZERO }, n)
}

/// The point nearest to every camera's ray through its mask's foreground centroid (with one
/// camera: the point on its ray at the distance of its target point).
pub fn foreground_centre(cameras: &[Camera], masks: &[Mask]) -> Result<DVec3> {
    let (mut a, mut b) = (DMat3::ZERO, DVec3::ZERO);
    let mut first = None;
    for (c, m) in cameras.iter().zip(masks) {
        let v = c.view()?;
        let (ndc, n) = centroid(&v, m.values.iter().copied(), m.width);
        if n == 0.0 {
            return Err(Error::invalid_argument("a mask has no foreground"));
        }
        let d = v.ray(ndc);
        let p = DMat3::IDENTITY - DMat3::from_cols(d * d.x, d * d.y, d * d.z);
        a += p;
        b += p * v.eye;
        first.get_or_insert((v.eye, d, (DVec3::from(c.at) - v.eye).length()));
    }
    let (eye, d, dist) = first.ok_or_else(|| Error::invalid_argument("no cameras"))?;
    if cameras.len() >= 2 && a.determinant().abs() > 1e-9 {
        let c = a.inverse() * b;
        if c.is_finite() {
            return Ok(c);
        }
    }
    Ok(eye + d * dist)
}

/// Rotations to try: XYZ Euler angles every `step` degrees (rx, rz over the full turn, ry
/// over ±90°).
pub fn rotation_grid(step: f64) -> Vec<DMat3> {
    let k = (360.0 / step).round().max(1.0) as usize;
    let ky = (180.0 / step).round().max(1.0) as usize;
    let mut out = Vec::with_capacity(k * k * (ky + 1));
    for i in 0..k {
        for j in 0..=ky {
            for l in 0..k {
                let r = DVec3::new(i as f64 * step, -90.0 + j as f64 * step, l as f64 * step)
                    * (std::f64::consts::PI / 180.0);
                out.push(euler_xyz_matrix(r));
            }
        }
    }
    out
}

/// The world translation that moves a point at `at` (the drawn foot's centroid) so that the
/// drawn silhouettes' centroids land on the masks': the projection linearised at `at`, one
/// least-squares solve over the views. Zero where nothing is drawn.
pub fn centroid_shift(cameras: &[Camera], drawn: &[Vec<f32>], masks: &[Mask], at: DVec3) -> Result<DVec3> {
    let (mut a, mut b) = (DMat3::ZERO, DVec3::ZERO);
    for ((c, s), m) in cameras.iter().zip(drawn).zip(masks) {
        let v = c.view()?;
        let (have, n) = centroid(&v, s.iter().map(|&x| x as f64), m.width);
        let (want, nm) = centroid(&v, m.values.iter().copied(), m.width);
        if n == 0.0 || nm == 0.0 {
            continue;
        }
        let q = v.to_view(at);
        if q.z <= v.znear {
            continue;
        }
        // ∂ndc/∂X for ndc = f·(x/z, y/z).
        let jx = (v.x - v.z * (q.x / q.z)) * (v.focal / q.z);
        let jy = (v.y - v.z * (q.y / q.z)) * (v.focal / q.z);
        let r = want - have;
        a += DMat3::from_cols(jx * jx.x, jx * jx.y, jx * jx.z)
            + DMat3::from_cols(jy * jy.x, jy * jy.y, jy * jy.z);
        b += jx * r.x + jy * r.y;
    }
    if a.determinant().abs() < 1e-12 {
        // One view (or parallel ones): the least-norm shift in the image plane.
        let t = a + DMat3::IDENTITY * (a.x_axis.x + a.y_axis.y + a.z_axis.z + 1e-12) * 1e-6;
        return Ok(t.inverse() * b);
    }
    Ok(a.inverse() * b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;

    fn boxed(c: DVec3, e: DVec3) -> Mesh {
        let corners: Vec<glam::Vec3> = (0..8)
            .map(|k| {
                let s = DVec3::new([-1.0, 1.0][k & 1], [-1.0, 1.0][k >> 1 & 1], [-1.0, 1.0][k >> 2 & 1]);
                (c + s * e).as_vec3()
            })
            .collect();
        let faces = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        Mesh::new(corners, faces)
    }

    fn masks(mesh: &Mesh, cams: &[Camera]) -> Vec<Mask> {
        cams.iter().map(|cam| Mask::rendered(&mesh.positions, &mesh.faces, cam).unwrap()).collect()
    }

    /// The centroid rays of a box seen from five views meet within 1.5 cm of its centre (the
    /// silhouette centroid is not the projected centroid: measured 1.1 cm here), and the
    /// centroid shift from a box drawn 2 cm off brings it back to within 2 mm.
    #[test]
    fn the_centre_and_the_shift_find_a_box() {
        let (c, e) = (DVec3::new(0.03, -0.02, 0.01), DVec3::new(0.12, 0.04, 0.03));
        let truth = boxed(c, e);
        let cams = crate::render::camera::random_views(5, 96, 0.5, DVec3::ZERO, 3);
        let m = masks(&truth, &cams);
        let found = foreground_centre(&cams, &m).unwrap();
        assert!((found - c).length() < 0.015, "centre {found:?} vs {c:?}");
        let off = DVec3::new(0.02, 0.01, -0.015);
        let drawn: Vec<Vec<f32>> = masks(&boxed(c + off, e), &cams)
            .into_iter()
            .map(|m| m.values.iter().map(|&v| v as f32).collect())
            .collect();
        let shift = centroid_shift(&cams, &drawn, &m, c + off).unwrap();
        assert!((off + shift).length() < 0.002, "shift {shift:?} for an offset {off:?}");
    }

    #[test]
    fn the_rotation_grid_covers_every_orientation_within_its_step() {
        let grid = rotation_grid(30.0);
        // Any rotation is within ~30° of a grid rotation (here: 200 random ones).
        let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(7);
        use rand::Rng;
        for _ in 0..200 {
            let q = glam::DQuat::from_xyzw(
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
            )
            .normalize();
            let m = DMat3::from_quat(q);
            let best = grid
                .iter()
                .map(|g| crate::register::params::rotation_angle_between(*g, m))
                .fold(f64::MAX, f64::min);
            assert!(best.to_degrees() < 32.0, "{best}");
        }
    }
}
