//! The sole levelled along the foot: the line a flat floor would touch under the heel and
//! the forefoot (the side view's lower convex hull under mid-length), made horizontal by a
//! turn about Y. The one home of it: `find-measure`'s foot frame, the side read from the
//! geometry and the scan placed for `find-fit scan` all stand the foot on it.

use glam::{DMat3, DVec2, DVec3};
use spade::{DelaunayTriangulation, Point2, Triangulation};

use super::extent;

/// The lower edge of the 2D convex hull of `points` under `at` (the supporting line a
/// flat floor would touch there): its two ends, or `None` when the points are degenerate.
pub fn lower_support(points: &[DVec2], at: f64) -> Option<(DVec2, DVec2)> {
    // Only the lowest point of every 0.5 mm column can be on the lower hull.
    let x0 = points.iter().map(|p| p.x).fold(f64::MAX, f64::min);
    let mut columns: std::collections::BTreeMap<i64, DVec2> = std::collections::BTreeMap::new();
    for p in points {
        let c = ((p.x - x0) / 0.0005) as i64;
        let e = columns.entry(c).or_insert(*p);
        if p.y < e.y {
            *e = *p;
        }
    }
    let low: Vec<Point2<f64>> = columns.values().map(|p| Point2::new(p.x, p.y)).collect();
    let t: DelaunayTriangulation<Point2<f64>> = DelaunayTriangulation::bulk_load(low).ok()?;
    let mut best: Option<(f64, DVec2, DVec2)> = None;
    for e in t.convex_hull() {
        let (a, b) = (e.from().position(), e.to().position());
        let (a, b) = (DVec2::new(a.x, a.y), DVec2::new(b.x, b.y));
        let (l, r) = if a.x <= b.x { (a, b) } else { (b, a) };
        if !(l.x <= at && at <= r.x) || r.x - l.x < 1e-9 {
            continue;
        }
        let y = l.y + (r.y - l.y) * (at - l.x) / (r.x - l.x);
        if best.is_none_or(|(by, _, _)| y < by) {
            best = Some((y, l, r));
        }
    }
    best.map(|(_, l, r)| (l, r))
}

/// A rotation about `axis` by `angle` radians.
fn rot(axis: DVec3, angle: f64) -> DMat3 {
    DMat3::from_axis_angle(axis, angle)
}

/// Levels the sole along the foot: the rotation about Y that makes the line a flat floor
/// would touch under the heel and the forefoot horizontal (the side view's lower convex
/// hull under mid-length). Across the foot nothing is turned: an unloaded forefoot is
/// inverted, its first metatarsal head some 10 mm above the fifth, and rolling it flat
/// (as standing does) would change every height by as much.
pub fn level(points: &[DVec3]) -> DMat3 {
    let (x0, x1) = extent(points, |p| p.x);
    let side: Vec<DVec2> = points.iter().map(|p| DVec2::new(p.x, p.z)).collect();
    match lower_support(&side, x0 + 0.5 * (x1 - x0)) {
        // The slope dz/dx of the support line; rotating about +Y by atan(slope) flattens it.
        Some((a, b)) => rot(DVec3::Y, ((b.y - a.y) / (b.x - a.x)).atan()),
        None => DMat3::IDENTITY,
    }
}
