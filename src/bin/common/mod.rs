//! Glue shared by the `find-*` binaries: the `main` wrapper and exit codes, messages on
//! stderr prefixed with the tool's name, reading from files or stdin, atomic writes to
//! files or stdout, and progress bars that hide themselves when nobody is watching.

#![allow(dead_code)]

pub mod counts;
use anyhow::Result;
use find::io::{self, MeshFormat};
use find::Mesh;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Exit status: success.
pub const EXIT_OK: u8 = 0;
/// Exit status: bad input (a file that does not parse, a mesh that fails validation,
/// a target that cannot be reached).
pub const EXIT_BAD_INPUT: u8 = 1;
/// Exit status: usage error (clap's own status for bad flags).
pub const EXIT_USAGE: u8 = 2;

/// Runs `run`, prints any error once on stderr as `tool: message`, and turns it into the
/// exit status. A broken pipe (the reader of our stdout went away) counts as success.
pub fn main_with(tool: &'static str, run: impl FnOnce() -> Result<ExitCode>) -> ExitCode {
    let _ = TOOL_NAME.set(tool);
    // `--strict` belongs to the flattened InputFormat group; clap refuses it in a tool
    // without the group, so seeing it among the options (before any `--`) means it was
    // given. Set here, once, it holds for every read of the run, whichever comes first.
    if std::env::args_os().skip(1).take_while(|a| a != "--").any(|a| a == "--strict") {
        STRICT.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    match check_threads().and_then(|()| run()) {
        Ok(code) => code,
        Err(err) => {
            if is_broken_pipe(&err) {
                return ExitCode::from(EXIT_OK);
            }
            eprintln!("{tool}: {}", one_line(&err));
            // The library's errors say their own status (2 for usage, 1 for bad input).
            ExitCode::from(err.downcast_ref::<find::Error>().map_or(EXIT_BAD_INPUT, find::Error::exit_code))
        }
    }
}

/// A tool's `main` (its `run` through [`main_with`], named by its `TOOL`) and the test
/// that its flag definitions (`$args`, the clap parser) are consistent.
macro_rules! tool_main {
    ($args:ident) => {
        fn main() -> std::process::ExitCode {
            common::main_with(TOOL, run)
        }

        #[cfg(test)]
        mod flag_definitions {
            #[test]
            fn verify_cli() {
                use clap::CommandFactory;
                super::$args::command().debug_assert();
            }
        }
    };
}
pub(crate) use tool_main;

/// The command line parsed as `T`; on a parse error, the error on stderr after the tool's
/// name as every other message (`find-measure: unexpected argument '--cvs' found`), with a
/// suggestion where clap has none but a flag is one edit or one swapped pair of letters away
/// (`--cvs` → `--csv`), and exit 2. `--help` and `--version` print as clap prints them.
pub fn parse_args<T: clap::Parser>() -> T {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    let e = match T::try_parse() {
        Ok(args) => return args,
        Err(e) => e,
    };
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit();
    }
    let tool = TOOL_NAME.get().copied().unwrap_or("find");
    let text = e.render().to_string();
    let mut text = text.strip_prefix("error: ").unwrap_or(&text).to_string();
    let unknown = match e.get(ContextKind::InvalidArg) {
        Some(ContextValue::String(a)) if e.get(ContextKind::SuggestedArg).is_none() => a.strip_prefix("--"),
        _ => None,
    };
    if let Some(near) = unknown.and_then(|a| near_flag(&T::command(), a)) {
        if let Some(at) = text.find("\n\n") {
            text.insert_str(at, &format!("\n\n  tip: a similar argument exists: '--{near}'"));
        }
    }
    eprint!("{tool}: {text}");
    std::process::exit(EXIT_USAGE as i32)
}

/// The long flag of `cmd` or its subcommands one edit or one swapped pair away from `given`.
fn near_flag(cmd: &clap::Command, given: &str) -> Option<String> {
    let mut all = Vec::new();
    let mut stack = vec![cmd];
    while let Some(c) = stack.pop() {
        all.extend(c.get_arguments().filter_map(|a| a.get_long().map(str::to_string)));
        stack.extend(c.get_subcommands());
    }
    all.into_iter().filter(|l| strsim::osa_distance(l, given) == 1).min()
}

