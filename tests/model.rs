//! The FIND network against the official demo network: `scripts/onnx_to_safetensors.py`
//! converts `../shared/data/find-demo-model/model.onnx` (OllieBoyne/FIND, gh-pages, MIT) and
//! runs onnxruntime on its 1,002-vertex template; our candle model, loaded from the
//! converted weights, must give the same displacements and colours. `find::model::import_onnx`
//! (Rust, no Python) must give exactly the converter's tensors.

use std::path::{Path, PathBuf};

use find::io::npy;
use find::model::{ModelConfig, Network};

use crate::util;

/// Absolute tolerance on every displacement (metres) and colour component.
const TOL: f32 = 1e-4;

/// Runs the Python converter with onnxruntime references into a temporary folder; `None`
/// (skipped, with a message) without the shared data or the venv.
fn python_conversion() -> Option<(tempfile::TempDir, PathBuf, PathBuf)> {
    let data = util::shared_data()?;
    let py = util::python()?;
    let demo = data.join("find-demo-model");
    let dir = util::tempdir();
    let out = dir.path().join("model");
    let status = std::process::Command::new(&py)
        .arg(util::repo().join("scripts/onnx_to_safetensors.py"))
        .arg(demo.join("model.onnx"))
        .arg("-o")
        .arg(&out)
        .arg("--reference")
        .arg(demo.join("template.obj"))
        .arg(demo.join("latents.json"))
        .output()
        .expect("spawn python");
    assert!(status.status.success(), "conversion failed:\n{}", String::from_utf8_lossy(&status.stderr));
    Some((dir, out, demo))
}

/// Max |ours − onnxruntime| (displacement, colour) over the reference cases in `reference`.
fn max_diff_vs_onnxruntime(net: &Network, reference: &Path, demo: &Path) -> (f32, f32) {
    let load =
        |name: &str| npy::read_npy(&reference.join(format!("{name}.npy"))).unwrap().to_f32_vec().unwrap();
    let points = npy::read_npy(&reference.join("points.npy")).unwrap().to_vec3s().unwrap();
    // The script read the same vertices as our OBJ reader.
    let template = find::io::read_mesh(&demo.join("template.obj")).unwrap();
    assert_eq!(points, template.positions);
    assert_eq!(points.len(), 1002);

    let cases: usize = std::fs::read_to_string(reference.join("cases.txt")).unwrap().trim().parse().unwrap();
    assert!(cases >= 4);
    let (mut max_d, mut max_c) = (0.0f32, 0.0f32);
    for k in 0..cases {
        let (d, c) = net
            .evaluate(
                &points,
                &load(&format!("shape_{k}")),
                &load(&format!("pose_{k}")),
                &load(&format!("tex_{k}")),
            )
            .unwrap();
        let want_d = load(&format!("disp_{k}"));
        let want_c = load(&format!("col_{k}"));
        assert_eq!(want_d.len(), 3 * points.len());
        let got_d: Vec<f32> = d.iter().flat_map(|v| v.to_array()).collect();
        let got_c: Vec<f32> = c.into_iter().flatten().collect();
        for (g, w) in got_d.iter().zip(&want_d) {
            max_d = max_d.max((g - w).abs());
        }
        for (g, w) in got_c.iter().zip(&want_c) {
            max_c = max_c.max((g - w).abs());
        }
        // The cases are not all alike: the displacements are not trivially zero.
        assert!(want_d.iter().any(|v| v.abs() > 1e-3));
    }
    eprintln!("max |diff| vs onnxruntime over {cases} code sets: displacement {max_d:e} m, colour {max_c:e}");
    (max_d, max_c)
}

#[test]
fn official_demo_network_matches_onnxruntime() {
    let Some((_dir, out, demo)) = python_conversion() else { return };
    let config = ModelConfig::read(&out.join("config.json")).unwrap();
    assert_eq!(config, ModelConfig::official(), "the demo network is the official variant");
    let net = Network::load(&config, &out.join("weights.safetensors"), &candle_core::Device::Cpu).unwrap();
    let (max_d, max_c) = max_diff_vs_onnxruntime(&net, &out.join("reference"), &demo);
    assert!(max_d < TOL, "displacement differs from onnxruntime by {max_d}");
    assert!(max_c < TOL, "colour differs from onnxruntime by {max_c}");
}

