//! Mesh and array I/O against independent implementations (numpy, trimesh, pymeshlab in
//! the test venv) and on the real FIND template (shared data, skipped when absent).

use crate::util;
use find::io::{self, npy, obj, ply, NpyArray, NpyData, PlyEncoding};
use find::mesh::{Mesh, Texture, Topology, CAP_ATTRIBUTE};
use find::shapes;
use glam::{Vec2, Vec3};
use std::path::Path;

/// The UV of corner `k` of face `f`.
fn corner_uv(m: &Mesh, f: usize, k: usize) -> Vec2 {
    let uv = m.uvs.as_ref().expect("mesh has UVs");
    uv.coords[uv.faces[f][k] as usize]
}

/// A foot with every field set: colours, normals, seamed UVs, keypoints, the cap and sole
/// masks, and a float and a multi-component attribute.
fn rich_foot(n: usize) -> Mesh {
    let mut m = shapes::foot(n);
    m.update_normals();
    let nv = m.vertex_count();
    m.vertex_attributes.insert(
        "weight".into(),
        find::mesh::Attribute::scalar(find::mesh::AttributeValues::F32(
            (0..nv).map(|i| i as f32 * 0.5).collect(),
        )),
    );
    m.vertex_attributes.insert(
        "part_prob".into(),
        find::mesh::Attribute {
            dim: 3,
            values: find::mesh::AttributeValues::F32((0..3 * nv).map(|i| (i % 7) as f32 / 7.0).collect()),
        },
    );
    m
}

fn assert_same_geometry(a: &Mesh, b: &Mesh, what: &str) {
    assert_eq!(a.positions, b.positions, "{what}: positions differ");
    assert_eq!(a.faces, b.faces, "{what}: faces differ");
    assert_eq!(a.keypoints, b.keypoints, "{what}: keypoints differ");
    assert_eq!(a.normals, b.normals, "{what}: normals differ");
}

#[test]
fn ply_round_trips_every_field_in_every_encoding() {
    let mut m = rich_foot(10);
    // UVs travel with their texture (without one, a coloured mesh's UVs are left out).
    let img = find::io::image::RgbImage::from_fn(16, 8, |x, y| {
        find::io::image::Rgb([x as u8 * 9, y as u8 * 17, 3])
    });
    m.texture = Some(Texture { path: "skin.png".into(), image: img.clone() });
    let dir = util::tempdir();
    for (enc, name) in [
        (PlyEncoding::Ascii, "a.ply"),
        (PlyEncoding::BinaryLittleEndian, "le.ply"),
        (PlyEncoding::BinaryBigEndian, "be.ply"),
    ] {
        let path = dir.path().join(name);
        ply::write_ply(&path, &m, enc).unwrap();
        let r = io::read_mesh(&path).unwrap();
        assert_same_geometry(&m, &r, name);
        // Colours are stored as bytes: within half a step.
        for (x, y) in r.colors.as_ref().unwrap().iter().zip(m.colors.as_ref().unwrap()) {
            assert!((*x - *y).abs().max_element() <= 0.5 / 255.0 + 1e-6, "{name}: colour {x} vs {y}");
        }
        // Seamed UVs go per corner: every corner's UV is the same f32.
        for f in 0..m.face_count() {
            for k in 0..3 {
                assert_eq!(corner_uv(&r, f, k), corner_uv(&m, f, k), "{name}: face {f} corner {k}");
            }
        }
        assert_eq!(r.vertex_attributes, m.vertex_attributes, "{name}");
        assert_eq!(r.face_attributes, m.face_attributes, "{name}");
        assert_eq!(r.face_mask(CAP_ATTRIBUTE), m.face_mask(CAP_ATTRIBUTE));
        assert_eq!(r.texture.as_ref().map(|t| &t.image), Some(&img), "{name}");
    }
}

#[test]
fn obj_round_trips_with_texture_cap_and_keypoints() {
    let mut m = rich_foot(10);
    m.vertex_attributes.clear();
    m.face_attributes.remove("sole"); // OBJ has no slot for it (documented)
    let img = find::io::image::RgbImage::from_fn(16, 8, |x, y| {
        find::io::image::Rgb([x as u8 * 10, y as u8 * 20, 99])
    });
    m.texture = Some(Texture { path: "skin.png".into(), image: img.clone() });
    let dir = util::tempdir();
    let path = dir.path().join("foot.obj");
    io::write_mesh(&path, &m).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("mtllib foot.mtl\n") && text.contains("usemtl material_0\n"));
    assert!(dir.path().join("foot.mtl").exists() && dir.path().join("foot.png").exists());
    let r = io::read_mesh(&path).unwrap();
    assert_same_geometry(&m, &r, "obj");
    assert_eq!(r.colors, m.colors, "OBJ colours are written as shortest-round-trip floats");
    let cap = m.face_mask(CAP_ATTRIBUTE).unwrap();
    assert!(cap.iter().filter(|&&c| c).count() > 20);
    assert_eq!(r.face_mask(CAP_ATTRIBUTE).unwrap(), cap);
    // The cap faces moved to a final vt (0, 0); every other corner kept its UV exactly.
    let ruv = r.uvs.as_ref().unwrap();
    assert_eq!(ruv.coords.len(), m.uvs.as_ref().unwrap().coords.len() + 1);
    assert_eq!(*ruv.coords.last().unwrap(), Vec2::ZERO);
    for f in 0..m.face_count() {
        for k in 0..3 {
            let want = if cap[f] { Vec2::ZERO } else { corner_uv(&m, f, k) };
            assert_eq!(corner_uv(&r, f, k), want, "face {f} corner {k}");
        }
    }
    let t = r.texture.as_ref().expect("texture loaded");
    assert_eq!(t.image, img);
    assert!(t.path.ends_with("foot.png"));
    // A second round trip is exact (the cap vt is reused, not appended again).
    let path2 = dir.path().join("again.obj");
    io::write_mesh(&path2, &r).unwrap();
    let r2 = io::read_mesh(&path2).unwrap();
    assert_eq!(r2.uvs, r.uvs);
    assert_eq!(r2.face_attributes, r.face_attributes);
    // Staged: OBJ, MTL and PNG under temporary names until the commit, then all three in
    // place, the OBJ naming the final MTL; an uncommitted stage leaves nothing.
    let fin = dir.path().join("final.obj");
    let mut outputs = io::Outputs::new();
    obj::stage_obj(&mut outputs, &fin, &r).unwrap();
    assert!(
        !fin.exists() && !dir.path().join("final.mtl").exists() && !dir.path().join("final.png").exists()
    );
    outputs.commit().unwrap();
    assert!(std::fs::read_to_string(&fin).unwrap().contains("mtllib final.mtl"));
    assert!(dir.path().join("final.png").exists() && dir.path().join("final.mtl").exists());
    let before = std::fs::read_dir(dir.path()).unwrap().count();
    let mut outputs = io::Outputs::new();
    obj::stage_obj(&mut outputs, &dir.path().join("dropped.obj"), &r).unwrap();
    drop(outputs);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), before, "an uncommitted stage leaves nothing");
}

