//! A fit's output folder: the one place that names a fit's files, says what its report
//! holds, and writes them (`find-fit scan` with a FIND or a PCA model, `find-fit images`).
//! Every file is staged in one [`Outputs`] and renamed into place together, the fitted
//! mesh `fit.ply` last, so a make rule on `fit.ply` never sees a folder half written.
//!
//! | file | written by | what |
//! |---|---|---|
//! | `fit.ply` | every fit | the model's mesh at the fitted codes, in the target's frame |
//! | `fit-canonical.ply` | scan | the fit in the scan's canonical frame, after the detail stage |
//! | `model-canonical.ply` | scan | the model's own foot in that frame (no detail stage) |
//! | `frame.npy` | scan | 4×4, scan → canonical frame |
//! | `shape.npy`, `pose.npy`, `texture.npy` | FIND | the codes (PCA: `shape.npy`, its coefficients) |
//! | `registration.npy` | every fit | the 9 registration parameters (`tx ty tz rx ry rz sx sy sz`) |
//! | `report.json` | every fit | inputs, options, distances or IoUs, the registration explained |
//! | `log.csv` | every fit | one row per step (per alternation for PCA) |
//! | `curves.png` | FIND fits (scan, images) | `log.csv` drawn: each term per step, log scale |
//! | `overlay.png`, `parts.png` | images | the fit over the masks; the parts over the views |
//!
//! With `sidecars`, each mesh gets its template's face masks and keypoints beside it
//! ([`crate::io::sidecar`]).

use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use crate::error::Result;
use crate::io::{NpyArray, NpyData, Outputs};
use crate::mesh::Mesh;
use crate::model::CodeSet;
use crate::register::Params;

use super::images::{Coarse, Start};
use super::{ImageFit, ImageFitOptions, ImageTarget, ScanFit, ScanFitOptions};

/// The files a fit of images writes into its folder.
pub const IMAGE_FILES: &[&str] = &[
    "fit.ply",
    "shape.npy",
    "pose.npy",
    "texture.npy",
    "registration.npy",
    "overlay.png",
    "parts.png",
    "report.json",
    "log.csv",
    "curves.png",
];

/// The files a fit of a scan writes into its folder (a PCA fit: some of them).
pub const SCAN_FILES: &[&str] = &[
    "fit.ply",
    "fit-canonical.ply",
    "model-canonical.ply",
    "frame.npy",
    "shape.npy",
    "pose.npy",
    "texture.npy",
    "registration.npy",
    "report.json",
    "log.csv",
    "curves.png",
];

/// The files a fit writes into `dir` (`files`: [`IMAGE_FILES`] or [`SCAN_FILES`]) and,
/// with `sidecars`, the sidecars beside its `fit.ply`, each named as a message names it
/// (`-o (fit.ply)`, `--sidecars`): the outputs a command checks against its inputs first.
pub fn outputs(dir: &Path, files: &[&str], sidecars: bool) -> Vec<(String, PathBuf)> {
    let mut named: Vec<(String, PathBuf)> =
        files.iter().map(|f| (format!("-o ({f})"), dir.join(f))).collect();
    if sidecars {
        let fit = dir.join("fit.ply");
        for f in ["cap.npy", "sole.npy", "keypoints.csv"] {
            named.push(("--sidecars".into(), crate::io::sidecar::path_of(&fit, f)));
        }
    }
    named
}

/// Refuses to write into `dir` when it holds `marker` already (`fit.ply`: a fit;
/// `cams.json`: a target), unless `force`: `what` names what it holds, for the message.
pub fn check_free(dir: &Path, marker: &str, what: &str, force: bool) -> Result<()> {
    if force || !dir.join(marker).exists() {
        return Ok(());
    }
    Err(crate::Error::invalid_argument(format!("the folder holds {what} already"))
        .with_path(dir)
        .with_fix("choose another -o or add --force"))
}

