//! `find-slice`: FIND's scan preprocessing. Cuts a raw foot scan at the shin, puts it in
//! the canonical frame (metres, +Z up the leg, +X heel → toes), re-cuts it at a uniform
//! height above its heel, caps the cut and marks the cap faces.

mod common;

use anyhow::Result;
use clap::Parser;
use common::{note, usage, Role};
use find::io::{MeshFormat, NpyArray, NpyData};
use find::slice::{self, Plane, SliceOptions};
use std::path::PathBuf;
use std::process::ExitCode;

const TOOL: &str = "find-slice";

/// Slice a raw foot scan (OBJ or PLY) at the shin into FIND's canonical frame, capped.
///
/// The slice plane is fitted to the scan's longest open boundary (the shin cut) unless
/// --plane gives it; the foot is then cut at --height above its heel and the cut
/// is capped. The output carries the `cap` face mask (in OBJ also as FIND's UV
/// convention: cap corners on a final `vt 0 0`).
///
/// Examples:
///   find-slice scan.obj -o sliced.obj
///   find-slice scan.ply -o sliced.ply --height 0.10 --transform sliced-T.npy
///   find-slice closed.ply -o cut.ply --plane 0,0,0.1,0,0,1 --at-plane
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    /// Input scan (.obj, .ply or .stl); `-` reads stdin (needs --format).
    input: PathBuf,

    /// Output mesh (.obj, .ply or .stl); `-` writes stdout (needs --output-format, or --format for both).
    #[arg(short, long)]
    output: PathBuf,

    /// Cut height above the heel's lowest point (or, with --from lowest, above the lowest
    /// point of the foot) along the slice plane's normal, metres [default: 0.08; a scan that
    /// ends lower is cut just under its own top, with a note; a height given is refused when
    /// the scan ends under it].
    #[arg(long, value_name = "H")]
    height: Option<f64>,

    /// What --height is measured from: `heel`, the lowest point of the foot's posterior
    /// third along +X, or `lowest`, the lowest point of the whole foot (for a leg cut that
    /// leans back from the sole, or a plantarflexed or tiptoe scan, the lowest point is a
    /// toe: a cut above it runs through the heel or keeps only the forefoot).
    #[arg(long, value_enum, default_value = "heel", value_name = "REF")]
    from: HeightFromArg,

    /// Cut at the slice plane itself instead of at --height.
    #[arg(long, conflicts_with = "height")]
    at_plane: bool,

    /// The scan's slice plane in input coordinates: a point on it (its centre) and its
    /// normal, pointing away from the foot (up the leg).
    #[arg(long, value_name = "px,py,pz,nx,ny,nz", allow_hyphen_values = true)]
    plane: Option<String>,

    /// Write the 4×4 float64 matrix from input to canonical coordinates as NPY, and a JSON
    /// sidecar (same name, .json) with the plane, the height and the ankle length.
    #[arg(long, value_name = "T.npy")]
    transform: Option<PathBuf>,

    /// Attach an existing cap face mask from an NPY list of face indices (e.g. FIND's
    /// templ_masked_faces.npy) before slicing: a closed mesh then gets its slice plane from
    /// the boundary of those faces.
    #[arg(long, value_name = "FACES.npy")]
    cap_mask: Option<PathBuf>,

    /// Refine the cap with extra vertices towards the cut's edge length.
    #[arg(long)]
    refine: bool,

    /// Keep every connected component (by default only the largest is kept).
    #[arg(long)]
    keep_all: bool,

    /// Which foot to slice when the scan holds both (by default a scan with two feet is refused).
    #[arg(long, value_enum, value_name = "SIDE")]
    foot: Option<common::FootArg>,

    /// Leave a standing scan's open sole open (by default it is closed from below, the new
    /// faces marked in the `fill` face mask).
    #[arg(long)]
    no_fill: bool,

    /// Vertices this close to the cut plane (metres) are moved onto it.
    #[arg(long, default_value_t = slice::DEFAULT_TOLERANCE)]
    tolerance: f64,

    #[command(flatten)]
    format: common::InputFormat,

    #[command(flatten)]
    units: common::UnitsArg,

    #[command(flatten)]
    output_format: common::OutputFormat,

    /// No messages on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

/// `--from`: what the cut height is measured from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum HeightFromArg {
    Heel,
    Lowest,
}

/// What to do, after the cross-flag checks.
#[derive(Debug)]
struct Config {
    options: SliceOptions,
    sidecar: Option<PathBuf>,
}

impl Config {
    fn new(args: &Args) -> Result<Config> {
        let plane = args.plane.as_deref().map(Plane::parse).transpose()?;
        let sidecar = match &args.transform {
            Some(t) if common::is_stdio(t) || find::io::atomic::is_direct(t) => {
                return usage(
                    "--transform needs a file name, not `-` or a device (it writes a .json beside it)",
                )
            }
            Some(t) => Some(t.with_extension("json")),
            None => None,
        };
        let config = Config {
            options: SliceOptions {
                plane,
                height: if args.at_plane { None } else { Some(args.height.unwrap_or(slice::DEFAULT_HEIGHT)) },
                lower_to_top: args.height.is_none(),
                from: match args.from {
                    HeightFromArg::Heel => slice::HeightFrom::Heel,
                    HeightFromArg::Lowest => slice::HeightFrom::Lowest,
                },
                tolerance: args.tolerance,
                refine: args.refine,
                keep_all_components: args.keep_all,
                foot: common::foot_choice(args.foot),
                fill_sole: !args.no_fill,
                check: true,
            },
            sidecar,
        };
        config.options.check()?;
        Ok(config)
    }
}

