//! find-synth: realism against the FIND template (a real scan), plausibility of the
//! anatomy, topology, keypoints, reproducibility, the dataset layout and bad input.

use crate::util::{bin, shared_data, tempdir};
use find::mesh::{boundary_loops, Topology};
use find::synth::anatomy::{part, Foot};
use find::synth::{self, scan, DatasetOptions, Placement, Pose, ScanOptions};
use glam::Vec3;
use rand::SeedableRng;
use std::path::Path;

/// A fast scan preset for tests.
fn fast(faces: usize) -> ScanOptions {
    ScanOptions { faces, texture_size: Some(256), placement: Placement::Canonical, ..ScanOptions::default() }
}

fn tex(seed: u64) -> synth::TextureParams {
    synth::texture::sample_texture(&mut rand::rngs::StdRng::seed_from_u64(seed))
}

fn template_with_cap(dir: &Path) -> find::Mesh {
    let t = dir.join("find-template");
    let mut m = find::io::read_mesh(&t.join("template.obj")).unwrap();
    let cap = find::io::read_npy(&t.join("templ_masked_faces.npy")).unwrap();
    let mut mask = vec![false; m.faces.len()];
    for i in cap.to_indices(m.faces.len(), "cap").unwrap() {
        mask[i as usize] = true;
    }
    m.set_face_mask("cap", &mask);
    m
}

/// Issue 3 item 4: a T-pose foot with the template's measured dimensions, sliced at the
/// same height (0.10 m above the lowest point) and registered (rotation, translation,
/// per-axis scale), lies within 4 mm mean symmetric point-to-surface distance of the FIND
/// template (50,000 area-weighted samples each way, BVH closest points). Measured: 2.93 mm (p95 8.7 mm).
#[test]
fn t_pose_with_template_dimensions_is_within_4mm_of_the_template() {
    let Some(dir) = shared_data() else { return };
    let real = template_with_cap(&dir);
    let opts = ScanOptions { faces: 40_000, cut_tilt_deg: 0.0, cut_height: (0.13, 0.13), ..fast(40_000) };
    let s = scan(&synth::template_identity(), &tex(1), &Pose::t_pose(), &opts, 3).unwrap();
    let r = synth::realism::compare(&real, &s.mesh, 0.10, 50_000).unwrap();
    eprintln!(
        "realism: synth→template {:.2} mm, template→synth {:.2} mm, symmetric {:.2} mm, p95 {:.2} mm, scale {:?}",
        r.synth_to_real * 1e3,
        r.real_to_synth * 1e3,
        r.symmetric * 1e3,
        r.p95 * 1e3,
        r.scale
    );
    assert!(r.symmetric < 0.004, "mean symmetric distance {:.2} mm ≥ 4 mm", r.symmetric * 1e3);
    // The registration needed no more than a few per cent of scale: the size is right too.
    for s in r.scale {
        assert!((s - 1.0).abs() < 0.06, "scale {s}");
    }
}

fn canonical(s: &synth::Scan) -> Vec<Vec3> {
    s.canonical_positions.clone()
}

/// Dimensions measured on the mesh (canonical frame) against the identity's ground truth.
#[test]
fn measured_dimensions_match_the_ground_truth() {
    for seed in [1u64, 2, 3] {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let id = synth::sample_identity(&mut rng);
        let s = scan(&id, &tex(seed), &Pose::t_pose(), &fast(20_000), seed).unwrap();
        let p = canonical(&s);
        let l = id.dims.foot_length as f32;
        let front = p.iter().map(|q| q.x).fold(f32::MIN, f32::max);
        let back =
            p.iter().filter(|q| q.z > 0.05 * l && q.z < 0.15 * l).map(|q| q.x).fold(f32::MAX, f32::min);
        let length = front - back;
        eprintln!("front {:.1} back {:.1} mm", front * 1e3, back * 1e3);
        let width = |u0: f32, u1: f32, zmax: f32| {
            let sel: Vec<&Vec3> = p.iter().filter(|q| q.x > u0 * l && q.x < u1 * l && q.z < zmax).collect();
            sel.iter().map(|q| q.y).fold(f32::MIN, f32::max)
                - sel.iter().map(|q| q.y).fold(f32::MAX, f32::min)
        };
        let ball = width(0.55, 0.85, 0.2 * l);
        let heel = width(0.1, 0.25, 0.15 * l);
        eprintln!(
            "seed {seed}: L {:.1}/{:.1} mm, ball {:.1}/{:.1} mm, heel {:.1}/{:.1} mm",
            length * 1e3,
            id.dims.foot_length * 1e3,
            ball * 1e3,
            id.dims.ball_breadth * 1e3,
            heel * 1e3,
            id.dims.heel_breadth * 1e3
        );
        assert!((length as f64 - id.dims.foot_length).abs() < 0.002, "length");
        assert!((ball as f64 - id.dims.ball_breadth).abs() < 0.003, "ball breadth");
        assert!((heel as f64 - id.dims.heel_breadth).abs() < 0.003, "heel breadth");
        // Within ANSUR's range after the non-weight-bearing factor.
        assert!((0.2..0.31).contains(&id.dims.foot_length));
    }
}

