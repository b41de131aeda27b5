//! `find-register`: 9-DoF registration of a template mesh to scans by chamfer distance.
//!
//! Finds, for every scan, the translation, XYZ Euler rotation and per-axis scale that move
//! the template onto it (FIND's stage 1), writes them as 9 float32 values in the official
//! order `[tx, ty, tz, rx, ry, rz, sx, sy, sz]` with a JSON sidecar, and optionally the
//! registered template. With `--params` and no scan it only applies given parameters.

mod common;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use common::note;
use find::register::jobs::{self, Job, Plan};
use find::register::{
    self, ChamferOptions, Convention, Distance, OptimiserKind, Params, RegisterOptions, Registration,
    Schedule,
};
use find::Mesh;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const TOOL: &str = "find-register";

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum OptimiserArg {
    /// Adam (PyTorch's defaults: betas 0.9, 0.999, eps 1e-8).
    Adam,
    /// SGD with momentum (the official stage 1: lr 1e-5, momentum 0.9, loss ×1e4).
    Sgd,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ScheduleArg {
    /// Cosine decay to lr/100 over the steps.
    Cosine,
    /// The same rate throughout (the official code).
    Constant,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum DistanceArg {
    /// Mean squared distances (PyTorch3D's chamfer, the official loss).
    Squared,
    /// Mean distances (less pulled by outliers).
    Euclidean,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ConventionArg {
    /// p' = ((p*s)·R) + t with row vectors, R = Rx·Ry·Rz: the official FIND code.
    Row,
    /// p' = R (s*p) + t with column vectors.
    Column,
}

/// Register a template mesh to scans: translation, XYZ Euler rotation and per-axis scale
/// (9 parameters) that minimise the chamfer distance.
///
/// Examples:
///   find-register --template template.obj --scan scan.ply -o scan-reg.npy
///   find-register --template template.obj --scan scan.ply -o reg.npy --registered registered.ply
///   find-register --template template.obj --scans scans/ -o params/ --registered registered/
///   find-register --template template.obj --params reg.npy --registered registered.ply
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    /// The template mesh (.obj, .ply or .stl), in metres.
    #[arg(short, long, value_name = "MESH")]
    template: PathBuf,

    /// A scan to register to (.obj, .ply or .stl), in metres; repeatable (then -o is a folder).
    #[arg(short, long, value_name = "MESH")]
    scan: Vec<PathBuf>,

    /// Register every .obj and .ply in this folder (then -o is a folder).
    #[arg(long, value_name = "DIR")]
    scans: Option<PathBuf>,

    /// The parameter file (9 float32 values); with several scans, a folder that gets
    /// NAME.npy and NAME.json for each scan NAME.ply. `-` writes the NPY to stdout.
    #[arg(short, long, value_name = "PARAMS.npy|DIR")]
    output: Option<PathBuf>,

    /// Also write the registered template (a mesh, or a folder with several scans).
    #[arg(long, value_name = "MESH|DIR")]
    registered: Option<PathBuf>,

    /// Also write a picture of the scan (grey) and the registered template (orange) together,
    /// from both sides and from above (a PNG; with several scans, a folder that gets
    /// NAME.png for each scan NAME.ply): patches of both colours mean a close fit.
    #[arg(long, value_name = "PNG|DIR")]
    overlay: Option<PathBuf>,

    /// Start from these parameters (9 values, NPY) instead of the initialisation; without
    /// a scan, only apply them (with --registered).
    #[arg(long, value_name = "PARAMS.npy")]
    params: Option<PathBuf>,

    /// Optimisation steps after the initialisation (at most 10,000,000).
    #[arg(long, default_value_t = RegisterOptions::DEFAULT.steps)]
    steps: usize,

    /// Learning rate (default 0.005 for Adam, 1e-5 for SGD).
    #[arg(long)]
    lr: Option<f64>,

    /// Optimiser.
    #[arg(long, value_enum, default_value_t = OptimiserArg::Adam)]
    optimiser: OptimiserArg,

    /// SGD momentum.
    #[arg(long, default_value_t = find::optim::SGD_MOMENTUM)]
    momentum: f64,

    /// Learning-rate schedule.
    #[arg(long, value_enum, default_value_t = ScheduleArg::Cosine)]
    schedule: ScheduleArg,

    /// Surface samples per side, drawn afresh every step (at most 10,000,000).
    #[arg(long, default_value_t = RegisterOptions::DEFAULT.samples)]
    samples: usize,

    /// Samples per side while the registration is far off: the initial candidates'
    /// refinement and the first --warmup of the main steps (0: --samples throughout; at
    /// most 10,000,000).
    #[arg(long, default_value_t = RegisterOptions::DEFAULT.warmup_samples, value_name = "N")]
    warmup_samples: usize,

    /// The fraction of the main steps drawn with --warmup-samples.
    #[arg(long, default_value_t = RegisterOptions::DEFAULT.warmup, value_name = "FRACTION")]
    warmup: f64,

    /// Fraction of the largest distances dropped in each direction (partial scans, holes).
    #[arg(long, default_value_t = RegisterOptions::DEFAULT.chamfer.trim, value_name = "FRACTION")]
    trim: f32,

    /// Compare the whole surfaces, caps, fills and openings included. By default only where
    /// the scan has surface: its `cap` and `fill` faces (find-slice marks them), a template's
    /// cap and the rims of the scan's openings are left out of the chamfer, so a scan cut
    /// lower than the template does not squash it (as find-fit scan).
    #[arg(long)]
    whole: bool,

    /// The default (only where the scan has surface); kept for scripts that name it.
    #[arg(long, hide = true, conflicts_with = "whole")]
    partial: bool,

    /// Squared or plain nearest-neighbour distances.
    #[arg(long, value_enum, default_value_t = DistanceArg::Squared)]
    distance: DistanceArg,

    /// The loss is this times the chamfer (the official 1e4; matters for SGD only).
    #[arg(long, default_value_t = RegisterOptions::DEFAULT.loss_weight)]
    loss_weight: f64,

    /// Skip the robust initialisation (start from --params or the identity).
    #[arg(long)]
    no_init: bool,

    /// Initial candidates refined before the main steps (at most 1,000).
    #[arg(long, default_value_t = RegisterOptions::DEFAULT.init_candidates)]
    init_candidates: usize,

    /// Steps of refinement per initial candidate (at most 10,000,000).
    #[arg(long, default_value_t = RegisterOptions::DEFAULT.init_steps)]
    init_steps: usize,

    /// How the parameters act on points.
    #[arg(long, value_enum, default_value_t = ConventionArg::Row)]
    convention: ConventionArg,

    /// Fail when the final mean distance is above this (default: 2 % of the template's
    /// bounding-box diagonal).
    #[arg(long, value_name = "MM")]
    max_distance_mm: Option<f64>,

    /// Seed of the surface sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    #[command(flatten)]
    units: common::UnitsArg,

    #[command(flatten)]
    format: common::InputFormat,

    #[command(flatten)]
    output_format: common::OutputFormat,

    /// No messages on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

/// What to do, after the cross-flag checks.
#[derive(Debug)]
struct Config {
    options: RegisterOptions,
    plan: Plan,
}

impl Config {
    /// Checks the flags; `scans_in_dir` lists the --scans folder ([`jobs::scans_in`]).
    fn new(args: &Args, scans_in_dir: Vec<PathBuf>) -> Result<Config> {
        use common::counts::{MAX_CANDIDATES, MAX_SAMPLES, MAX_STEPS};
        common::counts::check(&[
            ("--steps", Some(args.steps), MAX_STEPS),
            ("--samples", Some(args.samples), MAX_SAMPLES),
            ("--warmup-samples", Some(args.warmup_samples), MAX_SAMPLES),
            ("--init-candidates", Some(args.init_candidates), MAX_CANDIDATES),
            ("--init-steps", Some(args.init_steps), MAX_STEPS),
        ])?;
        let optimiser = match args.optimiser {
            OptimiserArg::Adam => OptimiserKind::Adam,
            OptimiserArg::Sgd => OptimiserKind::Sgd { momentum: args.momentum },
        };
        let options = RegisterOptions {
            steps: args.steps,
            lr: args.lr.unwrap_or(RegisterOptions::default_lr(optimiser)),
            optimiser,
            schedule: match args.schedule {
                ScheduleArg::Cosine => Schedule::Cosine,
                ScheduleArg::Constant => Schedule::Constant,
            },
            samples: args.samples,
            warmup_samples: args.warmup_samples,
            warmup: args.warmup,
            chamfer: ChamferOptions {
                distance: match args.distance {
                    DistanceArg::Squared => Distance::Squared,
                    DistanceArg::Euclidean => Distance::Euclidean,
                },
                trim: args.trim,
            },
            loss_weight: args.loss_weight,
            partial: !args.whole,
            init: !args.no_init && args.params.is_none(),
            init_candidates: args.init_candidates,
            init_steps: args.init_steps,
            convention: match args.convention {
                ConventionArg::Row => Convention::RowVector,
                ConventionArg::Column => Convention::ColumnVector,
            },
            seed: args.seed,
            start: None,
            max_turn: None,
            max_mean_distance: args.max_distance_mm.map(|mm| mm * 1e-3),
        };
        options.check()?;
        if let Some(r) = &args.registered {
            args.output_format.check_sidecars(r)?;
        }
        let request = jobs::Request {
            scans: args.scan.clone(),
            folder: args.scans.clone().map(|dir| (dir, scans_in_dir)),
            output: args.output.clone(),
            registered: args.registered.clone(),
            overlay: args.overlay.clone(),
            params: args.params.clone(),
            template: args.template.clone(),
        };
        Ok(Config { options, plan: jobs::plan(&request)? })
    }
}

/// No output over an input (a scan, the template) or over another output, before any
/// work: every job's files, the sidecars beside the parameters included.
fn check_paths(args: &Args, plan: &Plan) -> Result<()> {
    use common::Role;
    let sidecars = |mesh: &Path| args.output_format.known_sidecars(mesh, &[]);
    let mut paths = common::Paths::new().add("--template", &args.template, Role::Input).opt(
        "--params",
        args.params.as_ref(),
        Role::Input,
    );
    match plan {
        Plan::Apply(out) => {
            paths =
                paths.add("--registered", out, Role::Output).all("--sidecars", sidecars(out), Role::Output);
        }
        Plan::Register { jobs, batch } => {
            for job in jobs {
                let of = |flag: &str| {
                    if *batch {
                        format!("{flag} (for {})", job.scan.display())
                    } else {
                        flag.to_string()
                    }
                };
                paths = paths
                    .add(if *batch { "--scans" } else { "--scan" }, &job.scan, Role::Input)
                    .add(of("-o"), &job.params, Role::Output)
                    .opt(of("-o's sidecar"), job.sidecar.as_ref(), Role::Output)
                    .opt(of("--registered"), job.registered.as_ref(), Role::Output)
                    .opt(of("--overlay"), job.overlay.as_ref(), Role::Output);
                if let Some(r) = &job.registered {
                    paths = paths.all(&of("--sidecars"), sidecars(r), Role::Output);
                }
            }
        }
    }
    Ok(paths.check()?)
}

/// Reads a mesh and checks it can be registered, naming the file and its role.
fn read_checked(
    path: &Path,
    role: &str,
    format: Option<find::io::MeshFormat>,
    units: &common::UnitsArg,
    quiet: bool,
) -> Result<Mesh> {
    let mesh = units.read(path, format, quiet)?;
    register::check_mesh(&mesh).map_err(|e| e.at(role).with_path(path))?;
    Ok(mesh)
}

/// Registers one scan and writes its outputs (all computed before anything is written).
fn run_job(
    template: &Mesh,
    template_path: &Path,
    job: &Job,
    options: &RegisterOptions,
    io: &MeshIo,
    progress: &(dyn Fn() + Sync),
) -> Result<Registration> {
    let scan = read_checked(&job.scan, "scan", io.scans, &io.units, io.quiet)?;
    let r = register::register(template, &scan, options, progress).map_err(|e| e.with_path(&job.scan))?;
    let array = r.params.to_npy();
    // The mesh from the parameters as written (float32), so the two files agree exactly.
    let written = r.params.as_written()?;
    let moved = job
        .registered
        .as_ref()
        .or(job.overlay.as_ref())
        .map(|_| written.apply_mesh(options.convention, template));
    let json = serde_json::to_string_pretty(&r.sidecar(TOOL, template_path, &job.scan, options))? + "\n";
    // The job's outputs staged first, renamed into place together.
    let mut outputs = common::Outputs::new();
    common::stage_npy(&mut outputs, &job.params, &array)?;
    if let Some(side) = &job.sidecar {
        common::stage_text(&mut outputs, side, &json)?;
    }
    if let (Some(path), Some(m)) = (&job.registered, &moved) {
        common::stage_mesh(&mut outputs, path, io.output, m)?;
        io.sidecars.stage_sidecars(&mut outputs, path, m)?;
    }
    if let (Some(path), Some(m)) = (&job.overlay, &moved) {
        let name = job.scan.display().to_string();
        let (w, h, px) = register::overlay_picture(&scan, m, &r, &name)?;
        common::stage(&mut outputs, path, |tmp| Ok(find::render::png::write_png8(tmp, w, h, 3, &px)?))?;
    }
    outputs.commit()?;
    Ok(r)
}

/// The formats and units the meshes are read and written in.
struct MeshIo {
    /// The scans' format: `--format` unless the template is the one read from stdin.
    scans: Option<find::io::MeshFormat>,
    /// The registered template's format (`--output-format`, else `--format`).
    output: Option<find::io::MeshFormat>,
    /// `--sidecars` beside the registered template.
    sidecars: common::OutputFormat,
    /// The scans' `--units` or `--foot-length`.
    units: common::UnitsArg,
    quiet: bool,
}

fn run() -> Result<ExitCode> {
    let args = common::parse_args::<Args>();
    let quiet = args.quiet;
    let in_dir = match &args.scans {
        Some(dir) => jobs::scans_in(dir)?,
        None => Vec::new(),
    };
    let mut config = Config::new(&args, in_dir)?;
    check_paths(&args, &config.plan)?;
    if let Some(p) = &args.params {
        config.options.start = Some(Params::read_npy(p)?);
    }
    // The template is one of ours or the user's own, in metres like the scans (--units is
    // the scans').
    let (template_format, scans_format) = args.format.template_and_scans(&args.template);
    let io = MeshIo {
        scans: scans_format,
        output: args.output_format.or(&args.format),
        sidecars: args.output_format.clone(),
        units: args.units.clone(),
        quiet,
    };
    let metres = common::UnitsArg { units: common::UnitsName::Auto, foot_length: None };
    let template = read_checked(&args.template, "template", template_format, &metres, quiet)?;
    let options = &config.options;
    match &config.plan {
        Plan::Apply(out) => {
            common::check_parent(out)?;
            let p = options.start.expect("--params was read");
            let moved = p.apply_mesh(options.convention, &template);
            let mut outputs = common::Outputs::new();
            common::stage_mesh(&mut outputs, out, io.output, &moved)?;
            io.sidecars.stage_sidecars(&mut outputs, out, &moved)?;
            outputs.commit()?;
            Ok(ExitCode::SUCCESS)
        }
        Plan::Register { jobs, batch: false } => {
            let job = &jobs[0];
            common::check_parent(&job.params)?;
            for p in job.registered.iter().chain(&job.overlay) {
                common::check_parent(p)?;
            }
            let started = std::time::Instant::now();
            let bar = common::progress(options.total_steps() as u64, "registering", quiet);
            let r = run_job(&template, &args.template, job, options, &io, &|| bar.inc(1))?;
            bar.finish_and_clear();
            note(
                TOOL,
                quiet || common::is_stdio(&job.params),
                format!(
                    "{}: chamfer {:.3} mm ({:.3} mm² squared) after {} steps in {:.2} s",
                    job.scan.display(),
                    r.chamfer.mean_distance * 1e3,
                    r.chamfer.squared * 1e6,
                    r.iterations,
                    started.elapsed().as_secs_f64()
                ),
            );
            Ok(ExitCode::SUCCESS)
        }
        Plan::Register { jobs, batch: true } => {
            let out = args.output.as_ref().expect("checked");
            std::fs::create_dir_all(out)
                .with_context(|| format!("{}: cannot create the folder", out.display()))?;
            for dir in args.registered.iter().chain(&args.overlay) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
            }
            let bar = common::progress(jobs.len() as u64, "registering", quiet);
            let results: Vec<Result<Registration>> = jobs
                .par_iter()
                .map(|job| {
                    let r = run_job(&template, &args.template, job, options, &io, &|| {});
                    bar.inc(1);
                    r
                })
                .collect();
            bar.finish_and_clear();
            let mut failed = 0;
            for (job, r) in jobs.iter().zip(&results) {
                match r {
                    Ok(r) => note(
                        TOOL,
                        quiet,
                        format!("{}: chamfer {:.3} mm", job.scan.display(), r.chamfer.mean_distance * 1e3),
                    ),
                    Err(e) => {
                        failed += 1;
                        eprintln!("{TOOL}: {e:#}");
                    }
                }
            }
            note(TOOL, quiet, format!("registered {} of {} scans", jobs.len() - failed, jobs.len()));
            Ok(if failed > 0 { ExitCode::from(common::EXIT_BAD_INPUT) } else { ExitCode::SUCCESS })
        }
    }
}

common::tool_main!(Args);

#[cfg(test)]
mod tests {
    use super::*;

    fn config(argv: &[&str]) -> Result<Config> {
        let mut full = vec![TOOL, "--template", "t.obj"];
        full.extend_from_slice(argv);
        Config::new(&Args::try_parse_from(full)?, Vec::new())
    }

    #[test]
    fn the_flags_make_the_options_and_the_plan() {
        let c = config(&["--scan", "s.ply", "-o", "out/reg.npy"]).unwrap();
        let Plan::Register { jobs, batch } = c.plan else { panic!() };
        assert!(!batch);
        assert_eq!(jobs[0].sidecar, Some(PathBuf::from("out/reg.json")));
        assert!(c.options.init);
        assert_eq!(c.options.lr, 0.005);
        let c =
            config(&["--scan", "s.ply", "-o", "r.npy", "--optimiser", "sgd", "--params", "p.npy"]).unwrap();
        assert_eq!(c.options.lr, 1e-5);
        assert!(!c.options.init, "--params starts from the given parameters");
        for argv in [
            &["--scan", "s.ply"][..],
            &["--scan", "s.ply", "-o", "r.npy", "--trim", "1"],
            &["--scan", "s.ply", "-o", "r.npy", "--samples", "0"],
            &["--scan", "s.ply", "-o", "r.npy", "--lr", "0"],
        ] {
            assert!(config(argv).is_err_and(|e| common::is_usage(&e)), "{argv:?}");
        }
    }
}
