//! Face and vertex normals.

use super::Mesh;
use glam::Vec3;

impl Mesh {
    /// Unit normal of face `f` (zero for a degenerate face).
    pub fn face_normal(&self, f: usize) -> Vec3 {
        let [a, b, c] = self.triangle(f);
        (b - a).cross(c - a).normalize_or_zero()
    }

    /// Area-weighted vertex normals (the sum of the unnormalised face normals around each
    /// vertex, normalised), as trimesh and MeshLab compute them by default.
    pub fn compute_vertex_normals(&self) -> Vec<Vec3> {
        let mut n = vec![Vec3::ZERO; self.positions.len()];
        for t in &self.faces {
            let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
            let w = (self.positions[b] - self.positions[a]).cross(self.positions[c] - self.positions[a]);
            n[a] += w;
            n[b] += w;
            n[c] += w;
        }
        n.iter_mut().for_each(|v| *v = v.normalize_or_zero());
        n
    }

    /// Sets `normals` to [`Mesh::compute_vertex_normals`].
    pub fn update_normals(&mut self) {
        self.normals = Some(self.compute_vertex_normals());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_of_a_flat_square_point_up() {
        let m = Mesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
            vec![[0, 1, 2], [0, 2, 3]],
        );
        for n in m.compute_vertex_normals() {
            assert!((n - Vec3::Z).length() < 1e-6);
        }
        assert_eq!(m.face_normal(1), Vec3::Z);
    }
}
