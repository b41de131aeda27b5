//! The measuring: the foot placed in its frame, the sole plane, the cuts at the instep and the
//! ball, the toe tips, the girths and breadths ([`measure`], [`measure_all`], [`measure_in_frame`]).

use std::collections::BTreeMap;

use glam::{DVec2, DVec3};

use super::extremes::{band, section_extremes, y_extremes};
use super::*;
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// Area-weighted samples (seeded) that the landmarks are found on besides the vertices, so
/// that extremes and the toe profile are dense however the mesh is tessellated (a
/// 1,000-vertex FIND sample, a scan whose every corner a writer split).
pub const SURFACE_SAMPLES: usize = 40_000;

/// How much the dorsum must rise behind the instep (towards the ankle, from 0.5 L to
/// 0.4 L) for the instep to be the foot's own, metres: a foot's rises 10 mm or more there,
/// a cut's cap is flat.
pub const INSTEP_RISE: f64 = 0.001;

/// How near (metres) the instep may lie to a cap or an open boundary and still be the
/// foot's own.
pub const INSTEP_CUT_DISTANCE: f64 = 0.003;

/// Whether the mesh is cut at the instep: the instep lies within [`INSTEP_CUT_DISTANCE`] of
/// a cap face (faces marked `cap`: a sliced scan) or of an open boundary's corner (a scan
/// cut open through it), or nothing behind it, towards the ankle, stands more than
/// [`INSTEP_RISE`] above it (an unmarked flat cut). `loops` are the welded mesh's open
/// boundaries, `local_vertices` the mesh's vertices in the foot frame, `local` every point
/// measured on.
fn cut_at_instep(
    mesh: &Mesh,
    loops: &[Vec<u32>],
    local_vertices: &[DVec3],
    local: &[DVec3],
    l: f64,
    instep: DVec3,
) -> bool {
    let near = |v: u32| local_vertices[v as usize].distance(instep) < INSTEP_CUT_DISTANCE;
    if let Some(cap) = mesh.face_mask(crate::mesh::CAP_ATTRIBUTE) {
        let p = instep.as_vec3();
        let on_cap = mesh.faces.iter().zip(cap).any(|(f, c)| {
            let [a, b, t] = f.map(|v| local_vertices[v as usize].as_vec3());
            c && (crate::geometry::bvh::closest_on_triangle(p, a, b, t).0.distance(p) as f64)
                < INSTEP_CUT_DISTANCE
        });
        if on_cap {
            return true;
        }
    }
    if loops.iter().flatten().any(|&v| near(v)) {
        return true;
    }
    let behind =
        local.iter().filter(|p| p.x > 0.4 * l && p.x < 0.5 * l).map(|p| p.z).fold(f64::MIN, f64::max);
    behind <= instep.z + INSTEP_RISE
}

/// The extent across the axis.
fn breadth(points: &[DVec3]) -> f64 {
    let (lo, hi) = frame::extent(points, |p| p.y);
    hi - lo
}

/// Toe tips: the peaks of the forefoot's front profile (the most anterior point in every
/// 1 mm strip across the axis) that stand out by at least 1.5 mm from the grooves on both
/// sides, medial (−y) first, as (x, y).
pub fn toe_tips(local: &[DVec3]) -> Vec<DVec2> {
    let l = local.iter().map(|p| p.x).fold(f64::MIN, f64::max);
    let front: Vec<&DVec3> = local.iter().filter(|p| p.x > 0.7 * l && p.z < 0.3 * l).collect();
    if front.is_empty() {
        return Vec::new();
    }
    let bin = 0.001;
    let (y0, y1) = frame::extent(front.iter().copied(), |p| p.y);
    let n = ((y1 - y0) / bin) as usize + 1;
    let mut profile = vec![f64::NAN; n];
    let mut at = vec![DVec2::ZERO; n];
    for p in &front {
        let b = (((p.y - y0) / bin) as usize).min(n - 1);
        if !(profile[b] >= p.x) {
            profile[b] = p.x;
            at[b] = DVec2::new(p.x, p.y);
        }
    }
    // The strips that have points, in order across the axis.
    let strips: Vec<usize> = (0..n).filter(|&b| !profile[b].is_nan()).collect();
    let v: Vec<f64> = strips.iter().map(|&b| profile[b]).collect();
    let prominence = 0.0015;
    let mut tips = Vec::new();
    for i in 0..v.len() {
        // A peak: higher than the strip before (plateaus count once), not lower than the next.
        if (i > 0 && v[i - 1] >= v[i]) || (i + 1 < v.len() && v[i + 1] > v[i]) {
            continue;
        }
        // The lowest groove on each side before the profile rises above this peak; a side
        // with nothing on it does not hold the peak down.
        let side_min = |range: &mut dyn Iterator<Item = usize>| {
            let mut m = f64::NEG_INFINITY;
            let mut first = true;
            for k in range {
                if v[k] > v[i] {
                    break;
                }
                m = if first { v[k] } else { m.min(v[k]) };
                first = false;
            }
            m
        };
        let left = side_min(&mut (0..i).rev());
        let right = side_min(&mut (i + 1..v.len()));
        if v[i] - left.max(right) >= prominence {
            tips.push(at[strips[i]]);
        }
    }
    // No toe stands medial of the longest and more than HALLUX_SHORTFALL behind it (a Greek
    // hallux is a few mm short): such a peak is a kink of the medial outline (a bunion's).
    if let Some(k) = (0..tips.len()).max_by(|&a, &b| tips[a].x.total_cmp(&tips[b].x)) {
        let best = tips[k].x;
        let mut i = 0;
        tips.retain(|t| {
            i += 1;
            i > k || t.x >= best - HALLUX_SHORTFALL
        });
    }
    // At most five: the most anterior.
    while tips.len() > 5 {
        let k = (0..tips.len()).min_by(|&a, &b| tips[a].x.total_cmp(&tips[b].x)).expect("tips");
        tips.remove(k);
    }
    tips
}

