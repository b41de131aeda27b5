//! Where the foot is in a mesh, from its geometry alone: the leg axis, the sole plane,
//! heel → toe, left or right, for a scan in any placement and any of the conventions
//! scanners write.
//!
//! 1. **Pieces.** Corners at bit-identical positions are welded (a triangle soup has no
//!    edges to follow otherwise); the connected pieces are classified ([`super::bodies`]):
//!    feet, floor sheets, fragments. One or two feet are located; the rest is reported.
//! 2. **Cues** ([`super::cues`]): the foot's open boundary loops and flat regions, each a
//!    plane with the body on one side. A *leg cut* is a cue where the body ends (nothing
//!    beyond it), roughly round (at most [`LEG_ELONGATION`] long for its width), 3–25 cm
//!    across and at least [`LEG_MIN_WIDTH`] wide, with the foot reaching out beyond it
//!    (less than [`SOLE_INSIDE`] of the surface over it), at least 5 cm below it, and one
//!    end of the foot (the toes) hanging far below it ([`LEG_FAR_END`]). A *sole* is a cue where the body ends that is 12–45
//!    cm long and at least [`SOLE_ELONGATION`] times as long as it is wide, with the foot
//!    standing over it (at least [`SOLE_INSIDE`] of the surface over its extent), rising at
//!    least 4 cm above it, the body's far side (the ankle) shorter than it, and neither end
//!    of the foot high over it: the outline of a sole the scanner never saw, or a sole
//!    pressed flat on its glass. (A cap low over the ankle
//!    is long too, and a heel pressed on glass is round: the ends tell them from a sole
//!    and a cut.) A flat region made mostly of faces its writer marked `cap` (find-slice's
//!    output) is the leg cut whatever its shape: a standing foot cut at 8 cm has no toes
//!    hanging below it. Unmarked, a cut that low is taken by the foot spreading out below
//!    it: its far side (the sole) at least [`LOW_CUT_SPREAD`] times as long as the cut.
//! 3. **Up.** +Z is the leg cut's normal when there is one (FIND's canonical frame: the
//!    slice plane's normal), else the sole's. With neither, the support plane of the
//!    surface that looks most like a sole is searched for over 1,000 directions
//!    ([`search_sole`]): the plane under the surface whose contact patch (within 6 mm) is
//!    long and narrow like a footprint and has the highest part of the foot (the ankle)
//!    over one end of it.
//! 4. **Heel → toe.** With a leg cut, +X is the long axis, seen along the leg, of the
//!    foot's lower part, pointing the way of the vector from the cut's centre to the
//!    surface's centroid (the ankle sits over the heel; `find-slice`'s frame;
//!    [`super::axis`]); otherwise the long axis of the footprint (the surface within 5 cm
//!    of the lowest point), pointing away from the highest part (the ankle, over the heel).
//! 5. **Side.** Left or right from the arch and the hallux ([`super::side`]).
//! 6. **A foot?** The result is refused unless its length is 10–45 cm and its breadth a
//!    fifth to two thirds of it, with the measured extents in the message.

use glam::{DMat3, DVec2, DVec3};

use super::bodies::{bodies, submesh, Body, BodyKind};
use super::cues::{self, Cue, CueKind};
use crate::error::{Error, Result};
use crate::geometry::{Frame, Plane};
use crate::mesh::Mesh;

/// How the scan ends at the leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Top {
    /// Open: the scanner's cut (Foot3D's scans).
    Open,
    /// Closed flat (retail scanners).
    Flat,
    /// Closed without a flat cut (a rounded top), or no leg cut found.
    Closed,
}

/// What the scan has under the foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sole {
    /// A scanned sole (a foot scanned in the air).
    Surface,
    /// A sole pressed flat on the scanner's glass.
    Flat,
    /// No sole: the foot stood on the floor, the scan is open there.
    Open,
}

/// Which foot to take when a mesh holds two.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FootChoice {
    /// The only foot; two feet are refused, naming the choice.
    #[default]
    Only,
    /// The left one.
    Left,
    /// The right one.
    Right,
}

