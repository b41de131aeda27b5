//! `find-render`: renders a mesh from cameras: RGB, silhouettes (hard or soft), depth,
//! normals, face ids or per-vertex attribute maps, as PNG or NPY, with an optional contact
//! sheet of all views.
//!
//! Faces of a mask (the `cap` on the slice plane by default) are not drawn and do not
//! occlude. Every camera is checked and every image rendered before anything is written,
//! so a bad camera leaves no outputs behind.

mod common;

use anyhow::Result;
use clap::{Parser, ValueEnum};
use common::{note, usage};
use find::io::{npy, NpyArray};
use find::render::camera::{self, Camera, FIND_DISTANCE};
use find::render::{png, Image, ViewOptions};
use glam::DVec3;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const TOOL: &str = "find-render";

/// What to render.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Shaded colour: the texture through UVs, else vertex colours, else grey (Lambertian).
    Rgb,
    /// Hard binary silhouette.
    Silhouette,
    /// Soft (differentiable) silhouette, SoftRas/PyTorch3D with --sigma.
    Soft,
    /// View depth in metres (16-bit PNG scaled by --depth-scale; 0 is background).
    Depth,
    /// World-space unit normals (PNG maps [-1, 1] to [0, 255]).
    Normals,
    /// The visible face index per pixel, -1 for background (NPY only).
    Faces,
    /// A per-vertex attribute (--attr NAME) as an H×W×C map (NPY only).
    Attr,
    /// A per-vertex attribute through the soft (softmax) blend, --sigma and --gamma (NPY only).
    SoftAttr,
}

impl From<Mode> for find::render::Mode {
    fn from(m: Mode) -> Self {
        use find::render::Mode as M;
        match m {
            Mode::Rgb => M::Rgb,
            Mode::Silhouette => M::Silhouette,
            Mode::Soft => M::Soft,
            Mode::Depth => M::Depth,
            Mode::Normals => M::Normals,
            Mode::Faces => M::Faces,
            Mode::Attr => M::Attr,
            Mode::SoftAttr => M::SoftAttr,
        }
    }
}

/// What happens to the faces of --mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum MaskMode {
    /// Not drawn and not occluding: what lies behind them shows.
    Hide,
    /// FIND's copy_over_masking: drawn, then every pixel they are in front of is background.
    Blank,
}

/// How `--views N` places cameras.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ViewSet {
    /// FIND's evaluation arc: elevation -90°..90° in the y-z plane, up = +X.
    Arc,
    /// FIND's training views: seeded random elevation and azimuth in (-90°, 90°), up = +X.
    Random,
}

