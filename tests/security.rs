//! Names inside a dataset or an OBJ never make a tool write or read outside its folders:
//! traversal and absolute names in every field of `annotations.json` (through `find-synth
//! --slice` and `find-train train`), and in `mtllib` and `map_Kd` (through every tool that
//! reads a mesh). Each is refused with exit 1 and one line naming the field, and nothing
//! appears anywhere outside the folders the test made.

use crate::util::{bin, run, run_ok, stderr, tempdir};
use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

/// Every path under `root`, relative.
fn tree(root: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap().filter_map(|e| e.ok()) {
            let p = e.path();
            out.insert(p.strip_prefix(root).unwrap().to_path_buf());
            if e.file_type().unwrap().is_dir() {
                stack.push(p);
            }
        }
    }
    out
}

/// A one-scan raw dataset at `base/raw`, with a copy of the scan's files at `base/x.*`,
/// where a hostile `OBJ file` could read them from.
fn dataset(base: &Path) -> (PathBuf, serde_json::Value) {
    let raw = base.join("raw");
    run_ok(
        bin("find-synth")
            .arg("-o")
            .arg(&raw)
            .args(crate::util::one_scan_synth_args(64))
            .args(["--seed", "1"]),
    );
    for ext in ["obj", "mtl", "png"] {
        fs::copy(raw.join("0001/A").join(format!("0001-A.{ext}")), base.join(format!("x.{ext}"))).unwrap();
    }
    let doc: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(raw.join("annotations.json")).unwrap()).unwrap();
    (raw, doc)
}

#[test]
fn hostile_names_in_annotations_are_refused_and_nothing_escapes() {
    let dir = tempdir();
    let base = dir.path();
    let (raw, doc) = dataset(base);
    let template = base.join("template.ply");
    run_ok(bin("find-synth").arg("--template").arg("-o").arg(&template).args(["--faces", "1000", "-q"]));
    let outside = base.join("away");
    fs::create_dir(&outside).unwrap();
    let abs = outside.join("escaped").display().to_string();
    let before = tree(base);
    let mut tried = 0;
    for field in ["Foot ID", "Scan ID", "OBJ file", "MTL file", "PNG file"] {
        for hostile in ["../../escaped", "../../../x.obj", abs.as_str(), "a/b", "..", ""] {
            let mut d = doc.clone();
            d["data"][0][field] = serde_json::json!(hostile);
            fs::write(raw.join("annotations.json"), serde_json::to_string(&d).unwrap()).unwrap();
            let out = base.join("out").join("sliced");
            let model = base.join("out").join("model");
            let runs = [
                ("find-synth", run(bin("find-synth").arg("--slice").arg(&raw).arg("-o").arg(&out).arg("-q"))),
                (
                    "find-train",
                    run(bin("find-train")
                        .arg("train")
                        .arg("--data")
                        .arg(&raw)
                        .arg("--template")
                        .arg(&template)
                        .arg("-o")
                        .arg(&model)
                        .args(["--steps", "1", "-q"])),
                ),
            ];
            for (tool, o) in runs {
                let err = stderr(&o);
                let what = format!("{tool} with \"{field}\": {hostile:?}");
                assert_eq!(o.status.code(), Some(1), "{what}: {err}");
                assert_eq!(err.lines().count(), 1, "{what}: one line expected: {err}");
                assert!(err.starts_with(&format!("{tool}: ")), "{what}: {err}");
                assert!(
                    err.contains(field) && err.contains("entry 0"),
                    "{what}: names no field and entry: {err}"
                );
                assert!(err.contains("annotations.json"), "{what}: names no file: {err}");
                // Nothing new anywhere: not outside, not a half-made output.
                let _ = fs::remove_dir(base.join("out"));
                let now = tree(base);
                let new: Vec<_> = now.difference(&before).collect();
                assert!(new.is_empty(), "{what}: wrote {new:?}");
                tried += 1;
            }
        }
    }
    assert_eq!(tried, 5 * 6 * 2);
    // The good annotations still work, and the sliced entry names the files written.
    fs::write(raw.join("annotations.json"), serde_json::to_string(&doc).unwrap()).unwrap();
    let out = base.join("sliced");
    run_ok(bin("find-synth").arg("--slice").arg(&raw).arg("-o").arg(&out).arg("-q"));
    let sliced: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("annotations.json")).unwrap()).unwrap();
    for key in ["OBJ file", "MTL file", "PNG file"] {
        let name = sliced["data"][0][key].as_str().unwrap();
        assert!(out.join("0001/A").join(name).is_file(), "{key} {name} was not written");
    }
}