/// A foot found in a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Located {
    /// The faces of the input mesh that make this foot.
    pub faces: Vec<u32>,
    /// Input → canonical: +Z up (the leg cut's normal, else the sole's), +X heel → toe,
    /// +Y = Z × X; x = 0 at the back of the heel, y = 0 mid-footprint, z = 0 at the lowest
    /// point. Rigid (no mirroring): a right foot has its medial side at +Y.
    pub frame: Frame,
    /// Whether it is a right foot.
    pub right: bool,
    /// The side evidence ([`super::side::side_score`], metres; its size is the confidence).
    pub side_score: f64,
    /// How the scan ends at the leg.
    pub top: Top,
    /// What it has under the foot.
    pub sole: Sole,
    /// The leg cut's cue (input coordinates).
    pub leg: Option<Cue>,
    /// The sole's cue (input coordinates).
    pub floor: Option<Cue>,
    /// Extent along +X (heel → toe), metres: the foot's length, give or take the heel's
    /// curve and a leg that leans back beyond it.
    pub length: f64,
    /// Extent along +Y, metres.
    pub breadth: f64,
    /// Height along +Z, metres.
    pub height: f64,
    /// What the up direction came from.
    pub up_from: &'static str,
}

impl Located {
    /// The scan's convention in words, as messages give it.
    pub fn convention(&self) -> String {
        let top = match self.top {
            Top::Open => "open at the leg",
            Top::Flat => "cut flat and closed at the leg",
            Top::Closed => "closed at the top",
        };
        match self.sole {
            Sole::Surface => top.to_string(),
            Sole::Flat => format!("standing, sole pressed flat, {top}"),
            Sole::Open => format!("standing, open at the sole, {top}"),
        }
    }

    /// This foot's part of `mesh` (the mesh it was located in), with everything it carries
    /// (masks, UVs, keypoints), corners a writer split welded: the other foot, floor
    /// fragments and noise left out.
    pub fn part_of(&self, mesh: &Mesh) -> Mesh {
        let mut m = mesh.clone();
        m.keep_faces(&self.faces);
        m.weld_coincident();
        m
    }

    /// `left` or `right`.
    pub fn side(&self) -> &'static str {
        if self.right {
            "right"
        } else {
            "left"
        }
    }
}

/// Everything in a mesh: the feet found, and the pieces that are not feet.
#[derive(Debug, Clone, PartialEq)]
pub struct Survey {
    /// The feet, left first.
    pub feet: Vec<Located>,
    /// The other pieces: what they are, their face count and area (m²).
    pub others: Vec<(BodyKind, usize, f64)>,
}

impl Survey {
    /// The pieces that are not feet, in words (`1 floor fragment (1,200 faces), 3 fragments`).
    pub fn others_text(&self) -> Option<String> {
        if self.others.is_empty() {
            return None;
        }
        let mut parts = Vec::new();
        for kind in [BodyKind::Floor, BodyKind::Fragment] {
            let of: Vec<_> = self.others.iter().filter(|o| o.0 == kind).collect();
            if !of.is_empty() {
                let faces: usize = of.iter().map(|o| o.1).sum();
                parts.push(format!(
                    "{} {}{} ({faces} faces)",
                    of.len(),
                    kind.name(),
                    if of.len() > 1 { "s" } else { "" }
                ));
            }
        }
        Some(parts.join(", "))
    }
}

/// A leg cut is at most this many times as long as it is wide (a cut low over the ankle
/// reaches forward over the instep).
pub const LEG_ELONGATION: f64 = 2.6;
/// Below a leg cut, one end of the foot (the toes) lies on average at least this deep, as a
/// fraction of the foot's depth below the cut ([`Cue::ends`]); above a sole, neither end
/// rises on average that high (the heel end's surface is mostly heel, the leg above it is
/// narrow). Measured: legs and caps 0.72–0.95, soles 0.39–0.48.
pub const LEG_FAR_END: f64 = 0.6;
/// A leg cut is at least this wide every way, metres: a slit the scanner left between the
/// toes or under the arch (2–3 cm by 5–8 mm in find-synth's standing scans) is no leg.
pub const LEG_MIN_WIDTH: f64 = 0.03;
/// Below a leg cut low over the ankle the foot's far side (the sole) is at least this many
/// times as long as the cut; over a sole the far side (the ankle) is shorter than the sole.
/// Measured: cuts at 6.5–9.5 cm 1.46–1.98; soles 0.5–0.6.
pub const LOW_CUT_SPREAD: f64 = 1.25;
/// The least share of the surface under a low leg cut: a heel pressed on glass, whose far
/// side is long too, has some 0.17 over it; low cuts 0.52–0.69.
pub const LOW_CUT_INSIDE: f64 = 0.4;
/// A sole is at least this many times as long as it is wide.
pub const SOLE_ELONGATION: f64 = 1.8;
/// The share of the surface over a sole's extent that tells a sole from a leg cut.
pub const SOLE_INSIDE: f64 = 0.7;
/// Feet are 10–45 cm long.
pub const LENGTH_RANGE: (f64, f64) = (0.10, 0.45);
/// Surface samples each foot is judged on.
const SAMPLES: usize = 20_000;