/// Render a mesh (OBJ or PLY) from cameras to PNG or NPY images.
///
/// Examples:
///   find-render foot.ply --views 50 --mode silhouette -o sil/ --contact-sheet sheet.png
///   find-render foot.obj --cameras cams.json --mode rgb -o view.png
///   find-render foot.ply --views 5 --view-set random --seed 1 --write-cameras cams.json -o rgb/
///   find-render foot.ply --cameras cams.json --mode depth -o depth.png
///   find-render foot.ply --cameras cams.json --mode attr --attr parts -o parts.npy
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    /// Input mesh (.obj, .ply or .stl); `-` reads stdin (needs --format).
    input: PathBuf,

    /// Output: a .png or .npy file for one camera; for several, `NAME.png` gives numbered
    /// files NAME-000.png, … and a path without extension a folder of 000.png, … (--image-format).
    #[arg(short, long)]
    output: PathBuf,

    /// Camera file: a JSON camera object or a list of them.
    #[arg(short, long, value_name = "CAMS.json")]
    cameras: Option<PathBuf>,

    /// Generate N cameras around the mesh's bounding-box centre instead of --cameras; at most
    /// what the memory available holds (every image is held until the outputs are written,
    /// about 16 bytes a pixel).
    #[arg(long, value_name = "N")]
    views: Option<usize>,

    /// How --views places its cameras.
    #[arg(long, value_enum, default_value_t = ViewSet::Arc)]
    view_set: ViewSet,

    /// Camera distance of --views, metres (FIND: 0.3).
    #[arg(long, default_value_t = FIND_DISTANCE)]
    distance: f64,

    /// Image width and height of --views, pixels (FIND: 256).
    #[arg(long, default_value_t = 256)]
    size: u32,

    /// Seed of --view-set random.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    /// Write the cameras used (e.g. those --views made) to a camera file.
    #[arg(long, value_name = "CAMS.json")]
    write_cameras: Option<PathBuf>,

    /// What to render.
    #[arg(short, long, value_enum, default_value_t = Mode::Rgb)]
    mode: Mode,

    /// The per-vertex attribute of --mode attr.
    #[arg(long, value_name = "NAME")]
    attr: Option<String>,

    /// The face mask whose faces are not drawn (when the mesh has it).
    #[arg(long, default_value = "cap", value_name = "NAME")]
    mask: String,

    /// Hide the --mask faces (not drawn, not occluding) or blank the pixels they cover (FIND).
    #[arg(long, value_enum, default_value_t = MaskMode::Hide)]
    mask_mode: MaskMode,

    /// Draw every face, ignoring --mask.
    #[arg(long)]
    no_mask: bool,

    /// Read the --mask faces from an NPY list of face indices (e.g. FIND's templ_masked_faces.npy).
    #[arg(long, value_name = "FACES.npy")]
    mask_faces: Option<PathBuf>,

    /// σ of --mode soft (NDC units squared; FIND: 1e-4).
    #[arg(long, default_value_t = find::render::view::DEFAULT_SIGMA)]
    sigma: f64,

    /// Depth temperature γ of --mode soft-attr (FIND: 1e-4, with z̃ normalised over 1..100 m).
    #[arg(long, default_value_t = find::render::view::DEFAULT_GAMMA)]
    gamma: f64,

    /// PNG units per metre of --mode depth (16-bit; the default 10000 is 0.1 mm steps up to 6.5 m).
    #[arg(long, default_value_t = 10000.0)]
    depth_scale: f64,

    /// Direction towards the light for --mode rgb as X,Y,Z (world), or `camera`.
    #[arg(long, default_value = "0,0,1", value_name = "X,Y,Z|camera")]
    light: String,

    /// Image format inside an output folder.
    #[arg(long, value_enum, default_value_t = ImageFormat::Png)]
    image_format: ImageFormat,

    #[command(flatten)]
    format: common::InputFormat,

    #[command(flatten)]
    units: common::UnitsArg,

    /// Also write all views side by side in one PNG.
    #[arg(long, value_name = "SHEET.png")]
    contact_sheet: Option<PathBuf>,

    /// No messages on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

/// Output image formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ImageFormat {
    /// PNG (8-bit; 16-bit for depth).
    Png,
    /// NPY float32 H×W×C (int32 for face ids).
    Npy,
}

/// Where the cameras come from.
#[derive(Debug, Clone, PartialEq)]
enum Cameras {
    File(PathBuf),
    Views { n: usize, set: ViewSet },
}

/// Where the images go.
#[derive(Debug, Clone, PartialEq)]
enum Target {
    /// One file per view, numbered when there are several (`stem-000.ext`).
    Files { path: PathBuf, format: ImageFormat },
    /// A folder of `000.ext`, ….
    Folder { dir: PathBuf, format: ImageFormat },
}

/// What to do, after the cross-flag checks.
#[derive(Debug)]
struct Config {
    args: Args,
    cameras: Cameras,
    target: Target,
    light: Option<DVec3>,
}

fn format_of(path: &Path) -> Option<ImageFormat> {
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("png") => Some(ImageFormat::Png),
        Some("npy") => Some(ImageFormat::Npy),
        _ => None,
    }
}

