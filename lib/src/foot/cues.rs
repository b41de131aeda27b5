//! The planar features of a scan that say where its leg was cut and where its sole is:
//! open boundary loops (a shin cut a scanner left open, the outline of a sole it never saw
//! because the foot stood on it) and flat regions (a leg cut a retail scanner closed flat,
//! a sole pressed flat on its glass).
//!
//! Each [`Cue`] is a plane with its normal pointing away from the body, the feature's size
//! and shape in that plane, and how the body lies against it ([`Cue::outside`],
//! [`Cue::depth`], [`Cue::inside`]); [`super::locate()`] reads them as a leg cut, a sole or
//! neither.

use glam::{DVec2, DVec3, Vec3};

use crate::geometry::{fit_loop_plane, Plane};
use crate::mesh::{EdgeMap, Mesh};

/// What a cue is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CueKind {
    /// An open boundary loop.
    Loop,
    /// A flat region of faces.
    Flat,
}

/// A planar feature and how the body lies against it.
#[derive(Debug, Clone, PartialEq)]
pub struct Cue {
    /// Loop or flat region.
    pub kind: CueKind,
    /// The feature's plane: its centre, and the unit normal pointing away from the body.
    pub plane: Plane,
    /// A loop's length (metres); for a flat region, the length of its outline.
    pub perimeter: f64,
    /// The area the feature covers (a loop's enclosed area in its plane), m².
    pub area: f64,
    /// The feature's extent along its longest direction in the plane, metres.
    pub major: f64,
    /// Its extent across that direction, metres.
    pub minor: f64,
    /// The longest direction in the plane (unit).
    pub axis: DVec3,
    /// The lowest of the feature's points along the normal (the signed distance of the one
    /// deepest on the body's side, ≤ 0): how far down a cut that is not flat reaches.
    pub reach: f64,
    /// Fraction of the body's surface more than [`OUTSIDE_TOLERANCE`] beyond the plane:
    /// near 0 when the feature is where the body ends (a cut, the floor).
    pub outside: f64,
    /// How far the body reaches from the plane, on its side, metres.
    pub depth: f64,
    /// Fraction of the body's surface whose projection onto the plane falls within the
    /// feature's extent: near 1 for a sole (the foot stands over its outline), well below
    /// for a leg cut (the foot reaches out beyond the leg).
    pub inside: f64,
    /// The extent, in the plane along its longest direction, of the body's far part (the
    /// surface more than 60 % of [`Cue::depth`] away): below a leg cut that is the whole
    /// foot (long); above a patch of sole it is the leg (short).
    pub far_major: f64,
    /// How deep below the plane the body's two ends lie, as fractions of [`Cue::depth`]:
    /// the mean depth of the surface in the first and last 15 % of the body's length along
    /// its long axis in the plane, smaller first. Under a sole the toes lie low (a small
    /// first value); below a leg cut they hang far down (a large second one).
    pub ends: (f64, f64),
    /// The loop's vertices in order, or the flat region's vertices.
    pub vertices: Vec<u32>,
    /// The flat region's faces (empty for a loop).
    pub faces: Vec<u32>,
}

/// Loops shorter than this (metres) are holes, not cuts or soles.
pub const MIN_LOOP_PERIMETER: f64 = 0.08;

/// Flat regions smaller than this (m²) are not cuts or soles: 15 cm², a disc 4.4 cm across.
pub const MIN_FLAT_AREA: f64 = 0.0015;

/// How far (metres) the body may stand beyond a cue's plane and still count as on its side:
/// the noise of a scanned floor and the tilt of a plane fitted to a sole outline that
/// rises under the arch.
pub const OUTSIDE_TOLERANCE: f64 = 0.008;

/// Faces of one flat region turn from its mean normal by at most this many degrees.
const FLAT_ANGLE_DEG: f64 = 4.0;

/// Vertices of one flat region lie within this distance (metres) of its plane.
const FLAT_DISTANCE: f64 = 0.0008;

