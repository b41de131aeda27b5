//! find-train and `find::train` on a small synthetic Foot3D-layout dataset built here:
//! procedural feet with per-foot size changes, per-scan toe bends, UVs and a texture PNG.

use crate::util::{bin, run, run_ok, tempdir};
use find::mesh::Texture;
use find::model::{Encoding, ModelConfig};
use find::train::{Data, Plan, Supervision, TrainConfig, Trainer};
use glam::Vec3;
use std::path::{Path, PathBuf};

/// One scan of the synthetic set.
struct SynthScan {
    foot: &'static str,
    scan: &'static str,
    pose: &'static [&'static str],
    /// Toe bend: z drops by `bend·(x − 0.04)²` in front of x = 0.04 m.
    bend: f32,
    right: bool,
}

/// Per-foot size: (sx, sy, sz) and a texture tint.
fn foot_style(foot: &str) -> (Vec3, [u8; 3]) {
    match foot {
        "0001" => (Vec3::new(1.0, 1.0, 1.0), [200, 150, 120]),
        "0002" => (Vec3::new(1.06, 0.95, 1.04), [150, 110, 90]),
        "0003" => (Vec3::new(0.95, 1.05, 0.97), [220, 180, 160]),
        _ => (Vec3::new(1.02, 1.02, 0.95), [180, 130, 100]),
    }
}

fn scan_mesh(s: &SynthScan, n: usize) -> find::Mesh {
    let (scale, tint) = foot_style(s.foot);
    let mut m = find::shapes::foot(n);
    m.colors = None;
    for p in &mut m.positions {
        *p *= scale;
        let t = (p.x - 0.04).max(0.0);
        p.z -= s.bend * t * t;
    }
    // A texture: the tint, darker along u and striped along v.
    let img = image::RgbImage::from_fn(16, 16, |x, y| {
        let k = 0.7 + 0.3 * x as f32 / 15.0;
        let stripe = if (y / 4) % 2 == 0 { 1.0 } else { 0.85 };
        image::Rgb(tint.map(|c| (c as f32 * k * stripe) as u8))
    });
    m.texture = Some(Texture { path: PathBuf::from("texture.png"), image: img });
    if s.right {
        find::train::dataset::mirror_y(&mut m);
    }
    m
}

fn write_dataset(dir: &Path, scans: &[SynthScan], n: usize) {
    let mut data = Vec::new();
    for s in scans {
        let folder = dir.join(s.foot).join(s.scan);
        std::fs::create_dir_all(&folder).unwrap();
        let stem = format!("{}-{}", s.foot, s.scan);
        find::io::obj::write_obj(&folder.join(format!("{stem}.obj")), &scan_mesh(s, n)).unwrap();
        data.push(serde_json::json!({
            "Foot ID": s.foot, "Scan ID": s.scan,
            "OBJ file": format!("{stem}.obj"), "MTL file": format!("{stem}.mtl"), "PNG file": format!("{stem}.png"),
            "footedness": if s.right { "Right" } else { "Left" },
            "pose": s.pose, "keypoints": null, "extra": 1,
        }));
    }
    let ann = serde_json::json!({"data": data, "keypoint_labels": ["toe", "heel"], "generator": {"by": "tests/train.rs"}});
    std::fs::write(dir.join("annotations.json"), serde_json::to_string_pretty(&ann).unwrap()).unwrap();
}

/// Three feet of two scans (T-pose and a toe flexion), one of them a right foot, and a
/// held-out fourth foot.
fn standard_scans() -> Vec<SynthScan> {
    let s = |foot, scan, pose, bend, right| SynthScan { foot, scan, pose, bend, right };
    vec![
        s("0001", "A", &["T-Pose"], 0.0, false),
        s("0001", "B", &["Toe Flexion"], 2.0, false),
        s("0002", "A", &["T-pose"], 0.0, true),
        s("0002", "B", &["Strong Toe Flexion"], 2.5, true),
        s("0003", "A", &["T-Pose"], 0.0, false),
        s("0003", "B", &["Toe Flexion"], 1.8, false),
        s("0004", "A", &["T-Pose"], 0.0, false),
        s("0004", "B", &["Toe Flexion"], 2.2, false),
    ]
}

struct Fixture {
    _tmp: tempfile::TempDir,
    data: PathBuf,
    template: PathBuf,
}

fn fixture() -> Fixture {
    let tmp = tempdir();
    let data = tmp.path().join("data");
    write_dataset(&data, &standard_scans(), 9);
    let template = tmp.path().join("template.ply");
    let mut t = find::shapes::foot(7);
    t.colors = None;
    t.uvs = None;
    find::io::write_mesh(&template, &t).unwrap();
    Fixture { _tmp: tmp, data, template }
}

fn small_model() -> ModelConfig {
    ModelConfig {
        encoding: Encoding::Positional { frequencies: 4, include_input: true },
        width: 64,
        shape_code: 16,
        pose_code: 16,
        texture_code: 16,
        ..ModelConfig::paper()
    }
}

fn small_config(f: &Fixture) -> TrainConfig {
    let mut c = TrainConfig::new(f.data.clone(), f.template.clone());
    c.selection.exclude_feet = vec!["0004".into()];
    c.batch = 2;
    c.chamfer_samples = 2000;
    c.texture_samples = 200;
    c.register.steps = 120;
    c.register.samples = 600;
    c.network.steps = 300;
    c.network.lr = 2e-3;
    c.refine.steps = 0;
    c.refine.lr = 5e-3;
    c.checkpoint_every = 50;
    // The default λsmooth suits templates of ~10K vertices (edges of a few mm); on this
    // 150-vertex template (edges of ~3 cm) the edge term would dominate and shrink the mesh.
    c.weights.smooth = 2.0;
    c
}

fn mean_mm(r: &[f64]) -> f64 {
    r.iter().sum::<f64>() / r.len() as f64 * 1e3
}

fn trainer(c: TrainConfig, m: ModelConfig) -> Trainer {
    let data = Data::load(&c).unwrap();
    Trainer::new(c, m, data, &candle_core::Device::Cpu).unwrap()
}

/// What one run of stage 2 (three feet, six scans) and of the held-out fit gives: mean
/// point-to-surface distances per scan (metres) and the texture loss's first and last
/// stage-2 values.
struct StageTwoFigures {
    before: Vec<f64>,
    after: Vec<f64>,
    zero: Vec<f64>,
    refined: Vec<f64>,
    texture: (f64, f64),
}

