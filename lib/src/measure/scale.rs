//! Scans in unknown units: phone photogrammetry and structure-from-motion reconstruct a
//! foot up to an unknown scale. Given the length the foot is known to have (a tape, a
//! Brannock device, a shoe-shop scan), [`scale_to_foot_length`] scales the mesh so that
//! [`super::measure`] finds that length: heel (pternion) to the longest toe, along the foot
//! axis.
//!
//! The measurement is not exactly proportional to the scale (the landmarks use tolerances
//! in millimetres, the locator thresholds in centimetres), so the scale is found by a few
//! rounds of measuring and rescaling, from a first guess that gives the mesh a foot's size.

use super::{measure, MeasureOptions};
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// The longest side (metres) the mesh is given before it is first measured: a foot with a
/// little of the leg.
const FIRST_EXTENT: f64 = 0.3;

/// How close (metres) the measured length must come to the one given.
pub const LENGTH_TOLERANCE: f64 = 1e-5;

/// Scales `mesh` about the origin so that its foot measures `length` metres long
/// ([`super::Measurements::foot_length_mm`]) under `options`; returns the factor applied
/// (the mesh's units in metres). Fails when the length is not a foot's
/// ([`super::frame::LENGTH_RANGE`]), when the mesh is empty or flat, when the foot cannot
/// be measured (the error says why), and when the length does not settle (the mesh is
/// then as it came).
pub fn scale_to_foot_length(mesh: &mut Mesh, length: f64, options: &MeasureOptions) -> Result<f64> {
    let (lo, hi) = super::frame::LENGTH_RANGE;
    if !(lo..=hi).contains(&length) {
        return Err(Error::invalid_argument(format!(
            "a foot {:.0} mm long: an adult foot is {:.0}–{:.0} mm",
            length * 1e3,
            lo * 1e3,
            hi * 1e3
        ))
        .with_fix("give the foot's length in millimetres, heel to the longest toe"));
    }
    let e = crate::units::extent(mesh);
    if !(e > 0.0 && e.is_finite()) {
        return Err(Error::invalid_data("the mesh has no extent to scale").with_fix("check the file"));
    }
    let original = mesh.positions.clone();
    let apply = |mesh: &mut Mesh, f: f64| {
        for (p, q) in mesh.positions.iter_mut().zip(&original) {
            *p = (q.as_dvec3() * f).as_vec3();
        }
    };
    let mut factor = FIRST_EXTENT / e;
    let mut measured = f64::NAN;
    for _ in 0..ROUNDS {
        apply(mesh, factor);
        measured = measure(mesh, options)
            .map_err(|err| err.at("measuring the foot to scale it to the length given"))?
            .measurements
            .foot_length_mm
            * 1e-3;
        if (measured - length).abs() <= LENGTH_TOLERANCE {
            return Ok(factor);
        }
        factor *= length / measured;
    }
    mesh.positions = original;
    Err(Error::new(
        crate::error::ErrorKind::Unreachable,
        format!(
            "scaled {ROUNDS} times, the foot still measures {:.2} mm, not {:.2} mm",
            measured * 1e3,
            length * 1e3
        ),
    )
    .with_fix("check that the mesh is one whole foot"))
}

/// Rounds of measuring and rescaling before giving up (two or three reach the tolerance).
const ROUNDS: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;

    /// A foot in arbitrary units (× 3.7, turned, off the origin) comes back at the length
    /// given, and its other measurements with it: they agree with the same foot's in metres
    /// scaled by the same ratio within 0.5 mm.
    #[test]
    fn a_foot_in_unknown_units_measures_the_length_given() {
        let foot = crate::shapes::foot(12);
        let options = MeasureOptions::default();
        let truth = measure(&foot, &options).unwrap().measurements;
        let rot = glam::DMat3::from_rotation_z(0.7) * glam::DMat3::from_rotation_x(0.3);
        let mut m = foot.clone();
        for p in &mut m.positions {
            *p = ((rot * p.as_dvec3()) * 3.7 + glam::DVec3::new(5.0, -2.0, 1.0)).as_vec3();
        }
        let want = 0.265;
        let factor = scale_to_foot_length(&mut m, want, &options).unwrap();
        let got = measure(&m, &options).unwrap().measurements;
        assert!((got.foot_length_mm - want * 1e3).abs() < 0.02, "{}", got.foot_length_mm);
        let ratio = want * 1e3 / truth.foot_length_mm;
        assert!((factor * 3.7 - ratio).abs() < 0.01 * ratio, "factor {factor}, ratio {ratio}");
        for (a, b, what) in [
            (got.ball_breadth_mm, truth.ball_breadth_mm, "ball breadth"),
            (got.ball_girth_mm, truth.ball_girth_mm, "ball girth"),
        ] {
            assert!((a - b * ratio).abs() < 0.5, "{what}: {a:.2} vs {:.2}", b * ratio);
        }
        // A length no foot has is refused with the fix; so is a mesh with no extent.
        let err = scale_to_foot_length(&mut m.clone(), 2.65, &options).unwrap_err().to_string();
        assert!(err.contains("2650 mm") && err.contains("millimetres"), "{err}");
        let mut flat = m.clone();
        flat.positions.iter_mut().for_each(|p| *p = glam::Vec3::ZERO);
        assert!(scale_to_foot_length(&mut flat, want, &options).is_err());
    }
}