/// The extents of `points` in `plane`: along the principal direction (major), across it
/// (minor), the direction, and the area of the polygon they make in order.
fn in_plane_shape(points: &[DVec3], plane: &Plane) -> (f64, f64, DVec3, f64) {
    let u = plane.normal.any_orthonormal_vector();
    let v = plane.normal.cross(u);
    let q: Vec<DVec2> =
        points.iter().map(|p| DVec2::new((*p - plane.point).dot(u), (*p - plane.point).dot(v))).collect();
    let n = q.len().max(1) as f64;
    let m = q.iter().copied().sum::<DVec2>() / n;
    let (mut cuu, mut cvv, mut cuv) = (0.0, 0.0, 0.0);
    for p in &q {
        let d = *p - m;
        cuu += d.x * d.x;
        cvv += d.y * d.y;
        cuv += d.x * d.y;
    }
    let theta = 0.5 * (2.0 * cuv).atan2(cuu - cvv);
    let a = DVec2::new(theta.cos(), theta.sin());
    let b = DVec2::new(-a.y, a.x);
    let span = |d: DVec2| {
        let (lo, hi) =
            q.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p.dot(d)), hi.max(p.dot(d))));
        (hi - lo).max(0.0)
    };
    let area = 0.5 * (0..q.len()).map(|i| q[i].perp_dot(q[(i + 1) % q.len()])).sum::<f64>().abs();
    (span(a), span(b), (a.x * u + a.y * v).normalize(), area)
}

/// [`Cue::ends`]: the mean depth below `plane` of the surface at each end of the body's long
/// axis in the plane, as fractions of `depth`, smaller first.
fn body_ends(samples: &[DVec3], plane: &Plane, depth: f64) -> (f64, f64) {
    let (_, _, axis, _) = in_plane_shape(samples, plane);
    let t: Vec<f64> = samples.iter().map(|s| (*s - plane.point).dot(axis)).collect();
    let (lo, hi) = t.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let band = 0.15 * (hi - lo);
    let mean_depth = |keep: &dyn Fn(f64) -> bool| {
        let (sum, n) = samples
            .iter()
            .zip(&t)
            .filter(|(_, &v)| keep(v))
            .fold((0.0, 0usize), |(sum, n), (s, _)| (sum - plane.distance(*s), n + 1));
        if n == 0 || depth <= 0.0 {
            0.0
        } else {
            sum / n as f64 / depth
        }
    };
    let (a, b) = (mean_depth(&|v| v < lo + band), mean_depth(&|v| v > hi - band));
    (a.min(b), a.max(b))
}

/// A cue from its plane and points, oriented and measured against the body's `samples`.
fn cue(kind: CueKind, mut plane: Plane, points: &[DVec3], samples: &[DVec3]) -> Cue {
    let mean = samples.iter().map(|s| plane.distance(*s)).sum::<f64>() / samples.len().max(1) as f64;
    if mean > 0.0 {
        plane.normal = -plane.normal;
    }
    let (major, minor, axis, area) = in_plane_shape(points, &plane);
    let across = plane.normal.cross(axis);
    let (mut outside, mut inside, mut depth) = (0usize, 0usize, 0.0f64);
    for s in samples {
        let d = plane.distance(*s);
        if d > OUTSIDE_TOLERANCE {
            outside += 1;
        }
        depth = depth.max(-d);
        let r = *s - plane.point;
        if r.dot(axis).abs() <= 0.5 * major + 0.005 && r.dot(across).abs() <= 0.5 * minor + 0.005 {
            inside += 1;
        }
    }
    let n = samples.len().max(1) as f64;
    let far: Vec<DVec3> = samples.iter().copied().filter(|s| -plane.distance(*s) > 0.6 * depth).collect();
    let (far_major, ..) = in_plane_shape(&far, &plane);
    let ends = body_ends(samples, &plane, depth);
    Cue {
        kind,
        plane,
        perimeter: 0.0,
        area,
        major,
        minor,
        axis,
        reach: points.iter().map(|p| plane.distance(*p)).fold(0.0, f64::min),
        outside: outside as f64 / n,
        depth,
        inside: inside as f64 / n,
        far_major,
        ends,
        vertices: Vec::new(),
        faces: Vec::new(),
    }
}

