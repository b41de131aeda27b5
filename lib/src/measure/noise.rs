//! How rough a surface is: how far its vertices lie from the surface smoothed. A scan
//! with noise of a few millimetres measures long girths (the tape, a convex hull of the
//! section, rides on the outermost bumps: σ 2–3 mm of Gaussian noise added 20–36 mm to a
//! ball girth) and can have its side misread, with nothing else to show it; this estimate
//! lets `find-measure` say so.
//!
//! The estimate compares the surface with itself smoothed: ten passes of Taubin's λ|μ
//! smoothing (λ = 0.5, μ = −0.53, uniform weights over the mesh's edges, on the surface with
//! coincident vertices joined, so a triangle soup has neighbours too) remove what varies from
//! vertex to vertex and keep the shape (Taubin's filter does not shrink it). The median
//! distance a vertex moves is a fixed share of the noise's σ ([`MEDIAN_SHARE`]), whatever σ,
//! from under the vertex spacing to well over it (where local plane fits tilt with the
//! noise and read low).
//!
//! A coarse mesh (a template of a few thousand faces) moves too, by its own shape: the
//! surface is called rough only when σ is over [`ROUGH`] and over [`ROUGH_SHARE`] of the
//! median edge length (which noise lengthens): on the demo scan's 1.1 mm edges noise of 1 mm
//! is told and of 0.5 mm not (`make measure-noise`); on the retail scans' 3.6 mm edges only
//! noise over about 1.6 mm would be.

use glam::DVec3;

use crate::mesh::Mesh;

/// The median distance a vertex moves under the smoothing, as a share of the noise σ
/// (the test's spheres of σ 0.5–3 mm on 1.6 mm edges read 0.97–1.03 σ with it).
pub const MEDIAN_SHARE: f64 = 0.59;
/// Noise over this (metres) is reported as a roughness that lengthens the girths.
pub const ROUGH: f64 = 0.0005;
/// … when it is also over this share of the median edge length (a coarse smooth mesh moves
/// by up to 0.35 of its edges' length under the smoothing: the FIND template at 1,000 and
/// 5,000 faces).
pub const ROUGH_SHARE: f64 = 0.45;
/// Passes of the smoothing.
const PASSES: usize = 10;

/// The surface's noise σ and its median edge length (metres). `None` for a mesh with no
/// edges.
pub fn surface_noise(mesh: &Mesh) -> Option<(f64, f64)> {
    let welded = crate::mesh::welded_topology(mesh);
    let (offsets, list) = crate::mesh::vertex_neighbours(&welded);
    let original: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    let ring = |v: usize| &list[offsets[v] as usize..offsets[v + 1] as usize];
    let used: Vec<usize> = (0..original.len()).filter(|&v| !ring(v).is_empty()).collect();
    if used.is_empty() {
        return None;
    }
    let mut p = original.clone();
    let mut next = p.clone();
    for _ in 0..PASSES {
        for factor in [0.5, -0.53] {
            for &v in &used {
                let nb = ring(v);
                let mean = nb.iter().map(|&n| p[n as usize]).sum::<DVec3>() / nb.len() as f64;
                next[v] = p[v] + factor * (mean - p[v]);
            }
            std::mem::swap(&mut p, &mut next);
        }
    }
    let mut moved: Vec<f64> = used.iter().map(|&v| p[v].distance(original[v])).collect();
    let mut edges: Vec<f64> = used
        .iter()
        .flat_map(|&v| ring(v).iter().filter(move |&&n| n as usize > v).map(move |&n| (v, n as usize)))
        .map(|(a, b)| original[a].distance(original[b]))
        .filter(|&d| d > 0.0)
        .collect();
    if edges.is_empty() {
        return None;
    }
    Some((median(&mut moved) / MEDIAN_SHARE, median(&mut edges)))
}

/// Whether noise `sigma` on a mesh of median edge `edge` is roughness worth a warning.
pub fn is_rough(sigma: f64, edge: f64) -> bool {
    sigma > ROUGH && sigma > ROUGH_SHARE * edge
}

fn median(v: &mut [f64]) -> f64 {
    let mid = v.len() / 2;
    v.select_nth_unstable_by(mid, f64::total_cmp);
    v[mid]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A sphere of 5 cm, vertices every ~1.5 mm, with Gaussian noise of σ along the normal.
    fn noisy_sphere(sigma: f64, seed: u64) -> Mesh {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut m = crate::shapes::cube_sphere(48);
        for p in &mut m.positions {
            let n = p.as_dvec3().normalize();
            *p = (n * (0.05 + sigma * crate::seed::normal(&mut rng))).as_vec3();
        }
        m
    }

    /// The estimate reads a smooth curved surface as (nearly) noiseless and a noisy one at
    /// its σ within 20 % (0.97–1.17 of it here), noise under the vertex spacing or over it; a coarse smooth mesh
    /// is not rough.
    #[test]
    fn the_estimate_reads_the_noise_not_the_curvature() {
        let (clean, edge) = surface_noise(&noisy_sphere(0.0, 1)).unwrap();
        assert!(clean < 2e-5, "a smooth sphere reads {clean} m");
        assert!((edge - 0.0015).abs() < 0.0005, "edge {edge}");
        for sigma in [0.0002, 0.0005, 0.001, 0.002, 0.003] {
            let (got, edge) = surface_noise(&noisy_sphere(sigma, 2)).unwrap();
            assert!((got / sigma - 1.0).abs() < 0.2, "σ {sigma}: read {got}");
            assert_eq!(is_rough(got, edge), sigma >= 0.001, "σ {sigma}: read {got}, edge {edge}");
        }
        let coarse = crate::shapes::foot(4);
        let (sigma, edge) = surface_noise(&coarse).unwrap();
        assert!(!is_rough(sigma, edge), "a coarse foot reads {sigma} m on {edge} m edges");
        assert_eq!(surface_noise(&Mesh::new(vec![glam::Vec3::ZERO; 3], vec![[0, 1, 2]])), None);
    }
}
