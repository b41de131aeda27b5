//! `find::register` and `find-register`: known transforms recovered on a procedural foot
//! and on the real FIND template (clean, and with noise and holes), chamfer values
//! against scipy's cKDTree on the same samples, and the tool's contract on bad input.

use crate::util::{self, bin, run, run_ok, stderr, tempdir};
use find::register::params::rotation_angle_between;
use find::register::{self, ChamferOptions, Convention, Distance, Params, RegisterOptions};
use find::Mesh;
use glam::{DMat3, DQuat, DVec3, Vec3};
use rand::{Rng, SeedableRng};
use std::path::Path;

/// A random transform in the ranges of issue 6: any rotation (uniform), scale 0.8–1.2 per
/// axis, translation ±5 cm per axis.
fn random_params(rng: &mut rand::rngs::StdRng, convention: Convention) -> Params {
    // A uniform rotation from a normalised 4D Gaussian (Marsaglia-free but uniform).
    let q = loop {
        let v: [f64; 4] = std::array::from_fn(|_| rng.random::<f64>() * 2.0 - 1.0);
        let n2: f64 = v.iter().map(|x| x * x).sum();
        if n2 > 1e-4 && n2 <= 1.0 {
            break DQuat::from_xyzw(v[0], v[1], v[2], v[3]).normalize();
        }
    };
    let m = DMat3::from_quat(q);
    let scale =
        DVec3::new(rng.random_range(0.8..1.2), rng.random_range(0.8..1.2), rng.random_range(0.8..1.2));
    let t = DVec3::new(
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.05..0.05),
    );
    Params::from_linear(m, scale, t, convention)
}

/// Errors of a recovered registration: rotation (degrees), translation (mm), the largest
/// relative scale error (%).
fn errors(got: &Params, truth: &Params, convention: Convention) -> (f64, f64, f64) {
    let angle = rotation_angle_between(got.linear(convention), truth.linear(convention)).to_degrees();
    let dt = (got.translation - truth.translation).length() * 1e3;
    let ds = ((got.scale - truth.scale) / truth.scale).abs().max_element() * 100.0;
    (angle, dt, ds)
}

/// Gaussian noise of standard deviation `sigma` (metres) on every vertex.
fn add_noise(mesh: &mut Mesh, sigma: f32, seed: u64) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut gauss = || {
        // Box–Muller.
        let (u, v): (f32, f32) = (rng.random::<f32>().max(1e-12), rng.random());
        (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
    };
    for p in &mut mesh.positions {
        *p += Vec3::new(gauss(), gauss(), gauss()) * sigma;
    }
}

/// Cuts `count` round holes of radius `radius` (metres) around random vertices.
fn cut_holes(mesh: &mut Mesh, count: usize, radius: f32, seed: u64) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let centres: Vec<Vec3> =
        (0..count).map(|_| mesh.positions[rng.random_range(0..mesh.positions.len())]).collect();
    let keep: Vec<bool> = (0..mesh.face_count())
        .map(|f| {
            let c = mesh.triangle(f).iter().copied().sum::<Vec3>() / 3.0;
            centres.iter().all(|&o| c.distance(o) > radius)
        })
        .collect();
    mesh.retain_faces(&keep);
    mesh.remove_unreferenced_vertices();
}

struct Trial {
    worst: (f64, f64, f64),
}

/// Registers `template` to `scan_base` moved by `count` random transforms and returns the
/// worst errors. `damage` is applied to each moved scan (noise, holes).
fn trials(
    template: &Mesh,
    scan_base: &Mesh,
    count: usize,
    seed: u64,
    options: &RegisterOptions,
    damage: &dyn Fn(&mut Mesh, u64),
) -> Trial {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut worst = (0f64, 0f64, 0f64);
    for k in 0..count {
        let truth = random_params(&mut rng, options.convention);
        let mut scan = truth.apply_mesh(options.convention, scan_base);
        damage(&mut scan, seed * 100 + k as u64);
        let r = register::register(template, &scan, options, &|| {}).expect("registration succeeds");
        let e = errors(&r.params, &truth, options.convention);
        eprintln!(
            "trial {k}: truth {:?}\n  got {:?}\n  errors {:.3}° {:.3} mm {:.3} %, mean distance {:.3} mm",
            truth.to_f32_array(),
            r.params.to_f32_array(),
            e.0,
            e.1,
            e.2,
            r.chamfer.mean_distance * 1e3
        );
        worst = (worst.0.max(e.0), worst.1.max(e.1), worst.2.max(e.2));
    }
    Trial { worst }
}

