//! Slicing a scan ([`slice`]): its options, the frame and the cut, the open sole filled,
//! the result checked ([`Sliced`]).

use super::*;
use crate::error::{Error, Result};
use crate::foot::{FootChoice, Sole, Top};
use crate::mesh::{Mesh, CAP_ATTRIBUTE};
use glam::{DMat4, DVec3};

/// The default cut height above the lowest point of the foot, in metres: 8 cm, below the
/// cap of the built-in procedural foot (9 cm) and below the masked ankle region of the FIND
/// template (which starts 12 cm above its lowest point), so both slice at the same height.
pub const DEFAULT_HEIGHT: f64 = 0.08;

/// The default distance (metres) within which vertices are snapped onto the cut plane.
pub const DEFAULT_TOLERANCE: f64 = 1e-7;

/// How far under a scan's own top a cut lowered to it lies ([`SliceOptions::lower_to_top`]),
/// metres: clear of a rounded top and of an open boundary's lowest point.
pub const TOP_MARGIN: f64 = 0.005;

/// The lowest a lowered cut may lie above the height's reference, metres: under it the
/// scan ends too low for a foot up to the ankle.
pub const MIN_LOWERED_HEIGHT: f64 = 0.04;

/// The point a cut height is measured from, along the canonical +Z (the shin's axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HeightFrom {
    /// The lowest point of the heel: the lowest vertex of the posterior third of the foot
    /// along the canonical +X (heel → toes); the default. Close to [`HeightFrom::Lowest`]
    /// for a foot at a right angle to the shin, and still the heel when the leg leans back
    /// from the sole, the foot is plantarflexed (toes pointing down the shin's axis) or on
    /// tiptoe, where the lowest point is a toe and a cut above it runs through the heel or
    /// keeps only the forefoot.
    #[default]
    Heel,
    /// The lowest point of the whole foot along the slice plane's normal (FIND's uniform
    /// height for T-pose scans whose leg stands square to the sole). A leg cut that leans
    /// back from the sole (Foot3D's scans lean some 18°) makes the toes the lowest point
    /// along its normal, and a cut above them runs through the heel.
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
    /// When the scan ends under [`SliceOptions::height`] (its own top, open or closed, is
    /// lower), cut at its top instead of refusing (a flat top at itself, an open or rounded
    /// one [`TOP_MARGIN`] under its lowest point), as long as that is
    /// [`MIN_LOWERED_HEIGHT`] above the reference: `find-slice` without `--height` (a height
    /// the user asked for is refused when the scan cannot give it).
    pub lower_to_top: bool,
    /// Snapping distance to the cut plane (metres).
    pub tolerance: f64,
    /// Refine the cap towards the cut's mean edge length.
    pub refine: bool,
    /// Keep every connected component, not only the largest.
    pub keep_all_components: bool,
    /// Which foot, when the scan holds both.
    pub foot: FootChoice,
    /// Close an open sole (a standing scan's) with faces marked [`FILL_ATTRIBUTE`].
    pub fill_sole: bool,
    /// Refuse a result that is not a whole foot when the plane was not given (`find-slice`);
    /// off for a dataset of posed scans, where a strongly plantarflexed foot cut at a
    /// uniform height keeps only its forefoot by design and is flagged by its area instead
    /// ([`crate::synth::slice_dataset`]).
    pub check: bool,
}

impl SliceOptions {
    /// Refuses options no slice can be made with, as a usage error naming find-slice's
    /// flag: a positive, finite height and a finite tolerance ≥ 0.
    pub fn check(&self) -> Result<()> {
        if let Some(h) = self.height.filter(|h| !(h.is_finite() && *h > 0.0)) {
            return Err(Error::usage(format!("--height must be a positive number of metres, got {h}")));
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(Error::usage(format!(
                "--tolerance must be a non-negative number of metres, got {}",
                self.tolerance
            )));
        }
        Ok(())
    }
}

