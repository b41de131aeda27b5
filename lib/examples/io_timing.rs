//! Times reading and writing a ~100K-face mesh (`shapes::foot(91)`) as binary PLY and OBJ.
//!
//! `cargo run --release -p find --example io_timing -- OUTDIR [REPEATS]` writes
//! `OUTDIR/foot91.ply` and `OUTDIR/foot91.obj` (for comparing other tools on the same
//! files) and prints the best time of each step over REPEATS runs (default 10).

use find::io::{self, PlyEncoding};
use std::path::PathBuf;
use std::time::Instant;

fn best(repeats: usize, mut f: impl FnMut()) -> f64 {
    (0..repeats)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().expect("usage: io_timing OUTDIR [REPEATS]"));
    let repeats: usize = args.next().map_or(10, |s| s.parse().expect("REPEATS is a number"));
    let mut mesh = find::shapes::foot(91);
    mesh.uvs = None; // trimesh would split vertices on seams; compare like with like
    println!(
        "mesh: {} vertices, {} faces (colours, keypoints, cap and sole masks)",
        mesh.vertex_count(),
        mesh.face_count()
    );
    let ply = dir.join("foot91.ply");
    let obj = dir.join("foot91.obj");
    let w_ply = best(repeats, || io::ply::write_ply(&ply, &mesh, PlyEncoding::BinaryLittleEndian).unwrap());
    let r_ply = best(repeats, || {
        io::read_mesh(&ply).unwrap();
    });
    let r_ply_raw = best(repeats, || {
        io::ply::read_ply(&ply).unwrap();
    });
    let m2 = io::read_mesh(&ply).unwrap();
    let validate = best(repeats, || {
        m2.validate().unwrap();
    });
    let bytes = best(repeats, || {
        std::fs::read(&ply).unwrap();
    });
    println!(
        "  (PLY parse without validation {:.1} ms, of which file read {:.1} ms; validate {:.1} ms)",
        r_ply_raw * 1e3,
        bytes * 1e3,
        validate * 1e3
    );
    let w_obj = best(repeats, || io::obj::write_obj(&obj, &mesh).unwrap());
    let r_obj = best(repeats, || {
        io::read_mesh(&obj).unwrap();
    });
    println!("binary PLY: read {:.1} ms, write {:.1} ms", r_ply * 1e3, w_ply * 1e3);
    println!("OBJ:        read {:.1} ms, write {:.1} ms", r_obj * 1e3, w_obj * 1e3);
}