/// Where along the foot (fractions of its length) the metatarsal heads are looked for: the
/// first metatarsal head lies at about 0.74 L (ANSUR II's ball-of-foot length), the fifth
/// at about 0.64 L; beyond 0.8 L the widest point can be the hallux itself.
pub const BALL_BAND: (f64, f64) = (0.6, 0.8);

/// How far behind the longest toe a toe medial of it may end, metres.
pub const HALLUX_SHORTFALL: f64 = 0.012;

/// The foot axis' two ends in foot-frame points (pternion at x = 0, floor at z = 0, medial
/// −y), as (x, y), and what the front end is: the heel centre and the second toe tip, or —
/// when fewer than three toes can be told apart (toes fused on a coarse mesh, the FIND demo's
/// 1,002-vertex template; with two, the second is a blob of fused lesser toes whose tip turns
/// the axis by the placement: 7.7° on a fit of a real scan) — the ball centre, the middle of the metatarsal heads, which lies
/// within 1.5° of the second-toe axis on the FIND template and on synthetic feet. `None`
/// for a mesh without heel or forefoot.
pub fn axis_points(local: &[DVec3]) -> Option<(DVec2, DVec2, &'static str)> {
    let l = local.iter().map(|p| p.x).fold(f64::MIN, f64::max);
    let heel = band(local, l, (0.1, 0.25), 0.15);
    if heel.is_empty() {
        return None;
    }
    let (lo, hi) = frame::extent(&heel, |p| p.y);
    let heel = DVec2::new(0.175 * l, 0.5 * (lo + hi));
    let tips = toe_tips(local);
    if tips.len() >= 3 {
        return Some((heel, tips[1], "heel centre → second toe tip"));
    }
    let (mt1, mt5) = y_extremes(&band(local, l, BALL_BAND, 0.2))?;
    let ball = DVec2::new(0.5 * (mt1.x + mt5.x), 0.5 * (mt1.y + mt5.y));
    Some((heel, ball, "heel centre → ball centre, fewer than three toes told apart"))
}

/// Measures every foot in `mesh` (metres): one report for a mesh roughly in the canonical
/// frame, else one per foot the geometry finds ([`crate::foot::survey`]: both feet of a
/// file that holds two, left first), each in input coordinates. With
/// [`MeasureOptions::foot`] set, only that foot.
pub fn measure_all(mesh: &Mesh, options: &MeasureOptions) -> Result<Vec<Report>> {
    if options.frame == FrameChoice::Canonical {
        return Ok(vec![measure_in_frame(mesh, options)?]);
    }
    let survey = match crate::foot::survey(mesh) {
        Ok(s) => s,
        // A mesh the geometry cannot place may still be a canonical foot (a fit, a sample).
        Err(e) => {
            return if looks_canonical(mesh) { Ok(vec![measure_in_frame(mesh, options)?]) } else { Err(e) }
        }
    };
    let feet: Vec<crate::foot::Located> = match options.foot {
        crate::foot::FootChoice::Only => survey.feet.clone(),
        _ => vec![crate::foot::locate(mesh, options.foot)?.0],
    };
    if let [foot] = feet.as_slice() {
        // A lone foot already in the canonical frame is measured as it stands when the
        // geometry agrees, or when all it found is a support plane (no leg cut, no sole
        // cue): a closed model foot or fit, pointed down, also rests on the line of its
        // instep and shin, and that guess must not overrule the frame it was written in.
        let guessed = foot.leg.is_none() && foot.floor.is_none();
        let agrees = agrees_with_input(foot);
        if survey.others.is_empty() && (agrees || guessed) && looks_canonical(mesh) {
            let mut report = measure_in_frame(mesh, options)?;
            if !agrees {
                report.notes.insert(
                    0,
                    "measured as it stands: it looks canonical, and its geometry gave no leg cut or sole,                      only a support plane that disagrees (--frame canonical to insist)"
                        .into(),
                );
            }
            return Ok(vec![report]);
        }
    }
    feet.iter().map(|f| measure_located(mesh, f, &survey, options)).collect()
}

