//! `find-parts`: parts of a foot learned without labels (FIND §3.3). `build` renders random
//! feet from a model, trains a small feature network on them, clusters pixel features into
//! 20 parts, trains a linear head and lifts the labels onto the template: the parts folder
//! `find-fit images --parts` reads. `label` labels one image with a parts folder.

mod common;

use anyhow::Result;
use clap::{Args as ClapArgs, Parser, Subcommand};
use common::{note, usage};
use find::model::TrainedModel;
use find::parts::{self, PartsModel, PartsOptions, Stage};
use std::path::PathBuf;
use std::process::ExitCode;

const TOOL: &str = "find-parts";

/// Parts learned without labels: a feature network trained on renders of a model, k-means
/// of its pixel features into 20 parts, a linear head, and the parts lifted onto the
/// template as per-vertex logits — what `find-fit images --parts` fits with.
///
/// Examples:
///   find-parts build --model demo --template template.obj -o parts/
///   find-parts build --model demo --template template.obj --quick -o parts-quick/
///   find-parts label --parts parts/ --image rgb/000.png --mask masks/000.png -o labels.png
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The whole pipeline: renders → feature network → k-means → head → per-vertex parts.
    Build(BuildArgs),
    /// Labels one RGB image (with its mask) by a parts folder: a colour label map (PNG) or
    /// the labels as a u8 H×W array (.npy; 0 background, 1…20 parts).
    Label(LabelArgs),
}

#[derive(Debug, ClapArgs)]
struct BuildArgs {
    /// The model folder (find-train train or import-onnx); it needs its code distribution.
    #[arg(long, value_name = "MODEL")]
    model: PathBuf,

    /// The template the model deforms (the one find-fit will fit with).
    #[arg(short, long, value_name = "MESH")]
    template: PathBuf,

    /// The parts folder to write: parts.json, network.safetensors, vertex_logits.npy,
    /// parts.png (the mean foot coloured by part), labels.png (renders and their labels).
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,

    /// Small sizes (32² pictures, 600 of them, 400 training steps): minutes, for tests and demos.
    #[arg(long)]
    quick: bool,

    /// Picture side the network works at (a multiple of 8, 16 to 1024) [default: 64; 32 with --quick].
    #[arg(long, value_name = "PX")]
    size: Option<usize>,

    /// Network width (even, 2 to 512) [default: 16].
    #[arg(long, value_name = "N")]
    width: Option<usize>,

    /// Random feet rendered for training [default: 400; 60 with --quick].
    #[arg(long, value_name = "N")]
    feet: Option<usize>,

    /// Views of each training foot [default: 20; 10 with --quick].
    #[arg(long, value_name = "N")]
    views: Option<usize>,

    /// Training steps of the network, 16 pictures each, at most 10,000,000 [default: 2000;
    /// 400 with --quick].
    #[arg(long, value_name = "N")]
    steps: Option<usize>,

    /// Weight of the network's template-coordinate output (0: a masked autoencoder alone).
    #[arg(long, value_name = "W", default_value_t = find::parts::net::TrainOptions::default().weight_coords)]
    weight_coords: f64,

    /// Share of the predicted template coordinates in the clustered features, against 1 for
    /// each of the network's four hidden maps: large values cut the template into regions
    /// that are the same place on every foot and view; 1 lets shading and outline weigh in.
    #[arg(long, value_name = "W", default_value_t = find::parts::PartsOptions::default().cluster_coords)]
    cluster_coords: f64,

    /// Adam steps refining the lifted logits through the soft blend (FIND's per-vertex
    /// features); 0 keeps the votes; at most 10,000,000 [default: 100; 40 with --quick].
    #[arg(long, value_name = "N")]
    refine_steps: Option<usize>,

    /// Views of the mean foot voted onto the template [default: 300; 100 with --quick].
    #[arg(long, value_name = "N")]
    lift_views: Option<usize>,

    /// Seed of every draw.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    /// Replace a parts folder find-parts build wrote before (never a folder holding
    /// anything else).
    #[arg(long)]
    force: bool,

    #[command(flatten)]
    format: common::InputFormat,

    /// No progress bars or summary.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Debug, ClapArgs)]
struct LabelArgs {
    /// The parts folder (find-parts build).
    #[arg(long, value_name = "DIR")]
    parts: PathBuf,

    /// The RGB image (PNG).
    #[arg(long, value_name = "PNG")]
    image: PathBuf,

    /// Its foreground mask (8-bit grey or RGBA PNG, foreground > 127), the same size.
    #[arg(long, value_name = "PNG")]
    mask: PathBuf,

