//! `find::loss`: the cotangent Laplacian against a numpy transcription of PyTorch3D, the
//! chamfer against scipy's cKDTree, texture sampling on analytic textures, and bad input.

use crate::util::{self, tempdir};
use candle_core::{DType, Device, Tensor};
use find::loss::{self, ChamferDistance, LaplacianWeights, Smoothness, TextureSampling};
use find::mesh::{Texture, Uvs, CAP_ATTRIBUTE};
use find::Mesh;
use glam::{Vec2, Vec3};
use rand::SeedableRng;
use std::io::Write;

fn rng(seed: u64) -> rand::rngs::StdRng {
    rand::rngs::StdRng::seed_from_u64(seed)
}

fn vertices(m: &Mesh, dtype: DType) -> Tensor {
    let flat: Vec<f32> = m.positions.iter().flat_map(|p| p.to_array()).collect();
    Tensor::from_slice(&flat, (m.vertex_count(), 3), &Device::Cpu).unwrap().to_dtype(dtype).unwrap()
}

fn scalar(t: &Tensor) -> f64 {
    t.to_dtype(DType::F64).unwrap().to_scalar::<f64>().unwrap()
}

#[test]
fn smoothness_matches_numpy_pytorch3d() {
    let Some(py) = util::python() else { return };
    // The foot in metres (Heron clamp inactive), the same foot at 1/12 scale (the clamp
    // active on some faces, area² < 1e-12, and not on others), and an unreferenced vertex
    // (δ = −v).
    let mut foot = find::shapes::foot(6);
    foot.positions.push(Vec3::new(0.01, 0.02, 0.03));
    let mut tiny = foot.clone();
    tiny.positions.iter_mut().for_each(|p| *p /= 12.0);
    let clamped = (0..tiny.face_count()).filter(|&f| (tiny.face_area(f) as f64).powi(2) < 1e-12).count();
    let share = clamped as f64 / tiny.face_count() as f64;
    assert!(share > 0.1 && share < 0.9, "{share} of the faces clamped");
    assert!((0..foot.face_count()).all(|f| (foot.face_area(f) as f64).powi(2) > 1e-12));
    let dir = tempdir();
    for (name, m) in [("foot", &foot), ("tiny", &tiny)] {
        util::write_mesh_npy(dir.path(), name, m);
        let out = util::json(&util::run_python(
            &py,
            "cot_laplacian.py",
            &[&dir.path().join(format!("{name}_pos.npy")), &dir.path().join(format!("{name}_faces.npy"))],
        ));
        let sm = Smoothness::new(&m.faces, m.vertex_count()).unwrap();
        let su = sm.clone().with_weights(LaplacianWeights::Uniform);
        for dtype in [DType::F64, DType::F32] {
            let v = vertices(m, dtype);
            let tol = if dtype == DType::F64 { 1e-9 } else { 1e-4 };
            for (key, got) in [
                ("cot", scalar(&sm.laplacian(&v).unwrap())),
                ("uniform", scalar(&su.laplacian(&v).unwrap())),
                ("edge", scalar(&sm.edge_length(&v).unwrap())),
            ] {
                let want = out[key].as_f64().unwrap();
                assert!(
                    (got - want).abs() <= tol * want.abs(),
                    "{name} {dtype:?} {key}: {got} vs numpy {want}"
                );
            }
        }
        let delta = sm.laplacian_offsets(&vertices(m, DType::F64)).unwrap().to_vec2::<f64>().unwrap();
        let scale = m.diagonal() as f64;
        for (i, (a, b)) in delta.iter().zip(out["delta_cot"].as_array().unwrap()).enumerate() {
            for k in 0..3 {
                let b = b[k].as_f64().unwrap();
                assert!((a[k] - b).abs() < 1e-9 * scale, "{name} vertex {i}: δ {a:?} vs numpy {b}");
            }
        }
        let last = delta.last().unwrap();
        let p = m.positions.last().unwrap();
        assert!((last[0] + p.x as f64).abs() < 1e-12, "unreferenced vertex: δ = −v");
    }
}

fn write_points(path: &std::path::Path, t: &Tensor) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for p in t.to_dtype(DType::F64).unwrap().to_vec2::<f64>().unwrap() {
        writeln!(f, "{:.17e} {:.17e} {:.17e}", p[0], p[1], p[2]).unwrap();
    }
}

