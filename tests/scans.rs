//! Real-scan conventions end to end: `find::foot` on every `find-synth --scanner` kind in
//! any orientation, and the chain a user runs through the binaries (`find-synth` →
//! `find-slice` → `find-measure`, `find-measure` on the raw scan, `find-fit scan` on a
//! sliced one) with the final numbers checked against the generator's truth; the two real
//! retail scans of `../shared/data/real-feet` against a measurement of their own sections
//! made with trimesh and shapely.

use crate::util::{self, bin, json, run, run_ok, stderr, tempdir, with_model};
use find::foot::{self, BodyKind, Sole, Top};
use find::synth::{self, Extras, Placement, Pose, ScanOptions, Scanner};
use glam::{DMat4, DVec3};
use rand::SeedableRng;
use std::path::Path;

const KINDS: [Scanner; 4] = [Scanner::Shin, Scanner::Standing, Scanner::StandingClosed, Scanner::FlatCut];

fn scan(kind: Scanner, seed: u64, extras: Extras) -> synth::Scan {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let id = synth::sample_identity(&mut rng);
    let tex = synth::texture::sample_texture(&mut rng);
    let o = ScanOptions {
        faces: 8000,
        texture_size: Some(64),
        cut_height: (0.10, 0.14),
        placement: Placement::Any,
        scanner: kind,
        extras,
        ..ScanOptions::default()
    };
    synth::scan(&id, &tex, &Pose::t_pose(), &o, seed).unwrap()
}

fn rigid(t: &[[f64; 4]; 4]) -> DMat4 {
    DMat4::from_cols_array_2d(t).transpose()
}

/// Every scanner convention, turned any way: one foot, the convention read as generated,
/// a left foot (and, mirrored, a right one), +Z within 35° of the floor's normal (the leg
/// cut's normal, which +Z follows when there is one, leans up to 28° from it), +X within
/// 35° of heel → toe, and the extent along +X between 85 % of the foot's length (+X lies
/// across the leg cut's normal, which leans up to 28° back from the sole) and 25 mm more
/// (a leg leaning back beyond the heel).
#[test]
fn every_scanner_convention_is_placed_in_any_orientation() {
    for kind in KINDS {
        for seed in [1u64, 2, 3] {
            let s = scan(kind, seed, Extras::default());
            let label = format!("{} seed {seed}", kind.name());
            let survey = foot::survey(&s.mesh).unwrap_or_else(|e| panic!("{label}: {e}"));
            assert_eq!(survey.feet.len(), 1, "{label}");
            let f = &survey.feet[0];
            let (top, sole) = match kind {
                Scanner::Shin => (vec![Top::Open], vec![Sole::Surface]),
                Scanner::Standing => (vec![Top::Open], vec![Sole::Open]),
                Scanner::StandingClosed => (vec![Top::Closed], vec![Sole::Open]),
                Scanner::FlatCut => (vec![Top::Flat], vec![Sole::Surface, Sole::Flat]),
            };
            assert!(top.contains(&f.top) && sole.contains(&f.sole), "{label}: read as {}", f.convention());
            assert!(!f.right, "{label}: read as a right foot (score {})", f.side_score);
            let t = rigid(&s.truth.rigid_transform);
            let to_input = f.frame.rotation.transpose();
            let angle = |a: DVec3, b: DVec3| a.angle_between(b).to_degrees();
            let (z, x) = (
                angle(to_input * DVec3::Z, t.transform_vector3(DVec3::Z)),
                angle(to_input * DVec3::X, t.transform_vector3(DVec3::X)),
            );
            assert!(z < 35.0 && x < 35.0, "{label}: +Z {z:.1}° and +X {x:.1}° off");
            let truth = s.truth.dimensions.as_ref().unwrap().foot_length;
            assert!(
                f.length > 0.85 * truth && f.length < truth + 0.025,
                "{label}: {:.1} vs {:.1} mm",
                f.length * 1e3,
                truth * 1e3
            );
            // Mirrored: a right foot.
            let mut m = s.mesh.clone();
            find::train::dataset::mirror_y(&mut m);
            let r = foot::survey(&m).unwrap();
            assert!(
                r.feet[0].right,
                "{label} mirrored: read as a left foot (score {})",
                r.feet[0].side_score
            );
        }
    }
}

/// What else a file holds: both feet in one file (the left one and its mirror image),
/// each with a floor fragment under it, every corner its own vertex: two feet, left and
/// right, and the floor sheets set aside.
#[test]
fn both_feet_a_floor_and_a_soup_are_told_apart() {
    let s = scan(Scanner::Standing, 4, Extras { floor_fragment: true, both_feet: true, soup: true });
    assert_eq!(s.mesh.vertex_count(), 3 * s.mesh.face_count(), "a soup");
    let survey = foot::survey(&s.mesh).unwrap();
    let sides: Vec<bool> = survey.feet.iter().map(|f| f.right).collect();
    assert_eq!(sides, vec![false, true]);
    assert_eq!(survey.others.iter().filter(|o| o.0 == BodyKind::Floor).count(), 2, "{:?}", survey.others);
    let e = foot::locate(&s.mesh, foot::FootChoice::Only).unwrap_err();
    assert!(e.to_string().contains("two feet") && e.to_string().contains("--foot"), "{e}");
    let (right, _) = foot::locate(&s.mesh, foot::FootChoice::Right).unwrap();
    assert!(right.right);
}

/// One scan of `kind` through `find-synth`, as a user makes one: the OBJ and its truth
/// (the annotation's `synth` object: `dimensions`, `rigid_transform`, …).
fn synth_scan(
    dir: &Path,
    kind: &str,
    seed: u64,
    extra: &[&str],
) -> Vec<(std::path::PathBuf, serde_json::Value)> {
    let out = dir.join(format!("{kind}-{seed}"));
    let o = run(bin("find-synth")
        .arg("-o")
        .arg(&out)
        .args([
            "--subjects",
            "2",
            "--scans-per-subject",
            "1",
            "--faces",
            "8000",
            "--texture-size",
            "64",
            "--cut-height",
            "0.10,0.14",
            "--placement",
            "any",
            "--scanner",
            kind,
            "--seed",
            &seed.to_string(),
            "-q",
        ])
        .args(extra));
    assert!(o.status.success(), "find-synth: {}", stderr(&o));
    let a = json(&std::fs::read_to_string(out.join("annotations.json")).unwrap());
    a["data"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let f = out
                .join(e["Foot ID"].as_str().unwrap())
                .join(e["Scan ID"].as_str().unwrap())
                .join(e["OBJ file"].as_str().unwrap());
            (f, e["synth"].clone())
        })
        .collect()
}

