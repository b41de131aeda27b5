//! The scale-out recipe (docs/scale-out.md): the Slurm job-array script
//! `scripts/slurm/find-scans.sbatch` checked and run without Slurm, as a user checks it
//! before submitting.

use crate::util::{self, bin, run, run_ok, tempdir};
use std::path::{Path, PathBuf};
use std::process::Command;

fn script() -> PathBuf {
    util::repo().join("scripts/slurm/find-scans.sbatch")
}

/// The folder holding the test build's tools (BIN for the script).
fn tools() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_find-slice")).parent().unwrap().to_path_buf()
}

fn task(k: usize, n: usize, args: &[&Path], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = Command::new("bash");
    c.arg(script()).args(args);
    c.env("SLURM_ARRAY_TASK_ID", k.to_string()).env("SLURM_ARRAY_TASK_COUNT", n.to_string());
    c.env("BIN", tools()).env("FIT_FLAGS", "--steps 10 --samples 400 --register-steps 20");
    for (k, v) in env {
        c.env(k, v);
    }
    run(&mut c)
}

/// The script parses (`bash -n`); a dry run prints each scan's three commands and writes
/// nothing; two array tasks over three scans (one of them missing) split the list by line
/// (task 0 takes lines 0 and 2, task 1 line 1), each scan sliced, fitted and measured
/// (measurements JSON with a foot length), the missing one named as failed with exit 1
/// while the others finish; a re-run skips what is done.
#[test]
fn slurm_array_tasks_split_the_scans_and_resume() {
    let o = run(Command::new("bash").arg("-n").arg(script()));
    assert!(o.status.success(), "bash -n: {}", String::from_utf8_lossy(&o.stderr));
    let dir = tempdir();
    let d = dir.path();
    let Some((model, template)) = util::demo_model(d) else { return };
    let raw = d.join("raw");
    run_ok(bin("find-synth").arg("-o").arg(&raw).args(util::synth_args(2, 1, 3000, 32)));
    let scans = [raw.join("0001/A/0001-A.obj"), d.join("missing.ply"), raw.join("0002/A/0002-A.obj")];
    let list = d.join("scans.txt");
    std::fs::write(&list, scans.iter().map(|s| s.display().to_string() + "\n").collect::<String>()).unwrap();
    let out = d.join("out");
    let args = [list.as_path(), out.as_path(), model.as_path(), template.as_path()];
    let o = task(0, 1, &args, &[("DRY_RUN", "1")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed = String::from_utf8_lossy(&o.stdout);
    assert_eq!(printed.lines().count(), 9, "{printed}");
    assert!(printed.lines().filter(|l| l.contains("find-fit scan")).count() == 3, "{printed}");
    assert!(!out.exists(), "a dry run wrote {}", out.display());
    let t0 = task(0, 2, &args, &[]);
    let e0 = String::from_utf8_lossy(&t0.stderr).into_owned();
    assert!(t0.status.success(), "{e0}");
    assert!(e0.contains("task 0 of 2: 2 scans done, 0 already done, 0 failed"), "{e0}");
    let t1 = task(1, 2, &args, &[]);
    let e1 = String::from_utf8_lossy(&t1.stderr).into_owned();
    assert_eq!(t1.status.code(), Some(1), "{e1}");
    assert!(
        e1.contains("missing.ply failed") && e1.contains("0 scans done, 0 already done, 1 failed"),
        "{e1}"
    );
    for name in ["0001-A", "0002-A"] {
        let m = util::json(
            &std::fs::read_to_string(out.join("measurements").join(format!("{name}.json"))).unwrap(),
        );
        let length = serde_json::to_string(&m).unwrap();
        assert!(length.contains("length"), "{name}: {length}");
        assert!(out.join("fits").join(name).join("fit.ply").is_file());
        assert!(out.join("sliced").join(format!("{name}.ply")).is_file());
    }
    let again = task(0, 2, &args, &[]);
    let e = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success() && e.contains("0 scans done, 2 already done"), "{e}");
    let o = run(Command::new("bash").arg(script()).arg(&list));
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
}

/// A program on PATH, or `None` (with a message) when it is not; under CI a missing
/// program is a failure, since `make test` installs it (`make system-packages`).
fn program(name: &str) -> Option<PathBuf> {
    let found = std::env::var_os("PATH")
        .and_then(|paths| std::env::split_paths(&paths).map(|p| p.join(name)).find(|p| p.is_file()));
    if found.is_none() {
        let why =
            format!("{name} is not installed (make system-packages installs Slurm, munge and GNU parallel)");
        if std::env::var_os("CI").is_some() {
            panic!("CI is set but {why}");
        }
        eprintln!("skipped: {why}");
    }
    found
}

/// A one-node Slurm cluster of this test's own (scripts/slurm/local-cluster.sh), stopped and
/// its state removed when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let script = util::repo().join("scripts/slurm/local-cluster.sh");
        let o = run(Command::new("bash").arg(&script).arg("start").arg(dir));
        assert!(o.status.success(), "local-cluster start: {}", util::stderr(&o));
        let conf = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
        assert!(conf.is_file(), "local-cluster start printed {}", conf.display());
        Cluster { dir: dir.to_path_buf(), conf }
    }

    /// A Slurm client command against this cluster.
    fn client(&self, name: &str) -> Command {
        let mut c = Command::new(name);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    /// Submits the array over `args` (the script's four arguments), its logs in `logs`;
    /// waits, bounded, until it has left the queue and returns the job id and each array
    /// task's exit code (from scontrol: the cluster keeps finished jobs for an hour, and
    /// it has no accounting database for sacct).
    fn array(&self, logs: &Path, args: &[&Path], env: &[(&str, &str)]) -> (String, Vec<(usize, i32)>) {
        std::fs::create_dir_all(logs).unwrap();
        let mut c = self.client("sbatch");
        c.args(["--parsable", "--array=0-3"]).arg(format!("--chdir={}", logs.display())).arg(script());
        c.args(args).env("BIN", tools());
        for (k, v) in env {
            c.env(k, v);
        }
        let o = run(&mut c);
        assert!(o.status.success(), "sbatch: {}", util::stderr(&o));
        let job = String::from_utf8_lossy(&o.stdout).trim().split(';').next().unwrap().to_string();
        let start = std::time::Instant::now();
        loop {
            let q = run(self.client("squeue").args(["-h", "-j", &job, "-o", "%i %T"]));
            let queued = String::from_utf8_lossy(&q.stdout).into_owned();
            if q.status.success() && queued.trim().is_empty() {
                break;
            }
            assert!(
                start.elapsed() < std::time::Duration::from_secs(900),
                "the array {job} is still queued after 15 minutes: {queued}"
            );
            std::thread::sleep(std::time::Duration::from_millis(500));
        }
        let o = run(self.client("scontrol").args(["show", "job", "-o", &job]));
        assert!(o.status.success(), "scontrol: {}", util::stderr(&o));
        let mut codes: Vec<(usize, i32)> = String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|line| {
                let field = |key: &str| {
                    line.split_whitespace()
                        .find_map(|w| w.strip_prefix(key))
                        .unwrap_or_else(|| panic!("no {key} in {line}"))
                        .to_string()
                };
                let task = field("ArrayTaskId=").parse().unwrap();
                let code = field("ExitCode=").split(':').next().unwrap().parse().unwrap();
                (task, code)
            })
            .collect();
        codes.sort();
        (job, codes)
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let script = util::repo().join("scripts/slurm/local-cluster.sh");
        let o = run(Command::new("bash").arg(&script).arg("stop").arg(&self.dir));
        if !o.status.success() {
            eprintln!("local-cluster stop: {}", util::stderr(&o));
        }
    }
}

