//! Hausdorff distances against pymeshlab's `get_hausdorff_distance` (vertex samples only,
//! so both sides measure the same points).

use super::util;
use find::geometry::{hausdorff, HausdorffOptions};

#[test]
fn hausdorff_matches_pymeshlab_with_vertex_samples() {
    let Some(py) = util::python() else { return };
    // A foot against a coarser, slightly deformed copy: distances of a few millimetres.
    let a = find::shapes::foot(12);
    let mut b = find::shapes::foot(7);
    b.positions.iter_mut().for_each(|p| p.z *= 1.03 + 0.2 * p.x);
    let dir = util::tempdir();
    crate::util::write_mesh_npy(dir.path(), "a", &a);
    crate::util::write_mesh_npy(dir.path(), "b", &b);
    let r = util::json(&util::run_python(&py, "subdivide_compare.py", &[&"hausdorff", &dir.path()]));
    let ours = hausdorff(&a, &b, &HausdorffOptions::DEFAULT);
    eprintln!("pymeshlab {r}\nours {ours:?}");
    for (key, s) in [("a_to_b", ours.a_to_b), ("b_to_a", ours.b_to_a)] {
        let p = &r[key];
        assert_eq!(p["samples"].as_u64().unwrap() as usize, s.samples, "{key}");
        for (name, v) in [("min", s.min), ("max", s.max), ("mean", s.mean), ("rms", s.rms)] {
            let want = p[name].as_f64().unwrap();
            // Relative 1e-5 of the value, or 1e-9 m absolute for a (near-)zero minimum.
            assert!((v - want).abs() <= 1e-5 * want.abs() + 1e-9, "{key} {name}: ours {v}, pymeshlab {want}");
        }
    }
    assert!(ours.max() > 1e-3, "the meshes really differ: {ours:?}");
}
