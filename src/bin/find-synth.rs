//! `find-synth`: writes a Foot3D-like synthetic dataset of textured, articulated left-foot
//! scans with known ground truth (shape, pose, texture, keypoints, placement, cut plane).

mod common;

use anyhow::Result;
use clap::{Parser, ValueEnum};
use common::{note, usage};
use find::synth::{self, DatasetOptions, Extras, Placement, ScanOptions, Scanner};
use std::path::PathBuf;
use std::process::ExitCode;

const TOOL: &str = "find-synth";

/// Write a synthetic Foot3D-like dataset: DIR/NNNN/S/NNNN-S.obj + .mtl + .png per scan and
/// one DIR/annotations.json (Foot3D's schema plus a `synth` ground-truth block per scan).
///
/// Each subject (Foot ID 0001, 0002, …) has its own identity and skin texture; its scans
/// (Scan ID A, B, …) differ in pose, scan A being the T-pose. The leg is cut by a tilted
/// plane and left open at the shin; the foot is loosely placed in space. The same seed
/// gives byte-identical files. The folder is written in one go (temporary folder, then a
/// rename), so a failure leaves nothing behind.
///
/// Examples:
///   find-synth -o data --subjects 8 --scans-per-subject 3 --faces 20000 --seed 0
///   find-synth -o big --subjects 34 --scans-per-subject 4 --faces 100000 --holes 3
///   find-synth --slice data -o sliced --slice-height 0.08
///   find-synth --template -o template-2k.ply --faces 2000
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    /// Output folder (must not exist or be empty; with --force it may hold an earlier
    /// find-synth dataset, and nothing else).
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,

    /// Number of subjects (Foot IDs).
    #[arg(long, default_value_t = 8)]
    subjects: usize,

    /// Scans per subject (Scan IDs A, B, …; A is the T-pose), at most 26.
    #[arg(long, default_value_t = 3)]
    scans_per_subject: usize,

    /// Faces per scan (exact, unless --holes cuts some away).
    #[arg(long, default_value_t = synth::DEFAULT_FACES)]
    faces: usize,

    /// Dataset seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    /// Texture side in pixels (default: from the face count, cells of at least 8 pixels).
    #[arg(long, value_name = "PX")]
    texture_size: Option<u32>,

    /// Shin cut height range above the floor, metres: LOW,HIGH.
    #[arg(long, default_value = "0.11,0.15", value_name = "LOW,HIGH")]
    cut_height: String,

    /// Largest extra tilt of the cut plane, degrees.
    #[arg(long, default_value_t = 10.0, value_name = "DEG")]
    cut_tilt: f64,

    /// Scanner noise σ range along the normal, millimetres: LOW,HIGH.
    #[arg(long, default_value = "0.03,0.1", value_name = "LOW,HIGH")]
    noise_mm: String,

    /// Largest number of small holes per scan.
    #[arg(long, default_value_t = 0, value_name = "N")]
    holes: usize,

    /// Rigid placement of each scan.
    #[arg(long, value_enum, default_value_t = PlacementArg::Loose)]
    placement: PlacementArg,

    /// The scanner's convention: where each scan is open, closed or flat.
    #[arg(long, value_enum, default_value_t = ScannerArg::Shin)]
    scanner: ScannerArg,

    /// Add a piece of the floor under each foot (a flat sheet 3 mm below the sole).
    #[arg(long)]
    floor_fragment: bool,

    /// Put the right foot (the left one mirrored) beside each left foot, in one file.
    #[arg(long)]
    both_feet: bool,

    /// Write every corner as its own vertex (a triangle soup, as trimesh writes a textured scan).
    #[arg(long)]
    soup: bool,

    /// Instead of generating: slice every scan of this find-synth folder into -o DIR with
    /// find-slice's code (FIND's "Meshes_sliced"), textures kept, keypoints renumbered.
    #[arg(long, value_name = "RAW_DIR")]
    slice: Option<PathBuf>,

    /// Cut height of --slice (and --template) above the heel's lowest point, metres.
    #[arg(long, default_value_t = find::slice::DEFAULT_HEIGHT, value_name = "H")]
    slice_height: f64,

    /// Instead of a dataset: write a FIND-style template mesh to -o (.ply keeps the `cap`
    /// and `sole` face masks and the 12 keypoints): the template identity in the T-pose,
    /// noise-free, sliced at --slice-height like the scans, capped, at exactly --faces
    /// faces. A foot with five toes for find-train.
    #[arg(long, conflicts_with = "slice")]
    template: bool,

    /// Also write a contact sheet of every written scan (find-render's shading) to this PNG.
    #[arg(long, value_name = "SHEET.png")]
    preview: Option<PathBuf>,

    /// Replace DIR when it holds an earlier find-synth output (marked by its .find-output
    /// file), never a folder holding anything else; with --template, replace the mesh file.
    #[arg(long)]
    force: bool,

    /// Worker threads (default: all cores).
    #[arg(short = 'j', long)]
    threads: Option<usize>,

    #[command(flatten)]
    output_format: common::OutputFormat,

    /// No messages or progress on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum PlacementArg {
    /// Foot3D-like: yaw N(0, 10°), pitch and roll N(0, 5°), ±50 mm.
    Loose,
    /// Any yaw, ±15° tilt, ±50 mm.
    Random,
    /// The canonical frame (no placement).
    Canonical,
    /// Any orientation (a uniformly random rotation), ±50 mm.
    Any,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ScannerArg {
    /// Foot in the air, the leg cut open at the shin (Foot3D's non-weight-bearing scans).
    Shin,
    /// Standing on the floor: open at the sole (never seen) and at the shin.
    Standing,
    /// Standing: open at the sole, the top closed and rounded (a surface reconstruction's).
    StandingClosed,
    /// A retail scanner: standing on glass, the sole pressed flat, the leg cut flat across and closed.
    FlatCut,
}

