//! `find-fit`: fits a trained FIND model (network frozen) to a target. `scan`: one scan
//! mesh (OBJ, PLY or STL, metres), no dataset folder needed — registration, then the codes.
//! Fitting to multi-view images is not built yet.

mod common;

use anyhow::Result;
use clap::{Args as ClapArgs, Parser, Subcommand};
use common::{note, usage};
use find::fit::{fit_scan, MeshFile, ScanFitOptions};
use find::io::NpyArray;
use find::train::{Event, TrainedModel};
use std::path::PathBuf;
use std::process::ExitCode;

const TOOL: &str = "find-fit";

/// Fit a FIND model to a scan: the fitted mesh (vertex colours, in the scan's frame), its
/// codes and registration, a report and the per-step log, in one folder.
///
/// Examples:
///   find-fit scan --model demo --template template.obj --scan foot.ply -o fit/
///   find-fit scan --model model --template template-2k.ply --scan right.stl --right -o fit-right/
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fit one scan: register the template to it, then optimise the codes by chamfer.
    Scan(ScanArgs),
}

#[derive(Debug, ClapArgs)]
struct ScanArgs {
    /// The model folder (find-train train or import-onnx).
    #[arg(long, value_name = "MODEL")]
    model: PathBuf,

    /// The template (the model's, or a resampling of it), in the model's frame.
    #[arg(short, long, value_name = "MESH")]
    template: PathBuf,

    /// The scan to fit (.obj, .ply or .stl), metres; anywhere in space.
    #[arg(long, value_name = "MESH")]
    scan: PathBuf,

    /// The output folder: fit.ply, shape.npy, pose.npy, texture.npy, registration.npy,
    /// report.json, log.csv (must not hold a fit already, unless --force).
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,

    /// The scan is a right foot (FIND's models are of left feet: it is mirrored for the
    /// fit and the result mirrored back).
    #[arg(long)]
    right: bool,

    /// Adam steps over the codes.
    #[arg(long, default_value_t = ScanFitOptions::default().steps)]
    steps: usize,

    /// Their learning rate.
    #[arg(long, default_value_t = ScanFitOptions::default().lr)]
    lr: f64,

    /// Surface samples per side of the chamfer.
    #[arg(long, default_value_t = ScanFitOptions::default().samples)]
    samples: usize,

    /// Registration steps.
    #[arg(long, default_value_t = ScanFitOptions::default().register_steps)]
    register_steps: usize,

    /// Start the registration from the identity instead of principal axes and flips (for
    /// scans already in the model's frame).
    #[arg(long)]
    no_register_init: bool,

    /// λ_smooth on the deformed template.
    #[arg(long, default_value_t = ScanFitOptions::default().smooth)]
    weight_smooth: f64,

    /// Seed of the samples.
    #[arg(long, default_value_t = 0)]
    seed: u64,

    /// Replace a fit already in the output folder.
    #[arg(long)]
    force: bool,

    /// No messages or progress on stderr except errors.
    #[arg(short, long)]
    quiet: bool,
}