/// `--keypoints CSV` and `--keypoints-row MODEL`: FIND's keypoints CSV put on a mesh that
/// lies on the template's vertices (find-measure's input, find-template-resample's input,
/// find-fit scan's template: the fit carries them, and find-measure reads its side from them).
#[derive(clap::Args, Debug, Clone)]
pub struct KeypointsArg {
    /// Keypoints from a FIND keypoints CSV (header `Model,<names>`, one row per model: vertex
    /// indices of the template this mesh is on), e.g. keypoints.csv beside FIND's template.
    #[arg(long, value_name = "KEYPOINTS.csv")]
    pub keypoints: Option<PathBuf>,

    /// The row of --keypoints to use.
    #[arg(long, default_value = "FIND", value_name = "MODEL")]
    pub keypoints_row: String,
}

impl KeypointsArg {
    /// Puts the keypoints on `mesh` (read from `path`), when given.
    pub fn attach(&self, mesh: &mut Mesh, path: &Path) -> Result<()> {
        if let Some(csv) = &self.keypoints {
            find::io::keypoints::attach_csv(mesh, csv, &self.keypoints_row, &path.display().to_string())?;
        }
        Ok(())
    }

    /// As [`KeypointsArg::attach`]; without `--keypoints`, FIND's layout: the keypoints.csv
    /// beside `path` ([`find::io::keypoints::beside`]), its `--keypoints-row` put on `mesh`
    /// when every index names a vertex of it. Returns a note saying which file was taken, or
    /// why one beside was not (the mesh then carries none); a mesh with keypoints of its own
    /// keeps them.
    pub fn attach_or_beside(&self, mesh: &mut Mesh, path: &Path) -> Result<Option<String>> {
        if self.keypoints.is_some() {
            return self.attach(mesh, path).map(|_| None);
        }
        let Some(csv) = find::io::keypoints::beside(path).filter(|_| mesh.keypoints.is_empty()) else {
            return Ok(None);
        };
        let what = path.display().to_string();
        Ok(Some(match find::io::keypoints::attach_csv(mesh, &csv, &self.keypoints_row, &what) {
            Ok(()) => format!(
                "keypoints: row {} of {} beside the template (FIND's layout): the fitted meshes carry them",
                self.keypoints_row,
                csv.display()
            ),
            Err(e) => format!(
                "keypoints: {} beside the template not taken ({e}): the fits carry none",
                csv.display()
            ),
        }))
    }
}

/// Fails with a usage error (flags that parse but do not fit together: exit 2), the
/// library's [`find::ErrorKind::Usage`], so that the tools' own checks and the library's
/// option checks are one kind of error.
pub fn usage<T>(message: impl Into<String>) -> Result<T> {
    Err(find::Error::usage(message).into())
}

/// True for a usage error ([`usage`], or the library's option checks).
#[allow(dead_code)] // the tools' flag tests ask it
pub fn is_usage(err: &anyhow::Error) -> bool {
    err.downcast_ref::<find::Error>().is_some_and(|e| e.kind() == find::ErrorKind::Usage)
}

/// `--light X,Y,Z|camera` (find-render, find-fit): the direction towards the light, or
/// `None` for a light at the camera; anything else is a usage error.
pub fn light_direction(text: &str) -> Result<Option<glam::DVec3>> {
    if text == "camera" {
        return Ok(None);
    }
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .or_else(|_| usage(format!("--light expects X,Y,Z or camera, got '{text}'")))?;
    if v.len() != 3 || glam::DVec3::from_slice(&v).length() == 0.0 || !glam::DVec3::from_slice(&v).is_finite()
    {
        return usage(format!("--light expects a non-zero X,Y,Z, got '{text}'"));
    }
    Ok(Some(glam::DVec3::from_slice(&v)))
}

/// The error and its causes on one line, leaving out causes whose text the line already
/// holds (our library errors quote the I/O error they wrap).
pub fn one_line(err: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line.replace('\n', " ")
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
            || e.downcast_ref::<find::Error>().is_some_and(|e| e.is_broken_pipe())
    })
}

#[allow(unused_imports)] // not every tool reads stdin
pub use find::io::paths::{is_stdio, one_stdin};

