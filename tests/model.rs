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