fn assert_within(t: &Trial, deg: f64, mm: f64, pct: f64) {
    let (a, d, s) = t.worst;
    assert!(
        a < deg && d < mm && s < pct,
        "worst errors {a:.3}° {d:.3} mm {s:.3} % (limits {deg}° {mm} mm {pct} %)"
    );
}

/// Options for the tests: fewer samples and steps than the tool's defaults, so a
/// registration takes a few seconds in the debug profile.
fn test_options() -> RegisterOptions {
    RegisterOptions { samples: 3000, steps: 300, init_steps: 30, ..RegisterOptions::DEFAULT }
}

fn find_template() -> Option<Mesh> {
    let dir = util::shared_data()?;
    Some(find::io::read_mesh(&dir.join("find-template/template.obj")).expect("read the FIND template"))
}

#[test]
fn recovers_random_transforms_of_a_procedural_foot() {
    // The scan is a finer tessellation of the same surface, so no sample coincides.
    let (template, scan) = (find::shapes::foot(16), find::shapes::foot(23));
    for convention in [Convention::RowVector, Convention::ColumnVector] {
        let opts = RegisterOptions { convention, ..test_options() };
        let t = trials(&template, &scan, 2, 11 + convention as u64, &opts, &|_, _| {});
        assert_within(&t, 1.0, 1.0, 0.5);
    }
}

#[test]
fn recovers_random_transforms_of_the_find_template() {
    let Some(template) = find_template() else { return };
    let t = trials(&template, &template, 2, 21, &test_options(), &|_, _| {});
    assert_within(&t, 1.0, 1.0, 0.5);
}

/// 0.5 mm of vertex noise and three holes of 1.5 cm radius, with a 5 % trimmed chamfer.
fn noisy_with_holes(mesh: &mut Mesh, seed: u64) {
    add_noise(mesh, 0.0005, seed);
    cut_holes(mesh, 3, 0.015, seed + 1);
}

#[test]
fn recovers_transforms_of_a_noisy_holed_procedural_foot() {
    let (template, scan) = (find::shapes::foot(16), find::shapes::foot(23));
    let opts =
        RegisterOptions { chamfer: ChamferOptions { trim: 0.05, ..Default::default() }, ..test_options() };
    let t = trials(&template, &scan, 2, 31, &opts, &noisy_with_holes);
    assert_within(&t, 2.0, 2.0, 1.0);
}

#[test]
fn recovers_transforms_of_a_noisy_holed_find_template() {
    let Some(template) = find_template() else { return };
    let opts =
        RegisterOptions { chamfer: ChamferOptions { trim: 0.05, ..Default::default() }, ..test_options() };
    let t = trials(&template, &template, 2, 41, &opts, &noisy_with_holes);
    assert_within(&t, 2.0, 2.0, 1.0);
}

/// Writes points as text, one `x y z` per line, with the shortest decimal that reads back
/// as the same f32.
fn write_points(path: &Path, points: &[Vec3]) {
    let s: String = points.iter().map(|p| format!("{} {} {}\n", p.x, p.y, p.z)).collect();
    std::fs::write(path, s).unwrap();
}

#[test]
fn chamfer_matches_scipy_ckdtree_on_the_same_samples() {
    let Some(py) = util::python() else { return };
    let foot = find::shapes::foot(20);
    let moved = Params {
        translation: DVec3::new(0.004, -0.003, 0.002),
        rotation: DVec3::new(0.05, -0.03, 0.08),
        scale: DVec3::new(1.02, 0.97, 1.0),
    }
    .apply_mesh(Convention::RowVector, &foot);
    let a: Vec<Vec3> = foot.sample_surface_points(5000, 1);
    let b: Vec<Vec3> = moved.sample_surface_points(5000, 2);
    let dir = tempdir();
    let (pa, pb) = (dir.path().join("a.txt"), dir.path().join("b.txt"));
    write_points(&pa, &a);
    write_points(&pb, &b);
    for trim in [0.0f32, 0.1] {
        let v = util::json(&util::run_python(&py, "chamfer.py", &[&pa, &pb, &trim.to_string()]));
        for distance in [Distance::Squared, Distance::Euclidean] {
            let ours = find::geometry::chamfer::chamfer(&a, &b, &ChamferOptions { distance, trim }).unwrap();
            let key = distance.name();
            let (f, bw) = (v[key]["forward"].as_f64().unwrap(), v[key]["backward"].as_f64().unwrap());
            for (o, s) in [(ours.forward, f), (ours.backward, bw)] {
                let rel = (o - s).abs() / s;
                assert!(rel < 1e-5, "{key} trim {trim}: ours {o:e}, scipy {s:e} (relative {rel:e})");
            }
        }
    }
}

