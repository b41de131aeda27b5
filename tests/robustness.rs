//! Issue 19: a malformed-input corpus through every tool, and mutation fuzzing of every
//! parser.
//!
//! The corpus is built here, seeded (nothing committed): hand-made cases, one for each
//! failure seen so far (the regression cases), and seeded mutations of small valid files of
//! every format we read (OBJ, PLY ASCII and binary, STL binary and ASCII, NPY, camera and
//! annotation JSON). Each runs through every tool that reads that kind of file, under a
//! 4 GiB address-space limit (an allocation sized from a declared count fails the run
//! instead of passing unnoticed on a large machine) and a wall-clock guard, and must end
//! with exit 0 or 1 — never a panic, an abort or a signal; a failure is one message whose
//! first line starts with the tool's name and names the file; a failed run leaves nothing in
//! its output folder, a good one only its output. Cases known to be bad must fail.
//!
//! The fuzzing runs the library's parsers in-process on many more mutations (a bounded run
//! here; `FIND_FUZZ_ITERATIONS` sets the count for a longer one) and asserts that they
//! return a value or an error, never panic. `docs/robustness.md` has the sizes and times.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use rand::{Rng, SeedableRng};

use crate::util::{self, tempdir};

/// What a case is read as.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Mesh,
    Npy,
    Cameras,
}

/// One malformed (or possibly malformed) input.
struct Case {
    /// The file name it is written under (its extension picks the format).
    name: String,
    bytes: Vec<u8>,
    kind: Kind,
    /// Known to be bad: every tool must refuse it (exit 1).
    must_fail: bool,
    /// Words the refusal must contain (lower case), where the reason is known.
    expect: Option<&'static str>,
}

fn case(name: &str, bytes: impl Into<Vec<u8>>, kind: Kind, must_fail: bool) -> Case {
    Case { name: name.to_string(), bytes: bytes.into(), kind, must_fail, expect: None }
}

/// A small valid mesh in each format we read (the seeds of the mutations).
fn seeds(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let foot = find::shapes::foot(3);
    let mut out = Vec::new();
    for name in ["seed.obj", "seed.ply", "seed.stl"] {
        let p = dir.join(name);
        find::io::write_mesh(&p, &foot).unwrap();
        out.push((name.to_string(), std::fs::read(&p).unwrap()));
    }
    let p = dir.join("seed-ascii.ply");
    find::io::ply::write_ply(&p, &foot, find::io::PlyEncoding::Ascii).unwrap();
    out.push(("seed-ascii.ply".into(), std::fs::read(&p).unwrap()));
    let mut stl = String::from("solid seed\n");
    for f in &foot.faces {
        stl.push_str(" facet normal 0 0 0\n  outer loop\n");
        for &i in f {
            let v = foot.positions[i as usize];
            stl.push_str(&format!("   vertex {} {} {}\n", v.x, v.y, v.z));
        }
        stl.push_str("  endloop\n endfacet\n");
    }
    stl.push_str("endsolid seed\n");
    out.push(("seed-ascii.stl".into(), stl.into_bytes()));
    out
}

/// Extreme values a number in a text file may be replaced by.
const NUMBERS: [&str; 12] = [
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "4294967296",
    "1e39",
    "-2147483648",
    "99999999999999999999",
    "",
    "1.5",
    "0x10",
];