#[test]
fn rust_onnx_import_equals_the_python_converter() {
    let Some((dir, out, demo)) = python_conversion() else { return };
    let onnx = demo.join("model.onnx");
    let (config, ours) = find::model::import_onnx(&onnx).unwrap();
    assert_eq!(config, ModelConfig::read(&out.join("config.json")).unwrap());
    assert_eq!(config, ModelConfig::official());
    let cpu = candle_core::Device::Cpu;
    let theirs = candle_core::safetensors::load(out.join("weights.safetensors"), &cpu).unwrap();
    let mut names: Vec<&String> = ours.keys().collect();
    names.sort();
    let mut want: Vec<&String> = theirs.keys().collect();
    want.sort();
    assert_eq!(names, want, "the same tensor names");
    for name in names {
        let (a, b) = (&ours[name], &theirs[name]);
        assert_eq!(a.dims(), b.dims(), "{name}");
        assert_eq!(a.dtype(), b.dtype(), "{name}");
        let bits = |t: &candle_core::Tensor| -> Vec<u32> {
            t.flatten_all().unwrap().to_vec1::<f32>().unwrap().iter().map(|v| v.to_bits()).collect()
        };
        assert_eq!(bits(a), bits(b), "{name}: values differ");
    }
    // Written as a model folder, loaded back, evaluated against onnxruntime.
    let imported = dir.path().join("imported");
    assert_eq!(find::model::import_onnx_to_dir(&onnx, &imported).unwrap(), config);
    let config = ModelConfig::read(&imported.join("config.json")).unwrap();
    let net = Network::load(&config, &imported.join("weights.safetensors"), &cpu).unwrap();
    let (max_d, max_c) = max_diff_vs_onnxruntime(&net, &out.join("reference"), &demo);
    assert!(max_d < TOL && max_c < TOL, "imported network differs from onnxruntime: {max_d}, {max_c}");
}