/// A tool run with attribute problems as errors (`FIND_STRICT=1`): the refusal path.
fn strict(name: &str) -> std::process::Command {
    let mut c = bin(name);
    c.env("FIND_STRICT", "1");
    c
}

#[test]
fn hostile_mtllib_and_map_kd_are_not_followed_by_any_mesh_reader() {
    let dir = tempdir();
    let base = dir.path();
    let scan = base.join("scan");
    fs::create_dir(&scan).unwrap();
    // A material and a texture outside the OBJ's folder, for hostile names to point at.
    image::RgbImage::from_pixel(4, 4, image::Rgb([200, 10, 10])).save(base.join("secret.png")).unwrap();
    fs::write(base.join("outer.mtl"), "newmtl m\nmap_Kd secret.png\n").unwrap();
    let obj = |mtllib: &str| {
        format!(
            "mtllib {mtllib}\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\n\
             f 1/1 3/3 2/2\nf 1/1 2/2 4/3\nf 1/1 4/3 3/2\nf 2/1 3/2 4/3\n"
        )
    };
    let abs_mtl = base.join("outer.mtl").display().to_string();
    let abs_png = base.join("secret.png").display().to_string();
    let mut cases: Vec<(String, Option<String>, &str)> = ["../outer.mtl", abs_mtl.as_str(), "./../outer.mtl"]
        .iter()
        .map(|m| (obj(m), None, "mtllib"))
        .collect();
    for png in ["../secret.png", abs_png.as_str()] {
        cases.push((
            obj("m.mtl"),
            Some(format!("newmtl m\nmap_Kd {png}\n")),
            "only its file name is looked for",
        ));
    }
    let before = tree(base);
    for (text, mtl, needle) in &cases {
        let input = scan.join("tet.obj");
        fs::write(&input, text).unwrap();
        if let Some(m) = mtl {
            fs::write(scan.join("m.mtl"), m).unwrap();
        }
        let mut listed = before.clone();
        listed.extend(tree(base));
        let out = base.join("out");
        let tools: Vec<(&str, std::process::Output)> = vec![
            ("find-info", run(strict("find-info").arg(&input))),
            ("find-slice", run(strict("find-slice").arg(&input).arg("-o").arg(out.join("s.ply")))),
            (
                "find-template-resample",
                run(strict("find-template-resample")
                    .arg(&input)
                    .arg("-o")
                    .arg(out.join("r.ply"))
                    .args(["--faces", "8"])),
            ),
            (
                "find-render",
                run(strict("find-render")
                    .arg(&input)
                    .args(["--views", "1"])
                    .arg("-o")
                    .arg(out.join("v.png"))),
            ),
            (
                "find-register",
                run(strict("find-register")
                    .arg("--template")
                    .arg(&input)
                    .arg("--scan")
                    .arg(&input)
                    .arg("-o")
                    .arg(out.join("r.npy"))),
            ),
        ];
        for (tool, o) in tools {
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{tool} on {text:?} {mtl:?}: {err}");
            assert!(err.starts_with(&format!("{tool}: ")) && err.contains(needle), "{tool}: {err}");
            assert_eq!(err.lines().count(), 1, "{tool}: {err}");
        }
        let now = tree(base);
        let new: Vec<_> = now.difference(&listed).collect();
        assert!(new.is_empty(), "wrote {new:?}");
        // Without --strict a texture named outside is dropped with a warning, never read:
        // the mesh comes without it. A hostile mtllib stays an error either way.
        let o = run(bin("find-info").arg(&input).arg("--json"));
        let err = stderr(&o);
        if mtl.is_some() {
            assert_eq!(o.status.code(), Some(0), "{err}");
            assert!(err.starts_with("find-info: warning: ") && err.contains(needle), "{err}");
            let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            assert!(!info["attributes"].to_string().contains("texture"), "{info}");
        } else {
            assert_eq!(o.status.code(), Some(1), "{err}");
        }
    }
}
