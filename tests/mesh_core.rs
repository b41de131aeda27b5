//! The mesh core (measures, topology, sampling) against trimesh on the same files.

use crate::util::{json, python, run_python, shared_data, tempdir};
use find::mesh::{Mesh, Topology};
use find::shapes;
use glam::DVec3;

/// Compares our area, volume, topology and normals with trimesh's on one file.
fn compare_with_trimesh(mesh: &Mesh, path: &std::path::Path) {
    let Some(py) = python() else { return };
    let r = json(&run_python(&py, "mesh_measures.py", &[&path]));
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-30);
    assert_eq!(r["vertices"].as_u64().unwrap() as usize, mesh.vertex_count());
    assert_eq!(r["faces"].as_u64().unwrap() as usize, mesh.face_count());
    assert!(rel(mesh.area(), r["area"].as_f64().unwrap()) < 1e-5, "area {} vs {}", mesh.area(), r["area"]);
    let t = Topology::of(mesh);
    // Volume is defined (and origin-independent) only for closed meshes.
    if t.is_closed() {
        let v = r["volume"].as_f64().unwrap();
        assert!(rel(mesh.volume(), v) < 1e-5, "volume {} vs {v}", mesh.volume());
    }
    assert_eq!(t.is_watertight(), r["watertight"].as_bool().unwrap());
    assert_eq!(t.euler_characteristic(mesh), r["euler"].as_i64().unwrap());
    assert_eq!(t.component_count as u64, r["components"].as_u64().unwrap());
    assert_eq!(t.edge_count as u64, r["edges"].as_u64().unwrap());
    assert_eq!(t.boundary_edges as u64, r["boundary_edges"].as_u64().unwrap());
    // Vertex normals: trimesh weights face normals by angle, we by area; on smooth meshes
    // they agree closely on average.
    let theirs: Vec<f64> = r["normals"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let ours = mesh.compute_vertex_normals();
    let mean_cos: f64 = ours
        .iter()
        .zip(theirs.chunks(3))
        .map(|(a, b)| a.as_dvec3().dot(DVec3::new(b[0], b[1], b[2])))
        .sum::<f64>()
        / ours.len() as f64;
    assert!(mean_cos > 0.995, "mean cosine between vertex normals {mean_cos}");
}

#[test]
fn procedural_meshes_measure_like_trimesh() {
    let dir = tempdir();
    for (name, mesh) in [
        ("foot", shapes::foot(30)),
        ("grid", shapes::grid(20, 0.2)),
        ("torus", shapes::torus(1.0, 0.3, 40, 20)),
    ] {
        // trimesh splits vertices at UV seams; compare the geometry alone.
        let mut mesh = mesh;
        mesh.uvs = None;
        let path = dir.path().join(format!("{name}.ply"));
        find::io::write_mesh(&path, &mesh).unwrap();
        let back = find::io::read_mesh(&path).unwrap();
        compare_with_trimesh(&back, &path);
    }
}

#[test]
fn find_template_measures_like_trimesh() {
    let Some(data) = shared_data() else { return };
    let path = data.join("find-template/template.obj");
    let mesh = find::io::read_mesh(&path).unwrap();
    assert_eq!((mesh.vertex_count(), mesh.face_count()), (44_395, 88_786));
    let t = Topology::of(&mesh);
    assert!(t.is_watertight(), "{t:?}");
    assert_eq!(t.euler_characteristic(&mesh), 2);
    compare_with_trimesh(&mesh, &path);
}

#[test]
fn surface_samples_are_area_weighted() {
    // The mean of uniform surface samples converges to the area-weighted centroid of the
    // faces; with 200K samples on a foot the standard error is ~0.1 mm.
    let m = shapes::foot(20);
    let mut c = DVec3::ZERO;
    let mut total = 0.0;
    for f in 0..m.face_count() {
        let [a, b, cc] = m.triangle(f);
        let area = m.face_area(f) as f64;
        c += (a + b + cc).as_dvec3() / 3.0 * area;
        total += area;
    }
    c /= total;
    let s = m.sample_surface(200_000, 3);
    let points = s.positions(&m.positions, &m.faces);
    let mean = points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / s.len() as f64;
    assert!((mean - c).length() < 5e-4, "sample mean {mean} vs centroid {c}");
    // Each sample lies inside its face.
    for (k, &f) in s.face.iter().enumerate().take(1000) {
        let [a, b, cc] = m.triangle(f as usize);
        let w = s.bary[k];
        assert!(w.iter().all(|&x| (0.0..=1.0).contains(&x)));
        let q = a * w[0] + b * w[1] + cc * w[2];
        assert!((q - points[k]).length() < 1e-6);
    }
}