/// Measures a foot. `mesh` is in metres, in any frame: roughly canonical (+X heel→toe,
/// +Z up, as `find-slice` and FIND write feet), or — with [`FrameChoice::Auto`] — placed by
/// its geometry ([`crate::foot::locate()`]), so a scan measures as the scanner wrote it.
/// Positions in the report are in input coordinates. Fails with the fix for a mesh in
/// other units, one that is not a foot, a fragment (too short, or open at the heel or
/// toes), and a file with two feet when [`MeasureOptions::foot`] does not choose.
pub fn measure(mesh: &Mesh, options: &MeasureOptions) -> Result<Report> {
    let mut all = measure_all(mesh, options)?;
    if all.len() > 1 {
        return Err(Error::invalid_data("the mesh holds two feet (left and right)")
            .with_fix("choose one with --foot left or --foot right"));
    }
    Ok(all.remove(0))
}

/// Whether the located frame is the input's own, within [`CANONICAL_AGREEMENT_DEG`] on both
/// +X and +Z: then the input is measured as it stands (a sliced scan, a fit, a sample).
fn agrees_with_input(foot: &crate::foot::Located) -> bool {
    let r = foot.frame.rotation.transpose();
    let ok = |a: DVec3| (r * a).angle_between(a).to_degrees() < CANONICAL_AGREEMENT_DEG;
    ok(DVec3::X) && ok(DVec3::Z)
}

/// How far (degrees) the geometry's frame may turn from the input's for the input to count
/// as canonical: a sliced scan's leg axis leans some 20° from its sole, and the foot axis
/// is refined on top.
pub const CANONICAL_AGREEMENT_DEG: f64 = 30.0;

/// Whether `mesh` passes [`frame::check_canonical`] as it stands, in one piece.
fn looks_canonical(mesh: &Mesh) -> bool {
    // Corners a writer split are welded first: a soup is one piece.
    let welded = crate::mesh::welded_topology(mesh);
    let pts: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    !pts.is_empty()
        && frame::check_canonical(&pts).is_ok()
        && crate::mesh::face_components(&welded).1.len() <= 1
}

/// Measures the foot `foot` of `mesh` in its located frame; the report back in input
/// coordinates, with notes on how it was placed.
fn measure_located(
    mesh: &Mesh,
    foot: &crate::foot::Located,
    survey: &crate::foot::Survey,
    options: &MeasureOptions,
) -> Result<Report> {
    let mut local = foot.part_of(mesh);
    foot.frame.transform_mesh(&mut local);
    let mut o = *options;
    if o.side == Side::Auto && local.keypoints.is_empty() {
        o.side = if foot.right { Side::Right } else { Side::Left };
    }
    let mut r = measure_in_frame(&local, &o)?;
    let back = |p: [f64; 3]| {
        let q = DVec3::from_array(p) - foot.frame.translation;
        (foot.frame.rotation.transpose() * q).to_array()
    };
    let turn = |d: [f64; 3]| (foot.frame.rotation.transpose() * DVec3::from_array(d)).to_array();
    for v in r.landmarks.values_mut() {
        *v = back(*v);
    }
    for g in r.girths.values_mut() {
        g.point = back(g.point);
        g.normal = turn(g.normal);
        for q in &mut g.polygon {
            *q = back(*q);
        }
    }
    r.frame.origin = back(r.frame.origin);
    r.frame.x = turn(r.frame.x);
    r.frame.y = turn(r.frame.y);
    r.frame.z = turn(r.frame.z);
    let mut placed =
        format!("placed by its geometry: read as {} (up from {})", foot.convention(), foot.up_from);
    if let Some(o) = survey.others_text() {
        placed += &format!("; left out: {o}");
    }
    if o.side != options.side {
        r.notes[0] =
            format!("side: {}, from the geometry (the arch, the toes and the floor contact)", r.side);
    }
    r.notes.insert(0, placed);
    Ok(r)
}

