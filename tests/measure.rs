//! find-measure driven as a user runs it: synthetic feet against the ground truth
//! find-synth records, girths against trimesh sections, files written by trimesh, a right
//! foot, another resolution, the FIND template, and bad input.

use crate::util::{self, bin, json, run, run_ok, stderr, tempdir};
use find::Mesh;
use glam::Vec3;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// A find-synth dataset in the canonical frame: `subjects` feet, `scans` scans each (A is
/// the T-pose), and each scan's OBJ with its ground truth (`synth.shape_params`).
fn dataset(dir: &Path, subjects: usize, scans: usize, seed: u64) -> Vec<(PathBuf, Value)> {
    run_ok(bin("find-synth").arg("-o").arg(dir).args([
        "--subjects",
        &subjects.to_string(),
        "--scans-per-subject",
        &scans.to_string(),
        "--faces",
        "20000",
        "--placement",
        "canonical",
        "--seed",
        &seed.to_string(),
        "--quiet",
    ]));
    let ann: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("annotations.json")).unwrap()).unwrap();
    ann["data"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let (f, s) = (e["Foot ID"].as_str().unwrap(), e["Scan ID"].as_str().unwrap());
            (dir.join(f).join(s).join(e["OBJ file"].as_str().unwrap()), e.clone())
        })
        .collect()
}

/// find-measure --json over `paths` with `extra` flags: one report per path.
fn measure(paths: &[&Path], extra: &[&str]) -> Vec<Value> {
    let o = run_ok(bin("find-measure").args(paths).arg("--json").args(extra));
    String::from_utf8_lossy(&o.stdout).lines().map(util::json).collect()
}

fn mm(r: &Value, key: &str) -> f64 {
    r[key].as_f64().unwrap_or_else(|| panic!("{key} missing in {r}"))
}

/// The measurements that the ground truth has, as (report key, truth key).
const TRUTH: [(&str, &str); 6] = [
    ("foot_length_mm", "foot_length"),
    ("ball_breadth_mm", "ball_breadth"),
    ("heel_breadth_mm", "heel_breadth"),
    ("instep_height_mm", "instep_height"),
    ("arch_height_mm", "arch_height"),
    ("ankle_width_mm", "ankle_width"),
];

/// Signed errors (measured − truth, mm) of every report against its entry's truth.
fn errors(reports: &[Value], entries: &[&Value]) -> Vec<[f64; 6]> {
    reports
        .iter()
        .zip(entries)
        .map(|(r, e)| {
            let id = &e["synth"]["dimensions"];
            let mut out = [0.0; 6];
            for (k, (key, truth)) in TRUTH.iter().enumerate() {
                out[k] = mm(r, key) - id[*truth].as_f64().unwrap() * 1e3;
            }
            out
        })
        .collect()
}