fn stage_two_figures(f: &Fixture, seed: u64) -> StageTwoFigures {
    let out = f._tmp.path().join(format!("model-{seed}"));
    let mut c = small_config(f);
    c.seed = seed;
    let mut t = trainer(c, small_model());
    t.run(&out, &Plan::only(1), &mut |_| {}).unwrap();
    let before = t.fit_error(2000, 1).unwrap();
    t.run(&out, &Plan::only(2), &mut |_| {}).unwrap();
    let after = t.fit_error(2000, 1).unwrap();
    let log = t.log();
    assert_eq!(log.len(), 300);
    // The texture loss of one step is noisy (two scans, 200 samples): compare the means of
    // the first and the last ten steps.
    let ends = |rows: &[find::train::LogRow], term: fn(&find::train::LogRow) -> f64| {
        let mean = |r: &[find::train::LogRow]| r.iter().map(term).sum::<f64>() / r.len() as f64;
        (mean(&rows[..10]), mean(&rows[rows.len() - 10..]))
    };
    let texture = ends(log, |r| r.texture);

    // Held out: foot 0004, network frozen.
    let mut c = small_config(f);
    c.seed = seed;
    c.selection.exclude_feet.clear();
    c.selection.feet = vec!["0004".into()];
    c.refine.steps = 150;
    let data = Data::load(&c).unwrap();
    let model = find::model::ModelConfig::read(&out.join("config.json")).unwrap();
    let nan_run = (c.clone(), model.clone());
    let mut fit =
        Trainer::for_fit(c, model, data, &out.join("weights.safetensors"), &candle_core::Device::Cpu)
            .unwrap();
    let fitted = f._tmp.path().join(format!("fitted-{seed}"));
    fit.run(&fitted, &Plan::only(1), &mut |_| {}).unwrap();
    let zero = fit.fit_error(2000, 1).unwrap();
    let probe = |t: &Trainer| {
        t.network().evaluate(&[Vec3::new(0.1, 0.0, 0.02)], &[0.0; 16], &[0.0; 16], &[0.0; 16]).unwrap()
    };
    let net_before = probe(&fit);
    fit.run(&fitted, &Plan::fit(), &mut |_| {}).unwrap();
    let refined = fit.fit_error(2000, 1).unwrap();
    assert_eq!(fit.log().iter().filter(|r| r.stage == 3).count(), 150);
    assert_eq!(net_before, probe(&fit), "the network must stay frozen in stage 3");
    // A fit's folder is scratch: a non-finite loss names no checkpoint and no --resume.
    let (c, model) = nan_run;
    let data = Data::load(&c).unwrap();
    let mut nan =
        Trainer::for_fit(c, model, data, &out.join("weights.safetensors"), &candle_core::Device::Cpu)
            .unwrap();
    let plan = Plan { nan_at: Some((3, 2)), ..Plan::fit() };
    let e = nan.run(&f._tmp.path().join(format!("nan-{seed}")), &plan, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("not finite at step 3 of the fit") && e.contains("--lr"), "{e}");
    assert!(!e.contains("resume") && !e.contains("checkpoint"), "{e}");
    // The fitted folder is a model of its own: same weights, codes for the new scans.
    let m = find::train::TrainedModel::load(&fitted, &candle_core::Device::Cpu).unwrap();
    let codes = m.codes.unwrap();
    assert_eq!(codes.index.scans.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), ["0004-A", "0004-B"]);
    assert_eq!(codes.shape.rows(), 1, "identity supervision: one shape code for foot 0004");
    StageTwoFigures { before, after, zero, refined, texture }
}

/// The mean ratio after / before over the bent scans (odd rows, `true`) or the straight
/// ones (even rows, `false`).
fn ratio_of(bent: bool, before: &[f64], after: &[f64]) -> f64 {
    let rows = if bent { [1, 3, 5] } else { [0, 2, 4] };
    rows.iter().map(|&i| after[i] / before[i]).sum::<f64>() / 3.0
}

/// Stage 2 on three feet (six scans, two with toe bends, one foot right-handed): the
/// point-to-surface distance between the fitted meshes and the bent scans falls from the
/// registration-only value (the toe bends need displacements), and falls further than on
/// the straight scans, which registration alone already fits. Then the fourth foot, held
/// out, is fitted with the network frozen (stages 1 and 3) and gets closer than its zero
/// codes.
///
/// The end points of 300 Adam steps depend on the floating-point order of the matrix
/// kernels, which differs between CPUs (the same seed gave a held-in mean of 0.546 mm on
/// one Xeon, 0.631 mm on another and 0.654 mm on an EPYC). The assertions are on ratios
/// whose limits are set from the spread over seeds, which is wider than the spread over
/// CPUs: `stage_two_spread_over_seeds` (ignored; run it with `--ignored`) prints it, and
/// docs/find-train.md records it. The held-in mean itself is not asserted: over seeds it
/// ends anywhere from 0.53 to 1.06 times the registration-only value.
#[test]
fn stage_two_fits_the_bent_scans_and_refinement_fits_a_held_out_foot() {
    let f = fixture();
    let s = stage_two_figures(&f, 0);
    let (b, a) = (mean_mm(&s.before), mean_mm(&s.after));
    eprintln!("held-in mean surface distance: registration only {b:.3} mm, after stage 2 {a:.3} mm");
    eprintln!("  per scan before {:.5?}\n  per scan after  {:.5?}", s.before, s.after);
    let (bent, straight) = (ratio_of(true, &s.before, &s.after), ratio_of(false, &s.before, &s.after));
    assert!(bent < LIMITS.bent_ratio, "bent scans: after/before {bent:.3}");
    assert!(bent < straight - LIMITS.bent_gain, "bent {bent:.3} vs straight {straight:.3}");
    assert!(s.texture.1 < LIMITS.texture_ratio * s.texture.0, "texture {:?}", s.texture);
    let (z, r) = (mean_mm(&s.zero), mean_mm(&s.refined));
    eprintln!(
        "held-out foot 0004: zero codes {z:.3} mm ({:.5?}), refined {r:.3} mm ({:.5?})",
        s.zero, s.refined
    );
    assert!(r < LIMITS.held_out_ratio * z, "refinement: {z:.3} mm → {r:.3} mm");
    assert!(r < LIMITS.held_out_mm, "refined held-out foot: {r:.3} mm");
}

/// Limits of the stage-2 test, set from `stage_two_spread_over_seeds` with a margin (see
/// docs/find-train.md, "What the tests assert, and how far it holds across machines").
struct Limits {
    /// Bent scans, after / before, at most.
    bent_ratio: f64,
    /// How much lower the bent scans' ratio is than the straight scans', at least.
    bent_gain: f64,
    /// Texture loss, last ten steps / first ten steps, at most.
    texture_ratio: f64,
    /// Held-out foot's surface distance, refined / zero codes, at most (refinement does not
    /// make it worse beyond the sampling noise of the distance).
    held_out_ratio: f64,
    /// Held-out foot's refined surface distance, millimetres, at most.
    held_out_mm: f64,
}
const LIMITS: Limits =
    Limits { bent_ratio: 0.85, bent_gain: 0.15, texture_ratio: 0.35, held_out_ratio: 1.02, held_out_mm: 0.9 };

