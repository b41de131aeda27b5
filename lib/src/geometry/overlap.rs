//! What a chamfer may compare between a model and a partial scan: the one home of
//! "compare only where the scan has surface".
//!
//! A scan is not a whole foot: it stops at a cut (capped flat, or left open), a standing
//! scan has no sole, holes are open. A model compared with all of it is pulled onto caps
//! that no scanner saw and into openings where nothing was scanned: a foot cut at 8 cm
//! squashes a 12 cm model's ankle down to 8 cm. Every face gets a [`Role`]:
//!
//! - [`Role::Unseen`]: a cap (faces marked `cap`): never counted, and a point whose nearest
//!   match is unseen is not counted either (it lies beyond what was scanned). A fill (faces
//!   marked `fill`: find-slice's closing of a standing scan's open sole) is counted as
//!   surface: the opening is where the foot stood on the floor, and the fill lies on the
//!   floor plane across it, where the sole was (left out, the fit's forefoot bulged up to
//!   10 mm past the scan's sole and the fits of standing scans stood 1.5 mm further off);
//! - [`Role::Rim`]: within [`RIM_WIDTH`] of an open boundary: counted when it looks for its
//!   match, but a point whose nearest match is on a rim is not (the scan ends there: what
//!   is nearest to it may be over the opening);
//! - [`Role::Surface`]: everything else.
//!
//! [`restrict`] applies the roles to one direction of a chamfer's pairs.

use glam::Vec3;

use super::kdtree::{Nearest, PointTree};
use crate::mesh::{Mesh, CAP_ATTRIBUTE};

/// What a face may do in a chamfer (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Scanned surface.
    Surface,
    /// Scanned, next to an opening.
    Rim,
    /// Not scanned: a cap.
    Unseen,
}

/// How far from an open boundary (metres) a face is on the rim: a little more than the
/// spacing of 5,000 samples on a foot (about 3.5 mm).
pub const RIM_WIDTH: f32 = 0.005;

/// The faces marked unseen: the `cap` face mask (a `fill` is surface, see the module doc).
pub const UNSEEN_MASKS: [&str; 1] = [CAP_ATTRIBUTE];

/// The role of every face of `mesh` (see the module doc). Open boundaries are found with
/// corners at identical positions welded, so a writer's split seams are not openings.
pub fn face_roles(mesh: &Mesh) -> Vec<Role> {
    let nf = mesh.faces.len();
    let mut roles = vec![Role::Surface; nf];
    let welded = crate::mesh::welded_topology(mesh);
    // Points every millimetre along the open boundary, so long edges leave no gaps.
    let mut rim: Vec<Vec3> = Vec::new();
    for lp in crate::mesh::boundary_loops(&welded) {
        for i in 0..lp.len() {
            let (pa, pb) = (mesh.positions[lp[i] as usize], mesh.positions[lp[(i + 1) % lp.len()] as usize]);
            let n = ((pa.distance(pb) / 0.001).ceil() as usize).max(1);
            rim.extend((0..n).map(|k| pa.lerp(pb, k as f32 / n as f32)));
        }
    }
    if !rim.is_empty() {
        if let Ok(tree) = PointTree::new(&rim) {
            let near = tree.nearest_all(&mesh.positions);
            let r2 = RIM_WIDTH * RIM_WIDTH;
            for (f, t) in mesh.faces.iter().enumerate() {
                if t.iter().any(|&v| near.dist2[v as usize] <= r2) {
                    roles[f] = Role::Rim;
                }
            }
        }
    }
    for name in UNSEEN_MASKS {
        if let Some(mask) = mesh.face_mask(name) {
            for (r, m) in roles.iter_mut().zip(mask) {
                if m {
                    *r = Role::Unseen;
                }
            }
        }
    }
    roles
}

/// Restricts one direction of a chamfer: query `i` (role `query[i]`) still counts only when
/// it is not unseen and its nearest match (`nearest.index[i]`, role `matched[..]`) is scanned
/// surface, not a rim or unseen. `keep` is the trim's choice, narrowed in place; at least
/// one query is left counting (the closest one allowed, or the closest one at all) so that
/// a chamfer stays defined.
pub fn restrict(keep: &mut [bool], query: &[Role], nearest: &Nearest, matched: &[Role]) {
    let mut any = false;
    for i in 0..keep.len() {
        let ok = query[i] != Role::Unseen && matched[nearest.index[i] as usize] == Role::Surface;
        keep[i] &= ok;
        any |= keep[i];
    }
    if !any && !keep.is_empty() {
        let best =
            (0..keep.len()).min_by(|&a, &b| nearest.dist2[a].total_cmp(&nearest.dist2[b])).unwrap_or(0);
        keep[best] = true;
    }
}

/// How near (metres) a model's face must lie to a scan's `fill` face to be over it.
pub const OVER_FILL_DISTANCE: f32 = 0.005;

