//! The browser viewer in a real browser: `find-view build` of the official network, `find-view
//! serve`, and headless Chromium (Debian's `chromium`, driven by puppeteer-core from
//! web/package-lock.json) moving sliders with the mouse and opening files the way a person
//! does (web/test/browser.mjs). What the page computes is checked against the command-line
//! tools; what it draws against the screenshot's pixels.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use crate::util;

/// The page, node with puppeteer-core and Chromium; `None`, with a message, when one is
/// missing (`make web-page` builds the page; `make test` does it first, and installs
/// Chromium with the other system packages). Under CI a missing piece is a failure.
fn browser_setup() -> Option<(PathBuf, PathBuf)> {
    let page = std::env::var_os("FIND_WEB_PAGE")
        .map(PathBuf::from)
        .unwrap_or_else(|| util::repo().join("target/web/page"));
    let chromium =
        std::env::var_os("CHROMIUM").map(PathBuf::from).unwrap_or_else(|| "/usr/bin/chromium".into());
    let node_ok = Command::new("node").arg("--version").output().is_ok_and(|o| o.status.success());
    let missing = [
        (
            !page.join("pkg/find_web_bg.wasm").is_file(),
            format!("the page ({}; make web-page)", page.display()),
        ),
        (!node_ok, "node".to_string()),
        (
            !util::repo().join("web/node_modules/puppeteer-core").is_dir(),
            "web/node_modules (make web-page runs npm ci)".to_string(),
        ),
        (!chromium.is_file(), format!("Chromium ({}; apt-get install chromium)", chromium.display())),
    ];
    let missing: Vec<&str> = missing.iter().filter(|(m, _)| *m).map(|(_, w)| w.as_str()).collect();
    if missing.is_empty() {
        return Some((page, chromium));
    }
    let why = format!("the browser test needs {}", missing.join(", "));
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but {why}");
    }
    eprintln!("skipped: {why}");
    None
}

/// `find-view serve DIR --port 0`, and the address it prints.
struct Server(Child, String);

impl Server {
    fn start(dir: &Path) -> Server {
        let mut child = util::bin("find-view")
            .args(["serve", "--port", "0", "-q"])
            .arg(dir)
            .stdout(Stdio::piped())
            .spawn()
            .expect("start find-view serve");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        assert!(line.starts_with("http://127.0.0.1:"), "find-view serve printed {line:?}");
        Server(child, line.trim().to_string())
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().unwrap()).collect()
}

fn sigma_arg(v: &serde_json::Value) -> String {
    floats(v).iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(",")
}

/// The largest |a − b| over two flat arrays of the same length.
fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// The fraction of the canvas's pixels in `png` that are not its background (#eef0f2).
fn foot_pixels(png: &Path, canvas: &serde_json::Value) -> f64 {
    let img = image::open(png).unwrap().to_rgb8();
    let (x0, y0) = (canvas["x"].as_f64().unwrap() as u32, canvas["y"].as_f64().unwrap() as u32);
    let (w, h) = (canvas["width"].as_f64().unwrap() as u32, canvas["height"].as_f64().unwrap() as u32);
    let mut n = 0;
    for y in y0..(y0 + h).min(img.height()) {
        for x in x0..(x0 + w).min(img.width()) {
            let p = img.get_pixel(x, y).0;
            let d = (p[0] as i32 - 0xee).abs() + (p[1] as i32 - 0xf0).abs() + (p[2] as i32 - 0xf2).abs();
            n += (d > 40) as u32;
        }
    }
    n as f64 / (w * h) as f64
}

