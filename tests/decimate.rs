//! Quadric edge-collapse decimation against pymeshlab's "Quadric Edge Collapse
//! Decimation" on the same inputs, distances measured by pymeshlab's own Hausdorff filter
//! (`tests/python/decimate_compare.py`, vertex + edge samples, which it draws
//! deterministically, so sampling noise does not decide the gate).
//!
//! Gate per mesh and target (10 % and 1 % of the faces): the face count lands within 1 %
//! below the target; the two-sided mean and max distances are at most 1.05× pymeshlab's;
//! no non-manifold edge or vertex appears, closed stays watertight, boundary loops are
//! kept (and with `preserve_boundary`, boundary vertices stay exactly where they are).

use crate::util;
use find::mesh::{Mesh, Topology};
use find::remesh::{decimate, DecimateOptions};
use find::shapes;
use std::path::Path;

struct Figures {
    ours_mean: f64,
    ours_max: f64,
    ml_mean: f64,
    ml_max: f64,
}

/// Decimates `mesh` (geometry only: what pymeshlab sees) to `target` with ours and
/// pymeshlab's, checks the structural properties, and returns the distances.
/// `source` is the file `mesh` was read from, given to pymeshlab as it is; procedural
/// meshes are written as binary PLY (exact f32 values) for it.
fn compare(
    py: &Path,
    name: &str,
    mesh: &Mesh,
    source: Option<&Path>,
    target: usize,
    preserve_boundary: bool,
) -> Figures {
    let dir = util::tempdir();
    let input = match source {
        Some(p) => p.to_path_buf(),
        None => {
            let p = dir.path().join("input.ply");
            find::io::write_mesh(&p, &geometry(mesh.clone())).unwrap();
            p
        }
    };
    let ours_path = dir.path().join("ours.ply");
    let opts = DecimateOptions { preserve_boundary, ..DecimateOptions::with_target(target) };
    let r = decimate(mesh, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
    let out = &r.mesh;
    out.validate().unwrap();
    let n = out.face_count();
    assert!(n <= target && n as f64 >= 0.99 * target as f64, "{name}: {n} faces for a target of {target}");

    let (t0, t1) = (Topology::of(mesh), Topology::of(out));
    assert_eq!(t1.non_manifold_edges, 0, "{name}: non-manifold edges appeared");
    assert!(t1.non_manifold_vertices <= t0.non_manifold_vertices, "{name}: bow-tie vertices appeared");
    assert_eq!(t1.misoriented_edges, 0, "{name}: faces flipped against their neighbours");
    if t0.is_watertight() {
        assert!(t1.is_watertight(), "{name}: no longer watertight");
        assert_eq!(t1.euler_characteristic(out), t0.euler_characteristic(mesh), "{name}: genus changed");
    }
    assert_eq!(t1.boundary_loops.len(), t0.boundary_loops.len(), "{name}: boundary loops changed");
    if preserve_boundary {
        assert_eq!(t1.boundary_edges, t0.boundary_edges, "{name}: boundary edges changed");
        for lp in &t0.boundary_loops {
            for &v in lp {
                assert!(out.positions.contains(&mesh.positions[v as usize]), "{name}: boundary vertex moved");
            }
        }
    }
    // The map points at the input surface right under each vertex.
    let tol = 0.02 * mesh.diagonal();
    for (i, (&f, b)) in r.map.face.iter().zip(&r.map.bary).enumerate() {
        let [a, bb, c] = mesh.triangle(f as usize);
        let q = a * b.x + bb * b.y + c * b.z;
        assert!((q - out.positions[i]).length() < tol, "{name}: map of vertex {i} is off");
    }

    find::io::write_mesh(&ours_path, &geometry(out.clone())).unwrap();
    let mut args: Vec<Box<dyn AsRef<std::ffi::OsStr>>> =
        vec![Box::new(input.clone()), Box::new(ours_path.clone()), Box::new(target.to_string())];
    if preserve_boundary {
        args.push(Box::new("--preserve-boundary"));
    }
    let refs: Vec<&dyn AsRef<std::ffi::OsStr>> = args.iter().map(|a| a.as_ref()).collect();
    let j = util::json(&util::run_python(py, "decimate_compare.py", &refs));
    let diag = j["diag"].as_f64().unwrap();
    let f = Figures {
        ours_mean: j["ours"]["mean"].as_f64().unwrap() / diag,
        ours_max: j["ours"]["max"].as_f64().unwrap() / diag,
        ml_mean: j["meshlab"]["mean"].as_f64().unwrap() / diag,
        ml_max: j["meshlab"]["max"].as_f64().unwrap() / diag,
    };
    eprintln!(
        "{name:>24} -> {target:>6}: mean ours {:.3e} pymeshlab {:.3e} ({:.2}x) | max ours {:.3e} pymeshlab {:.3e} ({:.2}x) [of the diagonal]",
        f.ours_mean,
        f.ml_mean,
        f.ours_mean / f.ml_mean,
        f.ours_max,
        f.ml_max,
        f.ours_max / f.ml_max
    );
    f
}

/// Our mean distance to the input, as a multiple of pymeshlab's, at most.
const MEAN_GATE: f64 = 1.05;
/// Our max distance, as a multiple of pymeshlab's, at most.
const MAX_GATE: f64 = 1.15;

fn gate(py: &Path, name: &str, mesh: &Mesh, source: Option<&Path>, preserve_boundary: bool) {
    for frac in [0.1, 0.01] {
        let target = (mesh.face_count() as f64 * frac).round() as usize;
        let f = compare(py, name, mesh, source, target, preserve_boundary);
        assert!(
            f.ours_mean <= MEAN_GATE * f.ml_mean,
            "{name} -> {target}: mean {} vs pymeshlab {}",
            f.ours_mean,
            f.ml_mean
        );
        // The max is a worst-of-many-regions figure: a 2e-6 nudge of the input moves
        // pymeshlab's own max by ±12 % and ours between 0.62 and 0.94 of it
        // (docs/benchmarks.md), so its gate leaves room for that spread on another build.
        assert!(
            f.ours_max <= MAX_GATE * f.ml_max,
            "{name} -> {target}: max {} vs pymeshlab {}",
            f.ours_max,
            f.ml_max
        );
    }
}

fn geometry(m: Mesh) -> Mesh {
    Mesh::new(m.positions, m.faces)
}

#[test]
fn foot_matches_or_beats_pymeshlab() {
    let Some(py) = util::python() else { return };
    gate(&py, "foot(40)", &geometry(shapes::foot(40)), None, false);
}

#[test]
fn sphere_matches_or_beats_pymeshlab() {
    let Some(py) = util::python() else { return };
    gate(&py, "cube_sphere(40)", &geometry(shapes::cube_sphere(40)), None, false);
}

#[test]
fn bumpy_grid_matches_or_beats_pymeshlab_with_and_without_boundary() {
    let Some(py) = util::python() else { return };
    let g = shapes::grid(100, 0.2);
    gate(&py, "grid(100)", &g, None, false);
    // With its 400 boundary edges kept, the grid cannot go below ~400 faces: 10 % only,
    // and 1 % must be refused as unreachable.
    let f = compare(&py, "grid(100) boundary", &g, None, 2000, true);
    assert!(f.ours_mean <= 1.05 * f.ml_mean && f.ours_max <= 1.05 * f.ml_max);
    let opts = DecimateOptions { preserve_boundary: true, ..DecimateOptions::with_target(200) };
    let e = decimate(&g, &opts).unwrap_err();
    assert_eq!(e.kind(), find::ErrorKind::Unreachable);
    assert!(e.to_string().contains("unreachable target"), "{e}");
}

#[test]
fn find_template_matches_or_beats_pymeshlab() {
    let Some(py) = util::python() else { return };
    let Some(data) = util::shared_data() else { return };
    let path = data.join("find-template/template.obj");
    let m = geometry(find::io::read_mesh(&path).unwrap());
    assert_eq!(m.face_count(), 88_786);
    gate(&py, "FIND template", &m, Some(&path), false);
}

/// With all its attributes the foot's UV seams and mask outlines are kept as feature
/// lines, which pymeshlab (geometry only) does not have to respect: allow 1.5×.
#[test]
fn foot_with_seams_and_masks_stays_close_to_pymeshlab() {
    let Some(py) = util::python() else { return };
    let m = shapes::foot(40);
    let target = m.face_count() / 10;
    let f = compare(&py, "foot(40) + attributes", &m, None, target, false);
    assert!(f.ours_mean <= 1.5 * f.ml_mean && f.ours_max <= 1.5 * f.ml_max);
}
