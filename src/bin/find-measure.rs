//! `find-measure`: foot measurements and shoe sizes from a mesh.

mod common;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use common::{note, usage};
use find::measure::{self, FrameChoice as MeasureFrame, Loading, MeasureOptions, Report, Side, SolePlane};
use find::Mesh;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const TOOL: &str = "find-measure";

/// Measure feet for shoe fitting and orthotics: foot length, ball length, ball and heel
/// breadth, ball and instep girth, instep and arch height, arch height index, ankle width,
/// toe tips and toe shape, and shoe sizes (Mondopoint, EU, UK, US, breadth class).
///
/// The mesh is in metres in the canonical frame (+X heel→toe, +Z up), as find-slice,
/// find-register and FIND write them; a right foot is measured as such. Definitions and
/// standards: docs/find-measure.md.
///
/// Examples:
///   find-measure fit.ply
///   find-measure fits/*/fit.ply --csv > measurements.csv
///   find-measure scan.ply --json --landmarks-ply check.ply --picture check.png
///   find-measure scan-mm.stl --units mm --side right
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    /// Meshes to measure (.obj, .ply or .stl; `-` reads stdin with --format).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,

    /// One JSON object per mesh (landmarks, girth loops and notes included).
    #[arg(long, conflicts_with = "csv")]
    json: bool,

    /// One CSV row per mesh, with a header.
    #[arg(long)]
    csv: bool,

    /// Which foot: decided from the keypoints or the geometry, or given.
    #[arg(long, value_enum, default_value_t = SideArg::Auto)]
    side: SideArg,

    /// The sole plane: levelled along the foot under the heel and the forefoot, or z = the
    /// lowest point as the mesh stands.
    #[arg(long, value_enum, default_value_t = SoleArg::Auto)]
    sole_plane: SoleArg,

    /// The input's frame: auto (the canonical frame when the mesh is in it, else found from
    /// the geometry: a scan in any placement and scanner convention) or canonical (+X
    /// heel→toe, +Z up, refused otherwise).
    #[arg(long, value_enum, default_value_t = FrameArg::Auto)]
    frame: FrameArg,

    /// Which foot of a scan that holds both (by default each is measured).
    #[arg(long, value_enum, value_name = "SIDE")]
    foot: Option<common::FootArg>,

    /// How the foot was loaded when scanned (shoe sizes are of the standing foot): auto reads
    /// it as standing when its sole is pressed flat on the floor or was never seen.
    #[arg(long, value_enum, default_value_t = LoadingArg::Auto)]
    loading: LoadingArg,

    #[command(flatten)]
    units: common::UnitsArg,

    #[command(flatten)]
    keypoints: common::KeypointsArg,

    /// Write the mesh with the landmarks (red), girth loops (blue) and foot axis (yellow) drawn
    /// (one input only).
    #[arg(long, value_name = "OUT.ply")]
    landmarks_ply: Option<PathBuf>,

    /// Render that drawing from both sides and above into one PNG (one input only).
    #[arg(long, value_name = "OUT.png")]
    picture: Option<PathBuf>,

    #[command(flatten)]
    format: common::InputFormat,

    /// No messages on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SideArg {
    /// From the keypoints when the mesh has them, else from the geometry.
    Auto,
    /// A left foot (medial −Y in the canonical frame).
    Left,
    /// A right foot (medial +Y): measured mirrored, reported in the input's coordinates.
    Right,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum FrameArg {
    /// Canonical when it looks so, else from the geometry.
    Auto,
    /// The canonical frame (+X heel→toe, +Z up), or refused.
    Canonical,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SoleArg {
    /// The plane a flat floor would touch under the heel and the forefoot (turned along the foot only).
    Auto,
    /// z = the lowest point.
    Z0,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LoadingArg {
    /// Standing when the sole is pressed flat on the floor (over 9 cm² in one plane) or was never seen (open, or closed by find-slice), else unloaded.
    Auto,
    /// Held in the air (Foot3D, FIND).
    Unloaded,
    /// Standing on a scanner's platform.
    Standing,
}

impl Args {
    fn options(&self) -> MeasureOptions {
        MeasureOptions {
            frame: match self.frame {
                FrameArg::Auto => MeasureFrame::Auto,
                FrameArg::Canonical => MeasureFrame::Canonical,
            },
            foot: common::foot_choice(self.foot),
            side: match self.side {
                SideArg::Auto => Side::Auto,
                SideArg::Left => Side::Left,
                SideArg::Right => Side::Right,
            },
            sole_plane: match self.sole_plane {
                SoleArg::Auto => SolePlane::Auto,
                SoleArg::Z0 => SolePlane::Z0,
            },
            loading: match self.loading {
                LoadingArg::Auto => Loading::Auto,
                LoadingArg::Unloaded => Loading::Unloaded,
                LoadingArg::Standing => Loading::Standing,
            },
        }
    }
}

/// Reads one input in metres with its keypoints.
fn load(args: &Args, path: &Path) -> Result<Mesh> {
    let mut mesh = args.units.read(path, args.format.get(), args.quiet)?;
    args.keypoints.attach(&mut mesh, path)?;
    Ok(mesh)
}

/// The CSV columns: name and value of each scalar of a report.
fn columns(r: &Report) -> Vec<(&'static str, String)> {
    let m = &r.measurements;
    let f = |x: f64| format!("{x:.2}");
    let opt = |x: Option<f64>| x.map_or(String::new(), f);
    vec![
        ("side", r.side.to_string()),
        ("foot_length_mm", f(m.foot_length_mm)),
        ("ball_length_mm", f(m.ball_length_mm)),
        ("ball_breadth_mm", f(m.ball_breadth_mm)),
        ("heel_breadth_mm", f(m.heel_breadth_mm)),
        ("ball_girth_mm", f(m.ball_girth_mm)),
        ("instep_girth_mm", f(m.instep_girth_mm)),
        ("instep_height_mm", f(m.instep_height_mm)),
        ("arch_height_mm", f(m.arch_height_mm)),
        ("arch_height_index", format!("{:.4}", m.arch_height_index)),
        ("ankle_width_mm", opt(m.ankle_width_mm)),
        ("longest_toe", m.longest_toe.map_or(String::new(), |t| t.to_string())),
        ("toe_shape", m.toe_shape.map_or(String::new(), |t| t.name().to_string())),
        ("mondopoint", r.sizes.mondopoint.clone()),
        ("eu", format!("{}", r.sizes.eu)),
        ("uk", format!("{}", r.sizes.uk)),
        ("us_men", format!("{}", r.sizes.us_men)),
        ("us_women", format!("{}", r.sizes.us_women)),
        ("breadth_class", r.sizes.breadth_class.to_string()),
    ]
}

/// A CSV field, quoted when it needs to be.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn table(out: &mut impl Write, file: &str, r: &Report) -> std::io::Result<()> {
    let m = &r.measurements;
    writeln!(out, "{file} ({} foot)", r.side)?;
    let rows: Vec<(&str, String)> = vec![
        ("foot length", format!("{:.1} mm", m.foot_length_mm)),
        ("ball length", format!("{:.1} mm", m.ball_length_mm)),
        ("ball breadth", format!("{:.1} mm", m.ball_breadth_mm)),
        ("heel breadth", format!("{:.1} mm", m.heel_breadth_mm)),
        ("ball girth", format!("{:.1} mm", m.ball_girth_mm)),
        ("instep girth", format!("{:.1} mm", m.instep_girth_mm)),
        ("instep height", format!("{:.1} mm", m.instep_height_mm)),
        ("arch height", format!("{:.1} mm", m.arch_height_mm)),
        ("arch height index", format!("{:.3}", m.arch_height_index)),
        ("ankle width", m.ankle_width_mm.map_or("-".into(), |w| format!("{w:.1} mm"))),
        (
            "toes",
            match (m.toe_shape, m.longest_toe) {
                (Some(s), Some(t)) => {
                    format!("{} (longest: toe {t}), {} tips told apart", s.name(), m.toe_tips_mm.len())
                }
                _ => "-".into(),
            },
        ),
        (
            "shoe size",
            format!(
                "Mondopoint {}, EU {}, UK {}, US men {}, US women {}, {} ({:.3})",
                r.sizes.mondopoint,
                r.sizes.eu,
                r.sizes.uk,
                r.sizes.us_men,
                r.sizes.us_women,
                r.sizes.breadth_class,
                r.sizes.breadth_ratio
            ),
        ),
    ];
    for (k, v) in rows {
        writeln!(out, "  {k:<18} {v}")?;
    }
    for n in &r.notes {
        writeln!(out, "  note: {n}")?;
    }
    Ok(())
}

fn run() -> Result<ExitCode> {
    let args = common::parse_args::<Args>();
    if (args.landmarks_ply.is_some() || args.picture.is_some()) && args.inputs.len() != 1 {
        return usage("--landmarks-ply and --picture draw one mesh: give one input");
    }
    // No output over an input or over another output, before any work.
    common::Paths::new()
        .all("the input", &args.inputs, common::Role::Input)
        .opt("--keypoints", args.keypoints.keypoints.as_ref(), common::Role::Input)
        .opt("--landmarks-ply", args.landmarks_ply.as_ref(), common::Role::Output)
        .opt("--picture", args.picture.as_ref(), common::Role::Output)
        .check()?;
    if let Some(p) = &args.picture {
        if p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() != Some("png") {
            return usage(format!("--picture {}: the picture is a .png", p.display()));
        }
    }
    let options = args.options();
    let mut out = common::stdout();
    let mut failed = 0;
    let mut header = false;
    for (k, input) in args.inputs.iter().enumerate() {
        let name = input.display().to_string();
        let result = load(&args, input).and_then(|mesh| {
            let r = measure::measure_all(&mesh, &options).map_err(|e| e.with_path(input))?;
            Ok((mesh, r))
        });
        let (mesh, reports) = match result {
            Ok(x) => x,
            Err(e) => {
                eprintln!("{TOOL}: {}", common::one_line(&e));
                failed += 1;
                continue;
            }
        };
        if reports.len() > 1 && (args.landmarks_ply.is_some() || args.picture.is_some()) {
            return usage(format!(
                "{name} holds {} feet: --landmarks-ply and --picture draw one; choose it with --foot left or --foot right",
                reports.len()
            ));
        }
        for (j, report) in reports.iter().enumerate() {
            for w in &report.warnings {
                eprintln!("{TOOL}: warning: {name}: {w}");
            }
            if args.json {
                let mut v = serde_json::to_value(report)?;
                v.as_object_mut().expect("object").insert("file".into(), name.clone().into());
                serde_json::to_writer(&mut out, &v)?;
                writeln!(out)?;
            } else if args.csv {
                let cols = columns(report);
                if !header {
                    let names: Vec<&str> = std::iter::once("file").chain(cols.iter().map(|c| c.0)).collect();
                    writeln!(out, "{}", names.join(","))?;
                    header = true;
                }
                let values: Vec<String> =
                    std::iter::once(csv_field(&name)).chain(cols.iter().map(|c| csv_field(&c.1))).collect();
                writeln!(out, "{}", values.join(","))?;
            } else {
                if k + j > 0 {
                    writeln!(out)?;
                }
                table(&mut out, &name, report)?;
            }
        }
        let report = &reports[0];
        if args.landmarks_ply.is_some() || args.picture.is_some() {
            let drawing = measure::landmarks_mesh(&mesh, report);
            let mut outputs = common::Outputs::new();
            if let Some(p) = &args.landmarks_ply {
                common::stage_mesh(&mut outputs, p, None, &drawing)?;
            }
            if let Some(p) = &args.picture {
                let (w, h, px) = measure::picture(&mesh, report, &name, 512)?;
                common::stage(&mut outputs, p, |tmp| Ok(find::render::png::write_png8(tmp, w, h, 3, &px)?))?;
            }
            outputs.commit().context("writing the drawing")?;
        }
    }
    out.flush()?;
    if failed > 0 {
        note(TOOL, false, format!("{failed} of {} meshes could not be measured", args.inputs.len()));
        return Ok(ExitCode::from(common::EXIT_BAD_INPUT));
    }
    Ok(ExitCode::SUCCESS)
}

common::tool_main!(Args);
