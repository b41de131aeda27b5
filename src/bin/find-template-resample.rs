//! `find-template-resample`: a template mesh at any resolution.
//!
//! Decimates (quadric edge collapse) or subdivides (Loop, midpoint) a mesh towards a face
//! count, carrying colours, UVs, face masks, labels and keypoints across, and optionally
//! writes for every new vertex its source face and barycentric coordinates in the input.

mod common;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use common::{note, usage, Role};
use find::io::{npy, NpyArray, NpyData};
use find::remesh::{self, DecimateOptions, Plan, Resampled, SubdivisionScheme};
use std::path::PathBuf;
use std::process::ExitCode;

const TOOL: &str = "find-template-resample";

/// How to change the resolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Method {
    /// Quadric edge collapse when reducing; midpoint subdivision then quadric edge
    /// collapse to the exact count when increasing.
    Auto,
    /// Quadric edge-collapse decimation (Garland–Heckbert, MeshLab's controls).
    Qem,
    /// Loop subdivision (smooths the surface).
    Loop,
    /// Midpoint 1-to-4 subdivision (keeps the surface).
    Midpoint,
}

/// Resample a mesh (OBJ or PLY) to another resolution, carrying its attributes.
///
/// Examples:
///   find-template-resample template.obj -o template-10k.ply --faces 10000
///   find-template-resample template.obj -o dense.ply --method loop --iterations 2
///   find-template-resample in.ply -o out.ply --faces 2000 --map map.npy
///   cat in.ply | find-template-resample - --format ply -o - --faces 5000 > out.ply
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    /// Input mesh (.obj, .ply or .stl); `-` reads stdin (needs --format).
    input: PathBuf,

    /// Output mesh (.obj, .ply or .stl); `-` writes stdout (needs --output-format, or --format for both).
    #[arg(short, long)]
    output: PathBuf,

    /// Target number of faces. Decimation lands within 1 % of it (usually exactly);
    /// with loop/midpoint, subdivide until at least this many faces.
    #[arg(short = 'n', long)]
    faces: Option<usize>,

    /// Resampling method.
    #[arg(short, long, value_enum, default_value_t = Method::Auto)]
    method: Method,

    /// Number of subdivision iterations (loop/midpoint), instead of --faces.
    #[arg(short = 'k', long)]
    iterations: Option<usize>,

    /// Write, for every output vertex, its source face and barycentric coordinates in the
    /// input: an N×4 float64 NPY of rows [face, w0, w1, w2].
    #[arg(long, value_name = "MAP.npy")]
    map: Option<PathBuf>,

    /// Attach a per-face mask from an NPY list of face indices (e.g. FIND's
    /// templ_masked_faces.npy as `cap`); repeatable. The mask is carried to the output.
    #[arg(long = "face-mask", value_name = "NAME=FACES.npy")]
    face_masks: Vec<String>,

    /// Write a face mask of the output as an NPY list of face indices (int64); repeatable.
    #[arg(long = "write-face-mask", value_name = "NAME=FACES.npy")]
    write_face_masks: Vec<String>,

    #[command(flatten)]
    keypoints: common::KeypointsArg,

    #[command(flatten)]
    format: common::InputFormat,

    #[command(flatten)]
    output_format: common::OutputFormat,

    /// Fail (exit 1, nothing written) when decimation cannot reach --faces; by default the
    /// nearest mesh reached is written, as MeshLab does, with a note saying so.
    #[arg(long)]
    exact: bool,

    /// QEM: keep boundary vertices in place.
    #[arg(long)]
    preserve_boundary: bool,

    /// QEM: weight of the boundary-preserving quadrics.
    #[arg(long, default_value_t = DecimateOptions::DEFAULT.boundary_weight)]
    boundary_weight: f64,

    /// QEM: refuse collapses that flip face normals.
    #[arg(long)]
    preserve_normal: bool,

    /// QEM: accepted for parity with MeshLab; topology (genus, components, boundary loops)
    /// is always preserved.
    #[arg(long)]
    preserve_topology: bool,

    /// QEM: put merged vertices on an endpoint, not at the quadric's minimum.
    #[arg(long)]
    no_optimal_placement: bool,

    /// QEM: add planar quadrics so flat regions keep well-shaped triangles.
    #[arg(long)]
    planar_quadric: bool,

    /// QEM: weight of the planar quadrics.
    #[arg(long, default_value_t = DecimateOptions::DEFAULT.planar_weight)]
    planar_weight: f64,

    /// QEM: penalise collapses making triangles of lower quality than this (0–1).
    #[arg(long, default_value_t = DecimateOptions::DEFAULT.quality_threshold)]
    quality_threshold: f64,

    /// No messages on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

