use super::*;
use crate::mesh::{Attribute, AttributeValues, Mesh};
use crate::shapes;
use glam::Vec3;

/// A unit cube-sphere scaled to radius `r` (m) and moved by `shift`.
fn sphere(r: f32, n: usize, shift: Vec3) -> Mesh {
    let mut m = shapes::cube_sphere(n);
    m.positions.iter_mut().for_each(|p| *p = *p * r + shift);
    m
}

fn quick() -> EvalOptions {
    EvalOptions { samples: 4000, views: 6, ..EvalOptions::default() }
}

#[test]
fn concentric_spheres_are_their_radius_difference_apart() {
    // Radii 50 and 60 mm: every point of one surface is 10 mm from the other, up to the
    // chord error of the 48-segment cube-sphere (< 0.1 % of the radius, 0.06 mm).
    let (a, b) = (sphere(0.05, 48, Vec3::ZERO), sphere(0.06, 48, Vec3::ZERO));
    let m = evaluate(&Subject::new(&a).unwrap(), &Subject::new(&b).unwrap(), &quick()).unwrap();
    for d in [m.pred_to_truth_mm, m.truth_to_pred_mm] {
        assert!((d.mean - 10.0).abs() < 0.1 && (d.max - 10.0).abs() < 0.15 && d.p95 <= d.max, "{d:?}");
    }
    assert!((m.chamfer_mm - 10.0).abs() < 0.1, "{m:?}");
    // Nearest samples are at least the surface distance away and at most a sample spacing more
    // (4,000 samples on the 60 mm sphere: about 3.4 mm apart, so √(10² + 1.7²) per direction).
    assert!(m.chamfer_sq_mm2 > 2.0 * 9.9f64.powi(2) && m.chamfer_sq_mm2 < 2.0 * 10.3f64.powi(2), "{m:?}");
    assert!((m.chamfer_rms_mm - m.chamfer_sq_mm2.sqrt()).abs() < 1e-12);
    // The IoU of two concentric discs: the smaller's share of the larger. A sphere of radius r
    // at distance d projects to a disc of radius f·tan(asin(r/d)).
    let o = EvalOptions { samples: 100, views: 3, view_size: 256, ..EvalOptions::default() };
    let m = evaluate(&Subject::new(&a).unwrap(), &Subject::new(&b).unwrap(), &o).unwrap();
    let disc = |r: f64| (r / 0.3f64).asin().tan();
    let want = (disc(0.05) / disc(0.06)).powi(2);
    let hard = m.iou_hard.unwrap();
    assert!((hard - want).abs() < 0.01, "hard IoU {hard}, discs {want}");
    let soft = m.iou_soft.unwrap();
    assert!((soft - want).abs() < 0.02 && soft <= 1.0, "soft IoU {soft}, discs {want}");
}

#[test]
fn a_mesh_against_itself_and_known_keypoint_offsets() {
    let mut a = shapes::foot(12);
    a.keypoints = [("big toe".to_string(), 5u32), ("heel".to_string(), 40)].into();
    let m = evaluate(&Subject::new(&a).unwrap(), &Subject::new(&a).unwrap(), &quick()).unwrap();
    assert!(m.chamfer_mm < 1e-4 && m.pred_to_truth_mm.max < 1e-3, "{m:?}");
    // FIND's soft IoU of a silhouette with itself is Σs²/Σs: below 1 by the soft edge pixels.
    assert_eq!(m.iou_hard, Some(1.0));
    assert!(m.iou_soft.unwrap() > 0.95 && m.iou_soft.unwrap() < 1.0, "{m:?}");
    assert_eq!(m.keypoint_mm, Some(0.0));
    // The same foot moved 3 mm along x and 4 mm along z: every keypoint is 5 mm off.
    let mut b = a.clone();
    b.positions.iter_mut().for_each(|p| *p += Vec3::new(0.003, 0.0, 0.004));
    let m = evaluate(&Subject::new(&b).unwrap(), &Subject::new(&a).unwrap(), &quick()).unwrap();
    assert!((m.keypoint_mm.unwrap() - 5.0).abs() < 1e-3, "{m:?}");
    assert_eq!(m.keypoints_mm.len(), 2);
    assert!(m.chamfer_mm > 0.5 && m.chamfer_mm < 5.0 && m.iou_hard.unwrap() < 1.0, "{m:?}");
    // A chosen list; a name the truth lacks is an error naming it.
    let o = EvalOptions { keypoint_names: Some(vec!["heel".into()]), ..quick() };
    let m = evaluate(&Subject::new(&b).unwrap(), &Subject::new(&a).unwrap(), &o).unwrap();
    assert_eq!(m.keypoints_mm.keys().collect::<Vec<_>>(), ["heel"]);
    let o = EvalOptions { keypoint_names: Some(vec!["arch1".into()]), ..quick() };
    let e = evaluate(&Subject::new(&b).unwrap(), &Subject::new(&a).unwrap(), &o).unwrap_err().to_string();
    assert!(e.contains("no keypoint 'arch1'") && e.contains("big toe, heel"), "{e}");
    // No keypoints on one side: none compared, no error.
    let plain = Mesh::new(a.positions.clone(), a.faces.clone());
    let m = evaluate(&Subject::new(&plain).unwrap(), &Subject::new(&a).unwrap(), &quick()).unwrap();
    assert_eq!(m.keypoint_mm, None);
}