#[test]
fn truncated_or_corrupt_onnx_gives_a_clear_error() {
    let Some(data) = util::shared_data() else { return };
    let bytes = std::fs::read(data.join("find-demo-model/model.onnx")).unwrap();
    let dir = util::tempdir();
    for (cut, what) in [(bytes.len() / 2, "truncated"), (bytes.len() - 1, "truncated"), (40, "truncated")] {
        let p = dir.path().join(format!("cut-{cut}.onnx"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let e = find::model::import_onnx(&p).unwrap_err().to_string();
        eprintln!("{e}");
        assert!(e.contains(what) && e.contains(&format!("cut-{cut}.onnx")), "cut at {cut}: {e}");
    }
    // A text file.
    let p = dir.path().join("text.onnx");
    std::fs::write(&p, "this is not a model\n").unwrap();
    let e = find::model::import_onnx(&p).unwrap_err().to_string();
    assert!(e.contains("text.onnx") && (e.contains("not a valid ONNX") || e.contains("no graph")), "{e}");
}

/// A tampered copy of the official network: the first trunk weight a scalar (before: an
/// index out of bounds, exit 101) or a NaN among the weights (before: imported, and the
/// ReLU hid it in a plausible foot 2.5 cm off). `find-train import-onnx` refuses both with
/// exit 1 naming the file and the initializer, and writes no model folder; a model folder
/// whose weights were damaged afterwards (an infinite bias: before, the foot moved 12 cm)
/// is refused when it is loaded.
#[test]
fn import_onnx_refuses_tampered_weights() {
    let Some(data) = util::shared_data() else { return };
    let Some(py) = util::python() else { return };
    let dir = util::tempdir();
    let src = data.join("find-demo-model/model.onnx");
    let template = data.join("find-demo-model/template.obj");
    for (kind, needle) in
        [("scalar-weight", "base.0.weight has shape []"), ("nan-weight", "base.2.weight holds NaN")]
    {
        let bad = dir.path().join(format!("{kind}.onnx"));
        util::run_python(&py, "onnx_tamper.py", &[&src, &bad, &kind]);
        let out = dir.path().join(format!("{kind}-model"));
        let o = util::run(
            util::bin("find-train").arg("import-onnx").arg(&bad).arg("-t").arg(&template).arg("-o").arg(&out),
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{kind}: {err}");
        assert!(
            err.starts_with("find-train: ") && err.contains(needle) && err.contains(&format!("{kind}.onnx")),
            "{kind}: {err}"
        );
        assert!(!out.exists(), "{kind}: a model folder was written");
    }
    // A model folder whose weights.safetensors was damaged after import: refused on loading.
    let model = dir.path().join("model");
    let o = util::run(
        util::bin("find-train").arg("import-onnx").arg(&src).arg("-t").arg(&template).arg("-o").arg(&model),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let weights = model.join("weights.safetensors");
    util::run_python(&py, "onnx_tamper.py", &[&weights, &weights, &"inf-safetensors"]);
    let o = util::run(sample_cmd(&model, &template).arg("--mean").arg("-o").arg(dir.path().join("s.ply")));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("weight 'trunk.1.bias' holds inf") && err.contains("weights.safetensors"), "{err}");
    assert!(!dir.path().join("s.ply").exists());
}

/// `find-train sample` on a folder written by `find-train import-onnx`.
fn sample_cmd(model: &Path, template: &Path) -> std::process::Command {
    let mut c = util::bin("find-train");
    c.args(["sample", "--model"]).arg(model).arg("-t").arg(template).arg("-q");
    c
}

/// Through the binaries a user runs: `find-train import-onnx` (latents.json found beside
/// the ONNX file), then `find-train sample` with every way of giving codes — NPY files at
/// codes 2.5 σ·N(0, 1) along the principal directions and far from the mean in all 100
/// dimensions, `--mean`, σ offsets, a σ sweep, pose examples — against template + disp and
/// col from onnxruntime on the same template and codes (tests/python/onnx_sample.py):
/// positions within 1e-4 m, PLY colours within 1.5/255.
#[test]
fn import_onnx_then_sample_reproduces_onnxruntime_through_the_binary() {
    let Some(data) = util::shared_data() else { return };
    let Some(py) = util::python() else { return };
    let demo = data.join("find-demo-model");
    let tmp = util::tempdir();
    let model = tmp.path().join("demo");
    let template = demo.join("template.obj");
    let r = util::run(
        util::bin("find-train")
            .arg("import-onnx")
            .arg(demo.join("model.onnx"))
            .arg("-t")
            .arg(&template)
            .arg("-o")
            .arg(&model),
    );
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("latents.json"),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let frame: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("template.json")).unwrap()).unwrap();
    assert_eq!(frame["network_input"], "raw");
    let refs = tmp.path().join("ref");
    let cases = util::json(&util::run_python(
        &py,
        "onnx_sample.py",
        &[&demo.join("model.onnx"), &demo.join("latents.json"), &template, &refs],
    ));
    let (mut worst_p, mut worst_c) = (0.0f32, 0.0f32);
    for case in cases.as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let args: Vec<&str> = case["args"].as_array().unwrap().iter().map(|a| a.as_str().unwrap()).collect();
        let outputs = case["outputs"].as_u64().unwrap() as usize;
        let out = tmp.path().join(format!("{name}.ply"));
        let r = util::run(sample_cmd(&model, &template).args(&args).arg("-o").arg(&out));
        assert!(r.status.success(), "{name}: {}", String::from_utf8_lossy(&r.stderr));
        for i in 0..outputs {
            let path = if outputs == 1 { out.clone() } else { tmp.path().join(format!("{name}-{i:03}.ply")) };
            let got = find::io::read_mesh(&path).unwrap();
            let want_p =
                npy::read_npy(&refs.join(format!("{name}_{i}_pos.npy"))).unwrap().to_vec3s().unwrap();
            let want_c =
                npy::read_npy(&refs.join(format!("{name}_{i}_col.npy"))).unwrap().to_vec3s().unwrap();
            assert_eq!(got.vertex_count(), want_p.len());
            let cols = got.colors.as_ref().expect("vertex colours");
            let (mut dp, mut dc) = (0.0f32, 0.0f32);
            for k in 0..want_p.len() {
                dp = dp.max((got.positions[k] - want_p[k]).abs().max_element());
                dc = dc.max((cols[k] - want_c[k]).abs().max_element());
            }
            eprintln!("{name} #{i}: positions within {dp:.2e} m, colours within {:.2}/255", dc * 255.0);
            assert!(dp <= 1e-4, "{name} #{i}: positions differ from onnxruntime by {dp} m");
            assert!(dc <= 1.5 / 255.0, "{name} #{i}: colours differ by {}/255", dc * 255.0);
            worst_p = worst_p.max(dp);
            worst_c = worst_c.max(dc);
            // The cases are not trivial: the network moves the template.
            let t = find::io::read_mesh(&template).unwrap();
            let moved =
                got.positions.iter().zip(&t.positions).map(|(a, b)| (*a - *b).length()).fold(0.0, f32::max);
            assert!(moved > 5e-3, "{name}: the network barely moved the template ({moved} m)");
        }
    }
    eprintln!("worst over all cases: {worst_p:.2e} m, {:.2}/255", worst_c * 255.0);
}