#[allow(unused_imports)] // not every tool checks paths
pub use find::io::paths::{CommandPaths as Paths, Role};

/// A mesh format named on the command line (`--format`, `--output-format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatName {
    /// Wavefront OBJ.
    Obj,
    /// Stanford PLY.
    Ply,
    /// STL.
    Stl,
}

impl From<FormatName> for MeshFormat {
    fn from(f: FormatName) -> Self {
        match f {
            FormatName::Obj => MeshFormat::Obj,
            FormatName::Ply => MeshFormat::Ply,
            FormatName::Stl => MeshFormat::Stl,
        }
    }
}

/// The running tool's name, for warnings printed from here.
static TOOL_NAME: std::sync::OnceLock<&'static str> = std::sync::OnceLock::new();

/// `--strict` was given (or `FIND_STRICT=1` is set): attribute problems are errors.
static STRICT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether reads are strict: `--strict`, or `FIND_STRICT` set to anything but `0` (for the
/// tools without the flag, and for whole pipelines).
pub fn strict() -> bool {
    STRICT.load(std::sync::atomic::Ordering::Relaxed)
        || std::env::var_os("FIND_STRICT").is_some_and(|v| v != "0" && !v.is_empty())
}

/// `--format` (the format of the input mesh, the same flag in every tool that reads one)
/// and `--strict`.
#[derive(Debug, Clone, clap::Args)]
pub struct InputFormat {
    /// Format of the input mesh: needed when it is `-` (stdin), else overrides the extension.
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub format: Option<FormatName>,

    /// Fail on a problem in an input's attributes (a missing MTL or texture, texture or normal
    /// indices past the file's, a NaN colour, a 2-corner face line, extra PLY values) instead
    /// of dropping what is wrong with a warning. FIND_STRICT=1 does the same in every tool.
    #[arg(long)]
    pub strict: bool,
}

/// `--output-format`: the format of the output mesh, the same flag in every tool that writes one.
#[derive(Debug, Clone, clap::Args)]
pub struct OutputFormat {
    /// Format of the output mesh: needed when it is `-` (stdout) unless --format says it,
    /// else overrides the extension.
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub output_format: Option<FormatName>,

    /// Also write beside the output mesh what other readers (MeshLab, trimesh) cannot see in
    /// it: each face mask as STEM.NAME.npy (its face indices, int64, FIND's
    /// templ_masked_faces.npy layout) and the keypoints as STEM.keypoints.csv (FIND's
    /// layout, row FIND); --face-mask and --keypoints read them back.
    #[arg(long)]
    pub sidecars: bool,
}

impl InputFormat {
    /// The named format, if any.
    pub fn get(&self) -> Option<MeshFormat> {
        self.format.map(MeshFormat::from)
    }

    /// For a tool that reads a template and scans: the formats to read (the template, the
    /// scans) in. `--format` names the mesh read from stdin: the template when it is `-`,
    /// else the scans (from stdin or files).
    pub fn template_and_scans(&self, template: &Path) -> (Option<MeshFormat>, Option<MeshFormat>) {
        if is_stdio(template) {
            (self.get(), None)
        } else {
            (None, self.get())
        }
    }
}

impl OutputFormat {
    /// The named output format, else `input`'s (a pipeline keeps its format).
    pub fn or(&self, input: &InputFormat) -> Option<MeshFormat> {
        self.output_format.or(input.format).map(MeshFormat::from)
    }

    /// The named output format, if any.
    pub fn get(&self) -> Option<MeshFormat> {
        self.output_format.map(MeshFormat::from)
    }

    /// Stages the sidecars of the mesh going to `path` when `--sidecars` was given (refused
    /// for stdout, which has no folder to put them in).
    pub fn stage_sidecars(&self, outputs: &mut Outputs, path: &Path, mesh: &Mesh) -> Result<()> {
        self.check_sidecars(path)?;
        if self.sidecars {
            find::io::sidecar::stage_sidecars(outputs, path, mesh)?;
        }
        Ok(())
    }

    /// Refuses `--sidecars` for a mesh going to stdout or a device (which have no folder
    /// to put them in): called before the work, so that a usage error costs nothing.
    pub fn check_sidecars(&self, path: &Path) -> Result<()> {
        if self.sidecars && (is_stdio(path) || io::atomic::is_direct(path)) {
            return usage(
                "--sidecars writes files beside the output mesh: give the mesh as a file, not `-` or a device",
            );
        }
        Ok(())
    }

    /// The sidecars `--sidecars` writes beside `mesh` that can be named before the mesh is
    /// made, for [`Paths`]: the keypoints CSV and the NPY of each mask in `masks` and of the
    /// masks the tools make themselves (`cap`, `sole`). None without `--sidecars`.
    pub fn known_sidecars(&self, mesh: &Path, masks: &[&str]) -> Vec<PathBuf> {
        if !self.sidecars || is_stdio(mesh) {
            return Vec::new();
        }
        let mut names: Vec<String> =
            ["cap", "sole"].iter().chain(masks).map(|m| format!("{m}.npy")).collect();
        names.sort();
        names.dedup();
        names.push("keypoints.csv".into());
        names.iter().map(|n| io::sidecar::path_of(mesh, n)).collect()
    }
}

/// The mesh format of `path`, or `format` when given (required for `-`).
pub fn mesh_format(path: &Path, format: Option<MeshFormat>) -> Result<MeshFormat> {
    match format {
        Some(f) => Ok(f),
        None if is_stdio(path) => {
            usage("reading or writing '-' needs its format: --format or --output-format obj|ply|stl")
        }
        None => Ok(MeshFormat::from_path(path)?),
    }
}

/// Reads a mesh from a file or, for `-`, from stdin in the given format. Problems in
/// attributes drop the attribute with a warning on stderr (`tool: warning: file: line: …`),
/// or fail under [`strict`].
pub fn read_mesh(path: &Path, format: Option<MeshFormat>) -> Result<Mesh> {
    let (mesh, warnings) = if is_stdio(path) {
        let fmt = mesh_format(path, format)?;
        io::read_mesh_stream(&mut std::io::stdin().lock(), fmt, Path::new("<stdin>"), strict())?
    } else {
        io::read_mesh_file(path, format, strict())?
    };
    let tool = TOOL_NAME.get().copied().unwrap_or("find");
    for w in warnings {
        eprintln!("{tool}: warning: {}: {w} (--strict makes this an error)", path.display());
    }
    Ok(mesh)
}

/// `--foot`: which foot of a scan that holds both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FootArg {
    Left,
    Right,
}

