//! Slicing raw foot scans as FIND's preprocessing does (paper §3.1): find the shin cut
//! plane, put the foot in the canonical frame, cut it at a uniform height above its lowest
//! point, cap the cut and mark the cap faces.
//!
//! - [`plane`]: the scan's slice plane, a least-squares fit to its longest open boundary loop;
//! - [`frame`]: the canonical frame from that plane (+Z up the leg, +X heel → toes);
//! - [`cut`]: splitting faces at a plane, carrying colours, UVs and attributes;
//! - [`cap`]: filling the cut loops with a constrained Delaunay triangulation (spade).
//!
//! [`slice()`] runs them in that order. The canonical origin: z = 0 at the lowest point of the
//! foot, x = y = 0 at the area-weighted centroid of the sliced, capped surface (see
//! `docs/find-slice.md`).
//!
//! ```
//! use find::slice::{slice, SliceOptions};
//! use find::mesh::{Topology, CAP_ATTRIBUTE};
//! // A procedural foot with its cap removed: open at the top like a raw scan.
//! let mut foot = find::shapes::foot(12);
//! let keep: Vec<bool> = foot.face_mask(CAP_ATTRIBUTE).unwrap().iter().map(|&c| !c).collect();
//! foot.retain_faces(&keep);
//! foot.remove_unreferenced_vertices();
//! let out = slice(&foot, &SliceOptions { height: Some(0.06), ..SliceOptions::default() }).unwrap();
//! assert!(Topology::of(&out.mesh).is_watertight());
//! assert!((out.ankle_length - 0.06).abs() < 1e-6);
//! ```

pub mod cap;
pub mod cut;
pub mod frame;
pub mod plane;

pub use cap::CapReport;
pub use frame::Frame;
pub use plane::{Plane, PlaneSource};

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use glam::{DMat4, DVec3};

/// The default cut height above the lowest point of the foot, in metres: 8 cm, below the
/// cap of the built-in procedural foot (9 cm) and below the masked ankle region of the FIND
/// template (which starts 12 cm above its lowest point), so both slice at the same height.
pub const DEFAULT_HEIGHT: f64 = 0.08;

/// The default distance (metres) within which vertices are snapped onto the cut plane.
pub const DEFAULT_TOLERANCE: f64 = 1e-7;

/// The point a cut height is measured from, along the canonical +Z (the shin's axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeightFrom {
    /// The lowest point of the heel: the lowest vertex of the posterior third of the foot
    /// along the canonical +X (heel → toes). Close to [`HeightFrom::Lowest`]
    /// for a foot at a right angle to the shin, and still the heel when the foot is
    /// plantarflexed (toes pointing down the shin's axis) or on tiptoe, where the lowest
    /// point is a toe and a cut above it keeps only the forefoot.
    Heel,
    /// The lowest point of the whole foot along the slice plane's normal (the default,
    /// FIND's uniform height for T-pose scans).
    #[default]
    Lowest,
}

impl HeightFrom {
    /// The name used on the command line and in JSON: `heel` or `lowest`.
    pub fn name(self) -> &'static str {
        match self {
            HeightFrom::Heel => "heel",
            HeightFrom::Lowest => "lowest",
        }
    }
}

/// How to slice.
#[derive(Debug, Clone, PartialEq)]
pub struct SliceOptions {
    /// The scan's slice plane in input coordinates, normal pointing away from the foot;
    /// `None` fits it to the longest open boundary loop (or, for a closed mesh, to the
    /// boundary of its `cap` faces).
    pub plane: Option<Plane>,
    /// Cut at this height (metres) above the foot's reference point ([`SliceOptions::from`])
    /// in the canonical frame; `None` cuts at the slice plane itself.
    pub height: Option<f64>,
    /// What the height is measured from.
    pub from: HeightFrom,
    /// Snapping distance to the cut plane (metres).
    pub tolerance: f64,
    /// Refine the cap towards the cut's mean edge length.
    pub refine: bool,
    /// Keep every connected component, not only the largest.
    pub keep_all_components: bool,
}

impl Default for SliceOptions {
    fn default() -> Self {
        SliceOptions {
            plane: None,
            height: Some(DEFAULT_HEIGHT),
            from: HeightFrom::Lowest,
            tolerance: DEFAULT_TOLERANCE,
            refine: false,
            keep_all_components: false,
        }
    }
}

/// A sliced foot and how it was made.
#[derive(Debug, Clone)]
pub struct Sliced {
    /// The canonical, sliced, capped mesh, with the `cap` face mask.
    pub mesh: Mesh,
    /// Input → canonical coordinates.
    pub frame: Frame,
    /// The scan's slice plane (input coordinates) the frame was built from.
    pub plane: Plane,
    /// Where that plane came from.
    pub plane_source: PlaneSource,
    /// The plane the mesh was cut at, in input coordinates.
    pub cut_plane: Plane,
    /// The requested height above the reference point (`None`: cut at the slice plane).
    pub height: Option<f64>,
    /// What the height was measured from.
    pub from: HeightFrom,
    /// Distance from the lowest point of the output to its cap plane (metres): the
    /// length of ankle kept.
    pub ankle_length: f64,
    /// What capping did.
    pub cap: CapReport,
    /// Connected components dropped (all but the largest, unless kept).
    pub dropped_components: usize,
    /// Faces in the dropped components.
    pub dropped_faces: usize,
}

impl Sliced {
    /// The 4×4 matrix from input to canonical coordinates.
    pub fn matrix(&self) -> DMat4 {
        self.frame.matrix()
    }
}

