//! The binaries driven as a user would: success paths, pipes, exit codes, one-line
//! errors naming the file, and no half-written outputs.

use crate::util::{self, bin, run, run_ok, stderr, tempdir};
use std::fs;
use std::io::Write;
use std::path::Path;
use std::process::Stdio;

/// Writes a procedural foot with `faces` faces to `path` using find-shapes.
fn shape(path: &Path, kind: &str, faces: usize) {
    let o = run(bin("find-shapes").args([kind, "--faces", &faces.to_string(), "-o"]).arg(path));
    assert!(o.status.success(), "find-shapes failed: {}", stderr(&o));
}

#[test]
fn resample_decimates_and_carries_the_cap_mask() {
    let dir = tempdir();
    let input = dir.path().join("foot.ply");
    shape(&input, "foot", 12_000);
    let out = dir.path().join("foot-2k.ply");
    let map = dir.path().join("map.npy");
    let cap = dir.path().join("cap.npy");
    run_ok(
        bin("find-template-resample")
            .arg(&input)
            .arg("-o")
            .arg(&out)
            .args(["--faces", "2000", "--map"])
            .arg(&map)
            .arg("--write-face-mask")
            .arg(format!("cap={}", cap.display())),
    );
    let m = find::io::read_mesh(&out).unwrap();
    assert!((m.face_count() as f64 - 2000.0).abs() <= 20.0, "{} faces", m.face_count());
    // The map has one row per output vertex, with a valid face and barycentrics summing to 1.
    let a = find::io::npy::read_npy(&map).unwrap();
    assert_eq!(a.shape, vec![m.vertex_count(), 4]);
    let v = a.to_f64_vec().unwrap();
    let in_faces = find::io::read_mesh(&input).unwrap().face_count() as f64;
    for row in v.chunks(4) {
        assert!(row[0] >= 0.0 && row[0] < in_faces && row[0].fract() == 0.0, "{row:?}");
        assert!((row[1] + row[2] + row[3] - 1.0).abs() < 1e-4, "{row:?}");
    }
    // The cap faces written out are exactly the output's cap mask, and lie on the cap plane.
    let idx = find::io::npy::read_npy(&cap).unwrap().to_i64_vec().unwrap();
    let mask = m.face_mask("cap").unwrap();
    assert_eq!(idx.len(), mask.iter().filter(|&&c| c).count());
    assert!(!idx.is_empty());
    let top = m.bounds().unwrap().1.z;
    for &f in &idx {
        for p in m.triangle(f as usize) {
            assert!((p.z - top).abs() < 1e-5, "cap face {f} off the cap plane");
        }
    }
}

