//! find-slice and `find::slice` against trimesh `slice_plane(cap=True)`, frame recovery
//! under known rigid transforms, the FIND template, UVs through the cut, and bad input.

use crate::util::{bin, json, python, run, run_ok, run_python, shared_data, stderr, tempdir};
use find::mesh::{Mesh, Topology, CAP_ATTRIBUTE};
use find::slice::{slice, Frame, Plane, SliceOptions, Sliced};
use glam::{DMat3, DVec3, Vec3};
use std::fs;
use std::path::Path;

/// `shapes::foot(n)` with its cap removed: open at the top like a raw scan.
fn open_foot(n: usize) -> Mesh {
    let mut m = find::shapes::foot(n);
    let keep: Vec<bool> = m.face_mask(CAP_ATTRIBUTE).unwrap().iter().map(|&c| !c).collect();
    m.retain_faces(&keep);
    m.remove_unreferenced_vertices();
    m.face_attributes.remove(CAP_ATTRIBUTE);
    m
}

/// A deterministic pseudo-random number in [0, 1).
fn rnd(state: &mut u64) -> f64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

fn random_rigid(state: &mut u64) -> Frame {
    let axis = DVec3::new(rnd(state) - 0.5, rnd(state) - 0.5, rnd(state) - 0.5).normalize();
    let angle = rnd(state) * std::f64::consts::TAU;
    let t = DVec3::new(rnd(state) - 0.5, rnd(state) - 0.5, rnd(state) - 0.5) * 2.0;
    Frame { rotation: DMat3::from_axis_angle(axis, angle), translation: t }
}

fn cap_faces(m: &Mesh) -> Vec<usize> {
    let mask = m.face_mask(CAP_ATTRIBUTE).expect("a cap mask");
    (0..m.face_count()).filter(|&f| mask[f]).collect()
}

/// The cap mask is exactly the faces with all three corners on the cap plane z = h (cap
/// vertices are snapped there exactly), within 1 µm of the expected h, and they face +Z.
#[allow(clippy::needless_range_loop)]
fn check_cap(m: &Mesh, h: f32) {
    let mask = m.face_mask(CAP_ATTRIBUTE).unwrap();
    let first = mask.iter().position(|&c| c).expect("cap faces");
    let hz = m.triangle(first)[0].z;
    assert!((hz - h).abs() < 1e-6, "cap at z = {hz}, expected {h}");
    for f in 0..m.face_count() {
        let on = m.triangle(f).iter().all(|p| p.z == hz);
        assert_eq!(mask[f], on, "face {f}: cap mask {} but on plane {on}", mask[f]);
        if mask[f] {
            assert!(m.face_normal(f).z > 0.999999, "cap face {f} normal {:?}", m.face_normal(f));
        }
    }
    assert!(mask.iter().any(|&c| c));
}

/// Slices `input` with trimesh at the output's cap plane (in canonical coordinates) and
/// checks volume and area within 0.1 % and both watertight.
fn against_trimesh(py: &Path, input: &Mesh, out: &Sliced, dir: &Path, label: &str) {
    let mut canon = input.clone();
    out.frame.transform_mesh(&mut canon);
    let path = dir.join(format!("{label}-canonical.ply"));
    find::io::write_mesh(&path, &canon).unwrap();
    let h = out.ankle_length.to_string();
    let r = json(&run_python(py, "slice_compare.py", &[&path, &"0", &"0", &h, &"0", &"0", &"-1"]));
    let (va, aa) = (r["volume"].as_f64().unwrap(), r["area"].as_f64().unwrap());
    let (vo, ao) = (out.mesh.volume(), out.mesh.area());
    eprintln!(
        "{label}: volume ours {vo:.9e} trimesh {va:.9e} ({:+.4} %), area ours {ao:.9e} trimesh {aa:.9e} ({:+.4} %), \
         faces ours {} trimesh {}, cap faces ours {} trimesh {}, cap area ours {:.9e} trimesh {}",
        100.0 * (vo - va) / va,
        100.0 * (ao - aa) / aa,
        out.mesh.face_count(),
        r["faces"],
        cap_faces(&out.mesh).len(),
        r["cap_faces"],
        cap_faces(&out.mesh).iter().map(|&f| out.mesh.face_area(f) as f64).sum::<f64>(),
        r["cap_area"]
    );
    // trimesh's own result is not always watertight (on the FIND template it leaves a few
    // open edges); ours must be.
    eprintln!("{label}: trimesh watertight: {}", r["watertight"]);
    assert!(((vo - va) / va).abs() < 1e-3, "{label}: volume {vo} vs trimesh {va}");
    assert!(((ao - aa) / aa).abs() < 1e-3, "{label}: area {ao} vs trimesh {aa}");
    assert!(Topology::of(&out.mesh).is_watertight(), "{label}: our result is not watertight");
    assert!(r["cap_normal_min"].as_f64().unwrap() > 0.999);
}