#[test]
fn streams_round_trip_without_files() {
    let m = rich_foot(4);
    for fmt in [io::MeshFormat::Obj, io::MeshFormat::Ply] {
        let mut buf = Vec::new();
        io::write_mesh_to(&mut buf, fmt, &m).unwrap();
        let r = io::read_mesh_from(&mut &buf[..], fmt, Path::new("<stdin>")).unwrap();
        assert_same_geometry(&m, &r, &format!("{fmt:?}"));
    }
    // A bad stream names the stream.
    let e =
        io::read_mesh_from(&mut &b"ply\nformat ascii 1.0\n"[..], io::MeshFormat::Ply, Path::new("<stdin>"))
            .unwrap_err();
    assert!(e.to_string().starts_with("<stdin>: "), "{e}");
}

#[test]
fn read_mesh_errors_name_the_file() {
    let dir = util::tempdir();
    let p = dir.path().join("bad.obj");
    std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
    let e = io::read_mesh(&p).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: line 4: vertex index 9 is out of range (the file has 3 vertices before this line)",
            p.display()
        )
    );
    let e = io::read_mesh(&dir.path().join("missing.ply")).unwrap_err();
    assert!(e.to_string().contains("missing.ply"), "{e}");
    let e = io::read_mesh(&dir.path().join("mesh.off")).unwrap_err();
    assert!(e.to_string().contains("fix: use a .obj, .ply or .stl"), "{e}");
}

#[test]
fn numpy_reads_our_npy_files_and_we_read_numpys() {
    let Some(py) = util::python() else { return };
    let dir = util::tempdir();
    let arrays = [
        ("f32", NpyArray::from_f32(vec![1.5, -0.1, 3e-8, 7.0, 0.0, -2.0], &[2, 3]).unwrap()),
        ("f64", NpyArray::from_f64(vec![std::f64::consts::E, -1e300], &[2]).unwrap()),
        ("i32", NpyArray::from_i32(vec![i32::MIN, -1, 0, i32::MAX], &[4, 1]).unwrap()),
        ("i64", NpyArray::from_i64(vec![-(1 << 40), 2, 3, 1 << 50], &[2, 2]).unwrap()),
        ("u8", NpyArray::from_u8(vec![0, 1, 254, 255], &[4]).unwrap()),
        ("bool", NpyArray::from_bool(vec![true, false, true], &[3]).unwrap()),
        ("empty", NpyArray::from_f32(vec![], &[0, 3]).unwrap()),
    ];
    let mut paths = Vec::new();
    for (name, a) in &arrays {
        let p = dir.path().join(format!("{name}.npy"));
        npy::write_npy(&p, a).unwrap();
        paths.push(p);
    }
    let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"dump"];
    args.extend(paths.iter().map(|p| p as &dyn AsRef<std::ffi::OsStr>));
    let out = util::json(&util::run_python(&py, "npy_check.py", &args));
    for ((_, a), got) in arrays.iter().zip(out.as_array().unwrap()) {
        assert_eq!(got["dtype"], a.dtype_name());
        let shape: Vec<usize> =
            got["shape"].as_array().unwrap().iter().map(|s| s.as_u64().unwrap() as usize).collect();
        assert_eq!(shape, a.shape);
        let vals = got["values"].as_array().unwrap();
        assert_eq!(vals.len(), a.len());
        match &a.data {
            NpyData::Bool(v) => {
                assert!(v.iter().zip(vals).all(|(x, y)| y.as_bool() == Some(*x)), "{got}")
            }
            NpyData::I64(v) => assert!(v.iter().zip(vals).all(|(x, y)| y.as_i64() == Some(*x)), "{got}"),
            _ => {
                let ours = a.to_f64_vec().unwrap();
                assert!(ours.iter().zip(vals).all(|(x, y)| y.as_f64() == Some(*x)), "{got}")
            }
        }
    }
    // numpy's files, including big-endian, Fortran order and versions 2.0 and 3.0.
    let manifest = util::json(&util::run_python(&py, "npy_check.py", &[&"write", &dir.path()]));
    let manifest = manifest.as_object().unwrap();
    assert!(manifest.len() >= 13);
    for (name, want) in manifest {
        let a =
            npy::read_npy(&dir.path().join(format!("{name}.npy"))).unwrap_or_else(|e| panic!("{name}: {e}"));
        let shape: Vec<usize> =
            want["shape"].as_array().unwrap().iter().map(|s| s.as_u64().unwrap() as usize).collect();
        assert_eq!(a.shape, shape, "{name}");
        assert_eq!(a.dtype_name(), want["dtype"].as_str().unwrap(), "{name}");
        let vals = want["values"].as_array().unwrap();
        let ours = a.to_f64_vec().unwrap();
        assert_eq!(ours.len(), vals.len(), "{name}");
        for (x, y) in ours.iter().zip(vals) {
            let y = y.as_f64().or_else(|| y.as_bool().map(|b| b as u8 as f64)).unwrap();
            assert_eq!(*x, y, "{name}");
        }
    }
}