/// The spread of the stage-2 figures over seeds (`FIND_SPREAD_SEEDS`, default 8): what the
/// limits above are set from. Slow (about 15 s a seed); run with `--ignored --nocapture`.
#[test]
#[ignore]
fn stage_two_spread_over_seeds() {
    let f = fixture();
    let n: u64 = std::env::var("FIND_SPREAD_SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(8);
    let mut rows = Vec::new();
    for seed in 0..n {
        let s = stage_two_figures(&f, seed);
        let bent = ratio_of(true, &s.before, &s.after);
        let r = [
            mean_mm(&s.after) / mean_mm(&s.before),
            bent,
            ratio_of(false, &s.before, &s.after) - bent,
            s.texture.1 / s.texture.0,
            mean_mm(&s.refined) / mean_mm(&s.zero),
            mean_mm(&s.refined),
        ];
        eprintln!(
            "seed {seed}: held-in {:.3} → {:.3} mm ({:.3}), bent {:.3}, straight − bent {:.3}, texture {:.3}, \
             held-out {:.3} ({:.3} → {:.3} mm)",
            mean_mm(&s.before), mean_mm(&s.after), r[0], r[1], r[2], r[3], r[4], mean_mm(&s.zero), r[5]
        );
        rows.push(r);
    }
    for (k, (name, limit)) in [
        ("held-in (not asserted)", f64::NAN),
        ("bent (at most)", LIMITS.bent_ratio),
        ("straight − bent (at least)", LIMITS.bent_gain),
        ("texture (at most)", LIMITS.texture_ratio),
        ("held-out refined / zero (at most)", LIMITS.held_out_ratio),
        ("held-out refined, mm (at most)", LIMITS.held_out_mm),
    ]
    .iter()
    .enumerate()
    {
        let v: Vec<f64> = rows.iter().map(|r| r[k]).collect();
        let (lo, hi) = (
            v.iter().cloned().fold(f64::INFINITY, f64::min),
            v.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        );
        eprintln!("{name}: {lo:.3} … {hi:.3} over {n} seeds (limit {limit})");
    }
}

#[test]
fn identity_supervision_shares_shape_and_texture_codes_per_foot() {
    let f = fixture();
    let out = f._tmp.path().join("model");
    for (sup, shape_rows) in [(Supervision::Identity, 3), (Supervision::Unsupervised, 6)] {
        let mut c = small_config(&f);
        c.supervision = sup;
        c.network.steps = 3;
        c.register.steps = 20;
        c.chamfer_samples = 300;
        // Codes away from zero so every gradient path is open from the first step.
        c.code_init = find::train::CodeInit::Normal { sigma: 0.1 };
        let mut t = trainer(c, small_model());
        let dir = out.join(sup.name());
        t.run(
            &dir,
            &Plan { stages: vec![1, 2], stop_after: None, nan_at: None, scratch: false },
            &mut |_| {},
        )
        .unwrap();
        let ix = t.index().clone();
        assert_eq!(ix.shape_keys.len(), shape_rows);
        assert_eq!(ix.texture_keys.len(), shape_rows);
        assert_eq!(ix.pose_keys.len(), 6);
        // The gradient of each scan alone reaches exactly its foot's (or its own) rows.
        for i in 0..6 {
            let (gs, gp, gt) = t.code_gradients(0, &[i]).unwrap();
            let nonzero = |tab: &find::train::model_folder::Table| -> Vec<usize> {
                (0..tab.rows()).filter(|&r| tab.row(r).iter().any(|&v| v != 0.0)).collect()
            };
            assert_eq!(nonzero(&gs), vec![ix.shape_of[i]], "{sup:?} scan {i} shape");
            assert_eq!(nonzero(&gt), vec![ix.texture_of[i]], "{sup:?} scan {i} texture");
            assert_eq!(nonzero(gp.as_ref().unwrap()), vec![i], "{sup:?} scan {i} pose");
        }
        if sup == Supervision::Identity {
            // Both scans of foot 0001 (rows 0 and 1) share shape row 0 and both reach it.
            assert_eq!((ix.shape_of[0], ix.shape_of[1]), (0, 0));
            let (a, _, _) = t.code_gradients(0, &[0]).unwrap();
            let (b, _, _) = t.code_gradients(0, &[1]).unwrap();
            let (ab, _, _) = t.code_gradients(0, &[0, 1]).unwrap();
            // A batch's loss is the mean over its scans, so its gradient is the mean of theirs.
            for k in 0..16 {
                let want = 0.5 * (a.row(0)[k] + b.row(0)[k]);
                assert!(
                    (ab.row(0)[k] - want).abs() <= 1e-4 * want.abs().max(1e-3),
                    "{k}: {} vs {want}",
                    ab.row(0)[k]
                );
            }
        }
        // The model folder's tables have the same rows.
        let m = find::train::TrainedModel::load(&dir, &candle_core::Device::Cpu).unwrap();
        let codes = m.codes.unwrap();
        assert_eq!(codes.shape.rows(), shape_rows);
        assert_eq!(codes.pose.as_ref().unwrap().rows(), 6);
        assert_eq!(codes.registration.rows(), 6);
        assert_eq!(codes.scan("0002-B").unwrap().footedness, find::train::Footedness::Right);
    }
}

/// Mean distance between the pose codes of pairs of scans with equal label vectors.
fn equal_label_distance(t: &Trainer) -> f64 {
    let (_, pose, _) = t.codes().unwrap();
    let pose = pose.unwrap();
    let labels: Vec<bool> = t.index().scans.iter().map(|s| s.ends_with("-A")).collect();
    let (mut sum, mut n) = (0.0, 0);
    for i in 0..labels.len() {
        for j in i + 1..labels.len() {
            if labels[i] == labels[j] {
                let d: f32 = pose.row(i).iter().zip(pose.row(j)).map(|(a, b)| (a - b).powi(2)).sum();
                sum += d.sqrt() as f64;
                n += 1;
            }
        }
    }
    sum / n as f64
}

/// One run of the contrastive experiment from `seed`: the equal-label pose-code distance
/// at the start, and at the end under pose and under identity supervision; the contrastive
/// loss of every pose-supervised step.
fn contrastive_figures(f: &Fixture, seed: u64) -> (f64, f64, f64, Vec<f64>) {
    let mut start = 0.0;
    let mut ends = Vec::new();
    let mut contr = Vec::new();
    for sup in [Supervision::Pose, Supervision::Identity] {
        let mut c = small_config(f);
        c.seed = seed;
        c.supervision = sup;
        c.batch = 4;
        c.network.steps = 60;
        c.network.lr = 5e-3;
        c.register.steps = 30;
        c.chamfer_samples = 300;
        c.texture_samples = 100;
        c.code_init = find::train::CodeInit::Normal { sigma: 0.2 };
        let mut t = trainer(c, small_model());
        start = equal_label_distance(&t);
        let dir = f._tmp.path().join(format!("{}-{seed}", sup.name()));
        t.run(
            &dir,
            &Plan { stages: vec![1, 2], stop_after: None, nan_at: None, scratch: false },
            &mut |_| {},
        )
        .unwrap();
        ends.push(equal_label_distance(&t));
        let c: Vec<f64> = t.log().iter().map(|r| r.contrastive).collect();
        if sup == Supervision::Pose {
            contr = c;
        } else {
            assert!(c.iter().all(|&c| c == 0.0), "no contrastive loss under identity supervision");
        }
    }
    (start, ends[0], ends[1], contr)
}

/// With pose supervision the contrastive loss acts inside every step (batches of 4): the
/// pose codes of scans with equal labels (the T-poses; the toe flexions) end up closer
/// together than they started, and closer than under identity supervision from the same
/// start. The limits are set from `contrastive_spread_over_seeds` (ignored) with a margin.
#[test]
fn contrastive_loss_pulls_equal_pose_labels_together() {
    let f = fixture();
    let (start, pose, identity, contr) = contrastive_figures(&f, 0);
    eprintln!(
        "equal-label pose-code distance {start:.4} → pose {pose:.4}, identity {identity:.4}; contrastive {:.4} → {:.4}",
        contr[0],
        contr[contr.len() - 1]
    );
    assert!(contr.iter().all(|&c| c > 0.0), "the contrastive loss must act in every step");
    assert!(pose < 0.6 * start, "{start} → {pose}");
    assert!(pose < 0.6 * identity, "pose {pose} vs identity {identity}");
}

/// The spread of the contrastive figures over seeds (`FIND_SPREAD_SEEDS`, default 8).
#[test]
#[ignore]
fn contrastive_spread_over_seeds() {
    let f = fixture();
    let n: u64 = std::env::var("FIND_SPREAD_SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(8);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for seed in 0..n {
        let (start, pose, identity, _) = contrastive_figures(&f, seed);
        eprintln!(
            "seed {seed}: {start:.4} → pose {pose:.4} ({:.3}), identity {identity:.4} (pose/identity {:.3})",
            pose / start,
            pose / identity
        );
        a.push(pose / start);
        b.push(pose / identity);
    }
    let range =
        |v: &[f64]| (v.iter().cloned().fold(f64::INFINITY, f64::min), v.iter().cloned().fold(0.0, f64::max));
    eprintln!(
        "pose/start {:.3?}, pose/identity {:.3?} over {n} seeds (limits 0.6, 0.6)",
        range(&a),
        range(&b)
    );
}

fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    [
        "weights.safetensors",
        "shape.npy",
        "pose.npy",
        "texture.npy",
        "registration.npy",
        "log.csv",
        "curves.png",
        "codes.json",
    ]
    .iter()
    .map(|n| (n.to_string(), std::fs::read(dir.join(n)).unwrap_or_else(|e| panic!("{n}: {e}"))))
    .collect()
}

