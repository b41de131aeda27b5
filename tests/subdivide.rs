//! Loop and midpoint subdivision against pymeshlab (same counts, same faces after
//! matching vertices by nearest neighbour, same positions to 1e-6 m), and the properties
//! every subdivision must keep: topology, attributes, keypoints, UV seams, the vertex map.

use super::util;
use find::mesh::{EdgeMap, Mesh, Topology, CAP_ATTRIBUTE};
use find::remesh::{subdivide, SubdivideOptions, SubdivisionScheme};
use find::ErrorKind;
use glam::Vec3;
use std::path::Path;

fn opts(scheme: SubdivisionScheme, iterations: usize) -> SubdivideOptions {
    SubdivideOptions { scheme, iterations, min_faces: 0 }
}

/// Subdivides `mesh` here and with pymeshlab; asserts equal counts, identical faces after
/// the nearest-neighbour vertex matching, and positions within `tol` metres.
fn compare(py: &Path, mesh: &Mesh, scheme: SubdivisionScheme, iterations: usize, tol: f64) {
    let dir = util::tempdir();
    let ours = subdivide(mesh, &opts(scheme, iterations)).unwrap().mesh;
    util::write_mesh_npy(dir.path(), "in", mesh);
    util::write_mesh_npy(dir.path(), "out", &ours);
    let name = if scheme == SubdivisionScheme::Loop { "loop" } else { "midpoint" };
    let it = iterations.to_string();
    let r =
        util::json(&util::run_python(py, "subdivide_compare.py", &[&"subdivide", &dir.path(), &name, &it]));
    eprintln!("{name} x{iterations} on {} faces: {r}", mesh.face_count());
    let n = |k: &str| r[k].as_u64().unwrap_or_else(|| panic!("{k} in {r}")) as usize;
    assert_eq!(n("ours_faces"), mesh.face_count() * 4usize.pow(iterations as u32));
    if n("zero_length_edges") == 0 {
        assert_eq!(n("pm_vertices"), n("ours_vertices"), "{r}");
        assert_eq!(n("pm_faces"), n("ours_faces"), "{r}");
        assert_eq!(r["bijective"], true, "nearest-neighbour matching is one-to-one: {r}");
        assert_eq!(r["faces_equal"], true, "same triangles, same orientation: {r}");
        assert_eq!(r["old_vertices_in_place"], true, "{r}");
        let d = r["max_position_diff"].as_f64().unwrap();
        assert!(d <= tol, "max position difference {d} > {tol}");
    } else {
        // pymeshlab keeps zero-length edges whole (its split test is `length > threshold`);
        // we split every edge. One iteration: it has one vertex fewer per such edge and
        // one face fewer per face on one; each of its vertices is one of ours.
        assert_eq!(iterations, 1, "only single iterations are compared on degenerate input");
        assert_eq!(n("pm_vertices") + n("zero_length_edges"), n("ours_vertices"), "{r}");
        assert_eq!(n("pm_faces") + n("zero_length_edge_faces"), n("ours_faces"), "{r}");
        let d = r["pm_to_ours_max_diff"].as_f64().unwrap();
        assert!(d <= tol, "max position difference {d} > {tol}");
    }
}

#[test]
fn loop_and_midpoint_match_pymeshlab_on_procedural_meshes() {
    let Some(py) = util::python() else { return };
    let meshes = [
        ("cube_sphere", find::shapes::cube_sphere(5)),
        ("foot", find::shapes::foot(8)),
        ("grid", find::shapes::grid(6, 0.2)),
        ("torus", find::shapes::torus(1.0, 0.3, 12, 8)),
    ];
    for (name, m) in &meshes {
        eprintln!("{name}");
        for scheme in [SubdivisionScheme::Loop, SubdivisionScheme::Midpoint] {
            for it in [1, 2] {
                // Metre-scale meshes (foot) and unit-scale ones: 1e-6 absolute is ≥ 20 f32 ulps.
                compare(&py, m, scheme, it, 1e-6);
            }
        }
    }
}

#[test]
fn loop_matches_pymeshlab_on_a_bow_tie_vertex() {
    // Two open fans sharing vertex 0: both tools use the fan of face 0 for its even rule.
    let Some(py) = util::python() else { return };
    let m = Mesh::new(
        vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::Y,
            Vec3::new(-1.0, 0.0, 0.2),
            Vec3::new(0.0, -1.0, 0.3),
            Vec3::new(1.0, 1.0, 0.5),
            Vec3::new(-1.0, -1.0, 0.1),
        ],
        vec![[0, 1, 2], [1, 5, 2], [0, 3, 4], [3, 6, 4]],
    );
    compare(&py, &m, SubdivisionScheme::Loop, 1, 1e-6);
    let r = subdivide(&m, &opts(SubdivisionScheme::Loop, 1)).unwrap().mesh;
    assert!((r.positions[0] - Vec3::new(0.125, 0.125, 0.0)).length() < 1e-6);
}