/// The body lies on one side of the cue: the cue is where it ends.
fn is_extreme(c: &Cue) -> bool {
    c.outside < 0.02
}

fn is_leg(c: &Cue) -> bool {
    is_extreme(c)
        && (0.03..=0.25).contains(&c.major)
        && c.major <= LEG_ELONGATION * c.minor
        && c.minor >= LEG_MIN_WIDTH
        && c.depth >= 0.05
        && c.inside < SOLE_INSIDE
        && c.ends.1 >= LEG_FAR_END
}

/// A leg cut low over the ankle: at least [`LOW_CUT_INSIDE`] of the surface under it (it
/// reaches from the back of the ankle over the instep), the foot's far side (its sole) at
/// least [`LOW_CUT_SPREAD`] times as long as the cut and foot-long, 4 cm or more below it.
fn is_low_leg(c: &Cue) -> bool {
    is_extreme(c)
        && (0.03..=0.30).contains(&c.major)
        && c.minor >= LEG_MIN_WIDTH
        && c.depth >= 0.04
        && c.inside >= LOW_CUT_INSIDE
        && c.far_major >= LOW_CUT_SPREAD * c.major
        && (LENGTH_RANGE.0..=LENGTH_RANGE.1).contains(&c.far_major)
}

fn is_sole(c: &Cue) -> bool {
    is_extreme(c)
        && c.far_major < c.major
        && (0.12..=0.45).contains(&c.major)
        && c.major >= SOLE_ELONGATION * c.minor
        && c.depth >= 0.04
        && c.inside >= SOLE_INSIDE
        && c.ends.1 < LEG_FAR_END
}

/// Every foot in `mesh` (metres, any placement), and what else it holds. Fails when no
/// piece is a foot (with the measured extents), or a foot's frame cannot be found.
pub fn survey(mesh: &Mesh) -> Result<Survey> {
    if mesh.faces.is_empty() {
        return Err(Error::invalid_data("the mesh has no faces").with_fix("give a triangle mesh of a foot"));
    }
    if let Some(i) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return Err(Error::invalid_data(format!("vertex {i} has a non-finite coordinate"))
            .with_fix("remove or repair the NaN/infinite vertices"));
    }
    let welded = crate::mesh::welded_topology(mesh);
    let pieces = bodies(&welded);
    // The faces a writer marked as the cap over the leg cut (find-slice's `cap`).
    let cap = mesh.face_mask(crate::mesh::CAP_ATTRIBUTE).filter(|c| c.len() == mesh.face_count());
    // The faces a writer marked as closing an opening no scanner saw (find-slice's `fill`).
    let fill = mesh.face_mask(crate::mesh::FILL_ATTRIBUTE).filter(|c| c.len() == mesh.face_count());
    let mut feet = Vec::new();
    let mut others = Vec::new();
    let mut refusal = None;
    for b in pieces {
        if b.kind != BodyKind::Foot {
            others.push((b.kind, b.faces.len(), b.area));
            continue;
        }
        if feet.len() == 2 {
            others.push((BodyKind::Fragment, b.faces.len(), b.area));
            continue;
        }
        match locate_body(&welded, &b, cap.as_deref(), fill.as_deref()) {
            Ok(l) => feet.push(l),
            // A large piece that is not a foot (a platform, a second object) is set aside;
            // the first refusal is what a mesh without any foot reports.
            Err(e) => {
                refusal.get_or_insert(e);
                others.push((BodyKind::Fragment, b.faces.len(), b.area));
            }
        }
    }
    if feet.is_empty() {
        return Err(
            refusal.unwrap_or_else(|| Error::invalid_data("the mesh has no piece that could be a foot"))
        );
    }
    feet.sort_by_key(|f| f.right);
    Ok(Survey { feet, others })
}