impl Config {
    fn new(args: Args) -> Result<Config> {
        let cameras = match (&args.cameras, args.views) {
            (Some(_), Some(_)) => return usage("give --cameras or --views, not both"),
            (None, None) => return usage("say where to look from: --cameras CAMS.json or --views N"),
            (None, Some(0)) => return usage("--views must be at least 1"),
            (Some(p), None) => Cameras::File(p.clone()),
            (None, Some(n)) => Cameras::Views { n, set: args.view_set },
        };
        if !(args.distance > 0.0 && args.distance.is_finite()) {
            return usage(format!("--distance {} must be a positive number of metres", args.distance));
        }
        let light = common::light_direction(&args.light)?;
        view_options(&args, light).check()?;
        if !(args.depth_scale > 0.0 && args.depth_scale.is_finite()) {
            return usage("--depth-scale must be positive");
        }
        if common::is_stdio(&args.output) {
            return usage("-o - is not supported: images go to files");
        }
        let target = match format_of(&args.output) {
            Some(format) => Target::Files { path: args.output.clone(), format },
            None if args.output.extension().is_some() => {
                return usage(format!(
                    "{}: unknown image format; use .png or .npy, or a folder name without extension",
                    args.output.display()
                ))
            }
            None => Target::Folder { dir: args.output.clone(), format: args.image_format },
        };
        let format = match &target {
            Target::Files { format, .. } | Target::Folder { format, .. } => *format,
        };
        if format == ImageFormat::Png && matches!(args.mode, Mode::Faces | Mode::Attr | Mode::SoftAttr) {
            return usage(
                "--mode faces, attr and soft-attr write NPY only: give an .npy output or --image-format npy",
            );
        }
        if let Some(s) = &args.contact_sheet {
            if format_of(s) != Some(ImageFormat::Png) {
                return usage("--contact-sheet must be a .png file");
            }
        }
        Ok(Config { args, cameras, target, light })
    }

    /// The output path of view `k` of `n`.
    fn path_of(&self, k: usize, n: usize) -> PathBuf {
        match &self.target {
            Target::Files { path, .. } if n == 1 => path.clone(),
            Target::Files { path, .. } => {
                let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                let ext = path.extension().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                path.with_file_name(format!("{stem}-{k:03}.{ext}"))
            }
            Target::Folder { dir, format } => {
                dir.join(format!("{k:03}.{}", if *format == ImageFormat::Png { "png" } else { "npy" }))
            }
        }
    }

    fn format(&self) -> ImageFormat {
        match &self.target {
            Target::Files { format, .. } | Target::Folder { format, .. } => *format,
        }
    }
}

/// The library's view options from the flags.
fn view_options(a: &Args, light: Option<DVec3>) -> ViewOptions<'_> {
    ViewOptions {
        mode: a.mode.into(),
        mask_mode: match a.mask_mode {
            MaskMode::Hide => find::render::MaskMode::Hide,
            MaskMode::Blank => find::render::MaskMode::Blank,
        },
        sigma: a.sigma,
        gamma: a.gamma,
        light,
        attribute: a.attr.as_deref(),
    }
}

/// Writes one rendered view: NPY as it is, PNG 16-bit for depth, 8-bit grey for the
/// silhouettes, the RGB preview otherwise.
fn stage_image(
    outputs: &mut common::Outputs,
    image: &Image,
    path: &Path,
    format: ImageFormat,
    config: &Config,
) -> Result<()> {
    let (w, h, c) = (image.width, image.height, image.channels);
    let mode = config.args.mode;
    if format == ImageFormat::Npy {
        let array = match &image.faces {
            Some(f) => NpyArray::from_i32(f.clone(), &[h, w, 1])?,
            None => NpyArray::from_f32(image.values.clone(), &[h, w, c])?,
        };
        return common::stage_npy(outputs, path, &array);
    }
    let encoded = image.png(mode.into(), config.args.depth_scale);
    common::stage(outputs, path, |tmp| Ok(png::write_encoded(tmp, &encoded)?))
}

/// Views whose file names are listed for the path check (more are checked as they are
/// staged: `find::io::Outputs` refuses a file written twice).
const LISTED_VIEWS: usize = 10_000;

