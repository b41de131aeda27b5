//! Timings of the BVH, Loop and midpoint subdivision on a ~100K-face procedural foot.
//!
//! `cargo run --release -p find --example geometry_bench [DIR]` — with `DIR`, also writes
//! the mesh as `DIR/in_pos.bin` / `DIR/in_faces.bin` for timing pymeshlab on the same input.

use find::geometry::TriangleBvh;
use find::remesh::{subdivide, SubdivideOptions, SubdivisionScheme};
use glam::Vec3;
use std::time::Instant;

fn best_of<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..n {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.unwrap())
}

fn main() {
    let mesh = find::shapes::foot(91);
    println!("mesh: {} vertices, {} faces", mesh.vertex_count(), mesh.face_count());
    if let Some(dir) = std::env::args().nth(1) {
        let pos: Vec<u8> =
            mesh.positions.iter().flat_map(|p| p.to_array()).flat_map(f32::to_le_bytes).collect();
        let faces: Vec<u8> = mesh.faces.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
        std::fs::write(format!("{dir}/in_pos.bin"), pos).unwrap();
        std::fs::write(format!("{dir}/in_faces.bin"), faces).unwrap();
    }
    let (t, bvh) = best_of(5, || TriangleBvh::new(&mesh));
    println!("BVH build: {:.2} ms", t * 1e3);
    let samples: Vec<Vec3> = mesh
        .sample_surface(100_000, 1)
        .iter()
        .enumerate()
        .map(|(i, s)| s.position + Vec3::splat(((i % 7) as f32 - 3.0) * 0.002))
        .collect();
    let (t, _) =
        best_of(5, || samples.iter().map(|&p| bvh.closest_point(p).unwrap().distance_sq).sum::<f32>());
    println!("100K closest points, one thread: {:.2} ms", t * 1e3);
    let (t, _) = best_of(5, || bvh.closest_points(&samples));
    println!("100K closest points, rayon ({} threads): {:.2} ms", rayon::current_num_threads(), t * 1e3);
    for scheme in [SubdivisionScheme::Loop, SubdivisionScheme::Midpoint] {
        let o = SubdivideOptions { scheme, iterations: 1, min_faces: 0 };
        let (t, r) = best_of(5, || subdivide(&mesh, &o).unwrap());
        println!("{scheme:?} x1: {:.1} ms -> {} faces", t * 1e3, r.mesh.face_count());
    }
}