fn pair(s: &str, what: &str) -> Result<(f64, f64)> {
    let v: Vec<f64> = match s.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<Vec<_>, _>>() {
        Ok(v) if v.len() == 2 && v.iter().all(|x| x.is_finite()) => v,
        _ => return usage(format!("{what} expects two numbers LOW,HIGH, got '{s}'")),
    };
    if v[0] > v[1] {
        return usage(format!("{what}: LOW {} is above HIGH {}", v[0], v[1]));
    }
    Ok((v[0], v[1]))
}

fn options(args: &Args) -> Result<DatasetOptions> {
    let cut_height = pair(&args.cut_height, "--cut-height")?;
    let (n0, n1) = pair(&args.noise_mm, "--noise-mm")?;
    if args.threads == Some(0) {
        return usage("--threads must be at least 1");
    }
    let scan = ScanOptions {
        faces: args.faces,
        texture_size: args.texture_size,
        cut_height,
        cut_tilt_deg: args.cut_tilt,
        noise: (n0 * 1e-3, n1 * 1e-3),
        max_holes: args.holes,
        placement: match args.placement {
            PlacementArg::Loose => Placement::Loose,
            PlacementArg::Random => Placement::Random,
            PlacementArg::Canonical => Placement::Canonical,
            PlacementArg::Any => Placement::Any,
        },
        scanner: match args.scanner {
            ScannerArg::Shin => Scanner::Shin,
            ScannerArg::Standing => Scanner::Standing,
            ScannerArg::StandingClosed => Scanner::StandingClosed,
            ScannerArg::FlatCut => Scanner::FlatCut,
        },
        extras: Extras { floor_fragment: args.floor_fragment, both_feet: args.both_feet, soup: args.soup },
    };
    let o = DatasetOptions {
        subjects: args.subjects,
        scans_per_subject: args.scans_per_subject,
        seed: args.seed,
        scan,
        overwrite: args.force,
    };
    // Impossible ranges are usage errors (exit 2).
    if let Err(e) = o.check() {
        return usage(e.to_string());
    }
    Ok(o)
}

