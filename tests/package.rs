//! The Python package `findfoot` (python/; `make python` installs it into the test venv),
//! driven from Python as its users drive it: on the same inputs as the tools, it gives what
//! the tools give (tests/python/package_api.py); its meshes read whole in trimesh and
//! pymeshlab and theirs in it; bad input raises a clear error of the right type
//! (tests/python/package_io.py).

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::util::{bin, json, ok, python, repo, run, run_python, tempdir, with_model};

/// The venv's interpreter when findfoot imports in it; `None`, with a message, when it
/// does not (a failure under CI, which installs it first).
fn package() -> Option<PathBuf> {
    let py = python()?;
    let o =
        Command::new(&py).args(["-c", "import findfoot"]).current_dir(repo()).output().expect("spawn python");
    if o.status.success() {
        return Some(py);
    }
    let why = String::from_utf8_lossy(&o.stderr);
    if std::env::var_os("CI").is_some() {
        panic!("CI is set but findfoot does not import in {} (run `make python`): {why}", py.display());
    }
    eprintln!("skipped: findfoot is not installed in {} (run `make python`)", py.display());
    None
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} missing or not a number in {v}"))
}

/// Resampling, slicing, registration, evaluation and measurement through findfoot equal
/// the tools' results on the same files: meshes to float32 rounding (1e-6 m), the same
/// faces, vertex maps and cap masks, registration parameters to 1e-5, every number of
/// find-eval's and find-measure's JSON to 1e-6 (the same library, the same seeds).
#[test]
fn package_gives_what_the_tools_give() {
    let Some(py) = package() else { return };
    let dir = tempdir();
    let d = dir.path();
    ok(run(bin("find-shapes").args(["foot", "-n", "20000", "-o"]).arg(d.join("foot.ply"))));
    ok(run(bin("find-template-resample")
        .arg(d.join("foot.ply"))
        .args(["--faces", "3000", "-q", "--map"])
        .arg(d.join("map.npy"))
        .arg("-o")
        .arg(d.join("resampled.ply"))));
    ok(run(bin("find-shapes").args(["scan", "-n", "20000", "--seed", "4", "-o"]).arg(d.join("scan.ply"))));
    ok(run(bin("find-slice")
        .arg(d.join("scan.ply"))
        .args(["-q", "--sidecars", "--transform"])
        .arg(d.join("sliced-T.npy"))
        .arg("-o")
        .arg(d.join("sliced.ply"))));
    // A registration target: the resampled foot moved, turned and stretched.
    let template = find::io::read_mesh(&d.join("resampled.ply")).unwrap();
    let truth = find::register::Params {
        translation: glam::DVec3::new(0.03, -0.02, 0.01),
        rotation: glam::DVec3::new(0.1, -0.2, 0.4),
        scale: glam::DVec3::new(1.05, 0.95, 1.1),
    };
    let target = truth.apply_mesh(find::register::Convention::RowVector, &template);
    find::io::write_mesh(&d.join("template.ply"), &template).unwrap();
    find::io::write_mesh(&d.join("target.ply"), &target).unwrap();
    ok(run(bin("find-register")
        .arg("-t")
        .arg(d.join("template.ply"))
        .arg("-s")
        .arg(d.join("target.ply"))
        .args(["--seed", "3", "-q", "--registered"])
        .arg(d.join("registered.ply"))
        .arg("-o")
        .arg(d.join("params.npy"))));
    // SGD with no rate given: the tool's and the package's default rate is SGD's own.
    ok(run(bin("find-register")
        .arg("-t")
        .arg(d.join("template.ply"))
        .arg("-s")
        .arg(d.join("target.ply"))
        .args(["--seed", "3", "-q", "--optimiser", "sgd", "--steps", "60", "--max-distance-mm", "1000", "-o"])
        .arg(d.join("params-sgd.npy"))));
    let o = run(bin("find-eval")
        .arg(d.join("registered.ply"))
        .arg(d.join("target.ply"))
        .args(["--json", "--views", "4"]));
    ok(o.clone());
    std::fs::write(d.join("eval.json"), &o.stdout).unwrap();
    let o = run(bin("find-measure").arg(d.join("sliced.ply")).arg("--json"));
    ok(o.clone());
    std::fs::write(d.join("measure.json"), &o.stdout).unwrap();

    let r = json(&run_python(&py, "package_api.py", &[&"tools", &d]));
    eprintln!("{r}");
    for key in ["resample_vertices_m", "slice_vertices_m", "register_mesh_m"] {
        let v = f(&r, key);
        assert!((0.0..1e-6).contains(&v), "{key}: {v} (-1: other faces)");
    }
    assert_eq!(r["resample_map_faces_equal"], true);
    assert!(f(&r, "resample_map_bary") < 1e-6);
    assert!(f(&r, "resample_map_closest_gap_m") < 1e-6, "the map names the closest input point");
    assert!(f(&r, "resample_map_distance_m") < 1e-3, "the decimated foot lies on the input to 1 mm");
    assert!(f(&r, "resample_cap_faces") > 0.0, "the cap mask is carried across");
    assert_eq!(r["slice_cap_equal"], true);
    assert!(f(&r, "slice_matrix_m") < 1e-5, "the matrix maps the scan onto the sliced mesh");
    assert!(f(&r, "slice_info_gap") < 1e-9, "Sliced.info is find-slice's sidecar: {}", r["slice_info_keys"]);
    assert!(f(&r, "register_params") < 1e-5);
    assert!(f(&r, "register_sgd_params") < 1e-5, "optimiser=\"sgd\" takes SGD's rate, as the tool does");
    // Point-to-surface (the sample-to-sample chamfer_mm is ~1.5 mm of sample spacing here).
    assert!(f(&r, "evaluate_chamfer_mm") < 0.5, "the registration finds the moved foot");
    assert!(f(&r, "apply_registration_m") < 1e-6);
    for what in ["evaluate", "measure"] {
        assert!(f(&r, &format!("{what}_gap")) < 1e-6, "{what}: {r}");
        assert_eq!(r[format!("{what}_keys")], serde_json::json!([]), "{what}: keys differ");
    }
    assert!((200.0..300.0).contains(&f(&r, "measure_foot_length_mm")));
    // scale_to_foot_length undoes an unknown scale: the length to 0.1 mm, the breadth with
    // it (0.5 mm), the factor within 1 % of 1/3.7.
    assert!(f(&r, "scaled_length_gap_mm") < 0.1, "{r}");
    assert!(f(&r, "scaled_breadth_gap_mm") < 0.5, "{r}");
    assert!((f(&r, "scaled_factor") - 1.0).abs() < 0.01, "{r}");
}

