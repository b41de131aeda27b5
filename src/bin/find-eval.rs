//! `find-eval`: how close a predicted foot is to the truth (the paper's §4 metrics).

mod common;

use anyhow::{Context, Result};
use clap::Parser;
use common::{note, usage};
use find::eval::{self, EvalOptions, Metrics, Subject};
use find::Mesh;
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const TOOL: &str = "find-eval";

/// Measure a predicted foot against the truth: surface distance (mm), FIND's chamfer (mm²),
/// keypoint error (mm) and silhouette IoU over FIND's 50-view evaluation arc.
///
/// Both meshes are in metres and in one frame (a fit against the scan it was fitted to).
/// Keypoints come from the meshes themselves (OBJ comments, PLY header lines: the template's
/// carried by find-fit and find-train sample, find-synth's truth) or from files. Definitions,
/// units and the JSON schema: docs/find-eval.md.
///
/// Examples:
///   find-eval fit/fit.ply data/0001/A/0001-A.obj
///   find-eval fit.ply scan.obj --keypoints-truth data/annotations.json --json
///   find-eval pred.ply truth.ply --template-keypoints keypoints.csv --errors-ply errors.ply
///   find-eval --pairs pairs.csv --json > metrics.jsonl
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    /// The predicted mesh (.obj, .ply or .stl; `-` reads stdin with --format).
    #[arg(required_unless_present = "pairs", conflicts_with = "pairs")]
    pred: Option<PathBuf>,

    /// The true mesh (a scan or a sliced scan).
    #[arg(required_unless_present = "pairs", conflicts_with = "pairs")]
    truth: Option<PathBuf>,

    /// Many pairs: a CSV with columns pred, truth [, name, keypoints_pred, keypoints_truth]
    /// (paths relative to the file's folder).
    #[arg(long, value_name = "PAIRS.csv")]
    pairs: Option<PathBuf>,

    /// One JSON object per pair (one line each) instead of a table.
    #[arg(long)]
    json: bool,

    /// Keypoints of the truth: a Foot3D annotations.json (the entry of the truth mesh), a
    /// keypoints CSV of vertex indices (row --keypoints-row) or of positions (name,x,y,z, m).
    #[arg(long, value_name = "FILE")]
    keypoints_truth: Option<PathBuf>,

    /// Keypoints of the prediction, as --keypoints-truth (the entry or row of the prediction).
    #[arg(long, value_name = "FILE", conflicts_with = "template_keypoints")]
    keypoints_pred: Option<PathBuf>,

    /// The template's keypoints CSV (vertex indices): predictions on the template's vertices
    /// carry them by index, as FIND evaluates.
    #[arg(long, value_name = "KEYPOINTS.csv")]
    template_keypoints: Option<PathBuf>,

    /// The row of a keypoints CSV of vertex indices.
    #[arg(long, default_value = "FIND", value_name = "MODEL")]
    keypoints_row: String,

    /// Compare only these keypoints (comma-separated names; default: every name both have).
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    keypoints: Option<Vec<String>>,

    /// Area-weighted samples per mesh for the chamfers (FIND: 10,000); at most 10,000,000.
    #[arg(long, default_value_t = eval::FIND_SAMPLES, value_name = "N")]
    samples: usize,

    /// Also FIND's z-cutoff chamfer: samples at most H metres above the truth's vertex mean.
    #[arg(long, value_name = "H", num_args = 0..=1, default_missing_value = "0.07")]
    z_cutoff: Option<f64>,

    /// Views on FIND's evaluation arc for the IoU (0: no IoU); at most what the memory
    /// available holds (about 16 bytes a pixel of each).
    #[arg(long, default_value_t = 50, value_name = "N")]
    views: usize,

    /// Image size of the IoU views, pixels.
    #[arg(long, default_value_t = 128, value_name = "PIXELS")]
    view_size: u32,

    /// Faces of the prediction left out of the IoU renders (NPY: indices or one bool per face;
    /// default: the prediction's `cap` face mask, when it has one).
    #[arg(long, value_name = "F.npy")]
    mask_faces: Option<PathBuf>,

    /// Faces of the truth left out of the IoU renders (default: its `cap` face mask).
    #[arg(long, value_name = "F.npy")]
    truth_mask_faces: Option<PathBuf>,

    /// Render every face for the IoU, cap faces included.
    #[arg(long, conflicts_with_all = ["mask_faces", "truth_mask_faces"])]
    no_mask: bool,

    /// Write the prediction coloured by each vertex's distance to the truth (one pair only);
    /// the distances are kept as the vertex property error_mm.
    #[arg(long, value_name = "OUT.ply")]
    errors_ply: Option<PathBuf>,

    /// Write a picture of the prediction coloured by its error (as --errors-ply; one pair
    /// only): both sides and above, with a colour bar in mm and the mean and largest error.
    #[arg(long, value_name = "OUT.png")]
    errors_png: Option<PathBuf>,

    /// The distance at which the --errors-ply and --errors-png colour scale saturates, mm.
    #[arg(long, default_value_t = 10.0, value_name = "MM")]
    errors_max: f64,

    /// Seed of the surface samples.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    #[command(flatten)]
    units: common::UnitsArg,

    /// Units of the prediction (auto, m, cm, mm), as --units is for the truth.
    #[arg(long, value_enum, value_name = "UNITS", default_value_t = common::UnitsName::Auto)]
    pred_units: common::UnitsName,

    #[command(flatten)]
    format: common::InputFormat,

    /// No messages on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