fn run() -> Result<ExitCode> {
    let args = common::parse_args::<Args>();
    let o = options(&args)?;
    if !args.template && (args.output_format.output_format.is_some() || args.output_format.sidecars) {
        return usage(
            "--output-format and --sidecars are for the mesh of --template (a dataset is OBJ files)",
        );
    }
    args.output_format.check_sidecars(&args.output)?;
    // No output over an input or inside the folder that is replaced whole, before any work.
    use common::Role;
    if args.template {
        common::Paths::new()
            .add("-o", &args.output, Role::Output)
            .all("--sidecars", args.output_format.known_sidecars(&args.output, &[]), Role::Output)
            .check()?;
    } else {
        common::Paths::new()
            .add("-o", &args.output, Role::ReplacedFolder)
            .opt("--slice", args.slice.as_ref(), Role::InputFolder)
            .opt("--preview", args.preview.as_ref(), Role::Output)
            .check()?;
    }
    if let Some(t) = args.threads {
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global()?;
    }
    if !(args.slice_height.is_finite() && args.slice_height > 0.0) {
        return usage(format!(
            "--slice-height must be a positive number of metres, got {}",
            args.slice_height
        ));
    }
    if args.template {
        if args.output.exists() && !args.force {
            anyhow::bail!("{}: the file exists; fix: remove it or pass --force", args.output.display());
        }
        let mesh = synth::template(args.faces, args.slice_height)?;
        let mut outputs = common::Outputs::new();
        common::stage_mesh(&mut outputs, &args.output, args.output_format.get(), &mesh)?;
        args.output_format.stage_sidecars(&mut outputs, &args.output, &mesh)?;
        outputs.commit()?;
        let count = |n: &str| mesh.face_mask(n).map_or(0, |m| m.iter().filter(|&&x| x).count());
        note(
            TOOL,
            args.quiet,
            format!(
                "template: {} vertices, {} faces ({} cap, {} sole), {} keypoints, sliced at {} m: {}",
                mesh.vertex_count(),
                mesh.face_count(),
                count(find::mesh::CAP_ATTRIBUTE),
                count(synth::SOLE_ATTRIBUTE),
                mesh.keypoints.len(),
                args.slice_height,
                args.output.display()
            ),
        );
        return Ok(ExitCode::SUCCESS);
    }
    // Everything that can be checked before the dataset is made: a --preview into a
    // missing folder would fail after it.
    if let Some(png) = &args.preview {
        common::check_parent(png)?;
    }
    if let Some(raw) = &args.slice {
        let n = std::fs::read_to_string(raw.join(find::foot3d::ANNOTATIONS))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|d| d["data"].as_array().map(|a| a.len()))
            .unwrap_or(0) as u64;
        let bar = common::progress(n, "slicing", args.quiet);
        let s =
            synth::dataset::slice_dataset(raw, &args.output, args.slice_height, args.force, &|| bar.inc(1))?;
        bar.finish_and_clear();
        note(
            TOOL,
            args.quiet,
            format!(
                "{} scans sliced at {} m into {} ({} keypoints dropped)",
                s.scans,
                args.slice_height,
                s.dir.display(),
                s.dropped_keypoints
            ),
        );
        // Said even with --quiet: a scan this small would mislead training.
        for (name, area, median) in &s.small {
            eprintln!(
                "{TOOL}: warning: {name}: {:.0} cm² after slicing, under {:.0} % of the median {:.0} cm² \
                 (cut to its forefoot, or a partial scan?); leave it out of training with --exclude-scans {name}",
                area * 1e4,
                synth::dataset::SMALL_SCAN_FRACTION * 100.0,
                median * 1e4
            );
        }
        preview(&args)?;
        return Ok(ExitCode::SUCCESS);
    }
    let total = (o.subjects * o.scans_per_subject) as u64;
    let bar = common::progress(total, "generating", args.quiet);
    let t = std::time::Instant::now();
    let summary = synth::dataset::write_dataset_with(&args.output, &o, &|| bar.inc(1))?;
    bar.finish_and_clear();
    note(
        TOOL,
        args.quiet,
        format!(
            "{} scans ({} subjects × {}) at {} faces in {} ({:.1} s); annotations: {}",
            summary.scans,
            o.subjects,
            o.scans_per_subject,
            o.scan.faces,
            summary.dir.display(),
            t.elapsed().as_secs_f64(),
            summary.annotations.display()
        ),
    );
    preview(&args)?;
    Ok(ExitCode::SUCCESS)
}

fn preview(args: &Args) -> Result<()> {
    if let Some(png) = &args.preview {
        let n = synth::dataset::contact_sheet(&args.output, png, 256)?;
        note(TOOL, args.quiet, format!("contact sheet of {n} scans: {}", png.display()));
    }
    Ok(())
}

common::tool_main!(Args);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_checked() {
        let parse = |argv: &[&str]| {
            let mut full = vec![TOOL, "-o", "x"];
            full.extend_from_slice(argv);
            options(&Args::try_parse_from(full).unwrap())
        };
        assert!(parse(&[]).is_ok());
        for bad in [
            &["--cut-height", "0.2,0.1"][..],
            &["--cut-height", "0.01,0.02"],
            &["--faces", "10"],
            &["--scans-per-subject", "27"],
            &["--subjects", "0"],
            &["--noise-mm", "x"],
            &["--cut-tilt", "90"],
        ] {
            let e = parse(bad).unwrap_err();
            assert!(common::is_usage(&e), "{bad:?}: {e}");
        }
    }
}