/// Neighbouring toes never touch: every vertex of one toe's distal part lies at least
/// 0.5 mm outside the next toe's solid, in the rest pose and when the toes are spread or
/// squeezed.
#[test]
fn toes_do_not_touch() {
    let id = synth::template_identity();
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    for labels in [vec!["T-Pose"], vec!["Toe Adduction"], vec!["Toe Abduction"], vec!["Toe Flexion"]] {
        let labels: Vec<String> = labels.into_iter().map(String::from).collect();
        let pose =
            if labels[0] == "T-Pose" { Pose::t_pose() } else { Pose::sample(labels.clone(), &mut rng) };
        let s = scan(&id, &tex(2), &pose, &fast(30_000), 9).unwrap();
        let foot = Foot::new(&id, &pose.angles, (Vec3::new(0.0, 0.0, 1.0), Vec3::Z));
        let parts = s.mesh.vertex_attributes["part"].values.as_mask(); // non-zero parts
        let part_of: Vec<u8> = match &s.mesh.vertex_attributes["part"].values {
            find::mesh::AttributeValues::U8(v) => v.clone(),
            other => panic!("part attribute of type {}", other.type_name()),
        };
        assert_eq!(parts.len(), part_of.len());
        for k in 0..4 {
            let mut closest = f32::INFINITY;
            for (i, &pp) in part_of.iter().enumerate() {
                let base = part::TOE + 3 * k as u8;
                let is_k = (base + 1..base + 3).contains(&pp) || pp == part::NAIL + k as u8;
                if is_k {
                    closest = closest.min(foot.toe_sdf(k + 1, s.canonical_positions[i]));
                }
            }
            eprintln!("{labels:?}: toe {} to toe {}: {:.2} mm", k + 1, k + 2, closest * 1e3);
            assert!(closest > 0.0005, "{labels:?}: toe {} touches toe {} ({closest} m)", k + 1, k + 2);
        }
    }
}

/// The arch is medial only: at 0.35–0.55 L the medial sole is well off the floor, the
/// lateral border on it.
#[test]
fn arch_is_only_medial() {
    for seed in [1u64, 4] {
        let id = synth::sample_identity(&mut rand::rngs::StdRng::seed_from_u64(seed));
        let s = scan(&id, &tex(seed), &Pose::t_pose(), &fast(20_000), seed).unwrap();
        let l = id.dims.foot_length as f32;
        let p = canonical(&s);
        let floor = p.iter().map(|q| q.z).fold(f32::MAX, f32::min);
        let band: Vec<&Vec3> =
            p.iter().filter(|q| q.x > 0.35 * l && q.x < 0.55 * l && q.z < 0.1 * l).collect();
        let ymin = band.iter().map(|q| q.y).fold(f32::MAX, f32::min);
        let ymax = band.iter().map(|q| q.y).fold(f32::MIN, f32::max);
        let low = |sel: &dyn Fn(f32) -> bool| {
            band.iter().filter(|q| sel(q.y)).map(|q| q.z).fold(f32::MAX, f32::min) - floor
        };
        let medial = low(&|y| y < ymin * 0.5);
        let lateral = low(&|y| y > ymax * 0.5);
        eprintln!("seed {seed}: medial clearance {:.1} mm, lateral {:.1} mm", medial * 1e3, lateral * 1e3);
        assert!(medial > 0.008, "medial clearance {medial}");
        assert!(lateral < 0.006, "lateral clearance {lateral}");
        assert!(medial > lateral + 0.005);
    }
}

