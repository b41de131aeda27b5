//! Left or right from the geometry: the medial arch stands off the floor, the lateral
//! border does not, the hallux is the tallest toe and the front of the foot is medial.

use glam::DVec3;

use super::extent;

/// The weight of the toe tip's offset in [`side_score`].
pub const TOE_TIP_WEIGHT: f64 = 0.25;

/// True when the foot's medial side is +Y (a right foot in the canonical frame): the
/// medial arch stands higher off the floor than the lateral border, and the hallux is
/// the tallest toe. Points in the (unmirrored) foot frame, floor at z = 0.
pub fn medial_is_positive_y(local: &[DVec3]) -> bool {
    side_score(local) > 0.0
}

/// The evidence behind [`medial_is_positive_y`], metres, signed towards +Y (positive:
/// medial +Y, a right foot in the canonical frame): the medial arch's clearance above the
/// lateral border's, the hallux's height above the lateral toes', a quarter of the toe
/// tip's offset from the ball's centre (the front of the foot is medial) and, where the
/// midfoot touches the floor, the offset of that contact from the midfoot's centre (it is
/// lateral). Its size says how sure the side is: several millimetres on a real foot, near
/// 0 on a symmetric shape.
pub fn side_score(local: &[DVec3]) -> f64 {
    side_score_of(local, false)
}

/// [`side_score`] of a scan whose sole is open (a standing scan's: the scanner never saw
/// where the foot met the floor) when `open_sole`: the arch term is left out, since the
/// lowest points on each side of the midfoot are then the opening's rim, wherever the
/// scanner stopped seeing, not the arch and the lateral border.
pub fn side_score_of(local: &[DVec3], open_sole: bool) -> f64 {
    let (_, l) = extent(local, |p| p.x);
    let mut score = 0.0;
    // Arch: the lowest point of each side of the midfoot.
    let mid: Vec<&DVec3> =
        local.iter().filter(|p| p.x > 0.35 * l && p.x < 0.55 * l && p.z < 0.1 * l).collect();
    if !mid.is_empty() && !open_sole {
        let (y0, y1) = extent(mid.iter().copied(), |p| p.y);
        let low = |keep: &dyn Fn(f64) -> bool| {
            mid.iter().filter(|p| keep(p.y)).map(|p| p.z).fold(f64::MAX, f64::min)
        };
        let (c, h) = (0.5 * (y0 + y1), 0.25 * (y1 - y0));
        let neg = low(&|y| y < c - h);
        let pos = low(&|y| y > c + h);
        if neg < f64::MAX && pos < f64::MAX {
            score += pos - neg;
        }
    }
    // Hallux: the tallest point of the toes on each side of the axis.
    let toes: Vec<&DVec3> = local.iter().filter(|p| p.x > 0.85 * l).collect();
    let (t0, t1) = extent(toes.iter().copied(), |p| p.y);
    let centre = 0.5 * (t0 + t1);
    let top =
        |keep: &dyn Fn(f64) -> bool| toes.iter().filter(|p| keep(p.y)).map(|p| p.z).fold(f64::MIN, f64::max);
    let (neg, pos) = (top(&|y| y < centre), top(&|y| y > centre));
    if neg > f64::MIN && pos > f64::MIN {
        score += pos - neg;
    }
    // Toe tip: the front of the foot (the hallux, or a Greek foot's second toe) stands
    // medial of the ball's centre, by 2–3 cm; weighted to the scale of the heights above.
    let ball: Vec<&DVec3> =
        local.iter().filter(|p| p.x > 0.6 * l && p.x < 0.8 * l && p.z < 0.2 * l).collect();
    let front = local.iter().filter(|p| p.z < 0.3 * l).max_by(|a, b| a.x.total_cmp(&b.x));
    if let (false, Some(tip)) = (ball.is_empty(), front) {
        let (b0, b1) = extent(ball.iter().copied(), |p| p.y);
        score += TOE_TIP_WEIGHT * (tip.y - 0.5 * (b0 + b1));
    }
    // Contact: where the midfoot touches the floor (a standing foot), it touches on the
    // lateral side; the medial arch stands clear.
    let (z0, _) = extent(local, |p| p.z);
    let mid: Vec<&DVec3> = local.iter().filter(|p| p.x > 0.35 * l && p.x < 0.6 * l).collect();
    let contact: Vec<&DVec3> = mid.iter().copied().filter(|p| p.z < z0 + 0.004).collect();
    if contact.len() >= 10 {
        let (m0, m1) = extent(mid.iter().copied(), |p| p.y);
        let (c0, c1) = extent(contact.iter().copied(), |p| p.y);
        score -= 0.5 * (c0 + c1) - 0.5 * (m0 + m1);
    }

    score
}