/// The open boundary loops of `body` (welded) longer than [`MIN_LOOP_PERIMETER`], as cues
/// measured against the body's surface `samples`.
pub fn loops(body: &Mesh, samples: &[DVec3]) -> Vec<Cue> {
    let mut out = Vec::new();
    for lp in crate::mesh::boundary_loops(body) {
        let pts: Vec<DVec3> = lp.iter().map(|&v| body.positions[v as usize].as_dvec3()).collect();
        let perimeter: f64 = (0..pts.len()).map(|i| pts[i].distance(pts[(i + 1) % pts.len()])).sum();
        if perimeter < MIN_LOOP_PERIMETER {
            continue;
        }
        let Ok(plane) = fit_loop_plane(&pts) else { continue };
        let mut c = cue(CueKind::Loop, plane, &pts, samples);
        c.perimeter = perimeter;
        c.vertices = lp;
        out.push(c);
    }
    out
}

/// The flat regions of `body` (welded, so that faces meet along edges) of at least
/// [`MIN_FLAT_AREA`]: faces grown from each seed across shared edges while their normals
/// stay within a few degrees of the region's mean normal and their corners within a
/// millimetre of its plane; regions in one plane are one cue. Measured against the body's
/// surface `samples`.
pub fn flats(body: &Mesh, samples: &[DVec3]) -> Vec<Cue> {
    let nf = body.faces.len();
    let normal_area: Vec<(DVec3, f64)> = (0..nf)
        .map(|f| {
            let [a, b, c] = body.triangle(f).map(Vec3::as_dvec3);
            let n = (b - a).cross(c - a);
            let l = n.length();
            (if l > 0.0 { n / l } else { DVec3::ZERO }, 0.5 * l)
        })
        .collect();
    let em = EdgeMap::new(body);
    let cos_tol = FLAT_ANGLE_DEG.to_radians().cos();
    let mut region = vec![u32::MAX; nf];
    let mut regions: Vec<(Plane, f64, f64, Vec<u32>)> = Vec::new();
    let mut order: Vec<u32> = (0..nf as u32).collect();
    // Large faces first: a flat cut is tessellated coarsely, and its faces seed better than
    // the small ones of its rim.
    order.sort_by(|&a, &b| normal_area[b as usize].1.total_cmp(&normal_area[a as usize].1));
    let mut stack = Vec::new();
    for &seed in &order {
        let seed = seed as usize;
        if region[seed] != u32::MAX || normal_area[seed].1 <= 0.0 {
            continue;
        }
        let id = regions.len() as u32;
        let mut faces = vec![seed as u32];
        region[seed] = id;
        let (mut nsum, mut area) = (normal_area[seed].0 * normal_area[seed].1, normal_area[seed].1);
        let mut centre = body.triangle(seed).iter().map(|p| p.as_dvec3()).sum::<DVec3>() / 3.0 * area;
        stack.clear();
        stack.push(seed);
        while let Some(f) = stack.pop() {
            for &e in &em.face_edges[f] {
                for &g in em.faces_of(e as usize) {
                    let g = g as usize;
                    if region[g] != u32::MAX {
                        continue;
                    }
                    let (ng, ag) = normal_area[g];
                    let mean = nsum.normalize_or_zero();
                    if ag <= 0.0 || ng.dot(mean) < cos_tol {
                        continue;
                    }
                    let c = centre / area;
                    if body.triangle(g).iter().any(|p| (p.as_dvec3() - c).dot(mean).abs() > FLAT_DISTANCE) {
                        continue;
                    }
                    region[g] = id;
                    faces.push(g as u32);
                    nsum += ng * ag;
                    area += ag;
                    centre += body.triangle(g).iter().map(|p| p.as_dvec3()).sum::<DVec3>() / 3.0 * ag;
                    stack.push(g);
                }
            }
        }
        if area < MIN_FLAT_AREA {
            // Too small: its faces are spent (regrowing from each would be quadratic).
            for &f in &faces {
                region[f as usize] = u32::MAX - 1;
            }
            continue;
        }
        let Ok(plane) = Plane::new(centre / area, nsum) else { continue };
        let perimeter = outline_length(body, &faces, &region, id, &em);
        regions.push((plane, area, perimeter, faces));
    }
    // Patches in one plane are one feature: the heel and the ball of a foot standing on
    // glass touch it apart.
    let mut merged: Vec<(Plane, f64, f64, Vec<u32>)> = Vec::new();
    for (plane, area, perimeter, faces) in regions {
        let same = merged.iter_mut().find(|(p, ..)| {
            p.normal.dot(plane.normal) > cos_tol && p.distance(plane.point).abs() < 2.0 * FLAT_DISTANCE
        });
        match same {
            Some(m) => {
                m.0.point = (m.0.point * m.1 + plane.point * area) / (m.1 + area);
                m.1 += area;
                m.2 += perimeter;
                m.3.extend(faces);
            }
            None => merged.push((plane, area, perimeter, faces)),
        }
    }
    merged
        .into_iter()
        .map(|(plane, area, perimeter, faces)| {
            let mut verts: Vec<u32> = faces.iter().flat_map(|&f| body.faces[f as usize]).collect();
            verts.sort_unstable();
            verts.dedup();
            let pts: Vec<DVec3> = verts.iter().map(|&v| body.positions[v as usize].as_dvec3()).collect();
            let mut c = cue(CueKind::Flat, plane, &pts, samples);
            c.area = area;
            c.perimeter = perimeter;
            c.vertices = verts;
            c.faces = faces;
            c
        })
        .collect()
}

