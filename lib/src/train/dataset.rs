//! The training data: a Foot3D-layout folder, its annotation JSON, the scans it lists,
//! and which code each scan uses under each level of supervision.
//!
//! ```text
//! DIR/annotations.json     {"data": [entry, …], "keypoint_labels": [...], …}
//! DIR/<Foot ID>/<Scan ID>/<OBJ file>, <MTL file>, <PNG file>
//! ```
//!
//! Each entry has `"Foot ID"` (`"0001"`), `"Scan ID"` (`"A"`), `"OBJ file"`, optionally
//! `"MTL file"` and `"PNG file"` (names inside `DIR/<Foot ID>/<Scan ID>/`), `"footedness"`
//! (`"Left"`/`"Right"`, any case; required: a right foot taken for a left would train
//! unmirrored), `"pose"` (required, a list of pose strings, `[]` when unlabelled; see
//! [`pose_vector`])
//! and optionally `"keypoints"`; other fields are ignored. A scan's name is
//! `"<Foot ID>-<Scan ID>"`.
//!
//! Loading a scan ([`load_scans`]) reads its OBJ (with its texture through the MTL),
//! mirrors a right foot into a left one (y → −y **and** the winding flipped, so normals
//! still point out — the official code forgets the flip, `find-code.md` §3.4) and centres
//! it on its vertex mean, as the official code does.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::mesh::Mesh;
pub use crate::mesh::{mirror_y, vertex_mean};
pub use crate::model::folder::{Footedness, Supervision};

/// The name of the annotation file inside a dataset folder.
pub use crate::foot3d::ANNOTATIONS;

/// One entry of the annotation JSON, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Position in the JSON's `data` list.
    pub index: usize,
    /// `"Foot ID"`, e.g. `"0001"`.
    pub foot: String,
    /// `"Scan ID"`, e.g. `"A"` (the T-pose in Foot3D).
    pub scan: String,
    /// The OBJ file.
    pub obj: PathBuf,
    /// The MTL file, when the entry names one.
    pub mtl: Option<PathBuf>,
    /// The texture image, when the entry names one.
    pub png: Option<PathBuf>,
    /// Left or right.
    pub footedness: Footedness,
    /// The pose strings as written.
    pub pose: Vec<String>,
    /// The 8-entry pose label vector ([`pose_vector`]).
    pub pose_vector: [f32; 8],
    /// Keypoint vertex indices in the file's `keypoint_labels` order, when labelled; an
    /// entry is `None` where that keypoint is missing (e.g. cut away by slicing).
    pub keypoints: Option<Vec<Option<u32>>>,
}

impl Entry {
    /// `"<Foot ID>-<Scan ID>"`, e.g. `"0001-A"`.
    pub fn name(&self) -> String {
        format!("{}-{}", self.foot, self.scan)
    }

    /// Whether the pose list holds the T-pose.
    pub fn is_tpose(&self) -> bool {
        self.pose_vector[0] == 1.0
    }
}

/// A dataset folder's annotation file, read and checked.
#[derive(Debug, Clone)]
pub struct Annotations {
    /// The dataset folder.
    pub dir: PathBuf,
    /// Every entry, in JSON order.
    pub entries: Vec<Entry>,
    /// The `keypoint_labels` list (empty when absent).
    pub keypoint_labels: Vec<String>,
}

pub use crate::foot3d::pose_vector;

fn field<'a>(
    obj: &'a serde_json::Map<String, serde_json::Value>,
    key: &str,
) -> Option<&'a serde_json::Value> {
    obj.get(key).filter(|v| !v.is_null())
}