/// `path` (a find-synth OBJ) rewritten beside it without its keypoints, as `STEM.bare.obj`
/// (its material and texture kept): a scanner writes none, and with them the side is read
/// from the keypoints rather than the geometry.
fn without_keypoints(path: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(path).unwrap();
    let kept: String =
        text.lines().filter(|l| !l.starts_with("# find-keypoint")).map(|l| format!("{l}\n")).collect();
    assert!(kept.len() < text.len(), "{} carries no keypoints", path.display());
    let out = path.with_extension("bare.obj");
    std::fs::write(&out, kept).unwrap();
    out
}

fn measure_json(path: &Path, extra: &[&str]) -> Vec<serde_json::Value> {
    let o = run(bin("find-measure").arg(path).arg("--json").args(extra));
    assert!(o.status.success(), "find-measure {}: {}", path.display(), stderr(&o));
    String::from_utf8_lossy(&o.stdout).lines().map(json).collect()
}

/// The chain a user runs on scans of every convention, with no flag: `find-slice` reads
/// the convention (and says so), `find-measure` takes the sliced foot and the raw scan as
/// they are. Foot length within 6 mm and ball breadth within 4 mm of the generator's truth
/// (measured at 8,000 faces over these scans: length within 5.1 mm, breadth 3.0 mm; at
/// 20,000 faces within 4.7 and 2.9 mm, docs/find-measure.md); a left foot every time, read
/// from the geometry (the scans without their keypoints, as a scanner writes them: a
/// standing scan's sole closed by find-slice had been read as a right foot's).
#[test]
fn scans_of_every_convention_slice_and_measure_to_the_truth() {
    let dir = tempdir();
    let mut worst: (f64, f64) = (0.0, 0.0);
    for kind in ["shin", "standing", "standing-closed", "flat-cut"] {
        for (raw, synth) in synth_scan(dir.path(), kind, 7, &[]) {
            let raw = without_keypoints(&raw);
            let truth = &synth["dimensions"];
            let sliced = raw.with_extension("sliced.ply");
            let o = run(bin("find-slice").arg(&raw).arg("-o").arg(&sliced));
            assert!(o.status.success(), "find-slice {kind}: {}", stderr(&o));
            assert!(stderr(&o).contains("read as:"), "{kind}: {}", stderr(&o));
            for (what, path) in [("sliced", &sliced), ("raw", &raw)] {
                let r = &measure_json(path, &[])[0];
                let dl = r["foot_length_mm"].as_f64().unwrap() - truth["foot_length"].as_f64().unwrap() * 1e3;
                let db =
                    r["ball_breadth_mm"].as_f64().unwrap() - truth["ball_breadth"].as_f64().unwrap() * 1e3;
                assert_eq!(r["side"], "left", "{kind} {what}: {}", r["notes"]);
                assert!(
                    dl.abs() < 6.0 && db.abs() < 4.0,
                    "{kind} {what}: length {dl:+.1} mm, breadth {db:+.1} mm"
                );
                worst = (worst.0.max(dl.abs()), worst.1.max(db.abs()));
            }
        }
    }
    eprintln!("worst over 16 measurements: length {:.1} mm, ball breadth {:.1} mm", worst.0, worst.1);
}

/// A scan in millimetres measures the same with `--units mm` (within 2 mm: written as STL its
/// faces come in another order, so the surface samples the landmarks are found on differ;
/// measured 1.2 mm on the length, 0.1 mm on breadth and girth), and a file with both feet
/// and a floor fragment gives one row per foot, left then right, the same numbers as each
/// foot alone; `find-slice` refuses it naming `--foot`, and slices the one chosen.
#[test]
fn millimetres_and_both_feet_through_the_binaries() {
    let dir = tempdir();
    let (raw, _) = synth_scan(dir.path(), "standing", 8, &[]).remove(0);
    let mut m = find::io::read_mesh(&raw).unwrap();
    for p in &mut m.positions {
        *p *= 1000.0;
    }
    let mm = dir.path().join("scan-mm.stl");
    find::io::write_mesh(&mm, &m).unwrap();
    let a = &measure_json(&raw, &[])[0];
    let b = &measure_json(&mm, &["--units", "mm"])[0];
    for k in ["foot_length_mm", "ball_breadth_mm", "ball_girth_mm"] {
        let (x, y) = (a[k].as_f64().unwrap(), b[k].as_f64().unwrap());
        assert!((x - y).abs() < 2.0, "{k}: {x} m vs {y} mm\n{}\n{}", a["notes"], b["notes"]);
    }
    let (pair, _) = synth_scan(dir.path(), "flat-cut", 9, &["--both-feet", "--floor-fragment"]).remove(0);
    let rows = measure_json(&pair, &[]);
    let sides: Vec<&str> = rows.iter().map(|r| r["side"].as_str().unwrap()).collect();
    assert_eq!(sides, vec!["left", "right"]);
    let (l, r) = (rows[0]["foot_length_mm"].as_f64().unwrap(), rows[1]["foot_length_mm"].as_f64().unwrap());
    assert!((l - r).abs() < 1.0, "the mirror image measures {r} mm, the foot {l} mm");
    let out = dir.path().join("one.ply");
    let o = run(bin("find-slice").arg(&pair).arg("-o").arg(&out));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--foot"), "{}", stderr(&o));
    assert!(!out.exists());
    let o = run_ok(bin("find-slice").arg(&pair).arg("-o").arg(&out).args(["--foot", "right"]));
    assert!(stderr(&o).contains("a right foot") && stderr(&o).contains("left out"), "{}", stderr(&o));
}

