//! The flag groups the tools share (`--format`/`--strict`, `--output-format`/`--sidecars`,
//! `--units`/`--foot-length`, `--keypoints`, `--foot`, `--light`) and their library values.

use super::{is_stdio, note, read_mesh, read_scan, usage, Outputs, TOOL_NAME};
use anyhow::Result;
use find::io::{self, MeshFormat};
use find::Mesh;
use std::path::{Path, PathBuf};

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
    /// made, for [`Paths`](super::Paths): the keypoints CSV and the NPY of each mask in `masks` and of the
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