fn parse_entry(dir: &Path, index: usize, value: &serde_json::Value) -> Result<Entry> {
    let Some(obj) = value.as_object() else {
        return Err(Error::invalid_data(format!("must be an object, not {value}")));
    };
    let files = crate::foot3d::EntryFiles::read(value)?;
    let folder = files.folder(dir);
    let mtl = files.mtl.as_ref().map(|n| folder.join(n));
    let png = files.png.as_ref().map(|n| folder.join(n));
    let crate::foot3d::EntryFiles { foot, scan, obj: obj_name, .. } = files;
    let footedness = match field(obj, "footedness").and_then(|v| v.as_str()).map(str::to_lowercase) {
        Some(s) if s == "left" => Footedness::Left,
        Some(s) if s == "right" => Footedness::Right,
        // A right foot taken for a left one would be trained unmirrored: never guess.
        None => {
            return Err(Error::invalid_data("\"footedness\" is missing")
                .with_fix("add \"footedness\": \"Left\" or \"Right\" to the entry"))
        }
        Some(s) => {
            return Err(Error::invalid_data(format!("\"footedness\" must be Left or Right, not '{s}'")))
        }
    };
    let pose: Vec<String> = match field(obj, "pose") {
        None => {
            return Err(Error::invalid_data("\"pose\" is missing")
                .with_fix("add \"pose\": [\"T-Pose\"] (the scan's pose labels; [] when it has none)"))
        }
        Some(serde_json::Value::String(s)) => {
            return Err(Error::invalid_data(format!(
                "\"pose\" must be a list of strings, not the string {s:?}"
            ))
            .with_fix(format!("write \"pose\": [{s:?}]")))
        }
        Some(serde_json::Value::Array(a)) => a
            .iter()
            .map(|p| {
                p.as_str()
                    .map(str::to_string)
                    .ok_or_else(|| Error::invalid_data(format!("\"pose\" must list strings, not {p}")))
            })
            .collect::<Result<_>>()?,
        Some(v) => return Err(Error::invalid_data(format!("\"pose\" must be a list of strings, not {v}"))),
    };
    let pose_vector = pose_vector(&pose)?;
    let keypoints = match field(obj, "keypoints") {
        None => None,
        Some(serde_json::Value::Array(a)) => Some(
            a.iter()
                .map(|k| match k {
                    serde_json::Value::Null => Ok(None),
                    _ => k.as_u64().filter(|&k| k <= u32::MAX as u64).map(|k| Some(k as u32)).ok_or_else(
                        || {
                            Error::invalid_data(format!(
                                "\"keypoints\" must list vertex indices (or null), not {k}"
                            ))
                        },
                    ),
                })
                .collect::<Result<_>>()?,
        ),
        Some(v) => return Err(Error::invalid_data(format!("\"keypoints\" must be a list or null, not {v}"))),
    };
    Ok(Entry {
        index,
        obj: folder.join(obj_name),
        foot,
        scan,
        mtl,
        png,
        footedness,
        pose,
        pose_vector,
        keypoints,
    })
}

