//! Where a mesh's keypoints come from in an evaluation: the mesh itself (OBJ comments, PLY
//! header lines), FIND's keypoints CSV of vertex indices (a template's row, for meshes on its
//! vertices), a Foot3D `annotations.json` (the entry whose OBJ is the mesh), or a CSV of
//! positions (`name,x,y,z`, metres).

use crate::error::{Error, Result};
use crate::io::keypoints::{is_positions_csv, parse_keypoint_positions, parse_keypoints_csv};
use crate::mesh::Mesh;
use glam::Vec3;
use std::collections::BTreeMap;
use std::path::Path;

/// Keypoints read from a file: vertex indices (resolved on a mesh) or positions.
#[derive(Debug, Clone, PartialEq)]
pub enum KeypointsFile {
    /// Name → vertex index of the mesh they belong to.
    Indices(BTreeMap<String, u32>),
    /// Name → position, metres.
    Positions(BTreeMap<String, Vec3>),
}

impl KeypointsFile {
    /// The positions on `mesh` (indices past its vertices are an error naming the keypoint).
    pub fn positions(&self, mesh: &Mesh) -> Result<BTreeMap<String, Vec3>> {
        match self {
            KeypointsFile::Indices(k) => super::keypoint_positions(mesh, k),
            KeypointsFile::Positions(p) => Ok(p.clone()),
        }
    }
}

/// Reads keypoints for the mesh at `mesh_path` from `path`: a `.json` is a Foot3D annotation
/// file whose entry for that mesh (its `OBJ file` under `<Foot ID>/<Scan ID>/`, the mesh
/// itself or a file of the same name in that folder) gives vertex indices in its
/// `keypoint_labels` order; a `.csv` is FIND's vertex-index layout (row `row`) or a
/// positions file (`name,x,y,z`).
pub fn read_keypoints_file(path: &Path, mesh_path: &Path, row: &str) -> Result<KeypointsFile> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(e).with_path(path))?;
    let json = path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let out = if json {
        annotation_keypoints(&text, path, mesh_path).map(KeypointsFile::Indices)
    } else if is_positions_csv(&text) {
        parse_keypoint_positions(&text).map(KeypointsFile::Positions)
    } else {
        parse_keypoints_csv(&text, row).map(KeypointsFile::Indices)
    };
    out.map_err(|e| if e.path().is_none() { e.with_path(path) } else { e })
}

/// The keypoints of one side of an evaluation, on `mesh` (read from `mesh_path`): from
/// `file` when given ([`read_keypoints_file`]), else from the `template`'s keypoints CSV
/// (FIND's vertex indices, for a mesh on the template's vertices: a fit), else the mesh's
/// own. `row` is the CSV row. Indices past the mesh's vertices are an error naming the file.
pub fn keypoints_of(
    mesh: &Mesh,
    mesh_path: &Path,
    file: Option<&Path>,
    template: Option<&Path>,
    row: &str,
) -> Result<BTreeMap<String, Vec3>> {
    match (file, template) {
        (Some(f), _) => read_keypoints_file(f, mesh_path, row)?.positions(mesh).map_err(|e| e.with_path(f)),
        (None, Some(t)) => {
            let k = KeypointsFile::Indices(crate::io::read_keypoints_csv(t, row)?);
            k.positions(mesh).map_err(|e| e.with_path(t))
        }
        (None, None) => super::keypoint_positions(mesh, &mesh.keypoints).map_err(|e| e.with_path(mesh_path)),
    }
}

