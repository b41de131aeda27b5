//! STUB (replaced by the io branch).
use crate::error::Result;
use crate::mesh::Mesh;
use std::path::Path;
/// STUB.
pub fn read_keypoints_csv_into(path: &Path, row: &str, mesh: &mut Mesh) -> Result<()> {
    let _ = (path, row, mesh);
    unimplemented!()
}