/// What every fit was made with, as its report names it.
#[derive(Debug, Clone, Copy)]
pub struct Origin<'a> {
    /// The tool that ran the fit (`find-fit`).
    pub tool: &'a str,
    /// The model folder.
    pub model: &'a Path,
    /// The template.
    pub template: &'a Path,
}

impl Origin<'_> {
    /// A report: the fit's own fields `rest` (an object) with the tool and its version,
    /// the model and the template.
    fn report(&self, mut rest: Value) -> Value {
        let o = rest.as_object_mut().expect("a report is an object");
        o.insert("tool".into(), json!(self.tool));
        o.insert("version".into(), json!(env!("CARGO_PKG_VERSION")));
        o.insert("model".into(), json!(self.model.display().to_string()));
        o.insert("template".into(), json!(self.template.display().to_string()));
        rest
    }
}

/// What a scan fit was made from, as its report names it.
#[derive(Debug, Clone, Copy)]
pub struct Sources<'a> {
    /// The tool, the model and the template.
    pub origin: Origin<'a>,
    /// The scan fitted.
    pub scan: &'a Path,
}

/// A fit's output folder being written (see the module docs).
pub struct FitFolder {
    dir: PathBuf,
    sidecars: bool,
    outputs: Outputs,
}

impl FitFolder {
    /// Starts writing the folder `dir` (which must exist); `sidecars`: each mesh with its
    /// template's face masks and keypoints beside it.
    pub fn new(dir: &Path, sidecars: bool) -> FitFolder {
        FitFolder { dir: dir.to_path_buf(), sidecars, outputs: Outputs::new() }
    }

    /// Where file `name` of the folder goes.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Stages a mesh as PLY (with its sidecars when asked).
    pub fn mesh(&mut self, name: &str, mesh: &Mesh) -> Result<()> {
        let path = self.path(name);
        if self.sidecars {
            crate::io::sidecar::stage_sidecars(&mut self.outputs, &path, mesh)?;
        }
        crate::io::stage_mesh(&mut self.outputs, &path, crate::io::MeshFormat::Ply, mesh)
    }

    /// Stages a float32 vector as a 1-D NPY.
    pub fn vector(&mut self, name: &str, values: &[f32]) -> Result<()> {
        self.npy(name, &NpyArray::from_f32(values.to_vec(), &[values.len()])?)
    }

    /// Stages an NPY array.
    pub fn npy(&mut self, name: &str, array: &NpyArray) -> Result<()> {
        let path = self.path(name);
        self.outputs.stage(&path, |tmp| crate::io::npy::write_npy(tmp, array))
    }

    /// Stages the codes: `shape.npy`, `pose.npy`, `texture.npy`.
    pub fn codes(&mut self, codes: &CodeSet) -> Result<()> {
        self.vector("shape.npy", &codes.shape)?;
        self.vector("pose.npy", &codes.pose)?;
        self.vector("texture.npy", &codes.texture)
    }

    /// Stages `registration.npy`.
    pub fn registration(&mut self, params: &Params) -> Result<()> {
        self.vector("registration.npy", &params.to_f32_array())
    }

    /// Stages a text file.
    pub fn text(&mut self, name: &str, text: &str) -> Result<()> {
        let path = self.path(name);
        self.outputs
            .stage(&path, |tmp| std::fs::write(tmp, text).map_err(|e| crate::Error::io(e).with_path(&path)))
    }

    /// Stages `report.json` (pretty, one trailing newline).
    pub fn report(&mut self, report: &Value) -> Result<()> {
        let text = serde_json::to_string_pretty(report).expect("a JSON value serialises") + "\n";
        self.text("report.json", &text)
    }

    /// Stages an 8-bit RGB PNG.
    pub fn png(&mut self, name: &str, (width, height, pixels): (usize, usize, Vec<u8>)) -> Result<()> {
        let path = self.path(name);
        self.outputs.stage(&path, |tmp| crate::render::png::write_png8(tmp, width, height, 3, &pixels))
    }

    /// Stages the fitted mesh `fit.ply` last and renames every file into place.
    pub fn finish(mut self, fit: &Mesh) -> Result<()> {
        self.mesh("fit.ply", fit)?;
        self.outputs.commit()
    }
}