/// Loads `path` with trimesh and returns (json, vertices, faces, colours RGBA) as it read them.
fn trimesh_load(
    py: &Path,
    path: &Path,
    out: &Path,
) -> (serde_json::Value, Vec<f64>, Vec<i64>, Option<Vec<u8>>) {
    let info = util::json(&util::run_python(py, "trimesh_io.py", &[&"load", &path, &out]));
    let v = npy::read_npy(&out.join("v.npy")).unwrap().to_f64_vec().unwrap();
    let f = npy::read_npy(&out.join("f.npy")).unwrap().to_i64_vec().unwrap();
    let c =
        info["colors"].as_bool().unwrap().then(|| match npy::read_npy(&out.join("c.npy")).unwrap().data {
            NpyData::U8(c) => c,
            other => panic!("colours as {other:?}"),
        });
    (info, v, f, c)
}

#[test]
fn trimesh_reads_our_ply_and_obj_like_we_do() {
    let Some(py) = util::python() else { return };
    let dir = util::tempdir();
    let m = rich_foot(12);
    let to_byte = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as i32;
    // With seamed UVs trimesh splits vertices (per-corner texcoord in PLY, v/vt pairs in OBJ),
    // so those files are compared corner by corner; without UVs vertex for vertex.
    for name in
        ["foot_uv.ply", "foot_le.ply", "foot_ascii.ply", "foot_be.ply", "foot_plain.obj", "foot_uv.obj"]
    {
        let path = dir.path().join(name);
        let mut mesh = m.clone();
        if !name.contains("_uv") {
            mesh.uvs = None;
        }
        match name {
            "foot_ascii.ply" => ply::write_ply(&path, &mesh, PlyEncoding::Ascii).unwrap(),
            "foot_be.ply" => ply::write_ply(&path, &mesh, PlyEncoding::BinaryBigEndian).unwrap(),
            _ => io::write_mesh(&path, &mesh).unwrap(),
        }
        let ours = io::read_mesh(&path).unwrap();
        let (info, v, f, c) = trimesh_load(&py, &path, dir.path());
        assert_eq!(info["faces"].as_u64().unwrap() as usize, ours.face_count(), "{name}");
        if name.contains("_uv") {
            let corners = npy::read_npy(&dir.path().join("corners.npy")).unwrap().to_f64_vec().unwrap();
            for (i, t) in ours.faces.iter().enumerate() {
                for k in 0..3 {
                    let p = ours.positions[t[k] as usize];
                    for d in 0..3 {
                        let tm = corners[(3 * i + k) * 3 + d];
                        // OBJ text: trimesh parses to f64, we to f32 (within half an f32 ulp).
                        assert!((tm - p[d] as f64).abs() <= 1e-7 * (1.0 + tm.abs()), "{name}: face {i}");
                    }
                }
            }
            continue;
        }
        assert_eq!(info["vertices"].as_u64().unwrap() as usize, ours.vertex_count(), "{name}");
        for (i, p) in ours.positions.iter().enumerate() {
            for d in 0..3 {
                // trimesh holds f64; ours f32: the same number (PLY stores f32; OBJ text parses
                // to the nearest f64 vs nearest f32 of the same shortest decimal).
                assert!(
                    (v[3 * i + d] - p[d] as f64).abs() <= 1e-7 * (1.0 + p[d].abs() as f64),
                    "{name}: vertex {i}"
                );
            }
        }
        let flat: Vec<i64> = ours.faces.iter().flatten().map(|&x| x as i64).collect();
        assert_eq!(f, flat, "{name}: faces");
        let c = c.unwrap_or_else(|| panic!("{name}: trimesh found no vertex colours"));
        for (i, col) in ours.colors.as_ref().unwrap().iter().enumerate() {
            for d in 0..3 {
                assert!((c[4 * i + d] as i32 - to_byte(col[d])).abs() <= 1, "{name}: colour of vertex {i}");
            }
        }
    }
}

#[test]
fn we_read_trimesh_exports() {
    let Some(py) = util::python() else { return };
    let dir = util::tempdir();
    let info = util::json(&util::run_python(&py, "trimesh_io.py", &[&"export", &dir.path()]));
    let v = npy::read_npy(&dir.path().join("v.npy")).unwrap().to_vec3s().unwrap();
    let f = npy::read_npy(&dir.path().join("f.npy")).unwrap().to_i64_vec().unwrap();
    let NpyData::U8(c) = npy::read_npy(&dir.path().join("c.npy")).unwrap().data else { panic!("colours") };
    assert_eq!(v.len(), info["vertices"].as_u64().unwrap() as usize);
    for file in info["files"].as_array().unwrap() {
        let name = file.as_str().unwrap();
        let m = io::read_mesh(&dir.path().join(name)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.vertex_count(), v.len(), "{name}");
        let flat: Vec<i64> = m.faces.iter().flatten().map(|&x| x as i64).collect();
        assert_eq!(flat, f, "{name}");
        for (a, b) in m.positions.iter().zip(&v) {
            assert!((*a - *b).length() < 1e-7, "{name}: {a} vs {b}");
        }
        let colors = m.colors.as_ref().unwrap_or_else(|| panic!("{name}: no colours"));
        for (i, col) in colors.iter().enumerate() {
            for d in 0..3 {
                assert!((col[d] * 255.0 - c[4 * i + d] as f32).abs() < 0.51, "{name}: colour {i}");
            }
        }
        assert!(Topology::of(&m).is_watertight(), "{name}");
    }
}

