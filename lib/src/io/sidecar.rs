//! Sidecar files: what a mesh file holds that other readers do not see, written beside it
//! in forms every tool reads.
//!
//! pymeshlab cannot read a PLY face property such as `cap` (only `quality` and colours),
//! trimesh keeps it only in `metadata['_ply_raw']`, OBJ has no slot for a mask at all, and
//! neither library reads our keypoint comments. Beside a mesh `DIR/STEM.EXT` go:
//!
//! - `DIR/STEM.NAME.npy` for each face mask `NAME` (a face attribute holding only 0 and 1):
//!   the indices of its faces, int64, FIND's layout (`templ_masked_faces.npy`); every tool's
//!   `--face-mask NAME=F.npy` reads it back, and `np.load` in Python;
//! - `DIR/STEM.keypoints.csv`: the keypoints in FIND's `keypoints.csv` layout, one row
//!   named `FIND` (the row every `--keypoints` flag reads by default).

use super::npy::{NpyArray, NpyData};
use super::Outputs;
use crate::error::{Error, Result};
use crate::mesh::{AttributeValues, Mesh};
use std::path::{Path, PathBuf};

/// The keypoints CSV row written (and read by default).
pub const KEYPOINTS_ROW: &str = "FIND";

/// The names of `mesh`'s face masks: scalar face attributes whose values are all 0 or 1.
pub fn face_mask_names(mesh: &Mesh) -> Vec<String> {
    let binary = |v: &AttributeValues| match v {
        AttributeValues::U8(v) => v.iter().all(|&x| x <= 1),
        AttributeValues::I32(v) => v.iter().all(|&x| x == 0 || x == 1),
        AttributeValues::F32(v) => v.iter().all(|&x| x == 0.0 || x == 1.0),
    };
    mesh.face_attributes
        .iter()
        .filter(|(_, a)| a.dim == 1 && binary(&a.values))
        .map(|(n, _)| n.clone())
        .collect()
}

/// The sidecar path `DIR/STEM.SUFFIX` of a mesh at `mesh_path`.
pub fn path_of(mesh_path: &Path, suffix: &str) -> PathBuf {
    let stem = mesh_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or("mesh".into());
    mesh_path.with_file_name(format!("{stem}.{suffix}"))
}

/// The keypoints as FIND's CSV layout, one row [`KEYPOINTS_ROW`] (names in sorted order).
pub fn keypoints_csv(mesh: &Mesh) -> Result<String> {
    for name in mesh.keypoints.keys() {
        if name.contains([',', '\n', '\r']) || name.trim() != name || name.is_empty() {
            return Err(Error::invalid_argument(format!(
                "keypoint name {name:?} cannot be a CSV column (a comma, a line break or surrounding spaces)"
            ))
            .with_fix("rename the keypoint"));
        }
    }
    let names: Vec<&str> = mesh.keypoints.keys().map(String::as_str).collect();
    let rows: Vec<String> = mesh.keypoints.values().map(u32::to_string).collect();
    Ok(format!("Model,{}\n{KEYPOINTS_ROW},{}\n", names.join(","), rows.join(",")))
}

/// Stages the sidecars of a mesh that will be at `mesh_path` in `outputs`: one NPY per
/// face mask and the keypoints CSV when it has keypoints. Returns their paths.
pub fn stage_sidecars(outputs: &mut Outputs, mesh_path: &Path, mesh: &Mesh) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for name in face_mask_names(mesh) {
        if name.contains(['/', '\\']) || name.starts_with('.') {
            return Err(Error::invalid_argument(format!("the face mask '{name}' cannot name a file")));
        }
        let mask = mesh.face_mask(&name).expect("listed");
        let idx: Vec<i64> = mask.iter().enumerate().filter(|(_, &m)| m).map(|(i, _)| i as i64).collect();
        let array = NpyArray { shape: vec![idx.len()], data: NpyData::I64(idx) };
        let path = path_of(mesh_path, &format!("{name}.npy"));
        outputs.stage(&path, |tmp| super::npy::write_npy(tmp, &array))?;
        written.push(path);
    }
    if !mesh.keypoints.is_empty() {
        let text = keypoints_csv(mesh)?;
        let path = path_of(mesh_path, "keypoints.csv");
        outputs.stage(&path, |tmp| std::fs::write(tmp, &text).map_err(|e| Error::io(e).with_path(tmp)))?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sidecars of the procedural foot read back through the library's readers give
    /// its masks and keypoints.
    #[test]
    fn sidecars_read_back_as_the_masks_and_keypoints() {
        let mut m = crate::shapes::foot(8);
        m.face_attributes.insert(
            "weight".into(),
            crate::mesh::Attribute::scalar(AttributeValues::F32(vec![0.5; m.face_count()])),
        );
        let dir = tempfile::tempdir().unwrap();
        let mesh_path = dir.path().join("foot.ply");
        let mut outputs = Outputs::new();
        let written = stage_sidecars(&mut outputs, &mesh_path, &m).unwrap();
        outputs.commit().unwrap();
        let masks = face_mask_names(&m);
        assert!(masks.contains(&"cap".to_string()) && !masks.contains(&"weight".to_string()), "{masks:?}");
        assert_eq!(written.len(), masks.len() + 1);
        for name in &masks {
            let read = super::super::npy::read_face_mask(
                &path_of(&mesh_path, &format!("{name}.npy")),
                m.face_count(),
            )
            .unwrap();
            assert_eq!(read, m.face_mask(name).unwrap(), "{name}");
        }
        let kp =
            super::super::keypoints::read_keypoints_csv(&path_of(&mesh_path, "keypoints.csv"), KEYPOINTS_ROW)
                .unwrap();
        assert_eq!(kp, m.keypoints);
        m.keypoints.insert("a,b".into(), 0);
        assert!(keypoints_csv(&m).unwrap_err().to_string().contains("a,b"));
    }
}
