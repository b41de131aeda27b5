//! `find-train`: train the FIND model on a Foot3D-layout folder, fit it to held-out scans,
//! and sample meshes from it at any template resolution.
//!
//! Subcommands: `train` (stages 1 registration, 2 network + codes, 3 latent refinement),
//! `fit` (stages 1 and 3 on new scans with a trained network frozen), `sample` (a mesh
//! from a scan's codes, the mean codes or codes in NPY files), `import-onnx` (the official
//! demo network as one of our models).

mod common;

use anyhow::Result;
use clap::{Args as ClapArgs, Parser, Subcommand, ValueEnum};
use common::{note, usage};
use find::model::{CodeChoice, ModelChanges, ModelConfig};
use find::train::{
    self, Data, Event, Outcome, Plan, Selection, Supervision, TrainConfig, TrainedModel, Trainer,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const TOOL: &str = "find-train";

/// Train the FIND model, fit it to new scans, sample meshes from it.
///
/// Examples:
///   find-train train --data out/data/sliced --template template.ply -o model --steps 2000
///   find-train train --data DIR --template T -o model --supervision pose --batch 4
///   find-train train --data DIR --template T -o model --resume
///   find-train fit --model model --data heldout --template T -o fitted
///   find-train sample --model model --template template-20k.ply --scan 0001-A -o 0001-A.ply
///   find-train sample --model model --template T --mean -o mean.ply
///   find-train sample --model demo --template T --shape-sigma=-2 --shape-sigma 2 -o shape1.ply
///   find-train sample --model demo --template T --pose-example 3 -o pose3.ply
///   find-train import-onnx model.onnx --template template.obj -o demo
///   find-train pca --data out/data/sliced --template template.ply -o pca [--tpose-only]
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train: stage 1 registration, stage 2 network and codes, stage 3 latent refinement.
    Train(TrainArgs),
    /// Fit a trained network to scans (held-out feet): registration, then codes only.
    Fit(FitArgs),
    /// Evaluate a model at given codes on a template and write the mesh (PLY with vertex
    /// colours, or OBJ).
    Sample(SampleArgs),
    /// Import the official demo network (model.onnx) as a model folder.
    ImportOnnx(ImportArgs),
    /// Build the PCA baseline (the paper's Table 1): the template registered and deformed
    /// onto every selected scan, then the principal components of those shapes.
    Pca(PcaArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SupervisionArg {
    /// Codes per scan.
    Unsupervised,
    /// Shape and texture codes shared per foot; pose per scan.
    Identity,
    /// Identity plus the contrastive loss on pose codes (needs --batch ≥ 2).
    Pose,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ArchArg {
    /// The paper's text: positional encoding N = 10, 4 tanh trunk layers.
    Paper,
    /// The official code: Gaussian Fourier features, 5 ReLU trunk layers.
    Official,
}

/// Which scans of a dataset (train, fit and pca).
#[derive(Debug, ClapArgs)]
struct ScanSelection {
    /// Only these Foot IDs (comma-separated).
    #[arg(long, value_delimiter = ',', value_name = "ID,…")]
    feet: Vec<String>,

    /// Leave these Foot IDs out (the held-out split).
    #[arg(long, value_delimiter = ',', value_name = "ID,…")]
    exclude_feet: Vec<String>,

    /// Leave these scans out, as FOOT-SCAN ("0002-A,0005-C"): e.g. the ones find-synth
    /// --slice flags as much smaller than the others.
    #[arg(long, value_delimiter = ',', value_name = "FOOT-SCAN,…")]
    exclude_scans: Vec<String>,

    /// At most this many scans (the first in the annotation order).
    #[arg(long, value_name = "N")]
    max_scans: Option<usize>,

    /// Only left feet (right feet are otherwise mirrored into left ones).
    #[arg(long)]
    left_only: bool,
}

impl ScanSelection {
    /// The library's selection, with `tpose_only`.
    fn get(&self, tpose_only: bool) -> Selection {
        Selection {
            tpose_only,
            left_only: self.left_only,
            feet: self.feet.clone(),
            exclude_feet: self.exclude_feet.clone(),
            exclude_scans: self.exclude_scans.clone(),
            max_scans: self.max_scans,
        }
    }
}

/// The dataset read, the template the model lives on and the model folder written (train,
/// fit and pca).
#[derive(Debug, ClapArgs)]
struct DatasetPaths {
    /// The dataset folder (annotations.json and the meshes in FOOT_ID/SCAN_ID/).
    #[arg(long, value_name = "DIR")]
    data: PathBuf,

    /// The template mesh (.obj, .ply or .stl), in the dataset's frame (metres); the model
    /// lives on its vertices.
    #[arg(short, long, value_name = "MESH")]
    template: PathBuf,

    /// The model folder to write.
    #[arg(short, long, value_name = "MODEL")]
    output: PathBuf,
}

impl DatasetPaths {
    /// The three as the path check takes them, the model folder in `role`.
    fn paths(&self, role: common::Role) -> common::Paths {
        use common::Role;
        common::Paths::new()
            .add("--data", &self.data, Role::InputFolder)
            .add("--template", &self.template, Role::Input)
            .add("-o", &self.output, role)
    }
}

/// What selects the scans and sets the losses (shared by train and fit).
#[derive(Debug, ClapArgs)]
struct DataArgs {
    #[command(flatten)]
    io: DatasetPaths,

    #[command(flatten)]
    select: ScanSelection,

    /// Leave out the scans that cannot be read (each named on stderr, and listed again at
    /// the end) instead of stopping at the first; checked before any training work.
    #[arg(long)]
    skip_bad: bool,

    /// Seed of everything random.
    #[arg(long)]
    seed: Option<u64>,

    /// Scans per optimisation step.
    #[arg(long, value_name = "B")]
    batch: Option<usize>,

    /// Stage 1: registration steps per scan (at most 10,000,000).
    #[arg(long, value_name = "N")]
    register_steps: Option<usize>,

    /// Stage 1: start each registration with the robust initialisation (principal axes,
    /// flips) instead of the identity: for scans not in the canonical frame.
    #[arg(long)]
    register_init: bool,

    /// Surface samples per side for chamfer and registration (at most 10,000,000).
    #[arg(long, value_name = "N")]
    samples: Option<usize>,

    /// Ground-truth samples for the texture loss, drawn every step from the scan's pool (at
    /// most 10,000,000).
    #[arg(long, value_name = "N")]
    texture_samples: Option<usize>,

    /// Textured samples drawn once per scan at loading (default 100000), after which the
    /// scan's texture is dropped from memory; 0 samples the full texture every step and
    /// keeps every texture in memory (the official code's way).
    #[arg(long, value_name = "N")]
    texture_pool: Option<usize>,

    /// Stage 3 steps, latent refinement (at most 10,000,000).
    #[arg(long, value_name = "N")]
    refine_steps: Option<usize>,

    /// Stage 3 learning rate.
    #[arg(long, value_name = "LR")]
    refine_lr: Option<f64>,

    /// λchamf.
    #[arg(long, value_name = "W")]
    weight_chamfer: Option<f64>,

    /// λsmooth.
    #[arg(long, value_name = "W")]
    weight_smooth: Option<f64>,

    /// λtex.
    #[arg(long, value_name = "W")]
    weight_texture: Option<f64>,

    /// λcontr.
    #[arg(long, value_name = "W")]
    weight_contrastive: Option<f64>,

    /// The contrastive loss's form: `bounded` (y = clamped cosine of the label vectors,
    /// hinge max(M − d, 0)²; the default), `paper` (y = l₁·l₂, unbounded below for opposite
    /// poses) or `official` (y = l₁·l₂, hinge max(M − d², 0)²).
    #[arg(long, value_enum, value_name = "FORM")]
    contrastive: Option<ContrastiveForm>,

    /// A checkpoint every N steps.
    #[arg(long, value_name = "N")]
    checkpoint_every: Option<usize>,

    /// Start the codes from N(0, σ²) instead of zero.
    #[arg(long, value_name = "SIGMA")]
    code_sigma: Option<f64>,

    /// Continue from the newest checkpoint in the model folder, with its train.json
    /// (only --steps and --refine-steps may change).
    #[arg(long)]
    resume: bool,

    /// No messages or progress on stderr except errors.
    #[arg(short, long)]
    quiet: bool,

    /// Stop with a NaN loss at this stage-2 step (tests of the NaN stop).
    #[arg(long, hide = true)]
    debug_nan_at_step: Option<usize>,

    /// Stop (as if killed) after this many steps (tests of resuming).
    #[arg(long, hide = true)]
    debug_stop_after: Option<usize>,
}

#[derive(Debug, ClapArgs)]
struct TrainArgs {
    #[command(flatten)]
    data: DataArgs,

    /// How much the annotations tie codes together.
    #[arg(long, value_enum, default_value_t = SupervisionArg::Identity)]
    supervision: SupervisionArg,

    /// Only T-pose scans, and a model without a pose code.
    #[arg(long)]
    tpose_only: bool,

    /// A model without a pose code, trained on every selected scan, whatever its pose (the
    /// paper's "− pose vector" ablation); takes --supervision identity or unsupervised.
    #[arg(long)]
    no_pose_code: bool,

    /// Stage 2 steps (at most 10,000,000).
    #[arg(long, value_name = "N")]
    steps: Option<usize>,

    /// Stage 2 learning rate (Adam).
    #[arg(long, value_name = "LR")]
    lr: Option<f64>,

    /// Run only this stage (the earlier ones must be done in the model folder).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3))]
    stage: Option<u8>,

    /// The architecture preset.
    #[arg(long, value_enum, default_value_t = ArchArg::Paper)]
    arch: ArchArg,

    /// Width of every hidden layer (256 in the paper; smaller for demos).
    #[arg(long, value_name = "W")]
    width: Option<usize>,

    /// Positional-encoding frequencies N (paper preset).
    #[arg(long, value_name = "N")]
    frequencies: Option<usize>,

    /// Code length of each code (100 in the paper).
    #[arg(long, value_name = "N")]
    code_size: Option<usize>,
}

#[derive(Debug, ClapArgs)]
struct FitArgs {
    #[command(flatten)]
    data: DataArgs,

    /// The trained model folder whose network is used (frozen).
    #[arg(long, value_name = "MODEL")]
    model: PathBuf,

    /// Refinement steps, as --refine-steps (at most 10,000,000).
    #[arg(long, value_name = "N")]
    steps: Option<usize>,

    /// Refinement learning rate (same as --refine-lr).
    #[arg(long, value_name = "LR")]
    lr: Option<f64>,

    /// Drop this fraction of the largest nearest distances in each direction of the
    /// chamfer (registration and codes), for partial scans; 0 keeps every match (as
    /// `find-fit scan --trim`).
    #[arg(long, value_name = "F")]
    trim: Option<f32>,

    /// Weight of the code prior (mean squared σ-distance from the model's code
    /// distribution, per kind); 0: none (as `find-fit scan --weight-prior`).
    #[arg(long, value_name = "W")]
    weight_prior: Option<f64>,
}

#[derive(Debug, ClapArgs)]
struct SampleArgs {
    /// The model folder.
    #[arg(long, value_name = "MODEL")]
    model: PathBuf,

    /// The template to deform (any resolution, in the training template's frame).
    #[arg(short, long, value_name = "MESH")]
    template: PathBuf,

    /// The codes of this training scan ("0001-A").
    #[arg(long, value_name = "ID", conflicts_with_all = ["mean", "shape", "pose", "texture", "shape_sigma", "pose_sigma", "texture_sigma", "pose_example"])]
    scan: Option<String>,

    /// The mean code of every kind (of the trained codes, or latents.json's). Giving no
    /// codes at all means the same; a kind not given with the other flags is its mean.
    #[arg(long, conflicts_with_all = ["shape", "pose", "texture", "shape_sigma", "pose_sigma", "texture_sigma", "pose_example"])]
    mean: bool,

    /// Shape codes: float32 NPY of length C or N×C (N outputs).
    #[arg(long, value_name = "S.npy", conflicts_with = "shape_sigma")]
    shape: Option<PathBuf>,

    /// Pose codes (NPY, C or N×C).
    #[arg(long, value_name = "P.npy", conflicts_with_all = ["pose_sigma", "pose_example"])]
    pose: Option<PathBuf>,

    /// Texture codes (NPY, C or N×C).
    #[arg(long, value_name = "X.npy", conflicts_with = "texture_sigma")]
    texture: Option<PathBuf>,

    /// The shape code as offsets from the mean along its principal directions, in units of
    /// their σ ("2,0,-1"); repeat the flag for several outputs.
    #[arg(long, value_name = "S1,S2,…", allow_hyphen_values = true)]
    shape_sigma: Vec<String>,

    /// The pose code as σ offsets along the pose directions; repeat for several outputs.
    #[arg(long, value_name = "S1,S2,…", allow_hyphen_values = true, conflicts_with = "pose_example")]
    pose_sigma: Vec<String>,

    /// The texture code as σ offsets along the texture directions; repeat for several outputs.
    #[arg(long, value_name = "S1,S2,…", allow_hyphen_values = true)]
    texture_sigma: Vec<String>,

    /// The pose of example K of latents.json (the official demo's 51 scans; our training's
    /// scans in order); repeat for several outputs.
    #[arg(long, value_name = "K")]
    pose_example: Vec<usize>,

    /// Put the mesh onto the scan's file (its registration, centring and mirroring).
    #[arg(long, requires = "scan")]
    registered: bool,

    /// The mesh to write (.ply with vertex colours, or .obj); with N codes, OUT-000.ply, OUT-001.ply, … (one per code).
    #[arg(short, long, value_name = "OUT.ply|OUT.obj")]
    output: PathBuf,

    /// Also write a contact sheet of every sampled mesh (one shaded view each, cap left out)
    /// to this PNG: with σ offsets, a latent sweep in one command.
    #[arg(long, value_name = "SHEET.png")]
    contact_sheet: Option<PathBuf>,

    #[command(flatten)]
    format: common::InputFormat,

    #[command(flatten)]
    output_format: common::OutputFormat,

    /// No messages on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Debug, ClapArgs)]
struct PcaArgs {
    #[command(flatten)]
    io: DatasetPaths,

    /// Only scans whose pose list holds the T-pose (the paper's "T-pose only" PCA).
    #[arg(long)]
    tpose_only: bool,

    #[command(flatten)]
    select: ScanSelection,

    /// At most this many components (default: every one with variance, at most scans − 1).
    #[arg(long, value_name = "K")]
    components: Option<usize>,

    /// Registration steps per scan after the initialisation search (at most 10,000,000).
    #[arg(long, default_value_t = find::register::RegisterOptions::DEFAULT.steps, value_name = "N")]
    register_steps: usize,

    /// Iterations of the non-rigid deformation onto each scan (at most 10,000,000).
    #[arg(long, default_value_t = find::register::nonrigid::NonRigidOptions::default().iterations, value_name = "N")]
    iterations: usize,

    /// Fraction of the longest template→scan pulls dropped (partial scans).
    #[arg(long, default_value_t = 0.0)]
    trim: f32,

    /// Seed of the samples.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    /// Replace a PCA model folder this command wrote before (never a folder holding
    /// anything else).
    #[arg(long)]
    force: bool,

    /// No messages or progress on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Debug, ClapArgs)]
struct ImportArgs {
    /// The official demo network (model.onnx).
    onnx: PathBuf,

    /// The template the network is evaluated on (its frame is recorded; the official
    /// network reads its coordinates raw).
    #[arg(short, long, value_name = "MESH")]
    template: PathBuf,

    /// The network's code statistics (the demo's latents.json); default: latents.json
    /// beside the ONNX file, when there is one.
    #[arg(long, value_name = "JSON")]
    latents: Option<PathBuf>,

    /// The model folder to write.
    #[arg(short, long, value_name = "MODEL")]
    output: PathBuf,

    /// No messages on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

/// What the command line changes in the run's settings.
fn overrides(a: &DataArgs) -> train::Overrides {
    train::Overrides {
        seed: a.seed,
        batch: a.batch,
        register_steps: a.register_steps,
        register_init: a.register_init,
        samples: a.samples,
        texture_pool: a.texture_pool,
        texture_samples: a.texture_samples,
        refine_steps: a.refine_steps,
        refine_lr: a.refine_lr,
        weight_chamfer: a.weight_chamfer,
        weight_smooth: a.weight_smooth,
        weight_texture: a.weight_texture,
        weight_contrastive: a.weight_contrastive,
        contrastive: a.contrastive.map(|f| match f {
            ContrastiveForm::Bounded => find::loss::ContrastiveOptions::default(),
            ContrastiveForm::Paper => find::loss::ContrastiveOptions::paper(),
            ContrastiveForm::Official => find::loss::ContrastiveOptions::official(),
        }),
        checkpoint_every: a.checkpoint_every,
        code_sigma: a.code_sigma,
        selection: Some(a.select.get(false)),
        ..train::Overrides::default()
    }
}

/// The architecture a fresh run gets: the `--arch` preset with the size flags.
fn model_config(a: &TrainArgs) -> find::Result<ModelConfig> {
    let preset = match a.arch {
        ArchArg::Paper => ModelConfig::paper(),
        ArchArg::Official => ModelConfig::official(),
    };
    preset.with_changes(&ModelChanges {
        width: a.width,
        frequencies: a.frequencies,
        code_size: a.code_size,
        no_pose: a.tpose_only || a.no_pose_code,
    })
}

/// Runs a trainer with a progress bar; maps the outcome to the exit status. `skipped`:
/// the scans `--skip-bad` left out, listed again when the run ends.
fn drive(mut trainer: Trainer, skipped: &[String], out: &Path, plan: &Plan, quiet: bool) -> Result<ExitCode> {
    let started = std::time::Instant::now();
    let mut bar = common::no_progress();
    let mut stage_started = std::time::Instant::now();
    let mut events = |e: Event| match e {
        Event::RegisterStart(n) => {
            stage_started = std::time::Instant::now();
            bar.finish_and_clear();
            bar = common::progress(n as u64, "stage 1: registering", quiet);
        }
        Event::Registered(_, _) => bar.inc(1),
        Event::StageStart(s, done, all) => {
            stage_started = std::time::Instant::now();
            bar.finish_and_clear();
            bar = common::progress(all as u64, &format!("stage {s}"), quiet);
            bar.set_position(done as u64);
        }
        Event::Step(r) => {
            bar.set_message(format!(
                "stage {}: chamf {:.3} mm² lap {:.2e} edge {:.2e} tex {:.4} contr {:.3} total {:.4}",
                r.stage,
                r.chamfer * 1e6,
                r.laplacian,
                r.edge,
                r.texture,
                r.contrastive,
                r.total
            ));
            bar.set_position(r.step as u64);
        }
        Event::Checkpoint(_) => {}
        Event::StageDone(s, d) => {
            bar.suspend(|| {
                note(
                    TOOL,
                    quiet,
                    format!(
                        "stage {s} done in {:.1} s: mean surface distance to the scans {:.3} mm",
                        stage_started.elapsed().as_secs_f64(),
                        d * 1e3
                    ),
                )
            });
        }
    };
    let outcome = trainer.run(out, plan, &mut events);
    bar.finish_and_clear();
    let outcome = outcome?;
    let last = trainer.log().last().copied();
    match outcome {
        Outcome::Stopped => {
            note(
                TOOL,
                quiet,
                format!("stopped at stage {} step {}", trainer.position.stage, trainer.position.step),
            );
        }
        Outcome::Finished => {
            note(
                TOOL,
                quiet,
                format!(
                    "{}: {} scans{} in {:.1} s",
                    out.display(),
                    trainer.index().scans.len(),
                    last.map(|l| format!(", last loss {:.5} (chamfer {:.3} mm²)", l.total, l.chamfer * 1e6))
                        .unwrap_or_default(),
                    started.elapsed().as_secs_f64()
                ),
            );
        }
    }
    if !skipped.is_empty() {
        eprintln!("{TOOL}: warning: {} scans were left out (--skip-bad):", skipped.len());
        for e in skipped {
            eprintln!("{TOOL}: warning:   {e}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn plan_of(stages: Plan, a: &DataArgs) -> Plan {
    Plan {
        stop_after: a.debug_stop_after,
        nan_at: a.debug_nan_at_step.map(|s| (2, s.saturating_sub(1))),
        // find-train's folder is the user's: its checkpoints stay, --resume continues them.
        scratch: false,
        ..stages
    }
}

/// Opens the run in `-o` ([`train::session::open`]), telling what it noticed and which
/// scans it left out (returned too, for the end of the run).
fn open_run(
    a: &DataArgs,
    config: TrainConfig,
    resume: bool,
    make: impl FnOnce(TrainConfig, Data) -> find::Result<Trainer>,
) -> Result<(Trainer, Vec<String>)> {
    let opened = train::session::open(&a.io.output, config, resume, a.skip_bad, make)?;
    for e in &opened.skipped {
        eprintln!("{TOOL}: warning: skipped: {e}");
    }
    for n in &opened.notes {
        note(TOOL, a.quiet, n);
    }
    Ok((opened.trainer, opened.skipped))
}

/// The paths train and fit share: no model folder over the dataset or (fit) the model it
/// starts from, checked before any work.
/// Refuses a count flag past its bound (`--steps` is the subcommand's own).
fn check_counts(d: &DataArgs, steps: Option<usize>) -> Result<()> {
    use common::counts::{MAX_SAMPLES, MAX_STEPS};
    common::counts::check(&[
        ("--steps", steps, MAX_STEPS),
        ("--register-steps", d.register_steps, MAX_STEPS),
        ("--refine-steps", d.refine_steps, MAX_STEPS),
        ("--samples", d.samples, MAX_SAMPLES),
        ("--texture-samples", d.texture_samples, MAX_SAMPLES),
    ])
}

fn cmd_train(a: TrainArgs) -> Result<ExitCode> {
    check_counts(&a.data, a.steps)?;
    a.data.io.paths(common::Role::OutputFolder).check()?;
    let d = &a.data;
    let out = &d.io.output;
    let resume = d.resume || a.stage.is_some_and(|s| s > 1);
    let changes = train::Overrides { steps: a.steps, lr: a.lr, ..overrides(d) };
    let (config, resumed) =
        train::session::settings(out, &d.io.data, &d.io.template, resume, &changes, || {
            let mut c =
                train::session::fresh_from_stage(out, &d.io.data, &d.io.template, a.stage.map(usize::from))?;
            c.supervision = match a.supervision {
                SupervisionArg::Unsupervised => Supervision::Unsupervised,
                SupervisionArg::Identity => Supervision::Identity,
                SupervisionArg::Pose => Supervision::Pose,
            };
            c.selection.tpose_only = a.tpose_only;
            Ok(c)
        })?;
    // A resumed run keeps its architecture (the flags' only where its config.json is gone).
    let model = match resumed {
        true => ModelConfig::read(&out.join("config.json")).or_else(|_| model_config(&a))?,
        false => model_config(&a)?,
    };
    let device = candle_core::Device::Cpu;
    let (trainer, skipped) =
        open_run(d, config, resume, |c, data| Trainer::new(c, model.clone(), data, &device))?;
    std::fs::create_dir_all(out)?;
    model.write(&out.join("config.json"))?;
    let plan = plan_of(a.stage.map(Plan::only).unwrap_or_else(Plan::all), d);
    drive(trainer, &skipped, out, &plan, d.quiet)
}

fn cmd_fit(a: FitArgs) -> Result<ExitCode> {
    check_counts(&a.data, a.steps)?;
    a.data
        .io
        .paths(common::Role::OutputFolder)
        .add("--model", &a.model, common::Role::InputFolder)
        .check()?;
    let d = &a.data;
    let out = &d.io.output;
    let src = TrainedModel::load(&a.model, &candle_core::Device::Cpu)?;
    // A held-out fit runs stage 3 only: its --steps and --lr are the refinement's.
    let changes = train::Overrides {
        refine_steps: a.steps.or(d.refine_steps),
        refine_lr: a.lr.or(d.refine_lr),
        trim: a.trim,
        code_prior: a.weight_prior,
        ..overrides(d)
    };
    // A fresh fit takes the trained model's settings, on the new data.
    let (config, _) = train::session::settings(out, &d.io.data, &d.io.template, d.resume, &changes, || {
        find::fit::held_out::held_out_config(&src, &d.io.data, &d.io.template)
    })?;
    let device = candle_core::Device::Cpu;
    let (trainer, skipped) = open_run(d, config, d.resume, |c, data| {
        find::fit::held_out::held_out_trainer(&src, c, data, &device)
    })?;
    let model = &src.config;
    model.write(&out.join("config.json"))?;
    let plan = plan_of(Plan::fit(), d);
    drive(trainer, &skipped, out, &plan, d.quiet)
}

/// Parses σ offsets "2,0,-1".
fn parse_sigmas(s: &str, flag: &str) -> Result<Vec<f32>> {
    match s.split(',').map(|x| x.trim().parse::<f32>()).collect::<Result<Vec<_>, _>>() {
        Ok(v) if v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => usage(format!("{flag} expects finite numbers separated by commas, got '{s}'")),
    }
}

/// One kind's choice of codes from its flags (σ lists parsed here: a malformed one is a
/// usage error).
fn choice<'a>(
    npy: &'a Option<PathBuf>,
    sigmas: &[String],
    examples: &[usize],
    kind: &str,
) -> Result<CodeChoice<'a>> {
    let flag = format!("--{kind}-sigma");
    let sigmas = sigmas.iter().map(|s| parse_sigmas(s, &flag)).collect::<Result<Vec<_>>>()?;
    Ok(CodeChoice { file: npy.as_deref(), sigmas, examples: examples.to_vec() })
}

/// "1 mesh", "5 meshes".
fn meshes_named(n: usize) -> String {
    if n == 1 {
        "1 mesh".into()
    } else {
        format!("{n} meshes")
    }
}

/// The files written, as a message names them: one, or the first … the last.
fn files_named(paths: &[PathBuf]) -> String {
    match paths {
        [] => String::new(),
        [one] => one.display().to_string(),
        [first, .., last] => format!("{} … {}", first.display(), last.display()),
    }
}

/// A contact-sheet label: the file name of the sampled mesh (`s-003`; `stdout` for `-`).
fn sheet_label(path: &Path) -> String {
    if common::is_stdio(path) {
        return "stdout".into();
    }
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

fn cmd_sample(a: SampleArgs) -> Result<ExitCode> {
    common::check_parent(&a.output)?;
    a.output_format.check_sidecars(&a.output)?;
    {
        use common::Role;
        common::Paths::new()
            .add("--model", &a.model, Role::InputFolder)
            .add("--template", &a.template, Role::Input)
            .opt("--shape", a.shape.as_ref(), Role::Input)
            .opt("--pose", a.pose.as_ref(), Role::Input)
            .opt("--texture", a.texture.as_ref(), Role::Input)
            .add("-o", &a.output, Role::Output)
            .opt("--contact-sheet", a.contact_sheet.as_ref(), Role::Output)
            .all("--sidecars", a.output_format.known_sidecars(&a.output, &[]), Role::Output)
            .check()?;
    }
    let model = find::shape_model::open(&a.model, &candle_core::Device::Cpu)?;
    let request = find::shape_model::SampleRequest {
        scan: a.scan.as_deref(),
        registered: a.registered,
        shape: choice(&a.shape, &a.shape_sigma, &[], "shape")?,
        pose: choice(&a.pose, &a.pose_sigma, &a.pose_example, "pose")?,
        texture: choice(&a.texture, &a.texture_sigma, &[], "texture")?,
    };
    model.check_request(&request)?;
    let template = common::read_mesh(&a.template, a.format.get())?;
    model.check_template(&template, &a.template)?;
    let meshes = model.sample(&template, &request)?;
    let n = meshes.len();
    let outputs: Vec<(PathBuf, find::Mesh)> = meshes
        .into_iter()
        .enumerate()
        .map(|(i, mesh)| Ok((find::io::paths::numbered(&a.output, i, n)?, mesh)))
        .collect::<Result<_>>()?;
    if let Some(sheet) = &a.contact_sheet {
        if sheet.extension().is_none_or(|e| !e.eq_ignore_ascii_case("png")) {
            return usage("--contact-sheet must be a .png file");
        }
    }
    // Every output staged first, renamed into place together at the end.
    let mut staged = common::Outputs::new();
    for (path, mesh) in &outputs {
        common::stage_mesh(&mut staged, path, a.output_format.or(&a.format), mesh)?;
        a.output_format.stage_sidecars(&mut staged, path, mesh)?;
    }
    if let Some(sheet) = &a.contact_sheet {
        let meshes: Vec<find::Mesh> = outputs.iter().map(|(_, m)| m.clone()).collect();
        let labels: Vec<String> = outputs.iter().map(|(p, _)| sheet_label(p)).collect();
        let (w, h, px) = find::render::preview_sheet(&meshes, &labels, 256)?;
        common::stage(&mut staged, sheet, |tmp| Ok(find::render::png::write_png8(tmp, w, h, 3, &px)?))?;
    }
    staged.commit()?;
    note(
        TOOL,
        a.quiet,
        format!(
            "wrote {} of {} vertices ({}): {}",
            meshes_named(outputs.len()),
            template.vertex_count(),
            model.kind().name(),
            files_named(&outputs.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>())
        ),
    );
    Ok(ExitCode::SUCCESS)
}

fn cmd_pca(a: PcaArgs) -> Result<ExitCode> {
    use common::counts::MAX_STEPS;
    use find::pca::{self, BuildOptions};
    common::counts::check(&[
        ("--register-steps", Some(a.register_steps), MAX_STEPS),
        ("--iterations", Some(a.iterations), MAX_STEPS),
    ])?;
    let options = BuildOptions {
        components: a.components,
        register: find::register::RegisterOptions {
            steps: a.register_steps,
            seed: a.seed,
            ..find::register::RegisterOptions::WHOLE
        },
        nonrigid: find::register::nonrigid::NonRigidOptions {
            iterations: a.iterations,
            trim: a.trim,
            seed: a.seed,
            ..Default::default()
        },
        trained_on: if a.tpose_only { "tpose".into() } else { "all".into() },
    };
    options.check()?;
    a.io.paths(common::Role::ReplacedFolder).check()?;
    let (data, template_path, output) = (&a.io.data, &a.io.template, &a.io.output);
    let folder = find::io::folder::FolderOutput::prepare(
        output,
        find::pca::WRITER,
        a.force,
        Some(find::pca::legacy_layout),
    )?;
    common::check_parent(output)?;
    let template = common::read_mesh(template_path, None)?;
    let scans = train::dataset::load_selected(data, &a.select.get(a.tpose_only))?;
    let started = std::time::Instant::now();
    let bar = common::progress(scans.len() as u64, "registering and deforming", a.quiet);
    let built = pca::build(&template, &scans, &options, &|| bar.inc(1)).map_err(|e| e.with_path(data))?;
    bar.finish_and_clear();
    // Written beside the target and swapped in, so a failure leaves no half-written model.
    folder.write(|tmp| built.write(tmp))?;
    let info = &built.model.info;
    let three: f64 = info.explained_variance.iter().take(3).sum();
    let worst = info.deformation_mean_distance.iter().copied().fold(0.0, f64::max);
    note(
        TOOL,
        a.quiet,
        format!(
            "{}: PCA of {} scans ({}) on {} vertices: {} components, the first 3 explain {:.1} % of the variance; \
             deformed templates within {:.2} mm of their scans (mean; worst scan); {:.1} s",
            output.display(),
            info.scans.len(),
            info.trained_on,
            info.vertices,
            info.components,
            three * 100.0,
            worst * 1e3,
            started.elapsed().as_secs_f64()
        ),
    );
    Ok(ExitCode::SUCCESS)
}

fn cmd_import(a: ImportArgs) -> Result<ExitCode> {
    let beside = a.onnx.with_file_name("latents.json");
    let latents = a.latents.clone().or_else(|| beside.is_file().then_some(beside));
    {
        use common::Role;
        let mut paths = common::Paths::new()
            .add("the ONNX file", &a.onnx, Role::Input)
            .add("--template", &a.template, Role::Input)
            .opt(
                if a.latents.is_some() { "--latents" } else { "the latents.json beside the ONNX file" },
                latents.as_ref(),
                Role::Input,
            );
        for name in train::model_folder::IMPORTED_FILES {
            paths = paths.add(format!("-o ({name})"), a.output.join(name), Role::Output);
        }
        paths.check()?;
    }
    let template = common::read_mesh(&a.template, None)?;
    let config =
        train::model_folder::import_official(&a.onnx, &template, &a.template, latents.as_deref(), &a.output)?;
    note(
        TOOL,
        a.quiet,
        format!(
            "{}: the official network ({} trunk layers of {}, codes {}/{}/{}) on {} ({} vertices, read raw){}",
            a.output.display(),
            config.trunk_layers,
            config.width,
            config.shape_code,
            config.pose_code,
            config.texture_code,
            a.template.display(),
            template.vertex_count(),
            match &latents {
                Some(p) => format!(", code statistics from {}", p.display()),
                None => ", no code statistics (no latents.json beside it; --latents FILE)".into(),
            }
        ),
    );
    Ok(ExitCode::SUCCESS)
}

fn run() -> Result<ExitCode> {
    let cli = common::parse_args::<Cli>();
    match cli.command {
        Command::Train(a) => cmd_train(a),
        Command::Fit(a) => cmd_fit(a),
        Command::Sample(a) => cmd_sample(a),
        Command::Pca(a) => cmd_pca(a),
        Command::ImportOnnx(a) => cmd_import(a),
    }
}

/// `--contrastive`: the contrastive loss's form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ContrastiveForm {
    Bounded,
    Paper,
    Official,
}

common::tool_main!(Cli);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_supervision_needs_a_batch_of_two() {
        let cli = Cli::try_parse_from([
            TOOL,
            "train",
            "--data",
            "d",
            "-t",
            "t.ply",
            "-o",
            "m",
            "--supervision",
            "pose",
            "--batch",
            "1",
        ])
        .unwrap();
        let Command::Train(a) = cli.command else { panic!() };
        let mut c = TrainConfig::new("d".into(), "t.ply".into());
        c.supervision = Supervision::Pose;
        let e = overrides(&a.data).apply(&mut c).unwrap_err();
        assert_eq!(e.kind(), find::ErrorKind::Usage, "{e}");
    }
}