impl Default for SliceOptions {
    fn default() -> Self {
        SliceOptions {
            plane: None,
            height: Some(DEFAULT_HEIGHT),
            from: HeightFrom::Heel,
            lower_to_top: false,
            tolerance: DEFAULT_TOLERANCE,
            refine: false,
            keep_all_components: false,
            foot: FootChoice::Only,
            fill_sole: true,
            check: true,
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
    /// The height above the reference point the mesh was cut at: the requested one, or
    /// the lowered one when the scan ended under it (`None`: cut at the slice plane).
    pub height: Option<f64>,
    /// The requested height, when the scan ended under it and the cut was lowered to its
    /// top ([`SliceOptions::lower_to_top`]).
    pub lowered_from: Option<f64>,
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
    /// The scan's convention as the geometry told it (`None` when the plane was given or
    /// came from cap faces).
    pub convention: Option<String>,
    /// `left` or `right`, when the geometry told it.
    pub side: Option<&'static str>,
    /// What besides the foot the scan held and was left out (a floor fragment, the other
    /// foot), in words.
    pub left_out: Option<String>,
    /// Faces added to close an open sole (marked [`FILL_ATTRIBUTE`]).
    pub fill_faces: usize,
}

impl Sliced {
    /// The 4×4 matrix from input to canonical coordinates.
    pub fn matrix(&self) -> DMat4 {
        self.frame.matrix()
    }

    /// How the scan was sliced, as one JSON object: `find-slice --transform`'s sidecar
    /// (with `input` added there) and the package's `Sliced.info` are this, so the two
    /// never differ. `transform` is the row-major 4×4 of [`Sliced::matrix`]; planes are
    /// `{point, normal}` in input coordinates (`cut_plane`: in the canonical frame).
    pub fn report(&self) -> serde_json::Value {
        let plane =
            |p: &Plane| serde_json::json!({ "point": p.point.to_array(), "normal": p.normal.to_array() });
        let m = self.matrix();
        serde_json::json!({
            "plane": plane(&self.plane),
            "plane_source": self.plane_source.name(),
            "cut_plane": plane(&self.cut_plane),
            "height": self.height,
            "lowered_from": self.lowered_from,
            "height_from": self.from.name(),
            "ankle_length": self.ankle_length,
            "cap_loops": self.cap.loops,
            "cap_faces": self.cap.faces,
            "dropped_components": self.dropped_components,
            "dropped_faces": self.dropped_faces,
            "convention": self.convention,
            "side": self.side,
            "left_out": self.left_out,
            "fill_faces": self.fill_faces,
            "transform": (0..4).map(|r| (0..4).map(|c| m.col(c)[r]).collect::<Vec<f64>>()).collect::<Vec<_>>(),
        })
    }
}

/// Slices a raw foot scan: finds (or takes) the slice plane, moves the mesh into the
/// canonical frame, cuts it at [`SliceOptions::height`] above its lowest point, caps the
/// cut with cap faces facing +Z (marked in the `cap` mask; on OBJ output they follow
/// FIND's UV convention), closes an open sole (marked `fill`) and keeps the largest
/// component.
///
/// Without a plane, a scan with `cap` faces (an already sliced one) is cut from their
/// boundary, and any other from what [`crate::foot::locate()`] finds: the open leg cut of a
/// Foot3D scan, the flat one of a retail scan, or — for a standing scan closed at the top —
/// the floor under its open or flat sole. Corners a writer split are welded first; pieces
/// that are not this foot (a floor fragment, the other foot) are left out.
///
/// Fails with a message saying what to change when the mesh has non-finite vertices, is
/// not a foot, the plane does not meet the mesh, the height reaches the scan's own open
/// boundary, the cut loops are degenerate or cross, or the result is not a foot.
pub fn slice(mesh: &Mesh, options: &SliceOptions) -> Result<Sliced> {
    options.check()?;
    mesh.check_usable(crate::mesh::Needs::FACES)?;
    let tol = options.tolerance;
    let mut work = mesh.clone();
    work.weld_coincident();
    let has_cap = work.face_mask(CAP_ATTRIBUTE).is_some_and(|c| c.iter().any(|&x| x));
    // The plane, where it came from, how far below it an open top reaches, and the foot.
    let mut located = None;
    let mut left_out = None;
    let (plane, source, reach) = match options.plane {
        Some(p) => (Plane::new(p.point, p.normal)?, PlaneSource::Given, 0.0),
        None if has_cap || !crate::mesh::boundary_loops(&work).is_empty() && !is_foot_like(&work) => {
            let (p, source, lp) = plane::scan_plane(&work)?;
            let reach =
                lp.iter().map(|&v| p.distance(work.positions[v as usize].as_dvec3())).fold(0.0, f64::min);
            (p, source, reach)
        }
        None => {
            let (foot, survey) = crate::foot::locate(&work, options.foot)?;
            work.keep_faces(&foot.faces);
            left_out = survey.others_text();
            if let Some(other) = survey.feet.first() {
                let also = format!("the {} foot", other.side());
                left_out = Some(left_out.map_or(also.clone(), |t| format!("{also}, {t}")));
            }
            let found = match (&foot.top, &foot.leg) {
                (Top::Open, Some(leg)) => (leg.plane, PlaneSource::OpenBoundary, leg.reach),
                (Top::Flat, Some(leg)) => (leg.plane, PlaneSource::FlatCut, 0.0),
                _ => (crate::foot::plane_at(&foot, foot.height), PlaneSource::Sole, 0.0),
            };
            located = Some(foot);
            found
        }
    };
    let (lo, hi) = work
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
    let rot = match (&located, source) {
        // Closed at the top: the foot's own frame (up from the sole, heel → toe along the
        // footprint), the top's centre at the origin.
        (Some(foot), PlaneSource::Sole) => {
            Frame { rotation: foot.frame.rotation, translation: -(foot.frame.rotation * plane.point) }
        }
        _ => frame::plane_frame(&work, &plane)?,
    };
    let mut m = work;
    rot.transform_mesh(&mut m);
    // An open sole (a standing scan's): closed from below before the cut (which may cross
    // it), the faces marked as fill.
    let mut fill_faces = 0;
    if let (true, Some(foot)) = (options.fill_sole, &located) {
        if let (Sole::Open, Some(floor)) = (foot.sole, &foot.floor) {
            let floor =
                Plane { point: rot.apply(floor.plane.point), normal: rot.rotation * floor.plane.normal };
            fill_faces = fill_open_sole(&mut m, &floor);
        }
    }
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
    let top = reach.min(0.0);
    let mut lowered_from = None;
    let h = match options.height {
        Some(hh) if !(hh.is_finite() && hh > 0.0) => {
            return Err(Error::invalid_argument(format!(
                "the height {hh} must be a positive number of metres"
            ))
            .with_fix("give --height in metres, e.g. 0.08"))
        }
        Some(hh) => {
            let h = reference + hh;
            // A flat top (a retail scan's cut, cap faces, a given plane) is cut at itself, as
            // --at-plane does; an open or rounded one just under its lowest point.
            let lowered = match source {
                PlaneSource::FlatCut | PlaneSource::CapMask | PlaneSource::Given => 0.0,
                PlaneSource::OpenBoundary | PlaneSource::Sole => top - TOP_MARGIN,
            };
            if h < top - tol {
                h
            } else if options.lower_to_top && lowered - reference >= MIN_LOWERED_HEIGHT {
                lowered_from = Some(hh);
                lowered
            } else {
                return Err(Error::invalid_argument(format!(
                    "the height {hh} m reaches the scan's slice plane, which is only {:.4} m above the {}",
                    top - reference,
                    if reference == lowest { "lowest point" } else { "heel" }
                ))
                .with_fix(format!("use a --height below {:.4}", top - reference)));
            }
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
        height: match lowered_from {
            Some(_) => Some(h - reference),
            None => options.height,
        },
        lowered_from,
        from: options.from,
        ankle_length: h - zmin,
        cap: report,
        dropped_components,
        dropped_faces,
        convention: located.as_ref().map(|f| f.convention()),
        side: located.as_ref().map(|f| f.side()),
        left_out,
        fill_faces,
    })
    .and_then(|s| {
        // A plane the caller gave is theirs; one the geometry chose is checked.
        if options.check && s.plane_source != PlaneSource::Given {
            check_result(&s)?;
        }
        Ok(s)
    })
}

/// Whether `mesh` is foot-sized (10–45 cm across): the geometry is asked to place only
/// feet; anything else with an open boundary is cut from its longest loop as before.
fn is_foot_like(mesh: &Mesh) -> bool {
    let e = crate::units::extent(mesh);
    (0.1..=0.6).contains(&e)
}

/// Closes the open sole of a sliced mesh standing on `floor` (normal pointing away from
/// the foot): every boundary loop within [`SOLE_OPENING_HEIGHT`] of the floor (the outline
/// of the sole, the openings under the toes) is filled from below. Returns the faces added;
/// a loop whose outline crosses itself seen from below is left open.
fn fill_open_sole(mesh: &mut Mesh, floor: &Plane) -> usize {
    let mut added = 0;
    for lp in crate::mesh::boundary_loops(mesh) {
        let low =
            lp.iter().all(|&v| -floor.distance(mesh.positions[v as usize].as_dvec3()) < SOLE_OPENING_HEIGHT);
        if low && lp.len() >= 3 {
            added += fill::fill_from_below(mesh, &lp, floor.normal).unwrap_or(0);
        }
    }
    added
}

/// How far above the floor an opening of a standing scan may reach and still be the part of
/// the sole the scanner never saw, metres.
pub const SOLE_OPENING_HEIGHT: f64 = 0.04;

/// Refuses a result that is not a foot: the length along +X outside 10–45 cm, a breadth
/// outside a fifth to two thirds of it, or a cap (where the leg was) centred beyond 60 % of
/// its length or spanning more than 90 % of it (a tube of leg, a foot cut lengthwise; a
/// dorsiflexed foot's cut reaches over the instep to some 80 %).
fn check_result(s: &Sliced) -> Result<()> {
    let m = &s.mesh;
    let (lo, hi) = m.bounds().unwrap_or_default();
    let (length, breadth) = ((hi.x - lo.x) as f64, (hi.y - lo.y) as f64);
    let read = match (&s.convention, s.plane_source) {
        (Some(c), _) => format!(" (the scan was read as: {c})"),
        (None, source) => format!(" (slice plane from {})", source.name()),
    };
    let fix =
        "give the slice plane with --plane px,py,pz,nx,ny,nz (normal up the leg), or, for a posed foot \
               (plantarflexed, on tiptoe) that the height cuts down to its forefoot, a higher --height";
    if !(crate::foot::locate::LENGTH_RANGE.0..=crate::foot::locate::LENGTH_RANGE.1).contains(&length)
        || !(0.2 * length..=0.67 * length).contains(&breadth)
    {
        return Err(Error::invalid_data(format!(
            "the sliced result is not a foot: it is {:.0} mm long and {:.0} mm wide along the canonical X and Y{read}",
            length * 1e3,
            breadth * 1e3
        ))
        .with_fix(fix));
    }
    if let Some(cap) = m.face_mask(CAP_ATTRIBUTE) {
        let xs: Vec<f32> =
            (0..m.faces.len()).filter(|&f| cap[f]).flat_map(|f| m.triangle(f).map(|p| p.x)).collect();
        if !xs.is_empty() {
            let (c0, c1) = xs.iter().fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
            let centre = xs.iter().sum::<f32>() / xs.len() as f32;
            let behind = (centre - lo.x) as f64 / length;
            let span = (c1 - c0) as f64 / length;
            if behind > 0.6 || span > 0.9 {
                return Err(Error::invalid_data(format!(
                    "the sliced result is not a foot: its cut (where the leg was) spans {:.0} % of its length, centred {:.0} % of the way along it, where a foot's ankle is over the heel{read}",
                    100.0 * span,
                    100.0 * behind
                ))
                .with_fix(fix));
            }
        }
    }
    Ok(())
}