/// With the official demo network: `Model.sample` at the mean, explicit and σ-offset codes
/// equals find-train sample; `fit_scan` and `fit_images` equal find-fit scan / images with
/// the same options (codes to 1e-5, meshes to 1e-5 m — one library, one seed, run
/// through different doors), and the camera list as Python objects with bool masks gives
/// the same image fit as the camera file with 8-bit masks.
#[test]
fn package_samples_and_fits_the_official_network_as_the_tools_do() {
    let Some(py) = package() else { return };
    let dir = tempdir();
    let d = dir.path();
    let Some((model, template)) = crate::util::demo_model(d) else { return };
    std::fs::copy(&template, d.join("template.obj")).unwrap();
    let sample = |extra: &[&str], out: &str| {
        ok(run(with_model("find-train", "sample", &model, &template)
            .args(extra)
            .args(["-q", "-o"])
            .arg(d.join(out))));
    };
    sample(&["--mean"], "mean.ply");
    sample(&["--shape-sigma", "1.5,-1,0.5"], "sigma.ply");
    let (scan, _) = crate::fit::target(d, &model, &template);
    assert_eq!(scan, d.join("scan.ply"));
    ok(run(with_model("find-fit", "scan", &model, &template)
        .arg("--scan")
        .arg(&scan)
        .args(["--steps", "30", "--samples", "1000", "--register-steps", "60", "-q", "-o"])
        .arg(d.join("fit-scan"))));
    let (cams, masks) = crate::fit::silhouettes(d, "v2", &scan, 2, 3);
    std::fs::rename(&cams, d.join("cams.json")).unwrap();
    std::fs::rename(&masks, d.join("masks")).unwrap();
    ok(run(with_model("find-fit", "images", &model, &template)
        .arg("--cameras")
        .arg(d.join("cams.json"))
        .arg("--masks")
        .arg(d.join("masks"))
        .args(["--steps", "12", "--register-steps", "8", "--starts", "2", "-q", "-o"])
        .arg(d.join("fit-images"))));

    let r = json(&run_python(&py, "package_api.py", &[&"model", &d]));
    eprintln!("{r}");
    assert_eq!(r["code_sizes"], serde_json::json!({"shape": 100, "pose": 100, "texture": 100}));
    for key in ["sample_mean_m", "sample_sigma_m", "fit_scan_mesh_m", "fit_images_mesh_m"] {
        let v = f(&r, key);
        assert!((0.0..1e-5).contains(&v), "{key}: {v} (-1: other faces)");
    }
    assert!(f(&r, "sample_explicit_m") < 1e-7);
    for key in ["fit_scan_shape", "fit_scan_registration", "fit_images_shape", "fit_images_registration"] {
        assert!(f(&r, key) < 1e-5, "{key}: {}", f(&r, key));
    }
    assert!(f(&r, "fit_scan_fitted_mm") < 5.0, "the scan fit lands on the scan");
    assert_eq!(f(&r, "fit_scan_log_rows"), 30.0);
    // Progress: the registration, then the codes step by step to 30 of 30, never backwards;
    // the image fit's search, then its steps to the last; a callback's exception raised.
    let calls = |key: &str| -> Vec<(String, u64, u64)> {
        r[key]
            .as_array()
            .unwrap_or_else(|| panic!("{key}: {r}"))
            .iter()
            .map(|c| (c[0].as_str().unwrap().to_string(), c[1].as_u64().unwrap(), c[2].as_u64().unwrap()))
            .collect()
    };
    let scan = calls("fit_scan_progress");
    assert_eq!(scan[..2], [("register".into(), 0, 1), ("register".into(), 1, 1)], "{scan:?}");
    assert_eq!(scan.last(), Some(&("codes".to_string(), 30, 30)), "{scan:?}");
    assert!(scan[2..].windows(2).all(|w| w[0].0 == "codes" && w[0].1 <= w[1].1 && w[0].2 == 30), "{scan:?}");
    let images = calls("fit_images_progress");
    assert_eq!(images.first(), Some(&("search".to_string(), 1, 1)), "{images:?}");
    let (stage, done, total) = images.last().unwrap().clone();
    assert!(stage == "fit" && done == total && total >= 12, "{images:?}");
    assert!(images[1..].windows(2).all(|w| w[0].1 <= w[1].1 && w[0].2 == total), "{images:?}");
    assert_eq!(r["progress_raise"], "stopped at search 1/1", "{r}");
    assert_eq!(r["fit_images_iou"], r["fit_images_cli_iou"]);
    assert_eq!(r["fit_images_silhouettes"], r["fit_images_cameras"]);
    assert!(f(&r, "fit_images_list_shape") < 1e-9);
    // The image size's schedule by keyword, refused in its own name.
    let bad = r["fit_images_bad_coarse"].as_str().unwrap();
    assert!(bad.contains("coarse must be auto") && !bad.contains("--"), "{bad}");
}