/// Bad input around the official network: a latents.json whose sizes do not match the
/// network, a truncated ONNX file, a model folder without a frame or with the frame an
/// older import wrote, NaN codes, an unknown pose example, more σ offsets than directions
/// → exit 1, one line naming the file, nothing written.
#[test]
fn bad_latents_frames_and_codes_are_refused() {
    let Some(data) = util::shared_data() else { return };
    let demo = data.join("find-demo-model");
    let tmp = util::tempdir();
    let template = demo.join("template.obj");
    let import = |onnx: &Path, extra: &[&Path], out: &Path| {
        let mut c = util::bin("find-train");
        c.arg("import-onnx").arg(onnx).arg("-t").arg(&template).arg("-o").arg(out);
        if let Some(l) = extra.first() {
            c.arg("--latents").arg(l);
        }
        util::run(&mut c)
    };
    let expect_error = |o: std::process::Output, want: &[&str]| {
        let e = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(1), "{e}");
        for w in want {
            assert!(e.contains(w), "'{w}' not in: {e}");
        }
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    };
    // latents.json with a 99-value shape mean, and with one σ too few.
    let text = std::fs::read_to_string(demo.join("latents.json")).unwrap();
    let mut l: serde_json::Value = serde_json::from_str(&text).unwrap();
    l["shape"]["mean"].as_array_mut().unwrap().pop();
    let bad = tmp.path().join("bad-latents.json");
    std::fs::write(&bad, l.to_string()).unwrap();
    let out = tmp.path().join("m1");
    expect_error(import(&demo.join("model.onnx"), &[&bad], &out), &["bad-latents.json", "99 values", "100"]);
    assert!(!out.exists(), "nothing may be written");
    let mut l: serde_json::Value = serde_json::from_str(&text).unwrap();
    l["pose"]["stddev"].as_array_mut().unwrap().pop();
    std::fs::write(&bad, l.to_string()).unwrap();
    expect_error(
        import(&demo.join("model.onnx"), &[&bad], &out),
        &["bad-latents.json", "standard deviations"],
    );
    assert!(!out.exists());
    // A truncated ONNX file.
    let onnx = tmp.path().join("cut.onnx");
    let bytes = std::fs::read(demo.join("model.onnx")).unwrap();
    std::fs::write(&onnx, &bytes[..bytes.len() / 3]).unwrap();
    expect_error(import(&onnx, &[], &out), &["cut.onnx", "truncated"]);
    assert!(!out.exists());

    // A good import, then its frame removed, or replaced by what an older import wrote.
    let model = tmp.path().join("demo");
    let o = import(&demo.join("model.onnx"), &[], &model);
    assert!(o.status.success(), "{}", util::stderr(&o));
    let o = tmp.path().join("never.ply");
    let frame_path = model.join("template.json");
    let frame = std::fs::read_to_string(&frame_path).unwrap();
    std::fs::remove_file(&frame_path).unwrap();
    expect_error(
        util::run(sample_cmd(&model, &template).arg("--mean").arg("-o").arg(&o)),
        &["demo", "template.json"],
    );
    let mut old: serde_json::Value = serde_json::from_str(&frame).unwrap();
    old.as_object_mut().unwrap().remove("network_input");
    std::fs::write(&frame_path, old.to_string()).unwrap();
    expect_error(
        util::run(sample_cmd(&model, &template).arg("--mean").arg("-o").arg(&o)),
        &["template.json", "import-onnx", "fix:"],
    );
    std::fs::write(&frame_path, frame).unwrap();
    // NaN codes; a pose example that does not exist; four σ offsets for three directions.
    let nan = tmp.path().join("nan.npy");
    let mut v = vec![0.0f32; 100];
    v[7] = f32::NAN;
    npy::write_npy(&nan, &find::io::NpyArray::from_f32(v, &[100]).unwrap()).unwrap();
    expect_error(
        util::run(sample_cmd(&model, &template).arg("--shape").arg(&nan).arg("-o").arg(&o)),
        &["nan.npy", "not finite"],
    );
    expect_error(
        util::run(sample_cmd(&model, &template).args(["--pose-example", "51", "-o"]).arg(&o)),
        &["pose example 51", "51"],
    );
    expect_error(
        util::run(sample_cmd(&model, &template).args(["--shape-sigma", "1,2,3,4", "-o"]).arg(&o)),
        &["shape σ offsets 1,2,3,4", "3 principal directions"],
    );
    // Two shape codes with three texture codes: no way to pair them.
    let two = tmp.path().join("two.npy");
    npy::write_npy(&two, &find::io::NpyArray::from_f32(vec![0.0; 200], &[2, 100]).unwrap()).unwrap();
    let mut three = sample_cmd(&model, &template);
    three.arg("--shape").arg(&two);
    for s in ["1", "0", "-1"] {
        three.args(["--texture-sigma", s]);
    }
    expect_error(
        util::run(three.arg("-o").arg(&o)),
        &["different numbers of codes", "shape: 2, others: 3", "fix:"],
    );
    let r = util::run(sample_cmd(&model, &template).args(["--shape-sigma", "1,x", "-o"]).arg(&o));
    assert_eq!(r.status.code(), Some(2), "a malformed σ list is a usage error");
    assert!(!o.exists());
    // Without latents.json, --mean says what to do.
    std::fs::remove_file(model.join("latents.json")).unwrap();
    expect_error(
        util::run(sample_cmd(&model, &template).arg("--mean").arg("-o").arg(&o)),
        &["latents.json", "fix:"],
    );
}