/// The `registration` entry of a report: the parameters, their order and convention, and
/// `frame`, what they map from and to.
pub fn registration_report(params: &Params, frame: &str) -> Value {
    json!({
        "order": ["tx", "ty", "tz", "rx", "ry", "rz", "sx", "sy", "sz"],
        "params": params.to_f32_array(),
        "convention": "row",
        "frame": frame,
    })
}

/// Writes a FIND scan fit into `dir`: both canonical meshes, `frame.npy`, the codes, the
/// registration, `report.json`, `log.csv` and `fit.ply`.
pub fn write_scan_fit(
    dir: &Path,
    fit: &ScanFit,
    options: &ScanFitOptions,
    sources: &Sources,
    seconds: f64,
    sidecars: bool,
) -> Result<()> {
    let mut out = FitFolder::new(dir, sidecars);
    out.mesh("fit-canonical.ply", &fit.canonical)?;
    // Always written (the same mesh without a detail stage): no stale one is left by --force.
    out.mesh("model-canonical.ply", fit.model.as_ref().unwrap_or(&fit.canonical))?;
    let m = fit.frame.matrix();
    let rows: Vec<f64> = (0..4).flat_map(|r| (0..4).map(move |c| m.col(c)[r])).collect();
    out.npy("frame.npy", &NpyArray { shape: vec![4, 4], data: NpyData::F64(rows) })?;
    out.codes(&fit.codes)?;
    out.registration(&fit.registration)?;
    out.report(&scan_report(fit, options, sources, seconds))?;
    out.text("log.csv", &crate::train::trainer::log_csv(&fit.log))?;
    let title = "find-fit scan: every loss term per code step";
    if let Some(picture) = crate::train::trainer::loss_curves(&fit.log, title) {
        out.png("curves.png", picture)?;
    }
    out.finish(&fit.mesh)
}

/// `report.json` of a FIND scan fit.
pub fn scan_report(fit: &ScanFit, options: &ScanFitOptions, sources: &Sources, seconds: f64) -> Value {
    let first = fit.log.first().map(|r| r.chamfer);
    let last = fit.log.last().map(|r| r.chamfer);
    let mut registration = registration_report(
        &fit.registration,
        "applied to the template in the model's input frame, then the centre added (and y mirrored back for a right foot): the model's foot in the levelled frame; `level` (3×3, row-major) takes the canonical frame (fit-canonical.ply's) there, and frame.npy takes the scan to the canonical frame",
    );
    registration["centre"] = json!(fit.centre.to_array());
    registration["level"] =
        json!((0..3).flat_map(|r| (0..3).map(move |c| fit.level.rotation.col(c)[r])).collect::<Vec<f64>>());
    sources.origin.report(json!({
        "scan": sources.scan.display().to_string(),
        "right": fit.right,
        "notes": fit.notes,
        "options": {
            "steps": options.steps, "lr": options.lr, "samples": options.samples,
            "locate": options.locate, "partial": options.partial,
            "register_steps": options.register_steps, "register_init": options.register_init,
            "weight_smooth": options.smooth, "trim": options.trim, "weight_prior": options.weight_prior,
            "fit_faces": options.fit_faces, "refine": options.refine, "seed": options.seed,
        },
        "fitted_faces": fit.fitted_faces,
        "phase_seconds": fit.phases.iter().map(|(n, s)| json!({"phase": n, "seconds": s})).collect::<Vec<_>>(),
        "mean_surface_distance_mm": {
            "registered": fit.registered * 1e3,
            "fitted": fit.fitted * 1e3,
            "refined": fit.refined.map(|r| r * 1e3),
        },
        "chamfer_squared_mm2": {"first_step": first.map(|c| c * 1e6), "last_step": last.map(|c| c * 1e6)},
        "code_prior": {
            "first_step": fit.log.first().map(|r| r.prior),
            "last_step": fit.log.last().map(|r| r.prior),
        },
        "registration": registration,
        "seconds": seconds,
    }))
}

