//! Foot3D's conventions, shared by the generator (`synth`) and the trainer (`train`): the
//! annotation file's name, the 12 keypoint names and the pose vocabulary with its 8-entry
//! label vector (`../shared/reference/find-code.md` §3.7). One home, so that what
//! `find-synth` writes is what `find-train` reads.

use crate::error::{Error, Result};

/// The annotation file of a Foot3D-layout folder.
pub const ANNOTATIONS: &str = "annotations.json";

/// The 12 keypoint names, in the FIND template's `keypoints.csv` order.
pub const KEYPOINT_LABELS: [&str; 12] = [
    "big toe",
    "2nd toe",
    "3rd toe",
    "4th toe",
    "little toe",
    "heel",
    "outer extrema",
    "inner extrema",
    "lower heel",
    "arch1",
    "arch2",
    "arch3",
];

/// The one-hot-or-signed slots of the pose vocabulary (`find-code.md` §3.7): each phrase
/// (lower case, a `strong ` prefix removed) gives a slot and a value.
const VOCABULARY: &[(&str, usize, f32)] = &[
    ("t-pose", 0, 1.0),
    ("t pose", 0, 1.0),
    ("tpose", 0, 1.0),
    ("plantarflex", 1, -1.0),
    ("plantarflexion", 1, -1.0),
    ("dorsiflex", 1, 1.0),
    ("dorsiflexion", 1, 1.0),
    ("inversion", 2, -1.0),
    ("eversion", 2, 1.0),
    ("lateral", 3, -1.0),
    ("lateral rotation", 3, -1.0),
    ("medial", 3, 1.0),
    ("medial rotation", 3, 1.0),
    ("toe flexion", 4, -1.0),
    ("toe extension", 4, 1.0),
    ("toe abduction", 5, -1.0),
    ("toe adduction", 5, 1.0),
    ("standing on floor", 6, 1.0),
    ("tiptoes", 7, 1.0),
];

/// The 8-entry pose label vector of a list of pose strings (`find-code.md` §3.7):
/// slot 0 T-Pose (1), 1 Plantarflex/Dorsiflex (−1/+1), 2 Inversion/Eversion, 3
/// Lateral/Medial, 4 Toe Flexion/Toe Extension, 5 Toe Abduction/Toe Adduction, 6 Standing
/// on Floor (1), 7 Tiptoes (1). A `"Strong "` prefix is dropped ("Strong Dorsiflex" is +1);
/// case does not matter (Foot3D's `'T-pose'` is the code's `'T-Pose'`). An unknown string
/// is an error naming it.
pub fn pose_vector(pose: &[String]) -> Result<[f32; 8]> {
    let mut v = [0.0f32; 8];
    for p in pose {
        let mut key = p.trim().to_lowercase();
        if let Some(rest) = key.strip_prefix("strong ") {
            key = rest.trim().to_string();
        }
        let key = key.split_whitespace().collect::<Vec<_>>().join(" ");
        let Some(&(_, slot, value)) = VOCABULARY.iter().find(|(k, _, _)| *k == key) else {
            return Err(Error::invalid_data(format!("unknown pose '{p}'")).with_fix(
                "use the Foot3D vocabulary: T-Pose, Plantarflex, Dorsiflex, Inversion, Eversion, Lateral, \
                 Medial, Toe Flexion, Toe Extension, Toe Abduction, Toe Adduction, Standing on Floor, \
                 Tiptoes (optionally 'Strong ')",
            ));
        };
        v[slot] = value;
    }
    Ok(v)
}
