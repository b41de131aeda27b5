//! Where a foot's outline reaches farthest across its axis: the medial and lateral
//! extremes the ball girth and the heel breadth are drawn through, read so that they move
//! continuously with the surface (the middle of the outline's extreme stretch, on points or
//! on exact sections), not with the tessellation.

use glam::DVec3;

use super::{frame, section};

/// Points of `local` in an x-range (fractions of `l`) below a height (fraction of `l`).
pub(super) fn band(local: &[DVec3], l: f64, x: (f64, f64), zmax: f64) -> Vec<DVec3> {
    local.iter().copied().filter(|p| p.x > x.0 * l && p.x < x.1 * l && p.z < zmax * l).collect()
}

/// How far inside an outline's extreme its stretch reaches (metres): a landmark at an
/// extreme is the middle of the outline within this of it.
pub const EXTREME_TOLERANCE: f64 = 0.002;

/// The width of the strips across the axis an outline is read in, metres.
const OUTLINE_STRIP: f64 = 0.001;

/// The middle of an outline's extreme stretch, in strips (fractional): `reach[k]` is how far
/// out the outline reaches in strip `k` (`None`: no surface there, which does not end the
/// stretch). The stretch runs both ways from the farthest strip while the outline stays
/// within [`EXTREME_TOLERANCE`] of it; its middle is each strip weighted by how far it
/// reaches past the stretch's floor, so the landmark moves continuously with the outline
/// (an extreme point on a nearly straight border moves by centimetres from one mesh of the
/// same foot to the next; a stretch's ends by a strip).
fn stretch_middle(reach: &[Option<f64>]) -> Option<f64> {
    let r = |k: usize| reach[k].unwrap_or(f64::MIN);
    let top = (0..reach.len()).filter(|&k| reach[k].is_some()).max_by(|&a, &b| r(a).total_cmp(&r(b)))?;
    let floor = r(top) - EXTREME_TOLERANCE;
    let within = |k: usize| reach[k].is_none_or(|v| v >= floor);
    let (mut lo, mut hi) = (top, top);
    while lo > 0 && within(lo - 1) {
        lo -= 1;
    }
    while hi + 1 < reach.len() && within(hi + 1) {
        hi += 1;
    }
    let (mut sum, mut weight) = (0.0, 0.0);
    for (k, v) in reach.iter().enumerate().take(hi + 1).skip(lo) {
        if let Some(v) = v {
            sum += k as f64 * (v - floor);
            weight += v - floor;
        }
    }
    Some(sum / weight)
}

/// The medial and lateral extremes of `points` (foot frame): on each side the outline —
/// the outermost point of every [`OUTLINE_STRIP`] strip across the axis — and the point in
/// the strip at its extreme stretch's middle ([`stretch_middle`]). Its y stays within the
/// tolerance of the extreme (the breadths use the exact extremes).
pub(super) fn y_extremes(points: &[DVec3]) -> Option<(DVec3, DVec3)> {
    if points.is_empty() {
        return None;
    }
    let (x0, x1) = frame::extent(points, |p| p.x);
    let n = ((x1 - x0) / OUTLINE_STRIP) as usize + 1;
    let side = |sign: f64| {
        let mut outline: Vec<Option<DVec3>> = vec![None; n];
        for &p in points {
            let k = (((p.x - x0) / OUTLINE_STRIP) as usize).min(n - 1);
            if outline[k].is_none_or(|q| sign * p.y > sign * q.y) {
                outline[k] = Some(p);
            }
        }
        let reach: Vec<Option<f64>> = outline.iter().map(|q| q.map(|q| sign * q.y)).collect();
        let mid = stretch_middle(&reach)?.round() as usize;
        (0..n).filter(|&k| outline[k].is_some()).min_by_key(|&k| k.abs_diff(mid)).and_then(|k| outline[k])
    };
    Some((side(-1.0)?, side(1.0)?))
}

/// The medial and lateral extremes of the surface between `x.0` and `x.1` and under `zmax`
/// (foot frame; `local` the mesh's vertices there), read on the exact sections across the
/// axis rather than on points: the outline is the outermost crossing of each
/// [`OUTLINE_STRIP`] section, and each landmark the outermost crossing of the section at its
/// extreme stretch's middle ([`stretch_middle`]). The ball girth's plane is drawn through
/// the two, and a girth turns with them: read on vertices and samples, one scan's remeshings
/// measured ball girths 2–5 mm apart.
pub(super) fn section_extremes(
    local: &[DVec3],
    faces: &[[u32; 3]],
    x: (f64, f64),
    zmax: f64,
) -> Option<(DVec3, DVec3)> {
    let n = ((x.1 - x.0) / OUTLINE_STRIP).ceil().max(1.0) as usize;
    let at = |k: f64| x.0 + (k + 0.5) * OUTLINE_STRIP;
    let cut = |x: f64| section::crossings(local, faces, DVec3::new(x, 0.0, 0.0), DVec3::X, |p| p.z < zmax);
    let sections: Vec<Vec<DVec3>> = (0..n).map(|k| cut(at(k as f64))).collect();
    let outermost =
        |pts: &[DVec3], sign: f64| pts.iter().copied().max_by(|a, b| (sign * a.y).total_cmp(&(sign * b.y)));
    let side = |sign: f64| {
        let reach: Vec<Option<f64>> =
            sections.iter().map(|s| outermost(s, sign).map(|p| sign * p.y)).collect();
        let mid = stretch_middle(&reach)?;
        outermost(&cut(at(mid)), sign).or_else(|| outermost(&sections[mid.round() as usize], sign))
    };
    Some((side(-1.0)?, side(1.0)?))
}
