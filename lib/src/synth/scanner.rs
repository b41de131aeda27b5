//! What different scanners make of the same foot: the conventions real scans come in, so
//! that every tool is tested on each with known truth.
//!
//! - [`Scanner::Shin`]: Foot3D's non-weight-bearing scans: the foot in the air, the leg
//!   cut open at the shin (the generator's original output).
//! - [`Scanner::Standing`]: a multi-view scan of a foot standing on the floor (the
//!   Foot3D/FOUND standing kind): the sole flattened by the weight and never seen, so the
//!   scan is open where the foot met the floor; the leg open at the cut.
//! - [`Scanner::StandingClosed`]: the same with the top closed and rounded, as a surface
//!   reconstruction closes it; the open sole is the only boundary.
//! - [`Scanner::FlatCut`]: a retail in-store scanner: standing on its glass, the sole
//!   pressed flat and scanned, the leg cut flat across at the cut height and closed.
//!
//! And what else a file can hold ([`Extras`]): a piece of the floor under the foot, both
//! feet side by side, every corner its own vertex (a triangle soup, as trimesh writes a
//! textured scan).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::mesh::Mesh;

/// A scanner's convention.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scanner {
    /// Foot in the air, open at the shin.
    #[default]
    Shin,
    /// Standing: open at the sole, open at the shin.
    Standing,
    /// Standing: open at the sole, closed and rounded at the top.
    StandingClosed,
    /// Retail: standing on glass, sole flat and closed, leg cut flat and closed.
    FlatCut,
}

impl Scanner {
    /// The name on the command line and in annotations.
    pub fn name(self) -> &'static str {
        match self {
            Scanner::Shin => "shin",
            Scanner::Standing => "standing",
            Scanner::StandingClosed => "standing-closed",
            Scanner::FlatCut => "flat-cut",
        }
    }

    /// Whether the foot stands on the floor (flattened by its weight there).
    pub fn weight_bearing(self) -> bool {
        self != Scanner::Shin
    }

    /// Whether the scan is open at the sole.
    pub fn open_sole(self) -> bool {
        matches!(self, Scanner::Standing | Scanner::StandingClosed)
    }
}

/// What else a scan file holds besides the foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Extras {
    /// A flat piece of the floor (a separate sheet 3 mm under the sole, 40 × 25 cm).
    pub floor_fragment: bool,
    /// The right foot beside the left one (the left foot mirrored, 20 cm to the side).
    pub both_feet: bool,
    /// Every corner its own vertex.
    pub soup: bool,
}

/// How far above the floor a standing foot's underside goes unseen, metres: a scanner
/// whose cameras stand around and above the foot sees its sides down to the floor, and
/// nothing that faces down.
pub const UNSEEN_HEIGHT: f32 = 0.02;

/// How far a standing foot is flattened on the floor, metres: its soft tissue under the
/// heel and the forefoot (the contact patches of a standing foot cover about a third of
/// its outline).
pub const FLATTENING: f32 = 0.006;

/// Opens the sole of a standing foot whose floor is at `floor` (canonical z): removes the
/// faces facing down (more than 17° from the horizontal) with every corner within
/// [`UNSEEN_HEIGHT`] of the floor. Returns how many.
pub fn open_sole(mesh: &mut Mesh, floor: f32) -> usize {
    let keep: Vec<bool> = (0..mesh.faces.len())
        .map(|f| {
            let t = mesh.triangle(f);
            !(t.iter().all(|p| p.z < floor + UNSEEN_HEIGHT) && mesh.face_normal(f).z < -0.3)
        })
        .collect();
    let removed = keep.iter().filter(|&&k| !k).count();
    mesh.retain_faces(&keep);
    removed
}

/// Adds a flat sheet of the floor 3 mm under `floor` (canonical z), 40 × 25 cm around the
/// foot's footprint, 5 mm squares: a separate piece, as a scanner's platform leaves one.
pub fn add_floor_fragment(mesh: &mut Mesh, floor: f32) {
    let (lo, hi) = mesh.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
    let c = 0.5 * (lo + hi);
    let (w, d, step) = (0.40f32, 0.25f32, 0.005f32);
    let (nx, ny) = ((w / step) as u32, (d / step) as u32);
    let base = mesh.positions.len() as u32;
    for j in 0..=ny {
        for i in 0..=nx {
            mesh.positions.push(Vec3::new(
                c.x - 0.5 * w + i as f32 * step,
                c.y - 0.5 * d + j as f32 * step,
                floor - 0.003,
            ));
        }
    }
    let row = nx + 1;
    let mut faces = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let a = base + j * row + i;
            faces.push([a, a + 1, a + row + 1]);
            faces.push([a, a + row + 1, a + row]);
        }
    }
    grow_to(mesh, base, faces, false);
}