/// The library's choice for `--foot` (absent: the only foot, two refused).
pub fn foot_choice(f: Option<FootArg>) -> find::foot::FootChoice {
    match f {
        None => find::foot::FootChoice::Only,
        Some(FootArg::Left) => find::foot::FootChoice::Left,
        Some(FootArg::Right) => find::foot::FootChoice::Right,
    }
}

/// `--units`: the length units of an input scan, the same flag in every tool where scans
/// come in (`find::units`).
#[derive(Debug, Clone, clap::Args)]
pub struct UnitsArg {
    /// Units of the input mesh's coordinates: auto (metres, refused with the units it looks
    /// like when it is larger than a foot can be), m (metres, whatever the size), cm or mm
    /// (scaled into metres on reading; outputs are in metres).
    #[arg(long, value_enum, value_name = "UNITS", default_value_t = UnitsName::Auto)]
    pub units: UnitsName,
    /// For a scan in unknown units (phone photogrammetry, structure from motion): scale it
    /// so that its foot measures this many millimetres, heel to the longest toe, as
    /// find-measure measures it (instead of --units; outputs are in metres)
    #[arg(long, value_name = "MM", conflicts_with = "units")]
    pub foot_length: Option<f64>,
}

/// The spellings of `--units`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UnitsName {
    Auto,
    M,
    Cm,
    Mm,
}

impl UnitsArg {
    /// The library's value.
    pub fn get(&self) -> find::units::Units {
        self.units.into()
    }