/// Manifold, one open boundary (the shin cut) plus at most one per hole, outward normals.
#[test]
fn surface_is_manifold_except_the_openings() {
    let id = synth::sample_identity(&mut rand::rngs::StdRng::seed_from_u64(8));
    let mut rng = rand::rngs::StdRng::seed_from_u64(8);
    for (labels, holes) in [
        (vec!["T-Pose"], 0),
        (vec!["Strong Plantarflex"], 0),
        (vec!["Tiptoes"], 0),
        (vec!["Medial", "Eversion"], 3),
    ] {
        let labels: Vec<String> = labels.into_iter().map(String::from).collect();
        let pose = Pose::sample(labels.clone(), &mut rng);
        let opts = ScanOptions { max_holes: holes, placement: Placement::Loose, ..fast(10_000) };
        let s = scan(&id, &tex(3), &pose, &opts, 21).unwrap();
        let topo = Topology::of(&s.mesh);
        assert!(topo.is_manifold(), "{labels:?}: not manifold");
        let loops = boundary_loops(&s.mesh).len();
        let n_holes = s.truth.holes.len();
        assert!(loops >= 1 && loops <= 1 + n_holes, "{labels:?}: {loops} boundary loops, {n_holes} holes");
        if holes == 0 {
            assert_eq!(loops, 1);
            assert_eq!(s.mesh.face_count(), 10_000);
        }
        // Outward: capping the cut with a fan closes it with positive volume.
        let mut closed = s.mesh.clone();
        let lp = &boundary_loops(&s.mesh)[0];
        let c = lp.iter().map(|&v| closed.positions[v as usize]).sum::<Vec3>() / lp.len() as f32;
        closed.positions.push(c);
        let ci = (closed.positions.len() - 1) as u32;
        for w in 0..lp.len() {
            closed.faces.push([lp[(w + 1) % lp.len()], lp[w], ci]);
        }
        let v = closed.volume().abs();
        assert!(v > 5e-4, "{labels:?}: volume {v}");
        assert!(closed.volume() > 0.0 || holes > 0, "{labels:?}: inward normals");
    }
}

/// Standing on the floor flattens the sole into a contact patch at the floor height.
#[test]
fn standing_flattens_the_sole() {
    let id = synth::template_identity();
    let mut rng = rand::rngs::StdRng::seed_from_u64(2);
    let pose = Pose::sample(vec!["Standing on Floor".into()], &mut rng);
    assert!(pose.angles.weight_bearing);
    let quiet = ScanOptions { noise: (0.0, 0.0), ..fast(20_000) };
    let s = scan(&id, &tex(1), &pose, &quiet, 4).unwrap();
    let t = scan(&id, &tex(1), &Pose::t_pose(), &quiet, 4).unwrap();
    // Area of the faces lying in the floor plane (within 0.2 mm), canonical frame.
    let contact = |sc: &synth::Scan| {
        let p = &sc.canonical_positions;
        let floor = p.iter().map(|q| q.z).fold(f32::MAX, f32::min);
        sc.mesh
            .faces
            .iter()
            .filter(|f| f.iter().all(|&v| p[v as usize].z < floor + 0.0002))
            .map(|f| {
                let [a, b, c] = f.map(|v| p[v as usize]);
                0.5 * (b - a).cross(c - a).length() as f64
            })
            .sum::<f64>()
    };
    let (standing, relaxed) = (contact(&s), contact(&t));
    eprintln!("floor contact: standing {:.1} cm², T-pose {:.1} cm²", standing * 1e4, relaxed * 1e4);
    assert!(standing > 5e-4, "standing contact {standing} m²");
    assert!(relaxed < 1e-4, "T-pose contact {relaxed} m²");
}