#[test]
fn meshlab_per_corner_texcoord_ply_loads() {
    let Some(py) = util::python() else { return };
    let dir = util::tempdir();
    let mut m = shapes::cube_sphere(6);
    m.positions.iter_mut().for_each(|p| *p *= 0.1);
    let obj = dir.path().join("sphere.obj");
    io::write_mesh(&obj, &m).unwrap();
    let ply = dir.path().join("sphere_ml.ply");
    let info = util::json(&util::run_python(&py, "meshlab_texcoord.py", &[&obj, &ply]));
    let header = std::fs::read(&ply).unwrap();
    assert!(
        String::from_utf8_lossy(&header[..600.min(header.len())]).contains("texcoord"),
        "MeshLab wrote no texcoord"
    );
    let r = io::read_mesh(&ply).unwrap();
    assert_eq!(r.face_count(), info["faces"].as_u64().unwrap() as usize);
    assert_eq!(r.face_count(), m.face_count());
    // MeshLab may reorder nothing here; compare each face's corner positions and UVs.
    for f in 0..m.face_count() {
        let (a, b) = (m.triangle(f), r.triangle(f));
        for k in 0..3 {
            assert!((a[k] - b[k]).length() < 1e-6, "face {f}");
            assert!((corner_uv(&m, f, k) - corner_uv(&r, f, k)).abs().max_element() < 1e-6, "face {f} uv");
        }
    }
}

#[test]
fn the_find_template_loads_as_described() {
    let Some(data) = util::shared_data() else { return };
    let dir = data.join("find-template");
    let mut m = io::read_mesh(&dir.join("template.obj")).unwrap();
    assert_eq!(m.vertex_count(), 44_395);
    assert_eq!(m.face_count(), 88_786);
    assert!(Topology::of(&m).is_watertight());
    // The file's first vertex is `v 0.044320 0.029768 -0.052881`: order kept.
    assert_eq!(m.positions[0], Vec3::new(0.044320, 0.029768, -0.052881));
    let masked = npy::read_npy(&dir.join("templ_masked_faces.npy")).unwrap();
    assert_eq!(masked.shape, vec![4_833]);
    assert_eq!(masked.dtype_name(), "int64");
    let cap = masked.to_mask(m.face_count(), "cap face index").unwrap();
    assert_eq!(cap.iter().filter(|&&c| c).count(), 4_833, "indices are distinct");
    let sole = npy::read_npy(&dir.join("templ_sole_faces.npy")).unwrap();
    assert_eq!(sole.to_indices(m.face_count(), "sole face index").unwrap().len(), 19_340);
    m.keypoints = io::read_keypoints_csv(&dir.join("keypoints.csv"), "FIND").unwrap();
    assert_eq!(m.keypoints.len(), 12);
    assert_eq!(m.keypoints["big toe"], 2504);
    m.validate().unwrap();
    // The big toe is at the front: among the 2 % largest x.
    let x = m.positions[m.keypoints["big toe"] as usize].x;
    let ahead = m.positions.iter().filter(|p| p.x > x).count();
    assert!(ahead < m.vertex_count() / 50, "{ahead} vertices ahead of the big toe");
    // With the cap mask (and UVs for the convention), our OBJ and PLY keep it all.
    m.set_face_mask(CAP_ATTRIBUTE, &cap);
    let tmp = util::tempdir();
    for name in ["t.ply", "t.obj"] {
        let mut w = m.clone();
        if name == "t.obj" {
            w.uvs =
                Some(find::mesh::Uvs { coords: vec![Vec2::splat(0.5)], faces: vec![[0; 3]; w.face_count()] });
        }
        io::write_mesh(&tmp.path().join(name), &w).unwrap();
        let r = io::read_mesh(&tmp.path().join(name)).unwrap();
        assert_eq!(r.positions, m.positions, "{name}");
        assert_eq!(r.faces, m.faces, "{name}");
        assert_eq!(r.keypoints, m.keypoints, "{name}");
        assert_eq!(r.face_mask(CAP_ATTRIBUTE).unwrap(), cap, "{name}");
    }
}

