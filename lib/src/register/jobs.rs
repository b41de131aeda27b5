//! Which scans one registration run covers and where each one's results go (find-register's
//! plan): one scan to files, several to folders named by each scan's stem, or a parameter
//! file applied to the template with no scan at all.
//!
//! The plan is made from the paths alone, before any mesh is read, so a run that cannot
//! write its results stops before its first registration.

use crate::error::{Error, Result};
use crate::io::paths::{is_stdio, one_stdin};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One scan to register and where its results go.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// The scan (`-`: stdin).
    pub scan: PathBuf,
    /// The 9 parameters as NPY (`-`: stdout).
    pub params: PathBuf,
    /// The JSON sidecar beside the parameters (none for stdout or a device).
    pub sidecar: Option<PathBuf>,
    /// The registered template.
    pub registered: Option<PathBuf>,
    /// The overlay picture (PNG).
    pub overlay: Option<PathBuf>,
}

/// What a run does.
#[derive(Debug, PartialEq)]
pub enum Plan {
    /// Apply the given parameters to the template and write it to this mesh.
    Apply(PathBuf),
    /// Register each job's scan.
    Register {
        /// A scan and its outputs each.
        jobs: Vec<Job>,
        /// The outputs are folders (several scans, or a `--scans` folder).
        batch: bool,
    },
}

/// The paths a run was given (flags named as find-register names them).
#[derive(Debug, Default, Clone)]
pub struct Request {
    /// `--scan`, repeatable.
    pub scans: Vec<PathBuf>,
    /// `--scans DIR` and the meshes found in it ([`scans_in`]).
    pub folder: Option<(PathBuf, Vec<PathBuf>)>,
    /// `-o`: the parameter file, or a folder with several scans.
    pub output: Option<PathBuf>,
    /// `--registered`.
    pub registered: Option<PathBuf>,
    /// `--overlay`.
    pub overlay: Option<PathBuf>,
    /// `--params`: parameters to start from (or, with no scan, to apply).
    pub params: Option<PathBuf>,
    /// `--template`.
    pub template: PathBuf,
}

/// The sidecar beside a parameter file: `reg.npy` → `reg.json` (none for stdout or a device,
/// which have no folder to put it beside).
pub fn sidecar_of(params: &Path) -> Option<PathBuf> {
    if is_stdio(params) || crate::io::atomic::is_direct(params) {
        None
    } else {
        Some(params.with_extension("json"))
    }
}

/// The meshes (.obj, .ply, .stl) directly in `dir`, sorted.
pub fn scans_in(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        Error::io(e).with_path(dir).at("the --scans folder").with_fix("give a folder that can be read")
    })?;
    let mut found: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.is_file() && crate::io::MeshFormat::from_path(p).is_ok())
        .collect();
    found.sort();
    Ok(found)
}