/// The one foot in `mesh` (or the one `choice` names when it holds both), with
/// [`survey`]'s other pieces.
pub fn locate(mesh: &Mesh, choice: FootChoice) -> Result<(Located, Survey)> {
    let mut s = survey(mesh)?;
    let pick = match (choice, s.feet.len()) {
        (FootChoice::Only, 1) => 0,
        (FootChoice::Only, _) => {
            let sides: Vec<&str> = s.feet.iter().map(Located::side).collect();
            return Err(Error::invalid_data(format!(
                "the mesh holds two feet ({} and {})",
                sides[0], sides[1]
            ))
            .with_fix("choose one with --foot left or --foot right"));
        }
        (FootChoice::Left | FootChoice::Right, _) => {
            let right = choice == FootChoice::Right;
            match s.feet.iter().position(|f| f.right == right) {
                Some(i) => i,
                None if s.feet.len() == 1 => {
                    return Err(Error::invalid_data(format!(
                        "the mesh holds one foot, a {} one, not a {} one",
                        s.feet[0].side(),
                        if right { "right" } else { "left" }
                    ))
                    .with_fix("leave out --foot (or give --side if the side was misread)"))
                }
                None => {
                    return Err(Error::invalid_data(format!(
                        "the mesh holds two feet, both read as {}",
                        s.feet[0].side()
                    ))
                    .with_fix("split the file into one foot each"))
                }
            }
        }
    };
    let foot = s.feet.remove(pick);
    Ok((foot, s))
}

