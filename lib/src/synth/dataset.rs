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

pub use crate::foot3d::KEYPOINT_LABELS;

/// What dataset to write.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetOptions {
    /// Number of subjects (Foot IDs), 1–9999.
    pub subjects: usize,
    /// Scans per subject (Scan IDs A…), 1–26; A is the T-pose.
    pub scans_per_subject: usize,
    /// The dataset seed.
    pub seed: u64,
    /// How each scan is made (its face count among the rest).
    pub scan: ScanOptions,
    /// Replace an earlier find-synth dataset at the output folder (never a folder holding
    /// anything else: [`crate::io::folder`]).
    pub overwrite: bool,
}

impl Default for DatasetOptions {
    /// 8 subjects × 3 scans of [`ScanOptions::default`] (100,000 faces), seed 0.
    fn default() -> Self {
        DatasetOptions {
            subjects: 8,
            scans_per_subject: 3,
            seed: 0,
            scan: ScanOptions::default(),
            overwrite: false,
        }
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
        self.scan.check()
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

use crate::seed::mix as splitmix;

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

/// The writer named in a dataset folder's marker ([`crate::io::folder`]): raw and sliced
/// datasets alike.
pub const WRITER: &str = "find-synth";

/// A dataset folder written before markers existed: `annotations.json` whose generator is
/// find-synth, and for each entry its `Foot ID/Scan ID/` folders and the scan's OBJ, MTL and
/// PNG (the layout both [`write_dataset`] and [`slice_dataset`] write).
pub fn legacy_layout(dir: &Path) -> Option<std::collections::BTreeSet<String>> {
    let text = std::fs::read_to_string(dir.join(crate::foot3d::ANNOTATIONS)).ok()?;
    let doc: Value = serde_json::from_str(&text).ok()?;
    if doc["generator"]["name"].as_str() != Some(WRITER) {
        return None;
    }
    let mut names = std::collections::BTreeSet::from([crate::foot3d::ANNOTATIONS.to_string()]);
    for e in doc["data"].as_array()? {
        let f = crate::foot3d::EntryFiles::read(e).ok()?;
        let scan = format!("{}/{}", f.foot, f.scan);
        let stem = Path::new(&f.obj).file_stem()?.to_string_lossy().into_owned();
        names.insert(f.foot.clone());
        for file in
            [Some(f.obj.clone()), f.mtl, f.png, Some(format!("{stem}.mtl")), Some(format!("{stem}.png"))]
                .into_iter()
                .flatten()
        {
            names.insert(format!("{scan}/{file}"));
        }
        names.insert(scan);
    }
    Some(names)
}

/// Writes the dataset (see the module docs), calling `progress` after each scan. The
/// folder `dir` must be free (missing or empty), or with `options.overwrite` hold only an
/// earlier find-synth dataset ([`crate::io::folder`]); checked before any scan is made.
pub fn write_dataset_with(
    dir: &Path,
    options: &DatasetOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<DatasetSummary> {
    options.check()?;
    let folder =
        crate::io::folder::FolderOutput::prepare(dir, WRITER, options.overwrite, Some(legacy_layout))?;
    let scans = folder.write(|tmp| write_into(tmp, options, progress))?;
    Ok(DatasetSummary {
        dir: dir.to_path_buf(),
        scans,
        faces: scans * options.scan.faces,
        annotations: dir.join(crate::foot3d::ANNOTATIONS),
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
    let scan_options = options.scan.clone();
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
            "faces": options.scan.faces,
            "texture_size": options.scan.texture_size,
            "cut_height": [options.scan.cut_height.0, options.scan.cut_height.1],
            "cut_tilt_deg": options.scan.cut_tilt_deg,
            "noise": [options.scan.noise.0, options.scan.noise.1],
            "max_holes": options.scan.max_holes,
            "placement": options.scan.placement,
            "frame": "scan coordinates: metres; synth.rigid_transform maps the canonical frame (x heel→toe from the pternion, y medial→lateral, z up, floor z = 0) to them",
        },
    });
    let path = tmp.join(crate::foot3d::ANNOTATIONS);
    let text = serde_json::to_string_pretty(&doc)
        .map_err(|e| Error::invalid_data(format!("cannot encode the annotations: {e}")))?;
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(e).with_path(&path))?;
    Ok(n)
}

/// What [`slice_dataset`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SlicedSummary {
    /// The output folder.
    pub dir: PathBuf,
    /// Scans sliced.
    pub scans: usize,
    /// Keypoints dropped by the cut (over all scans).
    pub dropped_keypoints: usize,
    /// Scans whose sliced area is under [`SMALL_SCAN_FRACTION`] of the median (a scan cut
    /// down to its forefoot, a partial scan): `(name, area m², median m²)`.
    pub small: Vec<(String, f64, f64)>,
}