/// What to do, after the cross-flag checks.
#[derive(Debug)]
struct Config {
    args: Args,
    plan: Plan,
}

impl Config {
    fn new(args: Args) -> Result<Config> {
        let plan = match (args.method, args.faces, args.iterations) {
            (_, Some(0), _) => return usage("--faces must be at least 1"),
            (Method::Qem | Method::Auto, _, Some(_)) => {
                return usage("--iterations goes with --method loop or midpoint")
            }
            (_, None, None) => return usage("say how many faces with --faces N (or --iterations K)"),
            (Method::Qem, Some(n), None) => Plan::Decimate(n),
            (Method::Auto, Some(n), None) => Plan::Faces(n),
            (Method::Loop | Method::Midpoint, faces, iterations) => {
                if faces.is_some() && iterations.is_some() {
                    return usage("give --faces or --iterations, not both");
                }
                let scheme = if args.method == Method::Loop {
                    SubdivisionScheme::Loop
                } else {
                    SubdivisionScheme::Midpoint
                };
                Plan::Subdivide { scheme, iterations: iterations.unwrap_or(0), min_faces: faces.unwrap_or(0) }
            }
        };
        Ok(Config { args, plan })
    }

    fn decimate_options(&self) -> DecimateOptions {
        let a = &self.args;
        DecimateOptions {
            preserve_boundary: a.preserve_boundary,
            boundary_weight: a.boundary_weight,
            preserve_normal: a.preserve_normal,
            preserve_topology: a.preserve_topology,
            optimal_placement: !a.no_optimal_placement,
            planar_quadric: a.planar_quadric,
            planar_weight: a.planar_weight,
            quality_threshold: a.quality_threshold,
            exact: a.exact,
            ..DecimateOptions::DEFAULT
        }
    }
}

/// Splits `NAME=PATH`.
fn name_and_path(spec: &str, flag: &str) -> Result<(String, PathBuf)> {
    match spec.split_once('=') {
        Some((n, p)) if !n.is_empty() && !p.is_empty() => Ok((n.to_string(), PathBuf::from(p))),
        _ => usage(format!("{flag} expects NAME=FILE.npy, got '{spec}'")),
    }
}

/// Memory an output face of an upsampling takes, bytes (1.2 KB measured, with a margin).
const RESAMPLE_BYTES_PER_FACE: f64 = 1500.0;

