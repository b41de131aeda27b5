//! find-render driven as a user would: outputs, camera files that travel with the images,
//! the cap mask, and bad input (one-line errors naming the file, exit 1, nothing written).

use crate::util::{bin, run, run_ok, shared_data, stderr, tempdir};
use find::io::npy;
use find::mesh::{Attribute, AttributeValues};
use std::path::Path;

fn foot(path: &Path, faces: usize) {
    let o = run(bin("find-shapes").args(["foot", "--faces", &faces.to_string(), "-o"]).arg(path));
    assert!(o.status.success(), "find-shapes failed: {}", stderr(&o));
}

#[test]
fn renders_views_sheet_and_cameras_that_round_trip() {
    let dir = tempdir();
    let d = dir.path();
    foot(&d.join("foot.ply"), 3000);
    run_ok(
        bin("find-render")
            .arg(d.join("foot.ply"))
            .args(["--views", "3", "--size", "64", "--mode", "silhouette", "-o"])
            .arg(d.join("sil"))
            .arg("--contact-sheet")
            .arg(d.join("sheet.png"))
            .arg("--write-cameras")
            .arg(d.join("cams.json")),
    );
    for k in 0..3 {
        let img = image::open(d.join(format!("sil/{k:03}.png"))).unwrap().into_luma8();
        assert_eq!(img.dimensions(), (64, 64));
        let on = img.pixels().filter(|p| p.0[0] == 255).count();
        let off = img.pixels().filter(|p| p.0[0] == 0).count();
        assert_eq!(on + off, 64 * 64, "binary silhouette");
        assert!(on > 300 && off > 1000, "view {k}: {on} px covered");
    }
    // 3 views → 2×2 grid.
    assert_eq!(image::open(d.join("sheet.png")).unwrap().into_rgb8().dimensions(), (128, 128));
    // Rendering again from the written camera file gives the same images.
    let o = run_ok(
        bin("find-render")
            .arg(d.join("foot.ply"))
            .arg("--cameras")
            .arg(d.join("cams.json"))
            .args(["--mode", "silhouette", "-q", "-o"])
            .arg(d.join("again.png")),
    );
    assert!(o.stderr.is_empty(), "--quiet: {}", stderr(&o));
    for k in 0..3 {
        assert_eq!(
            std::fs::read(d.join(format!("sil/{k:03}.png"))).unwrap(),
            std::fs::read(d.join(format!("again-{k:03}.png"))).unwrap()
        );
    }
}

#[test]
fn depth_png_is_16_bit_metres_and_npy_is_hwc() {
    let dir = tempdir();
    let d = dir.path();
    foot(&d.join("foot.ply"), 3000);
    let cams = r#"{"width":160,"height":128,"eye":[0,0,0.4],"at":[0,0,0],"up":[1,0,0]}"#;
    std::fs::write(d.join("top.json"), cams).unwrap();
    run_ok(
        bin("find-render")
            .arg(d.join("foot.ply"))
            .arg("--cameras")
            .arg(d.join("top.json"))
            .args(["--mode", "depth", "-o"])
            .arg(d.join("depth.png")),
    );
    let img = image::open(d.join("depth.png")).unwrap().into_luma16();
    assert_eq!(img.dimensions(), (160, 128));
    // The foot (z from 0 to ~0.09 m) seen from z = 0.4: depths between 0.31 and 0.4 m (units of 0.1 mm).
    let fg: Vec<u16> = img.pixels().map(|p| p.0[0]).filter(|&v| v > 0).collect();
    assert!(fg.len() > 1000, "{} px covered", fg.len());
    assert!(
        fg.iter().all(|&v| (3000..=4000).contains(&v)),
        "depths {:?}..{:?}",
        fg.iter().min(),
        fg.iter().max()
    );
    for (mode, c) in [("rgb", 3), ("normals", 3), ("soft", 1), ("faces", 1)] {
        let out = d.join(format!("{mode}.npy"));
        let o = run(bin("find-render")
            .arg(d.join("foot.ply"))
            .arg("--cameras")
            .arg(d.join("top.json"))
            .args(["--mode", mode, "-o"])
            .arg(&out));
        assert!(o.status.success(), "{mode}: {}", stderr(&o));
        let a = npy::read_npy(&out).unwrap();
        assert_eq!(a.shape, vec![128, 160, c], "{mode}");
    }
    // Normals seen from above on the cap-less top are unit length where covered.
    let n = npy::read_npy(&d.join("normals.npy")).unwrap().to_f32_vec().unwrap();
    for px in n.chunks(3) {
        let l = (px[0] * px[0] + px[1] * px[1] + px[2] * px[2]).sqrt();
        assert!(l == 0.0 || (l - 1.0).abs() < 1e-4, "{px:?}");
    }
}