#[test]
fn resample_works_in_a_pipe() {
    let dir = tempdir();
    let input = dir.path().join("s.ply");
    shape(&input, "sphere", 3_000);
    let mut child = bin("find-template-resample")
        .args(["-", "--format", "ply", "-o", "-", "--method", "midpoint", "-k", "1"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(&fs::read(&input).unwrap()).unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let m = find::io::ply::read_ply_from(&mut &o.stdout[..]).unwrap();
    let src = find::io::read_mesh(&input).unwrap();
    assert_eq!(m.face_count(), 4 * src.face_count());
}

#[test]
fn broken_pipe_is_not_an_error() {
    let dir = tempdir();
    let input = dir.path().join("s.ply");
    shape(&input, "sphere", 50_000);
    let mut child = bin("find-template-resample")
        .arg(&input)
        .args(["-o", "-", "--output-format", "obj", "--method", "midpoint", "-k", "1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read a few bytes, then hang up.
    let mut out = child.stdout.take().unwrap();
    let mut buf = [0u8; 16];
    std::io::Read::read_exact(&mut out, &mut buf).unwrap();
    drop(out);
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "status {:?}: {}", o.status, stderr(&o));
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
}

/// Runs the resampler on `bytes` saved as `name` and checks it fails with exit 1, one
/// stderr line naming the file and containing `expect`, and leaves the old output intact.
fn fails_cleanly(name: &str, bytes: &[u8], expect: &str) {
    let dir = tempdir();
    let input = dir.path().join(name);
    fs::write(&input, bytes).unwrap();
    let out = dir.path().join("out.ply");
    fs::write(&out, b"previous contents").unwrap();
    let o = run(bin("find-template-resample").arg(&input).arg("-o").arg(&out).args(["--faces", "10"]));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{name}: {err}");
    assert_eq!(err.lines().count(), 1, "{name}: one line expected, got: {err}");
    assert!(err.starts_with("find-template-resample: "), "{err}");
    assert!(err.contains(name), "{name}: error does not name the file: {err}");
    assert!(err.to_lowercase().contains(expect), "{name}: expected '{expect}' in: {err}");
    assert_eq!(fs::read(&out).unwrap(), b"previous contents", "{name}: the old output was touched");
    let leftovers: Vec<_> = fs::read_dir(dir.path()).unwrap().filter_map(|e| e.ok()).collect();
    assert_eq!(leftovers.len(), 2, "{name}: temporary files left behind: {leftovers:?}");
}

#[test]
fn bad_inputs_fail_with_one_line_and_nothing_written() {
    fails_cleanly("garbage.ply", b"this is not a ply file\n", "ply");
    // A mesh without faces: the resampler's own error names the file too.
    fails_cleanly(
        "nofaces.ply",
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
element face 0\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n",
        "no faces",
    );
    fails_cleanly(
        "truncated.ply",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\x00\x00",
        "vertex",
    );
    fails_cleanly("range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "out of range");
    fails_cleanly("nan.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "finite");
    fails_cleanly("empty.obj", b"", "");
    fails_cleanly("words.obj", b"v 0 0 zero\n", "line 1");
    // Data past what the header declares (issue 19 item 6): more face lines than the ASCII
    // header's count, bytes after a binary body; a header whose counts lie loses faces.
    let ascii = b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 2 3\n";
    fails_cleanly("more-faces.ply", ascii, "line 15: 1 more line past the elements the header declares");
    let mut body = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        .to_vec();
    for v in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        body.extend_from_slice(&v.to_le_bytes());
    }
    body.push(3);
    for i in [0i32, 1, 2] {
        body.extend_from_slice(&i.to_le_bytes());
    }
    let good = body.clone();
    body.extend_from_slice(&[3, 0, 0, 0, 0, 2, 0, 0, 0, 1, 0, 0, 0]);
    fails_cleanly("tail.ply", &body, "13 bytes past");
    // A final newline (some writers add one) is not data.
    let dir = tempdir();
    let p = dir.path().join("newline.ply");
    fs::write(&p, [&good[..], b"\n"].concat()).unwrap();
    run_ok(bin("find-info").arg(&p));
}

#[test]
fn unreachable_target_writes_the_nearest_or_fails_with_exact() {
    let dir = tempdir();
    let input = dir.path().join("t.ply");
    shape(&input, "sphere", 1_000);
    let out = dir.path().join("o.ply");
    // As MeshLab: the nearest mesh reached, said in one line (even with --quiet).
    let o =
        run(bin("find-template-resample").arg(&input).arg("-o").arg(&out).args(["--faces", "1", "--quiet"]));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let e = stderr(&o);
    let reached: usize = e
        .split("wrote the nearest, ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{e}"));
    assert!(e.contains("unreachable") && e.lines().count() == 1, "{e}");
    assert!((4..1000).contains(&reached), "{e}");
    assert_eq!(find::io::read_mesh(&out).unwrap().face_count(), reached);
    std::fs::remove_file(&out).unwrap();
    // --exact: bad input, nothing written.
    let o =
        run(bin("find-template-resample").arg(&input).arg("-o").arg(&out).args(["--faces", "1", "--exact"]));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("target"), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn usage_errors_exit_2() {
    for argv in [
        &["in.ply"][..],
        &["in.ply", "-o", "o.ply"],
        &["in.ply", "-o", "o.ply", "--faces", "x"],
        &["in.ply", "-o", "o.ply", "--faces", "5", "-k", "2"],
    ] {
        let o = run(bin("find-template-resample").args(argv));
        assert_eq!(o.status.code(), Some(2), "{argv:?}: {}", stderr(&o));
    }
    let o = run(bin("find-template-resample").args(["-", "-o", "o.ply", "--faces", "5"]));
    assert_eq!(o.status.code(), Some(2), "stdin without --format: {}", stderr(&o));
    let o = run(bin("find-template-resample").args(["missing.ply", "-o", "o.ply", "--faces", "5"]));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("missing.ply"), "{}", stderr(&o));
}

#[test]
fn info_reports_topology_and_distance() {
    let dir = tempdir();
    let a = dir.path().join("a.ply");
    let b = dir.path().join("b.ply");
    shape(&a, "foot", 5_000);
    shape(&b, "torus", 2_000);
    let o = run_ok(bin("find-info").arg("--json").arg("--reference").arg(&a).arg(&a).arg(&b));
    let rows: Vec<serde_json::Value> =
        String::from_utf8(o.stdout).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["watertight"], true);
    assert_eq!(rows[0]["euler_characteristic"], 2);
    assert!(rows[0]["distance_max_mm"].as_f64().unwrap() < 1e-3, "a mesh is at distance 0 from itself");
    assert_eq!(rows[1]["euler_characteristic"], 0);
    assert!(rows[1]["distance_mean_mm"].as_f64().unwrap() > 10.0);
    // A folder of scans as a shell glob gives it (`find-info scans/*`): every mesh
    // described, each file that is not one named on stderr, exit 1 at the end.
    let mtl = dir.path().join("material.mtl");
    std::fs::write(&mtl, "newmtl skin\n").unwrap();
    let o = run(bin("find-info").arg("--json").arg(&a).arg(&mtl).arg(&b));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 2, "both meshes described");
    let e = stderr(&o);
    assert!(e.contains("material.mtl") && e.contains("1 of 3 files"), "{e}");
    // One input that is not a mesh: the error alone, as before.
    let o = run(bin("find-info").arg(&mtl));
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(stderr(&o).trim_end().lines().count(), 1, "{}", stderr(&o));
}

/// Outputs written through the atomic temp-file-and-rename have the permissions of any
/// file the user creates (0666 less the umask), not a private temporary file's 0600: a
/// make rule's outputs must be readable by the group that shares the data.
#[test]
fn outputs_have_normal_permissions() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempdir();
    let d = dir.path();
    // What this process's umask gives a plain file (the children inherit it).
    fs::write(d.join("plain"), b"x").unwrap();
    let want = fs::metadata(d.join("plain")).unwrap().permissions().mode() & 0o777;
    run_ok(bin("find-shapes").args(["sphere", "--faces", "320", "-o"]).arg(d.join("s.ply")));
    run_ok(
        bin("find-template-resample")
            .arg(d.join("s.ply"))
            .args(["--faces", "100", "--map"])
            .arg(d.join("map.npy"))
            .arg("-o")
            .arg(d.join("r.obj")),
    );
    for name in ["s.ply", "r.obj", "map.npy"] {
        let mode = fs::metadata(d.join(name)).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, want, "{name}: mode {mode:o}, a plain file gets {want:o}");
    }
}

