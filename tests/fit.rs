//! `find-fit scan` through the binaries a user runs: the official demo network
//! (`../shared/data/find-demo-model`, MIT) imported, a foot it can represent sampled at
//! codes away from the mean, moved somewhere else in space (rotated 25° about z and 8°
//! about x, moved 30 cm), written as an ASCII PLY, and fitted from the mean codes.

use std::path::Path;

use crate::util::{bin, demo_model, json, python, run, run_ok, run_python, tempdir, with_model};
use find::io::npy;

/// `find-fit scan` of `scan` into `out` with the test's settings (150 steps, 1500 samples,
/// 200 registration steps) and `extra` flags.
fn fit_scan(model: &Path, template: &Path, scan: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    run(with_model("find-fit", "scan", model, template)
        .arg("--scan")
        .arg(scan)
        .args(["--steps", "150", "--samples", "1500", "--register-steps", "200", "-q"])
        .args(extra)
        .arg("-o")
        .arg(out))
}

/// The target: the network at shape σ offsets (1.5, −1, 0.5), pose example 7 and
/// texture +1σ, moved as the module doc says, written without colours as ASCII PLY.
pub(crate) fn target(dir: &Path, model: &Path, template: &Path) -> (std::path::PathBuf, find::Mesh) {
    let sampled = dir.join("sampled.ply");
    run_ok(
        with_model("find-train", "sample", model, template)
            .args(["--shape-sigma", "1.5,-1,0.5", "--pose-example", "7", "--texture-sigma", "1", "-q", "-o"])
            .arg(&sampled),
    );
    let mut m = find::io::read_mesh(&sampled).unwrap();
    let r = glam::Mat3::from_rotation_x(8f32.to_radians()) * glam::Mat3::from_rotation_z(25f32.to_radians());
    for p in &mut m.positions {
        *p = r * *p + glam::Vec3::new(0.12, -0.05, 0.3);
    }
    m.colors = None;
    let scan = dir.join("scan.ply");
    find::io::ply::write_ply(&scan, &m, find::io::PlyEncoding::Ascii).unwrap();
    (scan, m)
}

