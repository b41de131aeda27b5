//! The PCA baseline through the tools: find-train pca on a find-synth dataset, the model
//! folder read by numpy, find-train sample at the mean and at σ offsets, find-fit scan on a
//! left and a mirrored right foot measured by find-eval, and bad input.

use crate::util::{self, bin, ok, run, stderr, tempdir, with_model};
use std::path::{Path, PathBuf};

/// A sliced find-synth dataset (5 feet × 2 scans at 3,000 faces), a 2,000-face template and
/// a PCA built on feet 0001–0004 (0005 held out): (dir, data, template, model).
fn built(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let (raw, data, t, model) = (dir.join("raw"), dir.join("data"), dir.join("t.ply"), dir.join("pca"));
    ok(run(bin("find-synth").arg("-o").arg(&raw).args([
        "--subjects",
        "5",
        "--scans-per-subject",
        "2",
        "--faces",
        "3000",
        "--texture-size",
        "64",
        "--seed",
        "4",
        "-q",
    ])));
    ok(run(bin("find-synth").arg("--slice").arg(&raw).arg("-o").arg(&data).arg("-q")));
    ok(run(bin("find-synth").arg("--template").arg("-o").arg(&t).args(["--faces", "2000", "-q"])));
    let o = ok(run(bin("find-train")
        .args(["pca", "--data"])
        .arg(&data)
        .arg("-t")
        .arg(&t)
        .arg("-o")
        .arg(&model)
        .args(["--exclude-feet", "0005", "--register-steps", "100", "--iterations", "20"])));
    assert!(stderr(&o).contains("PCA of 8 scans"), "{}", stderr(&o));
    (data, t, model)
}

