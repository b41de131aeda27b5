use super::fit::{fit_scan, PcaFitOptions};
use super::*;
use crate::io::npy::NpyArray;
use crate::mesh::Mesh;
use crate::register::nonrigid::NonRigidOptions;
use crate::register::{Convention, Params, RegisterOptions};
use glam::{DVec3, Vec3};
use rand::{Rng, SeedableRng};
use std::path::Path;

/// Two smooth deformation fields no 9-DoF transform can imitate: a bulge over the instep
/// and a lift of the toes (metres per unit coefficient).
fn fields(template: &Mesh) -> [Vec<Vec3>; 2] {
    let (lo, hi) = template.bounds().unwrap();
    let size = hi - lo;
    let at = |p: Vec3, c: Vec3, r: f32| (-((p - c) / size).length_squared() / (r * r)).exp();
    let instep = lo + size * Vec3::new(0.45, 0.5, 1.0);
    let toes = lo + size * Vec3::new(1.0, 0.5, 0.3);
    [
        template.positions.iter().map(|&p| Vec3::Z * 0.004 * at(p, instep, 0.3)).collect(),
        template.positions.iter().map(|&p| Vec3::Z * 0.005 * at(p, toes, 0.25)).collect(),
    ]
}

fn quick_register() -> RegisterOptions {
    RegisterOptions { steps: 150, samples: 2000, init_steps: 20, ..RegisterOptions::WHOLE }
}

/// The template deformed by `a·f0 + b·f1`, then placed by a small random rigid motion.
fn scan(template: &Mesh, f: &[Vec<Vec3>; 2], a: f32, b: f32, rng: &mut rand::rngs::StdRng) -> Mesh {
    let mut m = template.clone();
    for (k, p) in m.positions.iter_mut().enumerate() {
        *p += f[0][k] * a + f[1][k] * b;
    }
    let params = Params {
        translation: DVec3::new(rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02), 0.01),
        rotation: DVec3::new(0.0, 0.0, rng.random_range(-0.3..0.3)),
        scale: DVec3::ONE,
    };
    params.apply_mesh(Convention::RowVector, &m)
}

#[test]
fn a_known_linear_family_is_recovered_and_refitted() {
    let template = crate::shapes::foot(10);
    let f = fields(&template);
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let coefs: Vec<(f32, f32)> =
        (0..8).map(|_| (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))).collect();
    let scans: Vec<(String, Mesh)> = coefs
        .iter()
        .enumerate()
        .map(|(i, &(a, b))| (format!("s{i}"), scan(&template, &f, a, b, &mut rng)))
        .collect();
    let options = BuildOptions {
        register: quick_register(),
        nonrigid: NonRigidOptions { scan_samples: 5000, iterations: 30, ..NonRigidOptions::default() },
        ..BuildOptions::default()
    };
    let built = build(&template, &scans, &options, &|| {}).unwrap();
    let m = &built.model;
    assert_eq!(m.components.len(), 7, "N − 1 components");
    let two: f64 = m.info.explained_variance[..2].iter().sum();
    assert!(two > 0.9, "two fields explain {two} of the variance: {:?}", m.info.explained_variance);
    for d in &m.info.deformation_mean_distance {
        assert!(*d < 5e-4, "a deformed template is {d} m from its scan");
    }
    // The training coefficients are unit-σ: mean 0, variance 1 along each kept direction.
    for b in 0..2 {
        let v: f64 = built.codes.iter().map(|c| (c[b] as f64).powi(2)).sum::<f64>() / 7.0;
        assert!((v - 1.0).abs() < 1e-3, "component {b}: variance {v}");
    }
    // Each training shape is reproduced by its coefficients (in the template frame).
    for ((_, s), (z, reg)) in scans.iter().zip(built.codes.iter().zip(&built.registrations)) {
        let mesh = m.mesh(z, Some(reg)).unwrap();
        let d = crate::geometry::hausdorff(s, &mesh, &crate::geometry::HausdorffOptions::default()).mean();
        // (The stored registration is the rigid step's; the Procrustes alignment of the shapes, a
        // fraction of a millimetre here, is not in it.)
        assert!(d < 6e-4, "a training scan is reproduced {d} m off");
    }
    // A held-out member of the family, placed elsewhere, is fitted to within 0.3 mm.
    let held = scan(&template, &f, 0.7, -0.6, &mut rng);
    let fo = PcaFitOptions {
        register: quick_register(),
        scan_samples: 5000,
        iterations: 5,
        ..PcaFitOptions::default()
    };
    let fit = fit_scan(m, &held, &fo, &|_| {}).unwrap();
    assert!(fit.fitted < 3e-4 && fit.fitted < fit.registered, "{} → {} m", fit.registered, fit.fitted);
    assert_eq!(fit.mesh.colors.as_ref().unwrap()[0], Vec3::splat(GREY));
    // The model folder round-trips.
    let dir = tempfile::tempdir().unwrap();
    built.write(&dir.path().join("pca")).unwrap();
    let back = PcaModel::read(&dir.path().join("pca")).unwrap();
    assert_eq!(back.info, m.info);
    assert_eq!(back.shape(&built.codes[1]).unwrap(), m.shape(&built.codes[1]).unwrap());
    let (z, regs) = PcaModel::training_codes(&dir.path().join("pca"), &back.info).unwrap();
    assert_eq!((z, regs.len()), (built.codes.clone(), 8));
    assert!(is_pca_folder(&dir.path().join("pca")));
}