/// `find-view` on bad input, before any work and with nothing written: a page folder that
/// is not a built page (exit 1, naming `make web-page`), an output inside the page or the
/// model folder (exit 2, naming the flag), a model folder that does not exist (exit 1), a
/// folder to serve without index.html (exit 1). No browser needed.
#[test]
fn find_view_refuses_bad_input_and_writes_nothing() {
    let d = util::tempdir();
    let dir = d.path();
    let (page, model) = (dir.join("page"), dir.join("model"));
    for f in ["index.html", "app.js", "pkg/find_web_bg.wasm", "three/three.module.js"] {
        std::fs::create_dir_all(page.join(f).parent().unwrap()).unwrap();
        std::fs::write(page.join(f), "x").unwrap();
    }
    std::fs::create_dir(&model).unwrap();
    let build = |page: &Path, out: &Path, model: &Path| {
        let mut c = util::bin("find-view");
        c.args(["build", "--model"]).arg(model).arg("--page").arg(page).arg("-o").arg(out);
        util::run(&mut c)
    };
    let listing = |p: &Path| {
        let mut v: Vec<_> = walk(p);
        v.sort();
        v
    };
    fn walk(p: &Path) -> Vec<PathBuf> {
        std::fs::read_dir(p)
            .unwrap()
            .flat_map(|e| {
                let p = e.unwrap().path();
                if p.is_dir() {
                    walk(&p).into_iter().chain([p]).collect()
                } else {
                    vec![p]
                }
            })
            .collect()
    }
    let before = listing(dir);
    let cases: [(&Path, PathBuf, &Path, i32, &[&str]); 4] = [
        (&dir.join("nopage"), dir.join("site"), &model, 1, &["the page has no index.html", "make web-page"]),
        (&page, page.join("site"), &model, 2, &["lies in --page", "its own input"]),
        (&page, model.join("site"), &model, 2, &["lies in --model"]),
        (&page, dir.join("site"), &dir.join("missing"), 1, &["the model folder does not exist"]),
    ];
    for (p, out, m, code, needles) in cases {
        let o = build(p, &out, m);
        let err = util::stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{err}");
        assert!(err.starts_with("find-view: ") && needles.iter().all(|n| err.contains(n)), "{err}");
        assert_eq!(listing(dir), before, "{err}: something was written");
    }
    let o = util::run(util::bin("find-view").args(["serve", "--port", "0"]).arg(&model));
    assert_eq!(o.status.code(), Some(1), "{}", util::stderr(&o));
    assert!(util::stderr(&o).contains("no index.html"), "{}", util::stderr(&o));
}

