//! A synthetic subject: sex, age, stature and the foot's shape parameters, sampled with
//! the correlations of the ANSUR II survey (regressions on foot length, a shared "width"
//! factor for the breadths) and the literature's toe-length patterns. See
//! `../shared/reference/synth-foot.md` §1 and §4.2 and `docs/find-synth.md`.

use crate::seed::normal;
use rand::rngs::StdRng;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Non-weight-bearing factor on ANSUR's standing foot length (Tsung et al. 2003: a
/// foot in the air is about 3 % shorter).
pub const NWB_LENGTH: f64 = 0.97;

/// Biological sex of the synthetic subject (Foot3D's `Sex` field).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Sex {
    /// "M".
    #[serde(rename = "M")]
    Male,
    /// "F".
    #[serde(rename = "F")]
    Female,
}

impl Sex {
    /// Foot3D's spelling.
    pub fn label(self) -> &'static str {
        match self {
            Sex::Male => "M",
            Sex::Female => "F",
        }
    }
}

/// Toe-length pattern.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ToeType {
    /// Hallux longest, the others falling away (about 65 %).
    Egyptian,
    /// Second toe longest (Morton's toe, about 20 %).
    Greek,
    /// Hallux and second toe about equal (about 15 %).
    Square,
}

/// A foot's six dimensions on its rest-posture surface, metres: the one type of them, for
/// the generator's targets ([`Identity::dims`]) and the measured truth alike.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Dimensions {
    /// Pternion (the heel's most posterior point below 0.15 L) to the most anterior point.
    pub foot_length: f64,
    /// Greatest breadth across the axis between 0.6 and 0.8 L, below 0.2 L.
    pub ball_breadth: f64,
    /// Greatest breadth across the axis between 0.1 and 0.25 L, below 0.15 L.
    pub heel_breadth: f64,
    /// Height of the dorsum at 0.5 L above the lowest point.
    pub instep_height: f64,
    /// Lowest point of the medial sole at 0.45 L (medial of half the medial extent) above
    /// the lowest point.
    pub arch_height: f64,
    /// Greatest breadth across the axis between 0.05 and 0.45 L, 0.2–0.45 L up (the malleoli).
    pub ankle_width: f64,
}

/// The identity (shape) parameters of one synthetic foot. Lengths are in metres; the
/// foot is non-weight-bearing (held in the air, as most Foot3D scans are).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identity {
    /// Sex (metadata; it drives the regressions).
    pub sex: Sex,
    /// Age in years (metadata).
    pub age: u32,
    /// Stature in centimetres (metadata, from the stature-on-foot-length regression).
    pub height_cm: f64,
    /// The six dimensions the foot is generated to (foot length pternion → longest toe tip
    /// along the foot axis, ball and heel breadth, instep height at 0.5 L and medial arch
    /// clearance at 0.45 L in the rest posture, ankle width); what its surface then measures
    /// is [`super::dimensions::rest_dimensions`]'s, in the same type. Flattened in JSON.
    #[serde(flatten)]
    pub dims: Dimensions,
    /// Toe-length pattern.
    pub toe_type: ToeType,
    /// Toe-tip positions along the foot axis in units of L, hallux first (the longest is 1).
    pub toe_tips: [f64; 5],
    /// Hallux valgus angle, degrees (the hallux turned laterally at MTP1).
    pub hallux_valgus_deg: f64,
    /// Scale of the toes' lateral spacing.
    pub toe_splay: f64,
    /// Soft-tissue scale (a BMI proxy): thickens the heel and the ankle.
    pub soft_tissue: f64,
    /// How far the malleoli stand out of the ankle, metres.
    pub malleolus_prominence: f64,
    /// Toenail size scale.
    pub nail_scale: f64,
}

/// The FIND template's measured dimensions (the real Foot3D scan 0003-A behind it),
/// measured in its foot-axis frame as `docs/find-synth.md` describes: foot length 255.3 mm,
/// ball breadth 0.352 L, heel breadth 0.243 L, instep height 0.355 L at 0.5 L, medial arch
/// clearance 0.083 L at 0.45 L; Egyptian toes at the template's tips.
pub fn template_identity() -> Identity {
    let l = 0.2553;
    Identity {
        sex: Sex::Male,
        age: 30,
        height_cm: 172.0,
        dims: Dimensions {
            foot_length: l,
            ball_breadth: 0.352 * l,
            heel_breadth: 0.243 * l,
            instep_height: 0.355 * l,
            arch_height: 0.083 * l,
            ankle_width: 0.276 * l,
        },
        toe_type: ToeType::Egyptian,
        toe_tips: [1.0, 0.973, 0.936, 0.880, 0.823],
        hallux_valgus_deg: 11.0,
        toe_splay: 1.0,
        soft_tissue: 1.0,
        malleolus_prominence: 0.004,
        nail_scale: 1.0,
    }
}

/// Ranges that sampled identities are kept within (anything outside is re-drawn).
pub const FOOT_LENGTH_RANGE: (f64, f64) = (0.20, 0.32);