#[test]
fn loop_and_midpoint_match_pymeshlab_on_the_find_template() {
    let (Some(data), Some(py)) = (util::shared_data(), util::python()) else { return };
    let m = find::io::read_mesh(&data.join("find-template/template.obj")).unwrap();
    assert_eq!((m.vertex_count(), m.face_count()), (44_395, 88_786));
    compare(&py, &m, SubdivisionScheme::Loop, 1, 1e-6);
    compare(&py, &m, SubdivisionScheme::Midpoint, 1, 1e-6);
    let t = Topology::of(&subdivide(&m, &opts(SubdivisionScheme::Loop, 1)).unwrap().mesh);
    assert!(t.is_watertight(), "{t:?}");
}

#[test]
fn topology_is_kept_and_counts_follow_v_plus_e() {
    for m in [find::shapes::foot(6), find::shapes::grid(5, 0.1), find::shapes::torus(1.0, 0.4, 10, 6)] {
        let t0 = Topology::of(&m);
        let e0 = EdgeMap::new(&m).len();
        for scheme in [SubdivisionScheme::Loop, SubdivisionScheme::Midpoint] {
            let r = subdivide(&m, &opts(scheme, 1)).unwrap();
            let t1 = Topology::of(&r.mesh);
            assert_eq!(r.mesh.vertex_count(), m.vertex_count() + e0);
            assert_eq!(r.mesh.face_count(), 4 * m.face_count());
            assert_eq!(t1.non_manifold_edges, 0);
            assert_eq!(t1.non_manifold_vertices, 0);
            assert_eq!(t1.misoriented_edges, 0);
            assert_eq!(t1.boundary_edges, 2 * t0.boundary_edges, "each boundary edge splits in two");
            assert_eq!(t1.boundary_loops.len(), t0.boundary_loops.len());
            assert_eq!(t1.euler_characteristic(&r.mesh), t0.euler_characteristic(&m));
            assert_eq!(t1.is_watertight(), t0.is_watertight());
            assert_eq!(r.map.len(), r.mesh.vertex_count());
            r.mesh.validate().unwrap();
        }
    }
}

#[test]
fn attributes_keypoints_and_uv_seams_are_carried() {
    let m = find::shapes::foot(6);
    let cap = m.face_mask(CAP_ATTRIBUTE).unwrap();
    let colors = m.colors.clone().unwrap();
    for scheme in [SubdivisionScheme::Loop, SubdivisionScheme::Midpoint] {
        let r = subdivide(&m, &opts(scheme, 2)).unwrap();
        let s = &r.mesh;
        // Children inherit the parent's mask: face f's 16 grandchildren are 16f..16f+16.
        let cap2 = s.face_mask(CAP_ATTRIBUTE).unwrap();
        for (f, &c) in cap2.iter().enumerate() {
            assert_eq!(c, cap[f / 16]);
        }
        assert_eq!(s.keypoints, m.keypoints, "old vertices keep their indices");
        // Old vertices keep their colours, new ones are blends within the input's range.
        let c2 = s.colors.as_ref().unwrap();
        assert_eq!(&c2[..colors.len()], &colors[..]);
        // UVs: one UV triple per face, the old table kept as a prefix, and as many charts
        // (UV-connected pieces) as before: seams stay seams.
        let (uv0, uv2) = (m.uvs.as_ref().unwrap(), s.uvs.as_ref().unwrap());
        assert_eq!(uv2.faces.len(), s.face_count());
        assert_eq!(&uv2.coords[..uv0.coords.len()], &uv0.coords[..]);
        let uv_mesh = |uv: &find::mesh::Uvs| {
            Mesh::new(uv.coords.iter().map(|c| c.extend(0.0)).collect(), uv.faces.clone())
        };
        assert_eq!(Topology::of(&uv_mesh(uv2)).component_count, Topology::of(&uv_mesh(uv0)).component_count);
        assert_eq!(Topology::of(&uv_mesh(uv0)).component_count, 6, "the cube-sphere has six charts");
        // The UV of every corner is the parent face's UV at the corner's barycentrics there
        // (a midpoint corner's position is that point of the parent triangle).
        if scheme == SubdivisionScheme::Midpoint {
            for (f, t) in s.faces.iter().enumerate() {
                for k in 0..3 {
                    let pf = f / 16;
                    let w = barycentric(m.triangle(pf), s.positions[t[k] as usize]);
                    let u = uv0.faces[pf];
                    let want = uv0.coords[u[0] as usize] * w.x
                        + uv0.coords[u[1] as usize] * w.y
                        + uv0.coords[u[2] as usize] * w.z;
                    assert!((uv2.coords[uv2.faces[f][k] as usize] - want).length() < 1e-6);
                }
            }
        }
    }
}

