//! `find-fit`: fits a trained FIND model (network frozen) to a target. `images`: cameras
//! and one silhouette mask per camera — the codes and the 9-DoF registration by the soft
//! silhouette. `scan`: one scan mesh (OBJ, PLY or STL, metres), no dataset folder needed —
//! registration, then the codes by chamfer.

mod common;

use anyhow::Result;
use clap::{Args as ClapArgs, Parser, Subcommand};
use common::{note, usage, Role};
use find::fit::batch::{Listing, TargetFolder};
use find::fit::folder::{
    outputs as fit_outputs, write_image_fit, ImageSources, Origin, Sources, IMAGE_FILES, SCAN_FILES,
};
use find::fit::images::{Coarse, FitEvent, Start};
use find::fit::{fit_images, ImageFitOptions, ImageTarget, MeshFile, ScanFitOptions};
use find::train::TrainedModel;
use std::path::PathBuf;
use std::process::ExitCode;

const TOOL: &str = "find-fit";

/// Fit a FIND model to multi-view silhouettes or to a scan: the fitted mesh (vertex
/// colours, in the cameras' or the scan's frame), its codes and registration, a report and
/// the per-step log, in one folder.
///
/// Examples:
///   find-fit images --model demo --template template.obj --cameras cams.json --masks sil/ -o fit/
///   find-fit images --model demo --template t.ply --cameras cams.json --masks sil/ --identity -o fit/
///   find-fit images --model demo --template t.ply --targets feet/ -o fits/ -j 2
///   find-fit scan --model demo --template template.obj --scan foot.ply -o fit/
///   find-fit scan --model model --template template-2k.ply --scan right.stl --right -o fit-right/
///   find-fit colmap sparse/0 --masks masks/ --distance IMG_1.JPG,IMG_9.JPG,0.42 --width 512 -o foot/
///   find-fit images --model demo --template t.ply --cameras foot/cams.json --masks foot/masks -o fit/
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fit to silhouettes: one mask per camera (DIR/000.png, 001.png, …, foreground > 127).
    Images(ImageArgs),
    /// Fit one scan: register the template to it, then optimise the codes by chamfer.
    Scan(ScanArgs),
    /// Make an image-fit target from a COLMAP text model: cams.json (one camera per
    /// registered image, by name), names.txt, and masks/ (and rgb/) numbered to match.
    Colmap(ColmapArgs),
    /// Score meshes against a target without fitting: the loss terms an image fit would
    /// give each (silhouette; parts with --parts), one JSON line per mesh on stdout.
    Score(ScoreArgs),
}

#[derive(Debug, ClapArgs)]
struct ScoreArgs {
    /// The meshes to score: the template's topology in the cameras' frame (fit.ply files,
    /// the model fitted to the target's scan, find-train sample's output placed there).
    #[arg(required = true, value_name = "MESH")]
    meshes: Vec<PathBuf>,

    /// The model folder the fits are of.
    #[arg(long, value_name = "MODEL")]
    model: PathBuf,

    /// The template the meshes share (its `cap` faces are left out of the silhouettes).
    #[arg(short, long, value_name = "MESH")]
    template: PathBuf,

    /// The cameras (find-render's camera JSON).
    #[arg(long, value_name = "JSON")]
    cameras: PathBuf,

    /// One mask per camera, DIR/000.png, 001.png, ….
    #[arg(long, value_name = "DIR")]
    masks: PathBuf,

    /// The target's RGB images (needed with --parts).
    #[arg(long, value_name = "DIR", requires = "parts")]
    images: Option<PathBuf>,

    /// A parts folder (find-parts build): adds the part term, its labels from the images.
    #[arg(long, value_name = "PARTS", requires = "images")]
    parts: Option<PathBuf>,

    /// The part term against the parts network's probabilities rather than its labels.
    #[arg(long, requires = "parts")]
    parts_soft: bool,

    /// The soft silhouette's σ (NDC²): default the fit's last step's (--sigma-end).
    #[arg(long, default_value_t = ImageFitOptions::default().sigma_end)]
    sigma: f64,

    /// Weight of the silhouette MSE.
    #[arg(long, default_value_t = ImageFitOptions::default().weight_silhouette)]
    weight_silhouette: f64,

    /// Weight of the part term.
    #[arg(long, default_value_t = ImageFitOptions::default().weight_parts)]
    weight_parts: f64,

    #[command(flatten)]
    format: common::InputFormat,
}

