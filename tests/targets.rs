//! Issue 43's data-loss cases: what the tools do with the targets they are told to write.
//! A device, a FIFO or a link to one is written into, never replaced; a link to a file has
//! its file replaced and stays a link; `--force` on a folder output replaces only the
//! tool's own marked output, never the user's files, the current folder or the home
//! folder; an output naming an input or another output (through links, `..`, hard links)
//! is refused before any work; outputs get normal permissions and keep a replaced file's.
//! Every refusal exits with its status and one line starting with the tool's name, and
//! leaves the user's files byte-identical. The real `/dev` is never at stake: run as root
//! (who could replace `/dev/null` were the tools wrong), the tests make their own null and
//! full devices in the temporary folder with `mknod`; run as anyone else they write through
//! links to `/dev/null` and `/dev/full`, which a wrong tool could not replace.

use crate::util::{bin, run, run_ok, stderr, tempdir};
use std::collections::BTreeMap;
use std::fs;
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Every entry under `root` (relative path → its kind and, for files, bytes; links not
/// followed), so that "byte-identical afterwards" covers links and special files too.
fn snapshot(root: &Path) -> BTreeMap<PathBuf, (String, Vec<u8>)> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            let t = e.file_type().unwrap();
            let rel = p.strip_prefix(root).unwrap().to_path_buf();
            let entry = if t.is_symlink() {
                ("link".into(), fs::read_link(&p).unwrap().into_os_string().into_encoded_bytes())
            } else if t.is_dir() {
                stack.push(p.clone());
                ("dir".into(), Vec::new())
            } else if t.is_file() {
                ("file".into(), fs::read(&p).unwrap())
            } else {
                (format!("{t:?}"), Vec::new())
            };
            out.insert(rel, entry);
        }
    }
    out
}

/// Asserts a refusal: exit `code`, one line starting with `tool: ` that holds each of
/// `words`.
fn refused(o: &Output, tool: &str, code: i32, words: &[&str], what: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{what}: {err}");
    assert_eq!(err.lines().count(), 1, "{what}: one line expected: {err}");
    assert!(err.starts_with(&format!("{tool}: ")), "{what}: {err}");
    for w in words {
        assert!(err.contains(w), "{what}: no {w:?} in: {err}");
    }
}

/// A small foot mesh at `path` (find-shapes).
fn foot(path: &Path, faces: usize) {
    run_ok(bin("find-shapes").args(["foot", "--faces", &faces.to_string(), "-o"]).arg(path));
}

fn resample(input: &Path, output: &Path) -> Command {
    let mut c = bin("find-template-resample");
    c.arg(input).arg("-o").arg(output).args(["--faces", "500", "-q"]);
    c
}

/// A null (`minor` 3) or full (7) character device to write to: as root one made in `dir`
/// (a regression that replaced it would replace only that), else `/dev/null` or `/dev/full`.
/// `None`, with a message, as root where `dir`'s file system refuses devices (`nodev`).
fn device(dir: &Path, minor: u32) -> Option<PathBuf> {
    let name = if minor == 3 { "null" } else { "full" };
    if !is_root() {
        return Some(Path::new("/dev").join(name));
    }
    let node = dir.join(format!("dev-{name}"));
    if !node.exists() {
        let o = run(Command::new("mknod").arg(&node).args(["c", "1", &minor.to_string()]));
        assert!(o.status.success(), "mknod: {}", stderr(&o));
    }
    if let Err(e) = fs::OpenOptions::new().write(true).open(&node) {
        eprintln!("skipped: the temporary folder's file system refuses device nodes ({e}); as root the tests never write to /dev itself");
        return None;
    }
    Some(node)
}

fn is_char_device(p: &Path) -> bool {
    fs::metadata(p).unwrap().file_type().is_char_device()
}

/// `mkfifo PATH` (the coreutils command: the tests use no libc).
fn mkfifo(path: &Path) {
    let o = run(Command::new("mkfifo").arg(path));
    assert!(o.status.success(), "mkfifo: {}", stderr(&o));
}