/// A sliced scan with less area than this fraction of the dataset's median is flagged.
pub const SMALL_SCAN_FRACTION: f64 = 0.75;

/// FIND's "Meshes_sliced" preprocessing over a whole dataset: every scan of `raw` (as
/// [`write_dataset`] wrote it) goes through [`crate::slice::slice`] (what `find-slice`
/// runs) at `height` above its lowest point, into `out` with the same layout and texture
/// files, and `out/annotations.json` is the raw one with each entry's `keypoints` renumbered
/// for the sliced mesh (null where the cut dropped one) and a `sliced` block: height, the
/// raw → sliced 4×4 (row-major), cap face count. Atomic like [`write_dataset`].
pub fn slice_dataset(
    raw: &Path,
    out: &Path,
    height: f64,
    overwrite: bool,
    progress: &(dyn Fn() + Sync),
) -> Result<SlicedSummary> {
    let ann_path = raw.join(crate::foot3d::ANNOTATIONS);
    let text = std::fs::read_to_string(&ann_path)
        .map_err(|e| Error::io(e).with_path(&ann_path).with_fix("give the folder find-synth wrote"))?;
    let mut doc: Value = serde_json::from_str(&text).map_err(|e| {
        Error::parse(format!("not JSON: {e}"))
            .with_path(&ann_path)
            .with_fix("give the annotations.json find-synth wrote")
    })?;
    let labels: Vec<String> = doc["keypoint_labels"]
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_str().map(String::from)).collect())
        .unwrap_or_else(|| KEYPOINT_LABELS.iter().map(|s| s.to_string()).collect());
    let entries = doc["data"].as_array().cloned().ok_or_else(|| {
        Error::parse("no \"data\" list")
            .with_path(&ann_path)
            .with_fix("give the annotations.json find-synth wrote")
    })?;
    // Every name is checked before anything is written: an entry whose names would reach
    // outside the dataset (or, written, outside the output folder) is refused, naming it.
    let mut files = Vec::with_capacity(entries.len());
    let mut seen = std::collections::BTreeMap::new();
    for (i, e) in entries.iter().enumerate() {
        let f = crate::foot3d::EntryFiles::read(e)
            .map_err(|err| err.at(format!("entry {i}")).with_path(&ann_path))?;
        if let Some(j) = seen.insert((f.foot.clone(), f.scan.clone()), i) {
            return Err(Error::invalid_data(format!(
                "scan {}-{} is listed twice (entries {j} and {i})",
                f.foot, f.scan
            ))
            .with_path(&ann_path));
        }
        files.push(f);
    }
    if files.is_empty() {
        return Err(Error::invalid_data("the dataset lists no scans (\"data\" is empty)")
            .with_path(&ann_path)
            .with_fix("give the annotations.json of a dataset with scans"));
    }
    let folder = crate::io::folder::FolderOutput::prepare(out, WRITER, overwrite, Some(legacy_layout))?;
    let tmp = folder.temp()?;
    // Measured from the heel: the lowest point of a plantarflexed or tiptoe scan is a toe,
    // and a cut above it would keep only the forefoot.
    let opts = crate::slice::SliceOptions {
        height: Some(height),
        from: crate::slice::HeightFrom::Heel,
        // Posed scans cut at one height keep less of a plantarflexed foot by design: the
        // area check below names them instead.
        check: false,
        ..crate::slice::SliceOptions::default()
    };
    let results: Vec<Result<(Value, usize, f64)>> = entries
        .par_iter()
        .zip(files.par_iter())
        .map(|(e, names)| {
            let src = names.obj_path(raw);
            let mesh = crate::io::read_mesh(&src)?;
            crate::units::check_metres(&mesh).map_err(|err| err.with_path(&src))?;
            let sliced = crate::slice::slice(&mesh, &opts).map_err(|err| err.with_path(&src))?;
            let folder = names.folder(&tmp);
            std::fs::create_dir_all(&folder).map_err(|err| Error::io(err).with_path(&folder))?;
            let dst = folder.join(&names.obj);
            crate::io::names::ensure_inside(&tmp, &dst)?;
            crate::io::obj::write_obj(&dst, &sliced.mesh)?;
            let mut entry = e.clone();
            // The MTL and PNG are written beside the OBJ under its stem's name.
            let textured = sliced.mesh.texture.is_some() && sliced.mesh.uvs.is_some();
            let stem = dst.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            for (key, ext) in [("MTL file", "mtl"), ("PNG file", "png")] {
                if textured {
                    entry[key] = json!(format!("{stem}.{ext}"));
                } else if let Some(o) = entry.as_object_mut() {
                    o.remove(key);
                }
            }
            let kp: Vec<Value> =
                labels.iter().map(|n| sliced.mesh.keypoints.get(n).map_or(Value::Null, |&v| json!(v))).collect();
            let dropped = kp.iter().filter(|v| v.is_null()).count();
            entry["keypoints"] = json!(kp);
            let m = sliced.matrix().to_cols_array_2d();
            let rows: Vec<Vec<f64>> = (0..4).map(|i| (0..4).map(|j| m[j][i]).collect()).collect();
            let caps = sliced.mesh.face_mask(crate::mesh::CAP_ATTRIBUTE).map_or(0, |c| c.iter().filter(|&&x| x).count());
            let area = sliced.mesh.area();
            entry["sliced"] = json!({ "height": height, "transform": rows, "cap_faces": caps, "faces": sliced.mesh.face_count(), "area_m2": area });
            progress();
            Ok((entry, dropped, area))
        })
        .collect();
    let mut new_entries = Vec::with_capacity(results.len());
    let mut dropped = 0;
    let mut areas = Vec::with_capacity(results.len());
    for r in results {
        match r {
            Ok((e, d, a)) => {
                new_entries.push(e);
                dropped += d;
                areas.push(a);
            }
            Err(err) => {
                let _ = std::fs::remove_dir_all(&tmp);
                return Err(err);
            }
        }
    }
    let n = new_entries.len();
    let mut sorted = areas.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let small: Vec<(String, f64, f64)> = files
        .iter()
        .zip(&areas)
        .filter(|(_, &a)| a < SMALL_SCAN_FRACTION * median)
        .map(|(f, &a)| (format!("{}-{}", f.foot, f.scan), a, median))
        .collect();
    doc["data"] = Value::Array(new_entries);
    doc["generator"]["sliced"] =
        json!({ "height": height, "from": "heel", "tool": "find::slice (find-slice --from heel)" });
    let path = tmp.join(crate::foot3d::ANNOTATIONS);
    let text = serde_json::to_string_pretty(&doc)
        .map_err(|e| Error::invalid_data(format!("cannot encode the annotations: {e}")))?;
    if let Err(e) = std::fs::write(&path, text + "\n") {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(Error::io(e).with_path(&path));
    }
    folder.commit(&tmp)?;
    Ok(SlicedSummary { dir: out.to_path_buf(), scans: n, dropped_keypoints: dropped, small })
}