#[test]
fn chamfer_on_surface_samples_matches_scipy() {
    let Some(py) = util::python() else { return };
    let a = find::shapes::foot(10);
    let mut b = find::shapes::foot(7);
    b.positions.iter_mut().for_each(|p| p.z *= 1.05 + 0.1 * p.x);
    let sa = find::mesh::draw_surface_samples(&a.positions, &a.faces, None, 5000, &mut rng(1)).unwrap();
    let sb = find::mesh::draw_surface_samples(&b.positions, &b.faces, None, 5000, &mut rng(2)).unwrap();
    let pa = loss::sample_points(&vertices(&a, DType::F64), &a.faces, &sa).unwrap();
    let pb = loss::sample_points(&vertices(&b, DType::F64), &b.faces, &sb).unwrap();
    let dir = tempdir();
    write_points(&dir.path().join("a.txt"), &pa);
    write_points(&dir.path().join("b.txt"), &pb);
    let out = util::json(&util::run_python(
        &py,
        "chamfer.py",
        &[&dir.path().join("a.txt"), &dir.path().join("b.txt")],
    ));
    for (key, distance) in [("squared", ChamferDistance::Squared), ("euclidean", ChamferDistance::Euclidean)]
    {
        let want = out[key]["forward"].as_f64().unwrap() + out[key]["backward"].as_f64().unwrap();
        for dtype in [DType::F64, DType::F32] {
            let got = scalar(
                &loss::chamfer(&pa.to_dtype(dtype).unwrap(), &pb.to_dtype(dtype).unwrap(), distance).unwrap(),
            );
            let tol = if dtype == DType::F64 { 1e-6 } else { 1e-4 };
            assert!((got - want).abs() <= tol * want, "{key} {dtype:?}: {got} vs scipy {want}");
        }
    }
}

/// A flat unit sheet whose UVs are its x and y, with `image` as texture.
fn sheet(image: image::RgbImage) -> Mesh {
    let mut m = find::shapes::grid(4, 0.0);
    m.uvs = Some(Uvs {
        coords: m.positions.iter().map(|p| Vec2::new(p.x, p.y)).collect(),
        faces: m.faces.clone(),
    });
    m.texture = Some(Texture { path: "texture.png".into(), image });
    m
}

#[test]
fn texture_samples_read_a_gradient_texture_exactly() {
    // Red = u and green = v at pixel centres with align_corners (x = u·255, row from the
    // top = (1−v)·255): bilinear reproduces the linear ramps exactly.
    let img = image::RgbImage::from_fn(256, 256, |x, y| image::Rgb([x as u8, (255 - y) as u8, 77]));
    let m = sheet(img);
    let s = loss::sample_texture(&m, 2000, &mut rng(3)).unwrap();
    assert_eq!((s.points.len(), s.colours.len(), s.mask.len()), (2000, 2000, 2000));
    assert!(s.mask.iter().all(|&k| k));
    for (p, c) in s.points.iter().zip(&s.colours) {
        let want = [p.x, p.y, 77.0 / 255.0];
        for k in 0..3 {
            assert!((c[k] - want[k]).abs() < 1e-4, "at {p}: colour {c:?} vs {want:?}");
        }
    }
}

#[test]
fn texture_samples_read_a_checkerboard_with_v_up() {
    // 64×64 pixels in 8×8 cells; a cell's colour encodes its column and its row from the top.
    let cell = |x: u32, y: u32| image::Rgb([(x / 8 * 32) as u8, (y / 8 * 32) as u8, 200]);
    let m = sheet(image::RgbImage::from_fn(64, 64, cell));
    let s = loss::sample_texture(&m, 4000, &mut rng(4)).unwrap();
    let mut checked = 0;
    for (p, c) in s.points.iter().zip(&s.colours) {
        let (x, y) = (p.x * 63.0, (1.0 - p.y) * 63.0);
        let (x0, y0) = (x.floor() as u32, y.floor() as u32);
        if x0 % 8 == 7 || y0 % 8 == 7 {
            continue; // blends two cells
        }
        let want = cell(x0, y0).0.map(|v| v as f32 / 255.0);
        assert!((0..3).all(|k| (c[k] - want[k]).abs() < 1e-5), "at {p}: {c:?} vs {want:?}");
        checked += 1;
    }
    assert!(checked > 2500, "{checked} samples inside cells");
}

#[test]
fn texture_samples_fall_back_to_vertex_colours_and_mask_the_cap() {
    // The procedural foot: vertex colours linear in z, and a `cap` face mask.
    let m = find::shapes::foot(8);
    let cap = m.face_mask(CAP_ATTRIBUTE).unwrap();
    let cap_area: f64 = (0..m.face_count()).filter(|&f| cap[f]).map(|f| m.face_area(f) as f64).sum();
    let frac = cap_area / m.area();
    let n = 20000;
    let s = loss::sample_texture(&m, n, &mut rng(5)).unwrap();
    let masked = s.mask.iter().filter(|&&k| !k).count() as f64 / n as f64;
    let sigma = (frac * (1.0 - frac) / n as f64).sqrt();
    assert!((masked - frac).abs() < 5.0 * sigma, "masked fraction {masked} vs cap area fraction {frac}");
    let top = m.positions.iter().map(|p| p.z).fold(0f32, f32::max);
    for ((p, c), &k) in s.points.iter().zip(&s.colours).zip(&s.mask) {
        let t = (p.z / top).clamp(0.0, 1.0);
        let want = [0.62 + 0.25 * t, 0.45 + 0.2 * t, 0.38 + 0.18 * t];
        assert!((0..3).all(|i| (c[i] - want[i]).abs() < 1e-4), "{c:?} vs {want:?}");
        if !k {
            assert!((p.z - top).abs() < 1e-5, "a masked sample off the cap at {p}");
        }
    }
    // Without the cap rule nothing is masked; without any colour everything is.
    let all = loss::sample_texture_with(
        &m,
        1000,
        &mut rng(5),
        &TextureSampling { mask_cap: false, mask_white: false },
    )
    .unwrap();
    assert!(all.mask.iter().all(|&k| k));
    let bare = Mesh::new(m.positions.clone(), m.faces.clone());
    assert!(loss::sample_texture(&bare, 100, &mut rng(6)).unwrap().mask.iter().all(|&k| !k));
}

