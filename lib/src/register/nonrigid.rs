//! Non-rigid registration with weak, nearest-point correspondences: a template already
//! placed on a scan (by [`super::register`]) is deformed onto the scan's surface, so that
//! every scan gets a mesh with the template's vertices and faces — the correspondences a
//! PCA shape model is built from (`crate::pca`). FIND's PCA baseline was built from
//! FoldingNet correspondences, which are not available here; this is the classic
//! alternative (an ICP-like non-rigid fit, as in Amberg et al. 2007 or the deformation
//! stage of a 3DMM pipeline), with its stiffness relaxed over the iterations.
//!
//! Each iteration: every template vertex is pulled to its closest point on the scan's surface
//! (exact closest point, [`crate::geometry::TriangleBvh`]; the worst `trim` fraction of those
//! pulls is dropped for partial scans), and every scan sample pulls its nearest template
//! vertex (so concave parts and toes the template does not reach are filled); the pulls are
//! averaged per vertex, reduced to their component along the vertex normal (by default:
//! see [`NonRigidOptions::tangential`]), smoothed over the template's edges (`passes` Jacobi steps of the
//! uniform Laplacian on the *displacements*, so the template's own detail is kept while the
//! motion stays smooth), and a `step` fraction is applied. The smoothing passes fall
//! geometrically from `stiff_passes` to `final_passes`: coarse first, then fine.

use crate::error::{Error, Result};
use crate::geometry::overlap::{self, Role};
use crate::geometry::{PointTree, TriangleBvh};
use crate::mesh::{vertex_neighbours, Mesh};
use glam::Vec3;
use rayon::prelude::*;

/// How [`deform`] runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonRigidOptions {
    /// Iterations. Default: 40.
    pub iterations: usize,
    /// Smoothing passes of the displacements at the first iteration. Default: 64.
    pub stiff_passes: usize,
    /// Smoothing passes at the last iteration. Default: 2.
    pub final_passes: usize,
    /// Fraction of the averaged, smoothed pull applied per iteration. Default: 0.7.
    pub step: f32,
    /// Scan surface samples that pull their nearest template vertex. Default: 20,000.
    pub scan_samples: usize,
    /// The fraction of template→scan pulls (the longest) dropped: 0 for a whole scan,
    /// e.g. 0.05 for a partial one. Default: 0.
    pub trim: f32,
    /// Weight of each pull's tangential part (0: vertices move along their normals only).
    /// Nearest-point pulls have tangential parts of up to half an edge that do not cancel,
    /// and smoothed over the surface they slide the template coherently (4 mm on a foot of
    /// 8 mm edges after 30 iterations, measured); along the normals the correspondence stays
    /// where the rigid registration put it. Default: 0.
    pub tangential: f32,
    /// Compare only where the scan has surface ([`crate::geometry::overlap`]): a template
    /// vertex whose closest scan point lies on a cap or a rim is not pulled, nor is one on
    /// the template's own cap, and scan samples on a cap pull nothing. Off, every vertex
    /// is pulled onto the scan (a whole scan). Default: off.
    pub partial: bool,
    /// Seed of the scan samples.
    pub seed: u64,
}

impl Default for NonRigidOptions {
    fn default() -> Self {
        NonRigidOptions {
            iterations: 40,
            stiff_passes: 64,
            final_passes: 2,
            step: 0.7,
            scan_samples: 20_000,
            trim: 0.0,
            tangential: 0.0,
            partial: false,
            seed: 0,
        }
    }
}

/// `passes` Jacobi steps of uniform Laplacian smoothing of the per-vertex vectors `u`:
/// each step replaces a vector by the mean of itself and its neighbours.
pub fn smooth_field(u: &mut Vec<Vec3>, neighbours: &(Vec<u32>, Vec<u32>), passes: usize) {
    let (off, list) = neighbours;
    let mut next = vec![Vec3::ZERO; u.len()];
    for _ in 0..passes {
        next.par_iter_mut().enumerate().for_each(|(v, out)| {
            let nb = &list[off[v] as usize..off[v + 1] as usize];
            let s: Vec3 = nb.iter().map(|&j| u[j as usize]).sum();
            *out = (u[v] + s) / (1 + nb.len()) as f32;
        });
        std::mem::swap(u, &mut next);
    }
}