/// Renders every scan of a dataset folder (raw or sliced) once with `find-render`'s
/// rasteriser and texture shading, from above the medial side, each framed on its own
/// bounding box, and tiles the views into one contact sheet PNG at `png`, each labelled
/// with its scan's name (`0001-A`).
pub fn contact_sheet(dir: &Path, png: &Path, size: u32) -> Result<usize> {
    use crate::render::png as rpng;
    let ann_path = dir.join(crate::foot3d::ANNOTATIONS);
    let text = std::fs::read_to_string(&ann_path).map_err(|e| Error::io(e).with_path(&ann_path))?;
    let doc: Value = serde_json::from_str(&text)
        .map_err(|e| Error::parse(format!("not JSON: {e}")).with_path(&ann_path))?;
    let entries = doc["data"].as_array().cloned().unwrap_or_default();
    // One labelled RGB view: (label, (width, height, pixels)).
    type View = (usize, usize, Vec<u8>);
    let views: Vec<Result<(String, View)>> = entries
        .par_iter()
        .enumerate()
        .map(|(i, e)| {
            let names = crate::foot3d::EntryFiles::read(e)
                .map_err(|err| err.at(format!("entry {i}")).with_path(&ann_path))?;
            let path = names.obj_path(dir);
            let mesh = crate::io::read_mesh(&path)?;
            // The scan's own frame: undo the rigid placement when the entry has one.
            let mut m = mesh.clone();
            if let (Some(t), None) = (e["synth"]["rigid_transform"].as_array(), e.get("sliced")) {
                let r: Vec<f64> = t
                    .iter()
                    .flat_map(|row| row.as_array().cloned().unwrap_or_default())
                    .filter_map(|v| v.as_f64())
                    .collect();
                if r.len() == 16 {
                    let mat = glam::DMat4::from_cols_array(&[
                        r[0], r[4], r[8], r[12], r[1], r[5], r[9], r[13], r[2], r[6], r[10], r[14], r[3],
                        r[7], r[11], r[15],
                    ])
                    .inverse();
                    for p in m.positions.iter_mut() {
                        *p = mat.transform_point3(p.as_dvec3()).as_vec3();
                    }
                }
            }
            let label = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            Ok((label, crate::render::preview(&m, size).map_err(|e| e.with_path(&path))?))
        })
        .collect();
    let (labels, views): (Vec<String>, Vec<View>) =
        views.into_iter().collect::<Result<Vec<_>>>()?.into_iter().unzip();
    let (w, h, px) = rpng::labelled_sheet(&views, &labels);
    rpng::write_png8(png, w, h, 3, &px)?;
    Ok(views.len())
}