/// One pair to measure, with its keypoint files.
struct Job {
    name: String,
    pred: PathBuf,
    truth: PathBuf,
    keypoints_pred: Option<PathBuf>,
    keypoints_truth: Option<PathBuf>,
}

impl Args {
    fn options(&self) -> EvalOptions {
        EvalOptions {
            samples: self.samples,
            seed: self.seed,
            z_cutoff: self.z_cutoff,
            views: self.views,
            view_size: self.view_size,
            keypoint_names: self.keypoints.clone(),
            ..EvalOptions::default()
        }
    }

    fn check(&self) -> Result<()> {
        self.options().check()?;
        if !(self.errors_max > 0.0 && self.errors_max.is_finite()) {
            return usage("--errors-max must be a positive number of millimetres");
        }
        if self.pairs.is_some() && (self.errors_ply.is_some() || self.errors_png.is_some()) {
            return usage(
                "--errors-ply and --errors-png colour one prediction: give PRED and TRUTH, not --pairs",
            );
        }
        if self.truth.as_deref().is_some_and(common::is_stdio) {
            return usage("only the prediction can be read from stdin (`-`); give the truth as a file");
        }
        // No output over an input, before any work.
        use common::Role;
        common::Paths::new()
            .opt("PRED", self.pred.as_ref(), Role::Input)
            .opt("TRUTH", self.truth.as_ref(), Role::Input)
            .opt("--pairs", self.pairs.as_ref(), Role::Input)
            .opt("--keypoints-truth", self.keypoints_truth.as_ref(), Role::Input)
            .opt("--keypoints-pred", self.keypoints_pred.as_ref(), Role::Input)
            .opt("--template-keypoints", self.template_keypoints.as_ref(), Role::Input)
            .opt("--mask-faces", self.mask_faces.as_ref(), Role::Input)
            .opt("--truth-mask-faces", self.truth_mask_faces.as_ref(), Role::Input)
            .opt("--errors-ply", self.errors_ply.as_ref(), Role::Output)
            .opt("--errors-png", self.errors_png.as_ref(), Role::Output)
            .check()?;
        if let Some(p) = &self.errors_png {
            let ext = p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
            if ext.as_deref() != Some("png") {
                return usage(format!("--errors-png {}: the picture is a .png", p.display()));
            }
            common::check_parent(p)?;
        }
        if let Some(p) = &self.errors_ply {
            let ext = p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
            if ext.as_deref() != Some("ply") {
                return usage(format!("--errors-ply {}: the coloured mesh is a .ply", p.display()));
            }
            common::check_parent(p)?;
        }
        Ok(())
    }

    fn jobs(&self) -> Result<Vec<Job>> {
        if let Some(p) = &self.pairs {
            let pairs = eval::read_pairs(p)?;
            return Ok(pairs
                .into_iter()
                .map(|q| Job {
                    name: q.name,
                    pred: q.pred,
                    truth: q.truth,
                    keypoints_pred: q.keypoints_pred.or_else(|| self.keypoints_pred.clone()),
                    keypoints_truth: q.keypoints_truth.or_else(|| self.keypoints_truth.clone()),
                })
                .collect());
        }
        let (pred, truth) = (self.pred.clone().expect("clap"), self.truth.clone().expect("clap"));
        Ok(vec![Job {
            name: pred.display().to_string(),
            pred,
            truth,
            keypoints_pred: self.keypoints_pred.clone(),
            keypoints_truth: self.keypoints_truth.clone(),
        }])
    }
}

