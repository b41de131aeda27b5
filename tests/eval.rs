//! find-eval driven as a user runs it: against scipy and trimesh on the same samples,
//! analytic answers (concentric spheres, a mesh and itself, known keypoint offsets),
//! keypoints from a find-synth annotation file, a millimetre truth, pairs files, the
//! coloured error mesh, and bad input.

use crate::util::{self, bin, run, run_ok, stderr, tempdir};
use find::eval::{self, EvalOptions};
use find::Mesh;
use glam::Vec3;
use serde_json::Value;
use std::path::Path;

/// find-eval PRED TRUTH --json with `extra` flags: the one JSON object it prints.
fn eval_json(pred: &Path, truth: &Path, extra: &[&str]) -> Value {
    let o = run_ok(bin("find-eval").arg(pred).arg(truth).arg("--json").args(extra));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(text.lines().count(), 1, "{text}");
    util::json(&text)
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("no number '{key}' in {v}"))
}

fn sphere(r: f32, n: usize) -> Mesh {
    let mut m = find::shapes::cube_sphere(n);
    m.positions.iter_mut().for_each(|p| *p *= r);
    m
}

/// A foot and a smoothly deformed copy (a 4 mm bulge over the forefoot, a 2 mm shift).
fn foot_pair() -> (Mesh, Mesh) {
    let truth = find::shapes::foot(12);
    let mut pred = truth.clone();
    for p in &mut pred.positions {
        let w = (-((p.x - 0.15).powi(2) + p.y.powi(2)) / 0.03f32.powi(2)).exp();
        *p += Vec3::new(0.002, 0.0, 0.004 * w);
    }
    (pred, truth)
}

#[test]
fn matches_scipy_and_trimesh_on_the_same_samples() {
    let Some(py) = util::python() else { return };
    let dir = tempdir();
    let (pred, truth) = foot_pair();
    let (pp, tp) = (dir.path().join("pred.ply"), dir.path().join("truth.ply"));
    find::io::write_mesh(&pp, &pred).unwrap();
    find::io::write_mesh(&tp, &truth).unwrap();
    // The samples the tool draws (the same files read back, the same seed).
    let options = EvalOptions { samples: 2000, seed: 5, ..EvalOptions::default() };
    let (rp, rt) = (find::io::read_mesh(&pp).unwrap(), find::io::read_mesh(&tp).unwrap());
    let (a, b) = eval::sample_clouds(&rp, &rt, &options);
    util::write_mesh_npy(dir.path(), "pred", &rp);
    util::write_mesh_npy(dir.path(), "truth", &rt);
    for (name, pts) in [("pred_samples", &a), ("truth_samples", &b)] {
        let arr = find::io::NpyArray::from_vec3s(pts);
        find::io::npy::write_npy(&dir.path().join(format!("{name}.npy")), &arr).unwrap();
    }
    let want = util::json(&util::run_python(&py, "eval_reference.py", &[&dir.path()]));
    let got = eval_json(&pp, &tp, &["--samples", "2000", "--seed", "5", "--views", "4"]);
    // FIND's chamfer: the nearest-sample distances are recomputed in f64 from f32 points.
    let (g, w) = (f(&got, "chamfer_sq_mm2"), f(&want, "chamfer_sq_mm2"));
    assert!((g - w).abs() < 1e-6 * w, "chamfer_sq_mm2 {g} vs scipy {w}");
    // Point-to-surface: f32 closest points against trimesh's f64 ones (1e-4 mm is 0.1 µm).
    for side in ["pred_to_truth_mm", "truth_to_pred_mm"] {
        for stat in ["mean", "max", "rms"] {
            let (g, w) = (got[side][stat].as_f64().unwrap(), want[side][stat].as_f64().unwrap());
            assert!((g - w).abs() < 1e-4, "{side}.{stat}: {g} vs trimesh {w}");
        }
    }
    assert!((f(&got, "chamfer_mm") - f(&want, "chamfer_mm")).abs() < 1e-4);
    assert!((f(&got, "chamfer_rms_mm") - g.sqrt()).abs() < 1e-9);
    // The binary reports what the library computes on the same files.
    let lib = eval::evaluate(
        &eval::Subject::new(&rp).unwrap(),
        &eval::Subject::new(&rt).unwrap(),
        &EvalOptions { views: 4, ..options },
    )
    .unwrap();
    assert!((f(&got, "iou_soft") - lib.iou_soft.unwrap()).abs() < 1e-12);
    assert!((f(&got, "chamfer_mm") - lib.chamfer_mm).abs() < 1e-12);
}

