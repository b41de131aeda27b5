//! A rigid transform from input coordinates to a canonical frame: the one type for it
//! (slicing and the foot frame found from geometry both produce one).

use crate::mesh::Mesh;
use glam::{DMat3, DMat4, DVec3};

/// A rigid transform `p ↦ R p + t` from input coordinates to canonical ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// The rotation; its rows are the canonical X, Y and Z axes in input coordinates.
    pub rotation: DMat3,
    /// The translation applied after the rotation.
    pub translation: DVec3,
}

impl Frame {
    /// The identity.
    pub const IDENTITY: Frame = Frame { rotation: DMat3::IDENTITY, translation: DVec3::ZERO };

    /// Maps a point.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    /// The 4×4 homogeneous matrix (column vectors: `q = M p`).
    pub fn matrix(&self) -> DMat4 {
        DMat4::from_cols(
            self.rotation.x_axis.extend(0.0),
            self.rotation.y_axis.extend(0.0),
            self.rotation.z_axis.extend(0.0),
            self.translation.extend(1.0),
        )
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Frame {
        let r = self.rotation.transpose();
        Frame { rotation: r, translation: -(r * self.translation) }
    }

    /// This transform followed by a translation by `d`.
    pub fn then_translate(&self, d: DVec3) -> Frame {
        Frame { rotation: self.rotation, translation: self.translation + d }
    }

    /// Moves a mesh's positions (and rotates its normals) into this frame.
    pub fn transform_mesh(&self, mesh: &mut Mesh) {
        for p in &mut mesh.positions {
            *p = self.apply(p.as_dvec3()).as_vec3();
        }
        if let Some(n) = &mut mesh.normals {
            for v in n.iter_mut() {
                *v = (self.rotation * v.as_dvec3()).normalize_or_zero().as_vec3();
            }
        }
    }
}
