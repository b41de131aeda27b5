//! Foot3D's pose vocabulary, FIND's 8-entry pose code, and joint angles sampled for each
//! label within anatomical ranges (synth-foot.md §2). Angles are in degrees relative to
//! the relaxed rest posture (the FIND template's T-pose); positive means dorsiflexion,
//! eversion, medial rotation, toe extension and toe adduction, as FIND's code signs them.

use super::identity::std_normal;
use rand::rngs::StdRng;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The pose words of Foot3D's annotation, spelled as FIND's code matches them.
pub const POSE_LABELS: [&str; 13] = [
    "T-Pose",
    "Plantarflex",
    "Dorsiflex",
    "Inversion",
    "Eversion",
    "Lateral",
    "Medial",
    "Toe Flexion",
    "Toe Extension",
    "Toe Abduction",
    "Toe Adduction",
    "Standing on Floor",
    "Tiptoes",
];

/// FIND's `POSE_VECTOR` code of a list of pose strings (`cfg.yaml`, `get_pose_code`):
/// index 0 T-Pose; 1 Plantarflex −1 / Dorsiflex +1; 2 Inversion / Eversion; 3 Lateral /
/// Medial; 4 Toe Flexion / Toe Extension; 5 Toe Abduction / Toe Adduction; 6 Standing on
/// Floor; 7 Tiptoes. A "Strong " prefix maps to the same ±1. `None` for an unknown word.
pub fn pose_code(labels: &[String]) -> Option<[f64; 8]> {
    // One vocabulary for the generator and the trainer.
    crate::foot3d::pose_vector(labels).ok().map(|v| v.map(f64::from))
}

/// Angles of one toe's joints, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ToeAngles {
    /// MTP extension (+, toe up) / flexion (−).
    pub mtp_extension: f64,
    /// MTP adduction (+, towards the second toe) / abduction (−).
    pub mtp_adduction: f64,
    /// PIP (hallux: IP) extension (+) / flexion (−).
    pub pip_extension: f64,
    /// DIP extension (+) / flexion (−); unused for the hallux.
    pub dip_extension: f64,
}

/// Every joint angle of one posed foot, degrees.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointAngles {
    /// Rotation of the foot about the tibial axis: medial (+) / lateral (−).
    pub tibial_rotation: f64,
    /// Talocrural: dorsiflexion (+) / plantarflexion (−).
    pub ankle: f64,
    /// Subtalar: eversion (+) / inversion (−).
    pub subtalar: f64,
    /// The toes, hallux first.
    pub toes: [ToeAngles; 5],
    /// Weight-bearing: the sole is flattened on a floor at z = 0.
    pub weight_bearing: bool,
}

/// A pose: its Foot3D labels and the joint angles drawn for them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Foot3D pose strings.
    pub labels: Vec<String>,
    /// The joint angles.
    pub angles: JointAngles,
}

fn n(rng: &mut StdRng, mean: f64, sd: f64) -> f64 {
    mean + sd * std_normal(rng).clamp(-2.5, 2.5)
}