#[test]
fn analytic_answers_through_the_tool() {
    let dir = tempdir();
    let (a, b) = (dir.path().join("a.ply"), dir.path().join("b.ply"));
    find::io::write_mesh(&a, &sphere(0.05, 48)).unwrap();
    find::io::write_mesh(&b, &sphere(0.06, 48)).unwrap();
    // Concentric spheres 10 mm apart (up to the 48-segment chord error, < 0.06 mm).
    let v = eval_json(&a, &b, &["--views", "3", "--view-size", "256"]);
    assert!((f(&v, "chamfer_mm") - 10.0).abs() < 0.1, "{v}");
    for side in ["pred_to_truth_mm", "truth_to_pred_mm"] {
        assert!((v[side]["max"].as_f64().unwrap() - 10.0).abs() < 0.15, "{v}");
    }
    let disc = |r: f64| (r / 0.3f64).asin().tan();
    let want = (disc(0.05) / disc(0.06)).powi(2);
    assert!((f(&v, "iou_hard") - want).abs() < 0.01, "{v} vs {want}");
    // A mesh against itself: 0 mm, hard IoU 1, the soft IoU below 1 by its soft edge only.
    let v = eval_json(&a, &a, &["--views", "5"]);
    assert!(f(&v, "chamfer_mm") < 1e-4 && f(&v, "iou_hard") == 1.0 && f(&v, "iou_soft") > 0.9, "{v}");
    assert_eq!(v["keypoint_mm"], Value::Null);
    // The human table names each metric with its unit.
    let o = run(bin("find-eval").arg(&a).arg(&b).args(["--views", "2"]));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", stderr(&o));
    for want in ["surface distance", "mm²", "keypoints", "IoU", "soft", "hard"] {
        assert!(text.contains(want), "{want}: {text}");
    }
}

/// One find-synth scan in the canonical frame: (dataset folder, the scan's OBJ).
fn synth_scan(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let data = dir.join("data");
    run_ok(
        bin("find-synth")
            .arg("-o")
            .arg(&data)
            .args(util::one_scan_synth_args(64))
            .args(["--placement", "canonical"]),
    );
    let obj = data.join("0001/A/0001-A.obj");
    assert!(obj.is_file());
    (data, obj)
}

#[test]
fn keypoints_from_annotations_positions_and_templates() {
    let dir = tempdir();
    let (data, obj) = synth_scan(dir.path());
    let scan = find::io::read_mesh(&obj).unwrap();
    assert_eq!(scan.keypoints.len(), 12, "find-synth's OBJ carries its keypoints");
    // Predicted keypoints 3 mm along x and 4 mm along z from the truth's: 5 mm each.
    let csv = dir.path().join("pred-kp.csv");
    let mut text = String::from("name,x,y,z\n");
    for (name, &i) in &scan.keypoints {
        let p = scan.positions[i as usize] + Vec3::new(0.003, 0.0, 0.004);
        text += &format!("{name},{},{},{}\n", p.x, p.y, p.z);
    }
    std::fs::write(&csv, text).unwrap();
    let ann = data.join("annotations.json");
    let flags = [
        "--keypoints-truth",
        ann.to_str().unwrap(),
        "--keypoints-pred",
        csv.to_str().unwrap(),
        "--views",
        "0",
    ];
    let v = eval_json(&obj, &obj, &flags);
    assert!((f(&v, "keypoint_mm") - 5.0).abs() < 1e-3, "{v}");
    assert_eq!(v["keypoints_mm"].as_object().unwrap().len(), 12);
    assert!(v.get("iou_soft").is_some_and(Value::is_null), "no views, no IoU: {v}");
    // The mesh's own keypoints (the OBJ comments) agree with the annotation file's.
    let own = eval_json(&obj, &obj, &["--keypoints-pred", csv.to_str().unwrap(), "--views", "0"]);
    assert_eq!(own["keypoints_mm"], v["keypoints_mm"]);
    // A chosen subset.
    let sub =
        eval_json(&obj, &obj, &["--keypoints-pred", csv.to_str().unwrap(), "--keypoints", "heel,big toe"]);
    assert_eq!(sub["keypoints_mm"].as_object().unwrap().len(), 2);
    // A template's keypoints CSV indexing the prediction's vertices.
    let kcsv = dir.path().join("keypoints.csv");
    std::fs::write(&kcsv, "model,heel\nFIND,3\n").unwrap();
    let t = eval_json(&obj, &obj, &["--template-keypoints", kcsv.to_str().unwrap(), "--keypoints", "heel"]);
    let want = (scan.positions[3] - scan.positions[scan.keypoints["heel"] as usize]).length() as f64 * 1e3;
    assert!((f(&t, "keypoint_mm") - want).abs() < 1e-3, "{t} vs {want}");
}