fn train_args(f: &Fixture, out: &Path) -> Vec<String> {
    let mut v: Vec<String> = [
        "train",
        "--data",
        f.data.to_str().unwrap(),
        "-t",
        f.template.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--exclude-feet",
        "0004",
        "--steps",
        "24",
        "--refine-steps",
        "6",
        "--checkpoint-every",
        "5",
        "--batch",
        "2",
        "--samples",
        "400",
        "--texture-samples",
        "100",
        "--register-steps",
        "30",
        "--width",
        "32",
        "--code-size",
        "8",
        "--frequencies",
        "3",
        "--lr",
        "2e-3",
        "--weight-smooth",
        "10",
        "--seed",
        "11",
        "--quiet",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.shrink_to_fit();
    v
}

/// A run killed with SIGKILL in stage 2, then resumed, ends bitwise equal to an
/// uninterrupted run with the same seed (weights, codes, registrations, log).
#[test]
fn resume_after_kill_equals_an_uninterrupted_run() {
    let f = fixture();
    let full = f._tmp.path().join("full");
    run_ok(bin("find-train").args(train_args(&f, &full)));
    let killed = f._tmp.path().join("killed");
    let mut child = bin("find-train").args(train_args(&f, &killed)).spawn().unwrap();
    // Kill it once a stage-2 checkpoint is on disk (or it ends by itself, then stop it
    // mid-way through with --debug-stop-after instead).
    let t0 = std::time::Instant::now();
    let mut was_killed = false;
    loop {
        let cks = find::train::checkpoints(&killed);
        if cks.iter().any(|(p, _)| p.stage == 2 && p.step >= 5) {
            child.kill().unwrap(); // SIGKILL
            was_killed = true;
            break;
        }
        if child.try_wait().unwrap().is_some() || t0.elapsed().as_secs() > 120 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let _ = child.wait();
    if !was_killed {
        // Too fast to catch: redo it deterministically, stopping after 12 steps.
        std::fs::remove_dir_all(&killed).unwrap();
        let mut args = train_args(&f, &killed);
        args.extend(["--debug-stop-after".to_string(), "12".to_string()]);
        run_ok(bin("find-train").args(args));
    }
    let last = find::train::checkpoints(&killed);
    assert!(!last.is_empty(), "no checkpoint to resume from");
    eprintln!("killed: {was_killed}, resuming from {:?}", last.last().unwrap().0);
    let mut args = train_args(&f, &killed);
    args.push("--resume".into());
    run_ok(bin("find-train").args(args));
    for ((name, a), (_, b)) in files_of(&full).iter().zip(files_of(&killed)) {
        assert!(*a == b, "{name} differs between the uninterrupted and the resumed run");
    }
    // A fresh start into a folder that holds a model is refused, and changes nothing.
    let before = files_of(&full);
    let out = run(bin("find-train").args(train_args(&f, &full)));
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--resume"));
    assert!(before == files_of(&full));
}

/// `find-train fit` starts from `find::fit::fit_trainer`, as `find-fit scan` does, and takes
/// its `--weight-prior` and `--trim`: the prior's term appears in stage 3 of log.csv (zero
/// without the flag), both settings are kept in train.json (so `--resume` keeps them), and
/// values out of range exit 2 and write nothing.
#[test]
fn train_fit_takes_the_code_prior_and_trim_of_find_fit_scan() {
    let f = fixture();
    let model = f._tmp.path().join("model");
    run_ok(bin("find-train").args(train_args(&f, &model)));
    let fit = |name: &str, extra: &[&str]| {
        let dir = f._tmp.path().join(name);
        let mut c = bin("find-train");
        c.args(["fit", "--model", model.to_str().unwrap(), "--data", f.data.to_str().unwrap()])
            .args(["-t", f.template.to_str().unwrap(), "--feet", "0004", "-o", dir.to_str().unwrap()])
            .args(["--steps", "8", "--samples", "400", "--texture-samples", "100", "--register-steps", "20"])
            .args(["--quiet"])
            .args(extra);
        (run(&mut c), dir)
    };
    let prior_column = |dir: &Path| -> Vec<f64> {
        let log = std::fs::read_to_string(dir.join("log.csv")).unwrap();
        let mut lines = log.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let (stage, prior) = (
            head.iter().position(|h| *h == "stage").unwrap(),
            head.iter().position(|h| *h == "prior").unwrap(),
        );
        lines
            .map(|l| l.split(',').collect::<Vec<_>>())
            .filter(|c| c[stage] == "3")
            .map(|c| c[prior].parse().unwrap())
            .collect()
    };
    let (plain, plain_dir) = fit("fit-plain", &[]);
    assert!(plain.status.success(), "{}", String::from_utf8_lossy(&plain.stderr));
    let p = prior_column(&plain_dir);
    assert_eq!(p.len(), 8);
    assert!(p.iter().all(|&v| v == 0.0), "no prior without --weight-prior: {p:?}");
    let (with, with_dir) = fit("fit-prior", &["--weight-prior", "0.5", "--trim", "0.1"]);
    assert!(with.status.success(), "{}", String::from_utf8_lossy(&with.stderr));
    let p = prior_column(&with_dir);
    assert_eq!(p.len(), 8);
    assert!(p.iter().all(|&v| v > 0.0 && v.is_finite()), "the prior's term in stage 3: {p:?}");
    let config = find::train::TrainConfig::read(&with_dir.join("train.json")).unwrap();
    assert_eq!((config.code_prior, config.chamfer_trim), (0.5, 0.1));
    let plain_config = find::train::TrainConfig::read(&plain_dir.join("train.json")).unwrap();
    assert_eq!((plain_config.code_prior, plain_config.chamfer_trim), (0.0, 0.0));
    for (flag, value) in
        [("--trim", "0.5"), ("--trim", "-0.1"), ("--weight-prior", "-1"), ("--weight-prior", "nan")]
    {
        let (bad, dir) = fit("fit-bad", &[&format!("{flag}={value}")]);
        assert_eq!(bad.status.code(), Some(2), "{flag} {value}: {}", String::from_utf8_lossy(&bad.stderr));
        assert!(
            String::from_utf8_lossy(&bad.stderr).contains(flag),
            "{}",
            String::from_utf8_lossy(&bad.stderr)
        );
        assert!(!dir.exists(), "{flag} {value} wrote {}", dir.display());
    }
}

/// A NaN loss stops training with exit 1 and a message, keeping the last good checkpoint,
/// from which --resume continues.
#[test]
fn nan_loss_stops_with_the_last_good_checkpoint_kept() {
    let f = fixture();
    let out_dir = f._tmp.path().join("nan");
    let mut args = train_args(&f, &out_dir);
    args.extend(["--debug-nan-at-step".to_string(), "13".to_string()]);
    let out = run(bin("find-train").args(&args));
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not finite at stage 2 step 13") && err.contains("stage2-step0000010"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    let cks = find::train::checkpoints(&out_dir);
    assert_eq!(cks.last().unwrap().0, find::train::Position { stage: 2, step: 10 });
    let mut args = train_args(&f, &out_dir);
    args.push("--resume".into());
    run_ok(bin("find-train").args(&args));
    assert!(out_dir.join("weights.safetensors").is_file());
}

/// `find-train sample --model MODEL -t TEMPLATE`, for the caller to add the codes and output.
fn sample_cmd(
    model: impl AsRef<std::ffi::OsStr>,
    template: impl AsRef<std::ffi::OsStr>,
) -> std::process::Command {
    let mut c = bin("find-train");
    c.args(["sample", "--model"]).arg(model).arg("-t").arg(template);
    c
}

fn read_ply(p: &Path) -> find::Mesh {
    find::io::read_mesh(p).unwrap()
}

/// Sampling: a scan's codes, the mean, and a batch of codes from NPY, on the training
/// template and on a finer one; vertex colours; --registered overlays the scan file.
#[test]
fn sample_meshes_at_two_resolutions() {
    let f = fixture();
    let model = f._tmp.path().join("model");
    run_ok(bin("find-train").args(train_args(&f, &model)));
    let fine = f._tmp.path().join("fine.ply");
    let mut t = find::shapes::foot(14);
    t.colors = None;
    t.uvs = None;
    find::io::write_mesh(&fine, &t).unwrap();
    let coarse = find::io::read_mesh(&f.template).unwrap();
    for (template, n) in [(&f.template, coarse.vertex_count()), (&fine, t.vertex_count())] {
        let o = f._tmp.path().join(format!("s-{n}.ply"));
        run_ok(sample_cmd(&model, template).args(["--scan", "0001-B", "-o"]).arg(&o));
        let m = read_ply(&o);
        assert_eq!(m.vertex_count(), n);
        let cols = m.colors.as_ref().expect("vertex colours");
        assert!(cols.iter().all(|c| c.min_element() >= 0.0 && c.max_element() <= 1.0));
        // Displacements are bounded and the mesh stays near the template.
        let tm = find::io::read_mesh(template).unwrap();
        let dmax = m
            .positions
            .iter()
            .zip(&tm.positions)
            .map(|(a, b)| (*a - *b).abs().max_element())
            .fold(0.0, f32::max);
        assert!(dmax <= 0.1 + 1e-6, "{dmax}");
    }
    // --registered lands on the scan's own file (a right foot: mirrored back).
    for scan in ["0001-B", "0002-B"] {
        let o = f._tmp.path().join(format!("reg-{scan}.ply"));
        run_ok(sample_cmd(&model, &fine).args(["--scan", scan, "--registered", "-o"]).arg(&o));
        let (foot, s) = scan.split_once('-').unwrap();
        let scan_mesh = find::io::read_mesh(&f.data.join(foot).join(s).join(format!("{scan}.obj"))).unwrap();
        let h = find::geometry::hausdorff(
            &read_ply(&o),
            &scan_mesh,
            &find::geometry::HausdorffOptions { sample_vertices: false, face_samples: 2000, seed: 3 },
        );
        eprintln!("{scan} --registered: mean surface distance {:.3} mm", h.mean() * 1e3);
        assert!(h.mean() < 3e-3, "{scan}: {} mm", h.mean() * 1e3);
        assert!(read_ply(&o).volume() > 0.0, "{scan}: the winding must stay outward");
    }
    // The mean, and three codes from NPY files (shape N×C, pose C, texture absent → mean).
    let o = f._tmp.path().join("mean.obj");
    run_ok(sample_cmd(&model, &f.template).arg("--mean").arg("-o").arg(&o));
    assert_eq!(find::io::read_mesh(&o).unwrap().vertex_count(), coarse.vertex_count());
    let shape = f._tmp.path().join("shape3.npy");
    let pose = f._tmp.path().join("pose1.npy");
    let v: Vec<f32> = (0..24).map(|i| (i as f32 * 0.37).sin() * 0.2).collect();
    find::io::npy::write_npy(&shape, &find::io::NpyArray::from_f32(v, &[3, 8]).unwrap()).unwrap();
    find::io::npy::write_npy(&pose, &find::io::NpyArray::from_f32(vec![0.1; 8], &[8]).unwrap()).unwrap();
    let o = f._tmp.path().join("batch.ply");
    run_ok(
        sample_cmd(&model, &f.template).arg("--shape").arg(&shape).arg("--pose").arg(&pose).arg("-o").arg(&o),
    );
    let outs: Vec<find::Mesh> =
        (0..3).map(|i| read_ply(&f._tmp.path().join(format!("batch-{i:03}.ply")))).collect();
    assert!(outs[0].positions != outs[1].positions, "different shape codes give different meshes");
    // latents.json of the trained codes: pose example 1 is scan 0001-B's pose code (six
    // pose rows have at most five directions, all kept, so the σ coordinates give the code
    // back); the σ offsets move along the first shape direction, symmetric about the mean.
    let m = find::train::TrainedModel::load(&model, &candle_core::Device::Cpu).unwrap();
    let lat = find::train::Latents::read(&model.join("latents.json"), &m.config).unwrap();
    assert_eq!(lat.pose_examples.len(), 6);
    let codes = m.codes.as_ref().unwrap();
    let s1 = codes.scan("0001-B").unwrap();
    let pose_row = codes.pose.as_ref().unwrap().row(s1.pose.unwrap()).to_vec();
    let rebuilt = lat.pose_example(1).unwrap();
    let err = pose_row.iter().zip(&rebuilt).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(err < 1e-5, "pose example 1 differs from the scan's pose code by {err}");
    let pose_npy = f._tmp.path().join("pose-b.npy");
    find::io::npy::write_npy(&pose_npy, &find::io::NpyArray::from_f32(pose_row, &[8]).unwrap()).unwrap();
    let (a, b) = (f._tmp.path().join("ex.ply"), f._tmp.path().join("npy.ply"));
    run_ok(sample_cmd(&model, &f.template).args(["--pose-example", "1", "-o"]).arg(&a));
    run_ok(sample_cmd(&model, &f.template).arg("--pose").arg(&pose_npy).arg("-o").arg(&b));
    let d = read_ply(&a)
        .positions
        .iter()
        .zip(&read_ply(&b).positions)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f32::max);
    assert!(d < 1e-5, "--pose-example 1 vs the scan's pose code: {d} m");
    let sweep = f._tmp.path().join("sweep.ply");
    run_ok(
        sample_cmd(&model, &f.template)
            .args(["--shape-sigma=-2", "--shape-sigma", "0", "--shape-sigma", "2", "-o"])
            .arg(&sweep),
    );
    let sw: Vec<find::Mesh> =
        (0..3).map(|i| read_ply(&f._tmp.path().join(format!("sweep-{i:03}.ply")))).collect();
    let mean_mesh = read_ply(&f._tmp.path().join("mean.obj"));
    let gap = |x: &find::Mesh, y: &find::Mesh| {
        x.positions.iter().zip(&y.positions).map(|(p, q)| (*p - *q).length()).fold(0.0, f32::max)
    };
    assert!(gap(&sw[1], &mean_mesh) < 1e-5, "σ offset 0 is the mean");
    // (24 training steps move the shape codes little: the meshes differ, by little.)
    assert!(gap(&sw[0], &sw[2]) > 0.0, "±2σ along the first shape direction must differ");

    // A model folder from before the frame was stated (no network_input in template.json):
    // a trained one is read as centred and samples the same mesh.
    let frame_path = model.join("template.json");
    let frame = std::fs::read_to_string(&frame_path).unwrap();
    let mut old: serde_json::Value = serde_json::from_str(&frame).unwrap();
    assert_eq!(old["network_input"], "centred");
    old.as_object_mut().unwrap().remove("network_input");
    std::fs::write(&frame_path, old.to_string()).unwrap();
    let legacy = f._tmp.path().join("legacy.obj");
    run_ok(sample_cmd(&model, &f.template).arg("--mean").arg("-o").arg(&legacy));
    assert_eq!(std::fs::read(&legacy).unwrap(), std::fs::read(f._tmp.path().join("mean.obj")).unwrap());
    std::fs::write(&frame_path, frame).unwrap();

    // Bad codes: wrong length → exit 1, nothing written.
    let bad = f._tmp.path().join("bad.npy");
    find::io::npy::write_npy(&bad, &find::io::NpyArray::from_f32(vec![0.0; 100], &[100]).unwrap()).unwrap();
    let o = f._tmp.path().join("never.ply");
    let r = run(sample_cmd(&model, &f.template).arg("--shape").arg(&bad).arg("-o").arg(&o));
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("[8]"), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!o.exists());
    let r = run(sample_cmd(&model, &f.template).args(["--scan", "0009-Z", "-o"]).arg(&o));
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("no scan 0009-Z"));
    // A registration with a zero scale: the message names the file, the row and the entry.
    let reg_path = model.join("registration.npy");
    let reg = std::fs::read(&reg_path).unwrap();
    let mut table = find::io::npy::read_npy(&reg_path).unwrap();
    let rows = table.shape[0];
    let mut values = table.to_f32_vec().unwrap();
    values[6] = 0.0;
    table = find::io::NpyArray::from_f32(values, &[rows, 9]).unwrap();
    find::io::npy::write_npy(&reg_path, &table).unwrap();
    let first = find::train::TrainedModel::load(&model, &candle_core::Device::Cpu).unwrap();
    let scan0 =
        first.trained_codes().unwrap().index.scans.iter().find(|s| s.registration == 0).unwrap().name.clone();
    let r = run(sample_cmd(&model, &f.template).args(["--scan", &scan0, "--registered", "-o"]).arg(&o));
    let e = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{e}");
    assert!(e.contains("registration.npy") && e.contains(&format!("row 0 ({scan0}), entry 6")), "{e}");
    std::fs::write(&reg_path, reg).unwrap();
    // A template in another frame (moved 5 cm) is refused.
    let mut moved = coarse.clone();
    for p in &mut moved.positions {
        p.x += 0.05;
    }
    let mp = f._tmp.path().join("moved.ply");
    find::io::write_mesh(&mp, &moved).unwrap();
    let r = run(sample_cmd(&model, &mp).args(["--mean", "-o"]).arg(&o));
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("not in the model's frame"));
}