/// The plan for a request, or the usage error that says which flags do not fit together.
pub fn plan(r: &Request) -> Result<Plan> {
    let usage = |m: &str| Err(Error::usage(m));
    let mut scans = r.scans.clone();
    if let Some((dir, found)) = &r.folder {
        if found.is_empty() {
            return Err(Error::invalid_data("the folder holds no .obj, .ply or .stl meshes").with_path(dir));
        }
        scans.extend(found.iter().cloned());
    }
    if r.overlay.as_deref().is_some_and(is_stdio) {
        return usage("--overlay writes a PNG file (or a folder with several scans), not stdout");
    }
    if scans.is_empty() && r.overlay.is_some() {
        return usage("--overlay shows a scan beside the registered template: give the scan with --scan");
    }
    if scans.is_empty() {
        return match (&r.params, &r.registered, &r.output) {
            (Some(_), Some(out), None) => Ok(Plan::Apply(out.clone())),
            (Some(_), _, Some(_)) => {
                usage("-o writes the parameters a registration finds: give a scan with --scan or --scans")
            }
            (Some(_), None, None) => {
                usage("--params without a scan applies them: say where with --registered")
            }
            (None, _, _) => usage("give a scan to register to with --scan S or --scans DIR"),
        };
    }
    let Some(output) = r.output.clone() else {
        return usage("say where the parameters go with -o PARAMS.npy (a folder with several scans)");
    };
    let batch = scans.len() > 1 || r.folder.is_some();
    let inputs: Vec<(&str, &Path)> = std::iter::once(("--template", r.template.as_path()))
        .chain(scans.iter().map(|s| ("--scan", s.as_path())))
        .collect();
    one_stdin(&inputs)?;
    if batch && scans.iter().any(|s| is_stdio(s)) {
        return usage("stdin (`--scan -`) is one scan: register several scans from files");
    }
    if !batch {
        let job = Job {
            scan: scans.remove(0),
            sidecar: sidecar_of(&output),
            params: output,
            registered: r.registered.clone(),
            overlay: r.overlay.clone(),
        };
        if job.registered.as_deref().is_some_and(is_stdio) && is_stdio(&job.params) {
            return usage("only one of -o and --registered can be stdout");
        }
        return Ok(Plan::Register { jobs: vec![job], batch });
    }
    if is_stdio(&output) || r.registered.as_deref().is_some_and(is_stdio) {
        return usage("with several scans, -o and --registered are folders, not stdout");
    }
    let mut seen = BTreeMap::new();
    let mut jobs = Vec::new();
    for scan in scans {
        let stem = scan.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        if let Some(other) = seen.insert(stem.clone(), scan.clone()) {
            return Err(Error::usage(format!(
                "{} and {} would both write {stem}.npy: rename one",
                other.display(),
                scan.display()
            )));
        }
        let params = output.join(format!("{stem}.npy"));
        jobs.push(Job {
            sidecar: sidecar_of(&params),
            params,
            registered: r.registered.as_ref().map(|d| d.join(format!("{stem}.ply"))),
            overlay: r.overlay.as_ref().map(|d| d.join(format!("{stem}.png"))),
            scan,
        });
    }
    Ok(Plan::Register { jobs, batch })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ErrorKind;

    fn request(argv: &[&str]) -> Request {
        let mut r = Request { template: "t.obj".into(), ..Request::default() };
        let mut it = argv.iter();
        while let Some(flag) = it.next() {
            let value = PathBuf::from(it.next().expect("a value"));
            match *flag {
                "--scan" => r.scans.push(value),
                "-o" => r.output = Some(value),
                "--registered" => r.registered = Some(value),
                "--overlay" => r.overlay = Some(value),
                "--params" => r.params = Some(value),
                "--template" => r.template = value,
                other => panic!("{other}"),
            }
        }
        r
    }

    fn is_usage(argv: &[&str]) -> bool {
        plan(&request(argv)).is_err_and(|e| e.kind() == ErrorKind::Usage)
    }

    #[test]
    fn one_scan_writes_a_file_and_its_sidecar() {
        let Plan::Register { jobs, batch } =
            plan(&request(&["--scan", "s.ply", "-o", "out/reg.npy"])).unwrap()
        else {
            panic!()
        };
        assert!(!batch);
        assert_eq!(jobs[0].sidecar, Some(PathBuf::from("out/reg.json")));
        let Plan::Register { jobs, .. } = plan(&request(&["--scan", "s.ply", "-o", "-"])).unwrap() else {
            panic!()
        };
        assert_eq!(jobs[0].sidecar, None, "stdout has no folder for a sidecar");
    }

    #[test]
    fn several_scans_write_into_folders() {
        let r = request(&["--scan", "a/x.ply", "--scan", "b/y.obj", "-o", "p", "--registered", "r"]);
        let Plan::Register { jobs, batch } = plan(&r).unwrap() else { panic!() };
        assert!(batch);
        assert_eq!(jobs[1].params, PathBuf::from("p/y.npy"));
        assert_eq!(jobs[1].sidecar, Some(PathBuf::from("p/y.json")));
        assert_eq!(jobs[1].registered, Some(PathBuf::from("r/y.ply")));
        assert!(is_usage(&["--scan", "a/x.ply", "--scan", "b/x.obj", "-o", "p"]), "two scans named x");
        let mut folder = request(&["-o", "p"]);
        folder.folder = Some(("scans".into(), vec!["scans/a.ply".into()]));
        assert!(matches!(plan(&folder).unwrap(), Plan::Register { batch: true, .. }), "a folder is a batch");
        folder.folder = Some(("scans".into(), vec![]));
        let e = plan(&folder).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidData);
        assert!(e.to_string().contains("scans") && e.to_string().contains("no .obj"), "{e}");
    }

    #[test]
    fn paths_that_do_not_fit_are_usage_errors() {
        for argv in [
            &[][..],
            &["--scan", "s.ply"],
            &["--params", "p.npy"],
            &["--params", "p.npy", "-o", "r.npy"],
            &["--scan", "a.ply", "--scan", "b.ply", "-o", "-"],
            &["--scan", "a.ply", "--scan", "b.ply", "-o", "p", "--registered", "-"],
            &["--scan", "-", "--scan", "b.ply", "-o", "p"],
            &["--scan", "-", "--template", "-", "-o", "r.npy"],
            &["--scan", "s.ply", "-o", "-", "--registered", "-"],
            &["--scan", "s.ply", "-o", "r.npy", "--overlay", "-"],
            &["-o", "r.npy", "--overlay", "o.png"],
        ] {
            assert!(is_usage(argv), "{argv:?}");
        }
        assert_eq!(
            plan(&request(&["--params", "p.npy", "--registered", "m.ply"])).unwrap(),
            Plan::Apply("m.ply".into())
        );
    }

    #[test]
    fn a_folder_lists_its_meshes_sorted() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("scans");
        std::fs::create_dir_all(dir.join("sub.ply")).unwrap();
        for name in ["b.stl", "a.PLY", "c.obj", "notes.txt"] {
            std::fs::write(dir.join(name), b"").unwrap();
        }
        let found = scans_in(&dir).unwrap();
        let names: Vec<_> =
            found.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(names, ["a.PLY", "b.stl", "c.obj"], "files only, meshes only, sorted");
        let e = scans_in(&dir).unwrap_err();
        assert!(e.to_string().contains("--scans"), "{e}");
    }
}