fn cmd_score(a: ScoreArgs) -> Result<ExitCode> {
    // Scored at one σ: the fit's first and last alike (the checks then name --sigma).
    let options = ImageFitOptions {
        sigma: a.sigma,
        sigma_end: a.sigma,
        weight_silhouette: a.weight_silhouette,
        weight_parts: a.weight_parts,
        ..ImageFitOptions::default()
    };
    options.check()?;
    let model = TrainedModel::load(&a.model, &candle_core::Device::Cpu)?;
    let template = common::read_mesh(&a.template, a.format.get())?;
    let mut target = ImageTarget::read(&a.cameras, &a.masks)?;
    if let (Some(images), Some(dir)) = (&a.images, &a.parts) {
        target.read_images(images)?;
        let p = find::parts::PartsModel::read(dir)?;
        p.check_template(&template, &a.template, dir)?;
        target.label_parts(&p, a.parts_soft)?;
    }
    // Every mesh read and checked before anything is written.
    let meshes = a.meshes.iter().map(|p| common::read_mesh(p, a.format.get())).collect::<Result<Vec<_>>>()?;
    let files: Vec<MeshFile> =
        meshes.iter().zip(&a.meshes).map(|(mesh, path)| MeshFile { mesh, path }).collect();
    let scores = find::fit::score_meshes(
        &model,
        MeshFile { mesh: &template, path: &a.template },
        &target,
        &files,
        &options,
    )?;
    use std::io::Write;
    let mut out = common::stdout();
    for (path, e) in a.meshes.iter().zip(&scores) {
        let line = serde_json::json!({
            "mesh": path.display().to_string(),
            "silhouette": e.terms.silhouette,
            "parts": a.parts.as_ref().map(|_| e.terms.parts),
            "total": e.terms.total,
            "soft_iou": e.terms.soft_iou,
            "views_soft_iou": e.soft_iou,
            "sigma": a.sigma,
        });
        writeln!(out, "{line}")?;
    }
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}

#[derive(Debug, ClapArgs)]
struct ColmapArgs {
    /// The COLMAP text model's folder (cameras.txt, images.txt; `colmap model_converter
    /// --output_type TXT` writes one). Undistorted pinhole cameras only.
    #[arg(value_name = "MODEL_DIR")]
    model: PathBuf,

    /// The target folder to write: cams.json, names.txt, masks/000.png, … (rgb/ with --images).
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,

    /// The masks' folder: for image NAME, NAME.png (COLMAP's convention) or NAME with a .png
    /// extension; at the model's image size or the camera's (--width).
    #[arg(long, value_name = "DIR")]
    masks: Option<PathBuf>,

    /// The photos' folder (for the RGB term), found as the masks are.
    #[arg(long, value_name = "DIR")]
    images: Option<PathBuf>,

    /// COLMAP units to metres: multiply the world by this.
    #[arg(long, value_name = "FACTOR", conflicts_with = "distance")]
    scale: Option<f64>,

    /// COLMAP units to metres from a known distance: NAME_A,NAME_B,METRES (the two images'
    /// camera centres were that far apart).
    #[arg(long, value_name = "A,B,METRES")]
    distance: Option<String>,

    /// Resize every camera (and its masks and photos) to this width in pixels.
    #[arg(long, value_name = "PX")]
    width: Option<u32>,

    /// Replace a target folder already there.
    #[arg(long)]
    force: bool,

    /// No messages.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FitSideArg {
    /// From the scan's geometry.
    Auto,
    /// A left foot.
    Left,
    /// A right foot.
    Right,
}

#[derive(Debug, ClapArgs)]
struct ScanArgs {
    /// The model folder (find-train train or import-onnx).
    #[arg(long, value_name = "MODEL")]
    model: PathBuf,

    /// The template (the model's, or a resampling of it), in the model's frame.
    #[arg(short, long, value_name = "MESH")]
    template: PathBuf,

    /// The scan to fit (.obj, .ply or .stl), metres; anywhere in space, in any scanner's
    /// convention (open or cut flat at the leg, standing with an open sole, a sliced scan).
    #[arg(long, value_name = "MESH")]
    scan: PathBuf,

    /// The output folder: fit.ply (on the scan), fit-canonical.ply (in the scan's canonical
    /// frame, for find-measure), model-canonical.ply (the model's foot at the codes, before
    /// the detail stage), frame.npy (scan → canonical, 4×4), shape.npy, pose.npy,
    /// texture.npy, registration.npy, report.json, log.csv (must not hold a fit already,
    /// unless --force).
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,