/// One seeded mutation of `bytes`: a byte flipped, a range deleted or duplicated, the file
/// cut short, random bytes inserted, a number token replaced by an extreme value, two lines
/// swapped — or several of them.
fn mutate(bytes: &[u8], rng: &mut rand::rngs::StdRng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for _ in 0..rng.random_range(1..=3) {
        if b.is_empty() {
            b.push(rng.random());
            continue;
        }
        let n = b.len();
        match rng.random_range(0..7) {
            0 => {
                let i = rng.random_range(0..n);
                b[i] ^= 1 << rng.random_range(0..8);
            }
            1 => {
                let i = rng.random_range(0..n);
                let j = (i + rng.random_range(1..64)).min(n);
                b.drain(i..j);
            }
            2 => {
                let i = rng.random_range(0..n);
                let j = (i + rng.random_range(1..256)).min(n);
                let chunk = b[i..j].to_vec();
                let at = rng.random_range(0..=b.len());
                b.splice(at..at, chunk);
            }
            3 => b.truncate(rng.random_range(0..n)),
            4 => {
                let at = rng.random_range(0..=n);
                let junk: Vec<u8> = (0..rng.random_range(1..16)).map(|_| rng.random()).collect();
                b.splice(at..at, junk);
            }
            5 => {
                // A number token (digits, sign, dot) replaced by an extreme value.
                let starts: Vec<usize> =
                    (1..n).filter(|&i| b[i].is_ascii_digit() && b[i - 1].is_ascii_whitespace()).collect();
                if let Some(&s) = starts.get(rng.random_range(0..starts.len().max(1))) {
                    let mut e = s;
                    while e < n && !b[e].is_ascii_whitespace() {
                        e += 1;
                    }
                    let v = NUMBERS[rng.random_range(0..NUMBERS.len())];
                    b.splice(s..e, v.bytes());
                }
            }
            _ => {
                let lines: Vec<usize> = (0..n).filter(|&i| b[i] == b'\n').collect();
                if lines.len() > 3 {
                    let i = rng.random_range(0..lines.len() - 2);
                    let (s, m, e) = (lines[i] + 1, lines[i + 1] + 1, lines[i + 2] + 1);
                    let (first, second) = (b[s..m].to_vec(), b[m..e].to_vec());
                    b.splice(s..e, second.into_iter().chain(first));
                }
            }
        }
    }
    b
}

/// A valid camera file (find-render's format) of two cameras, the seed of its mutations.
const CAMERAS: &[u8] = br#"[{"width": 32, "height": 32, "fov_y_deg": 30, "eye": [0.5, 0.0, 0.1], "at": [0.0, 0.0, 0.05], "up": [0, 0, 1], "znear": 0.01, "zfar": 10},
 {"width": 32, "height": 32, "fov_y_deg": 30, "eye": [0.0, 0.5, 0.1], "at": [0.0, 0.0, 0.05], "up": [0, 0, 1], "znear": 0.01, "zfar": 10}]"#;

fn ply_header(vertices: &str, faces: &str, extra_face_props: &str, format: &str) -> String {
    format!(
        "ply\nformat {format} 1.0\nelement vertex {vertices}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {faces}\nproperty list uchar int vertex_indices\n{extra_face_props}end_header\n"
    )
}