impl Annotations {
    /// Reads and checks `DIR/annotations.json`: every entry parses, names are unique, and
    /// every file an entry names exists. Errors name the entry (`entry 3 (0002-B)`) and
    /// the file.
    pub fn read(dir: &Path) -> Result<Annotations> {
        let path = dir.join(ANNOTATIONS);
        if !dir.is_dir() {
            return Err(Error::invalid_argument("the dataset folder does not exist")
                .with_path(dir)
                .with_fix(
                    "give a Foot3D-layout folder (find-synth, then find-slice) with annotations.json",
                ));
        }
        let text = std::fs::read_to_string(&path).map_err(|e| {
            Error::io(e).with_path(&path).with_fix("a dataset folder needs annotations.json (Foot3D layout)")
        })?;
        let json: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| Error::parse(format!("not JSON: {e}")).with_path(&path))?;
        let Some(data) = json.get("data").and_then(|d| d.as_array()) else {
            return Err(Error::invalid_data("no \"data\" list of scans")
                .with_path(&path)
                .with_fix("the file must be {\"data\": [entry, ...], \"keypoint_labels\": [...]}"));
        };
        let keypoint_labels = json
            .get("keypoint_labels")
            .and_then(|k| k.as_array())
            .map(|a| a.iter().filter_map(|s| s.as_str().map(str::to_string)).collect())
            .unwrap_or_default();
        let mut entries = Vec::with_capacity(data.len());
        let mut seen = BTreeMap::new();
        for (i, v) in data.iter().enumerate() {
            let label = || {
                let f = v.get("Foot ID").map(|x| x.to_string().replace('"', "")).unwrap_or("?".into());
                let s = v.get("Scan ID").map(|x| x.to_string().replace('"', "")).unwrap_or("?".into());
                format!("entry {i} ({f}-{s})")
            };
            let e = parse_entry(dir, i, v).map_err(|e| e.at(label()).with_path(&path))?;
            if let Some(j) = seen.insert(e.name(), i) {
                return Err(Error::invalid_data(format!(
                    "scan {} is listed twice (entries {j} and {i})",
                    e.name()
                ))
                .with_path(&path));
            }
            for f in [Some(&e.obj), e.mtl.as_ref(), e.png.as_ref()].into_iter().flatten() {
                if !f.is_file() {
                    return Err(Error::invalid_data(format!("{} names a file that does not exist", label()))
                        .with_path(f)
                        .with_fix("fix the entry in annotations.json or restore the file"));
                }
            }
            entries.push(e);
        }
        if entries.is_empty() {
            return Err(Error::invalid_data("the dataset lists no scans").with_path(&path));
        }
        Ok(Annotations { dir: dir.to_path_buf(), entries, keypoint_labels })
    }
}

/// Which scans of a dataset to use.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// Only scans whose pose list holds the T-pose.
    pub tpose_only: bool,
    /// Only left feet (as the official code's shipped setting); right feet are otherwise mirrored.
    pub left_only: bool,
    /// Only these Foot IDs (empty: all).
    pub feet: Vec<String>,
    /// Leave these Foot IDs out (the held-out split).
    pub exclude_feet: Vec<String>,
    /// Leave these scans out (`FOOT-SCAN`, e.g. `0002-A`: a scan flagged as cut down or
    /// partial).
    #[serde(default)]
    pub exclude_scans: Vec<String>,
    /// At most this many scans (the first in JSON order).
    pub max_scans: Option<usize>,
}

impl Selection {
    /// The selected entries, in JSON order. Fails when none are left or a Foot ID named in
    /// `feet` is not in the dataset.
    pub fn apply(&self, annotations: &Annotations) -> Result<Vec<Entry>> {
        for f in &self.feet {
            if !annotations.entries.iter().any(|e| &e.foot == f) {
                return Err(Error::invalid_argument(format!("foot {f} is not in the dataset"))
                    .with_path(annotations.dir.join(ANNOTATIONS)));
            }
        }
        for s in &self.exclude_scans {
            if !annotations.entries.iter().any(|e| &e.name() == s) {
                return Err(Error::invalid_argument(format!(
                    "scan {s} (--exclude-scans) is not in the dataset"
                ))
                .with_path(annotations.dir.join(ANNOTATIONS))
                .with_fix("name scans as FOOT-SCAN, e.g. 0002-A"));
            }
        }
        let mut out: Vec<Entry> = annotations
            .entries
            .iter()
            .filter(|e| self.feet.is_empty() || self.feet.contains(&e.foot))
            .filter(|e| !self.exclude_feet.contains(&e.foot))
            .filter(|e| !self.exclude_scans.contains(&e.name()))
            .filter(|e| !self.tpose_only || e.is_tpose())
            .filter(|e| !self.left_only || e.footedness == Footedness::Left)
            .cloned()
            .collect();
        if let Some(n) = self.max_scans {
            out.truncate(n);
        }
        if out.is_empty() {
            return Err(Error::invalid_argument("no scans are left after the selection")
                .with_path(annotations.dir.join(ANNOTATIONS))
                .with_fix(
                    "check --feet, --exclude-feet, --exclude-scans and --tpose-only against the dataset",
                ));
        }
        Ok(out)
    }
}