/// Locates the foot made of `body`'s faces of `welded` (`cap`, `fill`: the faces a writer
/// marked as the cap over the leg cut and as closing an unseen opening, per face of `welded`).
fn locate_body(welded: &Mesh, body: &Body, cap: Option<&[bool]>, fill: Option<&[bool]>) -> Result<Located> {
    let m = submesh(welded, &body.faces);
    let samples: Vec<DVec3> =
        m.sample_surface_points(SAMPLES, 0x0f00_7f3a).iter().map(|p| p.as_dvec3()).collect();
    if samples.is_empty() {
        return Err(
            Error::invalid_data("the mesh has no surface area").with_fix("give a triangle mesh of a foot")
        );
    }
    let mut all = cues::loops(&m, &samples);
    all.extend(cues::flats(&m, &samples));
    // A cap its writer marked (find-slice's `cap` faces) is where the leg was cut, however
    // low: the flat region made mostly of marked faces. (A standing foot cut at 8 cm has no
    // toes hanging below its cut, so the shape rules below need not take it for one.)
    let marked = cap.and_then(|cap| {
        all.iter()
            .filter(|c| c.kind == CueKind::Flat && is_extreme(c) && !c.faces.is_empty())
            .filter(|c| {
                let on_cap = c.faces.iter().filter(|&&f| cap[body.faces[f as usize] as usize]).count();
                2 * on_cap >= c.faces.len()
            })
            .max_by(|a, b| a.area.total_cmp(&b.area))
            .cloned()
    });
    // The foot spreads out below a leg cut: of two candidates (a heel patch on glass looks
    // like a cut from below), the one with the longer far side.
    let strict = marked.or_else(|| {
        all.iter().filter(|c| is_leg(c)).max_by(|a, b| a.far_major.total_cmp(&b.far_major)).cloned()
    });
    // A leg cut low over the ankle (a retail scan cut at 6–8 cm): the toes do not hang far
    // below it, but the foot spreads out below it, longer than the cut.
    let low = strict
        .or_else(|| all.iter().filter(|c| is_low_leg(c)).max_by(|a, b| a.area.total_cmp(&b.area)).cloned());
    // A leg cut no rule above recognises (a foot plantarflexed far down the leg's axis,
    // turned out of the plane): the longest open loop where the body ends that is not a sole.
    let leg = low.or_else(|| {
        all.iter()
            .filter(|c| {
                c.kind == CueKind::Loop
                    && is_extreme(c)
                    && !is_sole(c)
                    && c.depth >= 0.05
                    && c.minor >= LEG_MIN_WIDTH
            })
            .max_by(|a, b| a.perimeter.total_cmp(&b.perimeter))
            .cloned()
    });
    let floor = all
        .iter()
        .filter(|c| is_sole(c) && leg.as_ref().is_none_or(|l| l.plane.normal.dot(c.plane.normal) < 0.0))
        .max_by(|a, b| a.area.total_cmp(&b.area))
        .cloned();
    let (z, up_from) = match (&leg, &floor) {
        (Some(l), _) => {
            (l.plane.normal, if l.kind == CueKind::Loop { "the open leg cut" } else { "the flat leg cut" })
        }
        (None, Some(f)) => {
            (-f.plane.normal, if f.kind == CueKind::Loop { "the open sole" } else { "the flat sole" })
        }
        (None, None) => (
            search_sole(&samples).ok_or_else(|| {
                not_a_foot(&body.extents, "it has no leg cut, no sole and no footprint-like underside")
            })?,
            "the support plane under the footprint",
        ),
    };
    let x = heel_to_toe(&samples, z, leg.as_ref().map(|l| l.plane.point))
        .ok_or_else(|| not_a_foot(&body.extents, "heel and toes cannot be told apart"))?;
    let y = z.cross(x);
    let rotation = DMat3::from_cols(x, y, z).transpose();
    let mut local: Vec<DVec3> = samples.iter().map(|s| rotation * *s).collect();
    let zmin = local.iter().map(|p| p.z).fold(f64::MAX, f64::min);
    // The whole body: in a frame up the leg, which leans back from the sole, the toes
    // stand higher than the heel, and a slab over the lowest point would miss them.
    let (x0, x1) = super::extent(&local, |p| p.x);
    let (y0, y1) = super::extent(&local, |p| p.y);
    let origin = DVec3::new(x0, 0.5 * (y0 + y1), zmin);
    for p in &mut local {
        *p -= origin;
    }
    let height = local.iter().map(|p| p.z).fold(0.0, f64::max);
    let (length, breadth) = (x1 - x0, y1 - y0);
    // With a leg cut, the frame is the leg's, and a posed foot (plantarflexed, turned)
    // need not lie along its X: only its size is judged. Without one, the footprint is.
    let implausible = match &leg {
        Some(_) => !(LENGTH_RANGE.0..=2.0 * LENGTH_RANGE.1).contains(&body.extents[0]),
        None => {
            !(LENGTH_RANGE.0..=LENGTH_RANGE.1).contains(&length)
                || !(0.2 * length..=0.67 * length).contains(&breadth)
        }
    };
    if implausible {
        return Err(not_a_foot(
            &body.extents,
            &format!(
                "read as a foot it would be {:.0} mm long and {:.0} mm wide (a foot is {:.0}–{:.0} mm long and a fifth to two thirds as wide)",
                length * 1e3,
                breadth * 1e3,
                LENGTH_RANGE.0 * 1e3,
                LENGTH_RANGE.1 * 1e3
            ),
        ));
    }
    // The side on the foot stood level on its sole (a leg cut leaning back pitches it).
    let lv = super::level::level(&local);
    let mut standing: Vec<DVec3> = local.iter().map(|p| lv * *p).collect();
    let (sx, _) = super::extent(&standing, |p| p.x);
    let (sz, _) = super::extent(&standing, |p| p.z);
    for p in &mut standing {
        p.x -= sx;
        p.z -= sz;
    }
    let open_sole = floor.as_ref().is_some_and(|f| f.kind == CueKind::Loop);
    // A sole closed by find-slice (its `fill` faces) is no evidence of the arch or of the
    // floor contact: the side is read on the surface the scanner saw, as on the open scan.
    let seen: Vec<u32> = fill
        .map_or_else(Vec::new, |fill| body.faces.iter().copied().filter(|&f| !fill[f as usize]).collect());
    let score = if !seen.is_empty() && seen.len() < body.faces.len() {
        let seen_samples = submesh(welded, &seen).sample_surface_points(SAMPLES, 0x0f00_7f3a);
        let mut seen_standing: Vec<DVec3> =
            seen_samples.iter().map(|p| lv * (rotation * p.as_dvec3() - origin)).collect();
        let (sx, _) = super::extent(&seen_standing, |p| p.x);
        let (sz, _) = super::extent(&seen_standing, |p| p.z);
        for p in &mut seen_standing {
            p.x -= sx;
            p.z -= sz;
        }
        super::side::side_score_of(&seen_standing, true)
    } else {
        super::side::side_score_of(&standing, open_sole)
    };
    let top = match &leg {
        Some(l) if l.kind == CueKind::Loop => Top::Open,
        Some(_) => Top::Flat,
        None => Top::Closed,
    };
    let sole = match &floor {
        Some(f) if f.kind == CueKind::Loop => Sole::Open,
        Some(_) => Sole::Flat,
        None => Sole::Surface,
    };
    let faces_in_input = body.faces.clone();
    let frame = Frame { rotation, translation: -origin };
    let map_cue = |c: Option<Cue>| {
        // Vertex indices of the sub-mesh are not the input's: keep the geometry only.
        c.map(|mut c| {
            c.vertices.clear();
            c.faces.clear();
            c
        })
    };
    Ok(Located {
        faces: faces_in_input,
        frame,
        right: score > 0.0,
        side_score: score,
        top,
        sole,
        leg: map_cue(leg),
        floor: map_cue(floor),
        length,
        breadth,
        height,
        up_from,
    })
}

