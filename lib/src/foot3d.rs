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

/// The folder and file names of one annotation entry, checked: `Foot ID` and `Scan ID` are
/// plain names (a number is taken as written), `OBJ file` (required), `MTL file` and `PNG
/// file` (optional) are plain file names inside `DIR/<Foot ID>/<Scan ID>/`. Every name goes
/// through [`crate::io::names`], so no entry can point outside the dataset folder (or, when
/// written, outside the output folder).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EntryFiles {
    /// `Foot ID`.
    pub foot: String,
    /// `Scan ID`.
    pub scan: String,
    /// `OBJ file`.
    pub obj: String,
    /// `MTL file`, when named.
    pub mtl: Option<String>,
    /// `PNG file`, when named.
    pub png: Option<String>,
}

impl EntryFiles {
    /// Reads the names from an entry object; the error names the field (the caller adds
    /// the file and the entry).
    pub fn read(entry: &serde_json::Value) -> Result<EntryFiles> {
        use crate::io::names::{refusal, Name};
        let Some(obj) = entry.as_object() else {
            return Err(Error::invalid_data(format!("must be an object, not {entry}")));
        };
        let name = |key: &str, required: bool, id: bool| -> Result<Option<String>> {
            let s = match obj.get(key).filter(|v| !v.is_null()) {
                None if required => return Err(Error::invalid_data(format!("the entry has no \"{key}\""))),
                None => return Ok(None),
                Some(serde_json::Value::String(s)) => s.clone(),
                // Numbers are taken as written ("Foot ID": 1 is folder "1").
                Some(serde_json::Value::Number(n)) if id => n.to_string(),
                Some(v) => return Err(Error::invalid_data(format!("\"{key}\" must be a string, not {v}"))),
            };
            if let Some(why) = refusal(&s, Name::Plain) {
                let what = if id { "a folder name" } else { "a bare file name inside the scan's folder" };
                return Err(Error::invalid_data(format!(
                    "\"{key}\" {:?} {why}; it must be {what}",
                    s.chars().take(200).collect::<String>()
                ))
                .with_fix(
                    "fix the entry; names in annotations.json are never followed outside the dataset",
                ));
            }
            Ok(Some(s))
        };
        Ok(EntryFiles {
            foot: name("Foot ID", true, true)?.expect("required"),
            scan: name("Scan ID", true, true)?.expect("required"),
            obj: name("OBJ file", true, false)?.expect("required"),
            mtl: name("MTL file", false, false)?,
            png: name("PNG file", false, false)?,
        })
    }

    /// The scan's folder under `root`: `root/<Foot ID>/<Scan ID>`.
    pub fn folder(&self, root: &std::path::Path) -> std::path::PathBuf {
        root.join(&self.foot).join(&self.scan)
    }

    /// The OBJ under `root`.
    pub fn obj_path(&self, root: &std::path::Path) -> std::path::PathBuf {
        self.folder(root).join(&self.obj)
    }
}

#[cfg(test)]
mod entry_tests {
    use super::EntryFiles;
    use serde_json::json;

    #[test]
    fn hostile_names_are_refused_in_every_field() {
        let good = json!({"Foot ID": "0001", "Scan ID": "A", "OBJ file": "0001-A.obj",
                          "MTL file": "0001-A.mtl", "PNG file": "0001-A.png"});
        assert_eq!(EntryFiles::read(&good).unwrap().obj, "0001-A.obj");
        assert_eq!(
            EntryFiles::read(&json!({"Foot ID": 7, "Scan ID": "A", "OBJ file": "x.obj"})).unwrap().foot,
            "7"
        );
        for field in ["Foot ID", "Scan ID", "OBJ file", "MTL file", "PNG file"] {
            for bad in ["../../escaped", "/tmp/x", "a/b", "..", ".", "", "a\u{0}b"] {
                let mut e = good.clone();
                e[field] = json!(bad);
                let err = EntryFiles::read(&e).expect_err(&format!("{field} = {bad:?} accepted")).to_string();
                assert!(err.contains(field), "{err}");
            }
        }
    }
}