/// A face mask file for `mesh`, or its `cap` mask (or none with --no-mask).
fn mask(args: &Args, file: Option<&Path>, mesh: &Mesh) -> Result<Option<Vec<bool>>> {
    if args.no_mask {
        return Ok(None);
    }
    match file {
        Some(f) => Ok(Some(find::io::npy::read_face_mask(f, mesh.face_count())?)),
        None => Ok(mesh.face_mask(find::mesh::CAP_ATTRIBUTE)),
    }
}

/// Reads one pair and measures it.
fn measure(args: &Args, job: &Job) -> Result<(Metrics, Mesh, Mesh)> {
    let pred = common::read_scan(&job.pred, args.format.get(), args.pred_units.into())?;
    let truth = args.units.read(&job.truth, None, args.quiet)?;
    let shown = |p: &Path| if common::is_stdio(p) { PathBuf::from("<stdin>") } else { p.to_path_buf() };
    let p = Subject {
        mesh: &pred,
        masked: mask(args, args.mask_faces.as_deref(), &pred)?,
        keypoints: eval::keypoints_of(
            &pred,
            &job.pred,
            job.keypoints_pred.as_deref(),
            args.template_keypoints.as_deref(),
            &args.keypoints_row,
        )?,
    };
    let t = Subject {
        mesh: &truth,
        masked: mask(args, args.truth_mask_faces.as_deref(), &truth)?,
        keypoints: eval::keypoints_of(
            &truth,
            &job.truth,
            job.keypoints_truth.as_deref(),
            None,
            &args.keypoints_row,
        )?,
    };
    let m = eval::evaluate(&p, &t, &args.options())
        .map_err(|e| e.within(format!("{} against {}", shown(&job.pred).display(), job.truth.display())))?;
    Ok((m, pred, truth))
}

fn json_line(job: &Job, m: &Metrics) -> Result<serde_json::Value> {
    let mut v = serde_json::to_value(m)?;
    let o = v.as_object_mut().expect("object");
    o.insert("name".into(), json!(job.name));
    o.insert("pred".into(), json!(job.pred.display().to_string()));
    o.insert("truth".into(), json!(job.truth.display().to_string()));
    Ok(v)
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("-".into(), |v| format!("{v:.digits$}"))
}

fn report(out: &mut impl Write, job: &Job, m: &Metrics) -> std::io::Result<()> {
    writeln!(out, "{} against {}", job.pred.display(), job.truth.display())?;
    let rows = [
        (
            "surface distance",
            format!(
                "{:.3} mm  (prediction→truth mean {:.3}, p95 {:.3}, max {:.3}; truth→prediction mean {:.3}, p95 {:.3}, max {:.3})",
                m.chamfer_mm,
                m.pred_to_truth_mm.mean,
                m.pred_to_truth_mm.p95,
                m.pred_to_truth_mm.max,
                m.truth_to_pred_mm.mean,
                m.truth_to_pred_mm.p95,
                m.truth_to_pred_mm.max
            ),
        ),
        (
            "FIND chamfer",
            format!(
                "{:.3} mm²  (squared, both directions summed; RMS {:.3} mm; {} samples each)",
                m.chamfer_sq_mm2, m.chamfer_rms_mm, m.samples
            ),
        ),
    ];
    for (k, v) in rows {
        writeln!(out, "  {k:<18} {v}")?;
    }
    if let Some(z) = m.chamfer_sq_mm2_z_cutoff {
        writeln!(out, "  {:<18} {z:.3} mm²", "  below z-cutoff")?;
    }
    match m.keypoint_mm {
        Some(k) => {
            let worst = m.keypoints_mm.iter().max_by(|a, b| a.1.total_cmp(b.1)).expect("some keypoints");
            writeln!(
                out,
                "  {:<18} {k:.3} mm  ({} keypoints; worst: {} {:.3} mm)",
                "keypoints",
                m.keypoints_mm.len(),
                worst.0,
                worst.1
            )?;
        }
        None => writeln!(out, "  {:<18} - (no keypoints in common)", "keypoints")?,
    }
    if m.views > 0 {
        writeln!(
            out,
            "  {:<18} soft {}, hard {}  ({} views)",
            "IoU",
            opt(m.iou_soft, 4),
            opt(m.iou_hard, 4),
            m.views
        )?;
    }
    Ok(())
}