/// No output over an input or over another output, before any work.
fn check_paths(config: &Config) -> Result<()> {
    use common::Role;
    let a = &config.args;
    let mut paths = common::Paths::new()
        .add("the input", &a.input, Role::Input)
        .opt("--cameras", a.cameras.as_ref(), Role::Input)
        .opt("--mask-faces", a.mask_faces.as_ref(), Role::Input)
        .opt("--write-cameras", a.write_cameras.as_ref(), Role::Output)
        .opt("--contact-sheet", a.contact_sheet.as_ref(), Role::Output);
    paths = match (&config.target, &config.cameras) {
        (Target::Folder { dir, .. }, _) => paths.add("-o", dir, Role::OutputFolder),
        (Target::Files { .. }, Cameras::Views { n, .. }) if *n <= LISTED_VIEWS => {
            paths.all("-o", (0..*n).map(|k| config.path_of(k, *n)), Role::Output)
        }
        (Target::Files { path, .. }, _) => paths.add("-o", path, Role::Output),
    };
    Ok(paths.check()?)
}

fn run() -> Result<ExitCode> {
    let config = Config::new(common::parse_args::<Args>())?;
    check_paths(&config)?;
    let a = &config.args;
    let mut mesh = a.units.read(&a.input, a.format.get(), a.quiet)?;
    mesh.validate().map_err(|e| e.with_path(&a.input))?;
    if let Some(p) = &a.mask_faces {
        let mask = npy::read_face_mask(p, mesh.face_count())?;
        mesh.set_face_mask(&a.mask, &mask);
    }
    let skip = if a.no_mask { None } else { mesh.face_mask(&a.mask) };
    let drawn =
        find::render::drawn_points(&mesh, skip.as_deref(), &a.mask).map_err(|e| e.with_path(&a.input))?;
    let (cams, source): (Vec<Camera>, Option<PathBuf>) = match &config.cameras {
        Cameras::File(p) => (camera::read_cameras(p)?, Some(p.clone())),
        Cameras::Views { n, set } => {
            let pixels = a.size as f64 * a.size as f64;
            common::counts::check_memory(
                "--views",
                *n,
                *n as f64,
                16.0 * pixels,
                &format!("{0}×{0} pixels a view", a.size),
            )?;
            let (lo, hi) = mesh.bounds().expect("a mesh with faces has vertices");
            let at = ((lo + hi) / 2.0).as_dvec3();
            let cams = match set {
                ViewSet::Arc => camera::arc_views(*n, a.size, a.distance, at),
                ViewSet::Random => camera::random_views(*n, a.size, a.distance, at, a.seed),
            };
            (cams, None)
        }
    };
    // Every image is held until the outputs are written together: about 16 bytes a pixel
    // (measured: 0.9 MB a 256×256 view).
    if source.is_some() {
        let per =
            cams.iter().map(|c| c.width as f64 * c.height as f64).sum::<f64>() / cams.len().max(1) as f64;
        common::counts::check_memory(
            "--cameras",
            cams.len(),
            cams.len() as f64,
            16.0 * per,
            &format!("{per:.0} pixels a camera"),
        )?;
    }
    // A camera that sees nothing is the camera file's fault, or with --views the mesh's.
    for (k, c) in cams.iter().enumerate() {
        c.check_sees(&drawn).map_err(|e| match &source {
            Some(file) => e.at(format!("camera {k}")).with_path(file),
            None => e.at(format!("--views camera {k}")).with_path(&a.input),
        })?;
    }
    let view_options = view_options(a, config.light);
    let started = std::time::Instant::now();
    let bar = common::progress(cams.len() as u64, "rendering", a.quiet);
    let mut rendered = Vec::with_capacity(cams.len());
    for (k, c) in cams.iter().enumerate() {
        let r = find::render::render_view(&mesh, skip.as_deref(), c, &view_options)
            .map_err(|e| e.at(format!("camera {k}")).with_path(&a.input))?;
        rendered.push(r);
        bar.inc(1);
    }
    bar.finish_and_clear();
    // Everything rendered: now write. Every output is staged first and renamed into place
    // together at the end; a folder of views is swapped in whole (the old views or the new
    // ones, never some of each).
    let written = (|| -> Result<()> {
        let mut outputs = common::Outputs::new();
        if let Target::Folder { dir, .. } = &config.target {
            outputs.whole_folder(dir)?;
        }
        for (k, r) in rendered.iter().enumerate() {
            stage_image(&mut outputs, r, &config.path_of(k, rendered.len()), config.format(), &config)?;
        }
        if let Some(sheet) = &a.contact_sheet {
            let views: Vec<_> = rendered.iter().map(|r| r.preview(a.mode.into())).collect();
            let centre = mesh.bounds().map(|(lo, hi)| ((lo + hi) * 0.5).as_dvec3()).unwrap_or_default();
            let labels: Vec<String> =
                cams.iter().enumerate().map(|(k, c)| view_label(k, c, centre)).collect();
            let (w, h, px) = png::labelled_sheet(&views, &labels);
            common::stage(&mut outputs, sheet, |tmp| Ok(png::write_png8(tmp, w, h, 3, &px)?))?;
        }
        if let Some(p) = &a.write_cameras {
            common::stage(&mut outputs, p, |tmp| Ok(camera::write_cameras(tmp, &cams)?))?;
        }
        Ok(outputs.commit()?)
    })();
    written?;
    note(
        TOOL,
        a.quiet,
        format!(
            "{} views of {} faces in {:.3} s",
            cams.len(),
            mesh.face_count(),
            started.elapsed().as_secs_f64()
        ),
    );
    Ok(ExitCode::SUCCESS)
}