/// One OBJ polygon of 200,000 corners (fanned into 199,998 triangles around one vertex):
/// find-info reads and measures it at once (the vertex-fan check was quadratic: 87 s).
#[test]
fn a_huge_polygon_is_not_quadratic() {
    let dir = tempdir();
    let p = dir.path().join("long.obj");
    let n = 200_000;
    let mut text = String::with_capacity(n * 40);
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        text.push_str(&format!("v {} {} 0\n", a.cos(), a.sin()));
    }
    text.push('f');
    for i in 1..=n {
        text.push_str(&format!(" {i}"));
    }
    text.push('\n');
    fs::write(&p, text).unwrap();
    let o = util::run_guarded(bin("find-info").arg(&p).arg("--json"), std::time::Duration::from_secs(60));
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("199998"), "{out}");
}

/// A later output that cannot be written leaves none of the earlier ones: every tool with
/// several outputs stages them all and renames them into place together.
#[test]
fn a_failed_later_output_leaves_no_earlier_output() {
    let dir = tempdir();
    let d = dir.path();
    let foot = d.join("foot.ply");
    run_ok(bin("find-shapes").args(["foot", "--faces", "2000", "-o"]).arg(&foot));
    let missing = d.join("no-such-folder");
    let listing = || -> Vec<String> {
        let mut v: Vec<String> =
            fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    };
    let before = listing();
    let cases: Vec<(&str, Vec<std::ffi::OsString>)> = vec![
        (
            "find-slice",
            vec![
                foot.clone().into(),
                "-o".into(),
                d.join("sliced.ply").into(),
                "--transform".into(),
                missing.join("t.npy").into(),
            ],
        ),
        (
            "find-template-resample",
            vec![
                foot.clone().into(),
                "--faces".into(),
                "500".into(),
                "-o".into(),
                d.join("small.obj").into(),
                "--map".into(),
                missing.join("map.npy").into(),
            ],
        ),
        (
            "find-render",
            vec![
                foot.clone().into(),
                "--views".into(),
                "3".into(),
                "--size".into(),
                "32".into(),
                "-o".into(),
                d.join("views").into(),
                "--contact-sheet".into(),
                missing.join("sheet.png").into(),
            ],
        ),
    ];
    for (tool, args) in cases {
        let o = run(bin(tool).args(&args));
        assert_eq!(o.status.code(), Some(1), "{tool}: {}", stderr(&o));
        assert!(stderr(&o).contains("no-such-folder"), "{tool}: {}", stderr(&o));
        assert_eq!(listing(), before, "{tool} left outputs, folders or temporary files behind");
    }
}