/// The length of a region's outline: its edges with a face outside the region (or none).
fn outline_length(body: &Mesh, faces: &[u32], region: &[u32], id: u32, em: &EdgeMap) -> f64 {
    let mut len = 0.0;
    for &f in faces {
        for &e in &em.face_edges[f as usize] {
            let inner = em.faces_of(e as usize).iter().filter(|&&g| region[g as usize] == id).count();
            if inner == 1 {
                let [a, b] = em.edges[e as usize];
                len += body.positions[a as usize].distance(body.positions[b as usize]) as f64;
            }
        }
    }
    len
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::CAP_ATTRIBUTE;

    /// The procedural foot's open top is one loop cue: a plane at the cut with its normal
    /// up (away from the body), the whole body below it, reaching 9 cm down; with its cap
    /// kept, the cap is one flat cue in the same plane.
    #[test]
    fn an_open_top_is_a_loop_and_a_capped_one_a_flat() {
        let capped = crate::shapes::foot(24);
        let mut open = capped.clone();
        let keep: Vec<bool> = open.face_mask(CAP_ATTRIBUTE).unwrap().iter().map(|&c| !c).collect();
        open.retain_faces(&keep);
        open.remove_unreferenced_vertices();
        let samples: Vec<DVec3> = open.sample_surface_points(4000, 1).iter().map(|p| p.as_dvec3()).collect();
        let l = loops(&open, &samples);
        assert_eq!(l.len(), 1, "{l:?}");
        assert!(l[0].plane.normal.z > 0.99 && l[0].outside < 0.01, "{:?}", l[0].plane);
        assert!((l[0].depth - 0.09).abs() < 0.005, "depth {}", l[0].depth);
        let samples: Vec<DVec3> =
            capped.sample_surface_points(4000, 1).iter().map(|p| p.as_dvec3()).collect();
        let f = flats(&capped, &samples);
        let top: Vec<&Cue> = f.iter().filter(|c| c.plane.normal.z > 0.99).collect();
        assert_eq!(top.len(), 1, "{f:?}");
        assert!((top[0].plane.point.z - l[0].plane.point.z).abs() < 1e-4);
        assert!((top[0].area - l[0].area).abs() < 0.05 * l[0].area, "{} vs {}", top[0].area, l[0].area);
    }
}
