//! `find-parts` through the binaries: the pipeline at tiny sizes on the official demo
//! network, reproducible by seed; `find-parts label` on a render; `find-fit images
//! --parts` (its log and picture); bad input refused with the file named and nothing left.

use std::path::Path;
use std::process::Command;

use crate::util::{bin, demo_model, run, run_ok, stderr, tempdir, with_model};

/// `find-parts build` at tiny sizes (a few seconds in a debug build).
/// `find-parts label --parts PARTS --image IMAGE --mask MASK -o OUT`.
fn label(parts: &Path, image: impl AsRef<Path>, mask: impl AsRef<Path>, out: impl AsRef<Path>) -> Command {
    let mut c = bin("find-parts");
    c.args(["label", "--parts"])
        .arg(parts)
        .arg("--image")
        .arg(image.as_ref())
        .arg("--mask")
        .arg(mask.as_ref());
    c.arg("-o").arg(out.as_ref());
    c
}

fn build(model: &Path, template: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    run(with_model("find-parts", "build", model, template)
        .args(["--quick", "--feet", "6", "--views", "4", "--steps", "8", "--lift-views", "16", "-q"])
        .args(extra)
        .arg("-o")
        .arg(out))
}

/// The whole pipeline writes every file of the parts folder with its measures; the same
/// seed gives the same logits and network; another seed other logits. `label` labels a
/// render of a foot (foreground labelled 1…20 inside the mask, 0 outside, several parts);
/// `find-fit images --parts` fits with the part term in its log and writes parts.png.
#[test]
fn parts_pipeline_label_and_fit() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let a = dir.path().join("a");
    let o = build(&model, &template, &a, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["parts.json", "network.safetensors", "vertex_logits.npy", "parts.png", "labels.png"] {
        assert!(a.join(f).is_file(), "{f}");
    }
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("parts.json")).unwrap()).unwrap();
    assert_eq!(info["classes"], 21);
    assert_eq!(info["vertices"], 1002);
    assert_eq!(info["cluster_coords"].as_f64(), Some(find::parts::PartsOptions::default().cluster_coords));
    // A coordinate share that is not > 0 is a usage error and writes nothing.
    let bad = dir.path().join("bad");
    let o = build(&model, &template, &bad, &["--cluster-coords", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--cluster-coords"));
    assert!(!bad.exists());
    let m = &info["measures"];
    for k in ["lift_agreement", "head_accuracy"] {
        let v = m[k].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&v), "{k} {v}");
    }
    assert_eq!(m["cross_foot_agreement"].as_array().unwrap().len(), 2);
    // The refinement (Adam on the part loss through the soft blend) lowers its loss.
    let r: Vec<f64> = m["refine_loss"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(r[1] < r[0] && r[1] > 0.0, "refinement loss {r:?}");
    let logits = find::io::read_npy(&a.join("vertex_logits.npy")).unwrap();
    assert_eq!(logits.shape, vec![1002, 21]);
    let z = logits.to_f64_vec().unwrap();
    assert!(z.chunks(21).all(|r| r[0] == 0.0), "the background logit is 0");
    // Reproducible by seed.
    let b = dir.path().join("b");
    let o = build(&model, &template, &b, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(a.join("vertex_logits.npy")).unwrap(),
        std::fs::read(b.join("vertex_logits.npy")).unwrap()
    );
    assert_eq!(
        std::fs::read(a.join("network.safetensors")).unwrap(),
        std::fs::read(b.join("network.safetensors")).unwrap()
    );
    let c = dir.path().join("c");
    let o = build(&model, &template, &c, &["--seed", "4"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(
        std::fs::read(a.join("vertex_logits.npy")).unwrap(),
        std::fs::read(c.join("vertex_logits.npy")).unwrap()
    );

    // A foot rendered as a user would: masks and RGB from two random views.
    let foot = dir.path().join("foot.ply");
    run_ok(
        with_model("find-train", "sample", &model, &template)
            .args(["--shape-sigma", "1,-0.5", "--texture-sigma", "1", "-q", "-o"])
            .arg(&foot),
    );
    let (cams, masks, rgb) = (dir.path().join("cams.json"), dir.path().join("masks"), dir.path().join("rgb"));
    run_ok(
        bin("find-render")
            .arg(&foot)
            .args([
                "--views",
                "2",
                "--view-set",
                "random",
                "--seed",
                "2",
                "--size",
                "64",
                "--mode",
                "silhouette",
                "-q",
            ])
            .arg("--write-cameras")
            .arg(&cams)
            .arg("-o")
            .arg(&masks),
    );
    run_ok(
        bin("find-render")
            .arg(&foot)
            .arg("--cameras")
            .arg(&cams)
            .args(["--mode", "rgb", "-q", "-o"])
            .arg(&rgb),
    );

    let labels = dir.path().join("labels.npy");
    run_ok(&mut label(&a, rgb.join("000.png"), masks.join("000.png"), &labels));
    let l = find::io::read_npy(&labels).unwrap();
    assert_eq!(l.shape, vec![64, 64]);
    let l = l.to_i64_vec().unwrap();
    let mask = image::open(masks.join("000.png")).unwrap().to_luma8();
    let mut seen = std::collections::BTreeSet::new();
    for (v, p) in l.iter().zip(mask.pixels()) {
        assert_eq!(*v == 0, p.0[0] <= 127, "labelled exactly inside the mask");
        assert!((0..=20).contains(v));
        seen.insert(*v);
    }
    assert!(seen.len() >= 4, "several parts on one view: {seen:?}");
    let png = dir.path().join("labels.png");
    run_ok(&mut label(&a, rgb.join("000.png"), masks.join("000.png"), &png));
    assert_eq!(image::open(&png).unwrap().width(), 64);

    let fit_with_parts = |out: &Path, extra: &[&str]| {
        run(with_model("find-fit", "images", &model, &template)
            .arg("--cameras")
            .arg(&cams)
            .arg("--masks")
            .arg(&masks)
            .arg("--images")
            .arg(&rgb)
            .arg("--parts")
            .arg(&a)
            .args(extra)
            .args(["--identity", "--register-steps", "5", "--steps", "10", "-q", "-o"])
            .arg(out))
    };
    let fit = dir.path().join("fit");
    let o = fit_with_parts(&fit, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = std::fs::read_to_string(fit.join("log.csv")).unwrap();
    assert!(
        log.starts_with("step,stage,silhouette,rgb,parts,perceptual,prior,total,soft_iou\n"),
        "{log:.80}"
    );
    let first: Vec<f64> = log.lines().nth(1).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert!(first[4] > 0.0 && first[5] == 0.0, "the part term is on, the perceptual off: {first:?}");
    assert!(
        (first[2] + first[3] + first[4] + first[5] + first[6] - first[7]).abs()
            < 1e-9 * first[7].abs().max(1.0)
    );
    let sheet = image::open(fit.join("parts.png")).unwrap();
    assert_eq!((sheet.width(), sheet.height()), (2 * 64 * 2, 64), "two views, target beside fit");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fit.join("report.json")).unwrap()).unwrap();
    assert!(report["options"]["parts"].as_str().unwrap().ends_with('a'));
    assert_eq!(report["options"]["parts_soft"], false);

    // --parts-soft: the network's probabilities as targets. The first step sees the same
    // mesh, so the same silhouette term, and a different (non-zero) part term.
    let soft = dir.path().join("fit-soft");
    let o = fit_with_parts(&soft, &["--parts-soft"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = std::fs::read_to_string(soft.join("log.csv")).unwrap();
    let s: Vec<f64> = log.lines().nth(1).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(s[2], first[2], "the same mesh at the first step");
    assert!(s[4] > 0.0 && (s[4] - first[4]).abs() > 1e-9, "soft {} vs hard {}", s[4], first[4]);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(soft.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["options"]["parts_soft"], true);
}

/// Bad input: parts for another template (vertex count), corrupt weights, a logits file
/// of the wrong shape, --parts without images; each exits non-zero with one line naming
/// the file, and no fit is left behind.
#[test]
fn parts_bad_input_is_refused() {
    let dir = tempdir();
    let Some((model, template)) = demo_model(dir.path()) else { return };
    let parts = dir.path().join("parts");
    let o = build(&model, &template, &parts, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Building into an existing folder without --force.
    let o = build(&model, &template, &parts, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    let foot = dir.path().join("foot.ply");
    assert!(run(with_model("find-train", "sample", &model, &template).args(["-q", "-o"]).arg(&foot))
        .status
        .success());
    let (cams, masks, rgb) = (dir.path().join("cams.json"), dir.path().join("masks"), dir.path().join("rgb"));
    assert!(run(bin("find-render")
        .arg(&foot)
        .args(["--views", "1", "--size", "32", "--mode", "silhouette", "-q", "--write-cameras"])
        .arg(&cams)
        .arg("-o")
        .arg(&masks))
    .status
    .success());
    assert!(run(bin("find-render")
        .arg(&foot)
        .arg("--cameras")
        .arg(&cams)
        .args(["--mode", "rgb", "-q", "-o"])
        .arg(&rgb))
    .status
    .success());
    let fit = |parts: &Path, template: &Path, images: bool, out: &Path| {
        let mut c = bin("find-fit");
        c.args(["images", "--model"]).arg(&model).arg("-t").arg(template).arg("--cameras").arg(&cams);
        c.arg("--masks").arg(&masks).arg("--parts").arg(parts).args([
            "--identity",
            "--steps",
            "2",
            "--register-steps",
            "1",
            "-q",
        ]);
        if images {
            c.arg("--images").arg(&rgb);
        }
        run(c.arg("-o").arg(out))
    };
    let out = dir.path().join("fit");
    // Without images: a usage error.
    let o = fit(&parts, &template, false, &out);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--images"));
    // Another template: the demo template decimated to 1,000 faces.
    let small = dir.path().join("small.ply");
    let o =
        run(bin("find-template-resample").arg(&template).args(["--faces", "1000", "-q", "-o"]).arg(&small));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = fit(&parts, &small, true, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("1002 vertices") && err.contains("parts"), "{err}");
    // Corrupt weights; logits of the wrong shape.
    let broken = dir.path().join("broken");
    std::fs::create_dir(&broken).unwrap();
    for f in ["parts.json", "vertex_logits.npy"] {
        std::fs::copy(parts.join(f), broken.join(f)).unwrap();
    }
    let w = std::fs::read(parts.join("network.safetensors")).unwrap();
    std::fs::write(broken.join("network.safetensors"), &w[..w.len() / 2]).unwrap();
    let o = fit(&broken, &template, true, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("network.safetensors"), "{err}");
    std::fs::copy(parts.join("network.safetensors"), broken.join("network.safetensors")).unwrap();
    let a = find::io::NpyArray::from_f32(vec![0.0; 1000 * 21], &[1000, 21]).unwrap();
    find::io::write_npy(&broken.join("vertex_logits.npy"), &a).unwrap();
    let o = fit(&broken, &template, true, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("vertex_logits.npy"), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(!out.exists(), "no fit folder left behind");
    // `label` with an image of another size than its mask.
    let o = run(&mut label(
        &parts,
        dir.path().join("parts/parts.png"),
        masks.join("000.png"),
        dir.path().join("l.png"),
    ));
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("parts.png"));
    assert!(!dir.path().join("l.png").exists());
    // A tampered parts.json: a picture side of 10⁹ (a capacity overflow, exit 101, before)
    // and an odd width are refused naming the file.
    let info = std::fs::read_to_string(parts.join("parts.json")).unwrap();
    let side = serde_json::from_str::<serde_json::Value>(&info).unwrap()["size"].as_u64().unwrap();
    for (from, to, needle) in [
        (format!("\"size\": {side}"), "\"size\": 1000000000".to_string(), "picture side"),
        ("\"width\": 16".to_string(), "\"width\": 15".to_string(), "network width"),
    ] {
        assert!(info.contains(&from), "{from} in {info}");
        std::fs::write(broken.join("parts.json"), info.replace(&from, &to)).unwrap();
        let o =
            run(&mut label(&broken, rgb.join("000.png"), masks.join("000.png"), dir.path().join("l.png")));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{to}: {err}");
        assert!(err.contains("parts.json") && err.contains(needle) && !err.contains("panicked"), "{err}");
        assert!(!dir.path().join("l.png").exists());
    }
}