/// Keypoints lie on the surface, their nearest vertex is within a grid step, and the
/// anatomical landmarks they come from are within a few millimetres of the surface.
#[test]
fn keypoints_lie_on_the_surface() {
    let id = synth::sample_identity(&mut rand::rngs::StdRng::seed_from_u64(6));
    let s =
        scan(&id, &tex(6), &Pose::t_pose(), &ScanOptions { placement: Placement::Loose, ..fast(20_000) }, 6)
            .unwrap();
    let bvh = find::geometry::TriangleBvh::new(&s.mesh);
    for name in synth::KEYPOINT_LABELS {
        let k = &s.truth.keypoints[name];
        let p = Vec3::new(k.xyz[0] as f32, k.xyz[1] as f32, k.xyz[2] as f32);
        let d = bvh.closest_point(p).unwrap().distance_sq.sqrt();
        assert!(d < 2e-5, "{name}: {d} m off the surface");
        let v = s.mesh.positions[k.nearest_vertex as usize];
        assert!(
            (v - p).length() < 2.0 * s.truth.grid_spacing as f32,
            "{name}: nearest vertex {} m away",
            (v - p).length()
        );
        assert!(k.on_surface_error < 0.006, "{name}: landmark {} m from the surface", k.on_surface_error);
        assert_eq!(s.mesh.keypoints[name], k.nearest_vertex);
    }
    // The big toe is the most anterior keypoint in the canonical frame (Egyptian or not, it
    // is near the front), the heel the most posterior.
    let c = |n: &str| s.truth.keypoints[n].canonical[0];
    assert!(c("heel") < c("arch1") && c("arch1") < c("arch2") && c("arch2") < c("arch3"));
    assert!(c("big toe") > c("little toe"));
}