fn summary(errs: &[[f64; 6]]) -> String {
    TRUTH
        .iter()
        .enumerate()
        .map(|(k, (name, _))| {
            let v: Vec<f64> = errs.iter().map(|e| e[k]).collect();
            let mae = v.iter().map(|x| x.abs()).sum::<f64>() / v.len() as f64;
            let bias = v.iter().sum::<f64>() / v.len() as f64;
            let max = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
            format!("{name}: MAE {mae:.2} bias {bias:+.2} max {max:.2}")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// T-pose synthetic feet measured through the binary against the dimensions find-synth
/// records for each foot's rest-posture surface (`synth.dimensions`, measured on the signed
/// distance field, independently of find::measure): mean absolute errors within the goals,
/// 1.5 mm for the length and 2 mm for breadths and heights. docs/find-measure.md gives the
/// 60-foot distribution across poses (`make measure-study`).
#[test]
fn synthetic_feet_measure_their_ground_truth() {
    let dir = tempdir();
    let data = dataset(dir.path(), 6, 1, 11);
    let paths: Vec<&Path> = data.iter().map(|(p, _)| p.as_path()).collect();
    let reports = measure(&paths, &[]);
    let entries: Vec<&Value> = data.iter().map(|(_, e)| e).collect();
    let errs = errors(&reports, &entries);
    let s = summary(&errs);
    eprintln!("{s}");
    let mae = |k: usize| errs.iter().map(|e| e[k].abs()).sum::<f64>() / errs.len() as f64;
    assert!(mae(0) < 1.5, "foot length\n{s}");
    assert!(mae(1) < 2.0, "ball breadth\n{s}");
    assert!(mae(2) < 2.0, "heel breadth\n{s}");
    assert!(mae(3) < 2.0, "instep height\n{s}");
    assert!(mae(4) < 2.0, "arch height\n{s}");
    assert!(mae(5) < 2.0, "ankle width\n{s}");
    let mut agree = 0;
    for (r, e) in reports.iter().zip(&entries) {
        assert_eq!(r["side"], "left");
        let truth = e["synth"]["shape_params"]["toe_type"].as_str().unwrap().to_lowercase();
        eprintln!("toe shape {} (truth {truth})", r["toe_shape"]);
        agree += usize::from(r["toe_shape"] == truth.as_str());
    }
    // 60 of 60 T-pose feet agree in the study; one miss is allowed here.
    assert!(agree + 1 >= reports.len(), "toe shape agrees on {agree} of {}", reports.len());
}

/// The ball and instep girths equal the convex hull of trimesh's section of the same mesh
/// by the planes find-measure reports, within 1 %.
#[test]
fn girths_match_trimesh_sections() {
    let Some(py) = util::python() else { return };
    let dir = tempdir();
    let data = dataset(dir.path(), 2, 1, 5);
    for (path, _) in &data {
        let o = run_ok(bin("find-measure").arg(path).arg("--json"));
        let report = dir.path().join("report.json");
        std::fs::write(&report, &o.stdout).unwrap();
        let r = util::json(&String::from_utf8_lossy(&o.stdout));
        let reference = util::json(&util::run_python(&py, "measure_girth.py", &[path, &report]));
        for key in ["ball_girth", "instep_girth"] {
            let ours = mm(&r, &format!("{key}_mm"));
            let theirs = reference[key].as_f64().unwrap() * 1e3;
            eprintln!("{key}: {ours:.2} mm, trimesh + scipy {theirs:.2} mm");
            assert!((ours - theirs).abs() / theirs < 0.01, "{key}: {ours} vs {theirs}");
        }
    }
}

/// Files written by trimesh (binary STL, binary PLY, and a PLY in millimetres read with
/// --units mm) measure as the OBJ find-synth wrote; the millimetre file without --units is
/// refused with the fix.
#[test]
fn files_trimesh_wrote_measure_the_same() {
    let Some(py) = util::python() else { return };
    let dir = tempdir();
    let data = dataset(&dir.path().join("d"), 1, 1, 3);
    let obj = &data[0].0;
    let out = dir.path().join("t");
    util::run_python(&py, "measure_girth.py", &[&"export", obj, &out]);
    let base = &measure(&[obj], &[])[0];
    for (file, extra) in [("foot.stl", &[][..]), ("foot.ply", &[]), ("foot-mm.ply", &["--units", "mm"])] {
        let r = &measure(&[&out.join(file)], extra)[0];
        for (key, _) in TRUTH {
            let (a, b) = (mm(base, key), mm(r, key));
            // STL welds corners and drops nothing: the same surface, other samples.
            assert!((a - b).abs() < 0.3, "{file} {key}: {b} vs {a}");
        }
    }
    let o = run(bin("find-measure").arg(out.join("foot-mm.ply")));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("foot-mm.ply") && stderr(&o).contains("--units mm"), "{}", stderr(&o));
}

fn mirrored(m: &Mesh) -> Mesh {
    let mut r = Mesh::new(
        m.positions.iter().map(|p| Vec3::new(p.x, -p.y, p.z)).collect(),
        m.faces.iter().map(|&[a, b, c]| [a, c, b]).collect(),
    );
    r.keypoints = m.keypoints.clone();
    r
}

/// A right foot (the left one mirrored) is found to be right and measures the same; a foot
/// resampled to a quarter of its faces measures within the tolerances of the goals.
#[test]
fn a_right_foot_and_another_resolution_measure_the_same() {
    let dir = tempdir();
    let data = dataset(&dir.path().join("d"), 1, 1, 7);
    let obj = &data[0].0;
    let left = find::io::read_mesh(obj).unwrap();
    let right_path = dir.path().join("right.ply");
    find::io::write_mesh(&right_path, &mirrored(&left)).unwrap();
    // Without its UVs (whose seams would hold the decimation back), at a quarter of the faces.
    let bare = dir.path().join("bare.ply");
    find::io::write_mesh(&bare, &Mesh::new(left.positions.clone(), left.faces.clone())).unwrap();
    let low = dir.path().join("low.ply");
    run_ok(bin("find-template-resample").arg(&bare).arg("-o").arg(&low).args(["--faces", "5000"]));
    let r = measure(&[obj, &right_path, &low], &[]);
    assert_eq!((r[0]["side"].as_str(), r[1]["side"].as_str()), (Some("left"), Some("right")));
    for (key, _) in TRUTH {
        let (a, b, c) = (mm(&r[0], key), mm(&r[1], key), mm(&r[2], key));
        eprintln!("{key}: left {a:.2}, mirrored {b:.2}, 5,000 faces {c:.2}");
        assert!((a - b).abs() < 0.3, "mirrored {key}: {b} vs {a}");
        // The goals' tolerances: 1.5 mm for the length, 2 mm for breadths and heights.
        let tol = if key == "foot_length_mm" { 1.5 } else { 2.0 };
        assert!((a - c).abs() < tol, "5,000 faces {key}: {c} vs {a}");
    }
    // Told the wrong side, the arch is looked for on the lateral border: lower.
    let wrong = measure(&[&right_path], &["--side", "left"]);
    assert!(mm(&wrong[0], "arch_height_mm") < mm(&r[1], "arch_height_mm") - 3.0);
}

/// The ball girth is a property of the surface, not of its mesh: the same feet remeshed by
/// pymeshlab (isotropic remeshing to 2.5 mm edges, quadric decimation to 8,000 faces) measure
/// within 1.2 mm of their own ball girth and 0.6 mm of their ball breadth. The girth's plane
/// is drawn through the forefoot's medial and lateral extremes; read on vertices and
/// samples they had moved along nearly straight borders by millimetres from one mesh to the
/// next, and the girth with them (millimetres apart on such remeshings; measured now: within
/// 0.25 mm on these feet, and 1.1 mm on the sliced scans of `make real-scans-study`).
#[test]
fn a_remeshed_foot_measures_the_same_ball_girth() {
    let Some(py) = util::python() else { return };
    let dir = tempdir();
    let mut worst: f64 = 0.0;
    for (k, (obj, _)) in dataset(&dir.path().join("d"), 4, 1, 11).iter().enumerate() {
        let foot = find::io::read_mesh(obj).unwrap();
        let bare = dir.path().join(format!("bare-{k}.ply"));
        find::io::write_mesh(&bare, &Mesh::new(foot.positions.clone(), foot.faces.clone())).unwrap();
        let out = dir.path().join(format!("remeshed-{k}"));
        util::run_python(&py, "remesh.py", &[&bare, &out, &"2.5", &"8000"]);
        let (iso, dec) = (out.join("isotropic.ply"), out.join("decimated.ply"));
        // The side given: pymeshlab keeps no keypoints, and the side is not what is tried here.
        let r = measure(&[&bare, &iso, &dec], &["--side", "left"]);
        let (g, b) = (mm(&r[0], "ball_girth_mm"), mm(&r[0], "ball_breadth_mm"));
        for (what, m) in [("isotropic", &r[1]), ("decimated", &r[2])] {
            let (dg, db) = (mm(m, "ball_girth_mm") - g, mm(m, "ball_breadth_mm") - b);
            eprintln!("foot {k} {what}: ball girth {dg:+.2} mm, ball breadth {db:+.2} mm");
            assert!(
                dg.abs() < 1.2 && db.abs() < 0.6,
                "foot {k} {what}: girth {dg:+.2} mm, breadth {db:+.2} mm"
            );
            worst = worst.max(dg.abs());
        }
    }
    eprintln!("worst ball girth difference: {worst:.2} mm");
}

/// The FIND template (a real Foot3D scan) measures as the dimensions the project measured
/// it at for find-synth (docs/find-synth.md: 255.3 mm long, ball 0.352 L, heel 0.243 L,
/// instep 0.355 L, arch 0.083 L), with its keypoints deciding the side.
#[test]
fn the_find_template_measures_as_documented() {
    let Some(shared) = util::shared_data() else { return };
    let t = shared.join("find-template");
    let r =
        &measure(&[&t.join("template.obj")], &["--keypoints", t.join("keypoints.csv").to_str().unwrap()])[0];
    eprintln!("{}", serde_json::to_string_pretty(&r["notes"]).unwrap());
    let l = 255.3;
    for (key, want, tol) in [
        ("foot_length_mm", l, 3.0),
        ("ball_breadth_mm", 0.352 * l, 2.0),
        ("heel_breadth_mm", 0.243 * l, 2.0),
        ("instep_height_mm", 0.355 * l, 2.0),
        ("arch_height_mm", 0.083 * l, 2.0),
    ] {
        assert!((mm(r, key) - want).abs() < tol, "{key}: {} vs {want:.1}", mm(r, key));
    }
    assert_eq!(r["side"], "left");
    assert!(r["notes"].to_string().contains("keypoints"), "{}", r["notes"]);
    assert_eq!(r["toe_shape"], "egyptian");
}

/// Another frame, upside down or reversed: placed by its geometry, the foot measures as it
/// does as it was written (within 1 mm), and `--frame canonical` refuses it. Bad input: a
/// fragment without toes, a mesh in millimetres, a drawing for two inputs; in a batch the
/// good files are still measured, the bad one is named and the exit status is 1; nothing
/// is drawn when the measure fails.
#[test]
fn bad_input_is_refused_with_the_fix() {
    let dir = tempdir();
    let data = dataset(&dir.path().join("d"), 1, 1, 2);
    let obj = &data[0].0;
    let foot = find::io::read_mesh(obj).unwrap();
    let write = |name: &str, f: &dyn Fn(Vec3) -> Vec3, keep: &dyn Fn(Vec3) -> bool| {
        let mut m = Mesh::new(foot.positions.iter().map(|&p| f(p)).collect(), foot.faces.clone());
        m.faces.retain(|t| t.iter().all(|&i| keep(foot.positions[i as usize])));
        let p = dir.path().join(name);
        find::io::write_mesh(&p, &m).unwrap();
        p
    };
    let turned = write("turned.ply", &|p| Vec3::new(-p.y, p.x, p.z), &|_| true);
    let upside = write("upside.ply", &|p| Vec3::new(p.x, -p.y, -p.z), &|_| true);
    let reversed = write("reversed.ply", &|p| Vec3::new(-p.x, -p.y, p.z), &|_| true);
    let l = foot.positions.iter().map(|p| p.x).fold(f32::MIN, f32::max);
    let no_toes = write("no-toes.ply", &|p| p, &|p| p.x < 0.8 * l);
    let mm = write("mm.ply", &|p| p * 1000.0, &|_| true);
    // Turned, upside down or reversed, a foot is placed by its geometry and measures as it
    // does in the canonical frame; `--frame canonical` refuses it.
    let length = |p: &Path| -> f64 {
        let o = run(bin("find-measure").arg(p).arg("--csv"));
        assert!(o.status.success(), "{}: {}", p.display(), stderr(&o));
        let csv = String::from_utf8_lossy(&o.stdout).into_owned();
        csv.lines().nth(1).unwrap().split(',').nth(2).unwrap().parse().unwrap()
    };
    let canonical = length(obj);
    for p in [&turned, &upside, &reversed] {
        let l = length(p);
        assert!((l - canonical).abs() < 1.0, "{}: {l} mm vs {canonical} mm", p.display());
    }
    for (p, frame, want) in [
        (&turned, "canonical", "canonical frame"),
        (&upside, "canonical", "canonical frame"),
        (&reversed, "canonical", "canonical frame"),
        (&no_toes, "auto", "open at the toes"),
        (&mm, "auto", "--units mm"),
    ] {
        let png = dir.path().join("x.png");
        let o = run(bin("find-measure").arg(p).arg("--picture").arg(&png).args(["--frame", frame]));
        assert_eq!(o.status.code(), Some(1), "{}: {}", p.display(), stderr(&o));
        let e = stderr(&o);
        assert!(e.contains(&*p.file_name().unwrap().to_string_lossy()) && e.contains(want), "{want}: {e}");
        assert!(!png.exists());
    }
    // A batch: the good rows are written, the bad file named, exit 1.
    let o = run(bin("find-measure").arg(obj).arg(&no_toes).arg(obj).arg("--csv"));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let csv = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(csv.lines().next().unwrap().starts_with("file,side,foot_length_mm,"), "{csv}");
    assert!(stderr(&o).contains("no-toes.ply") && stderr(&o).contains("1 of 3"), "{}", stderr(&o));
    // Usage: a drawing of two meshes, a picture that is not a PNG.
    let o = run(bin("find-measure").arg(obj).arg(obj).arg("--landmarks-ply").arg(dir.path().join("l.ply")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = run(bin("find-measure").arg(obj).arg("--picture").arg(dir.path().join("l.jpg")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // A missing file.
    let o = run(bin("find-measure").arg(dir.path().join("missing.ply")));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("missing.ply"), "{}", stderr(&o));
}

/// The drawing: the mesh plus a marker per landmark and tubes along the girths and the
/// axis, coloured; the picture a PNG of three views; the table names every measurement.
#[test]
fn landmarks_are_drawn_and_pictured() {
    let dir = tempdir();
    let data = dataset(&dir.path().join("d"), 1, 1, 4);
    let obj = &data[0].0;
    let (ply, png) = (dir.path().join("l.ply"), dir.path().join("l.png"));
    let o = run_ok(bin("find-measure").arg(obj).arg("--landmarks-ply").arg(&ply).arg("--picture").arg(&png));
    let table = String::from_utf8_lossy(&o.stdout);
    for row in ["foot length", "ball girth", "instep girth", "arch height", "shoe size", "note: side: left"] {
        assert!(table.contains(row), "{row} in\n{table}");
    }
    let foot = find::io::read_mesh(obj).unwrap();
    let drawn = find::io::read_mesh(&ply).unwrap();
    assert!(drawn.vertex_count() > foot.vertex_count() + 6 * 10);
    let colors = drawn.colors.as_ref().expect("colours");
    assert!(colors.iter().any(|c| c.x > 0.8 && c.y < 0.2), "red markers");
    assert!(colors.iter().any(|c| c.z > 0.8 && c.x < 0.2), "blue loops");
    // The length ruler: beside the foot (outside its most lateral point), on the floor, as
    // long as the foot.
    let report =
        json(String::from_utf8_lossy(&run_ok(bin("find-measure").arg(obj).arg("--json")).stdout).trim());
    let v = |k: &str| glam::DVec3::from_array(serde_json::from_value(report["frame"][k].clone()).unwrap());
    let (origin, x, y) = (v("origin"), v("x"), v("y"));
    let lateral = if report["side"] == "right" { -y } else { y };
    let reach = foot.positions.iter().map(|p| (p.as_dvec3() - origin).dot(lateral)).fold(f64::MIN, f64::max);
    let ruler: Vec<glam::DVec3> = drawn
        .positions
        .iter()
        .zip(colors)
        .filter(|(_, c)| c.x > 0.9 && c.y > 0.6 && c.z < 0.2)
        .map(|(p, _)| p.as_dvec3() - origin)
        .collect();
    assert!(!ruler.is_empty(), "a yellow ruler");
    assert!(ruler.iter().all(|p| p.dot(lateral) > reach + 0.01), "the ruler lies outside the foot");
    let along = ruler.iter().map(|p| p.dot(x)).fold(f64::MIN, f64::max)
        - ruler.iter().map(|p| p.dot(x)).fold(f64::MAX, f64::min);
    let length = report["foot_length_mm"].as_f64().unwrap();
    assert!(
        (along * 1e3 - length).abs() < 2.5,
        "a ruler {:.1} mm long for a foot of {length:.1} mm",
        along * 1e3
    );
    // The picture: three 512-pixel views under a title, a legend and the numbers, each
    // view captioned (black text on the white band above and below the views).
    let img = image::open(&png).unwrap().into_rgb8();
    assert_eq!(img.width(), 3 * 512);
    assert!(img.height() > 512 + 60, "{}", img.height());
    let dark_rows = |y0: u32, y1: u32| {
        (y0..y1).filter(|&y| (0..img.width()).any(|x| img.get_pixel(x, y).0 == [0, 0, 0])).count()
    };
    assert!(dark_rows(0, 40) > 10, "a title");
    assert!(dark_rows(img.height() - 30, img.height()) > 5, "captions under the views");
}

/// A noisy scan is told (issue 43's item 12: σ 2–3 mm of noise added 20–36 mm to a ball
/// girth, silently). A dense foot (find-shapes, 200,000 faces, 1.4 mm edges) with Gaussian
/// noise of σ 1 and 2 mm along its normals measures with a warning on stderr and σ read
/// within 20 %; the clean foot and the real retail scans measure without one.
#[test]
fn a_noisy_scan_is_measured_with_a_warning_naming_its_noise() {
    let dir = tempdir();
    let clean = dir.path().join("clean.ply");
    run_ok(bin("find-shapes").args(["foot", "--faces", "200000", "-o"]).arg(&clean));
    let foot = find::io::read_mesh(&clean).unwrap();
    let normals = foot.compute_vertex_normals();
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(7);
    let mut inputs: Vec<(PathBuf, Option<f64>)> = vec![(clean.clone(), None)];
    for sigma in [1.0f64, 2.0] {
        let mut m = Mesh::new(foot.positions.clone(), foot.faces.clone());
        for (p, n) in m.positions.iter_mut().zip(&normals) {
            *p += *n * (sigma * 1e-3 * find::seed::normal(&mut rng)) as f32;
        }
        let path = dir.path().join(format!("noise-{sigma}.ply"));
        find::io::write_mesh(&path, &m).unwrap();
        inputs.push((path, Some(sigma)));
    }
    if let Some(data) = util::shared_data() {
        for f in ["left_foot.stl", "right_foot.stl"] {
            inputs.push((data.join("real-feet").join(f), None));
        }
    }
    for (path, sigma) in &inputs {
        let o = run(bin("find-measure").arg(path).arg("--json"));
        let err = stderr(&o);
        assert!(o.status.success(), "{}: {err}", path.display());
        let r = util::json(String::from_utf8_lossy(&o.stdout).trim());
        let read = mm(&r, "surface_noise_mm");
        match sigma {
            Some(s) => {
                assert!(err.contains("warning") && err.contains("rough"), "{}: {err}", path.display());
                assert!((read / s - 1.0).abs() < 0.2, "{}: σ {s} mm read as {read}", path.display());
                assert_eq!(r["warnings"].as_array().unwrap().len(), 1, "{r}");
            }
            None => {
                assert!(!err.contains("rough"), "{}: {err}", path.display());
                // The retail scans' 3.6 mm facets read 0.1 mm; the dense foot under 0.01.
                assert!(read < 0.2, "{}: a clean surface reads {read} mm", path.display());
                assert!(r["warnings"].as_array().unwrap().is_empty(), "{r}");
            }
        }
    }
}
