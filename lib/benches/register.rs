//! Times registration and chamfer in-process for `make bench` (scripts/bench.py times
//! scipy's cKDTree chamfer on the same points and prints ratios).
//!
//! Usage: `cargo bench -p find --bench register -- OUT_DIR [REPEATS]`.
//!
//! - one registration (the tool's defaults) of a ~10K-face procedural foot to a ~100K-face
//!   foot moved by a known transform, with the errors of the recovered parameters;
//! - one chamfer evaluation between 5000 ↔ 5000 surface samples (both KD-trees built and
//!   both directions queried each time), on all threads and on one.
//!
//! Writes the two sample sets to OUT_DIR/chamfer-a.txt and chamfer-b.txt and prints one
//! JSON object on stdout.

mod common;
use common::median;
use find::register::params::rotation_angle_between;
use find::register::{self, chamfer, ChamferOptions, Convention, Params, RegisterOptions};
use glam::{DVec3, Vec3};
use std::path::PathBuf;

fn write_points(path: &std::path::Path, points: &[Vec3]) {
    let s: String = points.iter().map(|p| format!("{} {} {}\n", p.x, p.y, p.z)).collect();
    std::fs::write(path, s).expect("write points");
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    if args.is_empty() {
        eprintln!("usage: register OUT_DIR [REPEATS]");
        std::process::exit(2);
    }
    let out = PathBuf::from(&args[0]);
    let repeats: usize = args.get(1).map_or(3, |s| s.parse().expect("REPEATS is a number"));
    std::fs::create_dir_all(&out).expect("create OUT_DIR");

    let template = find::shapes::foot(29); // 10,092 faces
    let truth = Params {
        translation: DVec3::new(0.031, -0.022, 0.017),
        rotation: DVec3::new(2.1, -0.8, 2.9),
        scale: DVec3::new(1.12, 0.91, 1.05),
    };
    let scan = truth.apply_mesh(Convention::RowVector, &find::shapes::foot(91)); // 99,372 faces
                                                                                 // Whole surfaces, as the figures in docs/benchmarks.md were measured.
    let opts = RegisterOptions::WHOLE;
    let errors = |p: &Params| {
        let deg =
            rotation_angle_between(p.linear(opts.convention), truth.linear(opts.convention)).to_degrees();
        let mm = (p.translation - truth.translation).length() * 1e3;
        let pct = ((p.scale - truth.scale) / truth.scale).abs().max_element() * 100.0;
        (deg, mm, pct)
    };
    // Without the warm-up (every step at the full sample count), then the defaults.
    let full = RegisterOptions { warmup_samples: 0, ..opts.clone() };
    let (full_s, rf) =
        median(repeats, || register::register(&template, &scan, &full, &|| {}).expect("registration"));
    let (reg_s, r) =
        median(repeats, || register::register(&template, &scan, &opts, &|| {}).expect("registration"));
    let (deg, mm, pct) = errors(&r.params);
    let (fdeg, fmm, fpct) = errors(&rf.params);

    // The registered template against the scan: the pairs a registration step sees.
    let moved = r.params.apply_mesh(opts.convention, &template);
    let a: Vec<Vec3> = moved.sample_surface_points(5000, 1);
    let b: Vec<Vec3> = scan.sample_surface_points(5000, 2);
    write_points(&out.join("chamfer-a.txt"), &a);
    write_points(&out.join("chamfer-b.txt"), &b);
    let co = ChamferOptions::default();
    let reps = repeats.max(1) * 20;
    let (ch_s, c) = median(reps, || chamfer::chamfer(&a, &b, &co).expect("chamfer"));
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a thread pool");
    let (ch1_s, _) = one.install(|| median(reps, || chamfer::chamfer(&a, &b, &co).expect("chamfer")));
    println!(
        "{{\"template_faces\": {}, \"scan_faces\": {}, \"register\": {reg_s}, \"iterations\": {}, \
         \"samples\": {}, \"errors\": {{\"deg\": {deg}, \"mm\": {mm}, \"scale_pct\": {pct}}}, \
         \"register_no_warmup\": {full_s}, \"errors_no_warmup\": {{\"deg\": {fdeg}, \"mm\": {fmm}, \"scale_pct\": {fpct}}}, \
         \"chamfer\": {ch_s}, \"chamfer_1thread\": {ch1_s}, \"threads\": {}, \
         \"forward\": {}, \"backward\": {}}}",
        template.face_count(),
        scan.face_count(),
        r.iterations,
        opts.samples,
        rayon::current_num_threads(),
        c.forward,
        c.backward
    );
}