/// Every process whose command line names `dir` (the cluster's daemons and job steps).
fn processes_naming(dir: &Path) -> Vec<String> {
    let needle = dir.display().to_string();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| {
            let e = e.ok()?;
            e.file_name().to_str()?.parse::<u32>().ok()?;
            let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            cmd.contains(&needle).then_some(cmd)
        })
        .collect()
}

/// Every file under `dir` (relative paths, sorted) but find-fit's report.json, whose timing
/// and paths differ from run to run.
fn outputs(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, at: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(at).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else if p.file_name().unwrap() != "report.json" {
                out.push(p.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// Asserts that the script's outputs in `out` (sliced/, fits/, measurements/) are byte for
/// byte make's in `made` (sliced/NAME.ply; fits/NAME/… and fits/NAME/measurements.json) for
/// each scan `names`.
fn same_as_make(how: &str, out: &Path, made: &Path, names: &[&str]) {
    for name in names {
        let pairs = std::iter::once((
            made.join("sliced").join(format!("{name}.ply")),
            out.join("sliced").join(format!("{name}.ply")),
        ))
        .chain(std::iter::once((
            made.join("fits").join(name).join("measurements.json"),
            out.join("measurements").join(format!("{name}.json")),
        )))
        .chain(
            outputs(&made.join("fits").join(name))
                .into_iter()
                .filter(|p| p != Path::new("measurements.json"))
                .map(|p| (made.join("fits").join(name).join(&p), out.join("fits").join(name).join(&p))),
        );
        let mut compared = 0;
        for (a, b) in pairs {
            let (x, y) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap_or_default());
            if a.extension().is_some_and(|e| e == "json") {
                // find-measure names the file it measured: the one difference between layouts.
                let strip = |bytes: &[u8]| {
                    let mut v: serde_json::Value = serde_json::from_slice(bytes).unwrap_or_default();
                    v.as_object_mut().map(|o| o.remove("file"));
                    v
                };
                assert!(
                    strip(&x) == strip(&y) && strip(&x).is_object(),
                    "{how}: {} differs from make's {}",
                    b.display(),
                    a.display()
                );
            } else {
                assert!(x == y, "{how}: {} differs from make's {}", b.display(), a.display());
            }
            compared += 1;
        }
        assert!(compared >= 8, "{how}: only {compared} files of {name} compared");
    }
}

/// The job array on a real Slurm (slurmctld and slurmd from Debian's packages, one node
/// on the loopback address, started and stopped by this test), and the same script under
/// GNU parallel and `xargs -P`, over find-synth scans of four scanner conventions and one
/// broken file: every good scan sliced, fitted and measured, byte for byte what `make -j2
/// slice fit-scans` makes of the same folder; the broken scan named in its task's log and
/// that task's exit code 1 (parallel and xargs report the failure too); a resubmission once
/// the scan is fixed does only that scan; nothing of the cluster left running afterwards.
#[test]
fn slurm_array_on_a_real_slurm_matches_make_parallel_and_xargs() {
    let (Some(_), Some(_), Some(_), Some(_)) =
        (program("slurmctld"), program("slurmd"), program("munged"), program("parallel"))
    else {
        return;
    };
    let dir = tempdir();
    let d = dir.path();
    let Some((model, template)) = util::demo_model(d) else { return };
    // Four conventions, one foot each, in one flat folder (each OBJ, MTL and texture renamed
    // together), then a broken PLY.
    let scans = d.join("scans");
    std::fs::create_dir_all(&scans).unwrap();
    let kinds = ["shin", "standing", "standing-closed", "flat-cut"];
    for (i, kind) in kinds.iter().enumerate() {
        let raw = d.join("raw").join(kind);
        run_ok(bin("find-synth").arg("-o").arg(&raw).args(util::synth_args(1, 1, 4000, 32)).args([
            "--scanner",
            kind,
            "--placement",
            "any",
            "--seed",
            &(20 + i).to_string(),
        ]));
        let from = raw.join("0001/A");
        let obj = std::fs::read_to_string(from.join("0001-A.obj")).unwrap();
        let obj: String = obj
            .lines()
            .map(|l| if l.starts_with("mtllib ") { format!("mtllib {kind}.mtl\n") } else { format!("{l}\n") })
            .collect();
        std::fs::write(scans.join(format!("{kind}.obj")), obj).unwrap();
        let mtl = std::fs::read_to_string(from.join("0001-A.mtl"))
            .unwrap()
            .replace("0001-A.png", &format!("{kind}.png"));
        std::fs::write(scans.join(format!("{kind}.mtl")), mtl).unwrap();
        std::fs::copy(from.join("0001-A.png"), scans.join(format!("{kind}.png"))).unwrap();
    }
    let broken = scans.join("broken.ply");
    std::fs::write(&broken, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n0.1\n")
        .unwrap();
    // Task k of 4 takes lines k and k + 4: task 0 shin and flat-cut, task 1 the broken file.
    let order = ["shin", "broken", "standing", "standing-closed", "flat-cut"];
    let list = d.join("scans.txt");
    let path = |n: &str| if n == "broken" { broken.clone() } else { scans.join(format!("{n}.obj")) };
    std::fs::write(&list, order.iter().map(|n| path(n).display().to_string() + "\n").collect::<String>())
        .unwrap();
    let fit_flags = "--steps 10 --samples 400 --register-steps 20";

    // make, as docs/scale-out.md runs it on one machine.
    let made = d.join("make");
    let o = run(Command::new("make")
        .arg("-C")
        .arg(util::repo())
        .args(["-k", "-j2", "slice", "fit-scans"])
        .arg(format!("BIN={}", tools().display()))
        .arg(format!("SCANS_IN={}", scans.display()))
        .arg(format!("SCANS_OUT={}", made.join("sliced").display()))
        .arg(format!("SCANFITS_OUT={}", made.join("fits").display()))
        .arg(format!("MODEL={}", model.display()))
        .arg(format!("FIT_TEMPLATE={}", template.display()))
        .arg(format!("SCANFIT_FLAGS={fit_flags}")));
    let e = util::stderr(&o);
    assert_eq!(o.status.code(), Some(2), "make -k fails on the broken scan only: {e}");
    assert!(e.contains("broken.ply"), "{e}");
    let good = ["shin", "standing", "standing-closed", "flat-cut"];
    for name in good {
        assert!(
            made.join("fits").join(name).join("measurements.json").is_file(),
            "make did not measure {name}: {e}"
        );
    }

    let args_for = |out: &Path| -> Vec<PathBuf> {
        vec![list.clone(), out.to_path_buf(), model.clone(), template.clone()]
    };
    // GNU parallel and xargs -P, two tasks at a time, each task told its index.
    let par = d.join("parallel");
    let a = args_for(&par);
    let o = run(Command::new("parallel")
        .args(["-j2", "--halt", "never"])
        .arg(format!(
            "SLURM_ARRAY_TASK_ID={{}} SLURM_ARRAY_TASK_COUNT=4 bash {} {} {} {} {}",
            script().display(),
            a[0].display(),
            a[1].display(),
            a[2].display(),
            a[3].display()
        ))
        .args([":::", "0", "1", "2", "3"])
        .env("BIN", tools())
        .env("FIT_FLAGS", fit_flags));
    let e = util::stderr(&o);
    assert_eq!(o.status.code(), Some(1), "parallel counts one failed task: {e}");
    assert!(e.contains("broken.ply failed (task 1)"), "{e}");
    same_as_make("parallel", &par, &made, &good);
    let xa = d.join("xargs");
    let a = args_for(&xa);
    let mut c = Command::new("xargs");
    c.args(["-P2", "-I{}", "env", "SLURM_ARRAY_TASK_ID={}", "SLURM_ARRAY_TASK_COUNT=4", "bash"])
        .arg(script());
    c.args(&a).env("BIN", tools()).env("FIT_FLAGS", fit_flags).stdin(std::process::Stdio::piped());
    let mut child =
        c.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    {
        use std::io::Write;
        child.stdin.take().unwrap().write_all(b"0\n1\n2\n3\n").unwrap();
    }
    let o = child.wait_with_output().unwrap();
    let e = util::stderr(&o);
    assert_eq!(o.status.code(), Some(123), "xargs reports a failed task: {e}");
    assert!(e.contains("broken.ply failed (task 1)"), "{e}");
    same_as_make("xargs -P", &xa, &made, &good);

    // The array on a real Slurm.
    let cluster = Cluster::start(&d.join("cluster"));
    // A second cluster in the same folder is refused, naming the way out; the first runs on.
    let o = run(Command::new("bash")
        .arg(util::repo().join("scripts/slurm/local-cluster.sh"))
        .arg("start")
        .arg(&cluster.dir));
    let e = util::stderr(&o);
    assert!(o.status.code() == Some(1) && e.contains("exists: stop that cluster first"), "{e}");
    let slurm = d.join("slurm");
    let a = args_for(&slurm);
    let refs: Vec<&Path> = a.iter().map(|p| p.as_path()).collect();
    let logs = d.join("logs");
    let (job, codes) = cluster.array(&logs, &refs, &[("FIT_FLAGS", fit_flags)]);
    assert_eq!(codes, vec![(0, 0), (1, 1), (2, 0), (3, 0)], "the array's exit codes");
    let log = |job: &str, k: usize| {
        std::fs::read_to_string(logs.join(format!("find-scans-{job}_{k}.log"))).unwrap()
    };
    let l1 = log(&job, 1);
    assert!(
        l1.contains("broken.ply failed (task 1)") && l1.contains("0 scans done, 0 already done, 1 failed"),
        "{l1}"
    );
    assert!(log(&job, 0).contains("task 0 of 4: 2 scans done"), "{}", log(&job, 0));
    same_as_make("the Slurm array", &slurm, &made, &good);
    // The broken scan fixed (a good scan in its place), the array submitted again: only it runs.
    std::fs::remove_file(&broken).unwrap();
    let fixed = scans.join("broken.obj");
    std::fs::copy(scans.join("shin.obj"), &fixed).unwrap();
    let listed = std::fs::read_to_string(&list)
        .unwrap()
        .replace(&broken.display().to_string(), &fixed.display().to_string());
    std::fs::write(&list, listed).unwrap();
    let (again, codes) = cluster.array(&logs, &refs, &[("FIT_FLAGS", fit_flags)]);
    assert_eq!(codes, vec![(0, 0), (1, 0), (2, 0), (3, 0)], "the resubmission's exit codes");
    let l1 = log(&again, 1);
    assert!(l1.contains("task 1 of 4: 1 scans done, 0 already done, 0 failed"), "{l1}");
    for (k, n) in [(0, 2), (2, 1), (3, 1)] {
        let l = log(&again, k);
        assert!(l.contains(&format!("task {k} of 4: 0 scans done, {n} already done, 0 failed")), "{l}");
    }
    assert!(slurm.join("measurements/broken.json").is_file());
    let state = cluster.dir.clone();
    drop(cluster);
    assert!(!state.exists(), "the cluster's state {} is left", state.display());
    let left = processes_naming(&state);
    assert!(left.is_empty(), "still running after the cluster stopped: {left:?}");
}