/// Meshes built in numpy keep everything through findfoot's writers as trimesh and
/// pymeshlab read them (positions to float32 rounding, colours exact, the cap mask in
/// trimesh's raw PLY and in the sidecar, keypoints), theirs read in findfoot, in files and
/// as bytes; pickling keeps every attribute and the texture; to_trimesh/from_trimesh keep
/// colours, masks and keypoints; a long call lets other Python threads run; millimetres are refused
/// with the fix and read with units="mm"; attribute problems warn (or raise with
/// strict=True); bad input raises FindError (a ValueError) or the OSError the system
/// names, with messages naming the argument or file, and leaves no temporary files.
#[test]
fn package_meshes_round_trip_and_bad_input_raises_clear_errors() {
    let Some(py) = package() else { return };
    let dir = tempdir();
    let r = json(&run_python(&py, "package_io.py", &[&dir.path()]));
    eprintln!("{r}");
    for key in [
        "ply_trimesh_vertices",
        "ply_pymeshlab_vertices",
        "ply_back_vertices",
        "ascii_back_vertices",
        "obj_trimesh_vertices",
        "meshlab_ply_vertices",
        "from_trimesh_vertices",
        "bytes_trimesh_vertices",
    ] {
        assert!(f(&r, key) < 1e-7, "{key}: {}", f(&r, key));
    }
    for key in ["ply_back_normals", "ply_back_weight", "colors_float_gap"] {
        assert!(f(&r, key) < 1e-6, "{key}");
    }
    for key in [
        "area_gap",
        "volume_gap",
        "stl_trimesh_area_gap",
        "to_trimesh_volume_gap",
        "mm_read_area_gap",
        "bytes_from_trimesh_area_gap",
    ] {
        assert!(f(&r, key) < 1e-7, "{key}: {}", f(&r, key));
    }
    for ext in ["ply", "obj", "stl"] {
        assert_eq!(f(&r, &format!("trimesh_{ext}_vertices")), 642.0, "{ext} from trimesh");
        assert!(f(&r, &format!("trimesh_{ext}_area_gap")) < 1e-7);
    }
    for key in [
        "ply_trimesh_faces_equal",
        "ply_trimesh_colours_equal",
        "ply_trimesh_cap_equal",
        "sidecar_cap_equal",
        "ply_back_colours_equal",
        "ply_back_cap_equal",
        "ply_back_part_equal",
        "obj_trimesh_faces_equal",
        "to_trimesh_colours_equal",
        "from_trimesh_cap_equal",
        "pickle_ico_equal",
        "pickle_foot_equal",
    ] {
        assert_eq!(r[key], true, "{key}");
    }
    assert_eq!(f(&r, "ply_pymeshlab_colours"), 0.0);
    assert_eq!(r["ply_back_part_dtype"], "int32");
    assert_eq!(r["from_trimesh_stl_attributes"], serde_json::json!([]), "trimesh's `stl` word is left out");
    assert_eq!(r["dir_beyond_all"], serde_json::json!([]), "dir(findfoot) is the API");
    let kp = serde_json::json!({"big toe": 3, "heel": 40});
    for key in ["ply_back_keypoints", "to_trimesh_keypoints", "from_trimesh_keypoints"] {
        assert_eq!(r[key], kp, "{key}");
    }
    assert!(f(&r, "resample_seconds") > 0.1, "the call is long enough to see the thread");
    assert!(f(&r, "counted_during_resample") > 10.0, "resample holds the interpreter: {r}");
    assert_eq!(r["written"], serde_json::json!(["ico.cap.npy", "ico.keypoints.csv", "ico.ply"]));
    assert_eq!(r["folder"], r["written"], "nothing else (no temporary files) in the folder");
    assert_eq!(r["faces_dtype"], "int64");
    assert_eq!(r["vertices_dtype"], "float64");
    assert_eq!(f(&r, "stl_trimesh_faces"), 1280.0);
    assert!(r["ascii_header"].as_str().unwrap().starts_with("ply\nformat ascii"));
    assert!((f(&r, "mm_read_extent_m") - 0.2).abs() < 1e-3, "millimetres read into metres");

    let error = |e: &serde_json::Value, ty: &str, words: &[&str]| {
        assert_eq!(e["type"], ty, "{e}");
        let m = e["message"].as_str().unwrap();
        for w in words {
            assert!(m.contains(w), "'{w}' not in '{m}'");
        }
        assert!(!m.contains("--"), "a tool's flag in a Python message: {m}");
    };
    error(&r["mm_refused"], "FindError", &["mm.stl", "millimetres", "units=mm"]);
    assert!(r["mm_refused"]["mro"].as_array().unwrap().contains(&serde_json::json!("ValueError")));
    error(&r["mm_slice_refused"], "FindError", &["millimetres"]);
    error(&r["units_measure_refused"], "FindError", &["units=mm"]);
    assert!(f(&r, "units_measure_gap_mm") < 1e-6, "a millimetre foot measured with units=mm");
    assert!((0.0..1e-6).contains(&f(&r, "units_slice_gap_m")), "a millimetre scan sliced with units=mm");
    assert_eq!(r["in_metres_keeps"], true);
    assert_eq!(f(&r, "lenient_faces"), 1.0);
    let w = &r["lenient_warnings"];
    assert_eq!(w.as_array().unwrap().len(), 1, "{w}");
    assert_eq!(w[0][0], "UserWarning");
    assert!(w[0][1].as_str().unwrap().contains("missing.mtl"), "{w}");
    error(&r["strict_error"], "FileNotFoundError", &["missing.mtl"]);
    let e = &r["errors"];
    error(&e["missing_file"], "FileNotFoundError", &["nope.ply"]);
    error(&e["unknown_extension"], "FindError", &["ico.xyz", "format="]);
    error(&e["garbage"], "FindError", &["garbage.ply", "PLY"]);
    error(&e["face_index"], "FindError", &["faces", "vertex 642"]);
    error(&e["float_faces"], "FindError", &["integer"]);
    error(&e["vertex_shape"], "FindError", &["(N, 3)"]);
    error(&e["nan_vertex"], "FindError", &["row 5", "not finite"]);
    error(&e["colour_range"], "FindError", &["[0, 1]"]);
    error(&e["colour_rows"], "FindError", &["(642, 3)"]);
    error(&e["mask_length"], "FindError", &["cap", "(1280,)"]);
    error(&e["no_mask"], "KeyError", &["sole"]);
    error(&e["keypoint_range"], "FindError", &["heel", "642"]);
    error(&e["no_folder"], "FileNotFoundError", &["missing", "does not exist"]);
    error(&e["ascii_obj"], "FindError", &["PLY"]);
    error(&e["resample_no_target"], "FindError", &["faces="]);
    error(&e["resample_method"], "FindError", &["magic"]);
    error(&e["slice_closed"], "FindError", &["not a foot", "plane=(point, normal)"]);
    error(&e["register_far"], "FindError", &["scan", "metres"]);
    error(&e["register_warmup"], "FindError", &["warmup", "1.5"]);
    // The library's option checks, as the tools run them, named by the keyword.
    error(&e["register_candidates"], "FindError", &["init_candidates must be at least 1"]);
    error(&e["register_old_name"], "FindError", &["init_candidates must be at least 1"]);
    assert_eq!(
        r["old_name_warnings"],
        serde_json::json!([
            "candidates= is now init_candidates= (the tool's flag's name); candidates= will be removed"
        ]),
        "{r}"
    );
    error(&e["slice_tolerance"], "FindError", &["tolerance must be a non-negative number", "-1"]);
    error(&e["model_missing"], "FindError", &["no-model", "find-train"]);
    assert_eq!(r["folder_after_errors"], serde_json::json!([]), "no temporary files left");
}