/// The hand-made cases: every failure issue 19 and the readers' own tests found, and the
/// shapes around them. All must be refused.
fn regression_cases() -> Vec<Case> {
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    // A 3-vertex ASCII PLY declaring `faces` faces, with `body` as its data: must fail.
    let ascii_ply = |name: &str, faces: &str, body: &str| {
        case(name, ply_header("3", faces, "", "ascii") + body, Kind::Mesh, true)
    };
    let mut v = vec![
        case("empty.obj", "", Kind::Mesh, true),
        case("comments.obj", "# nothing here\n# at all\n", Kind::Mesh, true),
        case("index-zero.obj", format!("{tri}f 0 1 2\n"), Kind::Mesh, true),
        case("index-past.obj", format!("{tri}f 1 2 4\n"), Kind::Mesh, true),
        case("index-huge.obj", format!("{tri}f 1 2 99999999999999999999\n"), Kind::Mesh, true),
        case("negative-past.obj", format!("{tri}f -1 -2 -4\n"), Kind::Mesh, true),
        case("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", Kind::Mesh, true),
        case("inf.obj", "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n", Kind::Mesh, true),
        case(
            "binary.obj",
            (0..4096u32).map(|i| (i.wrapping_mul(2654435761u32) >> 24) as u8).collect::<Vec<u8>>(),
            Kind::Mesh,
            true,
        ),
        case("not-utf8.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 \xff\n".to_vec(), Kind::Mesh, true),
        case("garbage.ply", "this is not a ply file\n", Kind::Mesh, true),
        case(
            "no-end-header.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n",
            Kind::Mesh,
            true,
        ),
        case(
            "unknown-format.ply",
            ply_header("3", "1", "", "ascii").replace("ascii", "utf16"),
            Kind::Mesh,
            true,
        ),
        ascii_ply("short-vertex.ply", "1", "0 0 0\n1 0\n0 1 0\n3 0 1 2\n"),
        ascii_ply("negative-index.ply", "1", "0 0 0\n1 0 0\n0 1 0\n3 0 1 -2\n"),
        ascii_ply("more-faces.ply", "1", "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 1\n"),
        ascii_ply("fewer-faces.ply", "5", "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
        ascii_ply("list-255.ply", "1", "0 0 0\n1 0 0\n0 1 0\n255 0 1 2\n"),
        case("stl-only-solid.stl", "solid\n", Kind::Mesh, true),
        case("stl-short.stl", vec![0u8; 83], Kind::Mesh, true),
        case("npy-bad-magic.npy", b"PK\x03\x04 a zip, not an array".to_vec(), Kind::Npy, true),
        case("cams-not-json.json", "{ this is not json", Kind::Cameras, true),
        case("cams-empty.json", "[]", Kind::Cameras, true),
        case(
            "cams-nan.json",
            r#"{"width": 32, "height": 32, "fov_y_deg": 30, "eye": [0, 0, NaN], "at": [0, 0, 0], "up": [0, 0, 1], "znear": 0.01, "zfar": 10}"#,
            Kind::Cameras,
            true,
        ),
        case(
            "cams-strings.json",
            r#"{"width": 32, "height": 32, "fov_y_deg": 30, "eye": "up", "at": [0, 0, 0], "up": [0, 0, 1], "znear": 0.01, "zfar": 10}"#,
            Kind::Cameras,
            true,
        ),
    ];
    // Lying binary PLY headers: a huge face count with a scalar face property (aborted
    // under a memory limit before), a huge vertex count, on a two-face body.
    for (name, vertices, faces) in [
        ("liar-faces.ply", "3", "4000000000"),
        ("liar-2e40.ply", "3", "1099511627776"),
        ("liar-vertices.ply", "4000000000", "2"),
    ] {
        let mut b =
            ply_header(vertices, faces, "property uchar quality\n", "binary_little_endian").into_bytes();
        for x in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
            b.extend_from_slice(&x.to_le_bytes());
        }
        for _ in 0..2 {
            b.push(3);
            for i in [0i32, 1, 2] {
                b.extend_from_slice(&i.to_le_bytes());
            }
            b.push(7);
        }
        // Not an abort from reserving the declared count: the body is short.
        v.push(Case { expect: Some("truncated"), ..case(name, b, Kind::Mesh, true) });
    }
    // Found by the fuzzing: a binary PLY with two of the three colour channels (the
    // column reader wrote colours it had not made room for). Valid: read, colours dropped.
    let mut b =
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
                 property float z\nproperty uchar red\nproperty uchar green\nelement face 1\n\
                 property list uchar int vertex_indices\nend_header\n"
            .as_bytes()
            .to_vec();
    for p in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]] {
        p.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        b.extend_from_slice(&[200, 100]);
    }
    b.push(3);
    [0i32, 1, 2].iter().for_each(|i| b.extend_from_slice(&i.to_le_bytes()));
    v.push(case("two-colours.ply", b, Kind::Mesh, false));
    // A binary STL whose count says 10⁹ triangles on a body of one.
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&1_000_000_000u32.to_le_bytes());
    stl.extend_from_slice(&[0u8; 50]);
    v.push(case("stl-liar.stl", stl, Kind::Mesh, true));
    // NPY: a huge declared shape on a tiny body, an object (pickle) array, trailing bytes.
    let npy = |header: &str, body: &[u8]| {
        let mut h = header.to_string();
        while !(10 + h.len() + 1).is_multiple_of(64) {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.extend_from_slice(body);
        b
    };
    v.push(case(
        "npy-huge.npy",
        npy("{'descr': '<f4', 'fortran_order': False, 'shape': (4000000000, 9), }", &[0; 8]),
        Kind::Npy,
        true,
    ));
    v.push(case(
        "npy-pickle.npy",
        npy("{'descr': '|O', 'fortran_order': False, 'shape': (1,), }", b"\x80\x04cos\nsystem\n"),
        Kind::Npy,
        true,
    ));
    v.push(case(
        "npy-trailing.npy",
        npy("{'descr': '<f4', 'fortran_order': False, 'shape': (9,), }", &[0; 40]),
        Kind::Npy,
        true,
    ));
    v.push(case(
        "npy-strings.npy",
        npy("{'descr': '<U3', 'fortran_order': False, 'shape': (9,), }", &[0; 108]),
        Kind::Npy,
        true,
    ));
    v
}