/// From above, hiding the cap shows the inside of the foot; FIND's blanking makes those
/// pixels background instead (fewer covered pixels, a hole where the cap was).
#[test]
fn mask_modes_hide_or_blank_the_cap() {
    let dir = tempdir();
    let d = dir.path();
    foot(&d.join("foot.ply"), 3000);
    std::fs::write(d.join("top.json"), r#"{"width":96,"height":96,"eye":[-0.05,0,0.45],"at":[-0.05,0,0]}"#)
        .unwrap();
    let mut covered = vec![];
    for extra in [&["--mask-mode", "hide"][..], &["--mask-mode", "blank"], &["--no-mask"]] {
        let out = d.join("s.npy");
        let o = run(bin("find-render")
            .arg(d.join("foot.ply"))
            .arg("--cameras")
            .arg(d.join("top.json"))
            .args(["--mode", "silhouette", "-o"])
            .arg(&out)
            .args(extra));
        assert!(o.status.success(), "{extra:?}: {}", stderr(&o));
        let v = npy::read_npy(&out).unwrap().to_f32_vec().unwrap();
        covered.push(v.iter().filter(|&&x| x == 1.0).count());
    }
    // Hiding keeps the outline (the inside shows through); blanking cuts the cap's pixels out.
    assert_eq!(covered[0], covered[2], "{covered:?}");
    assert!(covered[1] + 50 < covered[0], "{covered:?}");
}

#[test]
fn attribute_maps_interpolate_vertex_values() {
    let dir = tempdir();
    let d = dir.path();
    let mut m = find::shapes::foot(12);
    let z: Vec<f32> = m.positions.iter().flat_map(|p| [p.z, 1.0]).collect();
    m.vertex_attributes.insert("zone".into(), Attribute { dim: 2, values: AttributeValues::F32(z) });
    find::io::write_mesh(&d.join("foot.ply"), &m).unwrap();
    run_ok(
        bin("find-render")
            .arg(d.join("foot.ply"))
            .args(["--views", "1", "--size", "48", "--mode", "attr", "--attr", "zone", "-o"])
            .arg(d.join("zone.npy")),
    );
    let a = npy::read_npy(&d.join("zone.npy")).unwrap();
    assert_eq!(a.shape, vec![48, 48, 2]);
    let v = a.to_f32_vec().unwrap();
    let top = m.bounds().unwrap().1.z;
    let mut covered = 0;
    for px in v.chunks(2) {
        if px[1] == 0.0 {
            assert_eq!(px[0], 0.0);
        } else {
            covered += 1;
            assert!((px[1] - 1.0).abs() < 1e-5 && px[0] >= -1e-6 && px[0] <= top + 1e-6, "{px:?}");
        }
    }
    assert!(covered > 200);
    // The soft blend of the same attribute: same shape, the constant channel is 1 wherever
    // any face is near (the blend normalises), and the heights stay in range.
    run_ok(
        bin("find-render")
            .arg(d.join("foot.ply"))
            .args(["--views", "1", "--size", "48", "--mode", "soft-attr", "--attr", "zone", "-o"])
            .arg(d.join("soft.npy")),
    );
    let s = npy::read_npy(&d.join("soft.npy")).unwrap();
    assert_eq!(s.shape, vec![48, 48, 2]);
    let s = s.to_f32_vec().unwrap();
    for (px, hard) in s.chunks(2).zip(v.chunks(2)) {
        if hard[1] == 1.0 {
            assert!((px[1] - 1.0).abs() < 1e-4 && px[0] >= -1e-5 && px[0] <= top + 1e-5, "{px:?}");
        }
    }
    let o = run(bin("find-render")
        .arg(d.join("foot.ply"))
        .args(["--views", "1", "--mode", "attr", "--attr", "nope", "-o"])
        .arg(d.join("nope.npy")));
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("no per-vertex attribute 'nope'") && stderr(&o).contains("zone"),
        "{}",
        stderr(&o)
    );
}

