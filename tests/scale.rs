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