fn run() -> Result<ExitCode> {
    let args = common::parse_args::<Args>();
    let config = Config::new(&args)?;
    // No output over an input or over another output, before any work.
    common::Paths::new()
        .add("the input", &args.input, Role::Input)
        .add("-o", &args.output, Role::Output)
        .opt("--transform", args.transform.as_ref(), Role::Output)
        .opt("--transform's sidecar", config.sidecar.as_ref(), Role::Output)
        .opt("--cap-mask", args.cap_mask.as_ref(), Role::Input)
        .all("--sidecars", args.output_format.known_sidecars(&args.output, &[]), Role::Output)
        .check()?;
    let out_format = args.output_format.or(&args.format);
    common::mesh_format(&args.output, out_format)?;
    args.output_format.check_sidecars(&args.output)?;
    let mut mesh = args.units.read(&args.input, args.format.get(), args.quiet)?;
    if let Some(path) = &args.cap_mask {
        let mask = find::io::npy::read_face_mask(path, mesh.face_count())?;
        mesh.set_face_mask(find::mesh::CAP_ATTRIBUTE, &mask);
    }
    let started = std::time::Instant::now();
    let sliced = slice::slice(&mesh, &config.options).map_err(|e| e.with_path(&args.input))?;
    let elapsed = started.elapsed().as_secs_f64();
    // The output's open loops (for a warning) are counted on the second core while the
    // mesh is written: both are passes over the whole mesh (≈ 2 ms each at 100K faces).
    let mut out_mesh = std::borrow::Cow::Borrowed(&sliced.mesh);
    if common::mesh_format(&args.output, out_format)? == MeshFormat::Obj {
        find::io::obj::add_cap_carrier_uvs(out_mesh.to_mut());
    }
    // Every output staged first, renamed into place together at the end.
    let mut outputs = common::Outputs::new();
    let (open, staged) = rayon::join(
        || find::mesh::boundary_loops(&sliced.mesh).len(),
        || -> Result<()> {
            common::stage_mesh(&mut outputs, &args.output, out_format, &out_mesh)?;
            args.output_format.stage_sidecars(&mut outputs, &args.output, &out_mesh)
        },
    );
    staged?;
    if open > 0 {
        note(
            TOOL,
            args.quiet,
            format!(
                "{}: warning: the result has {open} open boundary loops (the scan has holes below the cut)",
                args.input.display()
            ),
        );
    }
    if let (Some(t), Some(side)) = (&args.transform, &config.sidecar) {
        let m = sliced.matrix();
        // Row-major 4×4, as numpy reads it.
        let rows: Vec<f64> = (0..4).flat_map(|r| (0..4).map(move |c| m.col(c)[r])).collect();
        common::stage_npy(&mut outputs, t, &NpyArray { shape: vec![4, 4], data: NpyData::F64(rows) })?;
        let mut doc = sliced.report();
        doc["input"] = args.input.display().to_string().into();
        let text = serde_json::to_string_pretty(&doc)? + "\n";
        common::stage_text(&mut outputs, side, &text)?;
    }
    outputs.commit()?;
    let quiet = args.quiet || common::is_stdio(&args.output);
    if let Some(c) = &sliced.convention {
        let mut read = format!("read as: {c}; a {} foot", sliced.side.unwrap_or("left"));
        if sliced.fill_faces > 0 {
            read += &format!(
                "; the open sole closed from below with {} faces (marked `fill`)",
                sliced.fill_faces
            );
        }
        if let Some(o) = &sliced.left_out {
            read += &format!("; left out: {o}");
        }
        note(TOOL, quiet, format!("{}: {read}", args.input.display()));
    }
    if let (Some(asked), Some(h)) = (sliced.lowered_from, sliced.height) {
        let from = match sliced.from {
            slice::HeightFrom::Heel => "heel",
            slice::HeightFrom::Lowest => "lowest point",
        };
        note(
            TOOL,
            quiet,
            format!(
                "{}: the scan ends under the default {:.0} cm above its {from}: cut at {:.1} cm instead, at (or just under) the scan's own top (--height asks for a height, and refuses a scan that ends under it)",
                args.input.display(),
                asked * 100.0,
                h * 100.0
            ),
        );
    }
    note(
        TOOL,
        quiet,
        format!(
            "{} faces -> {} faces ({} cap faces in {} loops), ankle length {:.4} m, in {:.3} s",
            mesh.face_count(),
            out_mesh.face_count(),
            sliced.cap.faces,
            sliced.cap.loops,
            sliced.ankle_length,
            elapsed
        ),
    );
    Ok(ExitCode::SUCCESS)
}

common::tool_main!(Args);

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn config(argv: &[&str]) -> Result<Config> {
        let mut full = vec![TOOL, "in.ply", "-o", "out.ply"];
        full.extend_from_slice(argv);
        Config::new(&Args::try_parse_from(full)?)
    }

    #[test]
    fn flags_become_options() {
        let c = config(&["--plane", "0,0,0.1,0,0,-2", "--at-plane", "--transform", "t.npy"]).unwrap();
        let p = c.options.plane.unwrap();
        assert_eq!(p.normal, DVec3::NEG_Z);
        assert_eq!(c.options.height, None);
        assert_eq!(c.sidecar, Some(PathBuf::from("t.json")));
        assert_eq!(config(&[]).unwrap().options.height, Some(slice::DEFAULT_HEIGHT));
        for bad in [
            &["--plane", "1,2,3"][..],
            &["--plane", "0,0,0,0,0,0"],
            &["--plane", "0,0,nan,0,0,1"],
            &["--height=-1"],
            &["--height", "0"],
            &["--transform", "-"],
        ] {
            let e = config(bad).unwrap_err();
            assert!(common::is_usage(&e), "{bad:?}: {e}");
        }
    }
}
