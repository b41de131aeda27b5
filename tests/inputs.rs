//! Inputs that are not what they claim to be, through the binaries: COLMAP image names that
//! climb out of the masks' folder, an MTL or a texture that is a FIFO, a device or a folder,
//! `/dev/zero` and `/dev/urandom` as a mesh (a path, a link, stdin), and count flags past
//! their bound. Each is refused with exit 1 (2 for a flag) and one line on stderr that
//! starts with the tool's name and names what is wrong; nothing is written, nothing hangs.

use crate::util::{bin, run, run_guarded, run_ok, stderr, tempdir};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

/// Asserts exit `code` and one line on stderr starting with `tool: ` that holds every one of
/// `needles`.
fn refused(o: &Output, code: i32, tool: &str, needles: &[&str], what: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{what}: {err}");
    assert!(err.starts_with(&format!("{tool}: ")), "{what}: {err}");
    assert_eq!(err.lines().count(), 1, "{what}: {err}");
    for n in needles {
        assert!(err.contains(n), "{what}: '{n}' not in: {err}");
    }
}

/// Exit 1 with a first line on stderr starting with `tool: ` that holds every one of
/// `needles` (find-measure, which reads many meshes, ends with a count of the failures).
fn refused_first(o: &Output, tool: &str, needles: &[&str], what: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{what}: {err}");
    let first = err.lines().next().unwrap_or_default();
    assert!(first.starts_with(&format!("{tool}: ")) && !err.contains("panicked"), "{what}: {err}");
    for n in needles {
        assert!(first.contains(n), "{what}: '{n}' not in: {err}");
    }
}

fn mkfifo(path: &Path) {
    let o = run(Command::new("mkfifo").arg(path));
    assert!(o.status.success(), "mkfifo {}: {}", path.display(), stderr(&o));
}