fn not_a_foot(extents: &[f64; 3], why: &str) -> Error {
    let size = extents[0];
    let fix = if size > 5.0 {
        "it looks like millimetres or centimetres: pass --units mm or --units cm".to_string()
    } else if size < 0.05 {
        "check the units (a foot is about 0.25 m long in metres)".to_string()
    } else {
        "give a scan of one foot; a foot the geometry cannot place takes its slice plane \
         (--plane px,py,pz,nx,ny,nz) or, in the canonical frame already, --frame canonical"
            .to_string()
    };
    Error::invalid_data(format!(
        "the mesh is not a foot as far as its geometry tells: {why} (its piece is {:.0} × {:.0} × {:.0} mm)",
        extents[0] * 1e3,
        extents[1] * 1e3,
        extents[2] * 1e3
    ))
    .with_fix(fix)
}

/// Points on the plane across `z`, in a basis `(u, v)` of it.
fn basis(z: DVec3) -> (DVec3, DVec3) {
    let u = z.any_orthonormal_vector();
    (u, z.cross(u))
}

/// The principal direction (unit, 2D) of `points`, and their centroid.
fn principal(points: &[DVec2]) -> Option<(DVec2, DVec2)> {
    if points.len() < 3 {
        return None;
    }
    let m = points.iter().copied().sum::<DVec2>() / points.len() as f64;
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for p in points {
        let d = *p - m;
        a += d.x * d.x;
        b += d.y * d.y;
        c += d.x * d.y;
    }
    let t = 0.5 * (2.0 * c).atan2(a - b);
    Some((DVec2::new(t.cos(), t.sin()), m))
}

/// +X for up `z`: with a leg cut, the long axis of the foot's lower part pointing from the
/// leg's centre towards the centroid ([`super::axis::long_axis`]; that direction itself
/// when the part is not elongated), else along the footprint's long axis away from the
/// highest part. `None` when neither decides.
fn heel_to_toe(samples: &[DVec3], z: DVec3, leg_centre: Option<DVec3>) -> Option<DVec3> {
    let centroid = samples.iter().copied().sum::<DVec3>() / samples.len() as f64;
    if let Some(c) = leg_centre {
        let d = centroid - c;
        let along = d - d.dot(z) * z;
        if along.length() > 0.01 {
            let weighted: Vec<(DVec3, f64)> = samples.iter().map(|&s| (s, 1.0)).collect();
            return Some(super::axis::long_axis(&weighted, z, along).unwrap_or(along.normalize()));
        }
    }
    let h: Vec<f64> = samples.iter().map(|s| s.dot(z)).collect();
    let (lo, hi) = h.iter().fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let (u, v) = basis(z);
    let flat = |s: &DVec3| DVec2::new(s.dot(u), s.dot(v));
    let low: Vec<DVec2> = samples
        .iter()
        .zip(&h)
        .filter(|(_, &t)| t < lo + 0.05f64.min(0.4 * (hi - lo)))
        .map(|(s, _)| flat(s))
        .collect();
    let (dir, mid) = principal(&low)?;
    let high: Vec<DVec2> =
        samples.iter().zip(&h).filter(|(_, &t)| t > lo + 0.6 * (hi - lo)).map(|(s, _)| flat(s)).collect();
    let top = high.iter().copied().sum::<DVec2>() / high.len().max(1) as f64;
    let (a, b) = low.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.dot(dir)), b.max(p.dot(dir))));
    let t = (top - mid).dot(dir);
    // The ankle stands over the back: at least a tenth of the length behind mid-foot.
    if high.is_empty() || t.abs() < 0.1 * (b - a) {
        return None;
    }
    let d = if t < 0.0 { dir } else { -dir };
    Some((d.x * u + d.y * v).normalize())
}

