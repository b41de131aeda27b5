//! Decimates a procedural or OBJ mesh and reports the time, for benchmarking and for the
//! comparison against pymeshlab:
//!
//! ```text
//! cargo run --release -p find --example decimate -- foot:91 10000 out.obj [input.obj]
//! ```
//! The first argument is `foot:N`, `sphere:N`, `grid:N` (with a bump), or a path to an OBJ.
//! `--plain` drops UVs, masks and keypoints first (no feature constraints).
//! It writes the input beside the output as `<out>.input.obj` when it is procedural.

use find::mesh::Mesh;
use find::remesh::{decimate, DecimateOptions};
use glam::Vec3;
use std::io::Write;
use std::time::Instant;

fn write_obj(m: &Mesh, path: &str) {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path).expect("create output"));
    for p in &m.positions {
        writeln!(w, "v {:.9} {:.9} {:.9}", p.x, p.y, p.z).unwrap();
    }
    for f in &m.faces {
        writeln!(w, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1).unwrap();
    }
}

fn read_obj(path: &str) -> Mesh {
    let (models, _) = tobj::load_obj(path, &tobj::LoadOptions { triangulate: true, ..Default::default() })
        .expect("read OBJ");
    let m = &models[0].mesh;
    let positions = m.positions.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    let faces = m.indices.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    Mesh::new(positions, faces)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let src = args.get(1).map(String::as_str).unwrap_or("foot:91");
    let target: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let out = args.get(3).filter(|a| !a.starts_with("--")).cloned();
    let preserve_boundary = args.iter().any(|a| a == "--preserve-boundary");
    let mesh = match src.split_once(':') {
        Some(("foot", n)) => find::shapes::foot(n.parse().unwrap()),
        Some(("sphere", n)) => find::shapes::cube_sphere(n.parse().unwrap()),
        Some(("grid", n)) => find::shapes::grid(n.parse().unwrap(), 0.2),
        _ => read_obj(src),
    };
    let mut mesh = mesh;
    if args.iter().any(|a| a == "--plain") {
        mesh = Mesh::new(mesh.positions, mesh.faces);
    }
    let opts = DecimateOptions { target_faces: target, preserve_boundary, ..DecimateOptions::DEFAULT };
    let mut best = f64::INFINITY;
    let mut res = None;
    for _ in 0..3 {
        let t = Instant::now();
        let r = decimate(&mesh, &opts).expect("decimate");
        best = best.min(t.elapsed().as_secs_f64());
        res = Some(r);
    }
    let res = res.unwrap();
    println!("{} faces -> {} faces in {:.3} s (best of 3)", mesh.face_count(), res.mesh.face_count(), best);
    if let Some(out) = out {
        write_obj(&res.mesh, &out);
        if src.contains(':') {
            write_obj(&mesh, &format!("{out}.input.obj"));
        }
    }
}
