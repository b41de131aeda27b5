//! Meshing an implicit surface: marching tetrahedra on a regular grid (each cube split into
//! the six Kuhn tetrahedra around its main diagonal), evaluated only in a narrow band.
//!
//! Hand-written rather than a crate: the surface-nets and marching-cubes crates give no
//! manifold guarantee where a cell holds two sheets (between two toes 1–2 mm apart), while
//! marching tetrahedra on a consistent tetrahedralisation always yields a closed 2-manifold
//! when no grid value is exactly zero. It makes about twice as many (and less regular)
//! triangles as marching cubes; the QEM decimation that follows brings the count to the
//! target and evens the triangles out.

use crate::mesh::Mesh;
use glam::Vec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// Cells per side of a culling block.
const BLOCK: usize = 4;

/// A regular grid.
#[derive(Debug, Clone, Copy)]
pub struct Grid {
    /// Position of grid point (0, 0, 0).
    pub origin: Vec3,
    /// Spacing, metres.
    pub h: f32,
    /// Points along x, y, z.
    pub n: [usize; 3],
}

/// Samples `f` on the grid, exactly within a band around its zero set and by the sign of a
/// block's centre value elsewhere (`f` must be roughly 1-Lipschitz, like a signed distance).
pub fn sample(grid: &Grid, f: &(dyn Fn(Vec3) -> f32 + Sync)) -> Vec<f32> {
    let [nx, ny, nz] = grid.n;
    let h = grid.h;
    let (bx, by, bz) = (nx.div_ceil(BLOCK), ny.div_ceil(BLOCK), nz.div_ceil(BLOCK));
    let radius = (BLOCK as f32) * h * 0.5 * 3f32.sqrt();
    // Block centre values.
    let centres: Vec<f32> = (0..bx * by * bz)
        .into_par_iter()
        .map(|b| {
            let (i, j, k) = (b % bx, (b / bx) % by, b / (bx * by));
            let c = grid.origin
                + Vec3::new((i * BLOCK) as f32 + 2.0, (j * BLOCK) as f32 + 2.0, (k * BLOCK) as f32 + 2.0) * h;
            f(c)
        })
        .collect();
    let near: Vec<bool> = centres.iter().map(|&d| d.abs() <= 1.6 * radius + 2.0 * h).collect();
    let mut values = vec![0f32; nx * ny * nz];
    values.par_chunks_mut(nx * ny).enumerate().for_each(|(k, slab)| {
        let kb = (k / BLOCK).min(bz - 1);
        for j in 0..ny {
            let jb = (j / BLOCK).min(by - 1);
            for i in 0..nx {
                let ib = (i / BLOCK).min(bx - 1);
                let b = ib + bx * (jb + by * kb);
                // A point on a block's far face belongs to two blocks: evaluate it when
                // either of its neighbours is near.
                let mut is_near = near[b];
                if !is_near && i % BLOCK == 0 && ib > 0 {
                    is_near |= near[b - 1];
                }
                if !is_near && j % BLOCK == 0 && jb > 0 {
                    is_near |= near[b - bx];
                }
                if !is_near && k % BLOCK == 0 && kb > 0 {
                    is_near |= near[b - bx * by];
                }
                let v = if is_near {
                    f(grid.origin + Vec3::new(i as f32, j as f32, k as f32) * h)
                } else {
                    centres[b]
                };
                // No exact zeros: they would make degenerate, non-manifold pieces.
                slab[i + nx * j] = if v == 0.0 { 1e-9 } else { v };
            }
        }
    });
    values
}

/// Kuhn tetrahedra of the unit cube as corner indices (bit 0 = x, bit 1 = y, bit 2 = z).
const TETS: [[usize; 4]; 6] =
    [[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]];

