//! The foot frame that every measurement is taken in: the sole plane levelled (z = 0 on
//! it, +Z up), the foot axis (heel centre → second toe tip) along +X with the pternion at
//! x = 0, and a left foot's orientation (medial −Y); a right foot is mirrored into it.
//!
//! The input must already be roughly in the project's canonical frame (metres, +X
//! heel→toe, +Z up): `find-slice` and `find-register` put scans there, FIND meshes are
//! there. What is refined here is the small tilt and turn a scan or a posed foot has; a
//! mesh in another frame, in millimetres, or without heel and toes is refused with the fix.

use glam::{DMat3, DVec2, DVec3};

use super::{Side, SolePlane};
use crate::error::{Error, Result};
pub(crate) use crate::foot::extent;
pub(crate) use crate::foot::level::level;
pub use crate::foot::side::medial_is_positive_y;

/// Extents of a foot: anything outside is in other units or not a foot.
pub const LENGTH_RANGE: (f64, f64) = (0.10, 0.45);

/// The foot frame: `local = rotation · (input − origin)`, then `y → −y` for a right foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootFrame {
    /// Rotation from input axes to foot axes (rows: the foot's X, Y, Z in input coordinates).
    pub rotation: DMat3,
    /// The foot frame's origin in input coordinates: the pternion's x, the axis' y, the floor's z.
    pub origin: DVec3,
    /// Whether the foot is a right foot (mirrored in y to be measured as a left one).
    pub right: bool,
}

impl FootFrame {
    /// A point of the input in the foot frame.
    pub fn to_foot(&self, p: DVec3) -> DVec3 {
        let q = self.rotation * (p - self.origin);
        if self.right {
            DVec3::new(q.x, -q.y, q.z)
        } else {
            q
        }
    }

    /// A foot-frame point back in input coordinates.
    pub fn to_input(&self, q: DVec3) -> DVec3 {
        let q = if self.right { DVec3::new(q.x, -q.y, q.z) } else { q };
        self.rotation.transpose() * q + self.origin
    }

    /// A foot-frame direction in input coordinates.
    pub fn direction_to_input(&self, d: DVec3) -> DVec3 {
        let d = if self.right { DVec3::new(d.x, -d.y, d.z) } else { d };
        self.rotation.transpose() * d
    }
}

/// Checks the size and the rough orientation of the input (already in metres).
pub fn check_canonical(points: &[DVec3]) -> Result<()> {
    let (x0, x1) = extent(points, |p| p.x);
    let (y0, y1) = extent(points, |p| p.y);
    let (z0, z1) = extent(points, |p| p.z);
    let (lx, ly, lz) = (x1 - x0, y1 - y0, z1 - z0);
    let longest = lx.max(ly).max(lz);
    if longest > 10.0 * LENGTH_RANGE.1 {
        return Err(Error::invalid_data(format!(
            "the mesh is {longest:.1} units across, a foot is about 0.25 m: it looks like millimetres"
        ))
        .with_fix("pass --units mm (or scale it by 0.001)"));
    }
    if lx < LENGTH_RANGE.0 {
        return Err(Error::invalid_data(format!(
            "the mesh is {:.0} mm long along +X, shorter than any adult foot ({:.0} mm)",
            lx * 1e3,
            LENGTH_RANGE.0 * 1e3
        ))
        .with_fix(
            "measure a whole foot in metres in the canonical frame (+X heel→toe, +Z up): a fragment \
             cannot be measured; run find-slice on a raw scan first",
        ));
    }
    if lx > LENGTH_RANGE.1 {
        return Err(Error::invalid_data(format!(
            "the mesh is {:.0} mm long along +X, longer than any foot ({:.0} mm)",
            lx * 1e3,
            LENGTH_RANGE.1 * 1e3
        ))
        .with_fix("measure a foot sliced above the ankle (find-slice), in metres"));
    }
    if lx < 1.4 * ly || lx < 0.9 * lz {
        return Err(Error::invalid_data(format!(
            "the mesh is not in the canonical frame: its extents are X {:.0}, Y {:.0}, Z {:.0} mm, \
             where a foot is longest along X",
            lx * 1e3,
            ly * 1e3,
            lz * 1e3
        ))
        .with_fix(
            "put it in the canonical frame (+X heel→toe, +Z up) with find-slice (a scan) or \
             find-register (onto the template) first",
        ));
    }
    // The leg rises at the heel end: the highest fifth of the foot lies in the back half
    // (upside down, the highest part is the sole, spread along the whole foot).
    let top: Vec<&DVec3> = points.iter().filter(|p| p.z > z1 - 0.2 * lz).collect();
    let top_x = top.iter().map(|p| p.x).sum::<f64>() / top.len() as f64;
    if top_x > x0 + 0.45 * lx {
        return Err(Error::invalid_data(format!(
            "the mesh is not in the canonical frame: its highest part, where the ankle should be, is \
             {:.0} % of the way along +X (the ankle is at the heel end, the toes at +X, the sole at −Z)",
            100.0 * (top_x - x0) / lx
        ))
        .with_fix("turn it so the toes point along +X and the sole down (find-slice or find-register put scans in the canonical frame)"));
    }
    let bottom_z = points.iter().filter(|p| p.x > x0 + 0.4 * lx).map(|p| p.z).fold(f64::MAX, f64::min);
    if bottom_z > z0 + 0.5 * lz {
        return Err(Error::invalid_data(
            "the mesh is not in the canonical frame: the forefoot is not at the bottom",
        )
        .with_fix("turn it so +Z is up (find-slice or find-register put scans in the canonical frame)"));
    }
    Ok(())
}