#[test]
fn slice_open_foot_matches_trimesh() {
    let Some(py) = python() else { return };
    let dir = tempdir();
    let input = open_foot(40);
    let lowest = SliceOptions { from: find::slice::HeightFrom::Lowest, ..SliceOptions::default() };
    let out = slice(&input, &lowest).unwrap();
    assert!((out.ankle_length - find::slice::DEFAULT_HEIGHT).abs() < 1e-6);
    check_cap(&out.mesh, out.ankle_length as f32);
    against_trimesh(&py, &input, &out, dir.path(), "open foot");
    // Refined caps cover the same area and stay watertight.
    let refined = slice(&input, &SliceOptions { refine: true, ..lowest.clone() }).unwrap();
    assert!(refined.cap.added_vertices > 0);
    against_trimesh(&py, &input, &refined, dir.path(), "open foot, refined cap");
}

#[test]
fn slice_recovers_the_canonical_frame_under_rigid_transforms() {
    // A raw-looking scan: the open boundary wobbles by up to ±1.5 mm around its plane.
    let mut foot = open_foot(24);
    let top = foot.bounds().unwrap().1.z;
    for (i, p) in foot.positions.iter_mut().enumerate() {
        if p.z > top - 0.004 {
            p.z += 0.0015 * ((i as f32) * 1.7).sin() * ((p.z - (top - 0.004)) / 0.004);
        }
    }
    let reference = slice(&foot, &SliceOptions::default()).unwrap();
    // The identity placement's frame: +Z the leg, +X heel → toes (the foot's own frame).
    let r = reference.frame.rotation;
    let angle = |a: DVec3, b: DVec3| a.angle_between(b).to_degrees();
    let z_in = r.transpose() * DVec3::Z;
    let x_in = r.transpose() * DVec3::X;
    assert!(angle(z_in, DVec3::Z) < 1.0, "Z is {z_in:?}");
    assert!(angle(x_in, DVec3::X) < 5.0, "X is {x_in:?}");
    let mut state = 7u64;
    let (mut worst_deg, mut worst_mm) = (0.0f64, 0.0f64);
    for _ in 0..6 {
        let t = random_rigid(&mut state);
        let mut placed = foot.clone();
        t.transform_mesh(&mut placed);
        let out = slice(&placed, &SliceOptions::default()).unwrap();
        // out ∘ t must equal the reference frame.
        let composed = out.frame.rotation * t.rotation;
        let rel = composed * reference.frame.rotation.transpose();
        let deg =
            ((rel.x_axis.x + rel.y_axis.y + rel.z_axis.z - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
        let mm = foot
            .positions
            .iter()
            .map(|p| {
                let q = out.frame.apply(t.apply(p.as_dvec3()));
                (q - reference.frame.apply(p.as_dvec3())).length() * 1e3
            })
            .fold(0.0, f64::max);
        worst_deg = worst_deg.max(deg);
        worst_mm = worst_mm.max(mm);
        assert!(deg < 1.0 && mm < 1.0, "frame off by {deg}° / {mm} mm");
        let (lo, hi) = out.mesh.bounds().unwrap();
        let (rlo, rhi) = reference.mesh.bounds().unwrap();
        assert!((lo - rlo).length() < 1e-3 && (hi - rhi).length() < 1e-3);
        assert!((out.mesh.volume() / reference.mesh.volume() - 1.0).abs() < 1e-3);
        assert!(Topology::of(&out.mesh).is_watertight());
    }
    eprintln!("frame recovery over 6 random rigid placements: worst {worst_deg:.2e}° and {worst_mm:.2e} mm");
}

#[test]
fn slice_fits_the_plane_of_a_tilted_open_boundary() {
    // The cut boundary itself defines Z, however the scan is held.
    let foot = open_foot(16);
    let mut state = 99u64;
    let t = random_rigid(&mut state);
    let mut placed = foot.clone();
    t.transform_mesh(&mut placed);
    let out = slice(&placed, &SliceOptions::default()).unwrap();
    let up = t.rotation * DVec3::Z;
    assert!(out.plane.normal.angle_between(up).to_degrees() < 0.01, "{:?} vs {up:?}", out.plane.normal);
}

#[test]
fn slice_template_lower_matches_trimesh_and_the_cap_convention() {
    let (Some(py), Some(data)) = (python(), shared_data()) else { return };
    let dir = tempdir();
    let template = data.join("find-template/template.obj");
    let input = find::io::read_mesh(&template).unwrap();
    let plane = Plane::new(DVec3::new(0.0, 0.0, 0.03), DVec3::Z).unwrap();
    let opts = SliceOptions { plane: Some(plane), height: None, ..SliceOptions::default() };
    let out = slice(&input, &opts).unwrap();
    check_cap(&out.mesh, out.ankle_length as f32);
    assert!((out.ankle_length - (0.03 + 0.053607)).abs() < 1e-5, "{}", out.ankle_length);
    against_trimesh(&py, &input, &out, dir.path(), "FIND template at z = 0.03");
    // Through the CLI to OBJ: the cap faces come back from FIND's UV convention.
    let obj = dir.path().join("template-low.obj");
    run_ok(bin("find-slice").arg(&template).arg("-o").arg(&obj).args([
        "--plane",
        "0,0,0.03,0,0,1",
        "--at-plane",
        "-q",
    ]));
    let text = fs::read_to_string(&obj).unwrap();
    let last_vt = text.lines().rfind(|l| l.starts_with("vt ")).unwrap();
    let uv: Vec<f64> = last_vt.split_whitespace().skip(1).map(|x| x.parse().unwrap()).collect();
    assert_eq!(uv, vec![0.0, 0.0], "last vt {last_vt}");
    let back = find::io::read_mesh(&obj).unwrap();
    assert_eq!(back.face_mask(CAP_ATTRIBUTE), out.mesh.face_mask(CAP_ATTRIBUTE));
    // The default pipeline on the template with its cap mask (plane fitted to the boundary
    // of the masked faces, cut at 8 cm).
    let mut masked = input.clone();
    let mask = find::io::npy::read_npy(&data.join("find-template/templ_masked_faces.npy"))
        .unwrap()
        .to_mask(masked.face_count(), "cap")
        .unwrap();
    masked.set_face_mask(CAP_ATTRIBUTE, &mask);
    // Without its mask, the template (closed, its ankle capped by a rounded fill) is placed
    // by its geometry: up from the support plane under its sole, within 12° of its own +Z.
    let unmasked = slice(&input, &SliceOptions::default()).unwrap();
    assert_eq!(unmasked.plane_source, find::slice::PlaneSource::Sole);
    let up = unmasked.frame.rotation.transpose() * DVec3::Z;
    assert!(up.angle_between(DVec3::Z).to_degrees() < 12.0, "up {up:?}");
    assert!(Topology::of(&unmasked.mesh).is_watertight());
    let d = slice(&masked, &SliceOptions::default()).unwrap();
    assert_eq!(d.plane_source, find::slice::PlaneSource::CapMask);
    assert!(Topology::of(&d.mesh).is_watertight());
    check_cap(&d.mesh, d.ankle_length as f32);
}

#[test]
fn slice_carries_uvs_and_colours_through_the_cut() {
    // A texture whose colour encodes (u, v): colours sampled through the output's UVs must
    // match the input's at the same surface points.
    let mut input = open_foot(20);
    let img = image::RgbImage::from_fn(256, 256, |x, y| image::Rgb([x as u8, y as u8, 128]));
    input.texture = Some(find::mesh::Texture { path: "tex.png".into(), image: img.clone() });
    let out = slice(&input, &SliceOptions { height: Some(0.05), ..SliceOptions::default() }).unwrap();
    let inv = out.frame.matrix().inverse();
    let bvh = find::geometry::TriangleBvh::new(&input);
    let (uv_in, uv_out) = (input.uvs.as_ref().unwrap(), out.mesh.uvs.as_ref().unwrap());
    let sample = |uv: glam::Vec2| {
        let (x, y) = ((uv.x * 255.0).round() as u32, ((1.0 - uv.y) * 255.0).round() as u32);
        *img.get_pixel(x.min(255), y.min(255))
    };
    let cap = out.mesh.face_mask(CAP_ATTRIBUTE).unwrap();
    let mut checked = 0;
    let colours = out.mesh.colors.as_ref().unwrap();
    for f in (0..out.mesh.face_count()).filter(|&f| !cap[f]) {
        let tri = out.mesh.triangle(f);
        let c = (tri[0] + tri[1] + tri[2]) / 3.0;
        let hit = bvh.closest_point(inv.transform_point3(c.as_dvec3()).as_vec3()).unwrap();
        assert!(hit.distance_sq.sqrt() < 1e-5, "face {f} is {} m off the input", hit.distance_sq.sqrt());
        let fi = uv_in.faces[hit.face as usize];
        let expected = uv_in.coords[fi[0] as usize] * hit.bary.x
            + uv_in.coords[fi[1] as usize] * hit.bary.y
            + uv_in.coords[fi[2] as usize] * hit.bary.z;
        let fo = uv_out.faces[f];
        let got =
            (uv_out.coords[fo[0] as usize] + uv_out.coords[fo[1] as usize] + uv_out.coords[fo[2] as usize])
                / 3.0;
        assert!((got - expected).length() < 1e-4, "face {f}: uv {got:?} vs {expected:?}");
        let (a, b) = (sample(got), sample(expected));
        assert!(
            a.0.iter().zip(b.0).all(|(x, y)| (*x as i32 - y as i32).abs() <= 1),
            "face {f}: {a:?} vs {b:?}"
        );
        checked += 1;
    }
    assert!(checked > 1000);
    // Vertex colours on cut vertices lie between the colours of the input (a skin-tone ramp).
    let ramp = input.colors.as_ref().unwrap();
    let (lo, hi) = ramp.iter().fold((Vec3::splat(9.0), Vec3::splat(-9.0)), |(l, h), &c| (l.min(c), h.max(c)));
    assert!(colours.iter().all(|c| c.cmpge(lo - 1e-6).all() && c.cmple(hi + 1e-6).all()));
}

#[test]
fn slice_keeps_the_largest_component_unless_asked() {
    // Two closed spheres far apart, cut through both: two pieces.
    let mut a = find::shapes::cube_sphere(8);
    let b = find::shapes::cube_sphere(4);
    let off = a.positions.len() as u32;
    a.positions.extend(b.positions.iter().map(|p| *p * 0.5 + Vec3::new(3.0, 0.0, 0.0)));
    a.faces.extend(b.faces.iter().map(|t| t.map(|v| v + off)));
    a.uvs = None;
    let plane = Plane::new(DVec3::new(0.0, 0.0, 0.1), DVec3::Z).unwrap();
    let base = SliceOptions { plane: Some(plane), height: None, ..SliceOptions::default() };
    let one = slice(&a, &base).unwrap();
    assert_eq!(one.dropped_components, 1);
    assert_eq!(Topology::of(&one.mesh).component_count, 1);
    let all = slice(&a, &SliceOptions { keep_all_components: true, ..base }).unwrap();
    assert_eq!(Topology::of(&all.mesh).component_count, 2);
    assert!(Topology::of(&all.mesh).is_watertight());
}

#[test]
fn slice_cli_writes_mesh_transform_and_sidecar() {
    let dir = tempdir();
    let input = dir.path().join("scan.ply");
    let mut placed = open_foot(16);
    let mut state = 3u64;
    let t = random_rigid(&mut state);
    t.transform_mesh(&mut placed);
    find::io::write_mesh(&input, &placed).unwrap();
    let out = dir.path().join("sliced.ply");
    let tr = dir.path().join("sliced-T.npy");
    let o = run_ok(
        bin("find-slice")
            .arg(&input)
            .arg("-o")
            .arg(&out)
            .arg("--transform")
            .arg(&tr)
            .args(["--from", "lowest", "-q"]),
    );
    assert!(stderr(&o).is_empty());
    let m = find::io::read_mesh(&out).unwrap();
    assert!(Topology::of(&m).is_watertight());
    let a = find::io::npy::read_npy(&tr).unwrap();
    assert_eq!(a.shape, vec![4, 4]);
    let v = a.to_f64_vec().unwrap();
    let mat = glam::DMat4::from_cols_array(&v.try_into().unwrap()).transpose();
    // The matrix maps the input's lowest-in-canonical vertex to z = 0 and keeps the foot below H.
    let z: Vec<f64> = placed.positions.iter().map(|p| mat.transform_point3(p.as_dvec3()).z).collect();
    let zmin = z.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(zmin.abs() < 1e-5, "lowest point at z = {zmin}");
    let side = json(&fs::read_to_string(dir.path().join("sliced-T.json")).unwrap());
    assert!((side["height"].as_f64().unwrap() - 0.08).abs() < 1e-12);
    assert!((side["ankle_length"].as_f64().unwrap() - 0.08).abs() < 1e-6);
    assert_eq!(side["plane_source"], "open boundary");
    let n: Vec<f64> =
        side["plane"]["normal"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!(DVec3::from_slice(&n).angle_between(t.rotation * DVec3::Z).to_degrees() < 0.01);
}

/// A hole in the sole (below the cut) survives the slice: find-slice still writes the
/// result, warns once that it has an open loop, and says nothing with --quiet; the same
/// scan without the hole gets no warning (the count runs beside the write).
#[test]
fn slice_cli_warns_of_holes_below_the_cut() {
    let dir = tempdir();
    let foot = open_foot(16);
    // Drop the face nearest the lowest vertex: a hole in the sole, far below the cut.
    let low = (0..foot.positions.len())
        .min_by(|&a, &b| foot.positions[a].z.total_cmp(&foot.positions[b].z))
        .unwrap();
    let hole = foot.faces.iter().position(|t| t.contains(&(low as u32))).unwrap();
    let mut holed = foot.clone();
    holed.retain_faces(&(0..foot.faces.len()).map(|f| f != hole).collect::<Vec<_>>());
    for (name, mesh, warned) in [("whole", &foot, false), ("holed", &holed, true)] {
        let input = dir.path().join(format!("{name}.ply"));
        find::io::write_mesh(&input, mesh).unwrap();
        let out = dir.path().join(format!("{name}-sliced.ply"));
        let o = run_ok(bin("find-slice").arg(&input).arg("-o").arg(&out));
        let err = stderr(&o);
        let warning =
            err.lines().filter(|l| l.contains("warning: the result has 1 open boundary loops")).count();
        assert_eq!(warning, usize::from(warned), "{name}: {err}");
        let m = find::io::read_mesh(&out).unwrap();
        assert_eq!(Topology::of(&m).is_watertight(), !warned, "{name}");
        let q = run(bin("find-slice").arg(&input).arg("-o").arg(&out).arg("-q"));
        assert!(q.status.success() && stderr(&q).is_empty(), "{name}: {}", stderr(&q));
    }
}

/// Runs find-slice on `input` with `extra` flags and checks: exit 1, one stderr line
/// naming the file and containing `expect`, and the previous output left untouched.
fn fails_cleanly(input: &Path, extra: &[&str], expect: &str) {
    let dir = input.parent().unwrap();
    let out = dir.join("out.ply");
    fs::write(&out, b"previous contents").unwrap();
    let tr = dir.join("t.npy");
    let o = run(bin("find-slice").arg(input).arg("-o").arg(&out).arg("--transform").arg(&tr).args(extra));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
    assert_eq!(err.lines().count(), 1, "one line expected, got: {err}");
    assert!(err.starts_with("find-slice: "), "{err}");
    let name = input.file_name().unwrap().to_string_lossy();
    assert!(err.contains(&*name), "error does not name the file: {err}");
    assert!(err.contains(expect), "expected '{expect}' in: {err}");
    assert_eq!(fs::read(&out).unwrap(), b"previous contents");
    assert!(!tr.exists() && !dir.join("t.json").exists());
}

#[test]
fn slice_bad_input_fails_cleanly() {
    let dir = tempdir();
    let closed = dir.path().join("closed.ply");
    let mut sphere = find::shapes::cube_sphere(6);
    sphere.uvs = None;
    find::io::write_mesh(&closed, &sphere).unwrap();
    fails_cleanly(&closed, &[], "not a foot");
    fails_cleanly(&closed, &["--plane", "0,0,5,0,0,1", "--at-plane"], "does not meet the mesh");
    fails_cleanly(&closed, &["--plane", "0,0,-5,0,0,1", "--at-plane"], "does not meet the mesh");
    let open = dir.path().join("open.ply");
    find::io::write_mesh(&open, &open_foot(12)).unwrap();
    fails_cleanly(&open, &["--height", "0.5"], "reaches the scan's slice plane");
    // Two interpenetrating spheres: the cut loops cross.
    let mut two = sphere.clone();
    let off = two.positions.len() as u32;
    two.positions.extend(sphere.positions.iter().map(|p| *p + Vec3::new(0.8, 0.0, 0.0)));
    two.faces.extend(sphere.faces.iter().map(|t| t.map(|v| v + off)));
    let crossing = dir.path().join("crossing.ply");
    find::io::write_mesh(&crossing, &two).unwrap();
    fails_cleanly(&crossing, &["--plane", "0,0,0.013,0,0,1", "--at-plane"], "intersect");
    // NaN coordinates.
    let nan = dir.path().join("nan.obj");
    fs::write(&nan, "v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n").unwrap();
    fails_cleanly(&nan, &[], "");
    // A flat sliver cut: the plane through a mesh that is a zero-height "loop" is degenerate.
    let sliver = Mesh::new(
        vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, -1.0),
        ],
        vec![[1, 0, 3], [2, 1, 3], [0, 2, 3]],
    );
    let sl = dir.path().join("sliver.ply");
    find::io::write_mesh(&sl, &sliver).unwrap();
    fails_cleanly(&sl, &[], "degenerate");
}