/// The faces of `model` that lie over `scan`'s `fill` faces (find-slice's closing of a
/// standing scan's unseen sole): the nearest of 20,000 seeded samples on the scan is on a
/// fill face, within [`OVER_FILL_DISTANCE`]. `None` when the scan has no fill. A fit carries
/// them as its own `fill`, so that what reads a scan's side and loading from the surface a
/// scanner saw (find-measure) reads the fit as it read the scan.
pub fn faces_over_fill(model: &Mesh, scan: &Mesh) -> Option<Vec<bool>> {
    let fill = scan.face_mask(crate::mesh::FILL_ATTRIBUTE).filter(|m| m.iter().any(|&f| f))?;
    let samples = scan.sample_surface(20_000, 0x5ca1_ab1e);
    let tree = PointTree::new(&samples.positions(&scan.positions, &scan.faces)).ok()?;
    let centroids: Vec<Vec3> = model
        .faces
        .iter()
        .map(|t| t.iter().map(|&v| model.positions[v as usize]).sum::<Vec3>() / 3.0)
        .collect();
    let near = tree.nearest_all(&centroids);
    let r2 = OVER_FILL_DISTANCE * OVER_FILL_DISTANCE;
    Some(
        (0..model.faces.len())
            .map(|f| near.dist2[f] <= r2 && fill[samples.face[near.index[f] as usize] as usize])
            .collect(),
    )
}

/// The role of each sample, from the roles of the faces they were drawn on.
pub fn sample_roles(face_roles: &[Role], sample_faces: &[u32]) -> Vec<Role> {
    sample_faces.iter().map(|&f| face_roles[f as usize]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A model lying on a scan whose sole is marked `fill` is over it at the sole and nowhere
    /// else; lifted 2 cm off the scan, nowhere; a scan without a fill gives none.
    #[test]
    fn a_model_over_a_closed_sole_is_marked_there() {
        let mut scan = crate::shapes::foot(16);
        let sole = scan.face_mask("sole").unwrap();
        let model = scan.clone();
        assert!(faces_over_fill(&model, &scan).is_none());
        scan.set_face_mask(crate::mesh::FILL_ATTRIBUTE, &sole);
        let over = faces_over_fill(&model, &scan).unwrap();
        let (hits, soles) =
            (over.iter().zip(&sole).filter(|(&o, &s)| o && s).count(), sole.iter().filter(|&&s| s).count());
        let stray = over.iter().zip(&sole).filter(|(&o, &s)| o && !s).count();
        assert!(hits as f64 > 0.95 * soles as f64, "{hits} of {soles} sole faces");
        assert!((stray as f64) < 0.05 * soles as f64, "{stray} faces off the sole");
        let mut lifted = model.clone();
        for p in &mut lifted.positions {
            p.z += 0.02;
        }
        assert!(!faces_over_fill(&lifted, &scan).unwrap().iter().any(|&o| o));
    }

    /// The procedural foot: its cap faces are unseen, a fill (its sole marked so) is not;
    /// with the cap removed, the faces along the open top are rim and the cap is gone; the
    /// sole is surface.
    #[test]
    fn caps_are_unseen_and_openings_have_rims() {
        let mut foot = crate::shapes::foot(16);
        // The sole marked as find-slice marks a standing scan's fill: still surface.
        let sole = foot.face_mask("sole").unwrap();
        foot.set_face_mask(crate::mesh::FILL_ATTRIBUTE, &sole);
        let roles = face_roles(&foot);
        let cap = foot.face_mask(CAP_ATTRIBUTE).unwrap();
        for f in 0..foot.faces.len() {
            assert_eq!(roles[f] == Role::Unseen, cap[f], "face {f}");
        }
        assert!(sole.iter().any(|&s| s), "the foot has a sole");
        assert!(!roles.contains(&Role::Rim), "a closed mesh has no rim");
        let mut open = foot.clone();
        open.retain_faces(&cap.iter().map(|&c| !c).collect::<Vec<_>>());
        open.face_attributes.clear();
        let roles = face_roles(&open);
        let top = open.positions.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        for (f, r) in roles.iter().enumerate() {
            let z = open.triangle(f).iter().map(|p| p.z).fold(f32::MIN, f32::max);
            if *r == Role::Rim {
                assert!(z > top - RIM_WIDTH - 0.01, "face {f} at {z} is far from the opening");
            }
            if z < top - 0.03 {
                assert_eq!(*r, Role::Surface, "face {f}");
            }
        }
        assert!(roles.contains(&Role::Rim));
    }

    #[test]
    fn restrict_drops_unseen_queries_and_rim_matches_but_keeps_one() {
        let nearest = Nearest { index: vec![0, 1, 2, 0], dist2: vec![0.1, 0.2, 0.3, 0.05] };
        let query = [Role::Surface, Role::Surface, Role::Rim, Role::Unseen];
        let matched = [Role::Surface, Role::Rim, Role::Surface];
        let mut keep = vec![true; 4];
        restrict(&mut keep, &query, &nearest, &matched);
        assert_eq!(keep, vec![true, false, true, false]);
        let mut none = vec![true; 2];
        let n2 = Nearest { index: vec![1, 1], dist2: vec![0.4, 0.2] };
        restrict(&mut none, &[Role::Surface; 2], &n2, &matched);
        assert_eq!(none, vec![false, true], "the closest is kept when nothing is allowed");
    }
}