    /// Which foot the scan is: auto (from its geometry), left or right. FIND's models are
    /// of left feet: a right foot is mirrored for the fit and the result mirrored back.
    #[arg(long, value_enum, default_value_t = FitSideArg::Auto)]
    side: FitSideArg,

    /// The scan is a right foot (the same as --side right).
    #[arg(long, conflicts_with = "side")]
    right: bool,

    /// Fit the scan where it lies (principal axes start) instead of placing it by its
    /// geometry first (the foot alone, floor fragments left out).
    #[arg(long)]
    no_locate: bool,

    /// Compare the model with the whole scan, caps, fills and openings included (by default
    /// only where the scan has surface, so a scan cut lower than the template, or one with
    /// no sole, does not squash the fit).
    #[arg(long)]
    whole: bool,

    /// Adam steps over the codes (at most 10,000,000).
    #[arg(long, default_value_t = ScanFitOptions::default().steps)]
    steps: usize,

    /// Their learning rate.
    #[arg(long, default_value_t = ScanFitOptions::default().lr)]
    lr: f64,

    /// Surface samples per side of the chamfer (at most 10,000,000).
    #[arg(long, default_value_t = ScanFitOptions::default().samples)]
    samples: usize,

    /// Registration steps (at most 10,000,000).
    #[arg(long, default_value_t = ScanFitOptions::default().register_steps)]
    register_steps: usize,

    /// Start the registration from the identity instead of principal axes and flips (for
    /// scans already in the model's frame).
    #[arg(long)]
    no_register_init: bool,

    /// λ_smooth on the deformed template.
    #[arg(long, default_value_t = ScanFitOptions::default().smooth)]
    weight_smooth: f64,

    /// For a partial scan: drop this fraction of the largest nearest distances in each
    /// direction of the chamfer (registration and codes), e.g. 0.1; 0 keeps every match.
    #[arg(long, default_value_t = ScanFitOptions::default().trim, value_name = "F")]
    trim: f32,

    /// Weight of the prior on the codes (mean squared σ-distance from the model's code
    /// distribution, latents.json or the trained codes'); 0: none. For partial scans, with
    /// --trim: what the scan lacks then stays like the trained feet, e.g. 0.01.
    #[arg(long, default_value_t = ScanFitOptions::default().weight_prior, value_name = "W")]
    weight_prior: f64,

    /// The template's cap (its ankle slice: not foot surface) from an NPY list of face
    /// indices, e.g. FIND's templ_masked_faces.npy beside its template.obj. Without it a
    /// template carrying no `cap` mask gets one from its flat top, when it has one (the FIND
    /// template's slice is not flat: pass its mask).
    #[arg(long, value_name = "FACES.npy")]
    cap_mask: Option<PathBuf>,

    /// The template's keypoints: the fitted meshes carry them (find-measure then reads the
    /// side from them, not from the geometry). Without it, a keypoints.csv beside the
    /// template (FIND's layout: find-template/keypoints.csv) is taken when it fits, with a note.
    #[command(flatten)]
    keypoints: common::KeypointsArg,

    /// Fit the codes on the template decimated to about this many faces when it has more
    /// than twice as many, then evaluate the network at the template's own vertices (the
    /// fit comes out at the template's resolution); 0: fit at the template's resolution
    /// (slower, no more accurate).
    #[arg(long, default_value_t = ScanFitOptions::default().fit_faces, value_name = "N")]
    fit_faces: usize,

    /// Iterations of the detail stage: the model's foot deformed onto the scan, smoothly,
    /// along its normals and only where the scan has surface (the template's vertices kept);
    /// 0: the model's foot alone.
    #[arg(long, default_value_t = ScanFitOptions::default().refine, value_name = "N")]
    refine: usize,

    /// Seed of the samples.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    /// A PCA model (find-train pca): alternations of registration and coefficients (at
    /// most 10,000,000).
    #[arg(long, default_value_t = find::pca::fit::PcaFitOptions::default().iterations, value_name = "N")]
    pca_iterations: usize,

    /// A PCA model: weight of the Gaussian prior on the unit-σ coefficients (a one-σ
    /// coefficient weighs like a residual of √W mm at every pair).
    #[arg(long, default_value_t = find::pca::fit::PcaFitOptions::default().prior, value_name = "W")]
    pca_prior: f64,

    /// Also write fit.NAME.npy per face mask of the template (int64 face indices) and
    /// fit.keypoints.csv (FIND's layout), for readers that cannot see them in the PLY.
    #[arg(long)]
    sidecars: bool,

