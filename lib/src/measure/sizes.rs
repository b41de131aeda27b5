//! Shoe sizes from foot length and ball breadth: Mondopoint (ISO 9407), EU (Paris points),
//! UK and US (barleycorns), and a breadth class. Sizes are of the standing foot; a foot
//! scanned unloaded (held in the air, as Foot3D's were) is first scaled to its standing
//! size by Tsung et al. (2003): length +3.4 %, breadth +6.0 %.
//!
//! The EU, UK and US systems size the *last*, not the foot: the last is the foot plus a toe
//! allowance ([`TOE_ALLOWANCE`]). Brands use their own allowances and tables; these are the
//! conventional formulas (ISO/TS 19407 sets the same relations), good to about half a size.

use serde::Serialize;

/// How the foot was loaded when it was scanned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Loading {
    /// Read from the geometry ([`crate::measure::measure`]): standing when the sole is pressed
    /// flat on the floor over more than [`PRESSED_SOLE_AREA`] or was never seen (open, or
    /// closed by find-slice), else unloaded. ([`shoe_sizes`] takes it as unloaded.)
    #[default]
    Auto,
    /// Held in the air (non-weight-bearing), as Foot3D's scans and FIND's meshes are.
    Unloaded,
    /// Standing (full weight-bearing), as a foot scanner's platform scans.
    Standing,
}

/// The area of sole lying in one plane (within 0.5 mm of it) above which a foot stood on
/// it, m²: find-synth's feet scanned on glass press 12–20 cm² flat (their fits too), the real
/// retail scans 158–162 cm², while the FIND template, its network's samples and feet held in
/// the air touch 3.2–6.8 cm² (`find-measure`'s note on `make real-scans-study`'s scans and fits).
pub const PRESSED_SOLE_AREA: f64 = 9e-4;

/// Standing / unloaded foot length (Tsung et al. 2003, n = 16: +3.4 ± 1.3 %).
pub const STANDING_LENGTH: f64 = 1.034;
/// Standing / unloaded foot breadth (Tsung et al. 2003: +6.0 ± 2.1 %).
pub const STANDING_BREADTH: f64 = 1.060;
/// Last length minus foot length, millimetres (the usual toe allowance).
pub const TOE_ALLOWANCE: f64 = 15.0;
/// Ball breadth / foot length of standing adults, mean and SD (ANSUR II, 4,082 men and
/// 1,986 women: 0.376 ± 0.017 and 0.377 ± 0.018).
pub const BREADTH_RATIO: (f64, f64) = (0.376, 0.017);

/// Shoe sizes of one foot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShoeSizes {
    /// ISO 9407 Mondopoint: standing foot length (nearest 5 mm) / ball breadth (nearest mm).
    pub mondopoint: String,
    /// EU (Paris points of 2/3 cm on the last), nearest half size.
    pub eu: f64,
    /// UK adult (3 × last length in inches − 25), nearest half size.
    pub uk: f64,
    /// US men's (UK + 1), nearest half size.
    pub us_men: f64,
    /// US women's (US men's + 1.5), nearest half size.
    pub us_women: f64,
    /// Standing ball breadth / standing foot length.
    pub breadth_ratio: f64,
    /// `narrow`, `medium` or `wide`: the ratio more than one SD below, within, or above the
    /// ANSUR II mean ([`BREADTH_RATIO`]).
    pub breadth_class: &'static str,
}

fn half(x: f64) -> f64 {
    (x * 2.0).round() / 2.0
}

/// The sizes of a foot `length_mm` long and `breadth_mm` broad at the ball, as measured
/// under `loading`.
pub fn shoe_sizes(length_mm: f64, breadth_mm: f64, loading: Loading) -> ShoeSizes {
    let (length, breadth) = match loading {
        Loading::Unloaded | Loading::Auto => (length_mm * STANDING_LENGTH, breadth_mm * STANDING_BREADTH),
        Loading::Standing => (length_mm, breadth_mm),
    };
    let last = length + TOE_ALLOWANCE;
    let eu = half(last / (20.0 / 3.0));
    let uk = half(3.0 * last / 25.4 - 25.0);
    let ratio = breadth / length;
    let z = (ratio - BREADTH_RATIO.0) / BREADTH_RATIO.1;
    ShoeSizes {
        mondopoint: format!("{:.0}/{:.0}", (length / 5.0).round() * 5.0, breadth.round()),
        eu,
        uk,
        us_men: uk + 1.0,
        us_women: uk + 2.5,
        breadth_ratio: ratio,
        breadth_class: if z < -1.0 {
            "narrow"
        } else if z > 1.0 {
            "wide"
        } else {
            "medium"
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Known answers of the formulas: a 270 mm standing foot has a 285 mm last: EU 42.75 →
    /// 43, UK 3·11.22 − 25 = 8.66 → 8.5, US men's 9.5, women's 11; 101.5 mm broad is the ANSUR
    /// mean ratio (medium).
    #[test]
    fn standing_sizes_follow_the_formulas() {
        let s = shoe_sizes(270.0, 101.5, Loading::Standing);
        assert_eq!(s.mondopoint, "270/102");
        assert_eq!((s.eu, s.uk, s.us_men, s.us_women), (43.0, 8.5, 9.5, 11.0));
        assert_eq!(s.breadth_class, "medium");
        assert_eq!(shoe_sizes(270.0, 92.0, Loading::Standing).breadth_class, "narrow");
        assert_eq!(shoe_sizes(270.0, 110.0, Loading::Standing).breadth_class, "wide");
        // Unloaded: scaled to standing first.
        let u = shoe_sizes(270.0 / STANDING_LENGTH, 101.5 / STANDING_BREADTH, Loading::Unloaded);
        assert_eq!(
            (&u.mondopoint, u.eu, u.uk, u.breadth_class),
            (&s.mondopoint, s.eu, s.uk, s.breadth_class)
        );
        assert!((u.breadth_ratio - s.breadth_ratio).abs() < 1e-12);
    }
}