/// Reads a FIFO to its end on a thread (the writer's open blocks until a reader is there).
fn read_fifo(path: &Path) -> Fifo {
    let p = path.to_path_buf();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || tx.send(fs::read(p).unwrap()));
    Fifo(rx)
}

/// What a FIFO's reader got.
struct Fifo(std::sync::mpsc::Receiver<Vec<u8>>);

impl Fifo {
    /// The bytes read, or a failure (not a hang) when no writer came: a writer that replaced
    /// the FIFO instead of opening it leaves the reader waiting for ever.
    fn join(self) -> std::result::Result<Vec<u8>, String> {
        self.0
            .recv_timeout(std::time::Duration::from_secs(30))
            .map_err(|_| "nothing was written into the FIFO".into())
    }
}

#[test]
fn a_fifo_output_is_written_into_and_stays_a_fifo() {
    let dir = tempdir();
    let d = dir.path();
    let input = d.join("foot.ply");
    foot(&input, 2000);
    let reference = d.join("reference.ply");
    run_ok(&mut resample(&input, &reference));
    let fifo = d.join("pipe.ply");
    mkfifo(&fifo);
    let reader = read_fifo(&fifo);
    run_ok(&mut resample(&input, &fifo));
    assert_eq!(reader.join().unwrap(), fs::read(&reference).unwrap(), "the FIFO's reader got the mesh");
    assert!(fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo(), "the FIFO was replaced");
    // A link to the FIFO, and find-register's parameters (no JSON sidecar beside a FIFO).
    let link = d.join("link.ply");
    std::os::unix::fs::symlink(&fifo, &link).unwrap();
    let reader = read_fifo(&fifo);
    run_ok(&mut resample(&input, &link));
    assert_eq!(reader.join().unwrap(), fs::read(&reference).unwrap());
    let params = d.join("params.npy");
    mkfifo(&params);
    let reader = read_fifo(&params);
    run_ok(
        bin("find-register")
            .arg("-t")
            .arg(&reference)
            .arg("--scan")
            .arg(&input)
            .arg("-o")
            .arg(&params)
            .args(["--steps", "5", "--init-candidates", "1", "--samples", "200", "-q"]),
    );
    let npy = reader.join().unwrap();
    assert!(npy.starts_with(b"\x93NUMPY") && npy.len() > 36, "9 float32 parameters in an NPY");
    assert!(fs::symlink_metadata(&params).unwrap().file_type().is_fifo());
    assert!(fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
    let names: Vec<String> =
        fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert!(!names.iter().any(|n| n.starts_with('.') || n == "params.json"), "left beside: {names:?}");
}

#[test]
fn a_link_to_dev_null_stays_a_device_and_dev_full_fails_with_exit_1() {
    let dir = tempdir();
    let d = dir.path();
    let input = d.join("foot.ply");
    foot(&input, 2000);
    let null = d.join("null.ply");
    let Some(dev_null) = device(d, 3) else { return };
    std::os::unix::fs::symlink(&dev_null, &null).unwrap();
    run_ok(&mut resample(&input, &null));
    assert!(is_char_device(&dev_null), "{} is no longer a device", dev_null.display());
    assert!(fs::symlink_metadata(&null).unwrap().file_type().is_symlink(), "the link was replaced");
    // An OBJ with a texture would put its MTL and PNG beside it: not beside a device. And
    // --sidecars has nowhere to go (a usage error, as for stdout).
    let o = run(resample(&input, &null).arg("--sidecars"));
    refused(&o, "find-template-resample", 2, &["--sidecars"], "--sidecars beside a device");
    // /dev/full through a link (were the link followed wrongly, the link would be replaced,
    // not the device): "no space left", exit 1, and nothing left beside it.
    let link = d.join("full.ply");
    let Some(dev_full) = device(d, 7) else { return };
    std::os::unix::fs::symlink(&dev_full, &link).unwrap();
    let before = snapshot(d);
    let o = run(&mut resample(&input, &link));
    refused(&o, "find-template-resample", 1, &["full.ply", "No space left"], "a link to /dev/full");
    assert!(is_char_device(&dev_full), "{} is no longer a device", dev_full.display());
    assert_eq!(snapshot(d), before, "a failed write to a device left something behind");
    // A link into /proc, as /dev/stdout is: written into (here the pipe of stdout).
    let stdout = d.join("stdout.ply");
    std::os::unix::fs::symlink("/proc/self/fd/1", &stdout).unwrap();
    let reference = d.join("reference.ply");
    run_ok(&mut resample(&input, &reference));
    let o = run_ok(&mut resample(&input, &stdout));
    assert_eq!(o.stdout, fs::read(&reference).unwrap(), "the mesh went to stdout");
    assert!(fs::symlink_metadata(&stdout).unwrap().file_type().is_symlink(), "the /proc link was replaced");
}

/// A textured OBJ written over a folder (`-o out.obj` where out.obj is a folder) is refused,
/// exit 1 naming it, and leaves nothing behind: not the MTL and PNG that would have gone
/// beside it, not a temporary, and the folder as it was.
#[test]
fn a_textured_obj_over_a_folder_leaves_no_mtl_or_png_behind() {
    let dir = tempdir();
    let d = dir.path();
    run_ok(&mut synth(&d.join("raw")));
    let scan = d.join("raw/0001/A/0001-A.obj");
    assert!(fs::read_to_string(&scan).unwrap().contains("mtllib"), "the input is textured");
    let out = d.join("out");
    fs::create_dir_all(out.join("out.obj")).unwrap();
    fs::write(out.join("out.obj/kept.txt"), "mine").unwrap();
    let before = snapshot(&out);
    let o = run(&mut resample(&scan, &out.join("out.obj")));
    refused(&o, "find-template-resample", 1, &["out.obj"], "a textured OBJ over a folder");
    assert_eq!(snapshot(&out), before, "a refused textured write left something behind");
    // The same write to a free name puts all three there.
    run_ok(&mut resample(&scan, &out.join("free.obj")));
    for f in ["free.obj", "free.mtl", "free.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
}

/// The real user id: `id -u` (the tests use no libc).
fn is_root() -> bool {
    let o = run(Command::new("id").arg("-u"));
    String::from_utf8_lossy(&o.stdout).trim() == "0"
}

#[test]
fn a_device_node_is_written_into_not_replaced() {
    if !is_root() {
        eprintln!(
            "skipped: making a device node (mknod) needs root; the FIFO and /dev/null tests cover the rest"
        );
        return;
    }
    let dir = tempdir();
    let d = dir.path();
    let input = d.join("foot.ply");
    foot(&input, 2000);
    // A second /dev/null (character device 1:3) and /dev/full (1:7) inside the temporary
    // folder.
    let (Some(node), Some(full)) = (device(d, 3), device(d, 7)) else { return };
    let before = snapshot(d);
    let o = run(resample(&input, &full).args(["--output-format", "ply"]));
    refused(&o, "find-template-resample", 1, &["full", "No space left"], "a full device");
    assert!(is_char_device(&full), "the full device node was replaced");
    for extra in [&["--output-format", "ply"][..], &["--output-format", "obj"], &["--output-format", "stl"]] {
        let o = run(resample(&input, &node).args(extra).args(["--map"]).arg(&node));
        // The mesh and --map both to the device: nothing is lost writing a device twice.
        assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
        assert!(is_char_device(&node), "{extra:?}: the device node was replaced");
    }
    run_ok(bin("find-slice").arg(&input).arg("-o").arg(&node).args(["--output-format", "ply"]));
    let o = run(bin("find-slice").arg(&input).arg("-o").arg(d.join("s.ply")).arg("--transform").arg(&node));
    refused(&o, "find-slice", 2, &["--transform", "device"], "--transform to a device");
    assert!(is_char_device(&node));
    let mut after = snapshot(d);
    after.remove(Path::new("s.ply"));
    assert_eq!(after, before, "something was written beside the device node");
}

#[test]
fn a_link_to_a_file_replaces_the_file_and_keeps_the_link() {
    let dir = tempdir();
    let d = dir.path();
    let input = d.join("foot.ply");
    foot(&input, 2000);
    let reference = d.join("reference.ply");
    run_ok(&mut resample(&input, &reference));
    fs::create_dir(d.join("real")).unwrap();
    let file = d.join("real/mesh.ply");
    fs::write(&file, "old").unwrap();
    let link = d.join("link.ply");
    std::os::unix::fs::symlink("real/mesh.ply", &link).unwrap();
    // A chain of two links, and one that dangles (its file is created where it points).
    let chain = d.join("chain.ply");
    std::os::unix::fs::symlink(&link, &chain).unwrap();
    let dangling = d.join("dangling.ply");
    std::os::unix::fs::symlink("real/new.ply", &dangling).unwrap();
    for (target, file) in [(&link, &file), (&chain, &file), (&dangling, &d.join("real/new.ply"))] {
        run_ok(&mut resample(&input, target));
        assert!(fs::symlink_metadata(target).unwrap().file_type().is_symlink(), "{}", target.display());
        assert_eq!(fs::read(file).unwrap(), fs::read(&reference).unwrap(), "{}", target.display());
    }
    assert_eq!(fs::read_link(&link).unwrap(), Path::new("real/mesh.ply"));
    let hidden: Vec<_> = fs::read_dir(d.join("real"))
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "temporaries left: {hidden:?}");
}

/// Runs `cmd` under `umask` (through sh: std's Command has no umask).
fn with_umask(umask: &str, cmd: &Command) -> Output {
    let mut sh = Command::new("sh");
    sh.arg("-c")
        .arg(format!("umask {umask} && exec \"$0\" \"$@\""))
        .arg(cmd.get_program())
        .args(cmd.get_args());
    sh.env_remove("RUST_BACKTRACE");
    run(&mut sh)
}

fn mode(p: &Path) -> u32 {
    fs::metadata(p).unwrap().permissions().mode() & 0o7777
}

#[test]
fn new_outputs_follow_the_umask_and_replaced_ones_keep_their_mode() {
    let dir = tempdir();
    let d = dir.path();
    let input = d.join("foot.ply");
    foot(&input, 2000);
    let out = d.join("out.ply");
    for (umask, want) in [("000", 0o666), ("027", 0o640)] {
        let _ = fs::remove_file(&out);
        let o = with_umask(umask, &resample(&input, &out));
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(mode(&out), want, "umask {umask}");
    }
    // A private output stays private when rewritten, whatever the umask.
    fs::set_permissions(&out, fs::Permissions::from_mode(0o600)).unwrap();
    let o = with_umask("000", &resample(&input, &out));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(mode(&out), 0o600, "a rewritten 0600 output");
    // safetensors writes its own 0600 file: weights.safetensors gets the umask's mode too.
    let Some(data) = crate::util::shared_data() else { return };
    let demo = data.join("find-demo-model");
    let model = d.join("model");
    let mut import = bin("find-train");
    import.arg("import-onnx").arg(demo.join("model.onnx")).arg("-t").arg(demo.join("template.obj"));
    import.arg("-o").arg(&model).arg("-q");
    let o = with_umask("000", &import);
    assert!(o.status.success(), "{}", stderr(&o));
    for name in ["weights.safetensors", "config.json", "template.json"] {
        assert_eq!(mode(&model.join(name)), 0o666, "{name} under umask 000");
    }
}

/// find-synth's flags for a one-scan dataset, quiet.
fn synth(out: &Path) -> Command {
    let mut c = bin("find-synth");
    c.arg("-o").arg(out).args(crate::util::one_scan_synth_args(16));
    c
}

#[test]
fn force_replaces_only_a_folder_of_the_tools_own_output() {
    let dir = tempdir();
    let d = dir.path();
    // Someone's folder: --force refuses it, and leaves every file as it was.
    let mine = d.join("mine");
    fs::create_dir_all(mine.join("sub")).unwrap();
    fs::write(mine.join("keep.txt"), "keep").unwrap();
    fs::write(mine.join("sub/also.txt"), "also").unwrap();
    let before = snapshot(d);
    let o = run(synth(&mine).arg("--force"));
    refused(&o, "find-synth", 1, &["mine", "did not write"], "--force over someone's folder");
    // Nor through the other folder outputs that --force replaces (refused before any work:
    // the inputs named here do not even exist).
    let o = run(bin("find-train")
        .args(["pca", "--data", "no-data", "-t", "no-template.ply", "-o"])
        .arg(&mine)
        .arg("--force"));
    refused(&o, "find-train", 1, &["mine", "find-train pca did not write"], "find-train pca --force");
    let o = run(bin("find-parts")
        .args(["build", "--model", "no-model", "-t", "no-template.ply", "-o"])
        .arg(&mine)
        .arg("--force"));
    refused(&o, "find-parts", 1, &["mine", "find-parts build did not write"], "find-parts build --force");
    // From inside the folder, or with it as the home folder: refused whatever it holds.
    let o = run(synth(Path::new("..")).arg("--force").current_dir(mine.join("sub")));
    refused(&o, "find-synth", 1, &["current folder"], "-o .. from inside it");
    let o = run(synth(Path::new(".")).arg("--force").current_dir(mine.join("sub")));
    refused(&o, "find-synth", 1, &["current folder"], "-o . (the current folder)");
    let o = run(synth(&mine).arg("--force").env("HOME", &mine));
    refused(&o, "find-synth", 1, &["home folder"], "-o ~");
    let o = run(synth(Path::new("/")).arg("--force"));
    refused(&o, "find-synth", 1, &["root folder"], "-o /");
    assert_eq!(snapshot(d), before, "a refused --force changed the user's files");

    // An empty folder is used; the tool's own output is replaced with --force, and only then.
    let ds = d.join("ds");
    fs::create_dir(&ds).unwrap();
    run_ok(&mut synth(&ds));
    assert!(ds.join(find::io::folder::MARKER).is_file(), "no marker in the dataset");
    let o = run(&mut synth(&ds));
    refused(&o, "find-synth", 1, &["earlier output", "--force"], "its own output without --force");
    run_ok(synth(&ds).arg("--force"));
    // A file added to it by hand makes it someone's again.
    fs::write(ds.join("0001/notes.txt"), "mine").unwrap();
    let before = snapshot(d);
    let o = run(synth(&ds).arg("--force"));
    refused(&o, "find-synth", 1, &["notes.txt", "did not write"], "a file added by hand");
    assert_eq!(snapshot(d), before);
    fs::remove_file(ds.join("0001/notes.txt")).unwrap();
    // A dataset written before markers existed is recognised by its layout.
    fs::remove_file(ds.join(find::io::folder::MARKER)).unwrap();
    let o = run(synth(&ds).arg("--force"));
    assert!(o.status.success(), "a dataset without a marker: {}", stderr(&o));
    // And so are PCA and parts folders of before: they pass the folder check (and then
    // fail on the missing template, after it).
    let pca = d.join("pca");
    fs::create_dir(&pca).unwrap();
    for f in ["pca.json", "mean.npy", "components.npy", "stddev.npy", "template.ply"] {
        fs::write(pca.join(f), "old").unwrap();
    }
    let o = run(bin("find-train")
        .args(["pca", "--data", "no-data", "-t", "no-template.ply", "-o"])
        .arg(&pca)
        .arg("--force"));
    refused(&o, "find-train", 1, &["no-template.ply"], "an old PCA folder");
    let parts = d.join("parts");
    fs::create_dir(&parts).unwrap();
    fs::write(parts.join("parts.json"), r#"{"format": "find-parts"}"#).unwrap();
    fs::write(parts.join("network.safetensors"), "old").unwrap();
    let o = run(bin("find-parts")
        .args(["build", "--model", "no-model", "-t", "no-template.ply", "-o"])
        .arg(&parts)
        .arg("--force"));
    refused(&o, "find-parts", 1, &["no-model"], "an old parts folder");
    fs::write(parts.join("keep.txt"), "mine").unwrap();
    let o = run(bin("find-parts")
        .args(["build", "--model", "no-model", "-t", "no-template.ply", "-o"])
        .arg(&parts)
        .arg("--force"));
    refused(&o, "find-parts", 1, &["keep.txt", "did not write"], "an old parts folder with a file added");
}

/// One case of an output naming an input or another output: the tool, its arguments
/// (relative to the test folder), and the two flags the refusal must name.
struct Clash {
    tool: &'static str,
    args: Vec<String>,
    flags: [&'static str; 2],
}

fn clash(tool: &'static str, args: &str, flags: [&'static str; 2]) -> Clash {
    Clash { tool, args: args.split_whitespace().map(String::from).collect(), flags }
}

#[test]
fn an_output_over_an_input_or_another_output_is_refused_before_any_work() {
    let dir = tempdir();
    let d = dir.path();
    foot(&d.join("a.ply"), 2000);
    foot(&d.join("t.ply"), 1000);
    fs::create_dir(d.join("S")).unwrap();
    foot(&d.join("S/s1.ply"), 800);
    foot(&d.join("S/s2.ply"), 600);
    fs::copy(d.join("a.ply"), d.join("S/s.ply")).unwrap();
    fs::hard_link(d.join("a.ply"), d.join("hard.ply")).unwrap();
    std::os::unix::fs::symlink("a.ply", d.join("link.ply")).unwrap();
    for f in ["m.npy", "x.png", "cams.json", "O/fit.ply", "O/masks/000.png", "M/weights.safetensors"] {
        fs::create_dir_all(d.join(f).parent().unwrap()).unwrap();
        fs::write(d.join(f), "an input").unwrap();
    }
    fs::write(d.join("M/latents.json"), "{}").unwrap();
    fs::write(d.join("M/model.onnx"), "an input").unwrap();
    let cases = [
        clash("find-slice", "a.ply -o a.ply --transform a.ply", ["-o", "the input"]),
        clash("find-slice", "a.ply -o b.ply --transform b.ply", ["-o", "--transform"]),
        clash("find-slice", "a.ply -o t.json --transform t.npy", ["-o", "--transform's sidecar"]),
        clash("find-slice", "a.ply -o hard.ply", ["-o", "the input"]),
        clash("find-slice", "link.ply -o ./S/../a.ply", ["-o", "the input"]),
        clash("find-register", "-t t.ply --scans S -o S --registered S", ["--registered", "--scans"]),
        clash("find-register", "-t t.ply --scan S/s.ply -o r.npy --registered S/s.ply", ["--registered", "--scan"]),
        clash("find-register", "-t t.ply --scan a.ply -o r.npy --registered r.json", ["-o's sidecar", "--registered"]),
        clash("find-register", "-t t.ply --params m.npy --registered t.ply", ["--registered", "--template"]),
        clash("find-eval", "a.ply t.ply --errors-ply t.ply", ["--errors-ply", "TRUTH"]),
        clash("find-measure", "a.ply --landmarks-ply a.ply", ["--landmarks-ply", "the input"]),
        clash("find-measure", "a.ply --landmarks-ply l.ply --picture l.ply", ["--landmarks-ply", "--picture"]),
        clash("find-template-resample", "a.ply -o x.ply --map x.ply --faces 100", ["-o", "--map"]),
        clash(
            "find-template-resample",
            "a.ply -o y.ply --faces 100 --write-face-mask cap=f.npy --write-face-mask sole=./f.npy",
            ["--write-face-mask cap", "--write-face-mask sole"],
        ),
        clash("find-template-resample", "a.ply -o y.ply --faces 100 --face-mask cap=m.npy --map m.npy", ["--map", "--face-mask cap"]),
        clash("find-template-resample", "a.ply -o y.ply --faces 100 --sidecars --face-mask cap=y.cap.npy", ["--sidecars", "--face-mask cap"]),
        clash("find-render", "a.ply --views 1 -o x2.png --write-cameras x2.png", ["-o", "--write-cameras"]),
        clash("find-render", "a.ply --views 2 -o v.png --contact-sheet v-001.png", ["-o", "--contact-sheet"]),
        clash("find-render", "a.ply --cameras x.png -o x.png", ["-o", "--cameras"]),
        clash("find-synth", "-o D --preview D/p.png", ["--preview", "-o"]),
        clash("find-synth", "--slice S -o S --force", ["--slice", "-o"]),
        clash("find-train", "sample --model M -t t.ply --mean -o s.ply --contact-sheet s.ply", ["-o", "--contact-sheet"]),
        clash("find-train", "fit --model M --data S -t t.ply -o M", ["-o", "--model"]),
        clash("find-train", "pca --data S -t S/s.ply -o S --force", ["--data", "-o"]),
        clash("find-train", "import-onnx M/model.onnx -t t.ply -o M", ["-o (latents.json)", "latents.json beside"]),
        clash("find-parts", "label --parts M --image x.png --mask m.png -o x.png", ["-o", "--image"]),
        clash("find-fit", "scan --model M -t t.ply --scan O/fit.ply -o O --force", ["-o (fit.ply)", "--scan"]),
        clash("find-fit", "colmap M --masks O/masks --scale 1 -o O --force", ["-o (masks/)", "--masks"]),
        clash(
            "find-fit",
            "images --model M -t t.ply --cameras cams.json --masks O/masks --registration O/shape.npy -o O --force",
            ["-o (shape.npy)", "--registration"],
        ),
    ];
    for c in &cases {
        let before = snapshot(d);
        let o = run(bin(c.tool).args(&c.args).current_dir(d));
        let what = format!("{} {}", c.tool, c.args.join(" "));
        refused(&o, c.tool, 2, &c.flags, &what);
        assert_eq!(snapshot(d), before, "{what}: the files changed");
    }
    // Not a clash: outputs beside the inputs, one device twice (a link to a null device).
    let Some(dev_null) = device(d, 3) else { return };
    std::os::unix::fs::symlink(dev_null, d.join("null.ply")).unwrap();
    let ok = [
        (
            "find-register",
            "-t t.ply --scans S -o S --steps 2 --init-candidates 1 --samples 100 --max-distance-mm 1000 -q",
        ),
        ("find-template-resample", "a.ply -o null.ply --map null.ply --faces 100 -q"),
    ];
    for (tool, args) in ok {
        let o = run(bin(tool).args(args.split_whitespace()).current_dir(d));
        assert!(o.status.success(), "{tool} {args}: {}", stderr(&o));
    }
}

#[test]
fn find_fit_refuses_a_file_as_its_output_folder_before_the_fit() {
    let dir = tempdir();
    let d = dir.path();
    let file = d.join("fit-here");
    fs::write(&file, "my file").unwrap();
    // The model does not exist: had the fit started, that would be the error.
    let runs = [
        vec!["scan", "--model", "no-model", "-t", "no-t.ply", "--scan", "no-scan.ply", "-o"],
        vec!["images", "--model", "no-model", "-t", "no-t.ply", "--cameras", "c.json", "--masks", "m", "-o"],
        vec!["colmap", "no-model", "--scale", "1", "-o"],
    ];
    for args in runs {
        let o = run(bin("find-fit").args(&args).arg(&file).current_dir(d));
        refused(&o, "find-fit", 1, &["fit-here", "not a folder"], args[0]);
        assert_eq!(fs::read(&file).unwrap(), b"my file");
    }
}

/// Two runs writing the same mesh and map at once leave one run's pair, never a mesh of
/// one and a map of the other (issue 43's item 11: 4 of 20 rounds had mixed them). The
/// runs ask for different face counts, so the map's rows (one per output vertex) tell
/// which run wrote it. (Without the lock every round mixes them.)
#[test]
fn two_runs_writing_one_mesh_and_map_at_once_leave_one_runs_pair() {
    let dir = tempdir();
    let input = dir.path().join("foot.ply");
    foot(&input, 8000);
    let (mesh, map) = (dir.path().join("m.ply"), dir.path().join("m.npy"));
    let start = |faces: &str, pause: &str| {
        let mut c = bin("find-template-resample");
        c.arg(&input).arg("-o").arg(&mesh).arg("--map").arg(&map).args(["--faces", faces, "-q"]);
        // The first run pauses between its renames, so the second, started 0.3 s later,
        // commits in the middle of the first's commit unless the lock holds it.
        c.env("FIND_DEBUG_COMMIT_PAUSE_MS", pause);
        c.stderr(std::process::Stdio::piped()).spawn().unwrap()
    };
    for round in 0..3 {
        let a = start("600", "700");
        std::thread::sleep(std::time::Duration::from_millis(300));
        let b = start("900", "0");
        for child in [a, b] {
            let o = child.wait_with_output().unwrap();
            assert!(o.status.success(), "round {round}: {}", stderr(&o));
        }
        let vertices = find::io::read_mesh(&mesh).unwrap().vertex_count();
        let rows = find::io::read_npy(&map).unwrap().shape[0];
        assert_eq!(
            rows, vertices,
            "round {round}: a map of {rows} rows beside a mesh of {vertices} vertices"
        );
    }
    let left: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 3, "no temporaries left: {left:?}");
}

/// The files of the folder open as `dir` (a descriptor held, so that a folder swapped away
/// while it is read is still the one read): name → bytes, or `None` when a file went
/// missing under the reader (the old folder being deleted after a swap).
fn read_held(dir: &fs::File) -> Option<BTreeMap<String, Vec<u8>>> {
    use std::os::fd::AsRawFd;
    let at = PathBuf::from(format!("/proc/self/fd/{}", dir.as_raw_fd()));
    let mut out = BTreeMap::new();
    for e in fs::read_dir(&at).ok()? {
        let e = e.ok()?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue;
        }
        out.insert(name, fs::read(at.join(e.file_name())).ok()?);
    }
    Some(out)
}