/// The seeded mutations: `per_seed` of each seed mesh, and of an NPY and a camera file.
fn mutated_cases(dir: &Path, per_seed: usize, seed: u64) -> Vec<Case> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut out = Vec::new();
    for (name, bytes) in seeds(dir) {
        let (stem, ext) = name.rsplit_once('.').unwrap();
        for k in 0..per_seed {
            out.push(case(&format!("{stem}-m{k:03}.{ext}"), mutate(&bytes, &mut rng), Kind::Mesh, false));
        }
    }
    let arr = find::io::NpyArray::from_f32(vec![0.0; 9], &[9]).unwrap();
    let npy = dir.join("seed.npy");
    find::io::npy::write_npy(&npy, &arr).unwrap();
    let npy = std::fs::read(&npy).unwrap();
    for k in 0..per_seed {
        out.push(case(&format!("seed-m{k:03}.npy"), mutate(&npy, &mut rng), Kind::Npy, false));
        out.push(case(&format!("cams-m{k:03}.json"), mutate(CAMERAS, &mut rng), Kind::Cameras, false));
    }
    out
}

/// The commands that read a case of `kind` from `input`, writing into `out` (a fresh
/// folder): (tool, arguments).
fn commands(kind: Kind, input: &Path, out: &Path, fixtures: &Fixtures) -> Vec<(&'static str, Vec<String>)> {
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let i = s(input);
    match kind {
        Kind::Mesh => vec![
            ("find-info", vec![i.clone()]),
            (
                "find-template-resample",
                vec![i.clone(), "--faces".into(), "40".into(), "-o".into(), s(&out.join("r.ply"))],
            ),
            (
                "find-slice",
                vec![
                    i.clone(),
                    "-o".into(),
                    s(&out.join("s.ply")),
                    "--transform".into(),
                    s(&out.join("t.npy")),
                ],
            ),
            (
                "find-render",
                vec![
                    i.clone(),
                    "--views".into(),
                    "2".into(),
                    "--size".into(),
                    "32".into(),
                    "-o".into(),
                    s(&out.join("views")),
                ],
            ),
            ("find-measure", vec![i.clone(), "--json".into()]),
            (
                "find-eval",
                vec![
                    s(&fixtures.template),
                    i.clone(),
                    "--samples".into(),
                    "200".into(),
                    "--views".into(),
                    "1".into(),
                    "--view-size".into(),
                    "32".into(),
                    "--errors-ply".into(),
                    s(&out.join("e.ply")),
                ],
            ),
            (
                "find-register",
                vec![
                    "-t".into(),
                    s(&fixtures.template),
                    "-s".into(),
                    i,
                    "--steps".into(),
                    "3".into(),
                    "--init-candidates".into(),
                    "2".into(),
                    "--init-steps".into(),
                    "2".into(),
                    "-o".into(),
                    s(&out.join("p.npy")),
                ],
            ),
        ],
        Kind::Npy => vec![
            (
                "find-slice",
                vec![s(&fixtures.capped), "--cap-mask".into(), i.clone(), "-o".into(), s(&out.join("s.ply"))],
            ),
            (
                "find-register",
                vec![
                    "-t".into(),
                    s(&fixtures.template),
                    "--params".into(),
                    i,
                    "--registered".into(),
                    s(&out.join("m.ply")),
                ],
            ),
        ],
        Kind::Cameras => vec![(
            "find-render",
            vec![s(&fixtures.template), "--cameras".into(), i, "-o".into(), s(&out.join("views"))],
        )],
    }
}