/// The pairs table: one row per pair, then the mean of each column.
fn table(out: &mut impl Write, rows: &[(String, Metrics)]) -> std::io::Result<()> {
    let w = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(4).clamp(4, 60);
    writeln!(
        out,
        "{:<w$}  {:>10}  {:>11}  {:>11}  {:>8}  {:>8}",
        "pair", "chamfer_mm", "chamf_mm2", "keypoint_mm", "iou_soft", "iou_hard"
    )?;
    let line =
        |out: &mut dyn Write, name: &str, c: f64, s: f64, k: Option<f64>, i: Option<f64>, h: Option<f64>| {
            writeln!(
                out,
                "{name:<w$}  {c:>10.3}  {s:>11.3}  {:>11}  {:>8}  {:>8}",
                opt(k, 3),
                opt(i, 4),
                opt(h, 4)
            )
        };
    for (name, m) in rows {
        line(out, name, m.chamfer_mm, m.chamfer_sq_mm2, m.keypoint_mm, m.iou_soft, m.iou_hard)?;
    }
    if rows.len() > 1 {
        let n = rows.len() as f64;
        let mean = |f: &dyn Fn(&Metrics) -> f64| rows.iter().map(|r| f(&r.1)).sum::<f64>() / n;
        let mean_opt = |f: &dyn Fn(&Metrics) -> Option<f64>| {
            let v: Vec<f64> = rows.iter().filter_map(|r| f(&r.1)).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        line(
            out,
            "mean",
            mean(&|m| m.chamfer_mm),
            mean(&|m| m.chamfer_sq_mm2),
            mean_opt(&|m| m.keypoint_mm),
            mean_opt(&|m| m.iou_soft),
            mean_opt(&|m| m.iou_hard),
        )?;
    }
    Ok(())
}

fn run() -> Result<ExitCode> {
    let args = common::parse_args::<Args>();
    common::counts::check(&[("--samples", Some(args.samples), common::counts::MAX_SAMPLES)])?;
    // The IoU views are held while a pair is measured: about 16 bytes a pixel.
    let pixels = args.view_size as f64 * args.view_size as f64;
    let each = format!("{0}×{0} pixels a view", args.view_size);
    common::counts::check_memory("--views", args.views, args.views as f64, 16.0 * pixels, &each)?;
    args.check()?;
    let jobs = args.jobs()?;
    let bar = common::progress(jobs.len() as u64, "evaluating", args.quiet || jobs.len() == 1);
    let mut out = common::stdout();
    let mut rows = Vec::with_capacity(jobs.len());
    for job in &jobs {
        let (m, pred, truth) = measure(&args, job)?;
        if args.errors_ply.is_some() || args.errors_png.is_some() {
            let coloured = eval::errors_mesh(&pred, &truth, args.errors_max);
            let mut outputs = common::Outputs::new();
            if let Some(p) = &args.errors_ply {
                common::stage_mesh(&mut outputs, p, Some(find::io::MeshFormat::Ply), &coloured)?;
            }
            if let Some(p) = &args.errors_png {
                let name = job.pred.display().to_string();
                let (w, h, px) = eval::errors_picture(&coloured, args.errors_max, &name, 400)?;
                common::stage(&mut outputs, p, |tmp| Ok(find::render::png::write_png8(tmp, w, h, 3, &px)?))?;
            }
            outputs.commit().context("writing --errors-ply/--errors-png")?;
        }
        if args.json {
            serde_json::to_writer(&mut out, &json_line(job, &m)?)?;
            writeln!(out)?;
        } else if args.pairs.is_none() {
            report(&mut out, job, &m)?;
        }
        rows.push((job.name.clone(), m));
        bar.inc(1);
    }
    bar.finish_and_clear();
    if !args.json && args.pairs.is_some() {
        table(&mut out, &rows)?;
    }
    out.flush()?;
    if rows.len() > 1 {
        note(TOOL, args.quiet, format!("{} pairs measured", rows.len()));
    }
    Ok(ExitCode::SUCCESS)
}

common::tool_main!(Args);
