//! The viewer's update natively: the same library calls a page worker makes
//! ([`find_web::Viewer::set_sigmas`]) on a page's `model/` folder, timed in-process, for
//! `make bench-web`'s comparison with the browser.
//!
//!   cargo run --release -p find-web --example native_updates -- SITE/model [UPDATES]
//!
//! Prints one JSON line: vertices, and the median milliseconds of a shape update (the
//! displacement head) and a texture update (the colour head). Threads: RAYON_NUM_THREADS.

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().expect("usage: native_updates SITE/model [UPDATES]"));
    let n: usize = args.next().map_or(50, |s| s.parse().expect("UPDATES is a count"));
    let bytes =
        |f: &str| std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(f).display()));
    let text = |f: &str| String::from_utf8(bytes(f)).expect("UTF-8");
    let template = bytes("template.obj");
    let info = find_web::Info::new(&text("config.json"), &text("latents.json"), &template)
        .unwrap_or_else(|_| panic!("the model folder is not a page's model/"));
    let vertices = info.vertices();
    let mut v = find_web::Viewer::new(
        &text("config.json"),
        &bytes("weights.safetensors"),
        &text("template.json"),
        &text("latents.json"),
        &template,
        0,
        vertices,
    )
    .unwrap_or_else(|_| panic!("the model did not load"));
    let mut time = |shape: bool| {
        let mut ms: Vec<f64> = (0..n)
            .map(|i| {
                let s = [i as f32 * 0.01 + 0.01];
                let t = std::time::Instant::now();
                let (a, b): (&[f32], &[f32]) = if shape { (&s, &[]) } else { (&[], &s) };
                v.set_sigmas(a, &[], b).unwrap_or_else(|_| panic!("update failed"));
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        ms.sort_by(f64::total_cmp);
        ms[n / 2]
    };
    let (shape, texture) = (time(true), time(false));
    println!("{{\"vertices\": {vertices}, \"shape_ms\": {shape:.3}, \"texture_ms\": {texture:.3}}}");
}