struct Fixtures {
    /// A small closed foot (the template of find-register, the mesh of find-render).
    template: PathBuf,
    /// A small foot whose cap faces a mask can name (find-slice --cap-mask).
    capped: PathBuf,
}

/// The 4 GiB address-space limit, in KiB for `ulimit -v`.
const MEMORY_LIMIT_KIB: u64 = 4 << 20;

/// Runs `tool args` under the memory limit and the guard; checks what every run must hold
/// and returns the exit code.
fn run_case(tool: &str, args: &[String], c: &Case, out: &Path, guard: Duration) -> i32 {
    let exe = util::bin(tool).get_program().to_owned();
    let mut cmd = Command::new("sh");
    cmd.arg("-c").arg(format!("ulimit -v {MEMORY_LIMIT_KIB}; exec \"$0\" \"$@\"")).arg(&exe).args(args);
    cmd.env_remove("FIND_STRICT");
    let t0 = std::time::Instant::now();
    let o = util::run_with_timeout(&mut cmd, guard)
        .unwrap_or_else(|| panic!("{tool} {}: still running after {guard:?}", c.name));
    let took = t0.elapsed();
    let err = String::from_utf8_lossy(&o.stderr);
    let code = o
        .status
        .code()
        .unwrap_or_else(|| panic!("{tool} {}: killed by a signal ({:?}): {err}", c.name, o.status));
    assert!(code == 0 || code == 1, "{tool} {}: exit {code} after {took:?}: {err}", c.name);
    assert!(!err.contains("panicked"), "{tool} {}: a panic: {err}", c.name);
    if code == 1 {
        let first = err.lines().next().unwrap_or("");
        assert!(first.starts_with(&format!("{tool}: ")), "{tool} {}: {err}", c.name);
        assert!(err.contains(&c.name), "{tool} {}: the message does not name the file: {err}", c.name);
    }
    if c.must_fail {
        assert_eq!(code, 1, "{tool} {}: a bad input accepted: {err}", c.name);
    }
    if let Some(want) = c.expect {
        assert!(err.to_lowercase().contains(want), "{tool} {}: '{want}' not in: {err}", c.name);
    }
    // Nothing half-written: after a failure nothing at all, and never a temporary.
    let left: Vec<String> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!left.iter().any(|n| n.starts_with('.')), "{tool} {}: temporaries left: {left:?}", c.name);
    if code == 1 {
        assert!(left.is_empty(), "{tool} {}: a failed run left {left:?}: {err}", c.name);
    }
    code
}