/// The page on the official network (the demo's 1,002-vertex template): (a) its vertices at
/// load and after three sliders were dragged with the mouse equal `find-train sample` at the
/// same σ offsets within 1e-5 m, its colours within 1/255 (PLY bytes); (b) the screenshot
/// shows the foot (2–70 % of the canvas not background); (c) a fit, its find-eval errors PLY
/// and its find-measure JSON opened through the file input: each listed, the measurement
/// table equal to the JSON, the error's mean as find-eval's `error_mm`, the colour bar
/// shown; a broken PLY gives a message naming the file and the foot stays drawn. The page
/// weighs at most 10 MB. The update rates while dragging are printed, not asserted.
#[test]
fn browser_viewer_matches_the_cli_and_shows_fits_and_bad_files() {
    let Some(data) = util::shared_data() else { return };
    let Some((page, chromium)) = browser_setup() else { return };
    let d = util::tempdir();
    let dir = d.path();
    let (onnx, template) =
        (data.join("find-demo-model/model.onnx"), data.join("find-demo-model/template.obj"));
    let model = dir.join("model");
    util::run_ok(
        util::bin("find-train").arg("import-onnx").arg(&onnx).arg("-t").arg(&template).arg("-o").arg(&model),
    );
    let site = dir.join("site");
    util::run_ok(
        util::bin("find-view")
            .args(["build", "--model"])
            .arg(&model)
            .arg("--page")
            .arg(&page)
            .arg("-o")
            .arg(&site),
    );
    let bytes = find::io::site::tree_size(&site).unwrap();
    assert!(bytes <= 10_000_000, "the page weighs {bytes} bytes");

    // A fit to open, its measurements and its errors against the mean foot.
    let sample = |args: &[&str], out: &Path| {
        let mut c = util::bin("find-train");
        c.args(["sample", "-q", "--model"])
            .arg(&model)
            .arg("-t")
            .arg(&template)
            .args(args)
            .arg("-o")
            .arg(out);
        util::run_ok(&mut c);
        find::io::read_mesh(out).unwrap()
    };
    let (fit, mean) = (dir.join("fit.ply"), dir.join("mean.ply"));
    sample(&["--shape-sigma", "1.5,-1", "--pose-example", "3"], &fit);
    let mean_mesh = sample(&["--mean"], &mean);
    let measured = util::run_ok(util::bin("find-measure").arg(&fit).arg("--json"));
    let fit_json = dir.join("fit.json");
    std::fs::write(&fit_json, &measured.stdout).unwrap();
    let errors = dir.join("errors.ply");
    util::run_ok(util::bin("find-eval").arg(&fit).arg(&mean).arg("--errors-ply").arg(&errors).arg("-q"));
    let broken = dir.join("broken.ply");
    // Cut off in its second vertex.
    let header =
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
    std::fs::write(
        &broken,
        format!("{header}element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0\n"),
    )
    .unwrap();

    // A scan fit's folder as make fit-scans leaves it (find-fit scan, then find-measure of
    // the canonical fit), opened with the scan it was fitted to: a short fit, the viewer
    // being what is tested.
    let scan = dir.join("scan.ply");
    util::run_ok(util::bin("find-shapes").args(["scan", "--faces", "6000", "--seed", "5", "-o"]).arg(&scan));
    let fit_dir = dir.join("fit");
    util::run_ok(
        util::bin("find-fit")
            .args(["scan", "-q", "--steps", "20", "--register-steps", "100", "--model"])
            .arg(&model)
            .arg("--template")
            .arg(&template)
            .arg("--scan")
            .arg(&scan)
            .arg("-o")
            .arg(&fit_dir),
    );
    let fit_measured = util::run_ok(util::bin("find-measure").arg(fit_dir.join("fit-canonical.ply")).args([
        "--frame",
        "canonical",
        "--json",
    ]));
    std::fs::write(fit_dir.join("measurements.json"), &fit_measured.stdout).unwrap();
    let mut fit_files: Vec<String> =
        std::fs::read_dir(&fit_dir).unwrap().map(|e| e.unwrap().path().display().to_string()).collect();
    fit_files.sort();
    fit_files.push(scan.display().to_string());

    let server = Server::start(&site);
    let out = dir.join("browser");
    let files = [&fit, &errors, &fit_json].map(|p| p.display().to_string()).join(",");
    // The page's own waits give up after 3 minutes each, with where it was; this bounds a hang.
    let o = util::run_guarded(
        Command::new("node")
            .arg(util::repo().join("web/test/browser.mjs"))
            .arg(&server.1)
            .arg(&out)
            .args(["--open", &files, "--bad"])
            .arg(&broken)
            .args(["--fit", &fit_files.join(",")])
            .env("CHROMIUM", &chromium),
        std::time::Duration::from_secs(900),
    );
    drop(server);
    let text = std::fs::read_to_string(out.join("result.json"))
        .unwrap_or_else(|e| panic!("no result.json ({e}); node said {}", util::stderr(&o)));
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(o.status.success() && r["errors"].as_array().unwrap().is_empty(), "the page failed: {text}");
    assert!(r["console"].as_array().unwrap().is_empty(), "the page logged: {}", r["console"]);
    assert!(r["status"].as_str().unwrap().starts_with("1002 vertices, 2000 triangles"), "{}", r["status"]);

    // (a) The numbers: at load, the mean; after the drags, the sliders' σ offsets.
    let flat =
        |m: &find::Mesh| m.positions.iter().flat_map(|p| p.to_array()).map(f64::from).collect::<Vec<_>>();
    let at_load = max_diff(&floats(&r["mean_positions"]), &flat(&mean_mesh));
    assert!(at_load <= 1e-5, "the page's mean foot is {at_load} m from find-train sample --mean");
    let s = &r["state"];
    assert_eq!(s["sigmas"], s["shown"], "the mesh shown is not the sliders'");
    for kind in ["shape", "pose", "texture"] {
        assert!(
            floats(&s["sigmas"][kind]).iter().any(|&v| v.abs() > 0.3),
            "the {kind} slider did not move: {s}"
        );
    }
    let moved = sample(
        &[
            "--shape-sigma",
            &sigma_arg(&s["sigmas"]["shape"]),
            "--pose-sigma",
            &sigma_arg(&s["sigmas"]["pose"]),
            "--texture-sigma",
            &sigma_arg(&s["sigmas"]["texture"]),
        ],
        &dir.join("moved.ply"),
    );
    let dp = max_diff(&floats(&s["positions"]), &flat(&moved));
    assert!(dp <= 1e-5, "after the drags the page's foot is {dp} m from find-train sample's");
    let cli_colours: Vec<f64> =
        moved.colors.as_ref().unwrap().iter().flat_map(|c| c.to_array()).map(f64::from).collect();
    let dc = max_diff(&floats(&s["colours"]), &cli_colours);
    assert!(dc <= 1.0 / 255.0 + 1e-6, "the page's colours are {dc} from find-train sample's PLY colours");

    // (b) The foot is drawn.
    let shown = foot_pixels(&out.join("model.png"), &r["canvas"]);
    assert!((0.02..0.7).contains(&shown), "{:.1} % of the canvas is not background", shown * 100.0);

    // (c) Opened files: listed, measured, coloured; the broken one named.
    let opened = &r["opened"];
    for f in opened["files"].as_array().unwrap() {
        assert_eq!(f["ok"], true, "{f}");
    }
    assert_eq!(opened["message"], "", "{opened}");
    let m: serde_json::Value = serde_json::from_slice(&measured.stdout).unwrap();
    for key in ["foot_length_mm", "ball_girth_mm", "instep_girth_mm", "ball_breadth_mm", "heel_breadth_mm"] {
        let want = format!("{:.1}", m[key].as_f64().unwrap());
        assert_eq!(opened["table"][key].as_str(), Some(want.as_str()), "{key}: {}", opened["table"]);
    }
    assert_eq!(
        opened["table"]["EU"].as_str(),
        Some(m["sizes"]["eu"].to_string().as_str()),
        "{}",
        opened["table"]
    );
    let e = find::io::read_mesh(&errors).unwrap();
    let a = &e.vertex_attributes["error_mm"];
    let mean_mm = (0..a.values.len()).map(|i| a.values.get_f64(i)).sum::<f64>() / a.values.len() as f64;
    let list: Vec<&str> = opened["list"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(
        list.iter().any(|l| l.contains(&format!("error mean {mean_mm:.2} mm"))),
        "{list:?} (mean {mean_mm})"
    );
    assert!(list.iter().any(|l| l.starts_with("fit.json") && l.contains("landmarks")), "{list:?}");
    assert_eq!(opened["colourbar"], "block");
    let bad = &r["bad"];
    let msg = bad["message"].as_str().unwrap();
    let last = bad["files"].as_array().unwrap().last().unwrap();
    assert!(msg.starts_with("broken.ply: ") && bad["shown"] != "none" && last["ok"] == false, "{bad}");
    let still = foot_pixels(&out.join("bad.png"), &r["canvas"]);
    assert!(still > 0.02, "after the broken file only {:.1} % of the canvas is drawn", still * 100.0);

    // (d) The fit folder: its canonical mesh and measurements shown, its distance listed, the
    // scan placed under it by frame.npy (applied here to the file's vertices).
    let f = &r["fit"];
    assert_eq!(f["message"], "", "{f}");
    let fm: serde_json::Value = serde_json::from_slice(&fit_measured.stdout).unwrap();
    let want = format!("{:.1}", fm["foot_length_mm"].as_f64().unwrap());
    assert_eq!(f["table"]["foot_length_mm"].as_str(), Some(want.as_str()), "{}", f["table"]);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fit_dir.join("report.json")).unwrap()).unwrap();
    let d = &report["mean_surface_distance_mm"];
    let distance = d["refined"].as_f64().or(d["fitted"].as_f64()).unwrap();
    let list: Vec<&str> = f["list"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(
        list.iter().any(|l| l.starts_with("fit/fit-canonical.ply")
            && l.contains(&format!("mean surface distance {distance:.2} mm"))),
        "{list:?}"
    );
    let objects = f["objects"].as_array().unwrap();
    let object =
        |name: &str| objects.iter().find(|o| o["name"] == name).unwrap_or_else(|| panic!("no {name} drawn"));
    let canonical = find::io::read_mesh(&fit_dir.join("fit-canonical.ply")).unwrap();
    let dc = max_diff(&floats(&object("fit/fit-canonical.ply")["positions"]), &flat(&canonical));
    assert!(dc <= 1e-5, "the fit is drawn {dc} m from its file");
    let m = find::io::read_npy(&fit_dir.join("frame.npy")).unwrap().to_f64_vec().unwrap();
    let mut placed = Vec::new();
    for p in find::io::read_mesh(&scan).unwrap().positions {
        let p = [p.x as f64, p.y as f64, p.z as f64];
        placed.extend(
            (0..3).map(|r| m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3]),
        );
    }
    let ds = max_diff(&floats(&object("scan.ply")["positions"]), &placed);
    assert!(ds <= 1e-5, "the scan is drawn {ds} m from where frame.npy puts it");
    assert!(
        list.iter().any(|l| l.starts_with("scan.ply") && l.contains("placed by the fit's frame.npy")),
        "{list:?}"
    );

    for drag in r["drags"].as_array().unwrap() {
        let ms = floats(&drag["eval_ms"]);
        let mut sorted = ms.clone();
        sorted.sort_by(f64::total_cmp);
        eprintln!(
            "web: dragging {}: {:.1} updates/s ({} updates; network median {:.1} ms; {} workers)",
            drag["id"].as_str().unwrap(),
            drag["per_second"].as_f64().unwrap_or(f64::NAN),
            drag["updates"],
            sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN),
            s["workers"]
        );
    }
}
