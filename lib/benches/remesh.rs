//! Times the library's mesh work in-process for `make bench` (scripts/bench.py runs the
//! Python anchors on the same files and prints ratios).
//!
//! Usage: `cargo bench -p find --bench remesh -- MESH.ply OUT_DIR [REPEATS]`.
//! Prints one JSON object of median seconds per operation on stdout, and writes the
//! results (`ours-qem-10k.ply`, `ours-loop.ply`, `ours-midpoint.ply`) to OUT_DIR so the
//! driver can measure their quality with pymeshlab.

mod common;
use common::median;
use find::io::{self, PlyEncoding};
use find::remesh::{decimate, subdivide, DecimateOptions, SubdivideOptions, SubdivisionScheme};
use std::path::PathBuf;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    if args.len() < 2 {
        eprintln!("usage: remesh MESH.ply OUT_DIR [REPEATS] [TARGET_FACES]");
        std::process::exit(2);
    }
    let input = PathBuf::from(&args[0]);
    let out = PathBuf::from(&args[1]);
    let repeats: usize = args.get(2).map_or(5, |s| s.parse().expect("REPEATS is a number"));
    let target: usize = args.get(3).map_or(10_000, |s| s.parse().expect("TARGET_FACES is a number"));
    std::fs::create_dir_all(&out).expect("create OUT_DIR");

    let (read_ply, mesh) = median(repeats, || io::read_mesh(&input).expect("read the input"));
    let ply_out = out.join("ours-write.ply");
    let (write_ply, _) =
        median(repeats, || io::ply::write_ply(&ply_out, &mesh, PlyEncoding::BinaryLittleEndian).unwrap());
    let obj_out = out.join("ours-write.obj");
    let (write_obj, _) = median(repeats, || io::write_mesh(&obj_out, &mesh).unwrap());
    let (read_obj, _) = median(repeats, || io::read_mesh(&obj_out).unwrap());

    let opts = DecimateOptions { target_faces: target, ..DecimateOptions::DEFAULT };
    let (qem, low) = median(repeats, || decimate(&mesh, &opts).expect("decimate"));
    io::write_mesh(&out.join("ours-qem.ply"), &low.mesh).unwrap();
    let lp = SubdivideOptions { scheme: SubdivisionScheme::Loop, iterations: 1, min_faces: 0 };
    let (loop1, hi) = median(repeats, || subdivide(&mesh, &lp).expect("loop"));
    io::write_mesh(&out.join("ours-loop.ply"), &hi.mesh).unwrap();
    let mp = SubdivideOptions { scheme: SubdivisionScheme::Midpoint, ..lp };
    let (mid1, hi) = median(repeats, || subdivide(&mesh, &mp).expect("midpoint"));
    io::write_mesh(&out.join("ours-midpoint.ply"), &hi.mesh).unwrap();

    println!(
        "{{\"faces\": {}, \"read_ply\": {read_ply}, \"write_ply\": {write_ply}, \"read_obj\": {read_obj}, \
         \"write_obj\": {write_obj}, \"qem\": {qem}, \"qem_faces\": {}, \"loop\": {loop1}, \"midpoint\": {mid1}}}",
        mesh.face_count(),
        low.mesh.face_count()
    );
}
