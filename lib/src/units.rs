//! Length units of the meshes that come in. The suite works in metres (`docs/conventions.md`);
//! most scanners and CAD tools export millimetres, some centimetres. A foot in millimetres
//! read as metres is 250 m long, and every tool would go on with it (a slice of 66 faces, an
//! area of 4·10⁸ cm²), so every tool where scans come in reads them through [`to_metres`]:
//! with [`Units::Auto`] (the default) a mesh too large to be a foot in metres is refused
//! with the units it looks like and the flag that reads it so; `--units mm|cm` scales it
//! into metres on reading (outputs are in metres); `--units m` takes it as it is.

use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// The units of an input mesh's coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Units {
    /// Metres, refused when the mesh is larger than [`MAX_FOOT_EXTENT_M`] (it looks like
    /// centimetres or millimetres).
    #[default]
    Auto,
    /// Metres, whatever the size.
    M,
    /// Centimetres (× 0.01 on reading).
    Cm,
    /// Millimetres (× 0.001 on reading).
    Mm,
}

/// The longest side of the bounding box, in metres, that a foot scan may have without a
/// word: a foot is 0.1–0.35 m long, a scan with the shank up to the knee about 0.6 m; the
/// margin keeps test meshes and whole legs, and a foot in centimetres (10–60 units) is
/// still above it.
pub const MAX_FOOT_EXTENT_M: f64 = 5.0;

/// The smallest longest side, in metres, that a mesh read with `--units mm|cm` may have: a
/// smaller one was not in those units.
pub const MIN_FOOT_EXTENT_M: f64 = 0.02;

/// The largest longest side, in metres, that a mesh read with `--units mm|cm` may have: a
/// foot with the leg to the knee is about 0.6 m; a millimetre scan read as centimetres is
/// 2.7 m across.
pub const MAX_SCALED_EXTENT_M: f64 = 1.5;

impl Units {
    /// The factor that takes a coordinate in these units to metres.
    pub fn to_metres(self) -> f64 {
        match self {
            Units::Auto | Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
        }
    }

    /// The flag's spelling (`auto`, `m`, `cm`, `mm`).
    pub fn name(self) -> &'static str {
        match self {
            Units::Auto => "auto",
            Units::M => "m",
            Units::Cm => "cm",
            Units::Mm => "mm",
        }
    }
}

/// The longest side of the mesh's bounding box (0 for an empty mesh).
pub fn extent(mesh: &Mesh) -> f64 {
    let mut lo = [f64::MAX; 3];
    let mut hi = [f64::MIN; 3];
    for p in &mesh.positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] as f64);
            hi[k] = hi[k].max(p[k] as f64);
        }
    }
    (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max)
}

/// The units a foot whose bounding box's longest side is `extent` (read as metres) is most
/// likely in: `None` when metres are plausible, else millimetres or centimetres, whichever
/// gives a foot-sized mesh.
pub fn guess(extent: f64) -> Option<Units> {
    if !(extent > MAX_FOOT_EXTENT_M) {
        None
    } else if extent * 0.001 >= 0.05 {
        Some(Units::Mm)
    } else {
        Some(Units::Cm)
    }
}

/// Refuses a mesh larger than a foot can be in metres ([`MAX_FOOT_EXTENT_M`]), saying its
/// size and the units it looks like; the fix says to scale it (callers with a `--units`
/// flag name the flag instead, see [`to_metres`]).
pub fn check_metres(mesh: &Mesh) -> Result<()> {
    let e = extent(mesh);
    match guess(e) {
        None => Ok(()),
        Some(u) => Err(Error::invalid_data(format!(
            "the mesh is {e:.1} units across, and a foot is about 0.25 m: it looks like {}",
            if u == Units::Mm { "millimetres" } else { "centimetres" }
        ))
        .with_fix(format!("scale it to metres (× {})", u.to_metres()))),
    }
}

/// Brings `mesh` (its positions) from `units` to metres, or refuses it: with [`Units::Auto`]
/// when it is larger than [`MAX_FOOT_EXTENT_M`], with `cm`/`mm` when the result is smaller
/// than [`MIN_FOOT_EXTENT_M`]. The error says the size and the flag to use; the caller adds
/// the file.
pub fn to_metres(mesh: &mut Mesh, units: Units) -> Result<()> {
    let e = extent(mesh);
    match units {
        Units::M => Ok(()),
        Units::Auto => check_metres(mesh).map_err(|err| {
            let u = guess(e).unwrap_or(Units::Mm);
            err.with_fix(format!(
                "pass --units {} to read it as such (outputs are in metres), or --units m to take it as metres",
                u.name()
            ))
        }),
        Units::Cm | Units::Mm => {
            let f = units.to_metres();
            let plausible = |f: f64| (MIN_FOOT_EXTENT_M..=MAX_SCALED_EXTENT_M).contains(&(e * f));
            if !plausible(f) {
                let size = if e * f < 1.0 { format!("{:.1} mm", e * f * 1e3) } else { format!("{:.2} m", e * f) };
                let fix = [Units::Mm, Units::Cm]
                    .into_iter()
                    .find(|u| plausible(u.to_metres()))
                    .map(|u| format!("pass --units {}", u.name()))
                    .unwrap_or_else(|| {
                        if guess(e).is_none() {
                            "leave --units out: it looks like metres already".to_string()
                        } else {
                            "check the file's units, or give --foot-length".to_string()
                        }
                    });
                return Err(Error::invalid_argument(format!(
                    "read as {}, the mesh is {size} across: it is not in {}",
                    units.name(),
                    units.name()
                ))
                .with_fix(fix));
            }
            for p in &mut mesh.positions {
                *p = (p.as_dvec3() * f).as_vec3();
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guesses_and_conversions() {
        let foot = crate::shapes::foot(6);
        let e = extent(&foot);
        assert!((0.2..0.4).contains(&e), "{e}");
        let mut m = foot.clone();
        to_metres(&mut m, Units::Auto).unwrap();
        assert_eq!(m.positions, foot.positions);
        let scaled = |f: f32| {
            let mut m = foot.clone();
            m.positions.iter_mut().for_each(|p| *p *= f);
            m
        };
        for (f, want, flag) in [(1000.0, Units::Mm, "--units mm"), (100.0, Units::Cm, "--units cm")] {
            let mut m = scaled(f);
            assert_eq!(guess(extent(&m)), Some(want));
            let err = to_metres(&mut m, Units::Auto).unwrap_err().to_string();
            assert!(err.contains(flag), "{err}");
            to_metres(&mut m, want).unwrap();
            for (a, b) in m.positions.iter().zip(&foot.positions) {
                assert!((*a - *b).length() < 1e-6, "{a} {b}");
            }
            // Taken as metres when asked.
            let mut m = scaled(f);
            to_metres(&mut m, Units::M).unwrap();
            assert_eq!(m.positions, scaled(f).positions);
        }
        // A metre mesh read as millimetres is refused, with the fix.
        let err = to_metres(&mut foot.clone(), Units::Mm).unwrap_err().to_string();
        assert!(err.contains("not in mm") && err.contains("leave --units out"), "{err}");
        // A millimetre mesh read as centimetres is a 2.6 m foot: refused, naming --units mm.
        let mut m = scaled(1000.0);
        let err = to_metres(&mut m, Units::Cm).unwrap_err().to_string();
        assert!(
            err.contains("not in cm") && err.contains(" m across") && err.contains("--units mm"),
            "{err}"
        );
        assert_eq!(m.positions, scaled(1000.0).positions, "nothing scaled");
    }
}
