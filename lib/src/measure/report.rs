//! What a measurement is asked ([`MeasureOptions`]: side, sole plane, frame) and what it
//! reports ([`Report`], [`Measurements`], [`Girth`], the frame it was taken in).

use std::collections::BTreeMap;

use serde::Serialize;

use super::sizes::{Loading, ShoeSizes};

/// Which foot the mesh is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Side {
    /// Decide from the keypoints when the mesh carries them, else from the geometry.
    #[default]
    Auto,
    /// A left foot (medial −Y in the canonical frame).
    Left,
    /// A right foot (medial +Y): measured mirrored.
    Right,
}

impl Side {
    /// `auto`, `left` or `right`, as flags and reports spell it.
    pub fn name(self) -> &'static str {
        match self {
            Side::Auto => "auto",
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// The side a name spells ([`Side::name`]), if any.
    pub fn from_name(name: &str) -> Option<Side> {
        [Side::Auto, Side::Left, Side::Right].into_iter().find(|s| s.name() == name)
    }
}

/// Where the sole plane (the floor heights are measured from) is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SolePlane {
    /// The plane a flat floor would touch under the heel and the forefoot (levels a scan
    /// tilted along the foot; across, the input's Y is kept horizontal).
    #[default]
    Auto,
    /// The plane z = lowest point, as the mesh stands (a levelled mesh, e.g. a FIND sample).
    Z0,
}

/// Which frame the mesh is taken to be in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameChoice {
    /// Roughly canonical (+X heel→toe, +Z up) when it looks so, else placed by its
    /// geometry ([`crate::foot::locate()`]): a scan as any scanner wrote it.
    #[default]
    Auto,
    /// Roughly canonical, or refused.
    Canonical,
}

/// Options of [`measure`](super::measure).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeasureOptions {
    /// Which foot.
    pub side: Side,
    /// The input frame.
    pub frame: FrameChoice,
    /// Which foot of a scan that holds both ([`measure_all`](super::measure_all) measures each).
    pub foot: crate::foot::FootChoice,
    /// The sole plane.
    pub sole_plane: SolePlane,
    /// How the foot was loaded when scanned (for the shoe sizes).
    pub loading: Loading,
}

/// The toe-length pattern.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ToeShape {
    /// The hallux is the longest (by more than [`SQUARE_TOLERANCE`]).
    Egyptian,
    /// The second toe is the longest (Morton's toe).
    Greek,
    /// Hallux and second toe within [`SQUARE_TOLERANCE`] of each other.
    Square,
}

impl ToeShape {
    /// The lowercase name.
    pub fn name(self) -> &'static str {
        match self {
            ToeShape::Egyptian => "egyptian",
            ToeShape::Greek => "greek",
            ToeShape::Square => "square",
        }
    }
}

/// Hallux and second-toe tips closer than this along the axis make a square forefoot, metres.
pub const SQUARE_TOLERANCE: f64 = 0.0025;

/// The measurements, in millimetres (the index has no unit).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Measurements {
    /// Pternion to the tip of the longest toe, along the foot axis.
    pub foot_length_mm: f64,
    /// Pternion to the medial metatarsal head (metatarsale tibiale), along the axis.
    pub ball_length_mm: f64,
    /// The forefoot's greatest breadth across the axis (metatarsale tibiale to fibulare).
    pub ball_breadth_mm: f64,
    /// The hindfoot's greatest breadth across the axis, below the malleoli.
    pub heel_breadth_mm: f64,
    /// The tape around the ball, in the vertical plane through both metatarsal heads.
    pub ball_girth_mm: f64,
    /// The tape around the instep, in the plane across the axis at half the foot length.
    pub instep_girth_mm: f64,
    /// The dorsum's height above the sole plane at half the foot length.
    pub instep_height_mm: f64,
    /// The medial arch's clearance above the sole plane at 0.45 of the foot length.
    pub arch_height_mm: f64,
    /// Arch height index: instep height / ball length (Williams & McClay 2000).
    pub arch_height_index: f64,
    /// Bimalleolar breadth, across the axis; `None` when the mesh stops below the malleoli.
    pub ankle_width_mm: Option<f64>,
    /// Each toe tip's distance from the pternion along the axis, medial (hallux) first.
    pub toe_tips_mm: Vec<f64>,
    /// The longest toe, 1 = hallux; `None` when fewer than two toes are told apart.
    pub longest_toe: Option<usize>,
    /// The toe-length pattern; `None` when fewer than two toes are told apart.
    pub toe_shape: Option<ToeShape>,
}

/// A girth's plane and tape loop, in input coordinates (metres).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Girth {
    /// A point of the plane.
    pub point: [f64; 3],
    /// The plane's unit normal.
    pub normal: [f64; 3],
    /// The tape loop's corners.
    pub polygon: Vec<[f64; 3]>,
}

/// Everything [`measure`](super::measure) found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// `left` or `right`.
    pub side: &'static str,
    /// The measurements.
    #[serde(flatten)]
    pub measurements: Measurements,
    /// Shoe sizes from length and breadth.
    pub sizes: ShoeSizes,
    /// Landmarks by name, input coordinates, metres.
    pub landmarks: BTreeMap<String, [f64; 3]>,
    /// The girths' planes and loops, by measurement name.
    pub girths: BTreeMap<String, Girth>,
    /// The foot frame: origin and axes (X along the foot, Y lateral for a left foot, Z up) in
    /// input coordinates.
    pub frame: FrameReport,
    /// How things were decided (side, levelling, keypoints).
    pub notes: Vec<String>,
    /// The surface's vertex-to-vertex roughness σ, millimetres ([`noise::surface_noise`](super::noise::surface_noise)):
    /// a dense scan's noise; on a coarse mesh (edges over ~2 mm) its facets read too, which
    /// is why a warning also weighs the edge length. `None` for a mesh without edges.
    pub surface_noise_mm: Option<f64>,
    /// What makes the measurements doubtful (a rough surface); a tool prints these as
    /// warnings.
    pub warnings: Vec<String>,
}

/// The foot frame in input coordinates.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameReport {
    /// The pternion's position on the sole plane, on the foot axis.
    pub origin: [f64; 3],
    /// Foot axis (heel → toe).
    pub x: [f64; 3],
    /// Across the axis (lateral for a left foot, medial for a right one as mirrored back).
    pub y: [f64; 3],
    /// Up, normal to the sole plane.
    pub z: [f64; 3],
}
