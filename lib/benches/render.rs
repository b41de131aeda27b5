//! Times `find::render` in-process (`make bench-render`): the soft silhouette forward and
//! backward on a ~10K-face procedural foot at 128² and 256² (σ = 1e-4, FIND's setting),
//! per view over FIND's random training views, and a hard RGB render (rasterize + shade)
//! of a ~100K-face foot at 512².
//!
//! Usage: `cargo bench -p find --bench render -- [VIEWS]`; prints one JSON object of
//! median milliseconds per view on stdout.

use find::render::camera::{random_views, FIND_DISTANCE};
use find::render::{raster, SoftOptions, SoftRasterizer};
use glam::{DVec3, Vec3};
use std::time::Instant;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2] * 1e3
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let views: usize = args.first().map_or(20, |s| s.parse().expect("VIEWS is a number"));
    let foot = find::shapes::foot(29);
    let (lo, hi) = foot.bounds().unwrap();
    let at = ((lo + hi) / 2.0).as_dvec3();
    let cap = foot.face_mask("cap");
    let pos: Vec<DVec3> = foot.positions.iter().map(|p| p.as_dvec3()).collect();
    let mut out = serde_json::Map::new();
    out.insert("threads".into(), rayon::current_num_threads().into());
    out.insert("soft_faces".into(), foot.face_count().into());
    for size in [128u32, 256] {
        let cams = random_views(views, size, FIND_DISTANCE, at, 1);
        let (mut setup, mut fwd, mut bwd, mut total) = (vec![], vec![], vec![], vec![]);
        let mut pairs = 0.0;
        for cam in &cams {
            let t0 = Instant::now();
            let r =
                SoftRasterizer::new(&pos, &foot.faces, cam, &SoftOptions::default(), cap.as_deref()).unwrap();
            let t1 = Instant::now();
            let sil = r.forward();
            let t2 = Instant::now();
            // An MSE-like upstream gradient: every pixel non-zero.
            let g: Vec<f64> = sil.transmittance.iter().map(|t| 0.5 - t).collect();
            let grad = r.backward(&sil, &g);
            let t3 = Instant::now();
            pairs += grad.iter().filter(|g| **g != DVec3::ZERO).count() as f64;
            setup.push((t1 - t0).as_secs_f64());
            fwd.push((t2 - t1).as_secs_f64());
            bwd.push((t3 - t2).as_secs_f64());
            total.push((t3 - t0).as_secs_f64());
        }
        let key = |k: &str| format!("soft_{size}_{k}_ms");
        out.insert(key("setup"), median(setup).into());
        out.insert(key("forward"), median(fwd).into());
        out.insert(key("backward"), median(bwd).into());
        out.insert(key("total"), median(total).into());
        out.insert(format!("soft_{size}_vertices_with_gradient"), (pairs / views as f64).into());
    }
    let big = find::shapes::foot(91);
    let cams = random_views(views.min(10), 512, FIND_DISTANCE, at, 2);
    let (mut ras, mut shade) = (vec![], vec![]);
    for cam in &cams {
        let t0 = Instant::now();
        let frags = raster::rasterize_mesh(&big, cam, Some("cap")).unwrap();
        let t1 = Instant::now();
        let rgb = raster::shade_rgb(&big, cam, &frags, &raster::Light::default(), Vec3::ONE).unwrap();
        let t2 = Instant::now();
        assert_eq!(rgb.len(), 512 * 512);
        ras.push((t1 - t0).as_secs_f64());
        shade.push((t2 - t1).as_secs_f64());
    }
    out.insert("hard_faces".into(), big.face_count().into());
    out.insert("hard_512_rasterize_ms".into(), median(ras.clone()).into());
    out.insert("hard_512_shade_ms".into(), median(shade.clone()).into());
    let tot: Vec<f64> = ras.iter().zip(&shade).map(|(a, b)| a + b).collect();
    out.insert("hard_512_rgb_total_ms".into(), median(tot).into());
    println!("{}", serde_json::Value::Object(out));
}