/// The two real retail scans (closed, cut flat at 10 cm, standing, in the scanner's frame
/// with the foot along its Y): sliced and measured with no flag, read as a left and a right
/// foot 265–285 mm long; the foot length, ball breadth and ball girth `find-measure`
/// reports agree within 2 mm with trimesh's own section of the mesh in the reported frame
/// and plane (shapely's convex hull for the tape), tests/python/manual_measure.py.
#[test]
fn the_real_retail_scans_slice_and_measure_with_no_flag() {
    let Some(data) = util::shared_data() else { return };
    let py = util::python();
    let dir = tempdir();
    for (file, side) in [("left_foot.stl", "left"), ("right_foot.stl", "right")] {
        let scan = data.join("real-feet").join(file);
        let sliced = dir.path().join(format!("{side}.ply"));
        let o = run(bin("find-slice").arg(&scan).arg("-o").arg(&sliced));
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("cut flat") && stderr(&o).contains(&format!("a {side} foot")),
            "{}",
            stderr(&o)
        );
        let r = measure_json(&scan, &[]).remove(0);
        assert_eq!(r["side"], side, "{file}");
        let length = r["foot_length_mm"].as_f64().unwrap();
        assert!((265.0..285.0).contains(&length), "{file}: {length} mm");
        let s = measure_json(&sliced, &[]).remove(0);
        assert!((s["foot_length_mm"].as_f64().unwrap() - length).abs() < 1.0, "sliced {s} vs raw {length}");
        if let Some(py) = &py {
            let report = dir.path().join(format!("{side}.json"));
            std::fs::write(&report, r.to_string()).unwrap();
            let manual = json(&util::run_python(py, "manual_measure.py", &[&scan, &report]));
            for k in ["foot_length_mm", "ball_breadth_mm", "ball_girth_mm"] {
                let (ours, theirs) = (r[k].as_f64().unwrap(), manual[k].as_f64().unwrap());
                assert!((ours - theirs).abs() < 2.0, "{file} {k}: ours {ours:.1}, trimesh {theirs:.1}");
            }
        }
    }
}

/// `find-fit scan` on a scan sliced lower (8 cm) than the model's template (12 cm): the
/// fitted foot keeps the scan's instep height within 8 mm when compared only where the
/// scan has surface (the default; the issue saw the registration squash such fits to 0.61
/// of their height, instep heights 11–17 mm low; measured 6.7 mm), and the registration
/// keeps the template upright and heel → toe, with the default and with `--whole` (which
/// compares the caps too, and is let squash: 8.5 mm). Until the registration preferred the
/// starts within 45° of a scan placed by its geometry, a start turned over won here and
/// the fit came out upside down. The fit comes out in the scan's canonical frame as
/// `fit-canonical.ply`, which `find-measure` takes as it is.
#[test]
fn a_sliced_scan_is_fitted_without_squashing() {
    let dir = tempdir();
    let Some((model, template)) = util::demo_model(dir.path()) else { return };
    let (raw, _) = synth_scan(dir.path(), "flat-cut", 10, &[]).remove(0);
    let sliced = dir.path().join("sliced.ply");
    run_ok(bin("find-slice").arg(&raw).arg("-o").arg(&sliced).arg("-q"));
    let scan_instep = measure_json(&sliced, &[])[0]["instep_height_mm"].as_f64().unwrap();
    let mut error = Vec::new();
    for (name, extra) in [("partial", &[][..]), ("whole", &["--whole"][..])] {
        let out = dir.path().join(name);
        // What a fit killed by a signal left beside its output (its scratch folder, under a
        // process id no process has): swept by the next run to the same output.
        let stale = dir.path().join(format!(".{name}.4000000000-0.tmpdir"));
        std::fs::create_dir_all(stale.join("checkpoints")).unwrap();
        std::fs::write(stale.join("checkpoints/state.json"), "{}").unwrap();
        let o = run(bin("find-fit")
            .args(["scan", "--model"])
            .arg(&model)
            .arg("--template")
            .arg(&template)
            .arg("--scan")
            .arg(&sliced)
            .arg("-o")
            .arg(&out)
            .arg("-q")
            .args(extra));
        assert!(o.status.success(), "find-fit {name}: {}", stderr(&o));
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|f| f.starts_with(&format!(".{name}.")))
            .collect();
        assert!(left.is_empty(), "{name}: temporaries left beside the output: {left:?}");
        for f in ["fit.ply", "fit-canonical.ply", "frame.npy", "report.json"] {
            assert!(out.join(f).exists(), "{name}: no {f}");
        }
        let fit = measure_json(&out.join("fit-canonical.ply"), &["--frame", "canonical"]);
        error.push((fit[0]["instep_height_mm"].as_f64().unwrap() - scan_instep).abs());
        // The scan stood upright and heel → toe: the registration keeps the template so
        // (a start turned over used to win on cut scans, every such fit upside down).
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
        let p: Vec<f64> = report["registration"]["params"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let r = glam::DMat3::from_rotation_x(p[3])
            * glam::DMat3::from_rotation_y(p[4])
            * glam::DMat3::from_rotation_z(p[5]);
        let turn = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
        eprintln!("{name}: the registration turns the template {turn:.1}°");
        assert!(turn <= 45.0, "{name}: the registration turned the template {turn:.1}° (over?)");
    }
    eprintln!("instep height off the scan's: partial {:.1} mm, whole {:.1} mm", error[0], error[1]);
    assert!(error[0] < 8.0, "partial: the instep height {:.1} mm off the scan's", error[0]);
}