/// The corpus through every tool (see the module doc). Prints the counts.
#[test]
fn malformed_inputs_through_every_tool() {
    let dir = tempdir();
    let d = dir.path();
    let template = d.join("template.ply");
    find::io::write_mesh(&template, &find::shapes::foot(4)).unwrap();
    let capped = d.join("capped.ply");
    let mut closed = find::shapes::foot(4);
    closed.face_attributes.clear();
    find::io::write_mesh(&capped, &closed).unwrap();
    let fixtures = Fixtures { template, capped };
    let per_seed: usize =
        std::env::var("FIND_CORPUS_MUTATIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(30);
    let mut cases = regression_cases();
    cases.extend(mutated_cases(d, per_seed, 19));
    let inputs = d.join("inputs");
    std::fs::create_dir_all(&inputs).unwrap();
    let guard = Duration::from_secs(30);
    let t0 = std::time::Instant::now();
    // Two workers: the cases are independent.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let counts = std::sync::Mutex::new((0usize, 0usize));
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(c) = cases.get(k) else { break };
                let input = inputs.join(&c.name);
                std::fs::write(&input, &c.bytes).unwrap();
                let tools = commands(c.kind, &input, d, &fixtures).len();
                for j in 0..tools {
                    let out = d.join(format!("out-{k}-{j}"));
                    std::fs::create_dir_all(&out).unwrap();
                    let (tool, args) = commands(c.kind, &input, &out, &fixtures).swap_remove(j);
                    let code = run_case(tool, &args, c, &out, guard);
                    let _ = std::fs::remove_dir_all(&out);
                    let mut n = counts.lock().unwrap();
                    n.0 += 1;
                    n.1 += (code == 1) as usize;
                }
            });
        }
    });
    let (runs, refused) = counts.into_inner().unwrap();
    eprintln!(
        "malformed corpus: {} cases, {runs} runs ({refused} refused, {} accepted) in {:.1} s",
        cases.len(),
        runs - refused,
        t0.elapsed().as_secs_f64()
    );
    assert!(runs > 200, "{runs} runs");
}

/// Every parser, in-process, on seeded mutations of valid files: a value or an error, never
/// a panic. `FIND_FUZZ_ITERATIONS` (default 2000 per parser) sets the run's size.
#[test]
fn parsers_survive_mutations() {
    let dir = tempdir();
    let d = dir.path();
    let n: usize = std::env::var("FIND_FUZZ_ITERATIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(2000);
    let mut rng = rand::rngs::StdRng::seed_from_u64(20);
    let t0 = std::time::Instant::now();
    let mut parsed = 0usize;
    let mut total = 0usize;
    let seeds = seeds(d);
    let arr = find::io::NpyArray::from_f32((0..27).map(|i| i as f32).collect(), &[3, 9]).unwrap();
    let npy_path = d.join("a.npy");
    find::io::npy::write_npy(&npy_path, &arr).unwrap();
    let npy = std::fs::read(&npy_path).unwrap();
    for _ in 0..n {
        for (name, bytes) in &seeds {
            let m = mutate(bytes, &mut rng);
            let fmt = find::io::MeshFormat::from_path(Path::new(name)).unwrap();
            for lenient in [false, true] {
                let r = std::panic::catch_unwind(|| {
                    if lenient {
                        find::io::read_mesh_from_lenient(&mut &m[..], fmt, Path::new(name)).map(|_| ())
                    } else {
                        find::io::read_mesh_from(&mut &m[..], fmt, Path::new(name)).map(|_| ())
                    }
                });
                let r = r.unwrap_or_else(|_| {
                    let p = d.join(format!("panic-{name}"));
                    std::fs::write(&p, &m).unwrap();
                    panic!("the {name} parser panicked on the input kept at {}", p.display())
                });
                total += 1;
                parsed += r.is_ok() as usize;
            }
        }
        let m = mutate(&npy, &mut rng);
        let r = std::panic::catch_unwind(|| find::io::npy::read_npy_from(&mut &m[..]).map(|_| ()));
        assert!(r.is_ok(), "the NPY parser panicked on {m:?}");
        total += 1;
        parsed += r.unwrap().is_ok() as usize;
        let m = mutate(CAMERAS, &mut rng);
        let text = String::from_utf8_lossy(&m).into_owned();
        let r = std::panic::catch_unwind(|| {
            find::render::camera::parse_cameras(&text, Path::new("c.json")).map(|_| ())
        });
        assert!(r.is_ok(), "the camera parser panicked on {text}");
        total += 1;
        parsed += r.unwrap().is_ok() as usize;
    }
    eprintln!(
        "fuzzing: {total} parses of mutated inputs ({parsed} read, {} refused) in {:.1} s",
        total - parsed,
        t0.elapsed().as_secs_f64()
    );
}

/// A temporary's name (`.NAME.PID-K.tmp` and the like): hidden, but not a folder's marker.
fn is_temporary(name: &str) -> bool {
    name.starts_with('.') && name != find::io::folder::MARKER
}

/// Every file under `dir` (relative path → bytes), temporaries included.
fn snapshot(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap_or_default());
            }
        }
    }
    out
}