fn cmd_scan(a: ScanArgs) -> Result<ExitCode> {
    if a.steps == 0 || a.samples == 0 || !(a.lr.is_finite() && a.lr > 0.0) {
        return usage("--steps and --samples must be at least 1 and --lr positive");
    }
    if !a.force && a.output.join("fit.ply").exists() {
        anyhow::bail!(
            "{}: the folder holds a fit already; fix: choose another -o or add --force",
            a.output.display()
        );
    }
    let model = TrainedModel::load(&a.model, &candle_core::Device::Cpu)?;
    let template = common::read_mesh(&a.template, None)?;
    let scan = common::read_mesh(&a.scan, None)?;
    let options = ScanFitOptions {
        steps: a.steps,
        lr: a.lr,
        samples: a.samples,
        register_steps: a.register_steps,
        register_init: !a.no_register_init,
        right: a.right,
        smooth: a.weight_smooth,
        seed: a.seed,
    };
    let parent = match a.output.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = a.output.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "fit".into());
    let work = parent.join(format!(".{name}.fit-{}", std::process::id()));
    let started = std::time::Instant::now();
    let mut bar = common::progress(0, "", a.quiet);
    let quiet = a.quiet;
    let (template, scan) =
        (MeshFile { mesh: &template, path: &a.template }, MeshFile { mesh: &scan, path: &a.scan });
    let fit = fit_scan(&model, template, scan, &options, &work, &mut |e| match e {
        Event::RegisterStart(_) => {
            bar.finish_and_clear();
            bar = common::progress(1, "registering", quiet);
        }
        Event::StageStart(_, done, all) => {
            bar.finish_and_clear();
            bar = common::progress(all as u64, "fitting the codes", quiet);
            bar.set_position(done as u64);
        }
        Event::Step(r) => {
            bar.set_message(format!("chamfer {:.3} mm²", r.chamfer * 1e6));
            bar.set_position(r.step as u64);
        }
        _ => {}
    })?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    // Everything computed: stage every output and rename them into place together.
    let created = !a.output.exists();
    std::fs::create_dir_all(&a.output).map_err(|e| find::Error::io(e).with_path(&a.output))?;
    let written = write_outputs(&a, &fit, &options, seconds);
    if written.is_err() && created {
        let _ = std::fs::remove_dir(&a.output);
    }
    written?;
    note(
        TOOL,
        a.quiet,
        format!(
            "{}: mean surface distance {:.3} mm after registration, {:.3} mm fitted ({} steps, {:.1} s)",
            a.output.display(),
            fit.registered * 1e3,
            fit.fitted * 1e3,
            a.steps,
            seconds
        ),
    );
    Ok(ExitCode::SUCCESS)
}

fn write_outputs(
    a: &ScanArgs,
    fit: &find::fit::ScanFit,
    options: &ScanFitOptions,
    seconds: f64,
) -> Result<()> {
    let mut outputs = common::Outputs::new();
    let path = |n: &str| a.output.join(n);
    common::stage_mesh(&mut outputs, &path("fit.ply"), None, &fit.mesh)?;
    let code = |v: &[f32]| NpyArray::from_f32(v.to_vec(), &[v.len()]);
    common::stage_npy(&mut outputs, &path("shape.npy"), &code(&fit.codes.shape)?)?;
    common::stage_npy(&mut outputs, &path("pose.npy"), &code(&fit.codes.pose)?)?;
    common::stage_npy(&mut outputs, &path("texture.npy"), &code(&fit.codes.texture)?)?;
    common::stage_npy(&mut outputs, &path("registration.npy"), &code(&fit.registration.to_f32_array())?)?;
    let first = fit.log.first().map(|r| r.chamfer);
    let last = fit.log.last().map(|r| r.chamfer);
    let report = serde_json::json!({
        "tool": TOOL,
        "version": env!("CARGO_PKG_VERSION"),
        "model": a.model.display().to_string(),
        "template": a.template.display().to_string(),
        "scan": a.scan.display().to_string(),
        "right": a.right,
        "options": {
            "steps": options.steps, "lr": options.lr, "samples": options.samples,
            "register_steps": options.register_steps, "register_init": options.register_init,
            "weight_smooth": options.smooth, "seed": options.seed,
        },
        "mean_surface_distance_mm": {"registered": fit.registered * 1e3, "fitted": fit.fitted * 1e3},
        "chamfer_squared_mm2": {"first_step": first.map(|c| c * 1e6), "last_step": last.map(|c| c * 1e6)},
        "registration": {
            "order": ["tx", "ty", "tz", "rx", "ry", "rz", "sx", "sy", "sz"],
            "params": fit.registration.to_f32_array(),
            "convention": "row",
            "frame": "applied to the template in the model's input frame, then the scan's centre added (and y mirrored back for --right)",
            "centre": fit.centre.to_array(),
        },
        "seconds": seconds,
    });
    common::stage_text(&mut outputs, &path("report.json"), &(serde_json::to_string_pretty(&report)? + "\n"))?;
    common::stage_text(&mut outputs, &path("log.csv"), &find::train::trainer::log_csv(&fit.log))?;
    Ok(outputs.commit()?)
}

fn run() -> Result<ExitCode> {
    match Cli::parse().command {
        Command::Scan(a) => cmd_scan(a),
    }
}

fn main() -> ExitCode {
    common::main_with(TOOL, run)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn verify_cli() {
        Cli::command().debug_assert();
    }
}