// ---- the tool ----

/// A template (foot, 1200 faces) and a scan (a finer foot moved by `truth`) in `dir`.
fn write_pair(dir: &Path, truth: &Params) -> (std::path::PathBuf, std::path::PathBuf) {
    let t = dir.join("template.ply");
    let s = dir.join("scan.ply");
    find::io::write_mesh(&t, &find::shapes::foot(10)).unwrap();
    find::io::write_mesh(&s, &truth.apply_mesh(Convention::RowVector, &find::shapes::foot(14))).unwrap();
    (t, s)
}

const FAST: [&str; 6] = ["--samples", "1500", "--steps", "200", "--init-steps", "20"];

fn truth() -> Params {
    Params {
        translation: DVec3::new(0.02, -0.01, 0.03),
        rotation: DVec3::new(0.4, 2.5, -1.0),
        scale: DVec3::new(1.1, 0.95, 0.9),
    }
}

/// `find-register --template T --scan S -o OUT`, for more arguments.
fn register_one(t: &Path, s: &Path, out: &Path) -> std::process::Command {
    let mut c = bin("find-register");
    c.arg("--template").arg(t).arg("--scan").arg(s).arg("-o").arg(out);
    c
}

#[test]
fn tool_registers_one_scan_and_writes_params_sidecar_and_mesh() {
    let dir = tempdir();
    let (t, s) = write_pair(dir.path(), &truth());
    let out = dir.path().join("reg.npy");
    let mesh_out = dir.path().join("registered.ply");
    run_ok(register_one(&t, &s, &out).arg("--registered").arg(&mesh_out).args(FAST));
    let a = find::io::npy::read_npy(&out).unwrap();
    assert_eq!(a.shape, vec![9]);
    assert_eq!(a.dtype_name(), "float32");
    let got = Params::from_values(&a.to_f64_vec().unwrap()).unwrap();
    let (deg, mm, pct) = errors(&got, &truth(), Convention::RowVector);
    assert!(deg < 2.0 && mm < 2.0 && pct < 1.0, "{deg}° {mm} mm {pct} %");
    let side = util::json(&std::fs::read_to_string(dir.path().join("reg.json")).unwrap());
    assert_eq!(side["convention"], "row");
    assert_eq!(side["order"][3], "rx");
    assert_eq!(side["iterations"], 200 + 4 * 20);
    // The chamfer reported is mostly sample spacing (2000 samples are ~5 mm apart on this
    // foot): it is no more than 10 % above the chamfer of the true transform on samples
    // drawn the same way.
    let mm_mean = side["chamfer_mm"].as_f64().unwrap();
    let (tm, sm) = (find::io::read_mesh(&t).unwrap(), find::io::read_mesh(&s).unwrap());
    let at_truth = register::evaluate(
        &tm,
        &sm,
        &truth(),
        Convention::RowVector,
        2000,
        ChamferOptions::default(),
        0x3417,
    )
    .unwrap();
    assert!(
        mm_mean > 0.0 && mm_mean < 1.1 * at_truth.mean_distance * 1e3,
        "chamfer {mm_mean} mm vs {at_truth:?}"
    );
    // The registered mesh is the template moved by the written parameters.
    let reg = find::io::read_mesh(&mesh_out).unwrap();
    let template = find::io::read_mesh(&t).unwrap();
    let p32 = Params::from_values(&a.to_f64_vec().unwrap()).unwrap();
    for (i, &p) in template.positions.iter().enumerate().step_by(37) {
        assert!(reg.positions[i].distance(p32.apply(Convention::RowVector, p)) < 1e-6);
    }
    // Same seed, same bytes.
    let out2 = dir.path().join("reg2.npy");
    run_ok(register_one(&t, &s, &out2).args(FAST));
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&out2).unwrap());
}