/// One writer to kill: its arguments (with `{OUT}` for the output folder), the inputs it
/// needs made first, and the outputs (relative to `{OUT}`) to check.
struct Writer {
    tool: &'static str,
    args: Vec<String>,
    outputs: Vec<&'static str>,
    /// Whole folders written as one (a dataset, a views folder): compared as a set.
    folders: Vec<&'static str>,
}

/// Kill tests: each tool that writes is SIGKILLed at several points of its run (fractions
/// of its measured time) over a previous version of its outputs. After each kill every
/// output file is either the previous version or the complete new one (bitwise the output of
/// an unkilled run), every output folder is either the old whole folder or the new whole
/// folder, and a rerun of the same command completes and leaves no temporary behind (what
/// the killed run left is removed by the next write of the same target).
#[test]
fn a_killed_writer_leaves_the_old_or_the_new_never_half() {
    let dir = tempdir();
    let d = dir.path();
    let big = d.join("big.ply");
    find::io::write_mesh(&big, &find::shapes::foot(60)).unwrap();
    let scan = d.join("scan.ply");
    find::io::write_mesh(&scan, &find::shapes::raw_scan(60, 2).0).unwrap();
    let template = d.join("template.ply");
    find::io::write_mesh(&template, &find::shapes::raw_scan(20, 9).0).unwrap();
    let foot = d.join("foot.ply");
    find::io::write_mesh(&foot, &find::shapes::foot(40)).unwrap();
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let a = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let writers = vec![
        Writer {
            tool: "find-template-resample",
            args: [
                vec![s(&big)],
                a(&["--faces", "3000", "-o", "{OUT}/r.ply", "--map", "{OUT}/map.npy", "-q"]),
            ]
            .concat(),
            outputs: vec!["r.ply", "map.npy"],
            folders: vec![],
        },
        Writer {
            tool: "find-slice",
            args: [vec![s(&scan)], a(&["-o", "{OUT}/s.obj", "--transform", "{OUT}/t.npy", "-q"])].concat(),
            outputs: vec!["s.obj", "t.npy"],
            folders: vec![],
        },
        Writer {
            tool: "find-render",
            args: [
                vec![s(&big)],
                a(&[
                    "--views",
                    "12",
                    "--size",
                    "160",
                    "--mode",
                    "rgb",
                    "-o",
                    "{OUT}/views",
                    "--contact-sheet",
                    "{OUT}/sheet.png",
                    "-q",
                ]),
            ]
            .concat(),
            outputs: vec!["sheet.png"],
            folders: vec!["views"],
        },
        Writer {
            tool: "find-register",
            args: [
                a(&["-t"]),
                vec![s(&template)],
                a(&["-s"]),
                vec![s(&scan)],
                a(&["-o", "{OUT}/p.npy", "--registered", "{OUT}/moved.ply", "--steps", "150", "-q"]),
            ]
            .concat(),
            outputs: vec!["p.npy", "p.json", "moved.ply"],
            folders: vec![],
        },
        Writer {
            tool: "find-measure",
            args: [
                vec![s(&foot)],
                a(&["--json", "--landmarks-ply", "{OUT}/lm.ply", "--picture", "{OUT}/pic.png"]),
            ]
            .concat(),
            outputs: vec!["lm.ply", "pic.png"],
            folders: vec![],
        },
        Writer {
            tool: "find-synth",
            args: a(&[
                "-o",
                "{OUT}/ds",
                "--subjects",
                "2",
                "--scans-per-subject",
                "1",
                "--faces",
                "3000",
                "--texture-size",
                "64",
                "--force",
                "-q",
                "-j",
                "1",
            ]),
            outputs: vec![],
            folders: vec!["ds"],
        },
    ];
    let fractions = [0.1, 0.25, 0.4, 0.55, 0.7];
    let (mut trials, mut with_temporaries, mut finished) = (0, 0, 0);
    for w in &writers {
        let command = |out: &Path| {
            let mut c = util::bin(w.tool);
            c.args(w.args.iter().map(|x| x.replace("{OUT}", &s(out))));
            c
        };
        // The old version (a first run with other settings is not needed: an unkilled run's
        // outputs, with every byte changed, are a previous version that differs throughout).
        let reference_dir = d.join(format!("ref-{}", w.tool));
        std::fs::create_dir_all(&reference_dir).unwrap();
        let t0 = std::time::Instant::now();
        let o = util::run(&mut command(&reference_dir));
        assert!(o.status.success(), "{}: {}", w.tool, String::from_utf8_lossy(&o.stderr));
        let took = t0.elapsed();
        let reference = snapshot(&reference_dir);
        // A folder's marker (find::io::folder) is kept as it is: --force replaces only a
        // folder the tool marked as its own.
        let old: std::collections::BTreeMap<String, Vec<u8>> = reference
            .iter()
            .map(|(k, v)| {
                let keep = k.ends_with(find::io::folder::MARKER);
                (k.clone(), v.iter().map(|b| if keep { *b } else { b ^ 0x5a }).collect())
            })
            .collect();
        for &f in &fractions {
            let out = d.join(format!("kill-{}-{f}", w.tool));
            for (k, v) in &old {
                let p = out.join(k);
                std::fs::create_dir_all(p.parent().unwrap()).unwrap();
                std::fs::write(&p, v).unwrap();
            }
            let mut child = command(&out)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(took.mul_f64(f));
            let _ = child.kill();
            let _ = child.wait();
            trials += 1;
            let now = snapshot(&out);
            with_temporaries += now.keys().any(|k| k.split('/').any(is_temporary)) as usize;
            finished += (now == reference) as usize;
            let visible =
                |m: &std::collections::BTreeMap<String, Vec<u8>>, name: &str| -> Vec<(String, Vec<u8>)> {
                    m.iter()
                        .filter(|(k, _)| {
                            let first = k.split('/').next().unwrap();
                            first == name && !k.split('/').any(is_temporary)
                        })
                        .map(|(k, v)| (k.clone(), v.clone()))
                        .collect()
                };
            for name in &w.outputs {
                let (got, o, r) = (now.get(*name), old.get(*name), reference.get(*name));
                assert!(
                    got == o || got == r,
                    "{} killed at {f}: {name} is neither the old nor the new file",
                    w.tool
                );
            }
            for name in &w.folders {
                let got = visible(&now, name);
                assert!(
                    got == visible(&old, name) || got == visible(&reference, name),
                    "{} killed at {f}: the folder {name} is neither the old nor the new one ({} files)",
                    w.tool,
                    got.len()
                );
            }
            // The rerun completes and cleans up after the killed run.
            let o = util::run(&mut command(&out));
            assert!(
                o.status.success(),
                "{} rerun after a kill at {f}: {}",
                w.tool,
                String::from_utf8_lossy(&o.stderr)
            );
            let after = snapshot(&out);
            let temporaries: Vec<&String> = after.keys().filter(|k| k.split('/').any(is_temporary)).collect();
            assert!(temporaries.is_empty(), "{} rerun after a kill at {f} left {temporaries:?}", w.tool);
            let top: Vec<String> = std::fs::read_dir(&out)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            assert!(!top.iter().any(|n| is_temporary(n)), "{} rerun left {top:?}", w.tool);
            for name in w.outputs.iter().chain(&w.folders) {
                assert_eq!(visible(&after, name), visible(&reference, name), "{} rerun: {name}", w.tool);
            }
        }
    }
    eprintln!(
        "kill tests: {trials} kills of {} writers ({with_temporaries} left temporaries for the rerun to remove, \
         {finished} came after the run had finished)",
        writers.len()
    );
    assert!(with_temporaries > 0, "no kill came during a write: the test tests nothing");
}