/// A loaded scan: its entry, the mesh (left-handed, centred) and what was done to it.
#[derive(Debug, Clone)]
pub struct Scan {
    /// The annotation entry.
    pub entry: Entry,
    /// The mesh in the training frame: mirrored to a left foot, centred on its vertex mean.
    pub mesh: Mesh,
    /// The vertex mean subtracted (in the file's frame after mirroring).
    pub centre: Vec3,
}

/// Loads one entry's mesh into the training frame.
pub fn load_scan(entry: &Entry) -> Result<Scan> {
    let label = format!("scan {}", entry.name());
    let mut mesh = crate::io::read_mesh(&entry.obj).map_err(|e| e.at(label.clone()))?;
    crate::register::check_mesh(&mesh).map_err(|e| e.at(label.clone()).with_path(&entry.obj))?;
    crate::units::check_metres(&mesh).map_err(|e| e.at(label.clone()).with_path(&entry.obj))?;
    if entry.png.is_some() && (mesh.texture.is_none() || mesh.uvs.is_none()) {
        return Err(Error::invalid_data(format!(
            "{label}: the entry names a texture but the OBJ carries {}",
            if mesh.uvs.is_none() { "no UVs" } else { "no texture (its MTL has no map_Kd)" }
        ))
        .with_path(&entry.obj)
        .with_fix("give the OBJ vt lines and an mtllib whose map_Kd is the PNG"));
    }
    if entry.footedness == Footedness::Right {
        mirror_y(&mut mesh);
    }
    let centre = vertex_mean(&mesh);
    for p in &mut mesh.positions {
        *p -= centre;
    }
    Ok(Scan { entry: entry.clone(), mesh, centre })
}

/// Loads the meshes of `entries` (in parallel), in order.
pub fn load_scans(entries: &[Entry]) -> Result<Vec<Scan>> {
    entries.par_iter().map(load_scan).collect()
}

/// The scans `selection` picks in the dataset folder `data`, each named `FOOT-SCAN` and
/// centred as [`load_scan`] centres it, in the annotations' order.
pub fn load_selected(data: &Path, selection: &Selection) -> Result<Vec<(String, Mesh)>> {
    let entries = selection.apply(&Annotations::read(data)?)?;
    Ok(load_scans(&entries)?.into_iter().map(|s| (s.entry.name(), s.mesh)).collect())
}

/// The rows of the code tables: which code every scan uses, and the key of every row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CodeIndex {
    /// Scan names (`"0001-A"`) in training order.
    pub scans: Vec<String>,
    /// Foot ID of every scan.
    pub feet: Vec<String>,
    /// Key of every row of the shape table (Foot IDs, or scan names when unsupervised).
    pub shape_keys: Vec<String>,
    /// Key of every row of the texture table.
    pub texture_keys: Vec<String>,
    /// Key of every row of the pose table (scan names).
    pub pose_keys: Vec<String>,
    /// Shape row of every scan.
    pub shape_of: Vec<usize>,
    /// Texture row of every scan.
    pub texture_of: Vec<usize>,
    /// Pose row of every scan.
    pub pose_of: Vec<usize>,
}

impl CodeIndex {
    /// The index for `entries` under `supervision`: shape and texture rows per Foot ID
    /// (in order of first appearance) for identity and pose supervision, per scan
    /// otherwise; pose rows always per scan.
    pub fn new(entries: &[Entry], supervision: Supervision) -> CodeIndex {
        let scans: Vec<String> = entries.iter().map(Entry::name).collect();
        let feet: Vec<String> = entries.iter().map(|e| e.foot.clone()).collect();
        let per_scan: Vec<usize> = (0..entries.len()).collect();
        let (keys, of) = match supervision {
            Supervision::Unsupervised => (scans.clone(), per_scan.clone()),
            Supervision::Identity | Supervision::Pose => {
                let mut keys: Vec<String> = Vec::new();
                let of = feet
                    .iter()
                    .map(|f| match keys.iter().position(|k| k == f) {
                        Some(i) => i,
                        None => {
                            keys.push(f.clone());
                            keys.len() - 1
                        }
                    })
                    .collect();
                (keys, of)
            }
        };
        CodeIndex {
            pose_keys: scans.clone(),
            pose_of: per_scan,
            shape_keys: keys.clone(),
            texture_keys: keys,
            shape_of: of.clone(),
            texture_of: of,
            scans,
            feet,
        }
    }