/// Draws joint angles for a list of labels (combinations add up), clamped to the
/// normative ranges of synth-foot.md §2.1.
pub fn sample_angles(labels: &[String], rng: &mut StdRng) -> JointAngles {
    // The relaxed rest posture, slightly varied.
    let ankle = n(rng, 0.0, 2.5);
    let subtalar = n(rng, 0.0, 2.0);
    let mut a = JointAngles { ankle, subtalar, ..JointAngles::default() };
    for t in a.toes.iter_mut() {
        t.mtp_extension = n(rng, 0.0, 2.0);
        t.pip_extension = n(rng, 0.0, 2.0);
    }
    for l in labels {
        let strong = l.starts_with("Strong ");
        let w = l.strip_prefix("Strong ").unwrap_or(l);
        match w {
            "Dorsiflex" => a.ankle += if strong { n(rng, 21.0, 3.0) } else { n(rng, 14.0, 4.0) },
            "Plantarflex" => a.ankle -= if strong { n(rng, 40.0, 5.0) } else { n(rng, 26.0, 5.0) },
            "Inversion" => a.subtalar -= if strong { n(rng, 24.0, 4.0) } else { n(rng, 15.0, 4.0) },
            "Eversion" => a.subtalar += if strong { n(rng, 13.0, 2.0) } else { n(rng, 8.0, 3.0) },
            "Medial" | "Lateral" => {
                let s = if w == "Medial" { 1.0 } else { -1.0 };
                let r = if strong { n(rng, 22.0, 3.0) } else { n(rng, 15.0, 4.0) };
                a.tibial_rotation += s * r;
                a.subtalar += -s * 0.25 * r;
            }
            "Toe Flexion" => {
                for (k, t) in a.toes.iter_mut().enumerate() {
                    t.mtp_extension -= n(rng, 22.0, 5.0);
                    t.pip_extension -= if k == 0 { n(rng, 25.0, 8.0) } else { n(rng, 28.0, 6.0) };
                    t.dip_extension -= if k == 0 { 0.0 } else { n(rng, 15.0, 6.0) };
                }
            }
            "Toe Extension" => {
                for (k, t) in a.toes.iter_mut().enumerate() {
                    t.mtp_extension += if k == 0 { n(rng, 40.0, 8.0) } else { n(rng, 28.0, 6.0) };
                    t.pip_extension += n(rng, 4.0, 3.0);
                }
            }
            "Toe Abduction" => {
                let means = [9.0, 0.0, 4.0, 6.0, 9.0];
                for (k, t) in a.toes.iter_mut().enumerate() {
                    t.mtp_adduction -= if k == 1 { n(rng, 0.0, 1.0) } else { n(rng, means[k], 2.0) };
                }
            }
            "Toe Adduction" => {
                for (k, t) in a.toes.iter_mut().enumerate() {
                    if k != 1 {
                        t.mtp_adduction += rng.random_range(1.0..3.0);
                    }
                }
            }
            "Standing on Floor" => {
                a.weight_bearing = true;
                a.ankle = n(rng, 0.0, 2.0);
                for t in a.toes.iter_mut() {
                    t.mtp_extension = n(rng, -8.0, 2.0);
                    t.pip_extension = n(rng, -4.0, 2.0);
                }
            }
            "Tiptoes" => {
                a.weight_bearing = true;
                a.ankle = n(rng, -32.0, 4.0);
                for t in a.toes.iter_mut() {
                    t.mtp_extension = n(rng, 35.0, 4.0);
                    t.pip_extension = n(rng, -4.0, 2.0);
                }
            }
            _ => {}
        }
    }
    a.ankle = a.ankle.clamp(-50.0, 25.0);
    a.subtalar = a.subtalar.clamp(-35.0, 20.0);
    a.tibial_rotation = a.tibial_rotation.clamp(-25.0, 25.0);
    for (k, t) in a.toes.iter_mut().enumerate() {
        t.mtp_extension = t.mtp_extension.clamp(-40.0, if k == 0 { 70.0 } else { 45.0 });
        t.mtp_adduction = t.mtp_adduction.clamp(-15.0, 4.0);
        t.pip_extension = t.pip_extension.clamp(-45.0, 10.0);
        t.dip_extension = t.dip_extension.clamp(-40.0, 10.0);
    }
    a
}

/// Draws the labels of a non-T-pose scan: one or two (rarely three) of the articulated
/// words, sometimes "Strong", and with probability 0.08 a weight-bearing pose.
pub fn sample_labels(rng: &mut StdRng) -> Vec<String> {
    if rng.random_bool(0.08) {
        return vec![if rng.random_bool(0.6) { "Standing on Floor" } else { "Tiptoes" }.to_string()];
    }
    let groups: [[&str; 2]; 5] = [
        ["Plantarflex", "Dorsiflex"],
        ["Inversion", "Eversion"],
        ["Lateral", "Medial"],
        ["Toe Flexion", "Toe Extension"],
        ["Toe Abduction", "Toe Adduction"],
    ];
    let count = if rng.random_bool(0.75) {
        1
    } else if rng.random_bool(0.8) {
        2
    } else {
        3
    };
    let mut used = [false; 5];
    let mut out = Vec::new();
    while out.len() < count {
        let g = rng.random_range(0..5);
        if used[g] {
            continue;
        }
        used[g] = true;
        let w = groups[g][rng.random_range(0..2)];
        let strong = g < 3 && rng.random_bool(0.2);
        out.push(if strong { format!("Strong {w}") } else { w.to_string() });
    }
    out
}