#[test]
fn the_z_cutoff_keeps_the_lower_samples() {
    // Two spheres, the second with its upper part pushed out by 10 mm: below the cut-off at
    // the vertex mean (h = 0) the surfaces agree, so the cut-off chamfer is the sampling's
    // own (nearest samples ~2.8 mm apart), as for the sphere against itself.
    let a = sphere(0.05, 32, Vec3::ZERO);
    let mut b = a.clone();
    b.positions.iter_mut().filter(|p| p.z > 0.01).for_each(|p| *p *= 1.2);
    let o = EvalOptions { z_cutoff: Some(0.0), views: 0, ..quick() };
    let m = evaluate(&Subject::new(&b).unwrap(), &Subject::new(&a).unwrap(), &o).unwrap();
    let own = evaluate(&Subject::new(&a).unwrap(), &Subject::new(&a).unwrap(), &o).unwrap();
    let cut = m.chamfer_sq_mm2_z_cutoff.unwrap();
    assert!(cut < 0.2 * m.chamfer_sq_mm2, "{cut} vs {}", m.chamfer_sq_mm2);
    let own_cut = own.chamfer_sq_mm2_z_cutoff.unwrap();
    assert!(cut < 1.5 * own_cut && own_cut <= own.chamfer_sq_mm2 * 1.2, "{cut} vs {own_cut}");
    assert_eq!((m.iou_soft, m.iou_hard), (None, None));
    let o = EvalOptions { z_cutoff: Some(-1.0), views: 0, ..quick() };
    let e = evaluate(&Subject::new(&b).unwrap(), &Subject::new(&a).unwrap(), &o).unwrap_err().to_string();
    assert!(e.contains("z-cutoff"), "{e}");
}

#[test]
fn squared_chamfer_matches_brute_force() {
    let a = sphere(0.05, 8, Vec3::ZERO).sample_surface_points(300, 1);
    let b = sphere(0.04, 8, Vec3::new(0.01, 0.0, 0.0)).sample_surface_points(200, 2);
    let one = |from: &[Vec3], to: &[Vec3]| {
        from.iter()
            .map(|p| to.iter().map(|q| (*p - *q).as_dvec3().length_squared()).fold(f64::INFINITY, f64::min))
            .sum::<f64>()
            / from.len() as f64
    };
    let want = one(&a, &b) + one(&b, &a);
    assert!((chamfer_squared(&a, &b).unwrap() - want).abs() < 1e-12 * want.max(1.0), "{want}");
}

#[test]
fn meshes_in_other_units_or_frames_are_refused() {
    let a = shapes::foot(8);
    let mut mm = a.clone();
    mm.positions.iter_mut().for_each(|p| *p *= 1000.0);
    let e =
        evaluate(&Subject::new(&mm).unwrap(), &Subject::new(&a).unwrap(), &quick()).unwrap_err().to_string();
    assert!(e.contains("not in the same units") && e.contains("--units"), "{e}");
    let mut far = a.clone();
    far.positions.iter_mut().for_each(|p| p.x += 1.0);
    let e =
        evaluate(&Subject::new(&far).unwrap(), &Subject::new(&a).unwrap(), &quick()).unwrap_err().to_string();
    assert!(e.contains("not in one frame"), "{e}");
    let cloud = Mesh::new(a.positions.clone(), vec![]);
    let e = check_comparable(&cloud, &a).unwrap_err().to_string();
    assert!(e.contains("no faces"), "{e}");
    let mut bad = Subject::new(&a).unwrap();
    bad.masked = Some(vec![false; 3]);
    let e = evaluate(&bad, &Subject::new(&a).unwrap(), &quick()).unwrap_err().to_string();
    assert!(e.contains("face mask has 3 entries"), "{e}");
}

#[test]
fn error_colours_run_dark_to_yellow_and_are_kept_as_values() {
    let (lo, hi) = (error_colour(0.0, 10.0), error_colour(25.0, 10.0));
    assert!(lo.length() < 0.6 && hi.x > 0.9 && hi.y > 0.85 && hi.z < 0.3, "{lo} {hi}");
    assert_eq!(error_colour(f64::NAN, 10.0), hi);
    let a = sphere(0.05, 16, Vec3::ZERO);
    let b = sphere(0.052, 16, Vec3::ZERO);
    let e = errors_mesh(&b, &a, 10.0);
    let Some(Attribute { values: AttributeValues::F32(v), .. }) = e.vertex_attributes.get("error_mm") else {
        panic!("no error_mm attribute")
    };
    assert!(v.iter().all(|&d| (d - 2.0).abs() < 0.05), "{:?}", &v[..4]);
    assert_eq!(e.colors.as_ref().unwrap()[0], error_colour(v[0] as f64, 10.0));
}