    /// [`read_scan`] in these units; with `--foot-length`, the mesh as it comes, scaled so
    /// that its foot measures that long ([`find::measure::scale_to_foot_length`]), the
    /// factor said on stderr (unless `quiet`).
    pub fn read(&self, path: &Path, format: Option<MeshFormat>, quiet: bool) -> Result<Mesh> {
        let Some(mm) = self.foot_length else { return read_scan(path, format, self.get()) };
        let mut mesh = read_mesh(path, format)?;
        let shown = if is_stdio(path) { Path::new("<stdin>") } else { path };
        let options = find::measure::MeasureOptions::default();
        let factor = find::measure::scale_to_foot_length(&mut mesh, mm * 1e-3, &options)
            .map_err(|e| e.with_path(shown))?;
        let tool = TOOL_NAME.get().copied().unwrap_or("find");
        note(
            tool,
            quiet,
            format_args!(
                "{}: scaled × {factor:.6} so that the foot measures {mm:.1} mm (--foot-length)",
                shown.display()
            ),
        );
        Ok(mesh)
    }
}

impl From<UnitsName> for find::units::Units {
    fn from(u: UnitsName) -> Self {
        use find::units::Units;
        match u {
            UnitsName::Auto => Units::Auto,
            UnitsName::M => Units::M,
            UnitsName::Cm => Units::Cm,
            UnitsName::Mm => Units::Mm,
        }
    }
}

/// [`read_mesh`], then the mesh brought to metres from `units` (or refused as too large to
/// be a foot in metres, naming the file): the read of every tool where scans come in.
pub fn read_scan(path: &Path, format: Option<MeshFormat>, units: find::units::Units) -> Result<Mesh> {
    let mut mesh = read_mesh(path, format)?;
    let shown = if is_stdio(path) { Path::new("<stdin>") } else { path };
    find::units::to_metres(&mut mesh, units).map_err(|e| e.with_path(shown))?;
    Ok(mesh)
}

/// The outputs of one command: staged under temporary names and renamed into place
/// together by `commit`, so a failure in a later output leaves none of the earlier ones.
pub use find::io::Outputs;

/// Runs `write` (which stages files in `dir` and commits them) with the folder `dir`
/// created first; a folder created here is removed again when the write fails, so a failed
/// run leaves nothing behind for make.
pub fn write_in_folder(dir: &Path, write: impl FnOnce() -> Result<()>) -> Result<()> {
    let created = !dir.exists();
    std::fs::create_dir_all(dir).map_err(|e| find::Error::io(e).with_path(dir))?;
    let written = write();
    if written.is_err() && created {
        let _ = std::fs::remove_dir(dir);
    }
    written
}

/// Fails early (before any work) when an output folder that files are written into is
/// something else: a file, a device (exit 1, naming it).
pub fn check_folder(dir: &Path) -> Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if !m.is_dir() => Err(find::Error::invalid_argument("exists and is not a folder")
            .with_path(dir)
            .with_fix("remove it, or choose another -o (a folder)")
            .into()),
        _ => Ok(()),
    }
}

/// Fails early (before any work) when the folder a file would be written in is missing.
pub fn check_parent(path: &Path) -> Result<()> {
    if is_stdio(path) {
        return Ok(());
    }
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() && !d.is_dir() => Err(anyhow::anyhow!(
            "{}: cannot write: the folder {} does not exist",
            path.display(),
            d.display()
        )),
        _ => Ok(()),
    }
}

/// Standard output whose write errors say it was standard output (a full disk behind a
/// redirection names no file otherwise), buffered.
pub fn stdout() -> BufWriter<StdoutNamed> {
    BufWriter::with_capacity(1 << 20, StdoutNamed(std::io::stdout().lock()))
}

/// See [`stdout`].
pub struct StdoutNamed(std::io::StdoutLock<'static>);

impl StdoutNamed {
    fn named(e: std::io::Error) -> std::io::Error {
        std::io::Error::new(e.kind(), format!("writing to stdout: {e}"))
    }
}

impl Write for StdoutNamed {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf).map_err(Self::named)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush().map_err(Self::named)
    }
}

/// Stages a mesh (OBJ files with a texture get their MTL and PNG beside them) or, for
/// `-`, writes it to stdout at once.
pub fn stage_mesh(outputs: &mut Outputs, path: &Path, format: Option<MeshFormat>, mesh: &Mesh) -> Result<()> {
    let fmt = mesh_format(path, format)?;
    if is_stdio(path) {
        let mut w = stdout();
        io::write_mesh_to(&mut w, fmt, mesh)?;
        w.flush()?;
        return Ok(());
    }
    Ok(io::stage_mesh(outputs, path, fmt, mesh)?)
}

