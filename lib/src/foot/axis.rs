//! Heel → toe about a known up direction: the long axis of the foot's lower part, seen
//! along the leg, pointing the way a cue says the toes are.
//!
//! The vector from a leg cut's centre to the surface's centroid tells heel from toes
//! reliably, but not the axis itself: a raw scan's shin leans and its cut is oblique, so
//! the centroid's offset can turn 25–40° away from the foot's length (find-synth shin and
//! standing scans placed at random, sliced 180 × 160 mm "feet"). The foot's own footprint
//! seen along the leg is long and narrow, and its principal direction is the axis.

use glam::{DVec2, DVec3};

/// How much of the height range below the leg (from the far end) is the foot's lower part.
pub const LOWER_PART: f64 = 0.6;

/// How much longer than wide (ratio of the principal second moments) the lower part must be
/// for its long axis to be taken; rounder, the caller's direction stands.
pub const MIN_ELONGATION: f64 = 2.0;

/// How far (degrees) the long axis may turn from the caller's direction: past it, the lower
/// part is not a foot's footprint and the caller's direction stands.
pub const MAX_TURN_DEG: f64 = 60.0;

/// The unit long axis, across `z` (unit), of the lowest [`LOWER_PART`] of `points` (with
/// weights; heights along `z`), signed to point along `toward` (which need not lie across
/// `z`). `None` when `toward` has no component across `z`, the part is not elongated
/// ([`MIN_ELONGATION`]) or its axis turns more than [`MAX_TURN_DEG`] from `toward`.
pub fn long_axis(points: &[(DVec3, f64)], z: DVec3, toward: DVec3) -> Option<DVec3> {
    let toward = toward - toward.dot(z) * z;
    if toward.length() < 1e-9 {
        return None;
    }
    let toward = toward.normalize();
    let (lo, hi) = super::extent(points.iter().map(|(p, _)| p), |p| p.dot(z));
    let below = lo + LOWER_PART * (hi - lo);
    let u = toward;
    let v = z.cross(u);
    let flat: Vec<(DVec2, f64)> = points
        .iter()
        .filter(|(p, w)| p.dot(z) <= below && *w > 0.0)
        .map(|(p, w)| (DVec2::new(p.dot(u), p.dot(v)), *w))
        .collect();
    let total: f64 = flat.iter().map(|(_, w)| w).sum();
    if flat.len() < 3 || total <= 0.0 {
        return None;
    }
    let mean = flat.iter().map(|(p, w)| *w * *p).sum::<DVec2>() / total;
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for (p, w) in &flat {
        let d = *p - mean;
        a += w * d.x * d.x;
        b += w * d.y * d.y;
        c += w * d.x * d.y;
    }
    // Eigenvalues of [[a, c], [c, b]] and the angle of the larger one's vector from u.
    let mid = 0.5 * (a + b);
    let r = (0.25 * (a - b) * (a - b) + c * c).sqrt();
    let (l1, l2) = (mid + r, mid - r);
    if l1 < MIN_ELONGATION * l2.max(0.0) || l1 <= 0.0 {
        return None;
    }
    let t = 0.5 * (2.0 * c).atan2(a - b);
    let (s, co) = t.sin_cos();
    // t lies in (−90°, 90°]: the axis already points along +u (toward) or across it.
    if t.abs().to_degrees() > MAX_TURN_DEG {
        return None;
    }
    Some((co * u + s * v).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat ellipse of points, `length` along `axis`, `width` across, in the plane z = 0,
    /// over a tube rising from the origin (a shin) leaning along `lean` (the tube beside the
    /// foot turns its axis a little: 2.8° here).
    fn foot(axis: DVec3, length: f64, width: f64, lean: DVec3) -> Vec<(DVec3, f64)> {
        let across = DVec3::Z.cross(axis);
        let mut pts = Vec::new();
        for i in 0..60 {
            for j in 0..12 {
                let s = -0.3 + 1.0 * i as f64 / 59.0;
                let t = -0.5 + j as f64 / 11.0;
                pts.push((s * length * axis + t * width * across, 1.0));
            }
        }
        for k in 0..40 {
            let h = 0.02 + 0.2 * k as f64 / 39.0;
            for a in 0..12 {
                let phi = std::f64::consts::TAU * a as f64 / 12.0;
                let ring = 0.04 * (phi.cos() * DVec3::X + phi.sin() * DVec3::Y);
                pts.push((ring + h * DVec3::Z + h * lean, 1.0));
            }
        }
        pts
    }

    #[test]
    fn the_axis_is_the_footprints_whatever_the_hint_and_the_shin() {
        let axis = DVec3::new(30f64.to_radians().cos(), 30f64.to_radians().sin(), 0.0);
        // The hint 35° off (what a leaning shin does to the centroid), the shin leaning sideways.
        let hint = DVec3::new(1.0, -0.1, 0.4);
        let pts = foot(axis, 0.25, 0.09, DVec3::new(0.0, -0.25, 0.0));
        let got = long_axis(&pts, DVec3::Z, hint).unwrap();
        assert!(got.dot(axis) > 4f64.to_radians().cos(), "{got:?} vs {axis:?}");
        assert!(hint.normalize().dot(axis) < 30f64.to_radians().cos(), "the hint alone is 35° off");
        // Pointed the hint's way: reversed hint, reversed axis.
        let back = long_axis(&pts, DVec3::Z, -hint).unwrap();
        assert!(back.dot(-axis) > 4f64.to_radians().cos(), "{back:?}");
    }

    #[test]
    fn a_round_or_far_turned_part_leaves_the_hint_standing() {
        let round = foot(DVec3::X, 0.1, 0.1, DVec3::ZERO);
        assert_eq!(long_axis(&round, DVec3::Z, DVec3::X), None);
        let long = foot(DVec3::Y, 0.25, 0.09, DVec3::ZERO);
        assert_eq!(long_axis(&long, DVec3::Z, DVec3::X), None, "90° from the hint");
        assert_eq!(long_axis(&long, DVec3::Z, DVec3::Z), None, "a hint along the leg");
    }
}