/// A contact-sheet label: the view's number and where its camera looks from about `centre`.
fn view_label(k: usize, cam: &camera::Camera, centre: glam::DVec3) -> String {
    let (azimuth, elevation) = cam.azimuth_elevation(centre);
    format!("{k}: az {azimuth:.0} el {elevation:.0}")
}

common::tool_main!(Args);

#[cfg(test)]
mod tests {
    use super::*;

    fn config(argv: &[&str]) -> Result<Config> {
        let mut full = vec![TOOL, "in.ply"];
        full.extend_from_slice(argv);
        Config::new(Args::try_parse_from(full)?)
    }

    #[test]
    fn outputs_are_files_or_folders() {
        let c = config(&["--views", "3", "-o", "sil.png"]).unwrap();
        assert_eq!(c.path_of(1, 3), PathBuf::from("sil-001.png"));
        assert_eq!(c.path_of(0, 1), PathBuf::from("sil.png"));
        let c = config(&["--views", "3", "-o", "out", "--image-format", "npy"]).unwrap();
        assert_eq!(c.path_of(2, 3), PathBuf::from("out/002.npy"));
        assert_eq!(c.cameras, Cameras::Views { n: 3, set: ViewSet::Arc });
        assert_eq!(config(&["--cameras", "c.json", "-o", "a.png", "--light", "camera"]).unwrap().light, None);
    }

    #[test]
    fn conflicting_flags_are_usage_errors() {
        for argv in [
            &["-o", "a.png"][..],
            &["--views", "2", "--cameras", "c.json", "-o", "a.png"],
            &["--views", "0", "-o", "a.png"],
            &["--views", "1", "-o", "a.jpg"],
            &["--views", "1", "-o", "a.png", "--mode", "faces"],
            &["--views", "1", "-o", "a.npy", "--mode", "attr"],
            &["--views", "1", "-o", "a.npy", "--attr", "x"],
            &["--views", "1", "-o", "a.png", "--light", "1,2"],
            &["--views", "1", "-o", "a.png", "--contact-sheet", "s.jpg"],
            &["--views", "1", "-o", "a.png", "--distance", "0"],
        ] {
            let e = config(argv).unwrap_err();
            assert!(common::is_usage(&e), "{argv:?}: {e}");
        }
    }
}