/// Writes a PCA scan fit into `dir`: `shape.npy` (the coefficients), the registration,
/// `report.json`, `log.csv` (the distance after each alternation) and `fit.ply`.
pub fn write_pca_fit(
    dir: &Path,
    fit: &crate::pca::fit::PcaFit,
    options: &crate::pca::fit::PcaFitOptions,
    sources: &Sources,
    right: bool,
    seconds: f64,
    sidecars: bool,
) -> Result<()> {
    let mut out = FitFolder::new(dir, sidecars);
    let r = &options.register;
    let report = sources.origin.report(json!({
        "model_kind": "pca",
        "scan": sources.scan.display().to_string(),
        "right": right,
        "options": {
            "iterations": options.iterations, "prior": options.prior, "register_steps": r.steps,
            "register_init": r.init, "samples": r.samples, "trim": options.trim, "seed": options.seed,
        },
        "mean_surface_distance_mm": {"registered": fit.registered * 1e3, "fitted": fit.fitted * 1e3},
        "registration": registration_report(
            &fit.registration,
            "applied to the PCA shape in the model's (template's) frame; the result is in the scan's frame (y mirrored back for --right)",
        ),
        "seconds": seconds,
    }));
    out.vector("shape.npy", &fit.codes)?;
    out.registration(&fit.registration)?;
    out.report(&report)?;
    let mut log = String::from("iteration,mean_surface_distance_mm\n");
    for (k, d) in fit.log.iter().enumerate() {
        log += &format!("{},{}\n", k + 1, d * 1e3);
    }
    out.text("log.csv", &log)?;
    out.finish(&fit.mesh)
}

/// What a fit of images was made from, as its report names it.
#[derive(Debug, Clone, Copy)]
pub struct ImageSources<'a> {
    /// The tool, the model and the template.
    pub origin: Origin<'a>,
    /// The cameras' file.
    pub cameras: &'a Path,
    /// The RGB images' folder, when the target has them.
    pub images: Option<&'a Path>,
    /// The parts model's folder (`--parts`).
    pub parts: Option<&'a Path>,
    /// Part labels taken soft (`--parts-soft`).
    pub parts_soft: bool,
    /// The perceptual term's features on (`--perceptual`).
    pub perceptual: bool,
    /// The registration file the fit started from (`--registration`).
    pub registration: Option<&'a Path>,
    /// The light as given (`--light`).
    pub light: &'a str,
}

/// Writes a fit of images into `dir`: the codes, the registration, `overlay.png` (and
/// `parts.png` with part labels), `report.json`, `log.csv` and `fit.ply`. `start_iou` is the
/// hard IoU of the chosen start.
#[allow(clippy::too_many_arguments)]
pub fn write_image_fit(
    dir: &Path,
    fit: &ImageFit,
    target: &ImageTarget,
    options: &ImageFitOptions,
    sources: &ImageSources,
    start_iou: f64,
    seconds: f64,
    sidecars: bool,
) -> Result<()> {
    let mut out = FitFolder::new(dir, sidecars);
    out.codes(&fit.codes)?;
    out.registration(&fit.registration)?;
    let ious: Vec<f64> = fit.views.iter().map(|v| v.iou).collect();
    out.png("overlay.png", super::images::overlay_sheet(&target.masks, &fit.silhouettes, &ious))?;
    if let Some(tp) = &target.parts {
        let views = super::images::part_overlay(&fit.mesh, &target.cameras, &tp.labels, &tp.vertex_logits)?;
        out.png("parts.png", crate::render::png::contact_sheet(&views))?;
    }
    out.report(&image_report(fit, target, options, sources, start_iou, seconds))?;
    let mut csv = String::from("step,stage,silhouette,rgb,parts,perceptual,prior,total,soft_iou\n");
    for r in &fit.log {
        let t = r.terms;
        csv += &format!(
            "{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:.6}\n",
            r.step, r.stage, t.silhouette, t.rgb, t.parts, t.perceptual, t.prior, t.total, t.soft_iou
        );
    }
    out.text("log.csv", &csv)?;
    if let Some(picture) = image_curves(&fit.log) {
        out.png("curves.png", picture)?;
    }
    out.finish(&fit.mesh)
}

