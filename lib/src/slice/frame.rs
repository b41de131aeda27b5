//! The canonical frame of a sliced foot, as the FIND template uses it: metres, +Z along the
//! slice plane's normal (away from the foot, up the leg), +X from heel to toes (the long
//! axis of the foot's lower part seen along the leg, pointing the way of the vector from the
//! plane's centre to the foot's centroid: [`crate::foot::axis`]), +Y = Z × X (right-handed).

use super::plane::Plane;
use crate::error::{Error, Result};
pub use crate::geometry::frame::Frame;
use crate::mesh::Mesh;
use glam::{DMat3, DVec3};

/// The rotation of the canonical frame for `mesh` sliced by `plane` (normal away from the
/// foot), with the plane's centre at the origin: Z is the normal, X the long axis of the
/// lower part of the faces on the foot side ([`crate::foot::axis::long_axis`]), pointing
/// along the projection onto the plane of the vector from the plane's centre to their
/// area-weighted centroid (that projection itself when the part is not elongated). Fails when that vector is (nearly) along the normal, so that
/// heel and toes cannot be told apart.
pub fn plane_frame(mesh: &Mesh, plane: &Plane) -> Result<Frame> {
    let z = plane.normal;
    let mut total = 0.0;
    let mut sum = DVec3::ZERO;
    let mut below = Vec::new();
    for f in 0..mesh.faces.len() {
        let [a, b, c] = mesh.triangle(f).map(|p| p.as_dvec3());
        let m = (a + b + c) / 3.0;
        if plane.distance(m) < 0.0 {
            let w = 0.5 * (b - a).cross(c - a).length();
            total += w;
            sum += w * m;
            below.push((m, w));
        }
    }
    if total <= 0.0 {
        return Err(Error::invalid_data("no surface lies on the foot side of the slice plane")
            .with_fix("check the plane's normal: it points away from the foot"));
    }
    let centroid = sum / total;
    let d = centroid - plane.point;
    let along = d - d.dot(z) * z;
    if along.length() <= 1e-3 * d.length().max(1e-12) {
        return Err(Error::invalid_data(
            "the foot's centroid lies straight below the slice plane's centre: cannot tell heel from toes",
        )
        .with_fix("check that the mesh is a foot cut at the shin"));
    }
    let x = crate::foot::axis::long_axis(&below, z, along).unwrap_or(along.normalize());
    let y = z.cross(x);
    let rotation = DMat3::from_cols(x, y, z).transpose();
    Ok(Frame { rotation, translation: -(rotation * plane.point) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_maps_plane_to_xy_and_centroid_to_plus_x() {
        // A tetrahedron-ish foot below a tilted plane.
        let n = DVec3::new(0.2, 0.1, 1.0).normalize();
        let plane = Plane::new(DVec3::new(0.1, 0.2, 0.3), n).unwrap();
        let toe = plane.point - 0.1 * n + 0.2 * n.any_orthonormal_vector();
        let m = Mesh::new(
            vec![plane.point.as_vec3(), toe.as_vec3(), (toe - 0.05 * n).as_vec3()],
            vec![[0, 1, 2]],
        );
        let f = plane_frame(&m, &plane).unwrap();
        assert!(f.apply(plane.point).length() < 1e-12);
        assert!((f.rotation * n - DVec3::Z).length() < 1e-12);
        let t = f.apply(toe);
        assert!(t.x > 0.199 && t.y.abs() < 1e-6, "{t:?}");
        assert!((f.rotation.determinant() - 1.0).abs() < 1e-12);
        let q = f.matrix().transform_point3(toe);
        assert!((q - t).length() < 1e-12);
    }
}
