//! Shared test harness: temporary folders, the binaries, the Python venv with the
//! reference implementations, and the shared reference data.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh temporary folder, removed when dropped.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("find-test-").tempdir().expect("create a temporary folder")
}

/// A command running one of the project's binaries.
pub fn bin(name: &str) -> Command {
    let path = match name {
        "find-template-resample" => env!("CARGO_BIN_EXE_find-template-resample"),
        "find-info" => env!("CARGO_BIN_EXE_find-info"),
        "find-measure" => env!("CARGO_BIN_EXE_find-measure"),
        "find-shapes" => env!("CARGO_BIN_EXE_find-shapes"),
        "find-slice" => env!("CARGO_BIN_EXE_find-slice"),
        "find-synth" => env!("CARGO_BIN_EXE_find-synth"),
        "find-register" => env!("CARGO_BIN_EXE_find-register"),
        "find-render" => env!("CARGO_BIN_EXE_find-render"),
        "find-train" => env!("CARGO_BIN_EXE_find-train"),
        "find-fit" => env!("CARGO_BIN_EXE_find-fit"),
        "find-eval" => env!("CARGO_BIN_EXE_find-eval"),
        "find-parts" => env!("CARGO_BIN_EXE_find-parts"),
        "find-view" => env!("CARGO_BIN_EXE_find-view"),
        other => panic!("unknown binary {other}"),
    };
    let mut c = Command::new(path);
    c.env_remove("RUST_BACKTRACE");
    c
}

/// Runs a command and returns its output (never panics on a non-zero exit).
pub fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("spawn the command")
}

/// `tool sub --model MODEL -t TEMPLATE`: the start of every command that runs a trained
/// model (find-train sample/fit, find-fit images/scan/colmap, find-parts build).
pub fn with_model(
    tool: &str,
    sub: &str,
    model: impl AsRef<std::ffi::OsStr>,
    template: impl AsRef<std::ffi::OsStr>,
) -> Command {
    let mut c = bin(tool);
    c.args([sub, "--model"]).arg(model).arg("-t").arg(template);
    c
}

/// A command's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs a command that must succeed and returns its output; when it fails, the panic shows
/// the command line, its exit status and its stderr.
#[track_caller]
pub fn run_ok(cmd: &mut Command) -> Output {
    let shown = format!("{cmd:?}");
    let o = run(cmd);
    assert!(o.status.success(), "{shown} exited with {}:\n{}", o.status, stderr(&o));
    o
}

/// Checks that a finished command succeeded and hands its output on; when it failed, the
/// panic shows its exit status and its stderr.
#[track_caller]
pub fn ok(o: Output) -> Output {
    assert!(o.status.success(), "exited with {}:\n{}", o.status, stderr(&o));
    o
}

/// Runs `cmd` with its output captured; `None` when it runs past `limit` (it is then killed).
pub fn run_with_timeout(cmd: &mut Command, limit: std::time::Duration) -> Option<Output> {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("spawn the command");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let o = std::thread::spawn(move || {
        let mut b = Vec::new();
        out.read_to_end(&mut b).map(|_| b)
    });
    let e = std::thread::spawn(move || {
        let mut b = Vec::new();
        err.read_to_end(&mut b).map(|_| b)
    });
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait for the command") {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    Some(Output { status, stdout: o.join().unwrap().unwrap(), stderr: e.join().unwrap().unwrap() })
}

/// Runs `cmd` with a wall-clock guard: a hang (an input made the tool quadratic or worse)
/// fails the test instead of stalling the suite. The limit is a generous bound on
/// something that takes far less, not a speed measurement.
pub fn run_guarded(cmd: &mut Command, limit: std::time::Duration) -> Output {
    let shown = format!("{cmd:?}");
    run_with_timeout(cmd, limit).unwrap_or_else(|| panic!("still running after {limit:?}: {shown}"))
}

/// The flags of find-synth for a one-scan dataset of 2,000 faces (`texture`² texture), quiet.
pub fn one_scan_synth_args(texture: u32) -> Vec<String> {
    synth_args(1, 1, 2000, texture)
}