/// STL written by trimesh (binary, with an upper-case `.STL`, and ASCII), read by our tools
/// as a user would: `find-info` gives trimesh's own counts after welding, area, volume and
/// bounds; `find-template-resample` reads the STL and writes one, which trimesh reads.
#[test]
fn stl_from_trimesh_reads_like_trimesh() {
    let Some(py) = crate::util::python() else { return };
    let dir = util::tempdir();
    let src = dir.path().join("foot.ply");
    let mut foot = find::shapes::foot(24);
    foot.uvs = None;
    io::write_mesh(&src, &foot).unwrap();
    let out = dir.path().join("stl");
    let theirs = crate::util::json(&crate::util::run_python(&py, "stl_export.py", &[&src, &out]));
    for name in ["bin.STL", "ascii.stl"] {
        let t = &theirs[name];
        let o = util::run(util::bin("find-info").arg("--json").arg(out.join(name)));
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let ours = crate::util::json(String::from_utf8_lossy(&o.stdout).lines().next().unwrap());
        for key in ["vertices", "faces"] {
            assert_eq!(ours[key], t[key], "{name}: {key}");
        }
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(rel(ours["area_m2"].as_f64().unwrap(), t["area"].as_f64().unwrap()) < 1e-6, "{name}: area");
        assert!(
            rel(ours["volume_m3"].as_f64().unwrap(), t["volume"].as_f64().unwrap()) < 1e-6,
            "{name}: volume"
        );
        let m = io::read_mesh(&out.join(name)).unwrap();
        let (lo, hi) = m.bounds().unwrap();
        for (k, v) in [lo, hi].iter().enumerate() {
            for c in 0..3 {
                let want = t["bounds"][k][c].as_f64().unwrap();
                assert!((v[c] as f64 - want).abs() < 1e-6, "{name}: bounds {k} {c}: {} vs {want}", v[c]);
            }
        }
        assert!(ours["watertight"].as_bool().unwrap(), "{name}: welded into a closed mesh");
    }
    // Through a tool: STL in, STL out, read back by trimesh.
    let small = dir.path().join("small.stl");
    let o = util::run(
        util::bin("find-template-resample")
            .arg(out.join("bin.STL"))
            .args(["--faces", "500", "-o"])
            .arg(&small),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = crate::util::json(&crate::util::run_python(&py, "mesh_measures.py", &[&small]));
    assert_eq!(r["faces"].as_u64().unwrap(), 500);
}

/// An OBJ with a face continued on the next line by a trailing `\\` (written on first use).
fn cont_path(d: &Path) -> std::path::PathBuf {
    let p = d.join("continued.obj");
    if !p.exists() {
        std::fs::write(&p, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 \\\n 3\nf 1 3 4\n").unwrap();
    }
    p
}

/// Issue 20: strict geometry, lenient attributes. Files other tools write (hand-made here,
/// each the shape of one seen in a peer's reader corpus) that trimesh reads: a missing MTL,
/// a missing texture, `vt`/`vn` indices past the file's coordinates, a NaN vertex colour, a
/// 2-corner face line among good ones, an exporter's own statement (`vc`), a `\` line
/// continuation, an ASCII PLY whose face records carry values past the header's. Through the
/// tools each is read with its geometry whole (the face count trimesh reads, where trimesh
/// reads it) and one warning naming the file, the line and what was dropped; `--strict` and
/// `FIND_STRICT=1` make each an error (exit 1). A bad vertex index stays an error without
/// either.
#[test]
fn lenient_attributes_strict_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let quad = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";
    let files: Vec<(&str, String, Option<&str>, &str)> = vec![
        ("missing-mtl.obj", format!("mtllib gone.mtl\n{quad}f 1 2 3\nf 1 3 4\n"), None, "gone.mtl"),
        (
            "missing-texture.obj",
            format!("mtllib has.mtl\nusemtl m\n{quad}vt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/2\n"),
            None,
            "gone.png",
        ),
        ("vt-past.obj", format!("{quad}f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n"), Some("line 5"), "UVs"),
        ("vn-past.obj", format!("{quad}f 1//1 2//1 3//1\nf 1//1 3//1 4//1\n"), Some("line 5"), "normals"),
        (
            "nan-colour.obj",
            "v 0 0 0 nan 0 0\nv 1 0 0 1 0 0\nv 0 1 0 1 0 0\nv 0 0 1 1 0 0\nf 1 2 3\nf 1 3 4\n".into(),
            Some("line 1"),
            "colours",
        ),
        ("two-corners.obj", format!("{quad}f 1 2 3\nf 1 3\nf 1 3 4\n"), Some("line 6"), "skipped"),
        // An exporter's own statement (OpenMesh writes colours as `vc` lines).
        (
            "own-statement.obj",
            format!("{quad}vc 1 0 0\nvc 0 1 0\nf 1 2 3\nf 1 3 4\n"),
            Some("line 5"),
            "'vc'",
        ),
        (
            "extra-values.ply",
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
             element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n\
             3 0 1 2 7 8\n3 0 2 3 7 8\n"
                .into(),
            Some("line 14"),
            "skipped",
        ),
    ];
    std::fs::write(d.join("has.mtl"), "newmtl m\nmap_Kd gone.png\n").unwrap();
    let py = util::python();
    for (name, text, place, dropped) in &files {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let o = util::run(util::bin("find-info").arg(&p).arg("--json"));
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{name}: {err}");
        let info = util::json(&String::from_utf8_lossy(&o.stdout));
        assert_eq!(info["faces"], 2, "{name}");
        assert_eq!(err.lines().count(), 1, "{name}: one warning line: {err}");
        assert!(
            err.starts_with("find-info: warning: ") && err.contains(&**name) && err.contains(dropped),
            "{err}"
        );
        if let Some(place) = place {
            assert!(err.contains(place), "{name}: {err}");
        }
        if let Some(py) = &py {
            let out = d.join(format!("{name}.trimesh"));
            std::fs::create_dir_all(&out).unwrap();
            let c = std::process::Command::new(py)
                .arg(util::repo().join("tests/python/trimesh_io.py"))
                .args(["load"])
                .arg(&p)
                .arg(&out)
                .output()
                .unwrap();
            if c.status.success() {
                let t = util::json(&String::from_utf8_lossy(&c.stdout));
                assert_eq!(t["faces"], 2, "{name}: trimesh reads {t}");
            } else {
                eprintln!("{name}: trimesh does not read it either");
            }
        }
        for strict in [true, false] {
            let mut cmd = util::bin("find-info");
            cmd.arg(&p);
            if strict {
                cmd.arg("--strict");
            } else {
                cmd.env("FIND_STRICT", "1");
            }
            let o = util::run(&mut cmd);
            assert_eq!(o.status.code(), Some(1), "{name} strict={strict}");
            // The file to blame: the OBJ, or the MTL that is missing.
            let e = String::from_utf8_lossy(&o.stderr);
            assert!(e.contains(&**name) || e.contains(dropped), "{name}: {e}");
        }
    }
    // --strict holds for every read of the run, also one made before the inputs (--reference).
    let o = util::run(
        util::bin("find-info")
            .arg("--reference")
            .arg(d.join("vt-past.obj"))
            .arg(cont_path(d))
            .arg("--strict"),
    );
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("vt-past.obj"));
    // The continuation is the OBJ spec's, read the same strict or not.
    let cont = cont_path(d);
    for extra in [&[][..], &["--strict"]] {
        let o = util::run(util::bin("find-info").arg(&cont).arg("--json").args(extra));
        assert!(o.status.success() && o.stderr.is_empty(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(util::json(&String::from_utf8_lossy(&o.stdout))["faces"], 2);
    }
    let m = io::read_mesh(&cont).unwrap();
    assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]]);
    // Geometry stays strict: a vertex index past the vertices fails without --strict.
    let bad = d.join("bad-vertex.obj");
    std::fs::write(&bad, format!("{quad}f 1 2 9\n")).unwrap();
    let o = util::run(util::bin("find-info").arg(&bad));
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("bad-vertex.obj") && e.contains("line 5") && e.contains("out of range"), "{e}");
    // The library: read_mesh is strict, read_mesh_lenient returns the warnings.
    assert!(io::read_mesh(&d.join("vt-past.obj")).is_err());
    let (m, w) = io::read_mesh_lenient(&d.join("vt-past.obj")).unwrap();
    assert!(m.uvs.is_none() && w.len() == 1 && w[0].place.as_deref() == Some("line 5"), "{w:?}");
}