fn check_finite(mesh: &Mesh) -> Result<()> {
    if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid_data(format!(
            "vertex {i} has a non-finite coordinate {:?}",
            mesh.positions[i].to_array()
        ))
        .with_fix("remove or repair the NaN/infinite vertices"));
    }
    if mesh.faces.is_empty() {
        return Err(Error::invalid_data("the mesh has no faces"));
    }
    Ok(())
}

/// Slices a raw foot scan: fits (or takes) the slice plane, moves the mesh into the
/// canonical frame, cuts it at [`SliceOptions::height`] above its lowest point, caps the
/// cut with cap faces facing +Z (marked in the `cap` mask; on OBJ output they follow
/// FIND's UV convention) and keeps the largest component.
///
/// Fails with a message saying what to change when the mesh has non-finite vertices, no
/// open boundary and no plane was given, the plane does not meet the mesh, the height
/// reaches the scan's own open boundary, or the cut loops are degenerate or cross.
pub fn slice(mesh: &Mesh, options: &SliceOptions) -> Result<Sliced> {
    check_finite(mesh)?;
    let tol = options.tolerance;
    let (plane, source, loop_vertices) = match options.plane {
        Some(p) => (Plane::new(p.point, p.normal)?, PlaneSource::Given, Vec::new()),
        None => plane::scan_plane(mesh)?,
    };
    let (lo, hi) = mesh
        .positions
        .iter()
        .map(|p| plane.distance(p.as_dvec3()))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), d| (lo.min(d), hi.max(d)));
    if lo >= -tol || (options.height.is_none() && hi <= tol && source == PlaneSource::Given) {
        let side = if lo >= -tol { "leg" } else { "foot" };
        return Err(Error::invalid_data(format!(
            "the slice plane does not meet the mesh: the whole mesh lies on the {side} side of it"
        ))
        .with_fix("check the plane's point and normal (the normal points away from the foot)"));
    }
    let rot = frame::plane_frame(mesh, &plane)?;
    let mut m = mesh.clone();
    rot.transform_mesh(&mut m);
    let lowest = m.positions.iter().map(|p| p.z as f64).filter(|&z| z < -tol).fold(f64::INFINITY, f64::min);
    if !lowest.is_finite() {
        return Err(Error::invalid_data(
            "the slice plane does not meet the mesh: nothing lies on the foot side",
        )
        .with_fix("check the plane's point and normal (the normal points away from the foot)"));
    }
    // The height's reference: the heel (the lowest point of the posterior third of the
    // foot along +X) or the lowest point.
    let foot_side = || m.positions.iter().filter(|p| (p.z as f64) < -tol);
    let (xmin, xmax) =
        foot_side().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), p| (a.min(p.x), b.max(p.x)));
    let posterior = xmin + (xmax - xmin) / 3.0;
    let heel = foot_side().filter(|p| p.x <= posterior).map(|p| p.z as f64).fold(f64::INFINITY, f64::min);
    let reference = match options.from {
        HeightFrom::Heel if heel.is_finite() => heel,
        _ => lowest,
    };
    // The scan's top: its open boundary (non-planar in a real scan), or the plane itself.
    let top = loop_vertices.iter().map(|&v| m.positions[v as usize].z as f64).fold(0.0f64, f64::min);
    let h = match options.height {
        Some(hh) if !(hh.is_finite() && hh > 0.0) => {
            return Err(Error::invalid_argument(format!(
                "the height {hh} must be a positive number of metres"
            ))
            .with_fix("give --height in metres, e.g. 0.08"))
        }
        Some(hh) => {
            let h = reference + hh;
            if h >= top - tol {
                return Err(Error::invalid_argument(format!(
                    "the height {hh} m reaches the scan's slice plane, which is only {:.4} m above the {}",
                    top - reference,
                    if reference == lowest { "lowest point" } else { "heel" }
                ))
                .with_fix(format!("use a --height below {:.4}", top - reference)));
            }
            h
        }
        None => 0.0,
    };
    let cut_plane = Plane { point: DVec3::new(0.0, 0.0, h), normal: DVec3::Z };
    let mut c = cut::cut_below(&m, &cut_plane, tol)?;
    let report = cap::cap(&mut c, &cut_plane, options.refine, tol)?;
    let mut out = c.mesh;
    let (labels, sizes) = crate::mesh::face_components(&out);
    let (mut dropped_components, mut dropped_faces) = (0, 0);
    if !options.keep_all_components && sizes.len() > 1 {
        dropped_components = sizes.len() - 1;
        dropped_faces = sizes[1..].iter().sum();
        let keep: Vec<bool> = labels.iter().map(|&l| l == 0).collect();
        out.retain_faces(&keep);
        out.remove_unreferenced_vertices();
    }
    // Origin: lowest point at z = 0, surface centroid at x = y = 0.
    let zmin = out.positions.iter().map(|p| p.z as f64).fold(f64::INFINITY, f64::min);
    let centroid = plane::surface_centroid(&out);
    let shift = DVec3::new(-centroid.x, -centroid.y, -zmin);
    let shift_frame = Frame { rotation: glam::DMat3::IDENTITY, translation: shift };
    shift_frame.transform_mesh(&mut out);
    let frame = rot.then_translate(shift);
    let inverse = frame.matrix().inverse();
    let cut_in =
        Plane { point: inverse.transform_point3(DVec3::new(0.0, 0.0, h) + shift), normal: plane.normal };
    Ok(Sliced {
        mesh: out,
        frame,
        plane,
        plane_source: source,
        cut_plane: cut_in,
        height: options.height,
        from: options.from,
        ankle_length: h - zmin,
        cap: report,
        dropped_components,
        dropped_faces,
    })
}