    /// Replace a fit already in the output folder.
    #[arg(long)]
    force: bool,

    #[command(flatten)]
    units: common::UnitsArg,

    #[command(flatten)]
    format: common::InputFormat,

    /// No messages or progress on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Debug, ClapArgs)]
struct ImageArgs {
    /// The model folder (find-train train or import-onnx); it needs latents.json or
    /// trained codes (the codes start at their mean and the prior is their distribution).
    #[arg(long, value_name = "MODEL")]
    model: PathBuf,

    /// The template (the model's, or a resampling of it), in the model's frame; its `cap`
    /// faces are left out of the silhouettes.
    #[arg(short, long, value_name = "MESH")]
    template: PathBuf,

    /// The cameras: find-render's camera JSON (a list), e.g. from --write-cameras.
    #[arg(long, value_name = "JSON", required_unless_present = "targets", requires = "masks")]
    cameras: Option<PathBuf>,

    /// The masks: one PNG per camera, 000.png, 001.png, … in the cameras' order, each the
    /// camera's size; foreground where grey (or alpha) > 127.
    #[arg(long, value_name = "DIR", requires = "cameras")]
    masks: Option<PathBuf>,

    /// RGB images of the foot, one per camera (DIR/000.png, … like the masks): adds the RGB
    /// loss (the network's colours, lit as --light says, through the soft colour blend,
    /// inside the masks), which fits the texture code too. With --targets: NAME/rgb/.
    #[arg(long, value_name = "DIR")]
    images: Option<PathBuf>,

    /// Weight of the RGB loss.
    #[arg(long, default_value_t = ImageFitOptions::default().weight_rgb)]
    weight_rgb: f64,

    /// A parts folder (find-parts build, on this template): adds the part loss — the
    /// target images labelled by its network, the template's per-vertex parts rendered
    /// through the soft blend, cross-entropy × soft silhouette (FIND's Sil + CE). Needs
    /// --images (with --targets, NAME/rgb/ in every target). Writes parts.png: per view the
    /// target's labels beside the fitted mesh's.
    #[arg(long, value_name = "DIR")]
    parts: Option<PathBuf>,

    /// Weight of the part loss (FIND: 1, beside the silhouette's 5).
    #[arg(long, default_value_t = ImageFitOptions::default().weight_parts)]
    weight_parts: f64,

    /// Adds the perceptual term (the stand-in for FIND's VGG term): the --parts network's
    /// features of the rendered image against the target image's. Needs --parts and
    /// --images; with --weight-parts 0 it is fitted without the part loss.
    #[arg(long, requires = "parts")]
    perceptual: bool,

    /// Weight of the perceptual term.
    #[arg(long, default_value_t = ImageFitOptions::default().weight_perceptual)]
    weight_perceptual: f64,

    /// The part loss's mask factor passes no gradient to the silhouette (FIND's does:
    /// pixels it labels wrongly then pull the silhouette in).
    #[arg(long)]
    parts_mask_detached: bool,

    /// The part loss's targets are the network's part probabilities per pixel (interpolated
    /// between its cells) rather than FIND's arg-max labels: a pixel the network is unsure
    /// of pulls as weakly as it is sure.
    #[arg(long)]
    parts_soft: bool,

    /// Direction towards the light the images were lit by, X,Y,Z (world), or `camera`
    /// (find-render's --light; its default is +Z, FIND's light above the foot).
    #[arg(long, default_value = "0,0,1", value_name = "X,Y,Z|camera")]
    light: String,

    /// A folder of targets: every subfolder NAME holding cams.json and masks/ is fitted into
    /// OUTPUT/NAME/; one failing target does not stop the others (exit 1 if any failed).
    /// Targets whose OUTPUT/NAME/fit.ply exists are skipped unless --force.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["cameras", "masks"])]
    targets: Option<PathBuf>,

    /// Targets fitted at once with --targets.
    #[arg(short = 'j', long, default_value_t = 1, value_name = "N")]
    jobs: usize,

    /// The output folder: fit.ply, shape.npy, pose.npy, texture.npy, registration.npy,
    /// report.json, log.csv, overlay.png (must not hold a fit already, unless --force); with
    /// --targets, one such folder per target inside it.
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,

    /// The foot is a right foot (the model is of left feet: mirrored in y into the cameras).
    #[arg(long)]
    right: bool,

    /// Steps over the codes and the registration together (at most 10,000,000).
    #[arg(long, default_value_t = ImageFitOptions::default().steps)]
    steps: usize,