/// Writes a mesh to a file atomically (see [`write_atomic`]) or, for `-`, to stdout.
pub fn write_mesh(path: &Path, format: Option<MeshFormat>, mesh: &Mesh) -> Result<()> {
    let mut o = Outputs::new();
    stage_mesh(&mut o, path, format, mesh)?;
    Ok(o.commit()?)
}

/// Stages `path` through `write` (called on a temporary path), with an anyhow writer.
pub fn stage(outputs: &mut Outputs, path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let mut failure = None;
    let r = outputs.stage(path, |tmp| {
        write(tmp).map_err(|e| {
            failure = Some(e);
            find::Error::invalid_data("the writer failed")
        })
    });
    match (r, failure) {
        (_, Some(e)) => Err(e),
        (r, None) => Ok(r?),
    }
}

/// Stages a text file.
pub fn stage_text(outputs: &mut Outputs, path: &Path, text: &str) -> Result<()> {
    Ok(outputs
        .stage(path, |tmp| std::fs::write(tmp, text).map_err(|e| find::Error::io(e).with_path(path)))?)
}

/// Writes `path` by calling `write` on a temporary file in the same folder and renaming
/// it into place only when `write` succeeds, so a failure never leaves a half-written
/// target behind (for make).
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let mut o = Outputs::new();
    stage(&mut o, path, write)?;
    Ok(o.commit()?)
}

/// Stages an NPY array or, for `-`, writes it to stdout at once.
pub fn stage_npy(outputs: &mut Outputs, path: &Path, array: &io::NpyArray) -> Result<()> {
    if is_stdio(path) {
        let mut w = stdout();
        io::npy::write_npy_to(&mut w, array)?;
        w.flush()?;
        return Ok(());
    }
    stage(outputs, path, |tmp| Ok(io::npy::write_npy(tmp, array)?))
}

/// Writes an NPY array to a file atomically or, for `-`, to stdout.
pub fn write_npy(path: &Path, array: &io::NpyArray) -> Result<()> {
    let mut o = Outputs::new();
    stage_npy(&mut o, path, array)?;
    Ok(o.commit()?)
}

/// Where progress goes, unless `--quiet`: a bar on a terminal; plain lines every
/// [`log_every`] when stderr is a file or a pipe (a log, `make` output) or `TERM` is
/// `dumb`.
fn progress_target(quiet: bool) -> Option<bool> {
    if quiet {
        return None;
    }
    let terminal = std::io::stderr().is_terminal()
        && std::env::var("TERM").map_or(true, |t| t != "dumb")
        && std::env::var_os("NO_COLOR").is_none();
    Some(terminal)
}

/// How often progress is printed as a line when stderr is not a terminal: every 10 s, or
/// every `FIND_PROGRESS_EVERY` seconds when that is set to a positive number (at most a
/// day: `1e20` had panicked converting to a duration).
pub fn log_every() -> std::time::Duration {
    std::env::var("FIND_PROGRESS_EVERY")
        .ok()
        .and_then(|s| s.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .map_or(std::time::Duration::from_secs(10), |s| std::time::Duration::from_secs_f64(s.min(86_400.0)))
}

/// The most worker threads `RAYON_NUM_THREADS` may ask for: far more than any machine's
/// cores (100,000 had the tools spawn threads for minutes before any work).
pub const MAX_THREADS: usize = 1024;

/// Refuses (exit 2) a `RAYON_NUM_THREADS` over [`MAX_THREADS`]; other values are rayon's
/// to read (0 or unset: one thread a core).
fn check_threads() -> Result<()> {
    if let Some(n) = std::env::var("RAYON_NUM_THREADS").ok().and_then(|s| s.trim().parse::<u64>().ok()) {
        if n > MAX_THREADS as u64 {
            return usage(format!(
                "RAYON_NUM_THREADS={n}: at most {MAX_THREADS} worker threads (unset it for one a core)"
            ));
        }
    }
    Ok(())
}

/// A draw target for stderr that is not a terminal: the latest state of the bar as one
/// plain line, `tool: message 120/400 (30%), 12s elapsed, about 28s left`, at most every
/// [`log_every`] and the first after [`log_every`], so short work prints nothing and long
/// work (training, batch fits) shows in a log that it is alive and how far it is.
#[derive(Debug)]
struct LogLines {
    /// When the last line was printed (or the work started), and the line being drawn.
    state: std::sync::Mutex<(std::time::Instant, String)>,
    /// [`log_every`].
    every: std::time::Duration,
}

impl indicatif::TermLike for LogLines {
    fn width(&self) -> u16 {
        160
    }
    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.write_str(s)
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        self.state.lock().expect("progress state").1.push_str(s);
        Ok(())
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        let mut st = self.state.lock().expect("progress state");
        let line = st.1.trim().to_string();
        st.1.clear();
        if !line.is_empty() && st.0.elapsed() >= self.every {
            let tool = TOOL_NAME.get().copied().unwrap_or("find");
            eprintln!("{tool}: {line}");
            st.0 = std::time::Instant::now();
        }
        Ok(())
    }
}