fn read_all(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn small(seed: u64) -> DatasetOptions {
    DatasetOptions {
        subjects: 2,
        scans_per_subject: 2,
        seed,
        scan: ScanOptions { faces: 3000, texture_size: Some(128), ..ScanOptions::default() },
        overwrite: false,
    }
}

/// The same seed gives byte-identical files; another seed, other subjects. The layout and
/// the annotation schema are Foot3D's.
#[test]
fn dataset_is_reproducible_and_in_foot3d_layout() {
    let tmp = tempdir();
    let (a, b, c) = (tmp.path().join("a"), tmp.path().join("b"), tmp.path().join("c"));
    let sa = synth::write_dataset(&a, &small(7)).unwrap();
    // The same seed on one thread: the same bytes as on many.
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    one.install(|| synth::write_dataset(&b, &small(7))).unwrap();
    synth::write_dataset(&c, &small(8)).unwrap();
    assert_eq!(sa.scans, 4);
    let (fa, fb, fc) = (read_all(&a), read_all(&b), read_all(&c));
    // annotations.json, each scan's OBJ, MTL and PNG, and the folder's marker.
    assert_eq!(fa.len(), 1 + 4 * 3 + 1);
    assert!(fa == fb, "same seed, different bytes");
    for ((na, da), (nc, dc)) in fa.iter().zip(&fc) {
        assert_eq!(na, nc);
        if na.ends_with(".mtl") || na == find::io::folder::MARKER {
            continue; // the same material text and list of files by design
        }
        assert_ne!(da, dc, "{na}: a different seed gave the same file");
    }
    let names: Vec<&str> = fa.iter().map(|(n, _)| n.as_str()).collect();
    for n in [
        "0001/A/0001-A.obj",
        "0001/A/0001-A.mtl",
        "0001/A/0001-A.png",
        "0002/B/0002-B.obj",
        "annotations.json",
    ] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("annotations.json")).unwrap()).unwrap();
    let labels: Vec<&str> =
        doc["keypoint_labels"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(labels, synth::KEYPOINT_LABELS);
    assert_eq!(doc["generator"]["name"], "find-synth");
    assert_eq!(doc["generator"]["seed"], 7);
    let data = doc["data"].as_array().unwrap();
    assert_eq!(data.len(), 4);
    let ids: Vec<(String, String)> = data
        .iter()
        .map(|e| (e["Foot ID"].as_str().unwrap().into(), e["Scan ID"].as_str().unwrap().into()))
        .collect();
    assert_eq!(ids[0], ("0001".into(), "A".into()));
    assert_eq!(ids[3], ("0002".into(), "B".into()));
    for e in data {
        for key in [
            "OBJ file",
            "MTL file",
            "PNG file",
            "footedness",
            "pose",
            "Sex",
            "Age",
            "Height (cm)",
            "keypoints",
            "synth",
        ] {
            assert!(!e[key].is_null(), "{key} missing");
        }
        assert_eq!(e["footedness"], "Left");
        let pose: Vec<String> =
            e["pose"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect();
        let code = synth::pose_code(&pose).expect("pose words are Foot3D's");
        let stored: Vec<f64> =
            e["synth"]["pose_code"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(stored, code.to_vec());
        if e["Scan ID"] == "A" {
            assert_eq!(pose, vec!["T-Pose"]);
        }
        assert_eq!(e["keypoints"].as_array().unwrap().len(), 12);
        let t = &e["synth"];
        for key in [
            "shape_params",
            "joint_angles_deg",
            "texture_params",
            "keypoints",
            "rigid_transform",
            "cut_plane",
            "holes",
            "noise",
            "seed",
            "generator_version",
        ] {
            assert!(!t[key].is_null(), "synth.{key} missing");
        }
        // The OBJ reads back with its UVs, texture and the keypoint vertices.
        let folder = a.join(e["Foot ID"].as_str().unwrap()).join(e["Scan ID"].as_str().unwrap());
        let m = find::io::read_mesh(&folder.join(e["OBJ file"].as_str().unwrap())).unwrap();
        assert_eq!(m.face_count(), 3000);
        assert!(m.uvs.is_some() && m.texture.is_some());
        let kp0 = e["keypoints"][0].as_u64().unwrap() as usize;
        let xyz: Vec<f64> = t["keypoints"]["big toe"]["xyz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let v = m.positions[kp0];
        assert!((v - Vec3::new(xyz[0] as f32, xyz[1] as f32, xyz[2] as f32)).length() < 0.01);
    }
    // Scans of one subject share identity and texture.
    assert_eq!(data[0]["synth"]["shape_params"], data[1]["synth"]["shape_params"]);
    assert_eq!(data[0]["synth"]["texture_params"], data[1]["synth"]["texture_params"]);
    assert_ne!(data[0]["synth"]["shape_params"], data[2]["synth"]["shape_params"]);
}

/// Foot3D's pose words map to FIND's pose code as `get_pose_code` does.
#[test]
fn pose_words_map_to_finds_code() {
    let code = |w: &[&str]| synth::pose_code(&w.iter().map(|s| s.to_string()).collect::<Vec<_>>());
    assert_eq!(code(&["T-Pose"]).unwrap(), [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(
        code(&["Strong Plantarflex", "Toe Extension"]).unwrap(),
        [0.0, -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    );
    assert_eq!(
        code(&["Lateral", "Toe Adduction", "Tiptoes"]).unwrap(),
        [0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0]
    );
    assert!(code(&["Jazz Hands"]).is_none());
    // Sampled labels always map.
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    for _ in 0..200 {
        assert!(synth::pose_code(&synth::pose::sample_labels(&mut rng)).is_some());
    }
}

/// find-slice keeps the UVs and the texture of a generated scan.
#[test]
fn find_slice_keeps_the_texture() {
    let tmp = tempdir();
    let out = tmp.path().join("d");
    let st = bin("find-synth")
        .args([
            "-o",
            out.to_str().unwrap(),
            "--subjects",
            "1",
            "--scans-per-subject",
            "1",
            "--faces",
            "4000",
            "--texture-size",
            "128",
            "--quiet",
        ])
        .status()
        .unwrap();
    assert!(st.success());
    let src = out.join("0001/A/0001-A.obj");
    let dst = tmp.path().join("sliced/0001-A.obj");
    std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
    let st = bin("find-slice")
        .args([src.to_str().unwrap(), "-o", dst.to_str().unwrap(), "--quiet"])
        .status()
        .unwrap();
    assert!(st.success());
    let m = find::io::read_mesh(&dst).unwrap();
    assert!(m.uvs.is_some(), "find-slice dropped the UVs");
    assert!(m.texture.is_some(), "find-slice dropped the texture");
    assert!(tmp.path().join("sliced/0001-A.png").exists() && tmp.path().join("sliced/0001-A.mtl").exists());
}

/// Impossible ranges → exit 2, unwritable or occupied output → exit 1; nothing partial.
#[test]
fn bad_input_is_refused_and_leaves_nothing() {
    let tmp = tempdir();
    let out = tmp.path().join("out");
    let run = |args: &[&str]| {
        let o = bin("find-synth").args(args).output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let o = out.to_str().unwrap();
    for (args, code) in [
        (vec!["-o", o, "--faces", "10"], 2),
        (vec!["-o", o, "--cut-height", "0.2,0.1"], 2),
        (vec!["-o", o, "--scans-per-subject", "30"], 2),
        (vec!["-o", o, "--noise-mm", "1,banana"], 2),
    ] {
        let (c, err) = run(&args);
        assert_eq!(c, Some(code), "{args:?}: {err}");
        assert!(err.starts_with("find-synth: ") || err.contains("error:"), "{err}");
        assert!(!out.exists(), "{args:?} left {out:?}");
    }
    // A file where the parent folder should be: exit 1, nothing written.
    let file = tmp.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let under = file.join("data");
    // One small scan into `to`, with `extra` flags.
    let one_scan = |to: &Path, extra: &[&str]| {
        let mut args = vec!["-o".to_string(), to.to_string_lossy().into_owned()];
        args.extend(extra.iter().map(|s| s.to_string()));
        args.extend(crate::util::one_scan_synth_args(32));
        run(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let (c, err) = one_scan(&under, &[]);
    assert_eq!(c, Some(1), "{err}");
    assert!(err.starts_with("find-synth: "), "{err}");
    // An existing folder of someone else's files is not replaced, with or without --force.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "mine").unwrap();
    for force in [&[][..], &["--force"]] {
        let (c, err) = one_scan(&out, force);
        assert_eq!(c, Some(1), "{err}");
        assert!(err.contains("did not write"), "{err}");
        assert_eq!(std::fs::read_to_string(out.join("keep.txt")).unwrap(), "mine");
    }
    // A --preview into a missing folder is refused before the dataset is made.
    let fresh = tmp.path().join("fresh");
    let sheet = tmp.path().join("missing").join("sheet.png");
    let (c, err) = one_scan(&fresh, &["--preview", sheet.to_str().unwrap()]);
    assert_eq!(c, Some(1), "{err}");
    assert!(err.contains("sheet.png") && err.contains("does not exist"), "{err}");
    assert!(!fresh.exists(), "the dataset was made although its preview cannot be");
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers.len(), 2, "temporary folders left: {leftovers:?}");
}

/// `find-synth --slice` refuses a dataset it cannot slice as given, naming it, and writes
/// nothing: an empty `"data"` list, and a scan in millimetres (scaled by trimesh where the
/// venv has it, as another tool would have written it).
#[test]
fn slice_refuses_empty_and_millimetre_datasets() {
    let tmp = tempdir();
    let raw = tmp.path().join("raw");
    let o =
        bin("find-synth").arg("-o").arg(&raw).args(crate::util::one_scan_synth_args(32)).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = tmp.path().join("sliced");
    let slice = || {
        let o = bin("find-synth").arg("--slice").arg(&raw).arg("-o").arg(&out).arg("-q").output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let ann = raw.join("annotations.json");
    let original = std::fs::read_to_string(&ann).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&original).unwrap();
    let entry = doc["data"][0].clone();
    doc["data"] = serde_json::json!([]);
    std::fs::write(&ann, doc.to_string()).unwrap();
    let (c, err) = slice();
    assert_eq!(c, Some(1), "{err}");
    assert!(err.contains("annotations.json") && err.contains("no scans"), "{err}");
    assert!(!out.exists());
    std::fs::write(&ann, &original).unwrap();
    let obj = raw
        .join(entry["Foot ID"].as_str().unwrap())
        .join(entry["Scan ID"].as_str().unwrap())
        .join(entry["OBJ file"].as_str().unwrap());
    let ply = tmp.path().join("scan.ply");
    find::io::write_mesh(&ply, &find::io::read_mesh(&obj).unwrap()).unwrap();
    match crate::util::python() {
        Some(py) => {
            crate::util::run_python(&py, "trimesh_io.py", &[&"scale", &ply, &"1000", &obj]);
        }
        None => {
            let mut m = find::io::read_mesh(&obj).unwrap();
            m.positions.iter_mut().for_each(|p| *p *= 1000.0);
            find::io::obj::write_obj(&obj, &m).unwrap();
        }
    }
    let (c, err) = slice();
    assert_eq!(c, Some(1), "{err}");
    assert!(err.contains(obj.file_name().unwrap().to_str().unwrap()) && err.contains("millimetres"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(!out.exists());
}

/// Slicing a strongly plantarflexed scan 8 cm above its heel (`HeightFrom::Heel`, what
/// `find-synth --slice` uses) keeps much more of the foot than 8 cm above its lowest
/// point (a toe, along the shin), which keeps only the forefoot. (Measured: 265 vs 172 cm²
/// of skin; the T-pose keeps 565 cm², as the raised heel brings the ankle below the cut.)
#[test]
fn heel_referenced_slice_keeps_a_plantarflexed_foot() {
    use find::slice::{slice, HeightFrom, SliceOptions};
    let id = synth::template_identity();
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let pose = Pose::sample(vec!["Strong Plantarflex".into()], &mut rng);
    let s = scan(&id, &tex(1), &pose, &fast(12_000), 2).unwrap();
    let t = scan(&id, &tex(1), &Pose::t_pose(), &fast(12_000), 2).unwrap();
    let cut = |m: &find::Mesh, from| {
        // A posed scan, as find-synth --slice cuts it (no whole-foot check: a plantarflexed
        // foot keeps less by design).
        let options = SliceOptions { height: Some(0.08), from, check: false, ..SliceOptions::default() };
        let out = slice(m, &options).unwrap();
        // Area without the cap: how much foot is kept.
        let cap = out.mesh.face_mask(find::mesh::CAP_ATTRIBUTE).unwrap();
        (0..out.mesh.face_count()).filter(|&f| !cap[f]).map(|f| out.mesh.face_area(f) as f64).sum::<f64>()
    };
    let (heel, lowest, t_heel) =
        (cut(&s.mesh, HeightFrom::Heel), cut(&s.mesh, HeightFrom::Lowest), cut(&t.mesh, HeightFrom::Heel));
    eprintln!(
        "kept skin: plantarflexed from heel {:.0} cm², from lowest {:.0} cm²; T-pose from heel {:.0} cm²",
        heel * 1e4,
        lowest * 1e4,
        t_heel * 1e4
    );
    assert!(heel > 1.3 * lowest, "heel {heel} vs lowest {lowest}");
    assert!(heel < t_heel, "plantarflexed {heel} vs T-pose {t_heel}");
}

/// Issue 17 item 7: `find-synth --slice` flags (on stderr, even with `-q`) a scan whose
/// sliced area is far under the others' — here one scan of four narrowed and shortened to
/// 60 % in X and Y (the leg's height kept), standing in for a scan cut down to its
/// forefoot — naming it and the
/// `--exclude-scans` that leaves it out; find-train's selection then refuses a name that
/// is not in the dataset.
#[test]
fn slicing_flags_a_scan_much_smaller_than_the_others() {
    let dir = tempdir();
    let raw = dir.path().join("raw");
    let o =
        bin("find-synth").arg("-o").arg(&raw).args(crate::util::synth_args(2, 2, 3000, 64)).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let victim = raw.join("0002/A/0002-A.obj");
    let mut m = find::io::read_mesh(&victim).unwrap();
    let c = m.positions.iter().copied().sum::<Vec3>() / m.vertex_count() as f32;
    for p in &mut m.positions {
        *p = c + (*p - c) * Vec3::new(0.6, 0.6, 1.0);
    }
    find::io::write_mesh(&victim, &m).unwrap();
    let out = dir.path().join("sliced");
    let o = bin("find-synth").arg("--slice").arg(&raw).arg("-o").arg(&out).arg("-q").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let warnings: Vec<&str> = err.lines().filter(|l| l.contains("warning")).collect();
    // Exactly the scans under 75 % of the median sliced area (as recorded in the
    // annotations) are named, the shrunk one among them.
    let doc = crate::util::json(&std::fs::read_to_string(out.join("annotations.json")).unwrap());
    let areas: Vec<(String, f64)> = doc["data"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let name = format!("{}-{}", e["Foot ID"].as_str().unwrap(), e["Scan ID"].as_str().unwrap());
            (name, e["sliced"]["area_m2"].as_f64().unwrap())
        })
        .collect();
    let mut sorted: Vec<f64> = areas.iter().map(|a| a.1).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    for (name, area) in &areas {
        let named = warnings
            .iter()
            .any(|w| w.contains(&format!("{name}:")) && w.contains(&format!("--exclude-scans {name}")));
        assert_eq!(named, *area < 0.75 * median, "{name}: {area} m² against the median {median}: {err}");
    }
    assert!(warnings.iter().any(|w| w.contains("0002-A:")), "the shrunk scan is not flagged: {err}");
    let ann = find::train::dataset::Annotations::read(&out).unwrap();
    let mut sel =
        find::train::dataset::Selection { exclude_scans: vec!["0002-A".into()], ..Default::default() };
    let kept: Vec<String> = sel.apply(&ann).unwrap().iter().map(|e| e.name()).collect();
    assert_eq!(kept, ["0001-A", "0001-B", "0002-B"]);
    assert_eq!(warnings.len(), areas.iter().filter(|a| a.1 < 0.75 * median).count());
    sel.exclude_scans = vec!["0009-Z".into()];
    assert!(sel.apply(&ann).unwrap_err().to_string().contains("0009-Z"));
}