#[test]
fn a_millimetre_truth_reads_with_its_units() {
    let dir = tempdir();
    let (pred, truth) = foot_pair();
    let (pp, tp, tmm) = (dir.path().join("p.ply"), dir.path().join("t.ply"), dir.path().join("t-mm.stl"));
    find::io::write_mesh(&pp, &pred).unwrap();
    find::io::write_mesh(&tp, &truth).unwrap();
    let mut mm = truth.clone();
    mm.positions.iter_mut().for_each(|p| *p *= 1000.0);
    find::io::write_mesh(&tmm, &mm).unwrap();
    let m = eval_json(&pp, &tp, &["--views", "2"]);
    let mmv = eval_json(&pp, &tmm, &["--views", "2", "--units", "mm"]);
    // The STL drops nothing the metrics use; f32 millimetres scaled back differ in the last bits.
    assert!((f(&m, "chamfer_mm") - f(&mmv, "chamfer_mm")).abs() < 1e-3, "{m} vs {mmv}");
    assert!((f(&m, "iou_hard") - f(&mmv, "iou_hard")).abs() < 1e-3);
    // Without --units the millimetre mesh is refused with the flag that reads it.
    let o = run(bin("find-eval").arg(&pp).arg(&tmm));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("t-mm.stl") && stderr(&o).contains("--units mm"), "{}", stderr(&o));
    // Forced to read as metres, the sizes give it away.
    let o = run(bin("find-eval").arg(&tmm).arg(&pp).args(["--pred-units", "m"]));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("not in the same units") && stderr(&o).contains("t-mm.stl"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn pairs_files_give_one_line_per_pair_and_a_mean() {
    let dir = tempdir();
    let (pred, truth) = foot_pair();
    for (n, m) in [("p.ply", &pred), ("t.ply", &truth)] {
        find::io::write_mesh(&dir.path().join(n), m).unwrap();
    }
    let pairs = dir.path().join("pairs.csv");
    std::fs::write(&pairs, "name,pred,truth\nbulge,p.ply,t.ply\nsame,t.ply,t.ply\n").unwrap();
    let o = run_ok(bin("find-eval").arg("--pairs").arg(&pairs).args(["--json", "--views", "2"]));
    let lines: Vec<Value> = String::from_utf8_lossy(&o.stdout).lines().map(util::json).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!((lines[0]["name"].as_str(), lines[1]["name"].as_str()), (Some("bulge"), Some("same")));
    let one = eval_json(&dir.path().join("p.ply"), &dir.path().join("t.ply"), &["--views", "2"]);
    for key in ["chamfer_mm", "chamfer_sq_mm2", "iou_soft", "iou_hard"] {
        assert_eq!(lines[0][key], one[key], "{key}");
    }
    assert!(f(&lines[1], "chamfer_mm") < 1e-4);
    let o = run(bin("find-eval").arg("--pairs").arg(&pairs).args(["--views", "2"]));
    let table = String::from_utf8_lossy(&o.stdout);
    let mean = table.lines().find(|l| l.starts_with("mean")).unwrap_or_else(|| panic!("{table}"));
    let c: f64 = mean.split_whitespace().nth(1).unwrap().parse().unwrap();
    let want = 0.5 * (f(&lines[0], "chamfer_mm") + f(&lines[1], "chamfer_mm"));
    assert!((c - want).abs() < 1e-3, "{table}");
}

#[test]
fn the_error_mesh_colours_where_the_fit_is_wrong() {
    let dir = tempdir();
    let (pred, truth) = foot_pair();
    let (pp, tp, out) = (dir.path().join("p.ply"), dir.path().join("t.ply"), dir.path().join("errors.ply"));
    find::io::write_mesh(&pp, &pred).unwrap();
    find::io::write_mesh(&tp, &truth).unwrap();
    run_ok(bin("find-eval").arg(&pp).arg(&tp).arg("--errors-ply").arg(&out).args(["--views", "0"]));
    let e = find::io::read_mesh(&out).unwrap();
    assert_eq!((e.vertex_count(), e.face_count()), (pred.vertex_count(), pred.face_count()));
    let errs = eval::vertex_errors(&pred, &truth);
    let got = e.vertex_attributes["error_mm"].values.clone();
    let find::mesh::AttributeValues::F32(got) = got else { panic!("error_mm is not float") };
    for (g, w) in got.iter().zip(&errs) {
        assert!((*g as f64 - w * 1e3).abs() < 1e-3, "{g} vs {}", w * 1e3);
    }
    // The bulge (up to 4 mm) is brighter than the 2 mm shift elsewhere: viridis's green
    // channel rises with the error.
    let colours = e.colors.unwrap();
    let (hi, lo) = (
        (0..errs.len()).max_by(|&i, &j| errs[i].total_cmp(&errs[j])).unwrap(),
        (0..errs.len()).min_by(|&i, &j| errs[i].total_cmp(&errs[j])).unwrap(),
    );
    assert!(colours[hi].y > colours[lo].y + 0.1, "{} vs {}", colours[hi], colours[lo]);
    // --errors-png: the same colours seen from three sides (400 px each) under a header,
    // with a colour bar running from viridis's dark purple at 0 to its yellow at
    // --errors-max, and the mean error of the vertices written on it.
    let png = dir.path().join("errors.png");
    run_ok(bin("find-eval").arg(&pp).arg(&tp).arg("--errors-png").arg(&png).args(["--views", "0"]));
    let img = image::open(&png).unwrap().into_rgb8();
    assert_eq!(img.width(), 3 * 400);
    assert!(img.height() > 400 + 60);
    let has = |c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
    let (purple, yellow) = ([68, 1, 84], [253, 231, 37]);
    assert!(has(purple) >= 16 && has(yellow) >= 16, "the bar's two ends");
    // Over the views: the shaded colours of the errors, greener where the bulge is.
    let views_green = img.pixels().filter(|p| p.0[1] > 150 && p.0[2] < 120 && p.0[0] < 200).count();
    assert!(views_green > 100, "{views_green} green-to-yellow pixels: the bulge shows");
}

#[test]
fn bad_input_is_refused_naming_the_file() {
    let dir = tempdir();
    let (pred, truth) = foot_pair();
    let (pp, tp) = (dir.path().join("p.ply"), dir.path().join("t.ply"));
    find::io::write_mesh(&pp, &pred).unwrap();
    find::io::write_mesh(&tp, &truth).unwrap();
    let out = dir.path().join("errors.ply");
    let fail = |args: Vec<std::ffi::OsString>, code: i32, wants: &[&str]| {
        let o = run(bin("find-eval").args(&args).arg("--errors-ply").arg(&out));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {e}");
        assert!(e.starts_with("find-eval: ") && e.lines().count() == 1, "{args:?}: {e}");
        for w in wants {
            assert!(e.contains(w), "{args:?}: want '{w}' in {e}");
        }
        assert!(!out.exists(), "{args:?} left {}", out.display());
        assert!(o.stdout.is_empty(), "{args:?} printed data");
    };
    // Not in one frame.
    let mut far = truth.clone();
    far.positions.iter_mut().for_each(|p| p.y += 0.5);
    let fp = dir.path().join("far.ply");
    find::io::write_mesh(&fp, &far).unwrap();
    fail(vec![pp.clone().into(), fp.clone().into()], 1, &["far.ply", "not in one frame"]);
    // Keypoint indices past the prediction's vertices.
    let k = dir.path().join("keypoints.csv");
    std::fs::write(&k, "model,heel\nFIND,999999\n").unwrap();
    fail(
        vec![pp.clone().into(), tp.clone().into(), "--template-keypoints".into(), k.clone().into()],
        1,
        &["keypoints.csv", "'heel' is vertex 999999"],
    );
    // A face mask for another mesh.
    let mask = dir.path().join("cap.npy");
    find::io::npy::write_npy(&mask, &find::io::NpyArray::from_i64(vec![0, 10_000_000], &[2]).unwrap())
        .unwrap();
    fail(vec![pp.clone().into(), tp.clone().into(), "--mask-faces".into(), mask.into()], 1, &["cap.npy"]);
    // A missing truth; the truth from stdin; a pairs file naming a missing file.
    fail(vec![pp.clone().into(), dir.path().join("nope.obj").into()], 1, &["nope.obj"]);
    fail(vec![pp.clone().into(), "-".into()], 2, &["stdin"]);
    let pairs = dir.path().join("pairs.csv");
    std::fs::write(&pairs, "pred,truth\np.ply,t.ply\np.ply,gone.ply\n").unwrap();
    let o = run(bin("find-eval").arg("--pairs").arg(&pairs).arg("--json"));
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("pairs.csv") && e.contains("line 3") && e.contains("gone.ply"), "{e}");
    assert!(o.stdout.is_empty(), "nothing is measured before every file is found");
    // Usage: --errors-ply with pairs, a non-PLY error mesh, zero samples.
    let o = run(bin("find-eval").arg("--pairs").arg(&pairs).arg("--errors-ply").arg(&out));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = run(bin("find-eval").arg(&pp).arg(&tp).arg("--errors-ply").arg(dir.path().join("e.obj")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = run(bin("find-eval").arg(&pp).arg(&tp).args(["--samples", "0"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // The prediction from stdin works.
    run_ok(
        bin("find-eval")
            .arg("-")
            .arg(&tp)
            .args(["--format", "ply", "--json", "--views", "0"])
            .stdin(std::fs::File::open(&pp).unwrap()),
    );
}