    /// Registration-only steps before them, codes at their means (at most 10,000,000).
    #[arg(long, default_value_t = ImageFitOptions::default().register_steps)]
    register_steps: usize,

    /// Adam's rate for the codes.
    #[arg(long, default_value_t = ImageFitOptions::default().lr_codes)]
    lr: f64,

    /// Adam's rate for the registration (radians, scale, metres).
    #[arg(long, default_value_t = ImageFitOptions::default().lr_registration)]
    lr_registration: f64,

    /// The soft silhouette's σ in NDC² at the first step (FIND: 1e-4 throughout).
    #[arg(long, default_value_t = ImageFitOptions::default().sigma)]
    sigma: f64,

    /// σ at the last step: it falls geometrically from --sigma (coarse to fine; the soft
    /// silhouette at 1e-4 is dilated by about a pixel, so its best fit is a shrunken foot).
    #[arg(long, default_value_t = ImageFitOptions::default().sigma_end)]
    sigma_end: f64,

    /// Weight of the silhouette MSE (FIND: 5).
    #[arg(long, default_value_t = ImageFitOptions::default().weight_silhouette)]
    weight_silhouette: f64,

    /// Weight of the code prior (mean squared σ-distance from the code distribution).
    #[arg(long, default_value_t = ImageFitOptions::default().weight_prior)]
    weight_prior: f64,

    /// Weight of the registration scale's anisotropy, Σ (ln s_i − mean ln s)² (the shape
    /// codes, not the per-axis scale, should explain the foot's proportions).
    #[arg(long, default_value_t = ImageFitOptions::default().weight_anisotropy)]
    weight_anisotropy: f64,

    /// Start the registration from this parameter file (find-register's 9 values) instead
    /// of a search from the masks (every orientation, scored by IoU).
    #[arg(long, value_name = "NPY", conflicts_with = "identity")]
    registration: Option<PathBuf>,

    /// Start the registration from the identity: the cameras are in the template's frame.
    #[arg(long)]
    identity: bool,

    /// Distinct orientations (40° apart) from the start search that each run the first 40
    /// registration steps; the lowest loss goes on (at most 1,000).
    #[arg(long, default_value_t = ImageFitOptions::default().starts)]
    starts: usize,

    /// Coarse to fine in image size. auto (the default): chosen from the masks' size — the
    /// start search and the first half of the steps at ≤ 64 px a side, then ≤ 128 px until
    /// the last tenth, which runs at the masks' own size (every step at full size with
    /// --parts or --perceptual). F: the start search and the first --coarse-until of the
    /// steps at 1/F the resolution (cameras scaled, masks and images averaged over F×F
    /// blocks), the rest at full size; 1: every step at full size.
    #[arg(long, value_name = "auto|F", default_value_t = ImageFitOptions::default().coarse)]
    coarse: Coarse,

    /// With --coarse F: the fraction of the steps (registration and codes) at the coarse
    /// level; the part and perceptual terms join at the fine level.
    #[arg(long, value_name = "FRACTION", default_value_t = ImageFitOptions::default().coarse_until)]
    coarse_until: f64,

    /// Fit on the template decimated to about this many faces when it has more than twice
    /// as many, then evaluate the network at the template's own vertices (the fit comes out
    /// at the template's resolution); 0: fit at the template's resolution. With --parts or
    /// --perceptual the fit runs at the template's resolution.
    #[arg(long, default_value_t = ImageFitOptions::default().fit_faces, value_name = "N")]
    fit_faces: usize,

    /// Keep the registration at its start (with --identity or --registration).
    #[arg(long)]
    fix_registration: bool,

    /// Keep the registration's scale at its start.
    #[arg(long)]
    fix_scale: bool,

    /// Also write fit.NAME.npy per face mask of the template (int64 face indices) and
    /// fit.keypoints.csv (FIND's layout), for readers that cannot see them in the PLY.
    #[arg(long)]
    sidecars: bool,

    /// Replace a fit already in the output folder.
    #[arg(long)]
    force: bool,

    #[command(flatten)]
    format: common::InputFormat,

