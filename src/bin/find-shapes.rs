//! `find-shapes`: procedural meshes for demos, tests and benchmarks.

mod common;

use anyhow::Result;
use clap::{Parser, ValueEnum};
use find::shapes;
use std::path::PathBuf;
use std::process::ExitCode;

const TOOL: &str = "find-shapes";

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Shape {
    /// A foot-like closed surface in the FIND frame (metres, +X heel→toe, +Z up) with a
    /// flat cap (`cap` face mask), a `sole` mask, vertex colours, UVs and keypoints.
    Foot,
    /// A unit sphere from a subdivided cube (six UV charts, so it has seams).
    Sphere,
    /// An open unit square sheet with a bump in the middle (one boundary loop).
    Grid,
    /// A torus (genus 1).
    Torus,
    /// The foot as a raw scan: open at the ankle (no cap), placed with a random rotation
    /// and translation (see --seed); input for find-slice.
    Scan,
}

/// Write a procedural mesh (OBJ or PLY) of about the requested face count.
///
/// Examples:
///   find-shapes foot --faces 100000 -o foot.ply
///   find-shapes scan --faces 200000 --seed 7 -o raw-scan.ply
///   find-shapes sphere --faces 5000 -o - --output-format obj | head
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    /// Which shape.
    #[arg(value_enum)]
    shape: Shape,

    /// Approximate number of faces (the nearest the shape's grid allows); at most what the
    /// memory available holds (about 150 bytes a face).
    #[arg(short = 'n', long, default_value_t = 20_000)]
    faces: usize,

    /// Output mesh (.obj, .ply or .stl); `-` writes stdout (needs --output-format).
    #[arg(short, long)]
    output: PathBuf,

    #[command(flatten)]
    output_format: common::OutputFormat,

    /// Seed of the random placement of `scan`.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    /// No messages (accepted as every tool accepts it; find-shapes writes none but errors).
    #[arg(short, long)]
    quiet: bool,
}

fn run() -> Result<ExitCode> {
    let args = common::parse_args::<Args>();
    if args.faces < 12 {
        return common::usage("--faces must be at least 12");
    }
    // About 120 bytes a face with its vertices, colours and UVs (measured: 241 MB for 2,000,000).
    common::counts::check_memory("--faces", args.faces, args.faces as f64, 150.0, "about 150 bytes a face")?;
    common::mesh_format(&args.output, args.output_format.get())?;
    args.output_format.check_sidecars(&args.output)?;
    common::Paths::new()
        .add("-o", &args.output, common::Role::Output)
        .all("--sidecars", args.output_format.known_sidecars(&args.output, &[]), common::Role::Output)
        .check()?;
    let f = args.faces as f64;
    let mesh = match args.shape {
        // 12 n² faces.
        Shape::Foot => shapes::foot(((f / 12.0).sqrt().round() as usize).max(1)),
        Shape::Sphere => shapes::cube_sphere(((f / 12.0).sqrt().round() as usize).max(1)),
        // 2 n² faces.
        Shape::Grid => shapes::grid(((f / 2.0).sqrt().round() as usize).max(1), 0.2),
        // 2 n m faces with n = 2 m.
        Shape::Scan => shapes::raw_scan(((f / 12.0).sqrt().round() as usize).max(1), args.seed).0,
        Shape::Torus => {
            let m = ((f / 4.0).sqrt().round() as usize).max(3);
            shapes::torus(1.0, 0.35, 2 * m, m)
        }
    };
    let mut outputs = common::Outputs::new();
    common::stage_mesh(&mut outputs, &args.output, args.output_format.get(), &mesh)?;
    args.output_format.stage_sidecars(&mut outputs, &args.output, &mesh)?;
    outputs.commit()?;
    Ok(ExitCode::SUCCESS)
}

common::tool_main!(Args);