/// Samples an identity: sex with p = 0.5, foot length from ANSUR II for that sex (× the
/// NWB factor), breadths by regression on length with a shared width factor, arch and
/// instep nearly independent of length, toe pattern and tips, soft tissue.
pub fn sample_identity(rng: &mut StdRng) -> Identity {
    let sex = if rng.random_bool(0.5) { Sex::Male } else { Sex::Female };
    // ANSUR II (mm): foot length and the regressions of synth-foot.md §1.1.
    let (fl_mean, fl_sd, b_a, b_b, b_s, h_a, h_b, h_s, m_a, m_b, m_s, st_a, st_b, st_s) = match sex {
        Sex::Male => (271.2, 13.1, 38.1, 0.235, 4.2, 17.7, 0.202, 4.8, 23.8, 0.188, 3.3, 737.0, 3.76, 48.0),
        Sex::Female => (246.3, 12.4, 40.2, 0.213, 4.0, 14.5, 0.214, 4.4, 25.1, 0.170, 2.8, 710.0, 3.73, 44.0),
    };
    let fl_mm = (fl_mean + fl_sd * normal(rng).clamp(-2.5, 2.5)).clamp(215.0, 310.0);
    let l = fl_mm * 1e-3 * NWB_LENGTH;
    // Width latent (shared by ball and heel breadth, r ≈ 0.5) plus independent parts.
    let w = normal(rng);
    let e_b = 0.72 * w + 0.69 * normal(rng);
    let e_h = 0.72 * w + 0.69 * normal(rng);
    // ANSUR is weight-bearing; a foot in the air is about 6 % narrower (Tsung 2003).
    let ball_mm = (b_a + b_b * fl_mm + b_s * e_b.clamp(-2.5, 2.5)) * 0.94;
    let heel_mm = (h_a + h_b * fl_mm + h_s * 0.6 * e_h.clamp(-2.5, 2.5)) * 0.91;
    let ankle_mm = m_a + m_b * fl_mm + m_s * normal(rng).clamp(-2.5, 2.5);
    let height_cm = (st_a + st_b * fl_mm + st_s * normal(rng).clamp(-2.5, 2.5)) / 10.0;
    let toe_r = rng.random::<f64>();
    let toe_type = if toe_r < 0.65 {
        ToeType::Egyptian
    } else if toe_r < 0.85 {
        ToeType::Greek
    } else {
        ToeType::Square
    };
    let jit = |rng: &mut StdRng, sd: f64| sd * normal(rng).clamp(-2.0, 2.0);
    let mut tips = [
        1.0,
        0.973 + jit(rng, 0.008),
        0.936 + jit(rng, 0.01),
        0.880 + jit(rng, 0.012),
        0.823 + jit(rng, 0.014),
    ];
    match toe_type {
        ToeType::Egyptian => {}
        ToeType::Greek => {
            tips[0] = 0.975 + 0.012 * rng.random::<f64>();
            tips[1] = 1.0;
        }
        ToeType::Square => {
            tips[1] = 0.992 + 0.006 * rng.random::<f64>();
        }
    }
    // Keep each toe shorter than its medial neighbour from the third on.
    for k in 2..5 {
        tips[k] = tips[k].min(tips[k - 1] - 0.02);
    }
    Identity {
        sex,
        age: rng.random_range(18..=70),
        height_cm,
        dims: Dimensions {
            foot_length: l,
            ball_breadth: ball_mm * 1e-3,
            heel_breadth: heel_mm * 1e-3,
            instep_height: l * (0.355 + 0.012 * normal(rng).clamp(-2.5, 2.5))
                + 0.2 * (ball_mm * 1e-3 - 0.352 * l),
            arch_height: l * (0.083 + 0.012 * normal(rng).clamp(-2.5, 2.5)),
            ankle_width: ankle_mm * 1e-3,
        },
        toe_type,
        toe_tips: tips,
        hallux_valgus_deg: (11.0 + 4.0 * normal(rng)).clamp(0.0, 25.0),
        toe_splay: (1.0 + 0.06 * normal(rng)).clamp(0.88, 1.12),
        soft_tissue: (1.0 + 0.1 * normal(rng)).clamp(0.8, 1.25),
        malleolus_prominence: (0.004 + 0.0012 * normal(rng)).clamp(0.0015, 0.0065),
        nail_scale: (1.0 + 0.1 * normal(rng)).clamp(0.8, 1.2),
    }
}

impl Identity {
    /// The parameters as a fixed-length vector (tests, learning targets): L, ball and heel
    /// breadth, instep and arch height, ankle width (metres), the five toe tips (L), hallux
    /// valgus (degrees), splay, soft tissue, malleolus prominence (metres), nail scale.
    pub fn to_vector(&self) -> Vec<f64> {
        let mut v = vec![
            self.dims.foot_length,
            self.dims.ball_breadth,
            self.dims.heel_breadth,
            self.dims.instep_height,
            self.dims.arch_height,
            self.dims.ankle_width,
        ];
        v.extend_from_slice(&self.toe_tips);
        v.extend_from_slice(&[
            self.hallux_valgus_deg,
            self.toe_splay,
            self.soft_tissue,
            self.malleolus_prominence,
            self.nail_scale,
        ]);
        v
    }
}

pub(crate) use crate::seed::normal as std_normal;