#[test]
fn build_sample_fit_and_evaluate() {
    let dir = tempdir();
    let (data, t, model) = built(dir.path());
    // The folder as numpy reads it: unit-σ training coefficients, orthogonal components,
    // variance fractions falling and summing to at most 1.
    if let Some(py) = util::python() {
        let v = util::json(&util::run_python(&py, "pca_check.py", &[&model]));
        assert_eq!(v["components"], 7, "{v}");
        assert!(v["max_offdiag_cosine"].as_f64().unwrap() < 1e-4, "{v}");
        assert!(v["max_code_variance_error"].as_f64().unwrap() < 1e-3, "{v}");
        assert!(v["max_code_mean"].as_f64().unwrap() < 1e-4, "{v}");
        assert_eq!(v["explained_descending"], true, "{v}");
        assert!(v["explained_sum"].as_f64().unwrap() <= 1.0 + 1e-9, "{v}");
    }
    // The mean and a σ offset along the first component, against the arrays.
    let (mean_ply, sig) = (dir.path().join("mean.ply"), dir.path().join("s.ply"));
    ok(run(with_model("find-train", "sample", &model, &t).arg("--mean").arg("-o").arg(&mean_ply)));
    ok(run(with_model("find-train", "sample", &model, &t).arg("--shape-sigma=2").arg("-o").arg(&sig)));
    let read = |p: &Path| find::io::npy::read_npy(p).unwrap().to_f32_vec().unwrap();
    let (mean, comp) = (read(&model.join("mean.npy")), read(&model.join("components.npy")));
    let (m, s) = (find::io::read_mesh(&mean_ply).unwrap(), find::io::read_mesh(&sig).unwrap());
    assert_eq!(m.keypoints.len(), 12, "the template's keypoints are carried");
    for (k, (p, q)) in m.positions.iter().zip(&s.positions).enumerate() {
        for j in 0..3 {
            assert!((p[j] - mean[3 * k + j]).abs() < 1e-6);
            assert!((q[j] - mean[3 * k + j] - 2.0 * comp[3 * k + j]).abs() < 1e-6);
        }
    }
    // A held-out scan fitted: closer than the registered mean, and measured by find-eval.
    let scan = data.join("0005/A/0005-A.obj");
    let fit = dir.path().join("fit");
    let o = ok(run(with_model("find-fit", "scan", &model, &t)
        .arg("--scan")
        .arg(&scan)
        .arg("-o")
        .arg(&fit)
        .args(["--register-steps", "150", "--pca-iterations", "4"])));
    let report = util::json(&std::fs::read_to_string(fit.join("report.json")).unwrap());
    let (reg, fitted) = (
        report["mean_surface_distance_mm"]["registered"].as_f64().unwrap(),
        report["mean_surface_distance_mm"]["fitted"].as_f64().unwrap(),
    );
    assert!(fitted < 2.5 && fitted <= reg, "{reg} → {fitted} mm: {}", stderr(&o));
    assert_eq!(report["model_kind"], "pca");
    for f in ["fit.ply", "shape.npy", "registration.npy", "log.csv"] {
        assert!(fit.join(f).is_file(), "{f}");
    }
    let e = util::json(&String::from_utf8_lossy(
        &ok(run(bin("find-eval").arg(fit.join("fit.ply")).arg(&scan).args(["--json", "--views", "4"])))
            .stdout,
    ));
    assert!(e["chamfer_mm"].as_f64().unwrap() < 2.5, "{e}");
    assert_eq!(e["keypoints_mm"].as_object().unwrap().len(), 12, "keypoints from the fit and the scan: {e}");
    // The same scan mirrored into a right foot, fitted with --side right (as --right): the
    // mirrored fit (the PCA fit had taken only --right and fitted this as a left foot).
    let mut right = find::io::read_mesh(&scan).unwrap();
    find::train::dataset::mirror_y(&mut right);
    let rp = dir.path().join("right.ply");
    find::io::write_mesh(&rp, &right).unwrap();
    let rfit = dir.path().join("rfit");
    ok(run(with_model("find-fit", "scan", &model, &t).arg("--scan").arg(&rp).arg("-o").arg(&rfit).args([
        "--register-steps",
        "150",
        "--pca-iterations",
        "4",
        "--side",
        "right",
    ])));
    let r = util::json(&String::from_utf8_lossy(
        &ok(run(bin("find-eval").arg(rfit.join("fit.ply")).arg(&rp).args(["--json", "--views", "0"]))).stdout,
    ));
    assert!(
        (r["chamfer_mm"].as_f64().unwrap() - e["chamfer_mm"].as_f64().unwrap()).abs() < 0.1,
        "{r} vs {e}"
    );
}

#[test]
fn bad_input_is_refused() {
    let dir = tempdir();
    let (data, t, model) = built(dir.path());
    let out = dir.path().join("o.ply");
    // Another template: the PCA lives on its own template's vertices.
    let other = dir.path().join("t3.ply");
    ok(run(bin("find-synth").arg("--template").arg("-o").arg(&other).args(["--faces", "3000", "-q"])));
    let o = run(with_model("find-train", "sample", &model, &other).arg("-o").arg(&out));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("t3.ply") && stderr(&o).contains("own template"), "{}", stderr(&o));
    // Codes a PCA does not have.
    let o = run(with_model("find-train", "sample", &model, &t).arg("--pose-sigma=1").arg("-o").arg(&out));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // A corrupt array names its file.
    std::fs::write(model.join("components.npy"), b"\x93NUMPY garbage").unwrap();
    let o = run(with_model("find-train", "sample", &model, &t).arg("-o").arg(&out));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("components.npy"), "{}", stderr(&o));
    assert!(!out.exists());
    // One scan is not a PCA; an existing folder is not replaced without --force.
    let o = run(bin("find-train")
        .args(["pca", "--data"])
        .arg(&data)
        .arg("-t")
        .arg(&t)
        .arg("-o")
        .arg(dir.path().join("p1"))
        .args(["--max-scans", "1"]));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("at least 2") && !dir.path().join("p1").exists(), "{}", stderr(&o));
    let o = run(bin("find-train").args(["pca", "--data"]).arg(&data).arg("-t").arg(&t).arg("-o").arg(&model));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
}