/// Issue 20: the reader corpus (`make corpus`, scripts/reader_corpus.py): 48 OBJ/PLY/STL files
/// that other tools wrote (OpenMesh's and meshio's reader tests, pymeshlab's sample meshes from
/// several exporters and a range scanner, files written by MeshLab's and trimesh's writers),
/// each with what trimesh and pymeshlab read. Through `find-info --json`, every file a
/// reference reads as a mesh we read too — the face count of one of them (they differ where a
/// polygon repeats corners: trimesh fans it, MeshLab drops the degenerate triangles), the
/// bounds to 1e-6 of the diagonal, the area to 1e-5, vertex colours and UVs where trimesh
/// reads them and only there — with any warning on its own line naming
/// the file; point clouds give their vertices and no faces; nothing runs past 60 s or ends
/// other than with exit 0 or 1.
#[test]
fn peer_reader_corpus() {
    let root = std::env::var_os("FIND_CORPUS")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| util::repo().join("target/reader-corpus"));
    let manifest = root.join("manifest.json");
    if !manifest.exists() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but the reader corpus is not at {} (run `make corpus`)",
            root.display()
        );
        eprintln!("skipped: no reader corpus at {} (run `make corpus`)", root.display());
        return;
    }
    let m = util::json(&std::fs::read_to_string(&manifest).unwrap());
    let entries = m["files"].as_array().unwrap();
    assert!(entries.len() >= 40, "{} files in the corpus", entries.len());
    let (mut meshes, mut clouds, mut warned) = (0, 0, Vec::new());
    for e in entries {
        let name = e["file"].as_str().unwrap();
        let path = root.join("files").join(name);
        let o = util::run_guarded(
            util::bin("find-info").arg(&path).arg("--json"),
            std::time::Duration::from_secs(60),
        );
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        let code = o.status.code();
        assert!(matches!(code, Some(0) | Some(1)), "{name}: exit {code:?}: {err}");
        for line in err.lines() {
            assert!(line.starts_with("find-info: ") && line.contains(name), "{name}: {line}");
        }
        let refs: Vec<&serde_json::Value> =
            [&e["trimesh"], &e["pymeshlab"]].into_iter().filter(|r| r.get("faces").is_some()).collect();
        let read_faces = refs.iter().any(|r| r["faces"].as_u64().unwrap() > 0);
        if refs.is_empty() {
            // Neither reference reads it: a clear refusal is as good as a reading.
            continue;
        }
        assert_eq!(code, Some(0), "{name}: a reference reads it, we refuse: {err}");
        let info = util::json(&String::from_utf8_lossy(&o.stdout));
        if !err.is_empty() {
            warned.push(format!("{name}: {}", err.trim()));
        }
        let faces = info["faces"].as_u64().unwrap();
        if !read_faces {
            assert_eq!(faces, 0, "{name}");
            let v = e["pymeshlab"]["vertices"].as_u64().unwrap();
            assert_eq!(info["vertices"].as_u64().unwrap(), v, "{name}: the point cloud's vertices");
            clouds += 1;
            continue;
        }
        let r = refs.iter().find(|r| r["faces"].as_u64() == Some(faces)).unwrap_or_else(|| {
            panic!("{name}: {faces} faces; trimesh {}, pymeshlab {}", e["trimesh"], e["pymeshlab"])
        });
        let area = r["area"].as_f64().unwrap();
        let ours = info["area_m2"].as_f64().unwrap();
        assert!((ours - area).abs() <= 1e-5 * area, "{name}: area {ours} against {area}");
        // Colours and UVs: what trimesh reads (pymeshlab reports colours on meshes without).
        if e["trimesh"]["faces"].as_u64().unwrap_or(0) > 0 {
            let attrs = info["attributes"].as_array().unwrap();
            for (key, ours) in [("colours", "colors"), ("uvs", "uvs")] {
                assert_eq!(
                    attrs.iter().any(|a| a == ours),
                    e["trimesh"][key].as_bool().unwrap(),
                    "{name}: {key}: ours {attrs:?}"
                );
            }
        }
        // Bounds: ours from a mesh read back through the library (find-info prints none).
        let mesh = io::read_mesh_lenient(&path).unwrap().0;
        let (lo, hi) = mesh
            .positions
            .iter()
            .fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
        let b = &r["bounds"];
        let rlo = Vec3::from_array(std::array::from_fn(|k| b[0][k].as_f64().unwrap() as f32));
        let rhi = Vec3::from_array(std::array::from_fn(|k| b[1][k].as_f64().unwrap() as f32));
        let tol = 1e-6 * (rhi - rlo).length();
        assert!(
            (lo - rlo).abs().max_element() <= tol && (hi - rhi).abs().max_element() <= tol,
            "{name}: bounds {lo}..{hi} against {rlo}..{rhi}"
        );
        meshes += 1;
    }
    eprintln!("reader corpus: {meshes} meshes and {clouds} point clouds read as the references read them");
    for w in &warned {
        eprintln!("  warned: {w}");
    }
    assert!(meshes >= 40, "{meshes} meshes compared");
}

/// What trimesh and pymeshlab read from `mesh` (tests/python/peer_outputs.py), with the
/// arrays they read in `dir`.
fn peers_read(py: &Path, mesh: &Path, dir: &Path, sidecars: &[std::path::PathBuf]) -> serde_json::Value {
    let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&mesh, &dir];
    for s in sidecars {
        args.push(s);
    }
    util::json(&util::run_python(py, "peer_outputs.py", &args))
}

fn npy_f64(path: &Path) -> Vec<f64> {
    npy::read_npy(path).unwrap().to_f64_vec().unwrap()
}