/// `--format` names the input mesh's format and `--output-format` the output's, in every
/// tool: a pipe find-shapes | find-slice | find-template-resample (STL → OBJ → PLY) |
/// find-info and find-render, with each stage reading stdin.
#[test]
fn mesh_format_flags_mean_the_same_in_every_tool() {
    let pipe = piped;
    let o = run_ok(bin("find-shapes").args(["scan", "--faces", "6000", "-o", "-", "--output-format", "stl"]));
    let stl = o.stdout;
    let source =
        find::io::read_mesh_from(&mut &stl[..], find::io::MeshFormat::Stl, Path::new("s.stl")).unwrap();
    let o = pipe(
        bin("find-slice").args([
            "-",
            "--format",
            "stl",
            "-o",
            "-",
            "--output-format",
            "obj",
            "--height",
            "0.05",
            "--from",
            "lowest",
        ]),
        &stl,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let obj = o.stdout;
    let sliced =
        find::io::read_mesh_from(&mut &obj[..], find::io::MeshFormat::Obj, Path::new("s.obj")).unwrap();
    let (lo, hi) = sliced.positions.iter().fold((f32::MAX, f32::MIN), |(l, h), p| (l.min(p.z), h.max(p.z)));
    assert!(hi - lo <= 0.05 + 1e-4, "sliced height {}", hi - lo);
    let o = pipe(
        bin("find-template-resample").args([
            "-",
            "--format",
            "obj",
            "-o",
            "-",
            "--output-format",
            "ply",
            "--faces",
            "1000",
        ]),
        &obj,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let ply = o.stdout;
    let resampled = find::io::ply::read_ply_from(&mut &ply[..]).unwrap();
    assert!(resampled.face_count().abs_diff(1000) <= 20, "{} faces", resampled.face_count());
    assert!(source.face_count() > sliced.face_count());
    let o = pipe(bin("find-info").args(["-", "--format", "ply", "--json"]), &ply);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(util::json(&String::from_utf8_lossy(&o.stdout))["faces"], resampled.face_count());
    let dir = tempdir();
    let png = dir.path().join("sil.png");
    let o = pipe(
        bin("find-render")
            .args(["-", "--format", "ply", "--views", "1", "--mode", "silhouette", "-o"])
            .arg(&png),
        &ply,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(image::open(&png).unwrap().to_luma8().pixels().any(|p| p.0[0] == 255));
    // An image format given to --format is a usage error that names the valid values.
    let o = run(bin("find-render")
        .args(["-", "--format", "npy", "--views", "1", "-o"])
        .arg(dir.path().join("x")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("obj") && stderr(&o).contains("stl"), "{}", stderr(&o));
    // Writing stdout without a format names both flags.
    let o = run(bin("find-shapes").args(["foot", "-o", "-"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--output-format"), "{}", stderr(&o));
    // -q is taken by find-shapes too (scripts pass it to every tool).
    let o = run(bin("find-shapes").args(["foot", "-q", "-n", "200", "-o"]).arg(dir.path().join("q.ply")));
    assert!(o.status.success() && o.stderr.is_empty(), "{}", stderr(&o));
    assert!(dir.path().join("q.ply").is_file());
}

/// Issue 17 item 1: a foot scan in millimetres (scaled and written as binary STL by trimesh,
/// where the venv has it) through every tool where scans come in. By default each tool that
/// would go wrong on it refuses it (exit 1, one line naming the file and `--units mm`,
/// nothing written) and find-info says so beside its figures; with `--units mm` each gives
/// what it gives on the same scan in metres: the same sliced mesh (to 1 µm), the same
/// measurements (to 0.01 mm), the same area, the same image (to 1 % of the pixels), a
/// registration as close.
#[test]
fn millimetre_scans_are_refused_or_read_with_units_mm() {
    let dir = tempdir();
    let d = dir.path();
    let foot = find::shapes::foot(12);
    let m_path = d.join("foot.ply");
    find::io::write_mesh(&m_path, &foot).unwrap();
    let py = util::python();
    let in_mm = |m_path: &Path, mm_path: &Path| match &py {
        Some(py) => {
            util::run_python(py, "trimesh_io.py", &[&"scale", &m_path, &"1000", &mm_path]);
        }
        None => {
            let mut mm = find::io::read_mesh(m_path).unwrap();
            mm.positions.iter_mut().for_each(|p| *p *= 1000.0);
            find::io::write_mesh(mm_path, &mm).unwrap();
        }
    };
    let mm_path = d.join("foot-mm.stl");
    in_mm(&m_path, &mm_path);
    // A raw scan (open at the ankle, placed anywhere) for find-slice.
    let scan_path = d.join("scan.ply");
    find::io::write_mesh(&scan_path, &find::shapes::raw_scan(12, 3).0).unwrap();
    let scan_mm = d.join("scan-mm.stl");
    in_mm(&scan_path, &scan_mm);
    let refused = |o: std::process::Output, out: &Path| {
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains("-mm.stl") && e.contains("millimetres") && e.contains("--units mm"), "{e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
        assert!(!out.exists(), "nothing written");
    };
    let ok = |o: std::process::Output| {
        assert!(o.status.success(), "{}", stderr(&o));
        o
    };
    // find-slice.
    let out = d.join("s.ply");
    refused(run(bin("find-slice").arg(&scan_mm).arg("-o").arg(&out)), &out);
    ok(run(bin("find-slice").arg(&scan_mm).args(["--units", "mm", "-q", "-o"]).arg(&out)));
    let out_m = d.join("s-m.ply");
    ok(run(bin("find-slice").arg(&scan_path).args(["-q", "-o"]).arg(&out_m)));
    // The STL's vertices come back in trimesh's order: compare the surfaces.
    let (a, b) = (find::io::read_mesh(&out).unwrap(), find::io::read_mesh(&out_m).unwrap());
    assert_eq!(a.face_count(), b.face_count());
    let h = find::geometry::hausdorff(
        &a,
        &b,
        &find::geometry::HausdorffOptions { sample_vertices: true, face_samples: 0, seed: 0 },
    );
    assert!(h.max() < 1e-6, "sliced from mm and from m differ by {} m", h.max());
    // find-measure.
    let measure = |path: &Path, extra: &[&str]| {
        let o = run(bin("find-measure").arg(path).arg("--json").args(extra));
        (o.status.code(), util::json(&String::from_utf8_lossy(&o.stdout)), stderr(&o))
    };
    // (find-measure adds its batch summary line.)
    let o = run(bin("find-measure").arg(&mm_path));
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.lines().next().is_some_and(|l| l.contains("foot-mm.stl") && l.contains("--units mm")), "{e}");
    let (c1, j_mm, e) = measure(&mm_path, &["--units", "mm"]);
    assert_eq!(c1, Some(0), "{e}");
    let (c2, j_m, e) = measure(&m_path, &[]);
    assert_eq!(c2, Some(0), "{e}");
    for key in ["foot_length_mm", "ball_breadth_mm", "heel_breadth_mm", "ball_girth_mm"] {
        let (x, y) = (j_mm[key].as_f64().unwrap(), j_m[key].as_f64().unwrap());
        assert!((x - y).abs() < 0.01, "{key}: {x} from mm, {y} from m");
    }
    // find-render: the same silhouette.
    let png = d.join("v.png");
    let render = |path: &Path, out: &Path, extra: &[&str]| {
        run(bin("find-render")
            .arg(path)
            .args(["--views", "1", "--mode", "silhouette", "-o"])
            .arg(out)
            .args(extra))
    };
    refused(render(&mm_path, &png, &[]), &png);
    ok(render(&mm_path, &png, &["--units", "mm"]));
    let png_m = d.join("v-m.png");
    ok(render(&m_path, &png_m, &[]));
    let (ia, ib) = (image::open(&png).unwrap().to_luma8(), image::open(&png_m).unwrap().to_luma8());
    let differ = ia.pixels().zip(ib.pixels()).filter(|(p, q)| p.0[0].abs_diff(q.0[0]) > 127).count();
    let fg = ib.pixels().filter(|p| p.0[0] > 127).count();
    assert!(fg > 100 && differ * 100 <= fg, "{differ} of {fg} silhouette pixels differ");
    // find-register: a metre template to the mm scan.
    let params = d.join("r.npy");
    let reg = |extra: &[&str]| {
        run(bin("find-register")
            .arg("-t")
            .arg(&m_path)
            .arg("-s")
            .arg(&mm_path)
            .args(["--steps", "20", "-q", "-o"])
            .arg(&params)
            .args(extra))
    };
    refused(reg(&[]), &params);
    ok(reg(&["--units", "mm"]));
    // find-info: figures in metres as asked, and a note when not asked.
    let info = |extra: &[&str]| run(bin("find-info").arg(&mm_path).arg("--json").args(extra));
    let o = ok(info(&[]));
    let e = stderr(&o);
    assert!(e.contains("note") && e.contains("foot-mm.stl") && e.contains("--units mm"), "{e}");
    let o = ok(info(&["--units", "mm"]));
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
    let area = util::json(&String::from_utf8_lossy(&o.stdout))["area_m2"].as_f64().unwrap();
    assert!((area - foot.area()).abs() < 1e-4 * foot.area(), "{area} against {}", foot.area());
    // A metre scan read as millimetres is refused too, with the fix.
    let o = run(bin("find-slice").arg(&scan_path).args(["--units", "mm", "-o"]).arg(d.join("x.ply")));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("leave --units out"), "{}", stderr(&o));
}

/// Writing to a full disk behind a redirection says it was standard output (issue 19 item
/// 7): stdout on /dev/full, where the system has one, for a mesh, a table and NPY.
#[test]
fn a_full_disk_on_stdout_is_named() {
    let Ok(full) = fs::OpenOptions::new().write(true).open("/dev/full") else {
        eprintln!("skipped: no /dev/full");
        return;
    };
    let dir = tempdir();
    let foot = dir.path().join("foot.ply");
    find::io::write_mesh(&foot, &find::shapes::foot(8)).unwrap();
    let params = dir.path().join("p.npy");
    find::io::npy::write_npy(
        &params,
        &find::io::NpyArray::from_f32(vec![0., 0., 0., 0., 0., 0., 1., 1., 1.], &[9]).unwrap(),
    )
    .unwrap();
    let cases: [(&str, Vec<std::ffi::OsString>); 4] = [
        (
            "find-template-resample",
            vec![
                foot.clone().into(),
                "--faces".into(),
                "300".into(),
                "-o".into(),
                "-".into(),
                "--output-format".into(),
                "ply".into(),
            ],
        ),
        ("find-info", vec![foot.clone().into(), "--json".into()]),
        ("find-measure", vec![foot.clone().into(), "--json".into()]),
        (
            "find-eval",
            vec![foot.clone().into(), foot.clone().into(), "--json".into(), "--views".into(), "1".into()],
        ),
    ];
    for (tool, args) in cases {
        let o = run(bin(tool).args(&args).stdout(full.try_clone().unwrap()));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{tool}: {e}");
        assert!(e.starts_with(&format!("{tool}: writing to stdout: ")), "{tool}: {e}");
    }
}

/// Runs `cmd` with `input` on its stdin, capturing stdout and stderr. A tool that refuses
/// its flags exits without reading stdin: the write then meets a closed pipe, which is
/// that refusal, not a failure of the test.
fn piped(cmd: &mut std::process::Command, input: &[u8]) -> std::process::Output {
    let mut child = cmd.stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    if let Err(e) = child.stdin.take().unwrap().write_all(input) {
        assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe, "writing the tool's stdin: {e}");
    }
    child.wait_with_output().unwrap()
}

/// The largest coordinate difference between two meshes of the same topology.
fn max_offset(a: &find::Mesh, b: &find::Mesh) -> f32 {
    assert_eq!((a.vertex_count(), a.faces.clone()), (b.vertex_count(), b.faces.clone()));
    a.positions.iter().zip(&b.positions).map(|(p, q)| (*p - *q).abs().max_element()).fold(0.0, f32::max)
}

/// Issue 17 item 6: `-` works both ways in the tools that read a template beside a scan or
/// write a mesh without a flag of their own before: find-synth --template, find-register
/// (--scan -, --template -, --registered -, -o -), find-train sample (-t -, -o -) and
/// find-fit scan (--scan -), each with the `--format` / `--output-format` of the other
/// tools, giving what the same run on files gives (the same bytes where the work is the
/// same, else the same figures to 1e-6). Two inputs on stdin, several sampled meshes to
/// stdout and a stdin scan among several are usage errors (exit 2) naming the flags.
#[test]
fn dash_reads_stdin_and_writes_stdout_in_every_tool() {
    let dir = tempdir();
    let d = dir.path();
    let ok = |o: &std::process::Output, what: &str| assert!(o.status.success(), "{what}: {}", stderr(o));
    // find-synth --template: a file, and the same bytes on stdout.
    let template = d.join("t.ply");
    let o = run(bin("find-synth").args(["--template", "--faces", "1500", "-q", "-o"]).arg(&template));
    ok(&o, "find-synth --template");
    let o = run(bin("find-synth").args([
        "--template",
        "--faces",
        "1500",
        "-q",
        "-o",
        "-",
        "--output-format",
        "ply",
    ]));
    ok(&o, "find-synth --template -o -");
    let template_bytes = fs::read(&template).unwrap();
    assert!(o.stdout == template_bytes, "find-synth --template: stdout differs from the file");
    // A scan to register to: the template moved and turned, as OBJ.
    let mut scan = find::io::read_mesh(&template).unwrap();
    let r = glam::Mat3::from_rotation_z(0.3);
    for p in &mut scan.positions {
        *p = r * *p + glam::Vec3::new(0.05, -0.02, 0.01);
    }
    scan.face_attributes.clear();
    let scan_path = d.join("scan.obj");
    find::io::obj::write_obj(&scan_path, &scan).unwrap();
    let scan_bytes = fs::read(&scan_path).unwrap();
    let register = |extra: &[&str]| {
        let mut c = bin("find-register");
        c.args(["--steps", "30", "--samples", "500", "--init-candidates", "2", "--init-steps", "10", "-q"]);
        c.args(extra);
        c
    };
    let params = |bytes: &[u8]| find::io::npy::read_npy_from(&mut &bytes[..]).unwrap().to_f32_vec().unwrap();
    let (p_file, r_file) = (d.join("p.npy"), d.join("r.ply"));
    let o = run(register(&[])
        .arg("-t")
        .arg(&template)
        .arg("--scan")
        .arg(&scan_path)
        .arg("-o")
        .arg(&p_file)
        .arg("--registered")
        .arg(&r_file));
    ok(&o, "find-register on files");
    let reference = params(&fs::read(&p_file).unwrap());
    let registered = find::io::read_mesh(&r_file).unwrap();
    let close = |got: &[f32], what: &str| {
        let worst = got.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(worst <= 1e-6, "{what}: parameters differ by {worst}");
    };
    // --scan - (with --format) and -o -: the NPY on stdout.
    let o =
        piped(register(&["--scan", "-", "--format", "obj", "-o", "-"]).arg("-t").arg(&template), &scan_bytes);
    ok(&o, "find-register --scan -");
    close(&params(&o.stdout), "--scan - -o -");
    // --template - (--format names it) with the scan a file.
    let o = piped(
        register(&["--template", "-", "--format", "ply", "-o"])
            .arg(d.join("p2.npy"))
            .arg("--scan")
            .arg(&scan_path),
        &template_bytes,
    );
    ok(&o, "find-register --template -");
    close(&params(&fs::read(d.join("p2.npy")).unwrap()), "--template -");
    // --registered - with --output-format.
    let o = run(register(&["--registered", "-", "--output-format", "ply", "-o"])
        .arg(d.join("p3.npy"))
        .arg("-t")
        .arg(&template)
        .arg("--scan")
        .arg(&scan_path));
    ok(&o, "find-register --registered -");
    let on_stdout = find::io::ply::read_ply_from(&mut &o.stdout[..]).unwrap();
    assert!(max_offset(&on_stdout, &registered) <= 1e-6, "--registered - differs from the file");
    // Without --format, stdin is refused naming the flag; two stdin inputs name both flags;
    // stdin among several scans is refused.
    let o = piped(register(&["--scan", "-", "-o", "-"]).arg("-t").arg(&template), &scan_bytes);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--format"), "{}", stderr(&o));
    let o = run(&mut register(&["--scan", "-", "--template", "-", "--format", "ply", "-o", "-"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--template") && stderr(&o).contains("--scan"), "{}", stderr(&o));
    let o = run(register(&["--scan", "-", "--format", "obj", "-o"])
        .arg(d.join("many"))
        .arg("--scan")
        .arg(&scan_path)
        .arg("-t")
        .arg(&template));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("stdin"), "{}", stderr(&o));
    assert!(!d.join("many").exists());

    // find-train sample and find-fit scan need a model: the official demo network.
    let Some((model, demo_template)) = util::demo_model(d) else { return };
    let demo_bytes = fs::read(&demo_template).unwrap();
    let sample = |extra: &[&str]| {
        let mut c = bin("find-train");
        c.args(["sample", "--shape-sigma", "1,-0.5", "--pose-example", "3", "-q", "--model"]).arg(&model);
        c.args(extra);
        c
    };
    let o = run(sample(&["-o"]).arg(d.join("s.ply")).arg("-t").arg(&demo_template));
    ok(&o, "find-train sample on files");
    let sampled = find::io::read_mesh(&d.join("s.ply")).unwrap();
    let o =
        piped(&mut sample(&["-t", "-", "--format", "obj", "-o", "-", "--output-format", "ply"]), &demo_bytes);
    ok(&o, "find-train sample -t - -o -");
    let on_stdout = find::io::ply::read_ply_from(&mut &o.stdout[..]).unwrap();
    assert!(max_offset(&on_stdout, &sampled) <= 1e-6, "find-train sample through stdin/stdout differs");
    assert_eq!(on_stdout.colors, sampled.colors);
    // --format alone names the output too (a pipeline keeps its format).
    let o = piped(&mut sample(&["-t", "-", "--format", "obj", "-o", "-"]), &demo_bytes);
    ok(&o, "find-train sample --format obj -o -");
    assert!(String::from_utf8_lossy(&o.stdout[..200]).lines().any(|l| l.starts_with("v ")), "not OBJ");
    let o =
        run(sample(&["--shape-sigma", "0,1", "-o", "-", "--output-format", "ply", "-t"]).arg(&demo_template));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("-o -"), "{}", stderr(&o));
    // Several codes to files with a contact sheet: one 256² cell per mesh, each labelled
    // (black glyphs on a white box in its top-left corner) with its file's name.
    let sheet = d.join("sheet.png");
    let o = run(sample(&["--shape-sigma", "0,1", "-o"])
        .arg(d.join("s.ply"))
        .arg("--contact-sheet")
        .arg(&sheet)
        .arg("-t")
        .arg(&demo_template));
    ok(&o, "find-train sample --contact-sheet");
    assert!(d.join("s-000.ply").is_file() && d.join("s-001.ply").is_file());
    // Not quiet, it names the files it wrote (not -o's own name, which it did not write).
    let o = run(bin("find-train")
        .args(["sample", "--shape-sigma", "0,1", "--shape-sigma", "1,0", "--model"])
        .arg(&model)
        .arg("-t")
        .arg(&demo_template)
        .arg("-o")
        .arg(d.join("m.ply")));
    ok(&o, "find-train sample of two codes");
    let e = stderr(&o);
    assert!(e.contains("2 meshes") && e.contains("m-000.ply") && e.contains("m-001.ply"), "{e}");
    let img = image::open(&sheet).unwrap().to_rgb8();
    assert_eq!((img.width(), img.height()), (512, 256));
    for cell in 0..2u32 {
        let (bw, bh) = find::render::text::label_size("s-000", 2);
        let ink = (0..bh as u32)
            .flat_map(|y| (0..bw as u32).map(move |x| (x, y)))
            .filter(|&(x, y)| img.get_pixel(256 * cell + 2 + x, 2 + y).0 == [0, 0, 0])
            .count();
        assert!(ink > 100, "cell {cell}: {ink} label pixels");
    }
    // find-fit scan --scan -: the same fit as from the file.
    let sampled_bytes = fs::read(d.join("s.ply")).unwrap();
    let fit = |extra: &[&str]| {
        let mut c = bin("find-fit");
        c.args(["scan", "--steps", "5", "--samples", "300", "--register-steps", "10", "-q", "--model"])
            .arg(&model);
        c.arg("-t").arg(&demo_template).args(extra);
        c
    };
    let o = run(fit(&["-o"]).arg(d.join("fit-file")).arg("--scan").arg(d.join("s.ply")));
    ok(&o, "find-fit scan on a file");
    let o = piped(fit(&["--scan", "-", "--format", "ply", "-o"]).arg(d.join("fit-stdin")), &sampled_bytes);
    ok(&o, "find-fit scan --scan -");
    for name in ["shape.npy", "pose.npy", "texture.npy", "registration.npy"] {
        let a = find::io::npy::read_npy(&d.join("fit-file").join(name)).unwrap().to_f32_vec().unwrap();
        let b = find::io::npy::read_npy(&d.join("fit-stdin").join(name)).unwrap().to_f32_vec().unwrap();
        let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        assert!(a.len() == b.len() && worst <= 1e-6, "find-fit scan --scan -: {name} differs by {worst}");
    }
    let o = run(bin("find-fit")
        .args(["scan", "--scan", "-", "-t", "-", "--format", "ply", "--model"])
        .arg(&model)
        .arg("-o")
        .arg(d.join("fit-x")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--template") && stderr(&o).contains("--scan"), "{}", stderr(&o));
}

/// Issue 17 item 7: with stderr not a terminal (a log, `make` output) progress comes as a
/// plain line every `FIND_PROGRESS_EVERY` seconds (default 10), naming the tool, the work,
/// how far it is and how long is left; short work prints none, `-q` none at all.
#[test]
fn progress_is_a_line_every_few_seconds_in_a_log() {
    let dir = tempdir();
    let (t, s) = (dir.path().join("t.ply"), dir.path().join("s.ply"));
    find::io::write_mesh(&t, &find::shapes::foot(10)).unwrap();
    find::io::write_mesh(&s, &find::shapes::foot(14)).unwrap();
    let register = |every: Option<&str>, quiet: bool| {
        let mut c = bin("find-register");
        c.arg("-t").arg(&t).arg("--scan").arg(&s).arg("-o").arg(dir.path().join("p.npy"));
        c.args(["--steps", "1500", "--samples", "3000", "--no-init"]);
        match every {
            Some(e) => c.env("FIND_PROGRESS_EVERY", e),
            None => c.env_remove("FIND_PROGRESS_EVERY"),
        };
        if quiet {
            c.arg("-q");
        }
        let started = std::time::Instant::now();
        let o = run_ok(&mut c);
        (stderr(&o), started.elapsed().as_secs_f64())
    };
    let (log, seconds) = register(Some("0.05"), false);
    let lines: Vec<&str> = log.lines().filter(|l| l.contains("elapsed")).collect();
    assert!(seconds < 0.5 || lines.len() >= 2, "{seconds:.2} s, progress lines: {log}");
    for l in &lines {
        assert!(
            l.starts_with("find-register: registering ") && l.contains("/1500 (") && l.contains("left"),
            "{l}"
        );
    }
    let (log, seconds) = register(None, false);
    if seconds < 9.0 {
        assert!(!log.contains("elapsed"), "a short run printed progress: {log}");
    }
    let (log, _) = register(Some("0.05"), true);
    assert!(log.is_empty(), "-q: {log}");
}

/// A flag mistyped is told like every other message, after the tool's name, with the flag
/// meant when one is a letter or a swapped pair away (clap's own matcher misses `--cvs`);
/// exit 2, nothing on stdout. `--help` still prints on stdout with exit 0.
#[test]
fn a_mistyped_flag_is_named_after_the_tool_with_the_flag_meant() {
    for (tool, args, meant) in [
        ("find-measure", vec!["foot.ply", "--cvs"], "--csv"),
        ("find-measure", vec!["foot.ply", "--jsno"], "--json"),
        ("find-fit", vec!["scan", "--stepz", "3"], "--steps"),
        ("find-slice", vec!["scan.ply", "--hieght", "0.1"], "--height"),
    ] {
        let o = run(bin(tool).args(&args));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{tool} {args:?}: {e}");
        assert!(e.starts_with(&format!("{tool}: ")), "{tool} {args:?}: {e}");
        assert!(e.contains(&format!("'{meant}'")), "{tool} {args:?}: {meant} not suggested in {e}");
        assert!(o.stdout.is_empty());
    }
    let o = run_ok(bin("find-info").arg("--help"));
    assert!(String::from_utf8_lossy(&o.stdout).contains("Usage: find-info"));
}