/// A folder of views is swapped in whole: a reader watching it while find-render replaces
/// twelve views sees the old twelve or the new twelve, never some of each, even with the
/// renames of the set slowed to 150 ms apart (`FIND_DEBUG_COMMIT_PAUSE_MS`; renamed one
/// by one, the old and the new would be mixed for over 1.5 s). A folder holding a file of
/// the user's has the views renamed in beside it and keeps that file.
#[test]
fn a_folder_of_views_is_swapped_in_whole() {
    let dir = tempdir();
    let d = dir.path();
    let input = d.join("foot.ply");
    foot(&input, 2000);
    let views = d.join("views");
    let render = |size: &str, pause: &str| {
        let mut c = bin("find-render");
        c.arg(&input).args(["--views", "12", "--size", size, "-o"]).arg(&views);
        c.arg("--contact-sheet").arg(d.join("sheet.png")).arg("-q");
        c.env("FIND_DEBUG_COMMIT_PAUSE_MS", pause);
        c
    };
    run_ok(&mut render("48", "0"));
    let held = || read_held(&fs::File::open(&views).unwrap());
    let old = held().unwrap();
    assert_eq!(old.len(), 12);
    let mut child = render("56", "150").stderr(std::process::Stdio::piped()).spawn().unwrap();
    let mut seen = Vec::new();
    while child.try_wait().unwrap().is_none() {
        // A look with fewer than the twelve names opened the old folder just before the swap
        // and listed it while it was being deleted (under the suite's load, once in a few
        // hundred looks): that folder is no longer at the path, so it is not counted. Views
        // renamed in one by one would show all twelve names, some old and some new.
        if let Some(now) = held().filter(|now| now.len() == old.len()) {
            seen.push(now);
        }
    }
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let new = held().unwrap();
    assert_eq!(new.len(), 12);
    assert!(old.values().zip(new.values()).all(|(a, b)| a != b), "every view changed");
    let mixed = seen.iter().filter(|s| **s != old && **s != new).count();
    assert_eq!(mixed, 0, "{mixed} of {} looks at the folder saw old and new views together", seen.len());
    let left: Vec<_> = fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 3, "the mesh, the views, the sheet and nothing else: {left:?}");
    // A file of the user's in the folder: kept, the views renamed in beside it.
    fs::write(views.join("notes.txt"), "mine").unwrap();
    run_ok(&mut render("48", "0"));
    let now = held().unwrap();
    assert_eq!(now.get("notes.txt").map(|v| v.as_slice()), Some(&b"mine"[..]));
    assert_eq!(now.len(), 13);
    assert!(old.iter().all(|(k, v)| now.get(k) == Some(v)), "the views are the new run's");
}
