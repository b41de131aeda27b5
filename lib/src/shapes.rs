//! Procedural meshes for demos, tests and benchmarks, built in code so that no fixture
//! file is needed.
//!
//! - [`cube_sphere`]: a closed genus-0 sphere of any resolution (`12·n²` faces), with six
//!   UV charts (one per cube face), so it has texture seams;
//! - [`foot`]: that sphere shaped like a sliced foot in the FIND frame (metres, +X heel→toe,
//!   +Z up), with a flat cap at the top marked as the `cap` face mask, a `sole` mask,
//!   vertex colours and named keypoints;
//! - [`grid`]: an open square sheet (one boundary loop);
//! - [`torus`]: a closed genus-1 surface;
//! - [`raw_scan`]: the foot as a scanner leaves it: open at the ankle (no cap), placed
//!   with a seeded random rotation and translation, in millimetre-free metres.

use crate::mesh::{Mesh, Uvs, CAP_ATTRIBUTE};
use glam::{Vec2, Vec3};

/// A unit sphere made by projecting an `n × n` grid on each face of a cube: `6(n+1)²`
/// grid points welded to `6n² + 2` vertices and `12n²` faces. Each cube face is one UV
/// chart in a 3 × 2 atlas, so the twelve cube edges are texture seams.
pub fn cube_sphere(n: usize) -> Mesh {
    assert!(n >= 1, "cube_sphere needs n >= 1");
    // Cube faces as (origin, u axis, v axis), each pointing outward with u × v.
    let faces: [(Vec3, Vec3, Vec3); 6] = [
        (Vec3::new(1.0, -1.0, -1.0), Vec3::Y, Vec3::Z),
        (Vec3::new(-1.0, 1.0, -1.0), -Vec3::Y, Vec3::Z),
        (Vec3::new(-1.0, 1.0, -1.0), Vec3::X, -Vec3::Y),
        (Vec3::new(-1.0, -1.0, 1.0), Vec3::X, Vec3::Y),
        (Vec3::new(-1.0, -1.0, -1.0), Vec3::X, Vec3::Z),
        (Vec3::new(1.0, 1.0, -1.0), -Vec3::X, Vec3::Z),
    ];
    let mut positions: Vec<Vec3> = Vec::new();
    let mut index = std::collections::HashMap::new();
    let mut tris = Vec::new();
    let mut uv_coords = Vec::new();
    let mut uv_tris = Vec::new();
    let key = |p: Vec3| -> [i64; 3] {
        let q = p * (n as f32);
        [q.x.round() as i64, q.y.round() as i64, q.z.round() as i64]
    };
    for (fi, &(o, u, v)) in faces.iter().enumerate() {
        let mut ids = vec![0u32; (n + 1) * (n + 1)];
        let base_uv = uv_coords.len() as u32;
        let (cx, cy) = ((fi % 3) as f32, (fi / 3) as f32);
        for j in 0..=n {
            for i in 0..=n {
                let p = o + u * (2.0 * i as f32 / n as f32) + v * (2.0 * j as f32 / n as f32);
                let id = *index.entry(key(p)).or_insert_with(|| {
                    positions.push(p);
                    (positions.len() - 1) as u32
                });
                ids[j * (n + 1) + i] = id;
                // A small margin keeps the charts apart in the atlas.
                let s = Vec2::new(i as f32 / n as f32, j as f32 / n as f32) * 0.9 + 0.05;
                uv_coords.push(Vec2::new((cx + s.x) / 3.0, (cy + s.y) / 2.0));
            }
        }
        for j in 0..n {
            for i in 0..n {
                let a = j * (n + 1) + i;
                let (b, c, d) = (a + 1, a + n + 2, a + n + 1);
                // Split along the diagonal that keeps the cube corners symmetric.
                let quad = [a, b, c, d];
                let split =
                    if (i < n / 2) == (j < n / 2) { [[0, 1, 2], [0, 2, 3]] } else { [[0, 1, 3], [1, 2, 3]] };
                for t in split {
                    let c3 = [quad[t[0]], quad[t[1]], quad[t[2]]];
                    tris.push([ids[c3[0]], ids[c3[1]], ids[c3[2]]]);
                    uv_tris.push([base_uv + c3[0] as u32, base_uv + c3[1] as u32, base_uv + c3[2] as u32]);
                }
            }
        }
    }
    // Project with the equal-angle map, which spreads the grid more evenly than normalising.
    for p in &mut positions {
        let q = *p;
        let s = Vec3::new(
            q.x * (1.0 - q.y * q.y / 2.0 - q.z * q.z / 2.0 + q.y * q.y * q.z * q.z / 3.0).max(0.0).sqrt(),
            q.y * (1.0 - q.z * q.z / 2.0 - q.x * q.x / 2.0 + q.z * q.z * q.x * q.x / 3.0).max(0.0).sqrt(),
            q.z * (1.0 - q.x * q.x / 2.0 - q.y * q.y / 2.0 + q.x * q.x * q.y * q.y / 3.0).max(0.0).sqrt(),
        );
        *p = s.normalize();
    }
    let mut m = Mesh::new(positions, tris);
    m.uvs = Some(Uvs { coords: uv_coords, faces: uv_tris });
    m
}