    /// The position of scan `name` (`"0001-A"`).
    pub fn scan(&self, name: &str) -> Option<usize> {
        self.scans.iter().position(|s| s == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn pose_vectors_follow_the_vocabulary() {
        assert_eq!(pose_vector(&s(&["T-Pose"])).unwrap(), [1., 0., 0., 0., 0., 0., 0., 0.]);
        assert_eq!(pose_vector(&s(&["T-pose"])).unwrap()[0], 1.0);
        assert_eq!(pose_vector(&s(&["Strong Dorsiflex"])).unwrap()[1], 1.0);
        assert_eq!(pose_vector(&s(&["Plantarflex"])).unwrap()[1], -1.0);
        let v = pose_vector(&s(&["Medial", "Eversion"])).unwrap();
        assert_eq!(v, [0., 0., 1., 1., 0., 0., 0., 0.]);
        let v = pose_vector(&s(&["Lateral", "Toe Flexion"])).unwrap();
        assert_eq!(v, [0., 0., 0., -1., -1., 0., 0., 0.]);
        assert_eq!(
            pose_vector(&s(&["Toe Adduction", "Tiptoes", "Standing on Floor"])).unwrap()[5..],
            [1., 1., 1.]
        );
        let all =
            s(&["Medial", "Eversion", "Toe Adduction", "Toe Extension", "Tiptoes", "Standing on Floor"]);
        assert_eq!(pose_vector(&all).unwrap(), [0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
        assert_eq!(pose_vector(&[]).unwrap(), [0.0; 8]);
        let e = pose_vector(&s(&["Cartwheel"])).unwrap_err().to_string();
        assert!(e.contains("unknown pose 'Cartwheel'"), "{e}");
    }

    fn entry(foot: &str, scan: &str) -> Entry {
        Entry {
            index: 0,
            foot: foot.into(),
            scan: scan.into(),
            obj: PathBuf::new(),
            mtl: None,
            png: None,
            footedness: Footedness::Left,
            pose: vec![],
            pose_vector: [0.0; 8],
            keypoints: None,
        }
    }

    #[test]
    fn identity_shares_shape_and_texture_per_foot() {
        let e = [entry("0001", "A"), entry("0002", "A"), entry("0001", "B"), entry("0003", "C")];
        let u = CodeIndex::new(&e, Supervision::Unsupervised);
        assert_eq!(u.shape_of, vec![0, 1, 2, 3]);
        assert_eq!(u.shape_keys, s(&["0001-A", "0002-A", "0001-B", "0003-C"]));
        let i = CodeIndex::new(&e, Supervision::Identity);
        assert_eq!(i.shape_of, vec![0, 1, 0, 2]);
        assert_eq!(i.texture_of, vec![0, 1, 0, 2]);
        assert_eq!(i.shape_keys, s(&["0001", "0002", "0003"]));
        assert_eq!(i.pose_of, vec![0, 1, 2, 3]);
        assert_eq!(i.scan("0001-B"), Some(2));
    }

    #[test]
    fn mirroring_keeps_normals_outward() {
        let mut m = crate::shapes::foot(3);
        let v0 = m.volume();
        mirror_y(&mut m);
        assert!((m.volume() - v0).abs() < 1e-9 * v0.abs().max(1.0) && m.volume() > 0.0);
    }
}