    /// Where to write: .png (colour label map) or .npy (u8 labels).
    #[arg(short, long, value_name = "FILE")]
    output: PathBuf,
}

fn cmd_build(a: BuildArgs) -> Result<ExitCode> {
    use common::counts::MAX_STEPS;
    common::counts::check(&[("--steps", a.steps, MAX_STEPS), ("--refine-steps", a.refine_steps, MAX_STEPS)])?;
    let mut o = if a.quick { PartsOptions::quick() } else { PartsOptions::default() };
    let set = |slot: &mut usize, v: Option<usize>| {
        if let Some(v) = v {
            *slot = v;
        }
    };
    set(&mut o.size, a.size);
    set(&mut o.width, a.width);
    set(&mut o.feet, a.feet);
    set(&mut o.views, a.views);
    set(&mut o.train.steps, a.steps);
    set(&mut o.lift_views, a.lift_views);
    set(&mut o.refine.steps, a.refine_steps);
    if o.refine.steps == 0 {
        o.refine_feet = 0;
    }
    o.train.weight_coords = a.weight_coords;
    o.cluster_coords = a.cluster_coords;
    o.seed = a.seed;
    if let Err(e) = parts::check_size_width(o.size, o.width) {
        return usage(format!("--size and --width: {}", e.message()));
    }
    if o.feet == 0 || o.views == 0 || o.train.steps == 0 || o.lift_views == 0 {
        return usage("--feet, --views, --steps and --lift-views must be at least 1");
    }
    if !(a.weight_coords.is_finite() && a.weight_coords >= 0.0) {
        return usage(format!("--weight-coords must be a finite number ≥ 0, got {}", a.weight_coords));
    }
    if !(a.cluster_coords.is_finite() && a.cluster_coords > 0.0) {
        return usage(format!("--cluster-coords must be a finite number > 0, got {}", a.cluster_coords));
    }
    common::Paths::new()
        .add("--model", &a.model, common::Role::InputFolder)
        .add("--template", &a.template, common::Role::Input)
        .add("-o", &a.output, common::Role::ReplacedFolder)
        .check()?;
    let folder = find::io::folder::FolderOutput::prepare(
        &a.output,
        parts::WRITER,
        a.force,
        Some(parts::legacy_layout),
    )?;
    common::check_parent(&a.output)?;
    let model = TrainedModel::load(&a.model, &candle_core::Device::Cpu)?;
    let template = common::read_mesh(&a.template, a.format.get())?;
    model.check_template(&template, &a.template)?;
    model.latents()?;
    let started = std::time::Instant::now();
    let mut bar: Option<(Stage, indicatif::ProgressBar)> = None;
    let built = parts::build(&model, &template, &o, &mut |stage, done, total| {
        if bar.as_ref().map(|b| b.0) != Some(stage) {
            if let Some((_, b)) = bar.take() {
                b.finish_and_clear();
            }
            bar = Some((stage, common::progress(total as u64, stage.name(), a.quiet)));
        }
        if let Some((_, b)) = &bar {
            b.set_length(total as u64);
            b.set_position(done as u64);
        }
    })?;
    if let Some((_, b)) = bar.take() {
        b.finish_and_clear();
    }
    let pictures = parts::pictures(&built, &model, &template, 6, find::seed::mix(o.seed ^ 0x5eed))?;
    folder.write(|tmp| built.write(tmp, &pictures))?;
    let m = &built.info.measures;
    let cross: Vec<String> = m.cross_foot_agreement.iter().map(|c| format!("{c:.2}")).collect();
    note(
        TOOL,
        a.quiet,
        format!(
            "{}: {} parts on {} vertices ({} seen); lift agreement {:.2}, other feet {}; head accuracy {:.2}; {:.1} s",
            a.output.display(),
            parts::PARTS,
            built.info.vertices,
            m.seen_vertices,
            m.lift_agreement,
            cross.join(", "),
            m.head_accuracy,
            started.elapsed().as_secs_f64()
        ),
    );
    Ok(ExitCode::SUCCESS)
}

fn cmd_label(a: LabelArgs) -> Result<ExitCode> {
    let ext = a.output.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase());
    let npy = match ext.as_deref() {
        Some("png") => false,
        Some("npy") => true,
        _ => return usage(format!("{}: the output must end in .png or .npy", a.output.display())),
    };
    common::check_parent(&a.output)?;
    common::Paths::new()
        .add("--parts", &a.parts, common::Role::InputFolder)
        .add("--image", &a.image, common::Role::Input)
        .add("--mask", &a.mask, common::Role::Input)
        .add("-o", &a.output, common::Role::Output)
        .check()?;
    let model = PartsModel::read(&a.parts)?;
    let mask = find::fit::images::Mask::read(&a.mask)?;
    let (w, h, rgb) = find::render::png::read_rgb(&a.image)?;
    if (w, h) != (mask.width, mask.height) {
        return Err(find::Error::invalid_argument(format!(
            "the image is {w}×{h} but its mask {} is {}×{}",
            a.mask.display(),
            mask.width,
            mask.height
        ))
        .with_path(&a.image)
        .into());
    }
    let labels = model.label_image(&rgb, &mask.values, w, h)?;
    if npy {
        common::write_npy(&a.output, &find::io::NpyArray::from_u8(labels, &[h, w])?)?;
    } else {
        let px: Vec<u8> = labels.iter().flat_map(|&l| parts::part_colour(l as usize)).collect();
        find::io::write_atomic(&a.output, |tmp| find::render::png::write_png8(tmp, w, h, 3, &px))?;
    }
    Ok(ExitCode::SUCCESS)
}

fn run() -> Result<ExitCode> {
    let cli = common::parse_args::<Cli>();
    match cli.command {
        Command::Build(a) => cmd_build(a),
        Command::Label(a) => cmd_label(a),
    }
}

common::tool_main!(Cli);