#[test]
fn tool_registers_a_folder_of_scans_into_a_folder() {
    let dir = tempdir();
    let (t, s) = write_pair(dir.path(), &truth());
    let scans = dir.path().join("scans");
    std::fs::create_dir(&scans).unwrap();
    std::fs::rename(&s, scans.join("a.ply")).unwrap();
    let second = Params { translation: DVec3::new(-0.03, 0.0, 0.01), ..truth() };
    find::io::write_mesh(
        &scans.join("b.obj"),
        &second.apply_mesh(Convention::RowVector, &find::shapes::foot(12)),
    )
    .unwrap();
    let out = dir.path().join("params");
    run_ok(
        bin("find-register")
            .arg("--template")
            .arg(&t)
            .arg("--scans")
            .arg(&scans)
            .arg("-o")
            .arg(&out)
            .args(FAST),
    );
    for (name, want) in [("a", truth()), ("b", second)] {
        let a = find::io::npy::read_npy(&out.join(format!("{name}.npy"))).unwrap();
        let got = Params::from_values(&a.to_f64_vec().unwrap()).unwrap();
        let (deg, mm, _) = errors(&got, &want, Convention::RowVector);
        assert!(deg < 2.0 && mm < 2.0, "{name}: {deg}° {mm} mm");
        assert!(out.join(format!("{name}.json")).exists());
    }
}