/// Every file under `root`, relative, sorted.
fn files(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap().filter_map(|e| e.ok()) {
            if e.file_type().unwrap().is_dir() {
                stack.push(e.path());
            } else {
                out.push(e.path().strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

/// `tool args` under a 4 GiB address-space limit (so a regression fails rather than eats
/// the machine's memory), stdin from `stdin`, guarded against hangs.
fn limited(tool: &str, args: &[&str], stdin: Option<&Path>) -> Output {
    let exe = bin(tool).get_program().to_owned();
    let mut cmd = Command::new("sh");
    cmd.arg("-c").arg(format!("ulimit -v {}; exec \"$0\" \"$@\"", 4u64 << 20)).arg(&exe).args(args);
    cmd.env_remove("FIND_STRICT").env_remove("RUST_BACKTRACE");
    if let Some(s) = stdin {
        cmd.stdin(fs::File::open(s).unwrap());
    }
    run_guarded(&mut cmd, Duration::from_secs(60))
}

/// A COLMAP image `NAME` is looked up in the masks' (and photos') folder: an absolute or
/// climbing one is refused with its line, before anything is read or written; one that
/// descends is read. (Before: `/abs/secret.png` was read and copied into masks/000.png.)
#[test]
fn colmap_image_names_never_leave_the_masks_folder() {
    let dir = tempdir();
    let base = dir.path();
    let (model, masks, away) = (base.join("sparse"), base.join("masks"), base.join("away"));
    for d in [&model, &masks.join("sub"), &away] {
        fs::create_dir_all(d).unwrap();
    }
    let mask: Vec<u8> = (0..100 * 80).map(|i| if (30..70).contains(&(i % 100)) { 255 } else { 0 }).collect();
    find::render::png::write_png8(&away.join("secret.png"), 100, 80, 1, &mask).unwrap();
    fs::copy(away.join("secret.png"), masks.join("sub/ok.png")).unwrap();
    fs::write(model.join("cameras.txt"), "1 PINHOLE 100 80 90 90 50 40\n").unwrap();
    let out = base.join("target");
    let colmap = || {
        run(bin("find-fit")
            .arg("colmap")
            .arg(&model)
            .arg("--masks")
            .arg(&masks)
            .args(["--scale", "1"])
            .arg("-o")
            .arg(&out))
    };
    let abs = away.join("secret.png").display().to_string();
    for (name, why) in [
        (abs.as_str(), "is an absolute path"),
        ("../away/secret", "'..'"),
        ("./../away/secret.png", "'..'"),
        ("sub/../../away/secret.png", "'..'"),
        ("../../../../private/secret", "'..'"),
    ] {
        fs::write(model.join("images.txt"), format!("# images\n1 1 0 0 0 0 0 0.5 1 {name}\n\n")).unwrap();
        let o = colmap();
        refused(&o, 1, "find-fit", &["images.txt", "line 2", "the image NAME", name, why], name);
        assert!(!out.exists(), "{name}: the target was written");
    }
    // A name below the masks' folder is followed.
    fs::write(model.join("images.txt"), "1 1 0 0 0 0 0 0.5 1 sub/ok.png\n\n").unwrap();
    let o = colmap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("masks/000.png").is_file());
}

/// A file named inside a mesh — an OBJ's `mtllib`, an MTL's `map_Kd`, a PLY's
/// `TextureFile` — that is a FIFO, a device or a folder is refused (strict or lenient) and
/// never opened: opening a FIFO waited for a writer for ever in find-info and find-render.
#[test]
fn a_named_material_or_texture_that_is_not_a_regular_file_is_refused_not_opened() {
    let dir = tempdir();
    let base = dir.path();
    let obj = |mtllib: &str| {
        format!(
            "mtllib {mtllib}\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\n\
             f 1/1 3/3 2/2\nf 1/1 2/2 4/3\nf 1/1 4/3 3/2\nf 2/1 3/2 4/3\n"
        )
    };
    mkfifo(&base.join("pipe.mtl"));
    mkfifo(&base.join("pipe.png"));
    fs::create_dir(base.join("folder.mtl")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", base.join("zero.mtl")).unwrap();
    fs::write(base.join("m.mtl"), "newmtl m\nmap_Kd pipe.png\n").unwrap();
    // A PLY whose TextureFile names a FIFO: a textured mesh written as PLY, its PNG replaced.
    image::RgbImage::from_pixel(4, 4, image::Rgb([200, 10, 10])).save(base.join("skin.png")).unwrap();
    fs::write(base.join("skin.mtl"), "newmtl m\nmap_Kd skin.png\n").unwrap();
    fs::write(base.join("skin.obj"), obj("skin.mtl")).unwrap();
    let textured = find::io::read_mesh(&base.join("skin.obj")).unwrap();
    assert!(textured.texture.is_some());
    let ply_dir = base.join("ply");
    fs::create_dir(&ply_dir).unwrap();
    find::io::write_mesh(&ply_dir.join("t.ply"), &textured).unwrap();
    fs::remove_file(ply_dir.join("t.png")).unwrap();
    mkfifo(&ply_dir.join("t.png"));

    // (the mesh, the file that names it, the field, what it is)
    let mut cases: Vec<(PathBuf, &str, &str, &str)> = Vec::new();
    for (mtllib, kind) in
        [("pipe.mtl", "a FIFO"), ("folder.mtl", "a folder"), ("zero.mtl", "a character device")]
    {
        let p = base.join(format!("with-{mtllib}.obj"));
        fs::write(&p, obj(mtllib)).unwrap();
        cases.push((p, "with-", "mtllib", kind));
    }
    let p = base.join("with-map-kd.obj");
    fs::write(&p, obj("m.mtl")).unwrap();
    cases.push((p, "m.mtl", "map_Kd", "a FIFO"));
    cases.push((ply_dir.join("t.ply"), "t.ply", "TextureFile", "a FIFO"));

    let out = base.join("out");
    fs::create_dir(&out).unwrap();
    for (input, namer, field, kind) in &cases {
        let name = input.file_name().unwrap().to_str().unwrap();
        for strict in [false, true] {
            let guard = Duration::from_secs(30);
            let mut info = bin("find-info");
            info.arg(input);
            let mut render = bin("find-render");
            render.arg(input).args(["--views", "1", "--size", "32"]).arg("-o").arg(out.join("v.png"));
            for (tool, cmd) in [("find-info", &mut info), ("find-render", &mut render)] {
                if strict {
                    cmd.env("FIND_STRICT", "1");
                } else {
                    cmd.env_remove("FIND_STRICT");
                }
                let o = run_guarded(cmd, guard);
                let what = format!("{tool} {name} (strict: {strict})");
                refused(&o, 1, tool, &[namer, field, kind, "not a regular file"], &what);
            }
        }
    }
    assert!(files(&out).is_empty(), "{:?}", files(&out));
    // A regular MTL of 17 MB (sparse: never read) is no material file: strict, refused;
    // lenient, the texture is dropped with a warning and the mesh read.
    fs::File::create(base.join("big.mtl")).unwrap().set_len(17_000_000).unwrap();
    let p = base.join("with-big.obj");
    fs::write(&p, obj("big.mtl")).unwrap();
    let o = run_guarded(bin("find-info").arg(&p).env("FIND_STRICT", "1"), Duration::from_secs(30));
    refused(&o, 1, "find-info", &["big.mtl", "17 MB", "over 16 MB"], "a 17 MB MTL, strict");
    let o = run_guarded(bin("find-info").arg(&p).env_remove("FIND_STRICT"), Duration::from_secs(30));
    assert!(o.status.success(), "lenient: {}", stderr(&o));
    assert!(stderr(&o).contains("texture dropped"), "{}", stderr(&o));
    // The FIFOs are still FIFOs (nothing replaced them).
    use std::os::unix::fs::FileTypeExt;
    assert!(fs::metadata(base.join("pipe.png")).unwrap().file_type().is_fifo());
}

/// `/dev/zero` and `/dev/urandom` as a mesh — named with --format, through a link with a
/// mesh extension, or on stdin — are refused after the first chunk (a NUL in a text mesh, a
/// PLY that does not begin with `ply`, a binary STL longer than its triangle count), where
/// they were read until memory ran out.
#[test]
fn dev_zero_and_urandom_as_a_mesh_are_refused_early() {
    let dir = tempdir();
    let base = dir.path();
    for dev in ["/dev/zero", "/dev/urandom"] {
        for format in ["obj", "ply", "stl"] {
            let o = limited("find-info", &[dev, "--format", format], None);
            refused(&o, 1, "find-info", &[dev], &format!("{dev} --format {format}"));
            let o = limited("find-info", &["-", "--format", format], Some(Path::new(dev)));
            refused(&o, 1, "find-info", &["<stdin>"], &format!("< {dev} --format {format}"));
            let link = base.join(format!("{}.{format}", &dev[5..]));
            if !link.exists() {
                std::os::unix::fs::symlink(dev, &link).unwrap();
            }
            let shown = link.display().to_string();
            let o = limited("find-info", &[&shown], None);
            refused(&o, 1, "find-info", &[&shown], &shown);
        }
    }
    // What each says, on /dev/zero.
    let o = limited("find-info", &["-", "--format", "obj"], Some(Path::new("/dev/zero")));
    refused(&o, 1, "find-info", &["<stdin>", "line 1", "NUL", "not text"], "obj");
    let o = limited("find-info", &["/dev/zero", "--format", "ply"], None);
    refused(&o, 1, "find-info", &["does not begin with 'ply'"], "ply");
    let o = limited("find-info", &["/dev/zero", "--format", "stl"], None);
    refused(&o, 1, "find-info", &["declaring 0 triangles must be 84 bytes"], "stl");
    // A tool that writes writes nothing.
    let out = base.join("out");
    fs::create_dir(&out).unwrap();
    let target = out.join("r.ply").display().to_string();
    let o = limited(
        "find-template-resample",
        &["-", "--format", "obj", "-o", &target, "--faces", "100"],
        Some(Path::new("/dev/zero")),
    );
    refused(&o, 1, "find-template-resample", &["<stdin>", "NUL"], "resample");
    assert!(files(&out).is_empty(), "{:?}", files(&out));
}

/// Count flags past their bound exit 2 naming the flag and the bound, before any file is
/// read (`--steps 18446744073709551615` ran 99 steps in find-fit and never ended in
/// find-register); each flag's --help says the bound.
#[test]
fn count_flags_past_their_bound_are_usage_errors() {
    let dir = tempdir();
    let d = dir.path();
    let (m, t, s, o) = (d.join("model"), d.join("t.ply"), d.join("s.ply"), d.join("out"));
    let huge = "18446744073709551615";
    let p = |x: &Path| x.display().to_string();
    let (m, t, s, o) = (p(&m), p(&t), p(&s), p(&o));
    let cases: Vec<(&str, Vec<&str>, &str, &str)> = vec![
        (
            "find-fit",
            vec!["scan", "--model", &m, "--template", &t, "--scan", &s, "-o", &o],
            "--steps",
            "10,000,000",
        ),
        (
            "find-fit",
            vec!["scan", "--model", &m, "--template", &t, "--scan", &s, "-o", &o],
            "--register-steps",
            "10,000,000",
        ),
        (
            "find-fit",
            vec!["scan", "--model", &m, "--template", &t, "--scan", &s, "-o", &o],
            "--samples",
            "10,000,000",
        ),
        (
            "find-fit",
            vec!["scan", "--model", &m, "--template", &t, "--scan", &s, "-o", &o],
            "--pca-iterations",
            "10,000,000",
        ),
        (
            "find-fit",
            vec!["images", "--model", &m, "--template", &t, "--cameras", &s, "--masks", &o, "-o", &o],
            "--steps",
            "10,000,000",
        ),
        (
            "find-fit",
            vec!["images", "--model", &m, "--template", &t, "--cameras", &s, "--masks", &o, "-o", &o],
            "--register-steps",
            "10,000,000",
        ),
        (
            "find-fit",
            vec!["images", "--model", &m, "--template", &t, "--cameras", &s, "--masks", &o, "-o", &o],
            "--starts",
            "1,000",
        ),
        ("find-register", vec!["--template", &t, "--scan", &s, "-o", &o], "--steps", "10,000,000"),
        ("find-register", vec!["--template", &t, "--scan", &s, "-o", &o], "--init-steps", "10,000,000"),
        ("find-register", vec!["--template", &t, "--scan", &s, "-o", &o], "--init-candidates", "1,000"),
        ("find-register", vec!["--template", &t, "--scan", &s, "-o", &o], "--samples", "10,000,000"),
        ("find-register", vec!["--template", &t, "--scan", &s, "-o", &o], "--warmup-samples", "10,000,000"),
        ("find-train", vec!["train", "--data", &m, "--template", &t, "-o", &o], "--steps", "10,000,000"),
        (
            "find-train",
            vec!["train", "--data", &m, "--template", &t, "-o", &o],
            "--register-steps",
            "10,000,000",
        ),
        (
            "find-train",
            vec!["train", "--data", &m, "--template", &t, "-o", &o],
            "--refine-steps",
            "10,000,000",
        ),
        ("find-train", vec!["train", "--data", &m, "--template", &t, "-o", &o], "--samples", "10,000,000"),
        (
            "find-train",
            vec!["fit", "--model", &m, "--data", &m, "--template", &t, "-o", &o],
            "--steps",
            "10,000,000",
        ),
        (
            "find-train",
            vec!["pca", "--data", &m, "--template", &t, "-o", &o],
            "--register-steps",
            "10,000,000",
        ),
        ("find-train", vec!["pca", "--data", &m, "--template", &t, "-o", &o], "--iterations", "10,000,000"),
        ("find-parts", vec!["build", "--model", &m, "--template", &t, "-o", &o], "--steps", "10,000,000"),
        (
            "find-parts",
            vec!["build", "--model", &m, "--template", &t, "-o", &o],
            "--refine-steps",
            "10,000,000",
        ),
    ];
    for (tool, args, flag, bound) in &cases {
        let out = run(bin(tool).args(args).args([*flag, huge]));
        let what = format!("{tool} {} {flag} {huge}", args[0]);
        refused(&out, 2, tool, &[flag, bound, huge], &what);
        // One past the bound too (no wrapping needed to be refused).
        let past = (bound.replace(',', "").parse::<u64>().unwrap() + 1).to_string();
        let out = run(bin(tool).args(args).args([*flag, past.as_str()]));
        refused(&out, 2, tool, &[flag, bound], &format!("{what} (one past)"));
        // The bound is in the flag's help.
        let help = run(bin(tool)
            .args(args[..1].iter().filter(|a| !a.starts_with('-')).collect::<Vec<_>>())
            .arg("--help"));
        let text = String::from_utf8_lossy(&help.stdout);
        let block = flag_help(&text, flag);
        assert!(block.contains(&format!("at most {bound}")), "{tool} --help, {flag}: {block}");
    }
    assert!(!Path::new(&o).exists());
}

/// The lines of `flag`'s entry in a clap `--help` text: its header line and what follows up
/// to the next flag's header.
fn flag_help(text: &str, flag: &str) -> String {
    let header = |l: &str| {
        let t = l.trim_start();
        l.len() - t.len() <= 6 && t.starts_with('-')
    };
    // `-s, --steps <N>`, before the help (after two spaces on the same line, or below).
    let names = |l: &str| {
        let t = l.trim_start();
        t[..t.find("  ").unwrap_or(t.len())].split([',', ' ']).map(str::to_string).collect::<Vec<_>>()
    };
    let mut lines = text.lines().skip_while(|l| !(header(l) && names(l).iter().any(|n| n == flag)));
    let first = lines.next().unwrap_or_default().to_string();
    let rest: Vec<&str> = lines.take_while(|l| !header(l)).collect();
    format!("{first}\n{}", rest.join("\n"))
}

/// Count flags whose work is held in memory (views rendered, faces built, samples drawn)
/// are refused before anything is allocated when the memory available cannot hold them,
/// under a 4 GiB address-space limit: exit 2 naming the flag, the memory it would need and
/// what is available, nothing written. (Before: allocation failed, exit 134.) A count the
/// memory holds still runs.
#[test]
fn counts_past_the_memory_available_are_refused_before_allocating() {
    let dir = tempdir();
    let d = dir.path();
    let foot = d.join("foot.ply");
    run_ok(bin("find-shapes").args(["foot", "-n", "2000", "-o"]).arg(&foot));
    let f = foot.display().to_string();
    let out = |name: &str| d.join(name).display().to_string();
    let (views, big, resampled, cams) = (out("views"), out("big.ply"), out("r.ply"), out("cams.json"));
    let cases: Vec<(&str, Vec<&str>, &str, &[&str])> = vec![
        (
            "find-render",
            vec![&f, "--views", "1000000000", "-o", &views],
            "--views 1,000,000,000",
            &["GB of memory"],
        ),
        ("find-eval", vec![&f, &f, "--views", "1000000000"], "--views 1,000,000,000", &["128×128 pixels"]),
        (
            "find-shapes",
            vec!["foot", "--faces", "100000000", "-o", &big],
            "--faces 100,000,000",
            &["150 bytes"],
        ),
        (
            "find-template-resample",
            vec![&f, "--faces", "10000000", "-o", &resampled],
            "--faces 10,000,000",
            &["output faces"],
        ),
        (
            "find-template-resample",
            vec![&f, "--method", "loop", "--iterations", "40", "-o", &resampled],
            "--iterations 40",
            &["output faces"],
        ),
        (
            "find-info",
            vec![&f, "--reference", &f, "--samples", "1000000000000"],
            "--samples",
            &["10,000,000"],
        ),
        ("find-eval", vec![&f, &f, "--samples", "1000000000000"], "--samples", &["10,000,000"]),
    ];
    for (tool, args, flag, needles) in cases {
        let o = limited(tool, &args, None);
        let mut all = vec![flag];
        all.extend_from_slice(needles);
        refused(&o, 2, tool, &all, &format!("{tool} {args:?}"));
    }
    // A camera file of 20,000 cameras at 2048² (16 bytes a pixel: 1.3 TB) is refused too.
    let cam = r#"{"width": 2048, "height": 2048, "fov_y_deg": 60.0, "eye": [0.0, -0.3, 0.04],
        "at": [0.0, 0.0, 0.04], "up": [1.0, 0.0, 0.0], "znear": 0.02, "zfar": 100.0}"#;
    fs::write(&cams, format!("[{}]", vec![cam; 20_000].join(","))).unwrap();
    let o = limited("find-render", &[&f, "--cameras", &cams, "-o", &views], None);
    refused(&o, 2, "find-render", &["--cameras 20,000", "GB of memory"], "camera file");
    assert!(!Path::new(&views).exists() && !Path::new(&big).exists() && !Path::new(&resampled).exists());
    // What the memory holds runs.
    let o = limited("find-render", &[&f, "--views", "4", "-o", &views], None);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// The environment: `RAYON_NUM_THREADS` past 1,024 is a usage error naming the variable
/// (before: 100,000 threads spawned for minutes before any work), and a huge
/// `FIND_PROGRESS_EVERY` is taken as a day (before: a panic converting it to a duration).
#[test]
fn the_environment_cannot_crash_or_stall_a_tool() {
    let dir = tempdir();
    let foot = dir.path().join("foot.ply");
    run_ok(bin("find-shapes").args(["foot", "-n", "2000", "-o"]).arg(&foot));
    let out = dir.path().join("r.ply");
    let resample = |var: &str, value: &str| {
        let mut c = bin("find-template-resample");
        c.arg(&foot).args(["--faces", "1000", "-o"]).arg(&out).env(var, value);
        run_guarded(&mut c, Duration::from_secs(60))
    };
    let o = resample("RAYON_NUM_THREADS", "100000");
    refused(&o, 2, "find-template-resample", &["RAYON_NUM_THREADS=100000", "1024"], "threads");
    assert!(!out.exists());
    for (var, value) in
        [("FIND_PROGRESS_EVERY", "1e20"), ("RAYON_NUM_THREADS", "0"), ("RAYON_NUM_THREADS", "3")]
    {
        let o = resample(var, value);
        assert!(o.status.success(), "{var}={value}: {}", stderr(&o));
    }
}

/// A mesh far from the origin for its size, or with coordinates past 10¹², is refused when
/// read (exit 1, saying how far and what to do), where it was measured wrong with exit 0: at
/// 1 km a foot's girths were 0.5 mm off, at 10 km its cuts crossed, at 10,000 km its area
/// read 0; scaled by 10²⁰ its area overflowed. A foot 50 m away still measures as at home.
#[test]
fn a_mesh_far_from_the_origin_or_past_the_largest_coordinate_is_refused_when_read() {
    let dir = tempdir();
    let base = dir.path();
    let data = base.join("data");
    run_ok(bin("find-synth").arg("-o").arg(&data).args([
        "--subjects",
        "1",
        "--scans-per-subject",
        "1",
        "--faces",
        "20000",
        "--placement",
        "canonical",
        "--quiet",
    ]));
    let obj = files(&data).into_iter().find(|p| p.extension().is_some_and(|e| e == "obj")).unwrap();
    let foot = find::io::read_mesh(&data.join(obj)).unwrap();
    let moved = |name: &str, f: &dyn Fn(glam::Vec3) -> glam::Vec3| {
        let mut m = find::Mesh::new(foot.positions.iter().map(|&p| f(p)).collect(), foot.faces.clone());
        m.keypoints.clear();
        let path = base.join(name);
        find::io::write_mesh(&path, &m).unwrap();
        path
    };
    let home = moved("home.ply", &|p| p);
    let near = moved("near.ply", &|p| p + glam::Vec3::new(50.0, -30.0, 0.0));
    let measure = |p: &Path| {
        let o = run(bin("find-measure").arg(p).arg("--json"));
        assert!(o.status.success(), "{}: {}", p.display(), stderr(&o));
        crate::util::json(String::from_utf8_lossy(&o.stdout).trim())
    };
    let (a, b) = (measure(&home), measure(&near));
    for key in ["foot_length_mm", "ball_girth_mm", "instep_girth_mm", "ball_breadth_mm"] {
        let (x, y) = (a[key].as_f64().unwrap(), b[key].as_f64().unwrap());
        // 50 m away a coordinate steps by 3.8 µm: the tape reads within 0.05 mm.
        assert!((x - y).abs() < 0.05, "{key}: {x} at the origin, {y} at 50 m");
    }
    for (name, offset, needles) in [
        ("km.ply", 1e3f32, ["from the origin", "move the mesh near the origin"]),
        ("10km.ply", 1e4, ["from the origin", "move the mesh near the origin"]),
        ("far.ply", 1e7, ["from the origin", "move the mesh near the origin"]),
    ] {
        let path = moved(name, &|p| p + glam::Vec3::new(offset, offset * 0.5, 0.0));
        for tool in ["find-info", "find-measure", "find-slice", "find-template-resample"] {
            let mut cmd = bin(tool);
            cmd.arg(&path);
            let out = base.join(format!("out-{name}"));
            match tool {
                "find-slice" => cmd.arg("-o").arg(&out),
                "find-template-resample" => cmd.args(["--faces", "1000", "-o"]).arg(&out),
                _ => &mut cmd,
            };
            refused_first(&run(&mut cmd), tool, &needles, &format!("{tool} {name}"));
            assert!(!out.exists(), "{tool} {name} wrote {}", out.display());
        }
    }
    let huge = moved("huge.ply", &|p| p * 1e20);
    for tool in ["find-info", "find-measure"] {
        refused_first(&run(bin(tool).arg(&huge)), tool, &["at most 1e12", "scale the mesh"], tool);
    }
}