/// The area of the sole of `local` (foot frame, floor at z = 0) that lies in one plane,
/// m²: of the faces under 15 mm that face within 25° of down, the most area whose heights
/// along their mean normal fall within 0.5 mm of each other. A sole pressed on glass is one
/// plane whatever the levelling made of it (a flat-cut scan's sole levelled 3° off the
/// floor), a sole held in the air touches a plane over a few cm².
fn pressed_sole_area(local: &[DVec3], faces: &[[u32; 3]]) -> f64 {
    let down: Vec<(DVec3, DVec3, f64)> = faces
        .iter()
        .map(|t| t.map(|i| local[i as usize]))
        .filter(|t| t.iter().all(|p| p.z < 0.015))
        .filter_map(|[a, b, c]| {
            let n = (b - a).cross(c - a);
            let area = 0.5 * n.length();
            // Either winding: a scan wound inward faces its sole up.
            (area > 0.0 && n.z.abs() > 0.9063 * n.length())
                .then(|| ((a + b + c) / 3.0, n.normalize() * n.z.signum(), area))
        })
        .collect();
    let mean = down.iter().map(|(_, n, a)| *n * *a).sum::<DVec3>();
    if mean.length() == 0.0 {
        return 0.0;
    }
    let axis = mean.normalize();
    let mut heights: Vec<(f64, f64)> = down.iter().map(|(c, _, a)| (c.dot(axis), *a)).collect();
    heights.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut best, mut window, mut lo) = (0.0f64, 0.0, 0);
    for hi in 0..heights.len() {
        window += heights[hi].1;
        while heights[hi].0 - heights[lo].0 > 0.0005 {
            window -= heights[lo].1;
            lo += 1;
        }
        best = best.max(window);
    }
    best
}

/// The surface of `mesh` a scanner saw, as points (the vertices of faces not marked
/// [`crate::mesh::FILL_ATTRIBUTE`] and samples on them), when it also has faces that close
/// an unseen opening; `None` when it has none.
fn seen_surface(mesh: &Mesh, vertices: &[DVec3]) -> Option<Vec<DVec3>> {
    let fill = mesh.face_mask(crate::mesh::FILL_ATTRIBUTE).filter(|m| m.iter().any(|&f| f))?;
    let mut seen = vec![false; vertices.len()];
    for (t, _) in mesh.faces.iter().zip(&fill).filter(|(_, &f)| !f) {
        for &i in t {
            seen[i as usize] = true;
        }
    }
    let mut points: Vec<DVec3> = vertices.iter().zip(&seen).filter(|(_, &s)| s).map(|(p, _)| *p).collect();
    let sampler = crate::mesh::SurfaceSampler::new(&mesh.positions, &mesh.faces, Some(&fill)).ok()?;
    let samples = sampler.draw_seeded(SURFACE_SAMPLES, 0).positions(&mesh.positions, &mesh.faces);
    points.extend(samples.iter().map(|p| p.as_dvec3()));
    Some(points)
}