/// `report.json` of a fit of images.
pub fn image_report(
    fit: &ImageFit,
    target: &ImageTarget,
    options: &ImageFitOptions,
    sources: &ImageSources,
    start_iou: f64,
    seconds: f64,
) -> Value {
    let shown = |p: Option<&Path>| p.map(|p| p.display().to_string());
    let start = match (&options.start, sources.registration) {
        (Start::Search, _) => "searched from the masks",
        (Start::Given(_), None) => "identity",
        (Start::Given(_), Some(_)) => "registration file",
    };
    let o = options;
    sources.origin.report(json!({
        "cameras": sources.cameras.display().to_string(),
        "masks": target.mask_files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "right": o.right,
        "options": {
            "steps": o.steps, "register_steps": o.register_steps,
            "lr": o.lr_codes, "lr_registration": o.lr_registration,
            "sigma": o.sigma, "sigma_end": o.sigma_end, "weight_silhouette": o.weight_silhouette,
            "images": shown(sources.images),
            "weight_rgb": o.weight_rgb, "light": sources.light,
            "parts": shown(sources.parts), "weight_parts": o.weight_parts,
            "parts_mask_gradient": o.parts_mask_gradient, "parts_soft": sources.parts_soft,
            "perceptual": sources.perceptual, "weight_perceptual": o.weight_perceptual,
            "weight_prior": o.weight_prior, "weight_anisotropy": o.weight_anisotropy,
            "fix_registration": o.fix_registration, "fix_scale": o.fix_scale, "start": start,
            "coarse": match o.coarse {
                Coarse::Auto => json!("auto"),
                Coarse::Factor(k) => json!(k),
            },
            "coarse_until": o.coarse_until, "fit_faces": o.fit_faces,
            "registration_file": shown(sources.registration),
        },
        "start": {"iou": start_iou, "params": fit.start.to_f32_array(), "chosen": fit.chosen, "tried": fit.starts},
        "loss": {"first_step": fit.first, "end": fit.last},
        "views": fit.views,
        "levels": fit.levels,
        "fitted_faces": fit.fitted_faces,
        "iou": fit.mean_iou(),
        "soft_iou": fit.mean_soft_iou(),
        "registration": registration_report(
            &fit.registration,
            "applied to the template's own coordinates plus the network's displacements, into the cameras' frame (then y mirrored for --right)",
        ),
        "seconds": seconds,
    }))
}

/// An image fit's `log.csv` drawn (800 × 400 RGB): each weighted term and the total against
/// the step (the registration-only steps, then a dashed line where the codes join), log scale;
/// `None` when no term is positive.
pub fn image_curves(log: &[crate::fit::images::ImageLogRow]) -> Option<(usize, usize, Vec<u8>)> {
    use crate::render::chart::{log_chart, Labels, Series};
    let term = |name: &str, f: fn(&crate::fit::images::Terms) -> f64| Series {
        name: name.into(),
        points: log.iter().map(|r| (r.step as f64, f(&r.terms))).collect(),
    };
    let series = [
        term("total", |t| t.total),
        term("silhouette", |t| t.silhouette),
        term("rgb", |t| t.rgb),
        term("parts", |t| t.parts),
        term("perceptual", |t| t.perceptual),
        term("prior", |t| t.prior),
    ];
    // The first step of stage 2 (the codes freed), if the fit had both stages.
    let marks: Vec<f64> =
        log.windows(2).filter(|w| w[0].stage != w[1].stage).map(|w| w[1].step as f64).collect();
    let labels = Labels {
        title: "find-fit images: every loss term per step (dashed: the codes join the registration)",
        x: "step",
        y: "loss term, log scale (weighted, as log.csv; unitless)",
    };
    let (w, h) = (800, 400);
    log_chart(&series, &marks, &labels, w, h).map(|px| (w, h, px))
}