/// Issue 17 items 2 and 4: each kind of mesh the tools write, read by trimesh and pymeshlab
/// as their users read files, gives what we wrote:
/// - find-synth's scan (OBJ + MTL + PNG, a per-triangle texture atlas like Foot3D's):
///   pymeshlab reads our vertices, faces, per-corner UVs (to 1e-6) and texture; trimesh
///   with `merge_tex=True` reads one body of our vertices and the texture's size;
/// - find-template-resample of the procedural foot (colours, UVs without a texture, the
///   cap mask, keypoints) as PLY with `--sidecars`: trimesh shows it by its colours (ours,
///   exactly as bytes) and pymeshlab reads them (to half a step); the cap mask is in
///   trimesh's `_ply_raw` and, as numpy reads it, in `STEM.cap.npy`; the keypoints, as
///   Python's csv module reads them, in `STEM.keypoints.csv`;
/// - find-slice of the scan as PLY: the texture travels as `STEM.png` named by a
///   `TextureFile` comment, which both read (pymeshlab: our per-corner UVs to 1e-6);
/// - find-shapes as STL: both weld it to our vertex count.
#[test]
fn our_outputs_read_whole_in_trimesh_and_pymeshlab() {
    let Some(py) = util::python() else { return };
    let dir = util::tempdir();
    let d = dir.path();
    let ok = |o: std::process::Output, what: &str| {
        assert!(o.status.success(), "{what}: {}", String::from_utf8_lossy(&o.stderr));
    };
    let corner_uvs = |m: &Mesh| -> Vec<Vec2> {
        (0..m.face_count())
            .flat_map(|f| (0..3).map(move |k| (f, k)))
            .map(|(f, k)| corner_uv(m, f, k))
            .collect()
    };
    let same_uvs = |wedge: &[f64], m: &Mesh, what: &str| {
        let ours = corner_uvs(m);
        assert_eq!(wedge.len(), 2 * ours.len(), "{what}: per-corner UV count");
        let worst = ours
            .iter()
            .enumerate()
            .map(|(i, uv)| (wedge[2 * i] as f32 - uv.x).abs().max((wedge[2 * i + 1] as f32 - uv.y).abs()))
            .fold(0.0, f32::max);
        assert!(worst <= 1e-6, "{what}: per-corner UVs differ by {worst}");
    };
    // The synthetic scan.
    let data = d.join("data");
    ok(
        util::run(util::bin("find-synth").arg("-o").arg(&data).args(util::one_scan_synth_args(128))),
        "find-synth",
    );
    let scan_path = data.join("0001/A/0001-A.obj");
    let scan = io::read_mesh(&scan_path).unwrap();
    let peers = d.join("scan-peers");
    std::fs::create_dir(&peers).unwrap();
    let r = peers_read(&py, &scan_path, &peers, &[]);
    let (tm, ml) = (&r["trimesh"], &r["pymeshlab"]);
    assert_eq!(ml["vertices"], scan.vertex_count(), "{r}");
    assert_eq!(ml["faces"], scan.face_count(), "{r}");
    assert_eq!(ml["textures"], serde_json::json!(["0001-A.png"]), "{r}");
    same_uvs(&npy_f64(&peers.join("ml_wuv.npy")), &scan, "pymeshlab, the scan");
    assert_eq!(tm["merged_vertices"], scan.vertex_count(), "{r}");
    assert_eq!(tm["merged_bodies"], 1, "{r}");
    let tex = scan.texture.as_ref().unwrap();
    assert_eq!(tm["image"], serde_json::json!([tex.image.width(), tex.image.height()]), "{r}");

    // The procedural foot resampled to PLY with its sidecars.
    let foot_obj = d.join("foot.obj");
    io::write_mesh(&foot_obj, &shapes::foot(24)).unwrap();
    let foot_ply = d.join("foot.ply");
    ok(
        util::run(util::bin("find-template-resample").arg(&foot_obj).arg("-o").arg(&foot_ply).args([
            "--faces",
            "3000",
            "--sidecars",
            "-q",
        ])),
        "find-template-resample --sidecars",
    );
    let foot = io::read_mesh(&foot_ply).unwrap();
    assert!(foot.uvs.is_none(), "UVs without a texture give way to the colours in PLY");
    let (cap_npy, kp_csv) = (d.join("foot.cap.npy"), d.join("foot.keypoints.csv"));
    let peers = d.join("foot-peers");
    std::fs::create_dir(&peers).unwrap();
    let r = peers_read(&py, &foot_ply, &peers, &[cap_npy.clone(), kp_csv.clone()]);
    let (tm, ml) = (&r["trimesh"], &r["pymeshlab"]);
    assert_eq!(tm["kind"], "vertex", "trimesh shows the foot by its colours: {tm}");
    let tm_c = npy::read_npy(&peers.join("tm_c.npy")).unwrap();
    let NpyData::U8(tm_c) = tm_c.data else { panic!("trimesh colours are not uint8") };
    let ours = foot.colors.as_ref().unwrap();
    assert_eq!(tm_c.len(), 4 * ours.len());
    for (i, c) in ours.iter().enumerate() {
        let want = (*c * 255.0).round();
        assert_eq!(
            [tm_c[4 * i] as f32, tm_c[4 * i + 1] as f32, tm_c[4 * i + 2] as f32],
            want.to_array(),
            "vertex {i}"
        );
    }
    assert_eq!(ml["vertex_color"], true, "{ml}");
    let ml_c = npy_f64(&peers.join("ml_c.npy"));
    for (i, c) in ours.iter().enumerate() {
        for k in 0..3 {
            assert!((ml_c[4 * i + k] as f32 - c[k]).abs() <= 0.5 / 255.0 + 1e-6, "pymeshlab colour {i}");
        }
    }
    let cap: Vec<usize> = foot
        .face_mask(CAP_ATTRIBUTE)
        .unwrap()
        .iter()
        .enumerate()
        .filter(|(_, &m)| m)
        .map(|(i, _)| i)
        .collect();
    assert!(cap.len() > 10);
    assert_eq!(tm["ply_cap"], serde_json::json!(cap), "the cap as trimesh keeps it");
    let side = &r["sidecars"];
    assert_eq!(side[cap_npy.to_str().unwrap()], serde_json::json!(cap), "the cap sidecar as numpy reads it");
    let rows = side[kp_csv.to_str().unwrap()].as_array().unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["Model"], "FIND");
    assert_eq!(rows[0].as_object().unwrap().len(), foot.keypoints.len() + 1);
    for (name, v) in &foot.keypoints {
        assert_eq!(rows[0][name], v.to_string(), "keypoint {name}");
    }
    // The sidecars read back through our own flags onto the mesh without them.
    let mut bare = foot.clone();
    bare.face_attributes.clear();
    bare.keypoints.clear();
    let bare_path = d.join("bare.ply");
    io::write_mesh(&bare_path, &bare).unwrap();
    let back = d.join("back.ply");
    ok(
        util::run(
            util::bin("find-template-resample")
                .arg(&bare_path)
                .arg("-o")
                .arg(&back)
                .arg("--face-mask")
                .arg(format!("cap={}", cap_npy.display()))
                .arg("--keypoints")
                .arg(&kp_csv)
                .args(["--faces", &foot.face_count().to_string(), "-q"]),
        ),
        "find-template-resample reading the sidecars",
    );
    let back = io::read_mesh(&back).unwrap();
    assert_eq!(back.face_count(), foot.face_count());
    assert_eq!(back.face_mask(CAP_ATTRIBUTE), foot.face_mask(CAP_ATTRIBUTE));
    assert_eq!(back.keypoints, foot.keypoints);
    // --sidecars with the mesh on stdout is a usage error.
    let o = util::run(util::bin("find-template-resample").arg(&foot_obj).args([
        "-o",
        "-",
        "--output-format",
        "ply",
        "--sidecars",
    ]));
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    // … refused before any work: an input that does not exist is not even opened, in each
    // tool that writes a mesh; find-synth's dataset mode has no mesh for sidecars.
    let missing = d.join("no-such-mesh.obj");
    let stdout_sidecars = ["-o", "-", "--output-format", "ply", "--sidecars"];
    for (tool, args) in [
        ("find-template-resample", vec![missing.to_str().unwrap()]),
        ("find-slice", vec![missing.to_str().unwrap()]),
        ("find-shapes", vec!["foot"]),
        ("find-synth", vec!["--template"]),
    ] {
        let o = util::run(util::bin(tool).args(&args).args(stdout_sidecars));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.code() == Some(2) && err.contains("--sidecars"), "{tool}: {err}");
    }
    let o = util::run(util::bin("find-synth").arg("-o").arg(d.join("ds")).arg("--sidecars"));
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!d.join("ds").exists());

    // The scan sliced to PLY: the texture beside it.
    let sliced_path = d.join("sliced.ply");
    ok(
        util::run(util::bin("find-slice").arg(&scan_path).arg("-o").arg(&sliced_path).arg("-q")),
        "find-slice",
    );
    assert!(d.join("sliced.png").is_file());
    let sliced = io::read_mesh(&sliced_path).unwrap();
    assert!(sliced.texture.is_some() && sliced.uvs.is_some());
    let peers = d.join("sliced-peers");
    std::fs::create_dir(&peers).unwrap();
    let r = peers_read(&py, &sliced_path, &peers, &[]);
    let (tm, ml) = (&r["trimesh"], &r["pymeshlab"]);
    assert_eq!(ml["textures"], serde_json::json!(["sliced.png"]), "{r}");
    assert_eq!(ml["vertices"], sliced.vertex_count(), "{r}");
    same_uvs(&npy_f64(&peers.join("ml_wuv.npy")), &sliced, "pymeshlab, the sliced scan");
    assert_eq!(tm["kind"], "texture", "{r}");
    assert_eq!(tm["image"], serde_json::json!([tex.image.width(), tex.image.height()]), "{r}");
    assert_eq!(tm["merged_vertices"], sliced.vertex_count(), "{r}");

    // STL: both weld the corners back to our vertices.
    let stl = d.join("foot.stl");
    ok(util::run(util::bin("find-shapes").args(["foot", "--faces", "4000", "-o"]).arg(&stl)), "find-shapes");
    let ours = io::read_mesh(&stl).unwrap();
    let peers = d.join("stl-peers");
    std::fs::create_dir(&peers).unwrap();
    let r = peers_read(&py, &stl, &peers, &[]);
    assert_eq!(r["trimesh"]["merged_vertices"], ours.vertex_count(), "{r}");
    assert_eq!(r["pymeshlab"]["vertices"], ours.vertex_count(), "{r}");
    assert_eq!(r["pymeshlab"]["faces"], ours.face_count(), "{r}");
}