/// The template's vertices deformed onto `scan` (both in one frame: the template already
/// registered), faces unchanged. Fails for a scan or template without faces or area.
pub fn deform(template: &Mesh, scan: &Mesh, options: &NonRigidOptions) -> Result<Vec<Vec3>> {
    if template.faces.is_empty() || scan.faces.is_empty() {
        return Err(Error::invalid_data("non-rigid registration needs two triangle meshes"));
    }
    if !((0.0..1.0).contains(&options.trim) && options.step > 0.0 && options.step <= 1.0) {
        return Err(Error::invalid_argument(format!(
            "non-rigid registration: trim {} must be in [0, 1) and step {} in (0, 1]",
            options.trim, options.step
        )));
    }
    let bvh = TriangleBvh::new(scan);
    let drawn = scan.sample_surface(options.scan_samples.max(1), options.seed);
    let mut samples = drawn.positions(&scan.positions, &scan.faces);
    // Which pulls count (see NonRigidOptions::partial): by the roles of the scan's faces (a
    // sample on a cap pulls nothing, so it is not kept), and of the template's vertices
    // (one on a cap face of its own is unseen).
    let mut vertex_unseen = vec![false; template.vertex_count()];
    let scan_roles = options.partial.then(|| overlap::face_roles(scan));
    if let Some(roles) = &scan_roles {
        let mut kept = drawn.face.iter().map(|&f| roles[f as usize] != Role::Unseen);
        samples.retain(|_| kept.next().unwrap_or(false));
        for (t, r) in template.faces.iter().zip(overlap::face_roles(template)) {
            if r == Role::Unseen {
                t.iter().for_each(|&v| vertex_unseen[v as usize] = true);
            }
        }
    }
    if samples.is_empty() {
        return Err(Error::invalid_data("the scan has no surface area (outside a cap) to deform onto"));
    }
    let neighbours = vertex_neighbours(template);
    let mut x = template.positions.clone();
    let n = options.iterations.max(1);
    for it in 0..options.iterations {
        // Forward pulls: each vertex to its closest point on the scan.
        let forward: Vec<(Vec3, f32)> = x
            .par_iter()
            .enumerate()
            .map(|(v, &p)| match bvh.closest_point(p) {
                Some(h)
                    if !vertex_unseen[v]
                        && scan_roles.as_ref().is_none_or(|r| r[h.face as usize] == Role::Surface) =>
                {
                    (h.point - p, h.distance_sq)
                }
                _ => (Vec3::ZERO, f32::INFINITY),
            })
            .collect();
        let keep =
            crate::geometry::kept_by_distance(&forward.iter().map(|f| f.1).collect::<Vec<_>>(), options.trim);
        let mut pull = vec![Vec3::ZERO; x.len()];
        let mut weight = vec![0f32; x.len()];
        for (v, (d, d2)) in forward.iter().enumerate() {
            if keep[v] && d2.is_finite() {
                pull[v] += *d;
                weight[v] += 1.0;
            }
        }
        // Backward pulls: each scan sample on its nearest template vertex.
        let tree = PointTree::new(&x)?;
        let near = tree.nearest_all(&samples);
        for (s, &v) in samples.iter().zip(&near.index).filter(|(_, &v)| !vertex_unseen[v as usize]) {
            pull[v as usize] += *s - x[v as usize];
            weight[v as usize] += 1.0;
        }
        let mut u: Vec<Vec3> =
            pull.iter().zip(&weight).map(|(p, &w)| if w > 0.0 { *p / w } else { Vec3::ZERO }).collect();
        if options.tangential < 1.0 {
            let normals = Mesh::new(x.clone(), template.faces.clone()).compute_vertex_normals();
            for (d, nrm) in u.iter_mut().zip(&normals) {
                let along = nrm * d.dot(*nrm);
                *d = along + (*d - along) * options.tangential;
            }
        }
        let t = if n > 1 { it as f64 / (n - 1) as f64 } else { 1.0 };
        let passes =
            (options.stiff_passes.max(1) as f64).powf(1.0 - t) * (options.final_passes.max(1) as f64).powf(t);
        smooth_field(&mut u, &neighbours, passes.round() as usize);
        for (p, d) in x.iter_mut().zip(&u) {
            *p += *d * options.step;
        }
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sphere_deforms_onto_an_ellipsoid() {
        // The unit sphere (radius 5 cm) onto an ellipsoid 6 × 5 × 4 cm: the deformed vertices
        // lie on the ellipsoid's surface, and the surface is covered from both sides.
        let mut template = crate::shapes::cube_sphere(16);
        template.positions.iter_mut().for_each(|p| *p *= 0.05);
        let mut scan = crate::shapes::cube_sphere(40);
        scan.positions.iter_mut().for_each(|p| *p *= Vec3::new(0.06, 0.05, 0.04));
        let x = deform(&template, &scan, &NonRigidOptions::default()).unwrap();
        let on = |p: Vec3| ((p / Vec3::new(0.06, 0.05, 0.04)).length() - 1.0).abs();
        let worst = x.iter().map(|&p| on(p)).fold(0.0f32, f32::max);
        assert!(worst < 0.01, "a vertex is {worst} (relative) off the ellipsoid");
        let mut moved = template.clone();
        moved.positions = x;
        let r = crate::geometry::hausdorff(
            &scan,
            &moved,
            &crate::geometry::HausdorffOptions { sample_vertices: true, face_samples: 0, seed: 0 },
        );
        assert!(r.a_to_b.max < 0.002, "the ellipsoid is not covered: {:?}", r.a_to_b);
        // The mesh stays a mesh: no face flips (every normal still points away from the centre).
        let flipped = (0..moved.face_count())
            .filter(|&f| {
                let [a, b, c] = moved.triangle(f);
                (b - a).cross(c - a).dot(a + b + c) <= 0.0
            })
            .count();
        assert_eq!(flipped, 0);
    }

    /// A sphere (5 cm) onto the same sphere cut flat at z = 3 cm and closed there, its cap
    /// marked: by default the template's top is pulled down onto the cap (a squashed foot);
    /// compared only where the scan has surface, it stays round above the cut while every
    /// vertex below it lies on the scan.
    #[test]
    fn a_partial_deform_leaves_what_the_scan_lacks_alone() {
        let mut template = crate::shapes::cube_sphere(16);
        template.positions.iter_mut().for_each(|p| *p *= 0.05);
        let mut scan = crate::shapes::cube_sphere(40);
        scan.positions.iter_mut().for_each(|p| {
            *p *= 0.05;
            p.z = p.z.min(0.03);
        });
        let cap: Vec<bool> = (0..scan.face_count())
            .map(|f| scan.triangle(f).iter().all(|p| (p.z - 0.03).abs() < 1e-6))
            .collect();
        assert!(cap.iter().filter(|&&c| c).count() > 50);
        scan.set_face_mask(crate::mesh::CAP_ATTRIBUTE, &cap);
        let top = |x: &[Vec3]| x.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let whole = deform(&template, &scan, &NonRigidOptions::default()).unwrap();
        assert!(top(&whole) < 0.032, "the whole deform leaves the top at {}", top(&whole));
        let o = NonRigidOptions { partial: true, ..Default::default() };
        let partial = deform(&template, &scan, &o).unwrap();
        assert!(top(&partial) > 0.047, "the partial deform pulled the top to {}", top(&partial));
        let below =
            partial.iter().filter(|p| p.z < 0.02).map(|p| (p.length() - 0.05).abs()).fold(0.0, f32::max);
        assert!(below < 5e-4, "a vertex below the cut is {below} m off the sphere");
    }

    #[test]
    fn neighbours_and_smoothing() {
        let m = crate::shapes::grid(3, 0.0);
        let (off, list) = vertex_neighbours(&m);
        assert_eq!(off.len(), m.vertex_count() + 1);
        assert_eq!(list.len(), 2 * crate::mesh::EdgeMap::new(&m).len());
        // Smoothing keeps a constant field and shrinks a spike.
        let mut u = vec![Vec3::X; m.vertex_count()];
        smooth_field(&mut u, &(off.clone(), list.clone()), 5);
        assert!(u.iter().all(|v| (*v - Vec3::X).length() < 1e-6));
        let mut s = vec![Vec3::ZERO; m.vertex_count()];
        s[5] = Vec3::Z;
        smooth_field(&mut s, &(off, list), 3);
        assert!(s[5].z < 0.5 && s.iter().map(|v| v.z).sum::<f32>() > 0.3);
    }
}
