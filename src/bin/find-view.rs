//! `find-view`: the browser viewer — the FIND model in WebAssembly with latent sliders, and
//! meshes, fits and measurements opened on it (docs/find-view.md).

mod common;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use find::io::folder::FolderOutput;
use find::io::site;
use find::model::TrainedModel;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

const TOOL: &str = "find-view";

/// Make a browser page of a FIND model, or serve one on this machine.
///
/// The page (HTML, JavaScript, three.js and the library compiled to WebAssembly) is built by
/// `make web-page` into target/web/page; `make web WEB_MODEL=DIR` builds it and runs
/// find-view build. The page needs no network: open it through any static web server.
///
/// Examples:
///   make web WEB_MODEL=model WEB_OUT=site
///   find-view build --model model --page target/web/page -o site
///   find-view serve site
#[derive(Debug, Parser)]
#[command(name = TOOL, version, verbatim_doc_comment)]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Write a page folder: the built page with the model's network, frame, code
    /// distribution and template under model/.
    Build(Build),
    /// Serve a page folder at http://127.0.0.1:PORT/ (this machine only) until stopped;
    /// prints the address on stdout.
    Serve(Serve),
}

#[derive(Debug, clap::Args)]
struct Build {
    /// The model folder (find-train train or find-train import-onnx).
    #[arg(long)]
    model: PathBuf,

    /// The template the page deforms (in the model's frame; default: the one the model's
    /// template.json names).
    #[arg(short, long, value_name = "MESH")]
    template: Option<PathBuf>,

    /// The built page (make web-page writes target/web/page).
    #[arg(long, value_name = "DIR")]
    page: PathBuf,

    /// The page folder to write.
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,

    /// Replace an earlier find-view build output there.
    #[arg(long)]
    force: bool,

    /// No messages.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Debug, clap::Args)]
struct Serve {
    /// The page folder (find-view build).
    dir: PathBuf,

    /// The port (0: any free one).
    #[arg(long, default_value_t = 8000)]
    port: u16,

    /// No messages.
    #[arg(short, long)]
    quiet: bool,
}

fn run() -> Result<ExitCode> {
    match common::parse_args::<Args>().command {
        Command::Build(a) => build(a),
        Command::Serve(a) => serve(a),
    }
}

fn build(a: Build) -> Result<ExitCode> {
    for f in ["index.html", "app.js", "pkg/find_web_bg.wasm", "three/three.module.js"] {
        if !a.page.join(f).is_file() {
            return Err(find::Error::invalid_argument(format!("the page has no {f}"))
                .with_path(&a.page)
                .with_fix("build the page first: make web-page (it writes target/web/page)")
                .into());
        }
    }
    site::check_output(&a.output, &[("--page", &a.page), ("--model", &a.model)])?;
    let model = TrainedModel::load(&a.model, &candle_core::Device::Cpu)?;
    let template_path = a.template.clone().unwrap_or_else(|| model.frame.path.clone());
    let template = common::read_mesh(&template_path, None).with_context(|| {
        format!("the template (give it with -t if it is not {})", template_path.display())
    })?;
    let out = FolderOutput::prepare(&a.output, "find-view build", a.force, None)?;
    out.write(|tmp| {
        site::copy_tree(&a.page, tmp)?;
        let dir = tmp.join("model");
        std::fs::create_dir(&dir).map_err(|e| find::Error::io(e).with_path(&dir))?;
        model.write_view(&template, &template_path, &dir)
    })?;
    let bytes = site::tree_size(&a.output)?;
    common::note(
        TOOL,
        a.quiet,
        format!(
            "wrote {} ({:.1} MB; a model of {} vertices): serve it with find-view serve {0}",
            a.output.display(),
            bytes as f64 / 1e6,
            template.positions.len()
        ),
    );
    Ok(ExitCode::SUCCESS)
}

fn serve(a: Serve) -> Result<ExitCode> {
    if !a.dir.join("index.html").is_file() {
        return Err(find::Error::invalid_argument("the folder has no index.html")
            .with_path(&a.dir)
            .with_fix("give a folder written by find-view build")
            .into());
    }
    let listener = std::net::TcpListener::bind(("127.0.0.1", a.port))
        .map_err(|e| anyhow::anyhow!("cannot listen on 127.0.0.1:{}: {e}", a.port))?;
    let port = listener.local_addr()?.port();
    let mut out = std::io::stdout();
    writeln!(out, "http://127.0.0.1:{port}/")?;
    out.flush()?;
    common::note(TOOL, a.quiet, format!("serving {} (Ctrl-C stops)", a.dir.display()));
    site::serve(listener, &a.dir)?;
    Ok(ExitCode::SUCCESS)
}

common::tool_main!(Args);