fn log_target() -> ProgressDrawTarget {
    let lines = LogLines {
        state: std::sync::Mutex::new((std::time::Instant::now(), String::new())),
        every: log_every(),
    };
    // Drawn at most 4 times a second; LogLines prints at most every `every`.
    ProgressDrawTarget::term_like_with_hz(Box::new(lines), 4)
}

/// Progress of `len` steps on stderr: a bar with the elapsed time and an ETA on a terminal,
/// a plain line every [`log_every`] otherwise (see `LogLines`), nothing with `--quiet`; call
/// sites never branch.
pub fn progress(len: u64, message: &str, quiet: bool) -> ProgressBar {
    let bar = match progress_target(quiet) {
        None => return ProgressBar::hidden(),
        Some(true) => {
            let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template("{prefix} {msg} [{bar:30}] {pos}/{len} {elapsed} (ETA {eta})")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            bar
        }
        Some(false) => {
            let bar = ProgressBar::with_draw_target(Some(len), log_target());
            bar.set_style(
                ProgressStyle::with_template(
                    "{msg} {pos}/{len} ({percent}%), {elapsed} elapsed, about {eta} left",
                )
                .expect("valid template"),
            );
            bar
        }
    };
    bar.set_message(message.to_string());
    bar
}

/// Progress of work without steps (one long call): a spinner with the elapsed time on a
/// terminal, a plain line every [`log_every`] otherwise, nothing with `--quiet`.
pub fn spinner(message: &str, quiet: bool) -> ProgressBar {
    let bar = match progress_target(quiet) {
        None => return ProgressBar::hidden(),
        Some(true) => {
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            bar.set_style(ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("valid template"));
            bar
        }
        Some(false) => {
            let bar = ProgressBar::with_draw_target(None, log_target());
            bar.set_style(ProgressStyle::with_template("{msg}, {elapsed} elapsed").expect("valid template"));
            bar
        }
    };
    bar.set_message(message.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

/// A progress bar that shows nothing: the placeholder before the work's size is known.
pub fn no_progress() -> ProgressBar {
    ProgressBar::hidden()
}

/// Shows a library fit's [`find::shape_model::Progress`] on `bar`: a phase starts a fresh
/// spinner or counted bar, a step moves it.
pub fn show_progress(bar: &mut ProgressBar, p: find::shape_model::Progress, quiet: bool) {
    use find::shape_model::Progress;
    match p {
        Progress::Phase(what) => {
            bar.finish_and_clear();
            *bar = spinner(what, quiet);
        }
        Progress::Counted(what, done, all) => {
            bar.finish_and_clear();
            *bar = progress(all as u64, what, quiet);
            bar.set_position(done as u64);
        }
        Progress::At(done, message) => {
            if let Some(m) = message {
                bar.set_message(m);
            }
            bar.set_position(done as u64);
        }
    }
}

/// Prints a message for people on stderr, prefixed with the tool's name, unless quiet.
pub fn note(tool: &str, quiet: bool, message: impl std::fmt::Display) {
    if !quiet {
        eprintln!("{tool}: {message}");
    }
}