/// The package's example in docs/python.md runs as written (on the built-in data: a
/// procedural scan, the procedural foot as template) and prints what it says.
#[test]
fn package_manual_example_runs() {
    let Some(py) = package() else { return };
    let dir = tempdir();
    let doc = std::fs::read_to_string(repo().join("docs/python.md")).unwrap();
    let start = doc.find("```python\n# example").expect("docs/python.md has the example");
    let body = &doc[start + "```python\n".len()..];
    let script = &body[..body.find("```").unwrap()];
    let file: &Path = &dir.path().join("example.py");
    std::fs::write(file, script).unwrap();
    let o = Command::new(&py).arg(file).current_dir(dir.path()).output().expect("spawn python");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("foot length"), "{text}");
    assert!(dir.path().join("out/sliced.ply").is_file());
}

/// Every keyword of `register` (`find-register`), `Model.fit_scan` (`find-fit scan`) and
/// `Model.fit_images` (`find-fit images`) is a flag of its tool by name (`-` → `_`), but for
/// the few the package alone has (listed below, each with why), and each whose default
/// `--help` shows has the same value there. Both read the library's defaults (the package
/// through `defaults()`); this holds the two readings together, through the installed
/// package's signatures and the binaries' help, so the names cannot drift.
#[test]
fn package_keywords_are_the_tools_flags_with_their_defaults() {
    let Some(py) = package() else { return };
    // The function, the tool's command line, the keywords without a flag of their name, and
    // how many defaults must at least be compared.
    type Case<'a> = (&'a str, &'a [&'a str], &'a [&'a str], usize);
    // progress: a callback (the tools draw their own bar); candidates, start,
    // max_mean_distance, smooth, partial, lr_codes, start: the old names of init_candidates,
    // params, max_distance_mm, weight_smooth, whole (its opposite), lr and registration,
    // still taken with a warning. A bool keyword `x`
    // is the flag `--no-x` when that is the tool's (`init`, `--no-init`).
    let cases: [Case; 3] = [
        ("findfoot.register", &["find-register"], &["candidates", "start", "max_mean_distance"], 9),
        ("findfoot.Model.fit_scan", &["find-fit", "scan"], &["progress", "smooth", "partial"], 11),
        ("findfoot.Model.fit_images", &["find-fit", "images"], &["progress", "lr_codes", "start"], 10),
    ];
    for (function, tool, package_only, at_least) in cases {
        let script = format!(
            "import findfoot, inspect, json; print(json.dumps({{k: (None if p.default is inspect.Parameter.empty \
             else [p.default]) for k, p in inspect.signature({function}).parameters.items() \
             if p.kind == p.KEYWORD_ONLY}}))"
        );
        let o = Command::new(&py).args(["-c", &script]).current_dir(repo()).output().expect("spawn python");
        ok(o.clone());
        let package = json(String::from_utf8_lossy(&o.stdout).trim());
        let help = run(bin(tool[0]).args(&tool[1..]).arg("--help"));
        let mut flags = std::collections::HashSet::new();
        let mut defaults = std::collections::HashMap::new();
        let mut flag = None;
        for line in String::from_utf8_lossy(&help.stdout).lines() {
            let t = line.trim_start();
            if let Some(long) = t.strip_prefix("--").or_else(|| t.split_once(", --").map(|(_, l)| l)) {
                flag = long.split([' ', '<']).next().map(str::to_string);
                flags.extend(flag.clone());
            } else if let (Some(d), Some(f)) =
                (t.strip_prefix("[default: ").and_then(|d| d.strip_suffix(']')), &flag)
            {
                defaults.insert(f.clone(), d.to_string());
            }
        }
        let keywords = package.as_object().unwrap();
        assert!(keywords.len() >= at_least, "{function}: only {} keywords read", keywords.len());
        let unknown: Vec<&String> = keywords
            .keys()
            .filter(|k| {
                let name = k.trim_end_matches('_').replace('_', "-");
                let negated = keywords[k.as_str()].get(0).is_some_and(|v| v.is_boolean())
                    && flags.contains(&format!("no-{name}"));
                !(flags.contains(&name) || negated || package_only.contains(&k.as_str()))
            })
            .collect();
        assert!(
            unknown.is_empty(),
            "{function}: keywords with no flag of their name in {tool:?}: {unknown:?}"
        );
        for k in package_only {
            assert!(keywords.contains_key(*k), "{function}: the listed {k} is not a keyword any more");
        }
        let mut compared = Vec::new();
        for (key, value) in keywords {
            let name = key.trim_end_matches('_').replace('_', "-");
            let (Some(given), Some(value)) = (defaults.get(&name), value.get(0)) else { continue };
            match value {
                serde_json::Value::Number(n) => {
                    let (p, t) = (n.as_f64().unwrap(), given.parse::<f64>().unwrap());
                    assert!(
                        (p - t).abs() <= 1e-12 * t.abs(),
                        "{function}: {key}={p} in the package, --{name} {t} in {tool:?}"
                    );
                }
                serde_json::Value::String(s) => {
                    assert_eq!(s, given, "{function}: {key} in the package, --{name} in {tool:?}")
                }
                other => panic!("{function}: {key}: a default {other} with a flag default {given}"),
            }
            compared.push(key.clone());
        }
        assert!(
            compared.len() >= at_least,
            "{function}: only {compared:?} compared: the help's defaults were not read ({defaults:?})"
        );
    }
}