/// find-synth flags for `subjects` × `scans` scans of `faces` faces with `texture`² textures, quiet.
pub fn synth_args(subjects: u32, scans: u32, faces: u32, texture: u32) -> Vec<String> {
    let v = [subjects, scans, faces, texture].map(|n| n.to_string());
    ["--subjects", &v[0], "--scans-per-subject", &v[1], "--faces", &v[2], "--texture-size", &v[3], "-q"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// The Python interpreter of the test venv (`FIND_PYTHON`, else `.venv/bin/python` in the
/// repository, as `make venv` creates it). `None`, with a message on stderr, when there is
/// none; under CI (`CI` set) a missing venv is a failure, not a skip.
pub fn python() -> Option<PathBuf> {
    let candidate =
        std::env::var_os("FIND_PYTHON").map(PathBuf::from).unwrap_or_else(|| repo().join(".venv/bin/python"));
    if candidate.exists() {
        return Some(candidate);
    }
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but the test venv {} is missing: run `make venv`", candidate.display());
    }
    eprintln!(
        "skipped: no Python venv at {} (run `make venv` for the comparison tests)",
        candidate.display()
    );
    None
}

/// Runs `tests/python/<script>` with `args` in the venv and returns its stdout. Panics
/// with the script's stderr when it fails.
pub fn run_python(py: &Path, script: &str, args: &[&dyn AsRef<std::ffi::OsStr>]) -> String {
    let mut c = Command::new(py);
    c.arg(repo().join("tests/python").join(script));
    for a in args {
        c.arg(a.as_ref());
    }
    let out = c.output().expect("spawn python");
    assert!(out.status.success(), "{script} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("python output is UTF-8")
}

/// The shared reference data folder (`../shared/data` beside the checkout, or
/// `FIND_SHARED_DATA`). `None`, with a message, when it is absent; under CI (`CI` set) a
/// missing folder is a failure, not a skip, since CI has it.
pub fn shared_data() -> Option<PathBuf> {
    let dir = std::env::var_os("FIND_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("../shared/data"));
    if dir.join("find-template/template.obj").exists() {
        Some(dir)
    } else if std::env::var_os("CI").is_some() {
        panic!(
            "CI is set but the FIND reference data is not at {} (CI has ../shared/data beside the checkout)",
            dir.display()
        );
    } else {
        eprintln!(
            "skipped: the FIND reference data is not at {} (it lives beside the checkout in ../shared/data)",
            dir.display()
        );
        None
    }
}

/// Parses a JSON document printed by a Python helper.
pub fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).unwrap_or_else(|e| panic!("bad JSON from helper ({e}): {s}"))
}

/// Writes `mesh` as `DIR/NAME_pos.npy` (f32 N×3) and `DIR/NAME_faces.npy` (i64 F×3), the
/// form the Python helpers read with `np.load` (exact f32 positions, no text rounding).
pub fn write_mesh_npy(dir: &Path, name: &str, mesh: &find::Mesh) {
    use find::io::{npy, NpyArray};
    npy::write_npy(&dir.join(format!("{name}_pos.npy")), &NpyArray::from_vec3s(&mesh.positions)).unwrap();
    let faces: Vec<i64> = mesh.faces.iter().flatten().map(|&i| i as i64).collect();
    let faces = NpyArray::from_i64(faces, &[mesh.faces.len(), 3]).unwrap();
    npy::write_npy(&dir.join(format!("{name}_faces.npy")), &faces).unwrap();
}

/// Reads what [`write_mesh_npy`] (or a Python helper with `np.save`) wrote.
pub fn read_mesh_npy(dir: &Path, name: &str) -> find::Mesh {
    use find::io::npy;
    let pos = npy::read_npy(&dir.join(format!("{name}_pos.npy"))).unwrap().to_vec3s().unwrap();
    let f = npy::read_npy(&dir.join(format!("{name}_faces.npy"))).unwrap().to_i64_vec().unwrap();
    let faces = f.chunks_exact(3).map(|c| [c[0] as u32, c[1] as u32, c[2] as u32]).collect();
    find::Mesh::new(pos, faces)
}

/// Imports the demo network into `dir/demo`; `None` without the shared data.
pub fn demo_model(dir: &Path) -> Option<(std::path::PathBuf, std::path::PathBuf)> {
    let data = shared_data()?;
    let demo = data.join("find-demo-model");
    let model = dir.join("demo");
    let o = run(bin("find-train")
        .arg("import-onnx")
        .arg(demo.join("model.onnx"))
        .arg("-t")
        .arg(demo.join("template.obj"))
        .arg("-o")
        .arg(&model)
        .arg("-q"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Some((model, demo.join("template.obj")))
}
