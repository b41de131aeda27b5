//! A whole synthetic dataset in Foot3D's layout: `DIR/NNNN/S/NNNN-S.obj` + `.mtl` + `.png`
//! per scan (Foot ID `0001`…, Scan ID `A`, `B`, …; scan A is the T-pose) and one
//! `DIR/annotations.json` in Foot3D's schema with a `synth` ground-truth block per scan.
//! Written into a temporary folder beside `DIR` and renamed into place at the end, so a
//! failure leaves nothing partial.

use super::{identity, pose, scan, texture, Pose, ScanOptions, ScanTruth, VERSION};
use crate::error::{Error, Result};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rayon::prelude::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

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

/// What dataset to write.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetOptions {
    /// Number of subjects (Foot IDs), 1–9999.
    pub subjects: usize,
    /// Scans per subject (Scan IDs A…), 1–26; A is the T-pose.
    pub scans_per_subject: usize,
    /// Faces per scan.
    pub faces: usize,
    /// The dataset seed.
    pub seed: u64,
    /// Everything else about a scan (its `faces` is overridden by `faces`).
    pub scan: ScanOptions,
    /// Replace an existing, non-empty output folder.
    pub overwrite: bool,
}

impl Default for DatasetOptions {
    /// 8 subjects × 3 scans at 20,000 faces, seed 0.
    fn default() -> Self {
        DatasetOptions { subjects: 8, scans_per_subject: 3, faces: 20_000, seed: 0, scan: ScanOptions::default(), overwrite: false }
    }
}

impl DatasetOptions {
    /// Checks the counts and the scan options.
    pub fn check(&self) -> Result<()> {
        if !(1..=9999).contains(&self.subjects) {
            return Err(Error::invalid_argument(format!("{} subjects is outside 1–9999", self.subjects))
                .with_fix("give --subjects between 1 and 9999"));
        }
        if !(1..=26).contains(&self.scans_per_subject) {
            return Err(Error::invalid_argument(format!(
                "{} scans per subject is outside 1–26 (Scan IDs are the letters A–Z)",
                self.scans_per_subject
            ))
            .with_fix("give --scans-per-subject between 1 and 26"));
        }
        ScanOptions { faces: self.faces, ..self.scan.clone() }.check()
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetSummary {
    /// The output folder.
    pub dir: PathBuf,
    /// Scans written.
    pub scans: usize,
    /// Total faces.
    pub faces: usize,
    /// The annotation file.
    pub annotations: PathBuf,
}

/// The seed of one subject's identity and texture.
pub fn subject_seed(seed: u64, subject: usize) -> u64 {
    splitmix(seed ^ splitmix(subject as u64 + 1))
}

/// The seed of one scan.
pub fn scan_seed(seed: u64, subject: usize, scan: usize) -> u64 {
    splitmix(subject_seed(seed, subject) ^ splitmix(0x5ca7 + scan as u64))
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Foot ID of subject `i` (0-based): "0001"….
pub fn foot_id(i: usize) -> String {
    format!("{:04}", i + 1)
}

/// Scan ID of scan `j` (0-based): "A"….
pub fn scan_id(j: usize) -> String {
    ((b'A' + j as u8) as char).to_string()
}

/// The subject's identity, texture and the poses of its scans.
pub fn subject(seed: u64, i: usize, scans: usize) -> (identity::Identity, texture::TextureParams, Vec<Pose>) {
    let mut rng = StdRng::seed_from_u64(subject_seed(seed, i));
    let id = identity::sample_identity(&mut rng);
    let tex = texture::sample_texture(&mut rng);
    let poses = (0..scans)
        .map(|j| {
            let mut r = StdRng::seed_from_u64(scan_seed(seed, i, j) ^ 0x905e);
            let labels = if j == 0 { vec!["T-Pose".to_string()] } else { pose::sample_labels(&mut r) };
            Pose::sample(labels, &mut r)
        })
        .collect();
    (id, tex, poses)
}

/// One annotation entry in Foot3D's schema plus the `synth` ground truth.
pub fn annotation_entry(foot: &str, scan: &str, truth: &ScanTruth) -> Value {
    let stem = format!("{foot}-{scan}");
    let kp: Vec<Value> = KEYPOINT_LABELS
        .iter()
        .map(|n| truth.keypoints.get(*n).map_or(Value::Null, |k| json!(k.nearest_vertex)))
        .collect();
    json!({
        "Foot ID": foot,
        "Scan ID": scan,
        "OBJ file": format!("{stem}.obj"),
        "MTL file": format!("{stem}.mtl"),
        "PNG file": format!("{stem}.png"),
        "footedness": "Left",
        "pose": truth.pose_labels,
        "Sex": truth.shape_params.sex.label(),
        "Age": truth.shape_params.age,
        "Height (cm)": (truth.shape_params.height_cm * 10.0).round() / 10.0,
        "skin_tone_index": (truth.texture_params.skin_tone_index * 100.0).round() / 100.0,
        "keypoints": kp,
        "synth": truth,
    })
}

/// Writes the dataset (see the module docs), calling `progress` after each scan.
pub fn write_dataset_with(dir: &Path, options: &DatasetOptions, progress: &(dyn Fn() + Sync)) -> Result<DatasetSummary> {
    options.check()?;
    if dir.exists() {
        let empty = dir.is_dir() && std::fs::read_dir(dir).map_err(|e| Error::io(e).with_path(dir))?.next().is_none();
        if !empty && !options.overwrite {
            return Err(Error::invalid_argument("the output folder exists and is not empty")
                .with_path(dir)
                .with_fix("remove it, choose another folder, or pass --force to replace it"));
        }
        if !dir.is_dir() {
            return Err(Error::invalid_argument("the output path exists and is not a folder").with_path(dir));
        }
    }
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| {
        Error::io(e).with_path(&parent).with_fix("choose an output folder in a writable place")
    })?;
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "synth".into());
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    std::fs::create_dir(&tmp)
        .map_err(|e| Error::io(e).with_path(&tmp).with_fix("choose an output folder in a writable place"))?;
    let result = write_into(&tmp, options, progress);
    let scans = match result {
        Ok(s) => s,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| Error::io(e).with_path(dir))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| {
        let _ = std::fs::remove_dir_all(&tmp);
        Error::io(e).with_path(dir)
    })?;
    Ok(DatasetSummary {
        dir: dir.to_path_buf(),
        scans,
        faces: scans * options.faces,
        annotations: dir.join("annotations.json"),
    })
}