/// The keypoints of the entry of `mesh_path` in the annotation text of `path`.
fn annotation_keypoints(text: &str, path: &Path, mesh_path: &Path) -> Result<BTreeMap<String, u32>> {
    let json: serde_json::Value =
        serde_json::from_str(text).map_err(|e| Error::parse(format!("not JSON: {e}")))?;
    let labels: Vec<String> = json
        .get("keypoint_labels")
        .and_then(|k| k.as_array())
        .map(|a| a.iter().filter_map(|s| s.as_str().map(str::to_string)).collect())
        .unwrap_or_default();
    if labels.is_empty() {
        return Err(Error::invalid_data("no \"keypoint_labels\" list")
            .with_fix("an annotation file names its keypoints in \"keypoint_labels\" (Foot3D's layout)"));
    }
    let Some(data) = json.get("data").and_then(|d| d.as_array()) else {
        return Err(Error::invalid_data("no \"data\" list of scans")
            .with_fix("the file must be {\"data\": [entry, ...], \"keypoint_labels\": [...]}"));
    };
    let root = path.parent().unwrap_or(Path::new("."));
    let want = std::fs::canonicalize(mesh_path).ok();
    let mesh_name = mesh_path.file_name();
    // The entry of the mesh itself; else the one entry whose OBJ has the mesh's file name.
    let mut by_name = Vec::new();
    for (i, entry) in data.iter().enumerate() {
        let files = crate::foot3d::EntryFiles::read(entry).map_err(|e| e.at(format!("entry {i}")))?;
        let obj = files.obj_path(root);
        let same = want.is_some() && std::fs::canonicalize(&obj).ok() == want;
        if same {
            return entry_keypoints(entry, &labels).map_err(|e| e.at(format!("entry {i}")));
        }
        if Some(std::ffi::OsStr::new(&files.obj)) == mesh_name {
            by_name.push(i);
        }
    }
    if let [i] = by_name[..] {
        return entry_keypoints(&data[i], &labels).map_err(|e| e.at(format!("entry {i}")));
    }
    Err(Error::invalid_data(format!(
        "no entry is the mesh {} ({} entries have its file name)",
        mesh_path.display(),
        by_name.len()
    ))
    .with_fix("give the annotation file of the dataset the truth mesh belongs to (DIR/annotations.json)"))
}

fn entry_keypoints(entry: &serde_json::Value, labels: &[String]) -> Result<BTreeMap<String, u32>> {
    let Some(list) = entry.get("keypoints").and_then(|k| k.as_array()) else {
        return Err(Error::invalid_data("the entry has no \"keypoints\" list")
            .with_fix("annotate the scan's keypoints, or evaluate without them"));
    };
    if list.len() != labels.len() {
        return Err(Error::invalid_data(format!(
            "the entry lists {} keypoints for {} keypoint_labels",
            list.len(),
            labels.len()
        )));
    }
    let mut out = BTreeMap::new();
    for (name, k) in labels.iter().zip(list) {
        match k {
            serde_json::Value::Null => {}
            _ => {
                let v = k.as_u64().filter(|&v| v <= u32::MAX as u64).ok_or_else(|| {
                    Error::invalid_data(format!("keypoint '{name}' must be a vertex index or null, not {k}"))
                })?;
                out.insert(name.clone(), v as u32);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn annotation_entries_are_found_by_mesh() {
        let dir = tempfile::tempdir().unwrap();
        let scan = dir.path().join("0001/B");
        std::fs::create_dir_all(&scan).unwrap();
        let obj = scan.join("0001-B.obj");
        std::fs::write(&obj, "v 0 0 0\n").unwrap();
        let ann = dir.path().join("annotations.json");
        std::fs::write(
            &ann,
            r#"{"keypoint_labels": ["big toe", "heel"], "data": [
                {"Foot ID": "0001", "Scan ID": "A", "OBJ file": "0001-A.obj", "keypoints": [1, 2]},
                {"Foot ID": "0001", "Scan ID": "B", "OBJ file": "0001-B.obj", "keypoints": [7, null]}]}"#,
        )
        .unwrap();
        let k = read_keypoints_file(&ann, &obj, "FIND").unwrap();
        assert_eq!(k, KeypointsFile::Indices([("big toe".to_string(), 7)].into()));
        // A copy elsewhere with the entry's file name is matched by name.
        let copy = dir.path().join("0001-B.obj");
        std::fs::write(&copy, "v 0 0 0\n").unwrap();
        assert_eq!(read_keypoints_file(&ann, &copy, "FIND").unwrap(), k);
        let e = read_keypoints_file(&ann, &dir.path().join("other.obj"), "FIND").unwrap_err().to_string();
        assert!(e.contains("annotations.json") && e.contains("no entry"), "{e}");
        // Indices past the mesh are an error naming the keypoint.
        let m = Mesh::new(vec![Vec3::ZERO; 3], vec![[0, 1, 2]]);
        let e = k.positions(&m).unwrap_err().to_string();
        assert!(e.contains("'big toe' is vertex 7"), "{e}");
    }
}
