//! Times `find::slice` in-process for `make bench-slice` (scripts/bench_slice.py runs
//! trimesh `slice_plane(cap=True)` on the same file and plane and prints ratios).
//!
//! Usage: `cargo bench -p find --bench slice -- MESH.ply Z [REPEATS]`: cuts at the plane
//! z = Z (normal +Z, the part below kept), caps, and prints one JSON object of median
//! seconds and result measures on stdout.

mod common;
use common::median;
use find::slice::{slice, Plane, SliceOptions};
use glam::DVec3;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    if args.len() < 2 {
        eprintln!("usage: slice MESH.ply Z [REPEATS]");
        std::process::exit(2);
    }
    let mesh = find::io::read_mesh(std::path::Path::new(&args[0])).expect("read the input");
    let z: f64 = args[1].parse().expect("Z is a number");
    let repeats: usize = args.get(2).map_or(7, |s| s.parse().expect("REPEATS is a number"));
    let plane = Plane::new(DVec3::new(0.0, 0.0, z), DVec3::Z).unwrap();
    let opts = SliceOptions { plane: Some(plane), height: None, ..SliceOptions::default() };
    let (slice_time, r) = median(repeats, || slice(&mesh, &opts).expect("slice"));
    // The fitted-plane path as a scan would take it: boundary search, fit, frame, cut, cap.
    let mut open = mesh.clone();
    let top: Vec<bool> =
        (0..open.face_count()).map(|f| open.triangle(f).iter().all(|p| (p.z as f64) < z + 0.01)).collect();
    open.retain_faces(&top);
    open.remove_unreferenced_vertices();
    let (fit_time, _) = median(repeats, || {
        slice(&open, &SliceOptions { height: Some(0.04), ..SliceOptions::default() })
            .expect("slice the open scan")
    });
    println!(
        "{}",
        serde_json::json!({
            "faces_in": mesh.face_count(),
            "slice": slice_time,
            "slice_open_scan": fit_time,
            "faces": r.mesh.face_count(),
            "cap_faces": r.cap.faces,
            "volume": r.mesh.volume(),
            "area": r.mesh.area(),
        })
    );
}