/// What [`build`] may read the side from, besides the geometry of all its points.
#[derive(Debug, Clone, Copy, Default)]
pub struct SideEvidence<'a> {
    /// Whether the keypoints say a right foot (`None`: no keypoints to tell).
    pub keypoints: Option<bool>,
    /// The surface a scanner saw, when the mesh also has faces that close an opening (a
    /// standing scan's sole, closed by `find-slice`): the side is read on these alone,
    /// as on an open sole.
    pub seen: Option<&'a [DVec3]>,
}

/// What [`build`] found on the way, for the report.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameNotes {
    /// Degrees the sole was tilted along the foot (about Y) to level it.
    pub levelled_deg: f64,
    /// Degrees the foot axis was turned about Z.
    pub axis_turn_deg: f64,
    /// How the side was decided.
    pub side_from: &'static str,
    /// What the foot axis was drawn to (`None`: the input's X was kept).
    pub axis_from: Option<&'static str>,
}

/// Heights below which the heel's back is the pternion (above it: the Achilles, the leg).
pub const PTERNION_HEIGHT: f64 = 0.15;

/// Moves `local` (foot-frame points) so that the pternion is at x = 0 and the floor at
/// z = 0; returns the shift subtracted.
fn zero(local: &mut [DVec3]) -> DVec3 {
    let (x0, x1) = extent(&*local, |p| p.x);
    let (z0, _) = extent(&*local, |p| p.z);
    let l = x1 - x0;
    let back = local.iter().filter(|p| p.z < z0 + PTERNION_HEIGHT * l).map(|p| p.x).fold(f64::MAX, f64::min);
    let shift = DVec3::new(back, 0.0, z0);
    for p in local.iter_mut() {
        *p -= shift;
    }
    shift
}

/// The foot frame of `points` (metres, roughly canonical): levelled per `sole`, the side
/// per `side` (with `evidence`: the keypoints, the surface a scanner saw), the foot axis
/// from `axis_points` (called on foot-frame points with the pternion at x = 0 and the floor
/// at z = 0, returning the axis' two ends as (x, y) and what they are). Returns the frame
/// and the foot-frame points.
pub fn build(
    points: &[DVec3],
    sole: SolePlane,
    side: Side,
    evidence: SideEvidence,
    axis_points: impl Fn(&[DVec3]) -> Option<(DVec2, DVec2, &'static str)>,
) -> Result<(FootFrame, Vec<DVec3>, FrameNotes)> {
    check_canonical(points)?;
    let rotation = match sole {
        SolePlane::Auto => level(points),
        SolePlane::Z0 => DMat3::IDENTITY,
    };
    let levelled_deg = (rotation.transpose() * DVec3::X).z.asin().to_degrees();
    let mut frame = FootFrame { rotation, origin: DVec3::ZERO, right: false };
    let to_foot = |f: &FootFrame| points.iter().map(|&p| f.to_foot(p)).collect::<Vec<DVec3>>();
    let (right, side_from) = match side {
        Side::Left => (false, "given (--side left)"),
        Side::Right => (true, "given (--side right)"),
        Side::Auto => match (evidence.keypoints, evidence.seen) {
            (Some(r), _) => (r, "the keypoints (the big toe is medial)"),
            (None, None) => {
                let mut local = to_foot(&frame);
                zero(&mut local);
                (medial_is_positive_y(&local), "the geometry (the arch and the hallux are medial)")
            }
            // A closed sole no scanner saw says nothing of the arch or the floor contact:
            // the side is read as on the open scan (the rim of the opening is its floor).
            (None, Some(seen)) => {
                let mut local: Vec<DVec3> = seen.iter().map(|&p| frame.to_foot(p)).collect();
                zero(&mut local);
                (
                    crate::foot::side::side_score_of(&local, true) > 0.0,
                    "the geometry, leaving out the closed sole no scanner saw (the hallux and the floor contact)",
                )
            }
        },
    };
    frame.right = right;
    let mut turn = 0.0;
    let mut axis_from = None;
    // A few rounds: the axis found in a frame some degrees off moves the landmarks it comes from.
    for _ in 0..4 {
        let mut local = to_foot(&frame);
        zero(&mut local);
        let Some((heel, toe, from)) = axis_points(&local) else { break };
        axis_from = Some(from);
        let d = toe - heel;
        let angle = d.y.atan2(d.x);
        turn += angle.to_degrees();
        // local' = Rz(−angle)·local; with the mirror M, M·R' = Rz(−angle)·M·R gives R' = M·Rz(−angle)·M·R.
        frame.rotation =
            DMat3::from_axis_angle(DVec3::Z, if right { angle } else { -angle }) * frame.rotation;
        if angle.abs() < 1e-4 {
            break;
        }
    }
    // Origin: the pternion at x = 0, the floor at z = 0, the axis (through the heel centre) at y = 0.
    let mut local = to_foot(&frame);
    let shift = zero(&mut local);
    let axis_y = axis_points(&local).map_or(0.0, |(heel, _, _)| heel.y);
    let q0 = shift + DVec3::new(0.0, axis_y, 0.0);
    frame.origin = frame.to_input(q0);
    for p in &mut local {
        p.y -= axis_y;
    }
    Ok((frame, local, FrameNotes { levelled_deg, axis_turn_deg: turn, side_from, axis_from }))
}