/// Runs the tool expecting failure: exit 1, one line naming `names`, no file in `out`.
fn assert_fails(args: &[&std::ffi::OsStr], names: &str, out: &Path) {
    let o = run(bin("find-register").args(args));
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
    assert!(e.starts_with("find-register: ") && e.contains(names), "{e}");
    assert!(!out.exists(), "{} was written", out.display());
    let leftovers: Vec<_> = std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn tool_refuses_bad_input_with_one_line_and_writes_nothing() {
    let dir = tempdir();
    let d = dir.path();
    let (t, s) = write_pair(d, &truth());
    let out = d.join("out.npy");
    let os = |p: &Path| p.as_os_str().to_owned();
    let args = |template: &Path, scan: &Path| -> Vec<std::ffi::OsString> {
        let mut v: Vec<std::ffi::OsString> =
            vec!["--template".into(), os(template), "--scan".into(), os(scan), "-o".into(), os(&out)];
        v.extend(FAST.iter().map(|s| s.into()));
        v
    };
    let call = |v: Vec<std::ffi::OsString>, names: &str| {
        let refs: Vec<&std::ffi::OsStr> = v.iter().map(|s| s.as_os_str()).collect();
        assert_fails(&refs, names, &out);
    };
    // An empty mesh (no faces).
    let empty = d.join("empty.ply");
    find::io::write_mesh(&empty, &Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![])).unwrap();
    call(args(&t, &empty), "empty.ply: scan: the mesh has no faces");
    // A degenerate template (all faces of zero area).
    let flat = d.join("flat.ply");
    find::io::write_mesh(&flat, &Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0], vec![[0, 1, 2]]))
        .unwrap();
    call(args(&flat, &s), "flat.ply: template: the mesh has zero surface area");
    // NaN coordinates (written as text).
    let nan = d.join("nan.obj");
    std::fs::write(&nan, "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n").unwrap();
    call(args(&t, &nan), "nan.obj");
    // A scan in millimetres.
    let mm = d.join("mm.ply");
    find::io::write_mesh(
        &mm,
        &Params { scale: DVec3::splat(1000.0), ..Params::IDENTITY }
            .apply_mesh(Convention::RowVector, &find::shapes::foot(8)),
    )
    .unwrap();
    call(args(&t, &mm), "millimetres");
    // A scan far away, without the initialisation that would find it.
    let far = d.join("far.ply");
    find::io::write_mesh(
        &far,
        &Params { translation: DVec3::new(5.0, 0.0, 0.0), ..Params::IDENTITY }
            .apply_mesh(Convention::RowVector, &find::shapes::foot(8)),
    )
    .unwrap();
    let mut v = args(&t, &far);
    v.push("--no-init".into());
    call(v, "far.ply: the registration did not converge");
    // A starting parameter file of the wrong size, and one with a NaN.
    let bad = d.join("bad.npy");
    find::io::npy::write_npy(&bad, &find::io::NpyArray::from_f32(vec![0.0; 6], &[6]).unwrap()).unwrap();
    let mut v = args(&t, &s);
    v.extend(["--params".into(), os(&bad)]);
    call(v, "bad.npy: the parameter array has shape [6]");
    // Nine values as a 3×3 matrix are not nine parameters.
    let square = d.join("square.npy");
    let nine = Params::IDENTITY.to_f32_array().to_vec();
    find::io::npy::write_npy(&square, &find::io::NpyArray::from_f32(nine, &[3, 3]).unwrap()).unwrap();
    let mut v = args(&t, &s);
    v.extend(["--params".into(), os(&square)]);
    call(v, "square.npy: the parameter array has shape [3, 3]");
    let nanp = d.join("nanp.npy");
    let mut vals = Params::IDENTITY.to_f32_array().to_vec();
    vals[4] = f32::NAN;
    find::io::npy::write_npy(&nanp, &find::io::NpyArray::from_f32(vals, &[9]).unwrap()).unwrap();
    let mut v = args(&t, &s);
    v.extend(["--params".into(), os(&nanp)]);
    call(v, "nanp.npy: entry 4");
    // Usage errors: exit 2.
    let o = run(bin("find-register").arg("--template").arg(&t).arg("-o").arg(&out));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = run(bin("find-register")
        .arg("--template")
        .arg(&t)
        .arg("--scan")
        .arg(&s)
        .arg("-o")
        .arg(&out)
        .args(["--trim", "1.5"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn tool_applies_given_parameters_without_a_scan() {
    let dir = tempdir();
    let d = dir.path();
    let (t, _) = write_pair(d, &truth());
    let p = d.join("p.npy");
    find::io::npy::write_npy(
        &p,
        &find::io::NpyArray::from_f32(truth().to_f32_array().to_vec(), &[9]).unwrap(),
    )
    .unwrap();
    let out = d.join("moved.ply");
    run_ok(
        bin("find-register").arg("--template").arg(&t).arg("--params").arg(&p).arg("--registered").arg(&out),
    );
    let m = find::io::read_mesh(&out).unwrap();
    let template = find::io::read_mesh(&t).unwrap();
    let want = Params::from_values(&truth().to_f32_array().map(|v| v as f64)).unwrap();
    for (a, b) in m.positions.iter().zip(&template.positions) {
        assert!(a.distance(want.apply(Convention::RowVector, *b)) < 1e-6);
    }
}

/// Issue 17 item 7: `--overlay` draws the scan (grey) and the registered template (orange)
/// over each other from three sides, blended where both cover a pixel: after the
/// registration the blend covers more than 80 % of the feet's pixels in every view, and
/// without it (`--no-init --steps 0`, the template where it started) under 50 %; with
/// several scans it is a folder of NAME.png; `-` and an overlay without a scan are usage
/// errors.
#[test]
fn overlay_shows_the_scan_and_the_registered_template_together() {
    let dir = tempdir();
    let (t, s) = write_pair(dir.path(), &truth());
    let overlay = |png: &Path, extra: &[&str]| {
        run_ok(register_one(&t, &s, &dir.path().join("reg.npy")).arg("--overlay").arg(png).args(extra));
        let img = image::open(png).unwrap().to_rgb8();
        // Three 320-pixel views under a header (title, legend, the distance) on white paper
        // and over their captions: the views start at the first row whose left edge is the
        // views' black background.
        let top = (0..img.height()).find(|&y| img.get_pixel(0, y).0 == [0, 0, 0]).expect("the views");
        assert!(top > 40, "a header above the views ({top} rows)");
        assert_eq!(img.width(), 960);
        assert!(img.height() > top + 320, "captions under the views");
        // Per view, the share of the covered pixels that are the blend: grey has b ≈ r,
        // orange b ≈ 0.15 r, their mean b ≈ 0.53 r.
        (0..3)
            .map(|v| {
                let (mut blend, mut covered) = (0usize, 0usize);
                for y in top..top + 320 {
                    for x in 320 * v..320 * (v + 1) {
                        let [r, _, b] = img.get_pixel(x, y).0.map(f64::from);
                        if r < 20.0 {
                            continue;
                        }
                        covered += 1;
                        blend += (0.38..0.7).contains(&(b / r)) as usize;
                    }
                }
                assert!(covered > 5000, "view {v}: {covered} pixels covered");
                blend as f64 / covered as f64
            })
            .collect::<Vec<f64>>()
    };
    let good = overlay(&dir.path().join("overlay.png"), &FAST);
    let bad = overlay(
        &dir.path().join("unregistered.png"),
        &["--no-init", "--steps", "0", "--max-distance-mm", "1000"],
    );
    for v in 0..3 {
        assert!(
            good[v] > 0.8 && bad[v] < 0.5,
            "view {v}: blend {:.2} registered, {:.2} not",
            good[v],
            bad[v]
        );
    }
    // Several scans: a folder with one picture per scan.
    let s2 = dir.path().join("scan2.ply");
    std::fs::copy(&s, &s2).unwrap();
    run_ok(
        bin("find-register")
            .arg("--template")
            .arg(&t)
            .arg("--scan")
            .arg(&s)
            .arg("--scan")
            .arg(&s2)
            .arg("-o")
            .arg(dir.path().join("params"))
            .arg("--overlay")
            .arg(dir.path().join("overlays"))
            .args(FAST),
    );
    for n in ["scan.png", "scan2.png"] {
        assert!(dir.path().join("overlays").join(n).is_file(), "{n}");
    }
    for bad in [
        vec![
            "--scan".into(),
            s.display().to_string(),
            "-o".into(),
            "x.npy".into(),
            "--overlay".into(),
            "-".into(),
        ],
        vec![
            "--params".into(),
            dir.path().join("reg.npy").display().to_string(),
            "--registered".into(),
            "r.ply".into(),
            "--overlay".into(),
            "o.png".into(),
        ],
    ] {
        let o = run(bin("find-register").arg("--template").arg(&t).args(&bad));
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("--overlay"), "{}", stderr(&o));
    }
}

/// A scan cut lower than the template (the template a find-shapes foot closed at 9 cm, the
/// scan the same foot cut at 5 cm by find-slice, its cut capped and marked `cap`): by
/// default find-register compares only where the scan has surface and finds the foot
/// upright and unsquashed (measured: z scale 0.92, turned under 0.3°, 1.8 mm); with
/// `--whole` the template's leg is pulled down onto the scan's cap (z scale 0.59). Before
/// the initialisation judged a partial comparison's refined candidates by the scan's own
/// surface, `--partial` picked the foot turned 92° on its side (5.4 mm).
#[test]
fn a_scan_cut_lower_than_the_template_is_registered_without_squashing() {
    let dir = tempdir();
    let (foot, scan) = (dir.path().join("foot.ply"), dir.path().join("scan.ply"));
    run_ok(bin("find-shapes").args(["foot", "--faces", "20000", "-o"]).arg(&foot));
    run_ok(
        bin("find-slice")
            .arg(&foot)
            .args(["--plane", "-0.09,0,0.05,0,0,1", "--at-plane", "-q", "-o"])
            .arg(&scan),
    );
    let params = |extra: &[&str]| {
        let out = dir.path().join("p.npy");
        run_ok(register_one(&foot, &scan, &out).arg("-q").args(extra));
        let v = find::io::read_npy(&out).unwrap().to_f32_vec().unwrap();
        v.iter().map(|&x| x as f64).collect::<Vec<f64>>()
    };
    for seed in ["0", "3"] {
        let p = params(&["--seed", seed]);
        assert!(p[3..6].iter().all(|r| r.abs() < 0.05), "seed {seed}: turned {:?}", &p[3..6]);
        assert!((p[6] - 1.0).abs() < 0.04 && (p[7] - 1.0).abs() < 0.04, "seed {seed}: scales {:?}", &p[6..9]);
        assert!((0.85..1.05).contains(&p[8]), "seed {seed}: z scale {:.3}", p[8]);
    }
    let whole = params(&["--whole"]);
    assert!(whole[8] < 0.7, "--whole pulls the template down onto the cap: z scale {:.3}", whole[8]);
}
