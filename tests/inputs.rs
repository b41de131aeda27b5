//! Inputs that are not what they claim to be, through the binaries: COLMAP image names that
//! climb out of the masks' folder. Each is refused with exit 1 and one line on stderr that
//! starts with the tool's name and names what is wrong; nothing is written.

use crate::util::{bin, run, tempdir};
use std::fs;
use std::process::Output;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts exit `code` and one line on stderr starting with `tool: ` that holds every one of
/// `needles`.
fn refused(o: &Output, code: i32, tool: &str, needles: &[&str], what: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{what}: {err}");
    assert!(err.starts_with(&format!("{tool}: ")), "{what}: {err}");
    assert_eq!(err.lines().count(), 1, "{what}: {err}");
    for n in needles {
        assert!(err.contains(n), "{what}: '{n}' not in: {err}");
    }
}


/// A COLMAP image `NAME` is looked up in the masks' (and photos') folder: an absolute or
/// climbing one is refused with its line, before anything is read or written; one that
/// descends is read. (Before: `/abs/secret.png` was read and copied into masks/000.png.)
#[test]
fn colmap_image_names_never_leave_the_masks_folder() {
    let dir = tempdir();
    let base = dir.path();
    let (model, masks, away) = (base.join("sparse"), base.join("masks"), base.join("away"));
    for d in [&model, &masks.join("sub"), &away] {
        fs::create_dir_all(d).unwrap();
    }
    let mask: Vec<u8> = (0..100 * 80).map(|i| if (30..70).contains(&(i % 100)) { 255 } else { 0 }).collect();
    find::render::png::write_png8(&away.join("secret.png"), 100, 80, 1, &mask).unwrap();
    fs::copy(away.join("secret.png"), masks.join("sub/ok.png")).unwrap();
    fs::write(model.join("cameras.txt"), "1 PINHOLE 100 80 90 90 50 40\n").unwrap();
    let out = base.join("target");
    let colmap = || {
        run(bin("find-fit")
            .arg("colmap")
            .arg(&model)
            .arg("--masks")
            .arg(&masks)
            .args(["--scale", "1"])
            .arg("-o")
            .arg(&out))
    };
    let abs = away.join("secret.png").display().to_string();
    for (name, why) in [
        (abs.as_str(), "is an absolute path"),
        ("../away/secret", "'..'"),
        ("./../away/secret.png", "'..'"),
        ("sub/../../away/secret.png", "'..'"),
        ("../../../../private/secret", "'..'"),
    ] {
        fs::write(model.join("images.txt"), format!("# images\n1 1 0 0 0 0 0 0.5 1 {name}\n\n")).unwrap();
        let o = colmap();
        refused(&o, 1, "find-fit", &["images.txt", "line 2", "the image NAME", name, why], name);
        assert!(!out.exists(), "{name}: the target was written");
    }
    // A name below the masks' folder is followed.
    fs::write(model.join("images.txt"), "1 1 0 0 0 0 0 0.5 1 sub/ok.png\n\n").unwrap();
    let o = colmap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("masks/000.png").is_file());
}