/// A foot-like closed surface of `12·n²` faces in the FIND frame: about 26 cm long
/// (heel at x ≈ −0.13 m, toes at x ≈ +0.13 m), with an ankle rising to a flat cap at
/// z = 0.09 m above the sole (z = 0 is the lowest point). It carries
/// - the `cap` face mask (faces on the flat top) and a `sole` face mask (faces facing down),
/// - vertex colours (a skin tone darkening towards the sole),
/// - keypoints `toe`, `heel`, `ankle`, and the cube-sphere's UVs with seams.
pub fn foot(n: usize) -> Mesh {
    let mut m = cube_sphere(n);
    const CAP_Z: f32 = 0.09;
    for p in &mut m.positions {
        let (u, y, z) = (p.x, p.y, p.z);
        let x = 0.13 * u;
        // Half-breadth: narrow heel, wide ball, rounded toes.
        let w =
            0.032 + 0.016 * (-((u - 0.45) / 0.35).powi(2)).exp() - 0.008 * (-((u + 0.9) / 0.3).powi(2)).exp();
        // Height: a low forefoot and a tall ankle over the heel.
        let h = 0.035 + 0.11 * (-((u + 0.45) / 0.32).powi(2)).exp();
        let mut zz = (z + 1.0) * 0.5 * h;
        // Medial arch: lift the sole on the +Y side around mid-foot.
        if z < 0.0 {
            zz += 0.012 * (-((u - 0.05) / 0.3).powi(2)).exp() * y.max(0.0) * (-z);
        }
        // Toe ridges across the front.
        if u > 0.65 {
            zz += 0.004 * (u - 0.65) / 0.35 * (y * 9.0).cos().abs() * (z + 1.0) * 0.5;
        }
        *p = Vec3::new(x, y * w, zz.min(CAP_Z));
    }
    let lowest = m.positions.iter().map(|p| p.z).fold(f32::INFINITY, f32::min);
    for p in &mut m.positions {
        p.z -= lowest;
    }
    let cap_z = CAP_Z - lowest;
    let cap: Vec<bool> =
        (0..m.faces.len()).map(|f| m.triangle(f).iter().all(|p| (p.z - cap_z).abs() < 1e-6)).collect();
    let sole: Vec<bool> = (0..m.faces.len()).map(|f| m.face_normal(f).z < -0.7).collect();
    m.set_face_mask(CAP_ATTRIBUTE, &cap);
    m.set_face_mask("sole", &sole);
    m.colors = Some(
        m.positions
            .iter()
            .map(|p| {
                let t = (p.z / cap_z).clamp(0.0, 1.0);
                Vec3::new(0.62 + 0.25 * t, 0.45 + 0.2 * t, 0.38 + 0.18 * t)
            })
            .collect(),
    );
    let argmax = |f: &dyn Fn(Vec3) -> f32| -> u32 {
        (0..m.positions.len()).max_by(|&a, &b| f(m.positions[a]).total_cmp(&f(m.positions[b]))).unwrap()
            as u32
    };
    let toe = argmax(&|p| p.x);
    let heel = argmax(&|p| -p.x + 0.5 * (-p.z));
    let ankle = argmax(&|p| p.z - 0.2 * p.x.abs());
    m.keypoints.insert("toe".into(), toe);
    m.keypoints.insert("heel".into(), heel);
    m.keypoints.insert("ankle".into(), ankle);
    m
}

/// An open `n × n` square sheet of side 1 in the XY plane: `(n+1)²` vertices, `2n²`
/// faces, one boundary loop of `4n` edges. `bump` lifts the centre into a smooth hill
/// of that height so decimation has curvature to keep.
pub fn grid(n: usize, bump: f32) -> Mesh {
    let mut p = Vec::with_capacity((n + 1) * (n + 1));
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
            let r2 = (x - 0.5).powi(2) + (y - 0.5).powi(2);
            p.push(Vec3::new(x, y, bump * (-r2 / 0.05).exp()));
        }
    }
    let w = (n + 1) as u32;
    let mut f = Vec::with_capacity(2 * n * n);
    for j in 0..n as u32 {
        for i in 0..n as u32 {
            let a = j * w + i;
            f.push([a, a + 1, a + w + 1]);
            f.push([a, a + w + 1, a + w]);
        }
    }
    Mesh::new(p, f)
}