    /// No messages or progress on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

fn cmd_images(a: ImageArgs) -> Result<ExitCode> {
    use common::counts::{MAX_CANDIDATES, MAX_STEPS};
    common::counts::check(&[
        ("--steps", Some(a.steps), MAX_STEPS),
        ("--register-steps", Some(a.register_steps), MAX_STEPS),
        ("--starts", Some(a.starts), MAX_CANDIDATES),
    ])?;
    if a.parts.is_some() && a.images.is_none() && a.targets.is_none() {
        return usage("--parts needs the target's RGB images: add --images DIR");
    }
    if a.jobs == 0 {
        return usage("-j must be at least 1");
    }
    let mut options = image_options(&a)?;
    options.check()?;
    common::check_folder(&a.output)?;
    let paths = common::Paths::new()
        .add("--model", &a.model, Role::InputFolder)
        .add("--template", &a.template, Role::Input)
        .opt("--cameras", a.cameras.as_ref(), Role::Input)
        .opt("--masks", a.masks.as_ref(), Role::InputFolder)
        .opt("--images", a.images.as_ref(), Role::InputFolder)
        .opt("--parts", a.parts.as_ref(), Role::InputFolder)
        .opt("--registration", a.registration.as_ref(), Role::Input)
        .opt("--targets", a.targets.as_ref(), Role::InputFolder);
    match &a.targets {
        None => paths.named(fit_outputs(&a.output, IMAGE_FILES, a.sidecars), Role::Output).check()?,
        Some(_) => paths.check()?,
    }
    if a.targets.is_none() {
        find::fit::folder::check_free(&a.output, "fit.ply", "a fit", a.force)?;
    }
    if let Some(p) = &a.registration {
        options.start = Start::Given(find::register::Params::read_npy(p)?);
    }
    let model = TrainedModel::load(&a.model, &candle_core::Device::Cpu)?;
    let template = common::read_mesh(&a.template, a.format.get())?;
    let parts = match &a.parts {
        Some(dir) => {
            let p = find::parts::PartsModel::read(dir)?;
            p.check_template(&template, &a.template, dir)?;
            Some(p)
        }
        None => None,
    };
    let parts = parts.as_ref();
    let Some(dir) = &a.targets else {
        let (cameras, masks) = (a.cameras.clone().expect("clap"), a.masks.clone().expect("clap"));
        let job = TargetFolder::lone(cameras, masks, a.images.clone(), a.output.clone());
        let line = fit_job(&a, &model, &template, parts, &options, &job, !a.quiet)?;
        note(TOOL, a.quiet, line);
        return Ok(ExitCode::SUCCESS);
    };
    // A folder of targets: names from the listing go through the one name check.
    let Listing { targets, skipped } = find::fit::batch::list_targets(dir, &a.output, a.force)?;
    std::fs::create_dir_all(&a.output).map_err(|e| find::Error::io(e).with_path(&a.output))?;
    let bar = common::progress(targets.len() as u64, "targets", a.quiet);
    let fit_one = |job: &TargetFolder| {
        fit_job(&a, &model, &template, parts, &options, job, false).map_err(|e| format!("{e:#}"))
    };
    let results = find::fit::batch::run_in_order(&targets, a.jobs, fit_one, || bar.inc(1));
    bar.finish_and_clear();
    let mut failed = Vec::new();
    for (job, r) in targets.iter().zip(&results) {
        match r {
            Ok(line) => note(TOOL, a.quiet, line),
            Err(e) => {
                eprintln!("{TOOL}: {}: {e}", job.name);
                failed.push(job.name.as_str());
            }
        }
    }
    let done = results.len() - failed.len();
    if failed.is_empty() {
        note(TOOL, a.quiet, format!("{done} targets fitted, {skipped} already fitted and skipped"));
        return Ok(ExitCode::SUCCESS);
    }
    let (n, all) = (failed.len(), results.len());
    eprintln!("{TOOL}: {n} of {all} targets failed: {}; {done} fitted, {skipped} skipped", failed.join(", "));
    Ok(ExitCode::from(1))
}

/// The image fit's options from its flags; a start from `--registration` is the identity
/// here, its parameters read from the file after the path check.
fn image_options(a: &ImageArgs) -> Result<ImageFitOptions> {
    let given = a.registration.is_some() || a.identity;
    let start = if given { Start::Given(find::register::Params::IDENTITY) } else { Start::Search };
    Ok(ImageFitOptions {
        register_steps: a.register_steps,
        steps: a.steps,
        lr_codes: a.lr,
        lr_registration: a.lr_registration,
        sigma: a.sigma,
        sigma_end: a.sigma_end,
        weight_silhouette: a.weight_silhouette,
        weight_rgb: a.weight_rgb,
        weight_parts: a.weight_parts,
        parts_mask_gradient: !a.parts_mask_detached,
        weight_perceptual: a.weight_perceptual,
        light: find::render::Light { direction: common::light_direction(&a.light)?, ..Default::default() },
        weight_prior: a.weight_prior,
        weight_anisotropy: a.weight_anisotropy,
        fix_registration: a.fix_registration,
        fix_scale: a.fix_scale,
        start,
        starts: a.starts,
        right: a.right,
        coarse: a.coarse,
        coarse_until: a.coarse_until,
        fit_faces: a.fit_faces,
        ..ImageFitOptions::default()
    })
}

/// Fits one target and writes its folder; returns the line to report.
fn fit_job(
    a: &ImageArgs,
    model: &TrainedModel,
    template: &find::Mesh,
    parts: Option<&find::parts::PartsModel>,
    options: &ImageFitOptions,
    job: &TargetFolder,
    show_progress: bool,
) -> Result<String> {
    let target = job.read(parts, options, a.perceptual, a.parts_soft)?;
    let started = std::time::Instant::now();
    let mut bar = common::no_progress();
    let mut start_iou = 0.0;
    let fit = fit_images(
        model,
        MeshFile { mesh: template, path: &a.template },
        &target,
        parts.filter(|_| a.perceptual),
        options,
        &mut |e| match e {
            FitEvent::Searched(_) => {}
            FitEvent::Started(iou, _) => start_iou = iou,
            FitEvent::Step(r, total, done) => {
                if done == 1 {
                    bar.finish_and_clear();
                    bar = common::progress(total as u64, "fitting", !show_progress);
                }
                bar.set_message(format!("IoU {:.3}", r.terms.soft_iou));
                bar.set_position(done as u64);
            }
        },
    )
    .map_err(|e| if e.path().is_none() { e.with_path(&job.masks) } else { e })?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let sources = ImageSources {
        origin: Origin { tool: TOOL, model: &a.model, template: &a.template },
        cameras: &job.cameras,
        images: job.images.as_deref(),
        parts: a.parts.as_deref(),
        parts_soft: a.parts_soft,
        perceptual: a.perceptual,
        registration: a.registration.as_deref(),
        light: &a.light,
    };
    common::write_in_folder(&job.output, || {
        if !job.name.is_empty() {
            // A target's folder is named from a listing: it must not lead out of -o (a link).
            find::io::names::ensure_inside(&a.output, &job.output.join("fit.ply"))?;
        }
        let (dir, sidecars) = (&job.output, a.sidecars);
        Ok(write_image_fit(dir, &fit, &target, options, &sources, start_iou, seconds, sidecars)?)
    })?;
    Ok(format!("{}: {}", job.output.display(), fit.summary(start_iou, seconds)))
}

fn cmd_scan(a: ScanArgs) -> Result<ExitCode> {
    use common::counts::{MAX_SAMPLES, MAX_STEPS};
    common::counts::check(&[
        ("--steps", Some(a.steps), MAX_STEPS),
        ("--samples", Some(a.samples), MAX_SAMPLES),
        ("--register-steps", Some(a.register_steps), MAX_STEPS),
        ("--pca-iterations", Some(a.pca_iterations), MAX_STEPS),
        ("--refine", Some(a.refine), MAX_STEPS),
        ("--fit-faces", Some(a.fit_faces), MAX_SAMPLES),
    ])?;
    common::one_stdin(&[("--template", &a.template), ("--scan", &a.scan)])?;
    let options = scan_options(&a);
    options.check()?;
    common::check_folder(&a.output)?;
    let paths = common::Paths::new()
        .add("--model", &a.model, Role::InputFolder)
        .add("--template", &a.template, Role::Input)
        .add("--scan", &a.scan, Role::Input)
        .opt("--cap-mask", a.cap_mask.as_ref(), Role::Input)
        .opt("--keypoints", a.keypoints.keypoints.as_ref(), Role::Input);
    paths.named(fit_outputs(&a.output, SCAN_FILES, a.sidecars), Role::Output).check()?;
    find::fit::folder::check_free(&a.output, "fit.ply", "a fit", a.force)?;
    let model = find::shape_model::open(&a.model, &candle_core::Device::Cpu)?;
    let (template_format, scan_format) = a.format.template_and_scans(&a.template);
    let mut template = common::read_mesh(&a.template, template_format)?;
    if let Some(path) = &a.cap_mask {
        let mask = find::io::npy::read_face_mask(path, template.face_count())?;
        template.set_face_mask(find::mesh::CAP_ATTRIBUTE, &mask);
    }
    if let Some(said) = a.keypoints.attach_or_beside(&mut template, &a.template)? {
        note(TOOL, a.quiet, said);
    }
    let scan = a.units.read(&a.scan, scan_format, a.quiet)?;
    // The optimiser's scratch folder beside the output (`.OUT.PID-K.tmpdir`): what a run
    // killed by a signal left there is swept first, as every tool's temporaries are.
    let work = find::io::atomic::temp_dir_for(&a.output);
    let started = std::time::Instant::now();
    let mut bar = common::no_progress();
    let quiet = a.quiet;
    let (template, scan) =
        (MeshFile { mesh: &template, path: &a.template }, MeshFile { mesh: &scan, path: &a.scan });
    let fit = model
        .fit_scan(template, scan, &options, &work, &mut |p| common::show_progress(&mut bar, p, quiet))?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    // Everything computed: stage every output and rename them into place together.
    let sources =
        Sources { origin: Origin { tool: TOOL, model: &a.model, template: &a.template }, scan: &a.scan };
    common::write_in_folder(&a.output, || Ok(fit.write(&a.output, &sources, seconds, a.sidecars)?))?;
    note(TOOL, a.quiet, format!("{}: {}, {seconds:.1} s", a.output.display(), fit.summary()));
    Ok(ExitCode::SUCCESS)
}

/// The scan fit's options from its flags.
fn scan_options(a: &ScanArgs) -> ScanFitOptions {
    ScanFitOptions {
        steps: a.steps,
        lr: a.lr,
        samples: a.samples,
        register_steps: a.register_steps,
        register_init: !a.no_register_init,
        side: match (a.right, a.side) {
            (true, _) | (_, FitSideArg::Right) => find::measure::Side::Right,
            (_, FitSideArg::Left) => find::measure::Side::Left,
            (_, FitSideArg::Auto) => find::measure::Side::Auto,
        },
        locate: !a.no_locate,
        partial: !a.whole,
        smooth: a.weight_smooth,
        trim: a.trim,
        weight_prior: a.weight_prior,
        fit_faces: a.fit_faces,
        refine: a.refine,
        seed: a.seed,
        pca_iterations: a.pca_iterations,
        pca_prior: a.pca_prior,
    }
}

/// `find-fit colmap`: a COLMAP model → an image-fit target folder.
fn cmd_colmap(a: ColmapArgs) -> Result<ExitCode> {
    use find::render::colmap::{self, ColmapOptions, Scale};
    let scale = Scale::from_flags(a.scale, a.distance.as_deref())?;
    common::check_folder(&a.output)?;
    common::Paths::new()
        .add("the COLMAP model", &a.model, Role::InputFolder)
        .opt("--masks", a.masks.as_ref(), Role::InputFolder)
        .opt("--images", a.images.as_ref(), Role::InputFolder)
        .add("-o (cams.json)", a.output.join("cams.json"), Role::Output)
        .add("-o (names.txt)", a.output.join("names.txt"), Role::Output)
        .add("-o (masks/)", a.output.join("masks"), Role::OutputFolder)
        .add("-o (rgb/)", a.output.join("rgb"), Role::OutputFolder)
        .check()?;
    find::fit::folder::check_free(&a.output, "cams.json", "a target", a.force)?;
    common::check_parent(&a.output)?;
    let options = ColmapOptions { scale, width: a.width, ..ColmapOptions::default() };
    // Everything read and converted before anything is written.
    let target = colmap::ColmapTarget::read(&a.model, &options, a.masks.as_deref(), a.images.as_deref())?;
    common::write_in_folder(&a.output, || {
        let mut outputs = common::Outputs::new();
        target.stage(&a.output, &mut outputs)?;
        Ok(outputs.commit()?)
    })?;
    let cameras = target.cameras();
    let (masks, photos) = (&target.masks, &target.photos);
    note(
        TOOL,
        a.quiet,
        format!(
            "{}: {} cameras ({}×{}){}{}",
            a.output.display(),
            cameras.len(),
            cameras[0].width,
            cameras[0].height,
            if masks.is_empty() { "" } else { ", masks" },
            if photos.is_empty() { "" } else { ", photos" }
        ),
    );
    Ok(ExitCode::SUCCESS)
}

fn run() -> Result<ExitCode> {
    match common::parse_args::<Cli>().command {
        Command::Images(a) => cmd_images(a),
        Command::Scan(a) => cmd_scan(a),
        Command::Colmap(a) => cmd_colmap(a),
        Command::Score(a) => cmd_score(a),
    }
}

common::tool_main!(Cli);
