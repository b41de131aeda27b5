//! Times `find::synth` for `docs/benchmarks.md`: one 100K-face scan on one core (with its
//! stages and the OBJ + MTL + PNG write), and the built-in dataset (8 subjects × 3 scans at
//! 20K faces) on two threads, written to a temporary folder.
//!
//! Usage: `cargo bench -p find --bench synth [-- REPEATS]`; prints JSON on stdout.

mod common;
use common::median;
use find::synth::{self, DatasetOptions, Pose, ScanOptions};
use rand::SeedableRng;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let repeats: usize = args.first().map_or(3, |s| s.parse().expect("REPEATS is a number"));
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let id = synth::sample_identity(&mut rand::rngs::StdRng::seed_from_u64(1));
    let tex = synth::texture::sample_texture(&mut rand::rngs::StdRng::seed_from_u64(1));
    let opts = ScanOptions { faces: 100_000, ..ScanOptions::default() };
    let (scan_time, s) =
        median(repeats, || one.install(|| synth::scan(&id, &tex, &Pose::t_pose(), &opts, 1).expect("scan")));
    let dir = std::env::temp_dir().join(format!("find-bench-synth-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (write_time, _) = median(repeats, || {
        one.install(|| find::io::obj::write_obj(&dir.join("scan.obj"), &s.mesh).expect("write"))
    });
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let ds = DatasetOptions { overwrite: true, ..DatasetOptions::default() };
    let out = dir.join("data");
    let (dataset_time, summary) =
        median(repeats.min(2), || two.install(|| synth::write_dataset(&out, &ds).expect("dataset")));
    let _ = std::fs::remove_dir_all(&dir);
    let stages: serde_json::Map<String, serde_json::Value> =
        s.timings.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect();
    println!(
        "{}",
        serde_json::json!({
            "scan_100k_one_core": scan_time,
            "scan_100k_stages_last": stages,
            "scan_100k_faces": s.mesh.face_count(),
            "scan_100k_texture": s.mesh.texture.as_ref().map(|t| t.image.width()),
            "scan_100k_grid_mm": s.truth.grid_spacing * 1e3,
            "scan_100k_meshed_faces": s.truth.meshed_faces,
            "write_obj_mtl_png_one_core": write_time,
            "dataset_8x3_20k_two_threads": dataset_time,
            "dataset_scans": summary.scans,
        })
    );
}