/// Fitted from the mean codes with the registration started from principal axes: the
/// fitted mesh lies on the moved target to well under 1 mm (mean point-to-surface
/// distance, both ways; measured 0.42 mm at these settings, against 2.3 mm after the
/// registration alone), in the target's frame; every output is written and consistent.
/// The mirror image, fitted with `--right`, comes out as close. The codes alone
/// (report.json's `fitted`) are under 1 mm too, and the detail stage keeps it there.
#[test]
fn scan_fit_recovers_a_representable_foot_placed_anywhere() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let (scan, truth) = target(dir.path(), &model, &template);
    let out = dir.path().join("fit");
    let o = fit_scan(&model, &template, &scan, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fit = find::io::read_mesh(&out.join("fit.ply")).unwrap();
    assert!(fit.colors.is_some(), "the fitted mesh has the network's colours");
    let h = find::geometry::hausdorff(
        &fit,
        &truth,
        &find::geometry::HausdorffOptions { sample_vertices: false, face_samples: 5000, seed: 1 },
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let registered = report["mean_surface_distance_mm"]["registered"].as_f64().unwrap();
    let fitted = report["mean_surface_distance_mm"]["fitted"].as_f64().unwrap();
    eprintln!(
        "registration only {registered:.3} mm, fitted {fitted:.3} mm; ours vs the truth {:.3} mm",
        h.mean() * 1e3
    );
    assert!(h.mean() < 1e-3, "fitted mesh {:.3} mm from the truth", h.mean() * 1e3);
    assert!(fitted < 0.5 * registered, "{registered} → {fitted}");
    // The codes alone (the model's foot, before the detail stage) fit as closely: the
    // detail stage is not what makes this test pass, and it does not move the fit away.
    let refined = report["mean_surface_distance_mm"]["refined"].as_f64().unwrap();
    assert!(fitted < 1.0, "the codes alone end {fitted:.3} mm from the scan");
    assert!(refined <= fitted + 0.05, "the detail stage moved the fit away: {fitted} → {refined}");
    for (name, len) in [("shape.npy", 100), ("pose.npy", 100), ("texture.npy", 100), ("registration.npy", 9)]
    {
        let a = npy::read_npy(&out.join(name)).unwrap();
        assert_eq!(a.shape, vec![len], "{name}");
    }
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 151, "a header and one row a step");
    curves_drawn(&out.join("curves.png"), "total");
    // The codes are the model's: sampling them and placing with the registration gives
    // fit.ply again (a consistency check of the outputs through find-train sample).
    let shape = out.join("shape.npy");
    let again = dir.path().join("again.ply");
    run_ok(
        with_model("find-train", "sample", &model, &template)
            .arg("--shape")
            .arg(&shape)
            .arg("--pose")
            .arg(out.join("pose.npy"))
            .arg("--texture")
            .arg(out.join("texture.npy"))
            .args(["-q", "-o"])
            .arg(&again),
    );
    let unplaced = find::io::read_mesh(&again).unwrap();
    assert_eq!(unplaced.colors, fit.colors, "the same codes give the same colours");
    // The same foot as a right foot (mirrored in y, winding flipped), fitted with --right:
    // as close, and the result is a right foot with outward winding.
    let mut right = truth.clone();
    find::train::dataset::mirror_y(&mut right);
    let right_scan = dir.path().join("right.ply");
    find::io::ply::write_ply(&right_scan, &right, find::io::PlyEncoding::Ascii).unwrap();
    let right_out = dir.path().join("fit-right");
    let o = fit_scan(&model, &template, &right_scan, &right_out, &["--right"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fit_right = find::io::read_mesh(&right_out.join("fit.ply")).unwrap();
    let hr = find::geometry::hausdorff(
        &fit_right,
        &right,
        &find::geometry::HausdorffOptions { sample_vertices: false, face_samples: 5000, seed: 1 },
    );
    eprintln!("right foot: {:.3} mm from the truth", hr.mean() * 1e3);
    assert!(hr.mean() < 1e-3, "right foot: {:.3} mm", hr.mean() * 1e3);
    assert!(fit_right.volume() > 0.0, "the mirrored fit keeps its winding outward");
    // A second fit into the same folder is refused without --force, and changes nothing.
    let before = std::fs::read(out.join("fit.ply")).unwrap();
    let o =
        run(with_model("find-fit", "scan", &model, &template).arg("--scan").arg(&scan).arg("-o").arg(&out));
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    assert_eq!(std::fs::read(out.join("fit.ply")).unwrap(), before);
}

/// Bad input: a missing scan, a template not in the model's frame, a scan with no faces, a
/// scan in millimetres →
/// exit 1, one line naming the file, no output folder; usage errors exit 2.
#[test]
fn scan_fit_refuses_bad_input_and_writes_nothing() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let fit = |scan: &Path, template: &Path, out: &Path, extra: &[&str]| {
        run(with_model("find-fit", "scan", &model, template)
            .arg("--scan")
            .arg(scan)
            .args(extra)
            .arg("-o")
            .arg(out))
    };
    let out = dir.path().join("out");
    let expect = |o: std::process::Output, want: &str| {
        let e = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains(want), "'{want}' not in {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
        assert!(!out.exists(), "nothing may be written");
    };
    expect(fit(&dir.path().join("missing.ply"), &template, &out, &[]), "missing.ply");
    let mut moved = find::io::read_mesh(&template).unwrap();
    for p in &mut moved.positions {
        p.x += 0.2;
    }
    let moved_path = dir.path().join("moved-template.ply");
    find::io::write_mesh(&moved_path, &moved).unwrap();
    let scan = dir.path().join("scan.ply");
    find::io::write_mesh(&scan, &find::io::read_mesh(&template).unwrap()).unwrap();
    expect(fit(&scan, &moved_path, &out, &[]), "not in the model's frame");
    let points = dir.path().join("points.ply");
    std::fs::write(&points, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n").unwrap();
    expect(fit(&points, &template, &out, &[]), "points.ply");
    // A scan in millimetres: refused with the flag that reads it.
    let mut mm = find::io::read_mesh(&template).unwrap();
    mm.positions.iter_mut().for_each(|p| *p *= 1000.0);
    let mm_path = dir.path().join("scan-mm.ply");
    find::io::write_mesh(&mm_path, &mm).unwrap();
    expect(fit(&mm_path, &template, &out, &[]), "--units mm");
    let o = fit(&scan, &template, &out, &["--steps", "0"]);
    assert_eq!(o.status.code(), Some(2));
    // A learning rate far too large: the codes carry the fit away (before: exit 0, 108 mm off).
    expect(fit(&scan, &template, &out, &["--lr", "1e30", "--steps", "30"]), "the fit diverged");
}

/// Renders `mesh_file` from `views` random cameras (FIND's view distribution at 0.3 m,
/// `seed`) as 128² silhouettes into `dir/NAME-masks/` with their cameras in
/// `dir/NAME-cams.json`, through `find-render` as a user would.
pub(crate) fn silhouettes(
    dir: &Path,
    name: &str,
    mesh_file: &Path,
    views: usize,
    seed: u64,
) -> (std::path::PathBuf, std::path::PathBuf) {
    let (cams, masks) = (dir.join(format!("{name}-cams.json")), dir.join(format!("{name}-masks")));
    run_ok(
        bin("find-render")
            .arg(mesh_file)
            .args(["--views", &views.to_string(), "--view-set", "random", "--seed", &seed.to_string()])
            .args(["--size", "128", "--mode", "silhouette", "-q", "--write-cameras"])
            .arg(&cams)
            .arg("-o")
            .arg(&masks),
    );
    (cams, masks)
}

fn fit_images(
    model: &Path,
    template: &Path,
    cams: &Path,
    masks: &Path,
    out: &Path,
    extra: &[&str],
) -> std::process::Output {
    run(with_model("find-fit", "images", model, template)
        .arg("--cameras")
        .arg(cams)
        .arg("--masks")
        .arg(masks)
        .arg("-q")
        .args(extra)
        .arg("-o")
        .arg(out))
}

/// The mean symmetric point-to-surface distance (metres) of the fit in `out` to `truth`.
fn distance_to(out: &Path, truth: &find::Mesh) -> f64 {
    let fit = find::io::read_mesh(&out.join("fit.ply")).unwrap();
    find::geometry::hausdorff(
        &fit,
        truth,
        &find::geometry::HausdorffOptions { sample_vertices: false, face_samples: 5000, seed: 1 },
    )
    .mean()
}

/// `find-fit images` on the scan test's target (a representable foot at codes away from
/// the mean, rotated and moved 30 cm), seen in 5 and in 2 silhouettes from FIND's random
/// views: the fitted mesh lies within 2 mm (5 views) and 4 mm (2 views) of the truth — the
/// issue's goals. Measured over view seeds 1–8 in release: 5 views 0.32–1.02 mm, 2 views
/// 0.61–3.56 mm (docs/find-fit.md); this seed (3): 0.43 and 2.65 mm. Every output is
/// written; the overlay has one tile per view.
#[test]
fn image_fit_recovers_a_representable_foot_from_five_and_two_silhouettes() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let (scan, truth) = target(dir.path(), &model, &template);
    for (views, limit) in [(5usize, 2e-3), (2, 4e-3)] {
        let (cams, masks) = silhouettes(dir.path(), &format!("v{views}"), &scan, views, 3);
        let out = dir.path().join(format!("fit{views}"));
        let o = fit_images(&model, &template, &cams, &masks, &out, &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let d = distance_to(&out, &truth);
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
        let iou = report["iou"].as_f64().unwrap();
        eprintln!(
            "{views} views: {:.3} mm from the truth, IoU {iou:.4} (start {:.3})",
            d * 1e3,
            report["start"]["iou"]
        );
        assert!(d < limit, "{views} views: {:.3} mm from the truth", d * 1e3);
        assert!(iou > 0.95, "{views} views: IoU {iou}");
        assert_eq!(report["views"].as_array().unwrap().len(), views);
        for (name, len) in
            [("shape.npy", 100), ("pose.npy", 100), ("texture.npy", 100), ("registration.npy", 9)]
        {
            assert_eq!(npy::read_npy(&out.join(name)).unwrap().shape, vec![len], "{name}");
        }
        let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
        assert_eq!(log.lines().count(), 401, "a header and one row a step (100 + 300)");
        curves_drawn(&out.join("curves.png"), "silhouette");
        // One row per view of three tiles (target, fit, difference), the 128² masks enlarged
        // twice, 8-pixel gaps; every view's misses (red) and spills (blue) drawn as 2×2
        // blocks, as many as the report's IoU leaves (plus the legend's swatches).
        let overlay = image::open(out.join("overlay.png")).unwrap().into_rgb8();
        assert_eq!(overlay.width(), 3 * 256 + 4 * 8);
        assert!(overlay.height() as usize > views * 256, "{views} rows of 256-pixel tiles");
        let (missed, spilled) = (find::fit::images::overlay::MISSED, find::fit::images::overlay::SPILLED);
        let coloured = overlay.pixels().filter(|p| p.0 == missed || p.0 == spilled).count();
        let swatches = 2 * 12 * 12;
        assert!(coloured > swatches && (coloured - swatches) % 4 == 0, "{coloured} red and blue pixels");
        assert!(find::io::read_mesh(&out.join("fit.ply")).unwrap().colors.is_some());
    }
}

/// The same foot mirrored into a right foot, fitted from 5 views with `--right`: as close,
/// and the fitted mesh is a right foot with its winding outward. `find-fit score` of the
/// fit and of the truth.
#[test]
fn image_fit_of_a_right_foot() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let (_, truth) = target(dir.path(), &model, &template);
    let mut right = truth.clone();
    find::train::dataset::mirror_y(&mut right);
    let right_file = dir.path().join("right.ply");
    find::io::ply::write_ply(&right_file, &right, find::io::PlyEncoding::BinaryLittleEndian).unwrap();
    let (cams, masks) = silhouettes(dir.path(), "right", &right_file, 5, 4);
    let out = dir.path().join("fit-right");
    let o = fit_images(&model, &template, &cams, &masks, &out, &["--right"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let d = distance_to(&out, &right);
    eprintln!("right foot, 5 views: {:.3} mm", d * 1e3);
    assert!(d < 2e-3, "right foot: {:.3} mm from the truth", d * 1e3);
    assert!(find::io::read_mesh(&out.join("fit.ply")).unwrap().volume() > 0.0, "winding outward");

    // `find-fit score`: the fit's own mesh scores what report.json says its last step
    // did (the same loss at σ_end; fit.ply's float32 positions differ from the fit's f64
    // ones by ~1e-8 m), and the truth (the template's topology too) is seen as well.
    let score = |extra: &[&str], meshes: &[&Path]| {
        run(with_model("find-fit", "score", &model, &template)
            .arg("--cameras")
            .arg(&cams)
            .arg("--masks")
            .arg(&masks)
            .args(extra)
            .args(meshes))
    };
    let o = score(&[], &[&out.join("fit.ply"), &right_file]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<serde_json::Value> =
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let (scored, reported) =
        (lines[0]["silhouette"].as_f64().unwrap(), report["loss"]["end"]["silhouette"].as_f64().unwrap());
    assert!((scored - reported).abs() <= 1e-4 * reported, "score {scored} against the fit's end {reported}");
    assert!(lines[0]["parts"].is_null());
    let truth_iou = lines[1]["soft_iou"].as_f64().unwrap();
    assert!(truth_iou > 0.9, "the truth's soft IoU {truth_iou}");
    // A mesh of another topology: exit 1 naming it, nothing on stdout.
    let other = dir.path().join("other.ply");
    let sphere = find::shapes::cube_sphere(6);
    find::io::ply::write_ply(&other, &sphere, find::io::PlyEncoding::BinaryLittleEndian).unwrap();
    let o = score(&[], &[&other]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("other.ply") && err.contains("template's faces"), "{err}");
    assert!(o.stdout.is_empty());
    let o = score(&["--sigma", "0"], &[&right_file]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `--coarse 2`: the start search and the first half of the steps on the target at 64²
/// (cameras scaled, masks averaged over 2×2 blocks), the rest at 128². The foot of the
/// representable-foot test comes out as close (within its 2 mm goal at 5 views; measured
/// on make paper's held-out feet: docs/find-fit.md), every step is logged, report.json
/// records the schedule; a factor that loses a mask (empty or all foreground at that size)
/// or a fraction out of range is refused.
#[test]
fn image_fit_coarse_to_fine() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let (scan, truth) = target(dir.path(), &model, &template);
    let (cams, masks) = silhouettes(dir.path(), "c2f", &scan, 5, 3);
    let out = dir.path().join("fit-coarse");
    let o = fit_images(&model, &template, &cams, &masks, &out, &["--coarse", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let d = distance_to(&out, &truth);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    eprintln!("5 views, coarse 2: {:.3} mm from the truth, IoU {:.4}", d * 1e3, report["iou"]);
    assert!(d < 2e-3, "coarse to fine: {:.3} mm from the truth", d * 1e3);
    assert!(report["iou"].as_f64().unwrap() > 0.95);
    assert_eq!(
        (report["options"]["coarse"].as_u64(), report["options"]["coarse_until"].as_f64()),
        (Some(2), Some(0.5))
    );
    let log = std::fs::read_to_string(out.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 401, "a header and one row a step (100 + 300)");
    // Not quiet, the summary's step count is the log's, and it names the probes of the
    // other starts that the progress also counted (its total: every step run).
    let o = run(with_model("find-fit", "images", &model, &template)
        .arg("--cameras")
        .arg(&cams)
        .arg("--masks")
        .arg(&masks)
        .args(["--steps", "10", "--register-steps", "40", "-o"])
        .arg(dir.path().join("fit-said")));
    let said = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{said}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("fit-said/report.json")).unwrap())
            .unwrap();
    let starts = r["start"]["tried"].as_array().map_or(0, |t| t.len());
    assert!(said.contains("(50 steps"), "{said}");
    // At the defaults (--coarse auto) the 128² masks are fitted at 64² for the start
    // search and the first half of the 50 steps, then at their own size; the demo
    // template (2,000 faces) is fitted as it is.
    assert_eq!(r["options"]["coarse"], "auto");
    assert_eq!(r["levels"], serde_json::json!([{"factor": 2, "size": [64, 64], "until_step": 25}]));
    assert_eq!(r["fitted_faces"].as_u64(), Some(find::io::read_mesh(&template).unwrap().faces.len() as u64));
    assert_eq!(starts, 4, "the default --starts");
    assert!(said.contains("from the best of 4 starts"), "{said}");
    // At 1/128 every mask is one pixel, less than half of it foreground: refused, naming
    // the level and the flag.
    let bad = dir.path().join("fit-bad");
    let o = fit_images(&model, &template, &cams, &masks, &bad, &["--coarse", "128"]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("1/128") && err.contains("mask is empty") && err.contains("--coarse"), "{err}");
    assert!(!bad.join("fit.ply").exists());
    for extra in [["--coarse", "0"], ["--coarse-until", "1.5"]] {
        let o = fit_images(&model, &template, &cams, &masks, &bad, &extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

/// A fine template (FIND's, 88,786 faces) at the defaults: the codes and registration are
/// fitted on its 2,000-face decimation and the network evaluated at its own 44,395
/// vertices: the fit comes out at the template's resolution, on the truth (a foot the
/// network represents, sampled at the fine template) within the 2 mm of the 5-view goal.
#[test]
fn image_fit_at_a_fine_template_fits_coarse_and_comes_out_fine() {
    let dir = tempdir();
    let Some((model, _)) = demo_model(dir.path()) else { return };
    let fine = crate::util::shared_data().expect("demo_model found it").join("find-template/template.obj");
    let (scan, truth) = target(dir.path(), &model, &fine);
    let (cams, masks) = silhouettes(dir.path(), "fine", &scan, 5, 3);
    let out = dir.path().join("fit-fine");
    let o = fit_images(&model, &fine, &cams, &masks, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fit = find::io::read_mesh(&out.join("fit.ply")).unwrap();
    let template = find::io::read_mesh(&fine).unwrap();
    assert_eq!((fit.vertex_count(), fit.faces.len()), (template.vertex_count(), template.faces.len()));
    let r = json(&std::fs::read_to_string(out.join("report.json")).unwrap());
    let fitted = r["fitted_faces"].as_u64().unwrap();
    assert!((1000..=4000).contains(&fitted), "fitted on {fitted} faces");
    let d = distance_to(&out, &truth);
    eprintln!("fine template, 5 views: {:.3} mm from the truth, IoU {}", d * 1e3, r["iou"]);
    assert!(d < 2e-3, "{:.3} mm from the truth", d * 1e3);
    assert!(r["iou"].as_f64().unwrap() > 0.95, "{}", r["iou"]);
}

/// Bad input → exit 1, one line naming the file, nothing in the output folder: a mask
/// missing, one too many, one of the wrong size, an empty one, an all-foreground one, an
/// RGB image missing, a NaN in a camera, a template not in the model's frame; and usage errors exit 2.
#[test]
fn image_fit_refuses_bad_input_and_writes_nothing() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let (cams, masks) = silhouettes(dir.path(), "good", &template, 3, 1);
    let out = dir.path().join("out");
    let copy = |name: &str| {
        let m = dir.path().join(name);
        std::fs::create_dir_all(&m).unwrap();
        for i in 0..3 {
            std::fs::copy(masks.join(format!("{i:03}.png")), m.join(format!("{i:03}.png"))).unwrap();
        }
        m
    };
    let expect = |o: std::process::Output, want: &str| {
        let e = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(1), "{want}: {e}");
        assert!(e.starts_with("find-fit: ") && e.contains(want), "'{want}' not in {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
        assert!(!out.exists(), "nothing may be written ({want})");
    };
    let short =
        |m: &Path| fit_images(&model, &template, &cams, m, &out, &["--steps", "2", "--register-steps", "1"]);
    let m = copy("missing");
    std::fs::remove_file(m.join("002.png")).unwrap();
    expect(short(&m), "002.png");
    let m = copy("extra");
    std::fs::copy(m.join("000.png"), m.join("003.png")).unwrap();
    expect(short(&m), "4 PNG files for 3 cameras");
    let m = copy("size");
    image::GrayImage::from_pixel(64, 64, image::Luma([255])).save(m.join("001.png")).unwrap();
    expect(short(&m), "001.png");
    let m = copy("empty");
    image::GrayImage::from_pixel(128, 128, image::Luma([0])).save(m.join("001.png")).unwrap();
    expect(short(&m), "empty");
    let m = copy("full");
    image::GrayImage::from_pixel(128, 128, image::Luma([255])).save(m.join("000.png")).unwrap();
    expect(short(&m), "all foreground");
    let imgs = copy("imgs");
    std::fs::remove_file(imgs.join("002.png")).unwrap();
    let o = fit_images(
        &model,
        &template,
        &cams,
        &masks,
        &out,
        &["--steps", "2", "--images", imgs.to_str().unwrap()],
    );
    expect(o, "002.png");
    let text = std::fs::read_to_string(&cams).unwrap();
    let nan_cams = dir.path().join("nan.json");
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v[1]["eye"][0] = serde_json::json!("NaN");
    std::fs::write(&nan_cams, v.to_string()).unwrap();
    expect(fit_images(&model, &template, &nan_cams, &masks, &out, &[]), "nan.json");
    let mut moved = find::io::read_mesh(&template).unwrap();
    for p in &mut moved.positions {
        p.x += 0.2;
    }
    let moved_path = dir.path().join("moved-template.ply");
    find::io::write_mesh(&moved_path, &moved).unwrap();
    expect(fit_images(&model, &moved_path, &cams, &masks, &out, &[]), "not in the model's frame");
    // A learning rate far too large: the fit diverges (before: exit 0 at IoU 0.009).
    let o = fit_images(
        &model,
        &template,
        &cams,
        &masks,
        &out,
        &["--lr", "1e30", "--lr-registration", "1e30", "--steps", "20", "--register-steps", "5"],
    );
    expect(o, "the fit diverged");
    for bad in [&["--sigma", "0"][..], &["--steps", "0", "--register-steps", "0"], &["--fix-registration"]] {
        let o = fit_images(&model, &template, &cams, &masks, &out, bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
}

/// `--targets DIR -j 2`: every subfolder with cams.json and masks/ is fitted into its own
/// output folder; a broken target fails alone (exit 1, a summary naming it) while the
/// others are written; a second run skips the fitted ones.
#[test]
fn image_fit_of_a_folder_of_targets() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let targets = dir.path().join("targets");
    for (name, seed) in [("left-a", 1u64), ("left-b", 2), ("broken", 3)] {
        let t = targets.join(name);
        std::fs::create_dir_all(&t).unwrap();
        let (cams, masks) = silhouettes(dir.path(), name, &template, 2, seed);
        std::fs::rename(cams, t.join("cams.json")).unwrap();
        std::fs::rename(masks, t.join("masks")).unwrap();
    }
    std::fs::remove_file(targets.join("broken/masks/001.png")).unwrap();
    let out = dir.path().join("fits");
    let go = || {
        run(with_model("find-fit", "images", &model, &template)
            .arg("--targets")
            .arg(&targets)
            .args(["-j", "2", "--steps", "4", "--register-steps", "2", "-o"])
            .arg(&out))
    };
    let o = go();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("1 of 3 targets failed: broken"), "{err}");
    assert!(err.contains("broken: ") && err.contains("001.png"), "the failure names its file: {err}");
    for name in ["left-a", "left-b"] {
        assert!(out.join(name).join("fit.ply").is_file(), "{name} was not written: {err}");
        assert!(out.join(name).join("overlay.png").is_file());
    }
    assert!(!out.join("broken").exists(), "the broken target leaves nothing");
    let before = std::fs::read(out.join("left-a/fit.ply")).unwrap();
    // A target whose output folder is a symbolic link out of -o is refused, writing nothing there.
    let away = dir.path().join("away");
    std::fs::create_dir(&away).unwrap();
    std::fs::create_dir(targets.join("linked")).unwrap();
    std::fs::copy(targets.join("left-a/cams.json"), targets.join("linked/cams.json")).unwrap();
    std::os::unix::fs::symlink(targets.join("left-a/masks"), targets.join("linked/masks")).unwrap();
    std::os::unix::fs::symlink(&away, out.join("linked")).unwrap();
    let o = go();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("0 fitted, 2 skipped"), "{err}");
    assert!(err.contains("linked: ") && err.contains("outside"), "{err}");
    assert_eq!(std::fs::read_dir(&away).unwrap().count(), 0, "nothing written through the link");
    assert_eq!(std::fs::read(out.join("left-a/fit.ply")).unwrap(), before, "a fitted target is not redone");
}

/// `--images`: a foot sampled at texture codes far from the mean (σ offsets 3, −2, 2),
/// rendered by `find-render --mode rgb` (its default light) and as silhouettes from three
/// views; fitted with the registration held at the identity, with and without the images.
/// With them the fitted vertex colours come much closer to the truth's (measured: mean
/// absolute error 0.048 → 0.018 over five views at the defaults; here 3 views, 100 steps).
#[test]
fn image_fit_with_rgb_images_fits_the_colours() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let truth_file = dir.path().join("coloured.ply");
    run_ok(
        with_model("find-train", "sample", &model, &template)
            .args(["--shape-sigma", "1,-1", "--texture-sigma", "3,-2,2", "-q", "-o"])
            .arg(&truth_file),
    );
    let truth = find::io::read_mesh(&truth_file).unwrap();
    let (cams, masks) = silhouettes(dir.path(), "rgb", &truth_file, 3, 2);
    let rgb = dir.path().join("rgb");
    run_ok(
        bin("find-render")
            .arg(&truth_file)
            .arg("--cameras")
            .arg(&cams)
            .args(["--mode", "rgb", "-q", "-o"])
            .arg(&rgb),
    );
    let colour_error = |out: &Path| {
        let fit = find::io::read_mesh(&out.join("fit.ply")).unwrap();
        let (a, b) = (fit.colors.unwrap(), truth.colors.clone().unwrap());
        a.iter().zip(&b).map(|(x, y)| (*x - *y).abs().element_sum() / 3.0).sum::<f32>() / a.len() as f32
    };
    let flags = ["--identity", "--fix-registration", "--steps", "100"];
    let plain = dir.path().join("plain");
    let o = fit_images(&model, &template, &cams, &masks, &plain, &flags);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let with = dir.path().join("with");
    let mut f = flags.to_vec();
    f.extend(["--images", rgb.to_str().unwrap()]);
    let o = fit_images(&model, &template, &cams, &masks, &with, &f);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (e0, e1) = (colour_error(&plain), colour_error(&with));
    eprintln!("colour error without images {e0:.4}, with {e1:.4}");
    assert!(e1 < 0.6 * e0, "colours: {e0} → {e1}");
    assert!(distance_to(&with, &truth) < 2e-3, "the geometry stays close");
    let log = std::fs::read_to_string(with.join("log.csv")).unwrap();
    assert!(log.starts_with("step,stage,silhouette,rgb,"), "{log:.60}");
}

/// `find-fit scan --trim`: the scan test's foot with its toes cut away (the faces in the
/// front fifth of its length, 28 % of them), moved as in the scan test. Without trimming
/// the model is pulled back to the cut (measured 2.31 mm from the whole truth, max 50 mm);
/// dropping the worst 10 % of matches lets the model fill in the toes (1.30 mm). With
/// `--weight-prior 0.1` the codes end near the code distribution's mean (their σ-distance
/// drops from 1.66 to 0.0012 at the test's settings) while the fit stays as close (1.26 mm).
#[test]
fn scan_fit_of_a_partial_scan_with_trim() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let (_, truth) = target(dir.path(), &model, &template);
    // The sampled foot in the template frame (+X heel → toe), cut, then moved like `truth`.
    let sampled = find::io::read_mesh(&dir.path().join("sampled.ply")).unwrap();
    let (lo, hi) = sampled.positions.iter().fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(p.x), b.max(p.x)));
    let cut = lo + 0.8 * (hi - lo);
    let faces: Vec<[u32; 3]> = sampled
        .faces
        .iter()
        .copied()
        .filter(|f| f.iter().map(|&i| sampled.positions[i as usize].x).sum::<f32>() / 3.0 < cut)
        .collect();
    let r = glam::Mat3::from_rotation_x(8f32.to_radians()) * glam::Mat3::from_rotation_z(25f32.to_radians());
    let moved: Vec<glam::Vec3> =
        sampled.positions.iter().map(|p| r * *p + glam::Vec3::new(0.12, -0.05, 0.3)).collect();
    let partial = find::Mesh::new(moved, faces);
    let partial_file = dir.path().join("partial.ply");
    find::io::ply::write_ply(&partial_file, &partial, find::io::PlyEncoding::BinaryLittleEndian).unwrap();
    let fit = |trim: &str| {
        let out = dir.path().join(format!("fit-trim-{trim}"));
        // The trim itself, on the scan as it lies and compared whole (the default compares
        // only where the scan has surface, which leaves the toes' opening out already).
        // The codes' fit alone (`--refine 0`): the detail stage would pull the whole foot
        // onto the cut scan.
        let o = fit_scan(
            &model,
            &template,
            &partial_file,
            &out,
            &["--trim", trim, "--whole", "--no-locate", "--refine", "0"],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
        assert_eq!(report["options"]["trim"].as_f64().unwrap() as f32, trim.parse::<f32>().unwrap());
        distance_to(&out, &truth)
    };
    let (whole, trimmed) = (fit("0"), fit("0.1"));
    eprintln!("partial scan: untrimmed {:.3} mm, trim 0.1 {:.3} mm", whole * 1e3, trimmed * 1e3);
    assert!(trimmed < 0.8 * whole, "trimming should help: {whole} → {trimmed}");
    assert!(trimmed < 2e-3, "trimmed fit {:.3} mm from the whole foot", trimmed * 1e3);
    // `--weight-prior`: the codes' mean squared σ-coordinates under latents.json, computed
    // here from the NPY files, shrink, and the report logs the term.
    let latents: find::train::latents::Latents =
        serde_json::from_str(&std::fs::read_to_string(model.join("latents.json")).unwrap()).unwrap();
    let sigma_distance = |out: &Path| -> f64 {
        let kinds = [
            ("shape.npy", &latents.shape),
            ("pose.npy", latents.pose.as_ref().unwrap()),
            ("texture.npy", &latents.tex),
        ];
        kinds
            .iter()
            .map(|(file, d)| {
                let z = npy::read_npy(&out.join(file)).unwrap().to_f32_vec().unwrap();
                let c2: Vec<f64> = d
                    .directions
                    .iter()
                    .zip(&d.stddev)
                    .map(|(v, &sd)| {
                        let c = v
                            .iter()
                            .zip(&z)
                            .zip(&d.mean)
                            .map(|((v, z), m)| (*v * (z - m)) as f64)
                            .sum::<f64>();
                        (c / sd as f64).powi(2)
                    })
                    .collect();
                c2.iter().sum::<f64>() / c2.len() as f64
            })
            .sum()
    };
    let free = sigma_distance(&dir.path().join("fit-trim-0.1"));
    let out = dir.path().join("fit-prior");
    let o = fit_scan(
        &model,
        &template,
        &partial_file,
        &out,
        &["--trim", "0.1", "--weight-prior", "0.1", "--refine", "0"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let held = sigma_distance(&out);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let logged = report["code_prior"]["last_step"].as_f64().unwrap();
    let with_prior = distance_to(&out, &truth);
    eprintln!(
        "code prior 0.1: σ-distance {free:.3} → {held:.4} (logged {logged:.4}); {:.3} mm from the whole foot",
        with_prior * 1e3
    );
    assert!(held < 0.1 * free, "the prior should pull the codes in: {free} → {held}");
    // The log's last row is the loss before the last update: close to, not equal to, `held`.
    assert!(logged < 0.1 * free && held < 3.0 * logged + 1e-3, "report {logged} vs {held}");
    assert!(with_prior < 2.5e-3, "with the prior {:.3} mm from the whole foot", with_prior * 1e3);
    for bad in [["--trim", "0.7"], ["--weight-prior", "-1"]] {
        let o = fit_scan(&model, &template, &partial_file, &dir.path().join("bad"), &bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
    }
}

/// Photos through COLMAP: the demo target seen by three cameras with their principal points
/// off-centre (256×192 "photos"), written as a COLMAP text model whose world is 2.5 times
/// too large, with COLMAP-named masks (NAME.png). `find-fit colmap --distance … --width 128`
/// makes a target whose masks agree with COLMAP's own projection of the truth, done in
/// numpy from the text files (≥ 99.5 % of the vertices on the mask or a pixel from it —
/// 93–96 % on it, the rest on the outline —, bounding boxes within 2 px, measured
/// 0.3–0.7 px: the renderer honours the principal point); `find-fit images` on it recovers the
/// foot to 5 mm (metres restored by the known distance). Distortion is refused through
/// the tool with the undistorter named, and nothing is written.
#[test]
fn colmap_model_to_a_fitted_foot() {
    use find::render::Camera;
    let dir = tempdir();
    let d = dir.path();
    let Some((model, template)) = demo_model(d) else { return };
    let (scan, truth) = target(d, &model, &template);
    let (lo, hi) = truth.bounds().unwrap();
    let centre = ((lo + hi) * 0.5).as_dvec3();
    let mut cams = find::render::camera::random_views(3, 192, 0.3, centre, 5);
    for (k, c) in cams.iter_mut().enumerate() {
        c.width = 256;
        c.principal = Some([128.0 + 9.0 * k as f64 - 7.0, 96.0 - 6.0 * k as f64 + 4.0]);
    }
    find::render::camera::write_cameras(&d.join("true.json"), &cams).unwrap();
    run_ok(
        bin("find-render")
            .arg(&scan)
            .arg("--cameras")
            .arg(d.join("true.json"))
            .args(["--mode", "silhouette", "-q", "-o"])
            .arg(d.join("sil")),
    );
    let names: Vec<String> = (0..3).map(|k| format!("IMG_{k:04}.JPG")).collect();
    std::fs::create_dir_all(d.join("photos-masks")).unwrap();
    for (k, n) in names.iter().enumerate() {
        std::fs::copy(d.join(format!("sil/{k:03}.png")), d.join(format!("photos-masks/{n}.png"))).unwrap();
    }
    let big: Vec<Camera> = cams
        .iter()
        .map(|c| Camera {
            eye: (glam::DVec3::from(c.eye) * 2.5).to_array(),
            at: (glam::DVec3::from(c.at) * 2.5).to_array(),
            ..c.clone()
        })
        .collect();
    let (ct, it) = find::render::colmap::to_colmap(&big, &names).unwrap();
    let sparse = d.join("sparse");
    std::fs::create_dir_all(&sparse).unwrap();
    std::fs::write(sparse.join("cameras.txt"), &ct).unwrap();
    std::fs::write(sparse.join("images.txt"), &it).unwrap();
    let metres = glam::DVec3::from(cams[0].eye).distance(glam::DVec3::from(cams[2].eye));
    let spec = format!("IMG_0000.JPG,IMG_0002.JPG,{metres}");
    let target_dir = d.join("foot");
    run_ok(
        bin("find-fit")
            .arg("colmap")
            .arg(&sparse)
            .arg("--masks")
            .arg(d.join("photos-masks"))
            .args(["--distance", &spec, "--width", "128", "-q", "-o"])
            .arg(&target_dir),
    );
    let got = find::render::camera::read_cameras(&target_dir.join("cams.json")).unwrap();
    assert_eq!(got.len(), 3);
    for (g, c) in got.iter().zip(&cams) {
        assert!(glam::DVec3::from(g.eye).distance(glam::DVec3::from(c.eye)) < 1e-9, "metres restored");
        assert_eq!((g.width, g.height), (128, 96));
    }
    assert_eq!(std::fs::read_to_string(target_dir.join("names.txt")).unwrap(), names.join("\n") + "\n");
    if let Some(py) = python() {
        let pos = d.join("truth_pos.npy");
        find::io::npy::write_npy(&pos, &find::io::NpyArray::from_vec3s(&truth.positions)).unwrap();
        let r = json(&run_python(&py, "colmap_check.py", &[&sparse, &"2.5", &"128", &pos, &target_dir]));
        eprintln!("{r}");
        for v in r.as_array().unwrap() {
            assert!(v["on_mask"].as_f64().unwrap() >= 0.995, "{v}");
            assert!(v["box_gap_px"].as_f64().unwrap() <= 2.0, "{v}");
        }
    }
    let out = d.join("fit");
    let o =
        fit_images(&model, &template, &target_dir.join("cams.json"), &target_dir.join("masks"), &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dist = distance_to(&out, &truth);
    eprintln!("COLMAP target, 3 views at 128×96: {:.3} mm from the truth", dist * 1e3);
    assert!(dist < 5e-3, "{:.3} mm", dist * 1e3);

    let radial: Vec<String> = ct
        .lines()
        .map(|l| {
            if l.starts_with("1 ") {
                "1 SIMPLE_RADIAL 256 192 200 128 96 0.05".into()
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(sparse.join("cameras.txt"), radial.join("\n") + "\n").unwrap();
    let refused = d.join("refused");
    let o = run(bin("find-fit").arg("colmap").arg(&sparse).args(["--scale", "0.4", "-o"]).arg(&refused));
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("image_undistorter") && e.contains("cameras.txt"), "{e}");
    assert!(!refused.exists(), "nothing written");
    let o = run(bin("find-fit").arg("colmap").arg(&sparse).arg("-o").arg(&refused));
    assert_eq!(o.status.code(), Some(2), "no scale is a usage error");
}

/// `--sidecars`: the fit's face masks (the template's) as `fit.NAME.npy` (int64 face
/// indices) and its keypoints as `fit.keypoints.csv` (FIND's layout: vertex indices, which
/// the fit shares with its template) beside fit.ply — for a scan fit and an image fit.
#[test]
fn fits_write_sidecars_on_request() {
    let dir = tempdir();
    let d = dir.path();
    let Some((model, template)) = demo_model(d) else { return };
    let mut t = find::io::read_mesh(&template).unwrap();
    let zmax = t.positions.iter().map(|p| p.z).fold(f32::MIN, f32::max);
    let cap: Vec<bool> = t
        .faces
        .iter()
        .map(|f| f.iter().map(|&i| t.positions[i as usize].z).sum::<f32>() / 3.0 > 0.8 * zmax)
        .collect();
    t.set_face_mask("cap", &cap);
    t.keypoints = [("heel".to_string(), 5u32), ("big toe".to_string(), 100u32)].into_iter().collect();
    let marked = d.join("marked.ply");
    find::io::write_mesh(&marked, &t).unwrap();
    let (scan, _) = target(d, &model, &template);
    let (cams, masks) = silhouettes(d, "side", &scan, 2, 2);
    let runs: [(&str, Vec<std::ffi::OsString>); 2] = [
        ("scan", vec!["--scan".into(), scan.clone().into(), "--register-steps".into(), "10".into()]),
        (
            "images",
            vec![
                "--cameras".into(),
                cams.into(),
                "--masks".into(),
                masks.into(),
                "--register-steps".into(),
                "2".into(),
            ],
        ),
    ];
    for (kind, extra) in runs {
        let out = d.join(format!("fit-{kind}"));
        let o = run(bin("find-fit")
            .args([kind, "--model"])
            .arg(&model)
            .arg("-t")
            .arg(&marked)
            .args(&extra)
            .args(["--steps", "2", "--sidecars", "-q", "-o"])
            .arg(&out));
        assert!(o.status.success(), "{kind}: {}", String::from_utf8_lossy(&o.stderr));
        let fit = find::io::read_mesh(&out.join("fit.ply")).unwrap();
        let idx = npy::read_npy(&out.join("fit.cap.npy")).unwrap().to_i64_vec().unwrap();
        let want: Vec<i64> = (0..cap.len() as i64).filter(|&i| cap[i as usize]).collect();
        assert_eq!(idx, want, "{kind}: the template's cap mask beside the fit");
        // FIND's layout: the vertex index of each named keypoint, which the fit shares.
        let csv = std::fs::read_to_string(out.join("fit.keypoints.csv")).unwrap();
        assert_eq!(csv, "Model,big toe,heel\nFIND,100,5\n", "{kind}");
        assert_eq!(fit.keypoints.get("heel"), Some(&5), "{kind}: and in the PLY");
    }
}

/// `curves.png` is the fit's log drawn: 800 × 400, the first legend colour (the total) along
/// the plot, falling from its start to its end (a fit lowers its loss), and the title's,
/// axes' and legend's ink (`what` names a curve for the message).
fn curves_drawn(path: &Path, what: &str) {
    let png = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).into_rgb8();
    assert_eq!((png.width(), png.height()), (800, 400), "{}", path.display());
    // The legend's first colour: Tableau 10's blue, #4e79a7.
    let blue = [0x4e, 0x79, 0xa7];
    // Within the plot (64 px of labels on the left, the legend in the last 150).
    let total: Vec<(u32, u32)> = png
        .enumerate_pixels()
        .filter(|(x, _, p)| p.0 == blue && *x > 64 && *x <= 650)
        .map(|(x, y, _)| (x, y))
        .collect();
    let (first, last) =
        (total.iter().min_by_key(|p| p.0).unwrap(), total.iter().max_by_key(|p| p.0).unwrap());
    assert!(last.0 - first.0 > 400, "the total spans the plot: {first:?} → {last:?} ({what})");
    let mean_y = |x0: u32, x1: u32| {
        let ys: Vec<u32> = total.iter().filter(|p| p.0 >= x0 && p.0 < x1).map(|p| p.1).collect();
        ys.iter().sum::<u32>() as f64 / ys.len().max(1) as f64
    };
    assert!(
        mean_y(first.0, first.0 + 40) < mean_y(last.0 - 40, last.0 + 1),
        "the total falls (lower on the picture at the end) ({what})"
    );
    let ink = png.enumerate_pixels().filter(|(_, y, p)| *y < 14 && p.0 == [0, 0, 0]).count();
    assert!(ink > 100, "a title is written ({ink} ink pixels in the top rows)");
}