/// A torus around +Z with major radius `r_major` and minor radius `r_minor`, `n` segments
/// around the axis and `m` around the tube: `n·m` vertices, `2·n·m` faces, genus 1.
pub fn torus(r_major: f32, r_minor: f32, n: usize, m: usize) -> Mesh {
    let mut p = Vec::with_capacity(n * m);
    for i in 0..n {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        for j in 0..m {
            let b = j as f32 / m as f32 * std::f32::consts::TAU;
            let r = r_major + r_minor * b.cos();
            p.push(Vec3::new(r * a.cos(), r * a.sin(), r_minor * b.sin()));
        }
    }
    let mut f = Vec::with_capacity(2 * n * m);
    for i in 0..n {
        for j in 0..m {
            let id = |i: usize, j: usize| ((i % n) * m + (j % m)) as u32;
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            f.push([a, b, c]);
            f.push([a, c, d]);
        }
    }
    Mesh::new(p, f)
}

/// The foot of [`foot`] as a raw scan: its cap faces removed (so it is open at the
/// ankle, as a scanner leaves a leg), then turned by a seeded random rotation and moved by
/// up to 5 cm. Returns the scan and the 4×4 matrix (column-major, column vectors) that
/// placed it, so tests and demos know where the canonical frame went.
pub fn raw_scan(n: usize, seed: u64) -> (Mesh, glam::Mat4) {
    use rand::{Rng, SeedableRng};
    let mut m = foot(n);
    let keep: Vec<bool> =
        m.face_mask(CAP_ATTRIBUTE).expect("foot has a cap mask").iter().map(|&c| !c).collect();
    m.retain_faces(&keep);
    m.face_attributes.remove(CAP_ATTRIBUTE);
    m.remove_unreferenced_vertices();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    // A uniformly random rotation from a random unit quaternion.
    let q = loop {
        let v = glam::Vec4::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let l = v.length();
        if l > 1e-3 && l <= 1.0 {
            break glam::Quat::from_vec4(v / l);
        }
    };
    let t = Vec3::new(
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.05..0.05),
    );
    let placement = glam::Mat4::from_rotation_translation(q, t);
    for p in &mut m.positions {
        *p = placement.transform_point3(*p);
    }
    m.update_normals();
    (m, placement)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Topology;

    #[test]
    fn cube_sphere_is_a_closed_sphere_with_seams() {
        for n in [1, 2, 5, 8] {
            let m = cube_sphere(n);
            assert_eq!(m.face_count(), 12 * n * n);
            assert_eq!(m.vertex_count(), 6 * n * n + 2);
            let t = Topology::of(&m);
            assert!(t.is_watertight(), "n = {n}: {t:?}");
            assert_eq!(t.euler_characteristic(&m), 2);
            assert!(m.volume() > 0.0);
            m.validate().unwrap();
            // Seams: some vertex has more than one UV.
            let uv = m.uvs.as_ref().unwrap();
            assert_eq!(uv.coords.len(), 6 * (n + 1) * (n + 1));
        }
    }

    #[test]
    fn foot_is_closed_foot_sized_and_has_a_flat_cap() {
        let m = foot(24);
        let t = Topology::of(&m);
        assert!(t.is_watertight());
        let (lo, hi) = m.bounds().unwrap();
        assert!((lo.z).abs() < 1e-6);
        assert!((hi.x - lo.x - 0.26).abs() < 0.01, "length {}", hi.x - lo.x);
        let cap = m.face_mask(CAP_ATTRIBUTE).unwrap();
        let n_cap = cap.iter().filter(|&&c| c).count();
        assert!(n_cap > 20, "cap faces {n_cap}");
        for (f, &c) in cap.iter().enumerate() {
            if c {
                assert!(m.face_normal(f).z > 0.999);
            }
        }
        assert!(m.volume() > 0.0);
        m.validate().unwrap();
    }

    #[test]
    fn raw_scan_is_open_at_the_ankle_and_placed_rigidly() {
        let (scan, placement) = raw_scan(16, 3);
        let t = Topology::of(&scan);
        assert_eq!(t.boundary_loops.len(), 1);
        assert!(t.is_manifold());
        // A rigid placement keeps the area; undoing it gives back the foot's vertices.
        let f = foot(16);
        let keep = f.face_mask(CAP_ATTRIBUTE).unwrap();
        let open_area: f64 = (0..f.face_count()).filter(|&i| !keep[i]).map(|i| f.face_area(i) as f64).sum();
        assert!((scan.area() - open_area).abs() < 1e-6 * open_area);
        let back = placement.inverse().transform_point3(scan.positions[0]);
        assert!(f.positions.iter().any(|p| (*p - back).length() < 1e-5));
        assert_eq!(raw_scan(16, 3).0.positions, scan.positions);
    }

    #[test]
    fn grid_and_torus_topology() {
        let g = grid(4, 0.1);
        let t = Topology::of(&g);
        assert_eq!(t.boundary_loops.len(), 1);
        assert_eq!(t.boundary_loops[0].len(), 16);
        let tor = torus(1.0, 0.3, 12, 8);
        let t = Topology::of(&tor);
        assert!(t.is_watertight());
        assert_eq!(t.euler_characteristic(&tor), 0);
    }
}