/// Adds the mirror image of the mesh (a right foot beside a left one), `gap` metres to the
/// +Y side of it; its faces are wound outwards like the original's.
pub fn add_mirrored_foot(mesh: &mut Mesh, gap: f32) {
    let (_, hi) = mesh.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
    let shift = 2.0 * hi.y + gap;
    let base = mesh.positions.len() as u32;
    let mirrored: Vec<Vec3> = mesh.positions.iter().map(|p| Vec3::new(p.x, -p.y + shift, p.z)).collect();
    mesh.positions.extend(mirrored);
    let faces: Vec<[u32; 3]> = mesh.faces.iter().map(|f| [f[0] + base, f[2] + base, f[1] + base]).collect();
    grow_to(mesh, base, faces, true);
}

/// Appends `faces` (on vertices from `base` on) to `mesh`, extending every per-vertex and
/// per-face table. A `copy` (the mirrored foot: new vertex `base + i` mirrors vertex `i`,
/// new face `k` face `k`) takes the originals' values, corner UVs (reversed like the
/// winding) and marks; otherwise new vertices take vertex 0's values and the new faces are
/// unmarked ([`Mesh::append_unmarked_faces`]).
fn grow_to(mesh: &mut Mesh, base: u32, faces: Vec<[u32; 3]>, copy: bool) {
    let added = mesh.positions.len() - base as usize;
    let source: Vec<u32> = (0..base).chain((0..added as u32).map(|i| if copy { i } else { 0 })).collect();
    if let Some(c) = &mut mesh.colors {
        *c = source.iter().map(|&i| c[i as usize]).collect();
    }
    if let Some(n) = &mut mesh.normals {
        *n = source.iter().map(|&i| n[i as usize]).collect();
    }
    for a in mesh.vertex_attributes.values_mut() {
        *a = a.gather(&source);
    }
    if !copy {
        mesh.append_unmarked_faces(&faces);
        return;
    }
    if let Some(uv) = &mut mesh.uvs {
        let extra: Vec<[u32; 3]> = uv.faces.iter().map(|f| [f[0], f[2], f[1]]).collect();
        uv.faces.extend(extra);
    }
    let old = mesh.faces.len() as u32;
    let face_source: Vec<u32> = (0..old).chain(0..old).collect();
    for a in mesh.face_attributes.values_mut() {
        *a = a.gather(&face_source);
    }
    mesh.faces.extend(faces);
}

/// Makes every corner its own vertex (positions, colours, normals and vertex attributes
/// copied per corner; keypoints on their first corner), as trimesh writes a textured scan.
/// Returns, for every old vertex, its first corner's new vertex (`u32::MAX` for an unused
/// one), and for every new vertex the old one it copies.
pub fn to_soup(mesh: &mut Mesh) -> (Vec<u32>, Vec<u32>) {
    let corners: Vec<u32> = mesh.faces.iter().flatten().copied().collect();
    let mut first = vec![u32::MAX; mesh.positions.len()];
    for (k, &v) in corners.iter().enumerate() {
        if first[v as usize] == u32::MAX {
            first[v as usize] = k as u32;
        }
    }
    let pick = |v: &[Vec3]| corners.iter().map(|&i| v[i as usize]).collect::<Vec<Vec3>>();
    mesh.positions = pick(&mesh.positions);
    if let Some(c) = &mut mesh.colors {
        *c = pick(c);
    }
    if let Some(n) = &mut mesh.normals {
        *n = pick(n);
    }
    for a in mesh.vertex_attributes.values_mut() {
        *a = a.gather(&corners);
    }
    mesh.keypoints.retain(|_, v| first[*v as usize] != u32::MAX);
    for v in mesh.keypoints.values_mut() {
        *v = first[*v as usize];
    }
    mesh.faces = (0..mesh.faces.len() as u32).map(|f| [3 * f, 3 * f + 1, 3 * f + 2]).collect();
    (first, corners)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Topology;

    #[test]
    fn a_soup_welds_back_and_extras_are_separate_pieces() {
        let foot = crate::shapes::foot(8);
        let mut soup = foot.clone();
        to_soup(&mut soup);
        assert_eq!(soup.vertex_count(), 3 * foot.face_count());
        assert_eq!(soup.keypoints.len(), foot.keypoints.len());
        for (k, &v) in &foot.keypoints {
            assert_eq!(soup.positions[soup.keypoints[k] as usize], foot.positions[v as usize]);
        }
        soup.weld_coincident();
        assert_eq!(soup.vertex_count(), foot.vertex_count());
        assert!(Topology::of(&soup).is_watertight());
        let mut m = foot.clone();
        add_floor_fragment(&mut m, 0.0);
        add_mirrored_foot(&mut m, 0.05);
        assert_eq!(Topology::of(&m).component_count, 4, "foot, floor, and the mirrored foot with its floor");
        assert_eq!(m.face_mask("cap").unwrap().len(), m.face_count());
        let mut pair = foot.clone();
        add_mirrored_foot(&mut pair, 0.05);
        assert!((pair.volume() - 2.0 * foot.volume()).abs() < 1e-9, "the mirrored foot is wound outwards");
        let (lo, hi) = pair.bounds().unwrap();
        let (flo, fhi) = foot.bounds().unwrap();
        assert!(((hi.y - lo.y) - (2.0 * (fhi.y - flo.y) + 0.05)).abs() < 1e-4);
    }
}