/// Measures a foot roughly in the canonical frame (+X heel→toe, +Z up): `find-slice` or
/// `find-register` put a scan there. Fails with the fix for a mesh in another frame or
/// units, and for a fragment (too short, or open at the heel or toes).
pub fn measure_in_frame(mesh: &Mesh, options: &MeasureOptions) -> Result<Report> {
    if mesh.faces.is_empty() {
        return Err(
            Error::invalid_data("the mesh has no faces").with_fix("measure a triangle mesh of a foot")
        );
    }
    let vertices: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    // Only vertices that faces use: a stray vertex is not part of the foot.
    let mut used = vec![false; vertices.len()];
    for t in &mesh.faces {
        for &i in t {
            used[i as usize] = true;
        }
    }
    let mut cloud: Vec<DVec3> = vertices.iter().zip(&used).filter(|(_, &u)| u).map(|(p, _)| *p).collect();
    cloud.extend(mesh.sample_surface_points(SURFACE_SAMPLES, 0).iter().map(|p| p.as_dvec3()));
    let keypoint_side = keypoint_side(mesh);
    let seen = seen_surface(mesh, &vertices);
    let evidence = frame::SideEvidence { keypoints: keypoint_side, seen: seen.as_deref() };
    let (frame, local, notes) =
        frame::build(&cloud, options.sole_plane, options.side, evidence, axis_points)?;
    let mut report_notes =
        vec![format!("side: {}, from {}", if frame.right { "right" } else { "left" }, notes.side_from)];
    match options.sole_plane {
        SolePlane::Auto => report_notes.push(format!(
            "sole plane: levelled under the heel and the forefoot (tilted {:.1}° along the foot)",
            notes.levelled_deg
        )),
        SolePlane::Z0 => report_notes.push("sole plane: z = the lowest point (--sole-plane z0)".into()),
    }
    match notes.axis_from {
        Some(from) => report_notes
            .push(format!("foot axis: {from}; turned {:.1}° from the input's X", notes.axis_turn_deg)),
        None => report_notes.push("foot axis: the input's X (no heel or forefoot to draw it from)".into()),
    }
    if !mesh.keypoints.is_empty() {
        let used = match (keypoint_side.is_some(), options.side == Side::Auto) {
            (true, true) => "used for the side",
            (true, false) => "not used (the side was given)",
            (false, _) => "not used (the side needs 'big toe' and 'little toe')",
        };
        report_notes.push(format!(
            "keypoints: {} carried ({}), {used}",
            mesh.keypoints.len(),
            mesh.keypoints.keys().cloned().collect::<Vec<_>>().join(", ")
        ));
    }
    let local_vertices: Vec<DVec3> = vertices.iter().map(|&p| frame.to_foot(p)).collect();
    // Open boundaries with corners a writer split at seams welded (seams are not openings).
    let loops = crate::mesh::boundary_loops(&crate::mesh::welded_topology(mesh));
    let open_sole = check_closed_ends(&loops, &local_vertices, &used)?;
    if open_sole {
        report_notes.push(
            "open sole (a standing scan's): the girths' tapes span it; the arch height is the opening's edge; \
             heights are above the lowest points the scanner saw (the heel's unseen underside may lie lower: \
             they can read several mm low)"
                .into(),
        );
    } else if seen.is_some() {
        report_notes.push(
            "sole partly unseen (faces marked fill: closed by find-slice, or a fit's over them): heights are \
             above the lowest points of the surface (the heel's unseen underside may lie lower: they can read \
             several mm low)"
                .into(),
        );
    }
    let l = local.iter().map(|p| p.x).fold(f64::MIN, f64::max);
    let top = local.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    let mut landmarks: BTreeMap<String, DVec3> = BTreeMap::new();
    let longest = local.iter().copied().max_by(|a, b| a.x.total_cmp(&b.x)).expect("points");
    landmarks.insert("toe tip (longest)".into(), longest);
    let pternion = local
        .iter()
        .copied()
        .filter(|p| p.z < frame::PTERNION_HEIGHT * l)
        .min_by(|a, b| a.x.total_cmp(&b.x))
        .expect("points");
    landmarks.insert("pternion".into(), pternion);
    // Ball: the forefoot's medial and lateral extremes.
    let ball = band(&local, l, (BALL_BAND.0, BALL_BAND.1), 0.2);
    let (mt1, mt5) =
        section_extremes(&local_vertices, &mesh.faces, (BALL_BAND.0 * l, BALL_BAND.1 * l), 0.2 * l)
            .or_else(|| y_extremes(&ball))
            .ok_or_else(|| {
                Error::invalid_data("the mesh has no forefoot").with_fix("measure a whole foot")
            })?;
    landmarks.insert("metatarsale tibiale".into(), mt1);
    landmarks.insert("metatarsale fibulare".into(), mt5);
    let heel = band(&local, l, (0.1, 0.25), 0.15);
    let (heel_med, heel_lat) = y_extremes(&heel)
        .ok_or_else(|| Error::invalid_data("the mesh has no heel").with_fix("measure a whole foot"))?;
    landmarks.insert("heel medial".into(), heel_med);
    landmarks.insert("heel lateral".into(), heel_lat);
    // Instep and arch on the exact sections across the axis (not on samples: the dorsum
    // slopes, so a slab's highest sample would depend on where the samples fell).
    let across = |x: f64, zmax: f64| {
        section::crossings(&local_vertices, &mesh.faces, DVec3::new(x, 0.0, 0.0), DVec3::X, |p| p.z < zmax)
    };
    let instep = across(0.5 * l, 0.5 * l)
        .into_iter()
        .max_by(|a, b| a.z.total_cmp(&b.z))
        .ok_or_else(|| Error::invalid_data("the mesh has no midfoot").with_fix("measure a whole foot"))?;
    landmarks.insert("instep".into(), instep);
    if cut_at_instep(mesh, &loops, &local_vertices, &local, l, instep) {
        report_notes.push(format!(
            "instep height and girth: limited by the cut (the mesh stops {:.0} mm above the sole over the \
             instep; the foot's own are higher)",
            instep.z * 1e3
        ));
    }
    // Arch: the lowest point of the medial sole at 0.45 L (of a standing scan open under
    // the arch: the lowest point of the section's medial half, the opening's edge).
    let medial_low = |slab: &[DVec3]| {
        let ymin = slab.iter().map(|p| p.y).fold(f64::MAX, f64::min);
        slab.iter().copied().filter(|p| p.y < 0.5 * ymin).min_by(|a, b| a.z.total_cmp(&b.z))
    };
    let arch = medial_low(&across(0.45 * l, 0.1 * l))
        .or_else(|| medial_low(&across(0.45 * l, 0.3 * l)))
        .ok_or_else(|| Error::invalid_data("the mesh has no medial arch").with_fix("measure a whole foot"))?;
    landmarks.insert("arch".into(), arch);
    // Malleoli: the breadth of the ankle between 0.2 and 0.45 L up, behind mid-foot.
    let ankle: Vec<DVec3> = local
        .iter()
        .copied()
        .filter(|p| p.x > 0.05 * l && p.x < 0.45 * l && p.z > 0.2 * l && p.z < 0.45 * l)
        .collect();
    let ankle_width = if top > 0.4 * l {
        y_extremes(&ankle).map(|(m, lat)| {
            landmarks.insert("malleolus medial".into(), m);
            landmarks.insert("malleolus lateral".into(), lat);
            breadth(&ankle)
        })
    } else {
        report_notes.push(format!(
            "ankle width: not measured (the mesh stops {:.0} mm above the sole, below the malleoli)",
            top * 1e3
        ));
        None
    };
    // Toes.
    let tips = toe_tips(&local);
    for (k, t) in tips.iter().enumerate().take(5) {
        let z = local
            .iter()
            .filter(|p| (p.y - t.y).abs() < 0.0005 && (p.x - t.x).abs() < 0.0005)
            .map(|p| p.z)
            .fold(f64::NAN, f64::max);
        landmarks
            .insert(format!("toe tip {}", k + 1), DVec3::new(t.x, t.y, if z.is_nan() { 0.0 } else { z }));
    }
    let (longest_toe, toe_shape) = if tips.len() >= 2 {
        let d = tips[0].x - tips[1].x;
        let shape = if d.abs() <= SQUARE_TOLERANCE {
            ToeShape::Square
        } else if d > 0.0 {
            ToeShape::Egyptian
        } else {
            ToeShape::Greek
        };
        let k = (0..tips.len()).max_by(|&a, &b| tips[a].x.total_cmp(&tips[b].x)).unwrap_or(0);
        (Some(k + 1), Some(shape))
    } else {
        (None, None)
    };
    // Girths, cut on the vertices and faces in the foot frame.
    let below = |zmax: f64| move |p: DVec3| p.z < zmax;
    let ball_normal = {
        let d = DVec3::new(mt5.x - mt1.x, mt5.y - mt1.y, 0.0);
        d.cross(DVec3::Z).normalize()
    };
    let ball_loop =
        girth(&local_vertices, &mesh.faces, mt1, ball_normal, below(0.3 * l)).ok_or_else(|| {
            Error::invalid_data("the ball section is empty").with_fix("measure a whole, closed foot")
        })?;
    let instep_point = DVec3::new(0.5 * l, 0.0, 0.0);
    let instep_loop = girth(&local_vertices, &mesh.faces, instep_point, DVec3::X, below(0.5 * l))
        .ok_or_else(|| {
            Error::invalid_data("the instep section is empty").with_fix("measure a whole, closed foot")
        })?;
    let ball_length = mt1.x;
    let measurements = Measurements {
        foot_length_mm: (longest.x - pternion.x) * 1e3,
        ball_length_mm: ball_length * 1e3,
        ball_breadth_mm: breadth(&ball) * 1e3,
        heel_breadth_mm: breadth(&heel) * 1e3,
        ball_girth_mm: ball_loop.perimeter * 1e3,
        instep_girth_mm: instep_loop.perimeter * 1e3,
        instep_height_mm: instep.z * 1e3,
        arch_height_mm: arch.z * 1e3,
        arch_height_index: instep.z / ball_length,
        ankle_width_mm: ankle_width.map(|w| w * 1e3),
        toe_tips_mm: tips.iter().map(|t| t.x * 1e3).collect(),
        longest_toe,
        toe_shape,
    };
    let pressed = pressed_sole_area(&local_vertices, &mesh.faces);
    let unseen = open_sole || seen.is_some();
    let loading = match options.loading {
        Loading::Auto if unseen || pressed > sizes::PRESSED_SOLE_AREA => Loading::Standing,
        Loading::Auto => Loading::Unloaded,
        given => given,
    };
    let sizes = sizes::shoe_sizes(measurements.foot_length_mm, measurements.ball_breadth_mm, loading);
    let why = match (options.loading, unseen) {
        (Loading::Auto, true) => {
            "read as standing: its sole was never seen, as a standing scan's".to_string()
        }
        (Loading::Auto, false) => format!(
            "read as {}: {:.1} cm² of its sole lie flat on the floor",
            if loading == Loading::Standing { "standing" } else { "unloaded" },
            pressed * 1e4
        ),
        _ => "given".to_string(),
    };
    report_notes.push(match loading {
        Loading::Standing => format!("shoe sizes: of the foot as measured ({why}; --loading unloaded if it was held in the air)"),
        _ => format!(
            "shoe sizes: from the standing length and breadth estimated from this unloaded foot (×{:.3}, ×{:.3}; {why}; --loading standing if it stood)",
            sizes::STANDING_LENGTH,
            sizes::STANDING_BREADTH
        ),
    });
    let to_input = |q: DVec3| frame.to_input(q).to_array();
    let mut girths = BTreeMap::new();
    for (name, point, normal, tape) in
        [("ball_girth", mt1, ball_normal, &ball_loop), ("instep_girth", instep_point, DVec3::X, &instep_loop)]
    {
        girths.insert(
            name.to_string(),
            Girth {
                point: to_input(point),
                normal: frame.direction_to_input(normal).to_array(),
                polygon: tape.polygon.iter().map(|&q| to_input(q)).collect(),
            },
        );
    }
    let frame_report = FrameReport {
        origin: to_input(DVec3::ZERO),
        x: frame.direction_to_input(DVec3::X).to_array(),
        y: frame.direction_to_input(DVec3::Y).to_array(),
        z: frame.direction_to_input(DVec3::Z).to_array(),
    };
    let noise = noise::surface_noise(mesh);
    let mut warnings = Vec::new();
    if let Some((sigma, _)) = noise.filter(|&(s, e)| noise::is_rough(s, e)) {
        warnings.push(format!(
            "the surface is rough (noise σ about {:.1} mm, from how far smoothing moves its vertices): the tape \
             rides on the bumps, so the girths read long and the side may be misread; smooth the scan (e.g. \
             Taubin smoothing) and measure again",
            sigma * 1e3
        ));
    }
    Ok(Report {
        side: if frame.right { "right" } else { "left" },
        surface_noise_mm: noise.map(|(s, _)| s * 1e3),
        warnings,
        measurements,
        sizes,
        landmarks: landmarks.into_iter().map(|(k, v)| (k, to_input(v))).collect(),
        girths,
        frame: frame_report,
        notes: report_notes,
    })
}