fn run() -> Result<ExitCode> {
    let args = common::parse_args::<Args>();
    // Check the flags that need no input before reading it.
    args.output_format.check_sidecars(&args.output)?;
    let masks: Vec<(String, PathBuf)> =
        args.face_masks.iter().map(|s| name_and_path(s, "--face-mask")).collect::<Result<_>>()?;
    let out_masks: Vec<(String, PathBuf)> =
        args.write_face_masks.iter().map(|s| name_and_path(s, "--write-face-mask")).collect::<Result<_>>()?;
    // No output over an input or over another output, before any work.
    let mask_names: Vec<&str> = masks.iter().chain(&out_masks).map(|(n, _)| n.as_str()).collect();
    let mut paths = common::Paths::new()
        .add("the input", &args.input, Role::Input)
        .add("-o", &args.output, Role::Output)
        .opt("--map", args.map.as_ref(), Role::Output)
        .opt("--keypoints", args.keypoints.keypoints.as_ref(), Role::Input)
        .all("--sidecars", args.output_format.known_sidecars(&args.output, &mask_names), Role::Output);
    for (name, path) in &masks {
        paths = paths.add(format!("--face-mask {name}"), path, Role::Input);
    }
    for (name, path) in &out_masks {
        paths = paths.add(format!("--write-face-mask {name}"), path, Role::Output);
    }
    paths.check()?;
    let out_format = args.output_format.or(&args.format);
    let config = Config::new(args)?;
    let args = &config.args;
    common::mesh_format(&args.output, out_format)?;

    let mut mesh = common::read_mesh(&args.input, args.format.get())?;
    for (name, path) in &masks {
        let mask = npy::read_face_mask(path, mesh.face_count())?;
        mesh.set_face_mask(name, &mask);
    }
    args.keypoints.attach(&mut mesh, &args.input)?;
    let quiet = args.quiet;
    let report = mesh.validate().map_err(|e| e.with_path(&args.input))?;
    if report.degenerate_faces() > 0 {
        note(
            TOOL,
            quiet,
            format!("{}: {} degenerate faces", args.input.display(), report.degenerate_faces()),
        );
    }
    let in_faces = mesh.face_count();
    // An output larger than the input is built through subdivision and refinement: about
    // 1.2 KB of memory an output face (measured: 1.2 GB for 1,000,000 from 4,000).
    let out_faces = match config.plan {
        Plan::Faces(n) | Plan::Decimate(n) => n as f64,
        Plan::Subdivide { iterations, min_faces, .. } => {
            (in_faces as f64 * 4f64.powi(iterations.min(64) as i32)).max(min_faces as f64)
        }
    };
    if out_faces > in_faces as f64 {
        let (flag, value) = match (args.iterations, args.faces) {
            (Some(k), _) => ("--iterations", k),
            (None, n) => ("--faces", n.unwrap_or(0)),
        };
        let each = format!(
            "{} output faces, about 1.5 KB each",
            common::counts::with_commas(out_faces.min(1e18) as usize)
        );
        common::counts::check_memory(flag, value, out_faces, RESAMPLE_BYTES_PER_FACE, &each)?;
    }
    let started = std::time::Instant::now();
    let bar = common::spinner("resampling", quiet);
    let resampled: Resampled = remesh::resample(&mesh, config.plan, &config.decimate_options())
        .map_err(|e| e.with_path(&args.input))?;
    bar.finish_and_clear();
    // Every output staged first, renamed into place together at the end.
    let mut outputs = common::Outputs::new();
    common::stage_mesh(&mut outputs, &args.output, out_format, &resampled.mesh)?;
    args.output_format.stage_sidecars(&mut outputs, &args.output, &resampled.mesh)?;
    if let Some(map) = &args.map {
        common::stage_npy(&mut outputs, map, &resampled.map.to_npy())?;
    }
    for (name, path) in &out_masks {
        let mask = resampled
            .mesh
            .face_mask(name)
            .with_context(|| format!("--write-face-mask: the output has no face mask '{name}'"))?;
        let idx: Vec<i64> = mask.iter().enumerate().filter(|(_, &m)| m).map(|(i, _)| i as i64).collect();
        common::stage_npy(&mut outputs, path, &NpyArray { shape: vec![idx.len()], data: NpyData::I64(idx) })?;
    }
    outputs.commit()?;
    if let Plan::Faces(n) | Plan::Decimate(n) = config.plan {
        if resampled.mesh.face_count() > n {
            // Said even with --quiet: the output is not what was asked for.
            note(
                TOOL,
                false,
                format!(
                    "{}: the target of {n} faces is unreachable (every remaining collapse would break the \
                     topology or a constraint): wrote the nearest, {} faces (--exact makes this an error)",
                    args.output.display(),
                    resampled.mesh.face_count()
                ),
            );
        }
    }
    note(
        TOOL,
        quiet || common::is_stdio(&args.output),
        format!(
            "{} faces -> {} faces, {} vertices in {:.3} s",
            in_faces,
            resampled.mesh.face_count(),
            resampled.mesh.vertex_count(),
            started.elapsed().as_secs_f64()
        ),
    );
    Ok(ExitCode::SUCCESS)
}

common::tool_main!(Args);

#[cfg(test)]
mod tests {
    use super::*;

    fn config(argv: &[&str]) -> Result<Config> {
        let mut full = vec![TOOL, "in.ply", "-o", "out.ply"];
        full.extend_from_slice(argv);
        Config::new(Args::try_parse_from(full)?)
    }

    #[test]
    fn methods_make_plans() {
        assert_eq!(config(&["--faces", "10"]).unwrap().plan, Plan::Faces(10));
        assert_eq!(config(&["--faces", "10", "-m", "qem"]).unwrap().plan, Plan::Decimate(10));
        let p = config(&["--method", "loop", "-k", "2"]).unwrap().plan;
        assert_eq!(p, Plan::Subdivide { scheme: SubdivisionScheme::Loop, iterations: 2, min_faces: 0 });
    }

    #[test]
    fn conflicting_flags_are_usage_errors() {
        for argv in [
            &["--faces", "0"][..],
            &[],
            &["--method", "qem", "-k", "1"],
            &["-m", "loop", "-n", "5", "-k", "1"],
        ] {
            let e = config(argv).unwrap_err();
            assert!(common::is_usage(&e), "{argv:?}: {e}");
        }
        assert!(name_and_path("cap", "--face-mask").is_err());
        assert_eq!(
            name_and_path("cap=a.npy", "--face-mask").unwrap(),
            ("cap".into(), PathBuf::from("a.npy"))
        );
    }
}