/// Barycentric coordinates of `p` (in the triangle's plane) with respect to `t`.
fn barycentric(t: [Vec3; 3], p: Vec3) -> Vec3 {
    let n = (t[1] - t[0]).cross(t[2] - t[0]);
    let area = |a: Vec3, b: Vec3, c: Vec3| (b - a).cross(c - a).dot(n);
    let total = area(t[0], t[1], t[2]);
    Vec3::new(area(p, t[1], t[2]), area(t[0], p, t[2]), area(t[0], t[1], p)) / total
}

#[test]
fn midpoint_map_is_exact_and_loop_map_names_the_source_point() {
    let m = find::shapes::foot(5);
    let r = subdivide(&m, &opts(SubdivisionScheme::Midpoint, 3)).unwrap();
    for v in 0..r.mesh.vertex_count() {
        assert!((r.map.point(&m, v) - r.mesh.positions[v]).length() < 1e-6, "vertex {v}");
        let w = r.map.bary[v];
        assert!((w.x + w.y + w.z - 1.0).abs() < 1e-6 && w.min_element() >= 0.0);
    }
    let l = subdivide(&m, &opts(SubdivisionScheme::Loop, 1)).unwrap();
    let em = EdgeMap::new(&m);
    for v in 0..m.vertex_count() {
        assert!((l.map.point(&m, v) - m.positions[v]).length() < 1e-7);
    }
    for (e, &[a, b]) in em.edges.iter().enumerate() {
        let mid = (m.positions[a as usize] + m.positions[b as usize]) * 0.5;
        assert!((l.map.point(&m, m.vertex_count() + e) - mid).length() < 1e-7);
    }
}

#[test]
fn loop_smooths_towards_the_sphere_and_min_faces_picks_the_iterations() {
    // A coarse cube-sphere has its vertices on the unit sphere; Loop, an approximating
    // scheme, pulls them inwards: the result is inside the control mesh and round.
    let m = find::shapes::cube_sphere(3);
    let r = subdivide(&m, &SubdivideOptions { min_faces: 1000, ..SubdivideOptions::DEFAULT }).unwrap();
    assert_eq!(r.mesh.face_count(), 108 * 16, "108 → 432 → 1728 ≥ 1000");
    let v = r.mesh.volume();
    let sphere = 4.0 / 3.0 * std::f64::consts::PI;
    assert!(v < m.volume() && v > 0.75 * sphere, "volume {v}, control mesh {}", m.volume());
    let radii: Vec<f32> = r.mesh.positions.iter().map(|p| p.length()).collect();
    let (lo, hi) = radii.iter().fold((f32::MAX, 0f32), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(hi - lo < 0.05, "Loop output is round: radii in [{lo}, {hi}]");
}

#[test]
fn bad_input_gives_clear_errors() {
    let empty = Mesh::new(vec![Vec3::ZERO], vec![]);
    let e = subdivide(&empty, &SubdivideOptions::DEFAULT).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidData);
    assert!(e.to_string().contains("no faces"), "{e}");
    let bad = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 7]]);
    let e = subdivide(&bad, &SubdivideOptions::DEFAULT).unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
    let m = find::shapes::cube_sphere(2);
    let e =
        subdivide(&m, &SubdivideOptions { min_faces: 60_000_000, ..SubdivideOptions::DEFAULT }).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unreachable, "{e}");
    let e = subdivide(&m, &opts(SubdivisionScheme::Midpoint, 11)).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidArgument, "{e}");
    // A fin: three faces on one edge. Loop refuses it (as MeshLab), midpoint splits it.
    let mut fin = find::shapes::grid(1, 0.0);
    fin.positions.push(Vec3::Z);
    fin.faces.push([0, 3, 4]);
    let e = subdivide(&fin, &opts(SubdivisionScheme::Loop, 1)).unwrap_err();
    assert!(e.to_string().contains("manifold"), "{e}");
    let r = subdivide(&fin, &opts(SubdivisionScheme::Midpoint, 1)).unwrap();
    assert_eq!(r.mesh.face_count(), 12);
    assert_eq!(Topology::of(&r.mesh).non_manifold_edges, 2, "the fin edge's halves, no new ones");
}