/// Each bad input: exit 1, one line on stderr naming the file, and no output written.
#[test]
fn bad_input_is_one_line_exit_1_and_writes_nothing() {
    let dir = tempdir();
    let d = dir.path();
    foot(&d.join("foot.ply"), 1000);
    find::io::write_mesh(&d.join("empty.ply"), &find::Mesh::new(vec![glam::Vec3::ZERO], vec![])).unwrap();
    let cam = |w: u32, eye: &str, at: &str| {
        format!(
            r#"[{{"width":{w},"height":32,"eye":{eye},"at":{at}}}, {{"width":32,"height":32,"eye":[0,0,0.4],"at":[0,0,0]}}]"#
        )
    };
    let cases: Vec<(&str, String, &str, &str)> = vec![
        ("malformed", "{\"width\": 32, \"height\":".into(), "foot.ply", "not a camera file"),
        ("zero size", cam(0, "[0,0,0.4]", "[0,0,0]"), "foot.ply", "empty"),
        ("inside", cam(32, "[0,0,0.04]", "[0,0.1,0.04]"), "foot.ply", "inside the mesh"),
        ("away", cam(32, "[0,0,0.4]", "[0,0,1]"), "foot.ply", "sees none"),
        ("empty mesh", cam(32, "[0,0,0.4]", "[0,0,0]"), "empty.ply", "no faces"),
    ];
    for (name, text, mesh, want) in cases {
        let cams = d.join(format!("{}.json", name.replace(' ', "-")));
        std::fs::write(&cams, text).unwrap();
        let out = d.join(format!("{}.png", name.replace(' ', "-")));
        let sheet = d.join("sheet.png");
        let o = run(bin("find-render")
            .arg(d.join(mesh))
            .arg("--cameras")
            .arg(&cams)
            .arg("-o")
            .arg(&out)
            .arg("--contact-sheet")
            .arg(&sheet));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
        assert!(err.starts_with("find-render: ") && err.contains(want), "{name}: {err}");
        let named = if mesh == "empty.ply" { d.join(mesh) } else { cams.clone() };
        assert!(err.contains(&named.display().to_string()), "{name}: {err}");
        let leftovers: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".png") || n.ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{name}: wrote {leftovers:?}");
    }
    // A zero --size is an error too, not an empty image.
    let o = run(bin("find-render")
        .arg(d.join("foot.ply"))
        .args(["--views", "2", "--size", "0", "-o"])
        .arg(d.join("z")));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("empty") && !d.join("z").exists(), "{}", stderr(&o));
    // Usage errors are exit 2.
    let o = run(bin("find-render").arg(d.join("foot.ply")).args(["-o"]).arg(d.join("u.png")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// The FIND template with its cap faces: no pixel of any arc view shows a cap face.
#[test]
fn find_template_cap_is_invisible() {
    let Some(data) = shared_data() else { return };
    let dir = tempdir();
    let d = dir.path();
    let t = data.join("find-template");
    run_ok(
        bin("find-render")
            .arg(t.join("template.obj"))
            .arg("--mask-faces")
            .arg(t.join("templ_masked_faces.npy"))
            .args(["--views", "5", "--size", "96", "--mode", "faces", "-o"])
            .arg(d.join("f"))
            .args(["--image-format", "npy"]),
    );
    let cap: Vec<i64> = npy::read_npy(&t.join("templ_masked_faces.npy")).unwrap().to_i64_vec().unwrap();
    let cap: std::collections::HashSet<i32> = cap.into_iter().map(|f| f as i32).collect();
    let mut covered = 0;
    for k in 0..5 {
        let f = npy::read_npy(&d.join(format!("f/{k:03}.npy"))).unwrap().to_i32_vec().unwrap();
        assert!(f.iter().all(|id| !cap.contains(id)), "view {k} shows a cap face");
        covered += f.iter().filter(|&&id| id >= 0).count();
    }
    assert!(covered > 5 * 500, "{covered} px covered");
    // The same mask as a bool array (one entry a face) gives the same images, in
    // find-render and through find-template-resample (which writes it back as indices).
    let faces = find::io::read_mesh(&t.join("template.obj")).unwrap().face_count();
    let mut flags = vec![false; faces];
    for &f in &cap {
        flags[f as usize] = true;
    }
    let bool_mask = d.join("cap-bool.npy");
    npy::write_npy(&bool_mask, &npy::NpyArray::from_bool(flags, &[faces]).unwrap()).unwrap();
    run_ok(
        bin("find-render")
            .arg(t.join("template.obj"))
            .arg("--mask-faces")
            .arg(&bool_mask)
            .args(["--views", "5", "--size", "96", "--mode", "faces", "-o"])
            .arg(d.join("b"))
            .args(["--image-format", "npy"]),
    );
    for k in 0..5 {
        let name = format!("{k:03}.npy");
        assert_eq!(
            std::fs::read(d.join("f").join(&name)).unwrap(),
            std::fs::read(d.join("b").join(&name)).unwrap()
        );
    }
    let resampled_cap = |mask: &Path, name: &str| {
        run_ok(
            bin("find-template-resample")
                .arg(t.join("template.obj"))
                .arg("--face-mask")
                .arg(format!("cap={}", mask.display()))
                .args(["--faces", "20000", "--write-face-mask"])
                .arg(format!("cap={}", d.join(name).display()))
                .arg("-o")
                .arg(d.join(format!("{name}.ply"))),
        );
        npy::read_npy(&d.join(name)).unwrap().to_i64_vec().unwrap()
    };
    let (from_bool, from_list) =
        (resampled_cap(&bool_mask, "b.npy"), resampled_cap(&t.join("templ_masked_faces.npy"), "l.npy"));
    assert!(from_list.len() > 100, "{}", from_list.len());
    assert_eq!(from_bool, from_list, "a bool mask must mark its true faces, not faces 0 and 1");
    // Without the mask the cap is seen from the top of the arc.
    run_ok(
        bin("find-render")
            .arg(t.join("template.obj"))
            .args(["--views", "5", "--size", "96", "--mode", "faces", "--no-mask", "-o"])
            .arg(d.join("g"))
            .args(["--image-format", "npy"]),
    );
    let seen = (0..5).any(|k| {
        let f = npy::read_npy(&d.join(format!("g/{k:03}.npy"))).unwrap().to_i32_vec().unwrap();
        f.iter().any(|id| cap.contains(id))
    });
    assert!(seen, "the unmasked cap shows in some view");
}