/// The tape around the section of the foot-frame mesh by the plane through `point` with
/// `normal`, in foot coordinates.
fn girth(
    local: &[DVec3],
    faces: &[[u32; 3]],
    point: DVec3,
    normal: DVec3,
    keep: impl Fn(DVec3) -> bool,
) -> Option<TapeLoop> {
    let pts = section::crossings(local, faces, point, normal, keep);
    let u = if normal.z.abs() < 0.9 { DVec3::Z.cross(normal).normalize() } else { DVec3::X };
    let v = normal.cross(u);
    section::tape(&pts, point, u, v)
}

/// Whether the keypoints say a right foot: the big toe on the +Y side of the little toe, in a
/// frame with +X heel → toe and +Z up (the canonical one, or [`crate::foot::Located`]'s).
/// `None` without both keypoints.
pub fn keypoint_side(mesh: &Mesh) -> Option<bool> {
    let big = *mesh.keypoints.get("big toe")? as usize;
    let little = *mesh.keypoints.get("little toe")? as usize;
    let (b, s) = (mesh.positions.get(big)?, mesh.positions.get(little)?);
    Some(b.y > s.y)
}

/// Refuses a mesh whose open boundary (`loops`, of the welded mesh) reaches the heel's back or the toes' front: a scan
/// that misses them measures short. An opening that lies along the floor (within
/// [`crate::slice::SOLE_OPENING_HEIGHT`] of it: the sole a standing scan never saw) is not
/// one; returns whether there was such an opening.
fn check_closed_ends(loops: &[Vec<u32>], local: &[DVec3], used: &[bool]) -> Result<bool> {
    let l = local.iter().zip(used).filter(|(_, &u)| u).map(|(p, _)| p.x).fold(f64::MIN, f64::max);
    let mut open_sole = false;
    for lp in loops {
        // An opening along the floor — facing it, running along the foot, or a small hole
        // in the underside — is a standing scan's unseen sole: the tapes span it (a cut
        // across the toes is low too, but stands upright, across the foot and wide).
        let pts: Vec<DVec3> = lp.iter().map(|&v| local[v as usize]).collect();
        let facing_floor = crate::geometry::fit_loop_plane(&pts).is_ok_and(|p| p.normal.z.abs() > 0.7);
        let (x0, x1) = frame::extent(&pts, |p| p.x);
        let along = x1 - x0 > 0.4 * l;
        let perimeter: f64 = (0..pts.len()).map(|i| pts[i].distance(pts[(i + 1) % pts.len()])).sum();
        let small = perimeter < 0.05;
        if (facing_floor || along || small) && pts.iter().all(|p| p.z < crate::slice::SOLE_OPENING_HEIGHT) {
            open_sole = true;
            continue;
        }
        for &v in lp {
            let p = local[v as usize];
            let end = if p.x > l - 0.004 {
                Some("toes")
            } else if p.x < 0.004 && p.z < frame::PTERNION_HEIGHT * l {
                Some("heel")
            } else {
                None
            };
            if let Some(end) = end {
                return Err(Error::invalid_data(format!(
                    "the mesh is open at the {end} (a boundary edge {:.1} mm from the {} end): the scan misses part of the foot",
                    if end == "toes" { (l - p.x) * 1e3 } else { p.x * 1e3 },
                    if end == "toes" { "front" } else { "back" }
                ))
                .with_fix("measure a scan that covers the whole foot below the ankle (fill the hole first)"));
            }
        }
    }
    Ok(open_sole)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes;
    use glam::Mat3;

    /// A foot without separate toes (the procedural one) takes its axis from the heel
    /// centre to the ball centre, and the frame follows the foot: turned 6° about Z, it is
    /// found turned back by 6° and measures the same.
    #[test]
    fn the_axis_follows_a_turned_foot_without_toes() {
        let foot = shapes::foot(40); // 19,200 faces
        let turn = Mat3::from_rotation_z(6f32.to_radians());
        let turned = Mesh::new(foot.positions.iter().map(|&p| turn * p).collect(), foot.faces.clone());
        let options = MeasureOptions { side: Side::Left, ..MeasureOptions::default() };
        let a = measure(&foot, &options).unwrap();
        let b = measure(&turned, &options).unwrap();
        assert!(a.notes.iter().any(|n| n.contains("ball centre")), "{:?}", a.notes);
        let (xa, xb) = (DVec3::from_array(a.frame.x), DVec3::from_array(b.frame.x));
        let off = (turn.as_dmat3() * xa).angle_between(xb).to_degrees();
        assert!(off < 0.3, "the frame is {off}° off the foot's turn");
        for (ma, mb) in [
            (a.measurements.foot_length_mm, b.measurements.foot_length_mm),
            (a.measurements.ball_breadth_mm, b.measurements.ball_breadth_mm),
            (a.measurements.ball_girth_mm, b.measurements.ball_girth_mm),
            (a.measurements.instep_height_mm, b.measurements.instep_height_mm),
        ] {
            assert!((ma - mb).abs() < 0.3, "{ma} vs {mb}");
        }
    }

    /// A foot sliced below its instep says its instep is limited by the cut (the cap lies
    /// over it); the whole foot, and one sliced above the instep, do not.
    #[test]
    fn an_instep_under_the_cut_is_noted() {
        use crate::slice::{slice, HeightFrom, SliceOptions};
        let foot = crate::shapes::foot(16);
        let noted = |m: &Mesh| {
            measure(m, &MeasureOptions::default())
                .unwrap()
                .notes
                .iter()
                .any(|n| n.contains("limited by the cut"))
        };
        assert!(!noted(&foot), "the whole foot");
        let cut = |h: f64| {
            let o = SliceOptions { height: Some(h), from: HeightFrom::Lowest, ..SliceOptions::default() };
            slice(&foot, &o).unwrap().mesh
        };
        let whole = measure(&foot, &MeasureOptions::default()).unwrap().measurements.instep_height_mm;
        assert!(noted(&cut(whole * 1e-3 - 0.01)), "cut 10 mm below the instep ({whole:.1} mm)");
        assert!(!noted(&cut(whole * 1e-3 + 0.02)), "cut 20 mm above the instep ({whole:.1} mm)");
    }
}