#[test]
fn white_rule_is_an_option() {
    let m = sheet(image::RgbImage::from_pixel(4, 4, image::Rgb([255, 255, 255])));
    assert!(loss::sample_texture(&m, 100, &mut rng(7)).unwrap().mask.iter().all(|&k| k));
    let o = TextureSampling { mask_white: true, ..Default::default() };
    assert!(loss::sample_texture_with(&m, 100, &mut rng(7), &o).unwrap().mask.iter().all(|&k| !k));
}

fn message<T: std::fmt::Debug>(r: find::Result<T>) -> String {
    r.expect_err("bad input must fail").to_string()
}

#[test]
fn bad_input_is_a_clear_error() {
    let dev = Device::Cpu;
    let p3 = Tensor::zeros((5, 3), DType::F32, &dev).unwrap();
    let p2 = Tensor::zeros((5, 2), DType::F32, &dev).unwrap();
    let p3d = Tensor::zeros((5, 3), DType::F64, &dev).unwrap();
    let empty = Tensor::zeros((0, 3), DType::F32, &dev).unwrap();
    let ints = Tensor::zeros((5, 3), DType::U32, &dev).unwrap();
    let e = message(loss::chamfer(&p2, &p3, ChamferDistance::Squared));
    assert!(e.contains("[5, 2]") && e.contains("[n, 3]"), "{e}");
    assert!(message(loss::chamfer(&p3, &p3d, ChamferDistance::Squared)).contains("same dtype"));
    assert!(message(loss::chamfer(&p3, &empty, ChamferDistance::Squared)).contains("empty"));
    assert!(message(loss::chamfer(&ints, &ints, ChamferDistance::Squared)).contains("F32 or F64"));

    let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
    assert!(message(find::mesh::draw_surface_samples(&tri, &[], None, 10, &mut rng(0))).contains("no faces"));
    let e = message(find::mesh::draw_surface_samples(&tri, &[[0, 1, 3]], None, 10, &mut rng(0)));
    assert!(e.contains("face 0") && e.contains("out of range"), "{e}");
    assert!(message(find::mesh::draw_surface_samples(&tri, &[[0, 1, 2]], Some(&[true]), 10, &mut rng(0)))
        .contains("zero area"));
    assert!(message(find::mesh::draw_surface_samples(&tri, &[[0, 1, 2]], Some(&[]), 10, &mut rng(0)))
        .contains("one flag per face"));
    let s = find::mesh::draw_surface_samples(&tri, &[[0, 1, 2]], None, 10, &mut rng(0)).unwrap();
    assert!(message(loss::sample_points(&p3, &[], &s)).contains("no faces"));
    let bad = find::mesh::SurfaceSamples { face: vec![4], bary: vec![[1.0, 0.0, 0.0]] };
    assert!(message(loss::sample_points(&p3, &[[0, 1, 2]], &bad)).contains("face 4"));

    assert!(message(Smoothness::new(&[], 3)).contains("no faces"));
    let sm = Smoothness::new(&[[0, 1, 2]], 3).unwrap();
    assert!(message(sm.laplacian(&p3)).contains("built for 3 vertices"));
    assert!(message(sm.edge_length(&p2)).contains("[n, 3]"));

    let mask = Tensor::ones(5, DType::F32, &dev).unwrap();
    assert!(message(loss::texture(&p3, &p3d.narrow(0, 0, 4).unwrap(), &mask)).contains("one target colour"));
    assert!(message(loss::texture(&p3, &p3, &mask.narrow(0, 0, 3).unwrap())).contains("mask"));

    // A texture without UVs.
    let mut m = sheet(image::RgbImage::new(2, 2));
    m.uvs = None;
    let e = message(loss::sample_texture(&m, 10, &mut rng(0)));
    assert!(e.contains("no texture coordinates") && e.contains("fix:"), "{e}");
    assert!(message(loss::sample_texture(&Mesh::default(), 10, &mut rng(0))).contains("no faces"));

    let codes = Tensor::zeros((3, 4), DType::F32, &dev).unwrap();
    let labels = vec![vec![1.0f32; 8]; 3];
    let o = loss::ContrastiveOptions::default();
    assert!(message(loss::contrastive(&codes, &labels[..2], &[(0, 1)], 0.5, &o))
        .contains("2 label vectors for 3"));
    assert!(message(loss::contrastive(&codes, &labels, &[], 0.5, &o)).contains("at least two scans"));
    assert!(message(loss::contrastive(&codes, &labels, &[(0, 3)], 0.5, &o)).contains("out of range"));
    assert!(loss::contrastive_pairs(1, 10, &mut rng(0)).is_empty());
}