/// Phone photogrammetry in unknown units: a find-synth scan scaled by 3.7 (turned and moved
/// off the origin by the scaling) is measured and sliced with `--foot-length`, the length
/// the foot is known to have: the measurements come back at the foot's own in metres
/// (length within 0.1 mm, ball breadth and girth within 0.5 mm), and the sliced foot is the
/// length given within 1 mm. A millimetre scan read with `--units cm` (a 2.7 m foot) is
/// refused naming `--units mm`, writing nothing; `--foot-length` with `--units` is a usage
/// error.
#[test]
fn a_scan_in_unknown_units_is_scaled_to_a_known_foot_length() {
    let dir = tempdir();
    let (raw, _) = synth_scan(dir.path(), "flat-cut", 12, &[]).remove(0);
    let truth = measure_json(&raw, &[]).remove(0);
    let mut mesh = find::io::read_mesh(&raw).unwrap();
    let unknown = dir.path().join("photogrammetry.ply");
    mesh.positions.iter_mut().for_each(|p| *p = *p * 3.7 + glam::Vec3::new(0.4, -0.2, 0.1));
    find::io::write_mesh(&unknown, &mesh).unwrap();
    let length = truth["foot_length_mm"].as_f64().unwrap();
    let given = format!("{length:.3}");
    let got = measure_json(&unknown, &["--foot-length", &given]).remove(0);
    for (k, tol) in [("foot_length_mm", 0.1), ("ball_breadth_mm", 0.5), ("ball_girth_mm", 0.5)] {
        let (a, b) = (got[k].as_f64().unwrap(), truth[k].as_f64().unwrap());
        assert!((a - b).abs() < tol, "{k}: {a:.2} scaled, {b:.2} in metres");
    }
    let sliced = dir.path().join("sliced.ply");
    let o = run_ok(bin("find-slice").arg(&unknown).arg("--foot-length").arg(&given).arg("-o").arg(&sliced));
    assert!(stderr(&o).contains("scaled ×"), "{}", stderr(&o));
    let s = measure_json(&sliced, &[]).remove(0)["foot_length_mm"].as_f64().unwrap();
    assert!((s - length).abs() < 1.0, "sliced {s:.1} mm, given {length:.1}");
    // Millimetres read as centimetres.
    let mm = dir.path().join("mm.ply");
    let mut m = find::io::read_mesh(&raw).unwrap();
    m.positions.iter_mut().for_each(|p| *p *= 1000.0);
    find::io::write_mesh(&mm, &m).unwrap();
    let out = dir.path().join("cm-sliced.ply");
    let o = run(bin("find-slice").arg(&mm).args(["--units", "cm", "-o"]).arg(&out));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("not in cm") && stderr(&o).contains("--units mm"), "{}", stderr(&o));
    assert!(!out.exists());
    let o = run(bin("find-measure").arg(&unknown).args(["--units", "mm", "--foot-length", "265"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// `find-info` on a triangle soup (every corner its own vertex, as trimesh writes a
/// textured scan) describes the surface, as trimesh does when it merges vertices on
/// loading: the same components, open boundaries and watertightness as the same scan
/// written indexed, and how many vertices it joined.
#[test]
fn find_info_describes_a_soup_as_its_surface() {
    let dir = tempdir();
    let info = |p: &Path| {
        let o = run_ok(bin("find-info").arg(p).arg("--json"));
        json(String::from_utf8_lossy(&o.stdout).lines().next().unwrap())
    };
    for kind in ["shin", "flat-cut"] {
        let (a, b) = (dir.path().join("indexed"), dir.path().join("soup"));
        let (indexed, _) = synth_scan(&a, kind, 4, &[]).remove(0);
        let (soup, _) = synth_scan(&b, kind, 4, &["--soup"]).remove(0);
        let (i, s) = (info(&indexed), info(&soup));
        for k in ["components", "boundary_loops", "watertight", "faces"] {
            assert_eq!(i[k], s[k], "{kind} {k}: indexed {i}, soup {s}");
        }
        assert_eq!(s["components"], 1, "{kind}: {s}");
        let (vi, vs) = (i["vertices"].as_u64().unwrap(), s["vertices"].as_u64().unwrap());
        assert_eq!(s["coincident_vertices"].as_u64().unwrap(), vs - vi, "{kind}: {s} vs {i}");
    }
}

/// The README's scan → fit → measure chain on the real left retail scan, no flag: the fit
/// lies within 2.5 mm of the scanned surface (issue 37's goal; measured 1.63 mm), and the
/// fit measures the same in the scan's frame (`fit.ply`) as in the canonical one
/// (`fit-canonical.ply`), within 1 mm: one mesh, one set of numbers. Until the foot axis
/// took the second toe only when three or more tips are told apart, the fit's two tips
/// (the hallux and a fused lesser-toe blob) set an axis 7.7° off in one frame and not the
/// other, and its ball girth read 256.7 mm in one and 261.4 mm in the other.
#[test]
fn a_real_scan_fitted_measures_alike_in_both_frames() {
    let dir = tempdir();
    let Some((model, template)) = util::demo_model(dir.path()) else { return };
    let scan = util::shared_data().unwrap().join("real-feet").join("left_foot.stl");
    let (out, report) = fit_scan_defaults(dir.path(), &model, &template, &scan);
    let fitted = report["mean_surface_distance_mm"]["fitted"].as_f64().unwrap();
    assert!(fitted < 2.5, "the fit lies {fitted} mm from the scan");
    let a = measure_json(&out.join("fit.ply"), &[]).remove(0);
    let b = measure_json(&out.join("fit-canonical.ply"), &[]).remove(0);
    for k in ["foot_length_mm", "ball_breadth_mm", "ball_girth_mm", "instep_girth_mm"] {
        let (x, y) = (a[k].as_f64().unwrap(), b[k].as_f64().unwrap());
        assert!((x - y).abs() < 1.0, "{k}: {x} in the scan's frame, {y} in the canonical one");
    }
}

/// `find-fit scan` with no flag into `dir/fit`: the folder and its report.json.
/// `find-fit scan` of `scan` into `out`, short (20 steps, the model's foot alone): enough to
/// read how the scan was taken; its report.
fn quick_fit(model: &Path, template: &Path, scan: &Path, out: &Path) -> serde_json::Value {
    run_ok(
        with_model("find-fit", "scan", model, template)
            .arg("--scan")
            .arg(scan)
            .args(["--steps", "20", "--register-steps", "40", "--refine", "0", "-q", "-o"])
            .arg(out),
    );
    json(&std::fs::read_to_string(out.join("report.json")).unwrap())
}

fn fit_scan_defaults(
    dir: &Path,
    model: &Path,
    template: &Path,
    scan: &Path,
) -> (std::path::PathBuf, serde_json::Value) {
    let out = dir.join("fit");
    run_ok(
        with_model("find-fit", "scan", model, template).arg("--scan").arg(scan).args(["-q", "-o"]).arg(&out),
    );
    let report = json(&std::fs::read_to_string(out.join("report.json")).unwrap());
    (out, report)
}

/// What a shoe fitter runs on a real retail scan (the right foot: mirrored for the left-foot
/// network and back), with no flag: `find-fit scan` with the full FIND template (44,395
/// vertices; the codes fitted at 2,000 faces), then `find-measure` on `fit-canonical.ply`.
/// The fit's length, ball breadth and ball and instep girths lie within 3 mm of the scan's
/// own (measured 2026-12-24: within 0.3 mm; the model's foot alone, `model-canonical.ply`,
/// is 5.5 mm long and 7.6 mm short in ball girth, and the test checks the detail stage is
/// what closes that gap); the fit keeps the template's 44,395 vertices.
#[test]
fn a_real_scan_fitted_at_the_full_template_measures_as_the_scan() {
    let dir = tempdir();
    let Some((model, _)) = util::demo_model(dir.path()) else { return };
    let data = util::shared_data().unwrap();
    let template = data.join("find-template").join("template.obj");
    let scan = data.join("real-feet").join("right_foot.stl");
    let (out, report) = fit_scan_defaults(dir.path(), &model, &template, &scan);
    assert_eq!(report["fitted_faces"].as_u64(), Some(2000), "{report}");
    assert!(report["right"].as_bool().unwrap(), "the right foot was read as a left one");
    let truth = measure_json(&scan, &[]).remove(0);
    let fit = measure_json(&out.join("fit-canonical.ply"), &[]).remove(0);
    let alone = measure_json(&out.join("model-canonical.ply"), &[]).remove(0);
    let info = run_ok(bin("find-info").arg(out.join("fit.ply")).arg("--json"));
    assert_eq!(
        json(String::from_utf8_lossy(&info.stdout).lines().next().unwrap())["vertices"].as_u64(),
        Some(44395)
    );
    let mut model_off = 0f64;
    for k in ["foot_length_mm", "ball_breadth_mm", "ball_girth_mm", "instep_girth_mm"] {
        let (t, f, m) = (truth[k].as_f64().unwrap(), fit[k].as_f64().unwrap(), alone[k].as_f64().unwrap());
        assert!(
            (f - t).abs() < 3.0,
            "{k}: the fit measures {f:.1}, the scan {t:.1} (the model alone {m:.1})"
        );
        model_off = model_off.max((m - t).abs());
    }
    assert!(
        model_off > 3.0,
        "the model's own foot is within 3 mm on every measure: the detail stage is not tested"
    );
}

/// Fits of shin scans (a foot held in the air, pointed some 15° down) come out closed and
/// pointed, with nothing for the geometry to place them by but a support plane, and the
/// line of a pointed foot's instep and shin is one: `find-measure` read one of these fits
/// as a right foot 11 mm too long, and three of the four model feet as right feet (the
/// real-scans study, 2026-12-24). Measured with no flag, every `fit-canonical.ply` and
/// `model-canonical.ply` must give what `--frame canonical` gives (they are in that frame
/// by construction), and read as left feet. find-synth's shin scans of the study (seed 21,
/// 20,000 faces, any placement), sliced, fitted with the full FIND template: subjects 1 and
/// 2 (subject 2's fit rests on such a line; since find-slice turns a shin scan heel → toe
/// by its foot rather than by its leg, subject 3's fits no longer do).
#[test]
fn fits_of_pointed_feet_measure_in_the_frame_they_were_written_in() {
    let dir = tempdir();
    let d = dir.path();
    let Some((model, _)) = util::demo_model(d) else { return };
    let template = util::shared_data().unwrap().join("find-template").join("template.obj");
    let ds = d.join("shin");
    run_ok(bin("find-synth").arg("-o").arg(&ds).args([
        "--subjects",
        "4",
        "--scans-per-subject",
        "1",
        "--faces",
        "20000",
        "--scanner",
        "shin",
        "--placement",
        "any",
        "--seed",
        "21",
        "-q",
    ]));
    let mut said = 0;
    for subject in ["0001", "0002"] {
        let scan = ds.join(subject).join("A").join(format!("{subject}-A.obj"));
        let sliced = d.join(format!("{subject}.sliced.ply"));
        run_ok(bin("find-slice").arg(&scan).arg("-o").arg(&sliced).arg("-q"));
        let here = d.join(subject);
        std::fs::create_dir_all(&here).unwrap();
        let (out, _) = fit_scan_defaults(&here, &model, &template, &sliced);
        for mesh in ["fit-canonical.ply", "model-canonical.ply"] {
            let path = out.join(mesh);
            let auto = measure_json(&path, &[]).remove(0);
            let canonical = measure_json(&path, &["--frame", "canonical"]).remove(0);
            assert_eq!(auto["side"], "left", "{subject} {mesh}: {:?}", auto["notes"]);
            // Said, not silent, where the support plane disagreed.
            said += auto["notes"]
                .as_array()
                .unwrap()
                .iter()
                .any(|n| n.as_str().unwrap().starts_with("measured as it stands"))
                as usize;
            for k in ["foot_length_mm", "ball_breadth_mm", "ball_girth_mm"] {
                let (a, c) = (auto[k].as_f64().unwrap(), canonical[k].as_f64().unwrap());
                assert!(
                    (a - c).abs() < 0.5,
                    "{subject} {mesh} {k}: {a:.1} with no flag, {c:.1} in its frame"
                );
            }
        }
    }
    assert!(said > 0, "no mesh needed its frame kept: the case this test is for did not arise");
}

/// `find-fit scan --keypoints` with the FIND template's keypoints.csv: every fitted mesh
/// carries the template's 12 keypoints, and find-measure reads a right scan's fit as a right
/// foot from them rather than from the geometry. With no flag the keypoints.csv beside the
/// template (FIND's layout) is taken, with a note; a template alone in its folder gives the
/// same fit, byte for byte in its codes, with no keypoints (the decimation the codes are
/// fitted on had kept the keypoints' vertices, and their fits differed). A keypoints file of another template (an
/// index past the template's vertices) is refused before the fit, naming the file, with
/// nothing written.
#[test]
fn a_fit_carries_the_template_keypoints_and_measures_its_side_by_them() {
    let dir = tempdir();
    let d = dir.path();
    let Some((model, _)) = util::demo_model(d) else { return };
    let data = util::shared_data().unwrap();
    let template = data.join("find-template").join("template.obj");
    let keypoints = data.join("find-template").join("keypoints.csv");
    let scan = data.join("real-feet").join("right_foot.stl");
    let fit = |keypoints: &Path, out: &Path| {
        let mut c = with_model("find-fit", "scan", &model, &template);
        c.arg("--scan").arg(&scan).arg("--keypoints").arg(keypoints).args(["-q", "-o"]).arg(out);
        run(&mut c)
    };
    let out = d.join("fit");
    let o = fit(&keypoints, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    for mesh in ["fit.ply", "fit-canonical.ply", "model-canonical.ply"] {
        let m = find::io::read_mesh(&out.join(mesh)).unwrap();
        assert_eq!(m.keypoints.len(), 12, "{mesh}");
        let r = measure_json(&out.join(mesh), &[]).remove(0);
        assert_eq!(r["side"], "right", "{mesh}");
        let notes = r["notes"].as_array().unwrap();
        assert!(
            notes.iter().any(|n| n.as_str().unwrap().contains("from the keypoints")),
            "{mesh}: {notes:?}"
        );
    }
    // With no flag, FIND's layout: the keypoints.csv beside the template is taken, said so.
    let beside = d.join("beside");
    let mut c = with_model("find-fit", "scan", &model, &template);
    let o = run_ok(c.arg("--scan").arg(&scan).arg("-o").arg(&beside));
    assert!(
        stderr(&o).contains("keypoints: row FIND of") && stderr(&o).contains("beside the template"),
        "{}",
        stderr(&o)
    );
    let m = find::io::read_mesh(&beside.join("fit-canonical.ply")).unwrap();
    assert_eq!(m.keypoints.len(), 12);
    // A template alone in its folder: no keypoints, and the same fit (they are labels, not
    // shape: the codes byte for byte, the fitted vertices alike).
    let alone = d.join("alone");
    std::fs::create_dir_all(&alone).unwrap();
    std::fs::copy(&template, alone.join("template.obj")).unwrap();
    let plain = d.join("plain");
    run_ok(
        with_model("find-fit", "scan", &model, alone.join("template.obj"))
            .arg("--scan")
            .arg(&scan)
            .args(["-q", "-o"])
            .arg(&plain),
    );
    let p = find::io::read_mesh(&plain.join("fit-canonical.ply")).unwrap();
    assert!(p.keypoints.is_empty());
    assert_eq!(p.positions, m.positions, "the keypoints changed the fit");
    for codes in ["shape.npy", "pose.npy", "registration.npy"] {
        let (a, b) = (std::fs::read(out.join(codes)).unwrap(), std::fs::read(plain.join(codes)).unwrap());
        assert!(a == b, "{codes}: the keypoints changed the fit");
    }
    let wrong = d.join("wrong.csv");
    std::fs::write(&wrong, "Model,heel,toe\nFIND,3,99999\n").unwrap();
    let bad = d.join("bad");
    let o = fit(&wrong, &bad);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("wrong.csv") && e.contains("99999"), "{e}");
    assert!(!bad.join("fit.ply").exists());
}

/// A retail (flat-cut) scan placed anywhere, sliced at find-slice's default 8 cm and fitted
/// with the full FIND template: the cap find-slice marked is the leg cut, however low (that
/// seed's sliced foot has no toes hanging below its cut and a pressed sole too short to
/// read, and find-fit had refused it as "not a foot": 3 of 25 flat-cut scans of a batch).
/// The fit measures within 3 mm of the truth on length and 2 mm on ball breadth.
#[test]
fn a_flat_cut_scan_sliced_low_is_placed_by_its_marked_cap() {
    let dir = tempdir();
    let Some((model, _)) = util::demo_model(dir.path()) else { return };
    let template =
        util::shared_data().expect("the demo model needs the shared data").join("find-template/template.obj");
    let raw = dir.path().join("raw");
    run_ok(bin("find-synth").arg("-o").arg(&raw).args([
        "--subjects",
        "1",
        "--scans-per-subject",
        "1",
        "--faces",
        "5000",
        "--scanner",
        "flat-cut",
        "--placement",
        "any",
        "--seed",
        "7",
        "-q",
    ]));
    let a = json(&std::fs::read_to_string(raw.join("annotations.json")).unwrap());
    let truth = &a["data"][0]["synth"]["dimensions"];
    let sliced = dir.path().join("sliced.ply");
    run_ok(bin("find-slice").arg(raw.join("0001/A/0001-A.obj")).arg("-o").arg(&sliced).arg("-q"));
    let (fit, _) = fit_scan_defaults(dir.path(), &model, &template, &sliced);
    let m = &measure_json(&fit.join("fit-canonical.ply"), &["--frame", "canonical"])[0];
    let (length, breadth) = (m["foot_length_mm"].as_f64().unwrap(), m["ball_breadth_mm"].as_f64().unwrap());
    let (tl, tb) =
        (truth["foot_length"].as_f64().unwrap() * 1e3, truth["ball_breadth"].as_f64().unwrap() * 1e3);
    eprintln!("fit: length {length:.1} mm (truth {tl:.1}), ball breadth {breadth:.1} mm (truth {tb:.1})");
    assert!((length - tl).abs() < 3.0, "length {length:.1} vs {tl:.1} mm");
    assert!((breadth - tb).abs() < 2.0, "ball breadth {breadth:.1} vs {tb:.1} mm");
    assert_eq!(m["side"], "left", "{m}");
}

/// How far (degrees, signed) +X of `rotation` (input → canonical) turns from the true heel →
/// toe `truth_x` (input coordinates), seen along the frame's +Z: the yaw, whatever the leg's
/// lean (which tilts +Z off the foot's own up and is not the heel → toe axis's error).
fn yaw_deg(x: DVec3, z: DVec3, truth_x: DVec3) -> f64 {
    let t = (truth_x - truth_x.dot(z) * z).normalize();
    x.cross(t).dot(z).atan2(x.dot(t)).to_degrees()
}

/// The geometry turns an open scan heel → toe by its foot, not by its leg: +X within 8° of
/// the generator's heel → toe, seen along +Z, and the convention read as generated, on
/// find-synth's shin, standing and standing-closed scans whose leg leans or whose sole has a
/// slit between the toes (seeds 14 and 15 lean, 21 and 29 have the slit). Measured over
/// seeds 1–30 of each convention at 8,000 faces: worst 4.9°; the frame from the leg cut's
/// centre to the centroid alone was up to 26° off on these, and took a 3 × 0.6 cm slit for
/// the leg cut, standing the foot on its head (165° and 179°).
#[test]
fn the_foot_frame_turns_heel_to_toe_by_the_foot_whatever_the_leg() {
    for (kind, seeds) in
        [(Scanner::Shin, [14u64, 15]), (Scanner::Standing, [14, 15]), (Scanner::StandingClosed, [21, 29])]
    {
        for seed in seeds {
            let s = scan(kind, seed, Extras::default());
            let label = format!("{} seed {seed}", kind.name());
            let f = &foot::survey(&s.mesh).unwrap_or_else(|e| panic!("{label}: {e}")).feet[0];
            let want = if kind == Scanner::StandingClosed { Top::Closed } else { Top::Open };
            assert_eq!(f.top, want, "{label}: read as {}", f.convention());
            let t = rigid(&s.truth.rigid_transform).transform_vector3(DVec3::X);
            let (x, z) = (f.frame.rotation.row(0), f.frame.rotation.row(2));
            let yaw = yaw_deg(x, z, t);
            assert!(yaw.abs() < 8.0, "{label}: +X {yaw:.1}° from heel → toe");
        }
    }
}

/// `find-slice` with no flag turns open scans heel → toe by the foot: the `--transform`
/// matrix's +X within 8° of the generator's heel → toe, seen along the leg, on shin, standing
/// and standing-closed scans (find-synth seeds 2 and 3, two scans each), and every one sliced.
/// Measured over seeds 1–6 (36 scans at 8,000 faces): worst 6.4°; the frame from the leg
/// cut's centre to the centroid alone was up to 12.4° off, 31° on 20,000-face scans, where
/// it sliced 180 × 160 mm "feet" and refused them, and it refused standing-closed seed 3's
/// second scan (a slit between the toes taken for the leg cut).
#[test]
fn find_slice_turns_open_scans_heel_to_toe_by_the_foot() {
    let dir = tempdir();
    let mut worst: f64 = 0.0;
    for kind in ["shin", "standing", "standing-closed"] {
        for seed in [2u64, 3] {
            for (i, (raw, synth)) in synth_scan(dir.path(), kind, seed, &[]).into_iter().enumerate() {
                let label = format!("{kind} seed {seed} scan {}", i + 1);
                let (sliced, t) = (dir.path().join("s.ply"), dir.path().join("t.npy"));
                let o = run(bin("find-slice").arg(&raw).arg("-o").arg(&sliced).arg("--transform").arg(&t));
                assert!(o.status.success(), "{label}: {}", stderr(&o));
                let m = find::io::npy::read_npy(&t).unwrap().to_f64_vec().unwrap();
                let row = |r: usize| DVec3::new(m[4 * r], m[4 * r + 1], m[4 * r + 2]);
                let rt = &synth["rigid_transform"];
                let col0 = |r: usize| rt[r][0].as_f64().unwrap();
                let yaw = yaw_deg(row(0), row(2), DVec3::new(col0(0), col0(1), col0(2)));
                assert!(yaw.abs() < 8.0, "{label}: +X {yaw:.1}° from heel → toe");
                worst = worst.max(yaw.abs());
            }
        }
    }
    eprintln!("worst +X turn over 12 scans: {worst:.1}°");
}

/// A closed retail scan cut flat low over the ankle (6.5 cm, under find-slice's default
/// 8 cm), as an STL (no `cap` mask), turned and moved anywhere: `find-slice` with no flag
/// reads it as cut flat at the leg and cuts it at its own cut, saying so; `--height 0.08`
/// asked for is refused naming the height the scan has; `find-measure` measures the sliced
/// foot and the raw scan alike (0.1 mm), and `find-fit scan` on the raw scan gives a foot
/// within 3 mm of the truth's length and 2 mm of its ball breadth (measured 0.6 and 0.4 mm
/// at 8,000 faces). The geometry had read such a scan as no foot at all ("no leg cut, no
/// sole": its toes do not hang far below so low a cut).
#[test]
fn a_closed_scan_cut_low_is_sliced_at_its_own_cut() {
    let dir = tempdir();
    let d = dir.path();
    let (raw, synth) = synth_scan(d, "flat-cut", 5, &[]).remove(1);
    let low = d.join("low.stl");
    run_ok(bin("find-slice").arg(&raw).arg("-o").arg(&low).args(["--height", "0.065", "-q"]));
    // Turned and moved as a scanner might write it.
    let mut m = find::io::read_mesh(&low).unwrap();
    let turn = DMat4::from_rotation_translation(
        glam::DQuat::from_euler(glam::EulerRot::XYZ, 0.7, -1.9, 2.4),
        DVec3::new(0.3, -0.2, 0.5),
    );
    for p in &mut m.positions {
        *p = turn.transform_point3(p.as_dvec3()).as_vec3();
    }
    let scan = d.join("retail.stl");
    find::io::write_mesh(&scan, &m).unwrap();
    let sliced = d.join("sliced.ply");
    let o = run_ok(bin("find-slice").arg(&scan).arg("-o").arg(&sliced));
    let said = stderr(&o);
    assert!(said.contains("read as: cut flat and closed at the leg"), "{said}");
    assert!(said.contains("cut at 6.5 cm instead"), "{said}");
    let o = run(bin("find-slice").arg(&scan).arg("-o").arg(d.join("no.ply")).args(["--height", "0.08"]));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("use a --height below 0.06"), "{}", stderr(&o));
    assert!(!d.join("no.ply").exists());
    let (a, b) = (&measure_json(&sliced, &[])[0], &measure_json(&scan, &[])[0]);
    for k in ["foot_length_mm", "ball_breadth_mm", "ball_girth_mm"] {
        let (x, y) = (a[k].as_f64().unwrap(), b[k].as_f64().unwrap());
        assert!((x - y).abs() < 0.1, "{k}: sliced {x:.1}, raw {y:.1} mm");
    }
    let Some((model, _)) = util::demo_model(d) else { return };
    let template = util::shared_data().unwrap().join("find-template").join("template.obj");
    let (fit, _) = fit_scan_defaults(d, &model, &template, &scan);
    let f = &measure_json(&fit.join("fit-canonical.ply"), &["--frame", "canonical"])[0];
    let truth = &synth["dimensions"];
    let dl = f["foot_length_mm"].as_f64().unwrap() - truth["foot_length"].as_f64().unwrap() * 1e3;
    let db = f["ball_breadth_mm"].as_f64().unwrap() - truth["ball_breadth"].as_f64().unwrap() * 1e3;
    eprintln!("fit: length {dl:+.1} mm, ball breadth {db:+.1} mm from the truth");
    assert!(dl.abs() < 3.0 && db.abs() < 2.0, "fit: length {dl:+.1} mm, ball breadth {db:+.1} mm");
}

/// `find-fit scan` takes the scan's side from the keypoints it carries, as find-measure
/// does, before its geometry (whose arch and hallux cues read one of the real-scans study's
/// rough standing scans as a right foot, and its fit came out a right foot): a find-synth
/// scan sliced, its big and little toe keypoints swapped, is fitted as a right foot, said so,
/// and its fit measures as one; the scan as sliced is fitted as the left foot it is.
#[test]
fn a_scan_fit_takes_the_side_from_the_scans_keypoints() {
    let dir = tempdir();
    let d = dir.path();
    let Some((model, template)) = util::demo_model(d) else { return };
    let (raw, _) = synth_scan(d, "standing", 3, &[]).remove(0);
    let sliced = d.join("sliced.ply");
    run_ok(bin("find-slice").arg(&raw).arg("-o").arg(&sliced).arg("-q"));
    let mut m = find::io::read_mesh(&sliced).unwrap();
    let (big, little) = (m.keypoints["big toe"], m.keypoints["little toe"]);
    m.keypoints.insert("big toe".into(), little);
    m.keypoints.insert("little toe".into(), big);
    let swapped = d.join("swapped.ply");
    find::io::write_mesh(&swapped, &m).unwrap();
    for (scan, side) in [(&swapped, "right"), (&sliced, "left")] {
        let out = d.join(format!("fit-{side}"));
        let notes = quick_fit(&model, &template, scan, &out)["notes"].to_string();
        assert!(notes.contains(&format!("a {side} foot from its keypoints")), "{notes}");
        let f = &measure_json(&out.join("fit.ply"), &["--frame", "canonical"])[0];
        assert_eq!(f["side"], side, "{:?}", f["notes"]);
    }
}

/// A standing scan as a scanner writes it (no keypoints), sliced by find-slice (its open sole
/// closed by `fill` faces), is fitted as the side it is: find-fit scan reads the side on the
/// surface the scanner saw. The closed sole had stood for the arch and the floor contact,
/// and read standing scans as right feet (of these two, find-fit had fitted the first as a
/// right foot, and find-measure had measured both as right feet). Mirrored, with its marks,
/// each is fitted and measured as a right foot. The fits mark their faces over the closed
/// sole as `fill` too, and measure as standing feet, as their scans do (they had been sized
/// as feet held in the air, 3.4 % longer).
#[test]
fn a_sliced_standing_scan_without_keypoints_is_fitted_as_its_side() {
    let dir = tempdir();
    let d = dir.path();
    let Some((model, template)) = util::demo_model(d) else { return };
    for (k, (raw, _)) in synth_scan(d, "standing", 7, &[]).into_iter().enumerate() {
        let raw = without_keypoints(&raw);
        let sliced = d.join(format!("sliced-{k}.ply"));
        run_ok(bin("find-slice").arg(&raw).arg("-o").arg(&sliced).arg("-q"));
        let left = find::io::read_mesh(&sliced).unwrap();
        assert!(left.keypoints.is_empty() && left.face_mask(find::mesh::FILL_ATTRIBUTE).is_some());
        let mut right = left.clone();
        find::mesh::mirror_y(&mut right);
        let mirrored = d.join(format!("mirrored-{k}.ply"));
        find::io::write_mesh(&mirrored, &right).unwrap();
        for (scan, side) in [(&sliced, "left"), (&mirrored, "right")] {
            let out = d.join(format!("fit-{k}-{side}"));
            let notes = quick_fit(&model, &template, scan, &out)["notes"].to_string();
            assert!(notes.contains(&format!("a {side} foot from the geometry")), "scan {k}: {notes}");
            let m = &measure_json(scan, &[])[0];
            assert_eq!(m["side"], side, "scan {k}, find-measure: {:?}", m["notes"]);
            // The fit carries what the scanner never saw as the scan does (`fill`), so it is
            // read as standing, as its scan is, and sized alike.
            let fit = find::io::read_mesh(&out.join("fit-canonical.ply")).unwrap();
            let over =
                fit.face_mask(find::mesh::FILL_ATTRIBUTE).map_or(0, |m| m.iter().filter(|&&f| f).count());
            assert!(over > 100, "scan {k} {side}: {over} fit faces over the scan's closed sole");
            let f = &measure_json(&out.join("fit-canonical.ply"), &[])[0];
            assert_eq!(f["side"], side, "scan {k}, the fit: {:?}", f["notes"]);
            for r in [m, f] {
                assert!(
                    r["notes"].to_string().contains("read as standing"),
                    "scan {k} {side}: {}",
                    r["notes"]
                );
            }
        }
    }
}

/// Shoe sizes are of the standing foot, and find-measure reads how the scan was loaded from
/// its geometry (`--loading auto`, the default): a foot standing on glass (its sole pressed
/// flat) or with its sole unseen (a standing scan's, open or closed by find-slice) is sized
/// as measured; a foot held in the air (a shin scan) is first scaled to its standing length
/// and breadth (×1.034, ×1.060). `--loading` given overrides the reading. Each Mondopoint is
/// checked against its own length and breadth.
#[test]
fn shoe_sizes_follow_how_the_scan_was_loaded() {
    let dir = tempdir();
    let mondopoint = |r: &serde_json::Value, (kl, kb): (f64, f64)| {
        let (l, b) =
            (r["foot_length_mm"].as_f64().unwrap() * kl, r["ball_breadth_mm"].as_f64().unwrap() * kb);
        format!("{:.0}/{:.0}", (l / 5.0).round() * 5.0, b.round())
    };
    let unloaded = (1.034, 1.060);
    for (kind, standing) in [("flat-cut", true), ("standing", true), ("shin", false)] {
        let (raw, _) = synth_scan(dir.path(), kind, 5, &[]).remove(0);
        let raw = without_keypoints(&raw);
        let mut paths = vec![raw.clone()];
        if kind == "standing" {
            let sliced = raw.with_extension("sliced.ply");
            run_ok(bin("find-slice").arg(&raw).arg("-o").arg(&sliced).arg("-q"));
            paths.push(sliced);
        }
        for path in &paths {
            let r = &measure_json(path, &[])[0];
            let notes = r["notes"].to_string();
            let want = if standing { (1.0, 1.0) } else { unloaded };
            assert_eq!(r["sizes"]["mondopoint"].as_str().unwrap(), mondopoint(r, want), "{kind}: {notes}");
            let read = if standing { "read as standing" } else { "read as unloaded" };
            assert!(notes.contains(read), "{kind} {}: {notes}", path.display());
            // Given, the loading is taken as it is.
            let given = if standing { "unloaded" } else { "standing" };
            let g = &measure_json(path, &["--loading", given])[0];
            let want = if standing { unloaded } else { (1.0, 1.0) };
            assert_eq!(
                g["sizes"]["mondopoint"].as_str().unwrap(),
                mondopoint(g, want),
                "{kind} --loading {given}"
            );
        }
    }
}