#[test]
fn bad_models_and_codes_are_refused() {
    let template = crate::shapes::foot(6);
    let e =
        build(&template, &[("one".into(), template.clone())], &BuildOptions::default(), &|| {}).unwrap_err();
    assert!(e.to_string().contains("at least 2"), "{e}");
    let two = [("one".into(), template.clone()), ("two".into(), template.clone())];
    for (options, flag) in [
        (BuildOptions { components: Some(0), ..BuildOptions::default() }, "--components"),
        (
            BuildOptions {
                nonrigid: NonRigidOptions { trim: 0.5, ..NonRigidOptions::default() },
                ..BuildOptions::default()
            },
            "--trim",
        ),
        (
            BuildOptions {
                register: RegisterOptions { samples: 0, ..quick_register() },
                ..BuildOptions::default()
            },
            "--samples",
        ),
    ] {
        let e = build(&template, &two, &options, &|| {}).unwrap_err();
        assert_eq!(e.kind(), crate::ErrorKind::Usage, "{e}");
        assert!(e.to_string().contains(flag), "{flag}: {e}");
    }
    let model = PcaModel {
        template: template.clone(),
        mean: template.positions.clone(),
        components: vec![vec![Vec3::Z * 0.001; template.vertex_count()]],
        stddev: vec![0.001],
        info: PcaInfo {
            kind: "pca".into(),
            version: "0".into(),
            vertices: template.vertex_count(),
            faces: template.face_count(),
            components: 1,
            scans: vec![],
            trained_on: "all".into(),
            explained_variance: vec![1.0],
            deformation_mean_distance: vec![],
        },
    };
    assert!(model.shape(&[1.0, 2.0]).unwrap_err().to_string().contains("1 components"));
    assert!(model.shape(&[f32::NAN]).is_err());
    let other = crate::shapes::foot(7);
    let e = model.check_template(&other, Path::new("t.ply")).unwrap_err().to_string();
    assert!(e.contains("t.ply") && e.contains("its own template"), "{e}");
    // A corrupt folder names the file.
    let dir = tempfile::tempdir().unwrap();
    let built = Built { model, codes: vec![vec![0.0]], registrations: vec![Params::IDENTITY] };
    let p = dir.path().join("m");
    built.write(&p).unwrap();
    crate::io::write_npy(&p.join("components.npy"), &NpyArray::from_f32(vec![0.0; 3], &[1, 1, 3]).unwrap())
        .unwrap();
    let e = PcaModel::read(&p).unwrap_err().to_string();
    assert!(e.contains("components.npy") && e.contains("shape"), "{e}");
}