/// Bad input: missing files, inconsistent entries, unknown poses, a template of another
/// vertex count on resume, a corrupt checkpoint → one clear line, exit 1, nothing lost.
#[test]
fn bad_input_is_refused_clearly() {
    let f = fixture();
    let ann_path = f.data.join("annotations.json");
    let original = std::fs::read_to_string(&ann_path).unwrap();
    let out_dir = f._tmp.path().join("m");
    let try_train = |extra: &[&str]| {
        let mut a = train_args(&f, &out_dir);
        a.extend(extra.iter().map(|s| s.to_string()));
        run(bin("find-train").args(a))
    };
    let expect_error = |o: std::process::Output, want: &[&str]| {
        assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
        let e = String::from_utf8_lossy(&o.stderr).to_string();
        for w in want {
            assert!(e.contains(w), "'{w}' not in: {e}");
        }
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    };
    // A missing OBJ.
    std::fs::rename(f.data.join("0002/B/0002-B.obj"), f.data.join("0002/B/x.obj")).unwrap();
    expect_error(try_train(&[]), &["entry 3 (0002-B)", "0002-B.obj", "does not exist"]);
    std::fs::rename(f.data.join("0002/B/x.obj"), f.data.join("0002/B/0002-B.obj")).unwrap();
    // An unreadable scan among good ones stops the run before any work, naming it; with
    // --skip-bad it is left out, named when skipped and again at the end (issue 22).
    let obj = f.data.join("0002/B/0002-B.obj");
    let good = std::fs::read(&obj).unwrap();
    std::fs::write(&obj, "v 0 0 0\nv 1 0 oops\n").unwrap();
    expect_error(try_train(&[]), &["0002-B.obj", "line 2"]);
    assert!(!out_dir.join("checkpoints").exists());
    let mut a = train_args(&f, &out_dir);
    a.extend(["--skip-bad".to_string(), "--debug-stop-after".to_string(), "1".to_string()]);
    let o = run(bin("find-train").args(a));
    let e = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{e}");
    assert_eq!(e.matches("0002-B.obj").count(), 2, "named when skipped and at the end: {e}");
    assert!(e.contains("1 scans were left out (--skip-bad)"), "{e}");
    std::fs::write(&obj, good).unwrap();
    std::fs::remove_dir_all(&out_dir).unwrap();
    // An unknown pose, a missing field, a bad footedness.
    for (from, to, want) in [
        ("\"Strong Toe Flexion\"", "\"Cartwheel\"", "unknown pose 'Cartwheel'"),
        ("\"Scan ID\": \"B\"", "\"Scan\": \"B\"", "no \"Scan ID\""),
        ("\"Right\"", "\"Both\"", "footedness"),
    ] {
        assert!(original.contains(from), "{from}");
        std::fs::write(&ann_path, original.replacen(from, to, 1)).unwrap();
        expect_error(try_train(&[]), &[want, "annotations.json"]);
    }
    // Missing fields are refused, not guessed (a right foot taken for a left one would be
    // trained unmirrored), and a pose given as a bare string is not a list of labels.
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit, &str); 3] = [
        (
            "no footedness",
            |e| drop(e.as_object_mut().unwrap().remove("footedness")),
            "\"footedness\" is missing",
        ),
        ("no pose", |e| drop(e.as_object_mut().unwrap().remove("pose")), "\"pose\" is missing"),
        ("pose string", |e| e["pose"] = "T-Pose".into(), "\"pose\" must be a list"),
    ];
    for (what, edit, want) in edits {
        let mut ann: serde_json::Value = serde_json::from_str(&original).unwrap();
        edit(&mut ann["data"][1]);
        std::fs::write(&ann_path, serde_json::to_string(&ann).unwrap()).unwrap();
        eprintln!("{what}");
        expect_error(try_train(&[]), &[want, "entry 1", "annotations.json"]);
    }
    std::fs::write(&ann_path, &original).unwrap();
    assert!(!out_dir.join("checkpoints").exists(), "nothing may be written before the data checks out");
    // What a run that failed before its first checkpoint leaves (train.json, config.json)
    // is no model: a fresh run starts over it, with a note (issue 19 item 3).
    std::fs::create_dir_all(&out_dir).unwrap();
    std::fs::write(out_dir.join("train.json"), "{\"left\": \"by a failed run\"}\n").unwrap();
    std::fs::write(out_dir.join("config.json"), "{}\n").unwrap();
    let mut a = train_args(&f, &out_dir);
    a.retain(|s| s != "--quiet");
    a.extend(["--debug-stop-after".to_string(), "1".to_string()]);
    let o = run_ok(bin("find-train").args(a));
    assert!(String::from_utf8_lossy(&o.stderr).contains("saved no checkpoint"));
    assert!(!find::train::checkpoints(&out_dir).is_empty());
    // Now it is a model: a fresh run is refused.
    let o = try_train(&[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    std::fs::remove_dir_all(&out_dir).unwrap();
    // A run stopped in stage 2, then resumed with a template of another vertex count.
    let o = try_train(&["--debug-stop-after", "7"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let other = f._tmp.path().join("other.ply");
    find::io::write_mesh(&other, &find::shapes::foot(6)).unwrap();
    let mut a = train_args(&f, &out_dir);
    let i = a.iter().position(|s| s == "-t").unwrap();
    a[i + 1] = other.to_string_lossy().into_owned();
    a.push("--resume".into());
    expect_error(run(bin("find-train").args(&a)), &["template of", "vertices"]);
    // A corrupt checkpoint: refused, named, and left in place.
    let (_, ck) = find::train::checkpoints(&out_dir).pop().unwrap();
    let st = ck.join("state.safetensors");
    let bytes = std::fs::read(&st).unwrap();
    std::fs::write(&st, &bytes[..bytes.len() / 2]).unwrap();
    let mut a = train_args(&f, &out_dir);
    a.push("--resume".into());
    expect_error(run(bin("find-train").args(&a)), &["corrupt checkpoint", "state.safetensors"]);
    assert_eq!(std::fs::read(&st).unwrap().len(), bytes.len() / 2, "the checkpoint must be left as it was");
    // Pose supervision with a batch of one is a usage error.
    let o = try_train(&["--supervision", "pose", "--batch", "1"]);
    assert_eq!(o.status.code(), Some(2));
}

/// `--stage 1`, then `--stage 2`, then `--stage 3` ends bitwise equal to one run of all three
/// (every draw is a function of seed, stage and step). `--tpose-only` keeps the T-pose scans
/// and makes a model without a pose code, which samples without one.
#[test]
fn stage_by_stage_equals_all_at_once_and_tpose_only_has_no_pose_code() {
    let f = fixture();
    let full = f._tmp.path().join("full");
    run_ok(bin("find-train").args(train_args(&f, &full)));
    let staged = f._tmp.path().join("staged");
    for s in ["1", "2", "3"] {
        let mut a = train_args(&f, &staged);
        a.extend(["--stage".to_string(), s.to_string()]);
        let o = run(bin("find-train").args(a));
        assert!(o.status.success(), "stage {s}: {}", String::from_utf8_lossy(&o.stderr));
    }
    for ((name, a), (_, b)) in files_of(&full).iter().zip(files_of(&staged)) {
        assert!(*a == b, "{name} differs between the staged and the all-at-once run");
    }
    // --stage 2 on an empty folder: stage 1 is missing.
    let mut a = train_args(&f, &f._tmp.path().join("empty"));
    a.extend(["--stage".to_string(), "2".to_string()]);
    let o = run(bin("find-train").args(a));
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--stage 1 first"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    let tp = f._tmp.path().join("tpose");
    let mut a = train_args(&f, &tp);
    a.push("--tpose-only".into());
    run_ok(bin("find-train").args(a));
    let m = find::train::TrainedModel::load(&tp, &candle_core::Device::Cpu).unwrap();
    assert_eq!(m.config.pose_code, 0);
    let codes = m.codes.unwrap();
    assert!(codes.pose.is_none() && !tp.join("pose.npy").exists());
    assert_eq!(
        codes.index.scans.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
        ["0001-A", "0002-A", "0003-A"]
    );
    let o = f._tmp.path().join("tp.ply");
    run_ok(sample_cmd(&tp, &f.template).args(["--scan", "0003-A", "-o"]).arg(&o));
    let pose = f._tmp.path().join("pose.npy");
    find::io::npy::write_npy(&pose, &find::io::NpyArray::from_f32(vec![0.0; 8], &[8]).unwrap()).unwrap();
    let r = run(sample_cmd(&tp, &f.template).arg("--pose").arg(&pose).arg("-o").arg(&o));
    assert_eq!(r.status.code(), Some(2), "a pose code for a T-pose-only model is a usage error");

    // --no-pose-code: no pose code either, but every selected scan trained on, whatever its
    // pose (the paper's "− pose vector"); held-out fits then take every scan too.
    let np = f._tmp.path().join("no-pose");
    let mut a = train_args(&f, &np);
    a.push("--no-pose-code".into());
    run_ok(bin("find-train").args(a));
    let m = find::train::TrainedModel::load(&np, &candle_core::Device::Cpu).unwrap();
    assert_eq!(m.config.pose_code, 0);
    let codes = m.codes.as_ref().unwrap();
    assert!(codes.pose.is_none() && !np.join("pose.npy").exists());
    let all: Vec<&str> = codes.index.scans.iter().map(|s| s.name.as_str()).collect();
    assert!(all.len() > 3 && all.iter().any(|n| !n.ends_with("-A")), "every pose trained on: {all:?}");
    let held = find::fit::held_out::held_out_config(&m, &f.data, &f.template).unwrap();
    assert!(!held.selection.tpose_only, "a held-out fit of it takes every scan");
    let tp_model = find::train::TrainedModel::load(&tp, &candle_core::Device::Cpu).unwrap();
    let held = find::fit::held_out::held_out_config(&tp_model, &f.data, &f.template).unwrap();
    assert!(held.selection.tpose_only, "one of a T-pose-only model takes T-poses only");
    // Pose supervision needs the pose code: refused, naming the flags.
    let mut a = train_args(&f, &f._tmp.path().join("no-pose-pose"));
    a.extend(["--no-pose-code", "--supervision", "pose"].map(String::from));
    let o = run(bin("find-train").args(a));
    let e = crate::util::stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("--no-pose-code"), "{e}");
}

/// Issue 22: the texture pool (textured samples drawn once per scan at loading, the
/// textures then dropped) trains as sampling the full texture every step does: the same
/// registrations and chamfer path up to the texture draws (which only the texture term
/// sees), and a texture term that ends close to the full texture's (measured: 0.01207 against
/// 0.01191, 1.3 %; asserted within 25 %). The pool is recorded in train.json, and
/// `--texture-pool 0` (the old way) as 0.
#[test]
fn texture_pool_trains_as_the_full_texture_does() {
    let f = fixture();
    let (pool, fresh) = (f._tmp.path().join("pool"), f._tmp.path().join("fresh"));
    for (out, extra) in [(&pool, &[][..]), (&fresh, &["--texture-pool", "0"][..])] {
        let mut a = train_args(&f, out);
        a.extend(extra.iter().map(|s| s.to_string()));
        run_ok(bin("find-train").args(a));
    }
    let cfg = |d: &Path| crate::util::json(&std::fs::read_to_string(d.join("train.json")).unwrap());
    assert_eq!(cfg(&pool)["texture_pool"], 100_000);
    assert_eq!(cfg(&fresh)["texture_pool"], 0);
    // Registrations: stage 1 draws no texture.
    assert_eq!(
        std::fs::read(pool.join("registration.npy")).unwrap(),
        std::fs::read(fresh.join("registration.npy")).unwrap()
    );
    // The texture term at the end of stage 2 (mean of its last 6 steps).
    let texture_end = |d: &Path| -> f64 {
        let log = std::fs::read_to_string(d.join("log.csv")).unwrap();
        let mut lines = log.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let (s, t) = (
            head.iter().position(|&c| c == "stage").unwrap(),
            head.iter().position(|&c| c == "texture").unwrap(),
        );
        let rows: Vec<f64> = lines
            .map(|l| l.split(',').collect::<Vec<_>>())
            .filter(|r| r[s] == "2")
            .map(|r| r[t].parse().unwrap())
            .collect();
        rows[rows.len() - 6..].iter().sum::<f64>() / 6.0
    };
    let (a, b) = (texture_end(&pool), texture_end(&fresh));
    eprintln!("texture term at the end of stage 2: pool {a:.5}, fresh {b:.5}");
    assert!((a - b).abs() <= 0.25 * b, "pool {a} against fresh {b}");
}

/// A trained model folder that lost its codes.json (the index of its training scans' codes)
/// is refused, naming what it holds and the fix, before anything is written; the imported
/// official network, which has no code tables, loads as before.
#[test]
fn a_trained_folder_without_codes_json_is_refused() {
    let dir = tempdir();
    let d = dir.path();
    let Some((model, template)) = crate::util::demo_model(d) else { return };
    let out = d.join("foot.ply");
    run_ok(sample_cmd(&model, &template).arg("-o").arg(&out));
    assert!(out.is_file());
    std::fs::write(model.join("train.json"), "{}\n").unwrap();
    std::fs::write(model.join("shape.npy"), b"\x93NUMPY").unwrap();
    let lost = d.join("lost.ply");
    let o = run(sample_cmd(&model, &template).arg("-o").arg(&lost));
    let e = crate::util::stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.starts_with("find-train: "), "{e}");
    assert!(
        e.contains("train.json, shape.npy")
            && e.contains("no codes.json")
            && e.contains("copy codes.json back"),
        "{e}"
    );
    assert!(!lost.exists(), "a refused model wrote {}", lost.display());
}
