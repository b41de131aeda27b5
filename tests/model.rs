//! The FIND network against the official demo network: `scripts/onnx_to_safetensors.py`
//! converts `../shared/data/find-demo-model/model.onnx` (OllieBoyne/FIND, gh-pages, MIT) and
//! runs onnxruntime on its 1,002-vertex template; our candle model, loaded from the
//! converted weights, must give the same displacements and colours.

use find::io::npy;
use find::model::{ModelConfig, Network};

use crate::util;

/// Absolute tolerance on every displacement (metres) and colour component.
const TOL: f32 = 1e-4;

#[test]
fn official_demo_network_matches_onnxruntime() {
    let Some(data) = util::shared_data() else { return };
    let Some(py) = util::python() else { return };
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

    let config = ModelConfig::read(&out.join("config.json")).unwrap();
    assert_eq!(config, ModelConfig::official(), "the demo network is the official variant");
    let net = Network::load(&config, &out.join("weights.safetensors"), &candle_core::Device::Cpu).unwrap();

    let reference = out.join("reference");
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
    assert!(max_d < TOL, "displacement differs from onnxruntime by {max_d}");
    assert!(max_c < TOL, "colour differs from onnxruntime by {max_c}");
}
