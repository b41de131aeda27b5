//! The codes of a trained model: which foot a scan is ([`Footedness`]), how the
//! annotations tie codes together ([`Supervision`]), the code tables (`shape.npy`,
//! `pose.npy`, `texture.npy`, `registration.npy`: [`Table`]) and their index
//! (`codes.json`: [`CodesFile`], one [`ScanCodes`] per scan), read and written together as
//! [`Codes`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::io::atomic::write_atomic;
use crate::io::npy::{read_npy, write_npy, NpyArray};

/// Which foot a scan is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Footedness {
    /// A left foot (the canonical side).
    Left,
    /// A right foot: mirrored in y on loading.
    Right,
}

/// How much the annotations tie codes together (paper §3.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Supervision {
    /// (i) Every scan has its own shape, pose and texture code.
    Unsupervised,
    /// (ii) Scans of one foot share one shape and one texture code; pose per scan.
    Identity,
    /// (iii) As identity, plus the contrastive loss on pose codes with the pose labels.
    Pose,
}

impl Supervision {
    /// `unsupervised`, `identity` or `pose`.
    pub fn name(self) -> &'static str {
        match self {
            Supervision::Unsupervised => "unsupervised",
            Supervision::Identity => "identity",
            Supervision::Pose => "pose",
        }
    }
}

/// One scan's entry in `codes.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanCodes {
    /// `"<Foot ID>-<Scan ID>"`.
    pub name: String,
    /// Foot ID.
    pub foot: String,
    /// Row in `shape.npy`.
    pub shape: usize,
    /// Row in `pose.npy` (`None` for a T-pose-only model).
    pub pose: Option<usize>,
    /// Row in `texture.npy`.
    pub texture: usize,
    /// Row in `registration.npy`.
    pub registration: usize,
    /// The vertex mean subtracted from the scan (after mirroring a right foot), metres.
    pub centre: [f32; 3],
    /// Left or right (right feet were mirrored in y).
    pub footedness: Footedness,
    /// The pose strings of the annotation.
    pub pose_labels: Vec<String>,
    /// The 8-entry pose label vector.
    pub pose_vector: [f32; 8],
}

/// `codes.json`: which rows of the code tables belong to which scan and foot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CodesFile {
    /// The supervision the codes were trained under.
    pub supervision: Supervision,
    /// Key of every row of `shape.npy` (Foot IDs, or scan names when unsupervised).
    pub shape_rows: Vec<String>,
    /// Key of every row of `texture.npy`.
    pub texture_rows: Vec<String>,
    /// Key of every row of `pose.npy`.
    pub pose_rows: Vec<String>,
    /// Every scan.
    pub scans: Vec<ScanCodes>,
    /// The registration convention (`row`: the official code's).
    pub registration_convention: String,
}

/// A code table: rows of equal length.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Row length.
    pub width: usize,
    /// Row-major values.
    pub values: Vec<f32>,
}

impl Table {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.values.len().checked_div(self.width).unwrap_or(0)
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.values[i * self.width..(i + 1) * self.width]
    }

    /// The mean of the rows (zeros for no rows).
    pub fn mean(&self) -> Vec<f32> {
        let mut m = vec![0f64; self.width];
        for r in 0..self.rows() {
            for (a, v) in m.iter_mut().zip(self.row(r)) {
                *a += *v as f64;
            }
        }
        let n = self.rows().max(1) as f64;
        m.into_iter().map(|v| (v / n) as f32).collect()
    }

    pub(super) fn read(path: &Path, width: usize, rows: usize) -> Result<Table> {
        let a = read_npy(path)?;
        a.check_shape(&[Some(rows), Some(width)], "the code table").map_err(|e| e.with_path(path))?;
        let values = a.to_f32_vec().map_err(|e| e.with_path(path))?;
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid_data(format!("code value {i} is not finite")).with_path(path));
        }
        Ok(Table { width, values })
    }

    /// Writes the table as float32 `[rows, width]`.
    pub fn write(&self, path: &Path) -> Result<()> {
        let a = NpyArray::from_f32(self.values.clone(), &[self.rows(), self.width])?;
        write_atomic(path, |tmp| write_npy(tmp, &a))
    }
}

/// The trained codes of a model folder.
#[derive(Debug, Clone)]
pub struct Codes {
    /// `codes.json`.
    pub index: CodesFile,
    /// `shape.npy`.
    pub shape: Table,
    /// `pose.npy` (`None` for a T-pose-only model).
    pub pose: Option<Table>,
    /// `texture.npy`.
    pub texture: Table,
    /// `registration.npy`, one row of 9 per scan.
    pub registration: Table,
}

impl Codes {
    /// The position of scan `name` in [`CodesFile::scans`].
    pub fn scan(&self, name: &str) -> Option<&ScanCodes> {
        self.index.scans.iter().find(|s| s.name == name)
    }
}