/// Extracts the zero set of sampled `values` (negative inside) as a closed, outward
/// oriented triangle mesh.
pub fn extract(grid: &Grid, values: &[f32]) -> Mesh {
    let [nx, ny, nz] = grid.n;
    let idx = |i: usize, j: usize, k: usize| i + nx * (j + ny * k);
    let mut positions: Vec<Vec3> = Vec::new();
    let mut faces: Vec<[u32; 3]> = Vec::new();
    let mut edges: HashMap<u64, u32> = HashMap::new();
    let point = |g: usize| -> Vec3 {
        let (i, j, k) = (g % nx, (g / nx) % ny, g / (nx * ny));
        grid.origin + Vec3::new(i as f32, j as f32, k as f32) * grid.h
    };
    for k in 0..nz - 1 {
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                let mut g = [0usize; 8];
                let mut inside = 0u8;
                for c in 0..8 {
                    g[c] = idx(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
                    if values[g[c]] < 0.0 {
                        inside |= 1 << c;
                    }
                }
                if inside == 0 || inside == 0xff {
                    continue;
                }
                for tet in TETS {
                    let ids = [g[tet[0]], g[tet[1]], g[tet[2]], g[tet[3]]];
                    let neg: Vec<usize> = ids.iter().copied().filter(|&v| values[v] < 0.0).collect();
                    let pos: Vec<usize> = ids.iter().copied().filter(|&v| values[v] >= 0.0).collect();
                    if neg.is_empty() || pos.is_empty() {
                        continue;
                    }
                    let mut vert = |a: usize, b: usize| -> u32 {
                        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                        let key = (lo as u64) * 8 + edge_dir(hi - lo, nx, ny) as u64;
                        *edges.entry(key).or_insert_with(|| {
                            let (va, vb) = (values[a], values[b]);
                            let t = va / (va - vb);
                            positions.push(point(a).lerp(point(b), t));
                            (positions.len() - 1) as u32
                        })
                    };
                    // Outward: from the inside corners towards the outside ones.
                    let cin = neg.iter().map(|&v| point(v)).sum::<Vec3>() / neg.len() as f32;
                    let cout = pos.iter().map(|&v| point(v)).sum::<Vec3>() / pos.len() as f32;
                    let out_dir = cout - cin;
                    let emit = |tri: [u32; 3], positions: &Vec<Vec3>, faces: &mut Vec<[u32; 3]>| {
                        let [a, b, c] = tri.map(|v| positions[v as usize]);
                        if (b - a).cross(c - a).dot(out_dir) < 0.0 {
                            faces.push([tri[0], tri[2], tri[1]]);
                        } else {
                            faces.push(tri);
                        }
                    };
                    match neg.len() {
                        1 => {
                            let t = [vert(neg[0], pos[0]), vert(neg[0], pos[1]), vert(neg[0], pos[2])];
                            emit(t, &positions, &mut faces);
                        }
                        3 => {
                            let t = [vert(pos[0], neg[0]), vert(pos[0], neg[1]), vert(pos[0], neg[2])];
                            emit(t, &positions, &mut faces);
                        }
                        _ => {
                            // A quad: n0p0, n0p1, n1p1, n1p0.
                            let a = vert(neg[0], pos[0]);
                            let b = vert(neg[0], pos[1]);
                            let c = vert(neg[1], pos[1]);
                            let d = vert(neg[1], pos[0]);
                            emit([a, b, c], &positions, &mut faces);
                            emit([a, c, d], &positions, &mut faces);
                        }
                    }
                }
            }
        }
    }
    Mesh::new(positions, faces)
}

/// Which of the seven positive grid directions an index difference is.
#[inline]
fn edge_dir(d: usize, nx: usize, ny: usize) -> u8 {
    let (x, y, z) = (1, nx, nx * ny);
    match d {
        _ if d == x => 1,
        _ if d == y => 2,
        _ if d == x + y => 3,
        _ if d == z => 4,
        _ if d == z + x => 5,
        _ if d == z + y => 6,
        _ => 7,
    }
}

/// Drops zero-area faces and welds nothing else; returns the mesh unchanged in topology.
pub fn drop_degenerate(mesh: &mut Mesh) {
    let keep: Vec<bool> = (0..mesh.faces.len())
        .map(|f| {
            let [a, b, c] = mesh.faces[f];
            a != b && b != c && a != c
        })
        .collect();
    mesh.retain_faces(&keep);
}
