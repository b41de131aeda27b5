//! Reading meshes from files or stdin, and writing outputs: staged and renamed into place
//! together, or written to stdout at once for `-`.

use super::{is_stdio, strict, usage, TOOL_NAME};
use anyhow::Result;
use find::io::{self, MeshFormat};
use find::Mesh;
use std::io::{BufWriter, Write};
use std::path::Path;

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