/// [`write_dataset_with`] without progress.
pub fn write_dataset(dir: &Path, options: &DatasetOptions) -> Result<DatasetSummary> {
    write_dataset_with(dir, options, &|| {})
}

fn write_into(tmp: &Path, options: &DatasetOptions, progress: &(dyn Fn() + Sync)) -> Result<usize> {
    let subjects: Vec<_> =
        (0..options.subjects).map(|i| subject(options.seed, i, options.scans_per_subject)).collect();
    let jobs: Vec<(usize, usize)> =
        (0..options.subjects).flat_map(|i| (0..options.scans_per_subject).map(move |j| (i, j))).collect();
    let scan_options = ScanOptions { faces: options.faces, ..options.scan.clone() };
    let entries: Vec<Result<Value>> = jobs
        .par_iter()
        .map(|&(i, j)| {
            let (id, tex, poses) = &subjects[i];
            let s = scan(id, tex, &poses[j], &scan_options, scan_seed(options.seed, i, j))?;
            let (f, sc) = (foot_id(i), scan_id(j));
            let folder = tmp.join(&f).join(&sc);
            std::fs::create_dir_all(&folder).map_err(|e| Error::io(e).with_path(&folder))?;
            crate::io::obj::write_obj(&folder.join(format!("{f}-{sc}.obj")), &s.mesh)?;
            progress();
            Ok(annotation_entry(&f, &sc, &s.truth))
        })
        .collect();
    let entries: Vec<Value> = entries.into_iter().collect::<Result<_>>()?;
    let n = entries.len();
    let doc = json!({
        "data": entries,
        "keypoint_labels": KEYPOINT_LABELS,
        "generator": {
            "name": "find-synth",
            "version": VERSION,
            "seed": options.seed,
            "subjects": options.subjects,
            "scans_per_subject": options.scans_per_subject,
            "faces": options.faces,
            "texture_size": options.scan.texture_size,
            "cut_height": [options.scan.cut_height.0, options.scan.cut_height.1],
            "cut_tilt_deg": options.scan.cut_tilt_deg,
            "noise": [options.scan.noise.0, options.scan.noise.1],
            "max_holes": options.scan.max_holes,
            "placement": options.scan.placement,
            "frame": "scan coordinates: metres; synth.rigid_transform maps the canonical frame (x heel→toe from the pternion, y medial→lateral, z up, floor z = 0) to them",
        },
    });
    let path = tmp.join("annotations.json");
    let text = serde_json::to_string_pretty(&doc).map_err(|e| Error::invalid_data(format!("cannot encode the annotations: {e}")))?;
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(e).with_path(&path))?;
    Ok(n)
}