/// The up direction of a foot with neither a leg cut nor a sole cue: over directions on a
/// Fibonacci sphere, the support plane whose contact patch (the surface within 6 mm of it)
/// is 12–45 cm long, at least [`SOLE_ELONGATION`] times as long as wide, with the highest
/// part of the foot (the top 40 %) over one end of it (at least 12 % of its length off its
/// middle) and at most 70 % as long as the patch (the ankle, not the other side of a foot
/// lying on its side), and with the most surface in contact. `None` when no direction
/// qualifies.
pub fn search_sole(samples: &[DVec3]) -> Option<DVec3> {
    // Every fifth sample is enough to judge a direction.
    let pts: Vec<DVec3> = samples.iter().step_by(5).copied().collect();
    let n = 1000;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut best: Option<(usize, DVec3)> = None;
    for i in 0..n {
        let zc = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
        let r = (1.0 - zc * zc).sqrt();
        let up = DVec3::new(r * (golden * i as f64).cos(), r * (golden * i as f64).sin(), zc);
        let h: Vec<f64> = pts.iter().map(|p| p.dot(up)).collect();
        let (lo, hi) = h.iter().fold((f64::MAX, f64::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        if hi - lo < 0.04 {
            continue;
        }
        let (u, v) = basis(up);
        let contact: Vec<DVec2> = pts
            .iter()
            .zip(&h)
            .filter(|(_, &t)| t < lo + 0.015)
            .map(|(p, _)| DVec2::new(p.dot(u), p.dot(v)))
            .collect();
        if best.is_some_and(|(c, _)| contact.len() <= c) {
            continue;
        }
        let Some((dir, mid)) = principal(&contact) else { continue };
        let across = DVec2::new(-dir.y, dir.x);
        let span = |d: DVec2| {
            let (a, b) =
                contact.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.dot(d)), b.max(p.dot(d))));
            b - a
        };
        let (major, minor) = (span(dir), span(across));
        if !(0.12..=0.45).contains(&major) || major < SOLE_ELONGATION * minor {
            continue;
        }
        let high: Vec<DVec2> = pts
            .iter()
            .zip(&h)
            .filter(|(_, &t)| t > lo + 0.6 * (hi - lo))
            .map(|(p, _)| DVec2::new(p.dot(u), p.dot(v)))
            .collect();
        let top = high.iter().copied().sum::<DVec2>() / high.len().max(1) as f64;
        if high.is_empty() || (top - mid).dot(dir).abs() < 0.12 * major {
            continue;
        }
        // Above a sole stands the ankle, short in the plane; beside a foot lying on its
        // side, the other side of the foot, as long as the foot.
        let (far_major, _) = principal(&high).map_or((0.0, ()), |(d, _)| {
            let (a, b) =
                high.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.dot(d)), b.max(p.dot(d))));
            (b - a, ())
        });
        if far_major > 0.7 * major {
            continue;
        }
        best = Some((contact.len(), up));
    }
    best.map(|(_, up)| up)
}

/// The plane `z = height` of the canonical frame in input coordinates, normal up.
pub fn plane_at(located: &Located, height: f64) -> Plane {
    let inv = located.frame.rotation.transpose();
    let point = inv * (DVec3::new(0.0, 0.0, height) - located.frame.translation);
    Plane { point, normal: inv * DVec3::Z }
}
