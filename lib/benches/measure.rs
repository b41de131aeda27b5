//! Times `find::measure::measure` in-process for `make bench-measure`
//! (scripts/bench_measure.py times trimesh + scipy doing the same sections, hulls and band
//! extents on the same file, and both as whole processes, and prints ratios).
//!
//! Usage: `cargo bench -p find --bench measure -- MESH [REPEATS]`: prints one JSON object
//! of the median seconds and the girths on stdout.

mod common;
use common::median;
use find::measure::{measure, MeasureOptions};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    if args.is_empty() {
        eprintln!("usage: measure MESH [REPEATS]");
        std::process::exit(2);
    }
    let mesh = find::io::read_mesh(std::path::Path::new(&args[0])).expect("read the input");
    let repeats: usize = args.get(1).map_or(7, |s| s.parse().expect("REPEATS is a number"));
    let (seconds, r) = median(repeats, || measure(&mesh, &MeasureOptions::default()).expect("measure"));
    println!(
        "{}",
        serde_json::json!({
            "faces": mesh.face_count(),
            "measure": seconds,
            "ball_girth_mm": r.measurements.ball_girth_mm,
            "instep_girth_mm": r.measurements.instep_girth_mm,
        })
    );
}
