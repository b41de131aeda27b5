//! A FIND-style template from the generator: the template identity (the dimensions of the
//! real FIND template's foot) in the T-pose, noise-free, in the canonical frame, sliced like
//! the scans (`find-slice --from heel` at the scans' height) and capped, at an exact face
//! count, with the `cap` and `sole` face masks and the 12 keypoints — a foot with five toes
//! that `find-train` can deform (`find-synth --template`).

use rand::SeedableRng;

use super::{scan, template_identity, texture::sample_texture, Placement, Pose, ScanOptions};
use crate::error::{Error, Result};
use crate::mesh::{Mesh, CAP_ATTRIBUTE};
use crate::remesh::{decimate, DecimateOptions};
use crate::slice::{slice, HeightFrom, SliceOptions};

/// The face attribute of the sole mask (FIND's `templ_sole_faces.npy`).
pub const SOLE_ATTRIBUTE: &str = "sole";

/// A sole face: its normal points down by more than this cosine…
const SOLE_COS: f32 = 0.5;
/// …and its centroid is at most this far above the lowest point (metres).
const SOLE_HEIGHT: f32 = 0.015;

/// The template at `faces` faces (at least 500), sliced `height` metres above the heel's
/// lowest point. Deterministic: the same arguments give the same mesh.
pub fn template(faces: usize, height: f64) -> Result<Mesh> {
    if !(500..=1_000_000).contains(&faces) {
        return Err(Error::invalid_argument(format!("{faces} template faces is outside 500–1,000,000"))
            .with_fix("ask for --faces between 500 and 1000000"));
    }
    // Meshed finer than asked (the slice removes the leg), then decimated to the count.
    let options = ScanOptions {
        faces: (3 * faces).max(4000),
        texture_size: Some(16),
        cut_height: (0.15, 0.15),
        cut_tilt_deg: 0.0,
        noise: (0.0, 0.0),
        max_holes: 0,
        placement: Placement::Canonical,
        ..ScanOptions::default()
    };
    let texture = sample_texture(&mut rand::rngs::StdRng::seed_from_u64(0));
    let s = scan(&template_identity(), &texture, &Pose::t_pose(), &options, 0)?;
    let mut raw = s.mesh;
    raw.texture = None;
    raw.uvs = None;
    raw.colors = None;
    let sliced = slice(
        &raw,
        &SliceOptions { height: Some(height), from: HeightFrom::Heel, ..SliceOptions::default() },
    )?;
    let mut mesh =
        decimate(&sliced.mesh, &DecimateOptions { target_faces: faces, ..DecimateOptions::default() })?.mesh;
    mesh.normals = None;
    let lowest = mesh.positions.iter().map(|p| p.z).fold(f32::INFINITY, f32::min);
    let cap = mesh.face_mask(CAP_ATTRIBUTE).unwrap_or_else(|| vec![false; mesh.face_count()]);
    let sole: Vec<bool> = (0..mesh.face_count())
        .map(|f| {
            let c = mesh.faces[f].iter().map(|&v| mesh.positions[v as usize]).sum::<glam::Vec3>() / 3.0;
            !cap[f] && mesh.face_normal(f).z < -SOLE_COS && c.z - lowest <= SOLE_HEIGHT
        })
        .collect();
    mesh.set_face_mask(SOLE_ATTRIBUTE, &sole);
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_closed_template_with_masks_and_keypoints_at_the_exact_count() {
        let m = template(2000, crate::slice::DEFAULT_HEIGHT).unwrap();
        assert_eq!(m.face_count(), 2000);
        assert!(crate::mesh::boundary_loops(&m).is_empty(), "capped: closed");
        let cap = m.face_mask(CAP_ATTRIBUTE).unwrap().iter().filter(|&&c| c).count();
        let sole = m.face_mask(SOLE_ATTRIBUTE).unwrap().iter().filter(|&&c| c).count();
        assert!(cap > 10 && sole > 100, "cap {cap}, sole {sole}");
        assert_eq!(m.keypoints.len(), 12, "{:?}", m.keypoints.keys().collect::<Vec<_>>());
        // The canonical frame: toes at +X, about a foot long, the cap at the top.
        let (lo, hi) = m.bounds().unwrap();
        assert!((0.22..0.29).contains(&(hi.x - lo.x)), "length {}", hi.x - lo.x);
        assert!(m.volume() > 0.0);
    }
}