/// find-eval's `--errors-ply`: pymeshlab (MeshLab's library) reads the error as each vertex's
/// quality, the PLY property `quality` (MeshLab's colour scales and histograms work on it),
/// equal to `error_mm` to float precision; trimesh sees the colours.
#[test]
fn the_error_mesh_gives_meshlab_its_quality() {
    let Some(py) = util::python() else { return };
    let dir = util::tempdir();
    let d = dir.path();
    let (pred, truth, out) = (d.join("pred.ply"), d.join("truth.ply"), d.join("errors.ply"));
    util::run_ok(util::bin("find-shapes").args(["foot", "--faces", "4000", "-o"]).arg(&truth));
    let mut moved = io::read_mesh(&truth).unwrap();
    for p in &mut moved.positions {
        p.z *= 1.05;
    }
    io::write_mesh(&pred, &moved).unwrap();
    util::run_ok(
        util::bin("find-eval").arg(&pred).arg(&truth).arg("--errors-ply").arg(&out).args(["--views", "0"]),
    );
    let peers = d.join("peers");
    std::fs::create_dir(&peers).unwrap();
    let r = peers_read(&py, &out, &peers, &[]);
    assert_eq!(r["pymeshlab"]["vertex_scalar"], true, "{}", r["pymeshlab"]);
    assert_eq!(r["trimesh"]["kind"], "vertex", "{}", r["trimesh"]);
    let q = npy_f64(&peers.join("ml_q.npy"));
    let ours = io::read_mesh(&out).unwrap();
    let Some(find::mesh::AttributeValues::F32(mm)) =
        ours.vertex_attributes.get("error_mm").map(|a| a.values.clone())
    else {
        panic!("no error_mm")
    };
    assert_eq!(q.len(), mm.len());
    assert!(q.iter().zip(&mm).all(|(a, b)| (a - *b as f64).abs() < 1e-5), "quality is error_mm");
    assert!(mm.iter().any(|&v| v > 1.0), "a foot 5 % taller is millimetres off somewhere");
}
