//! Names taken from file content, turned into paths: the one place where a string read
//! from a file (a dataset's `Foot ID`, `Scan ID`, `OBJ file`, `MTL file`, `PNG file`; an
//! OBJ's `mtllib`; an MTL's `map_Kd`; a PLY's `TextureFile`; a COLMAP model's image `NAME`,
//! looked up in the masks' and photos' folders) becomes part of a path. Datasets and
//! meshes come from other people, so such a name must never reach outside the folder it is
//! meant to be in.
//!
//! Two kinds of name:
//! - [`Name::Plain`]: one path component (a folder or a file name), as in the Foot3D layout's
//!   `Foot ID/Scan ID/OBJ file`. No separators, not `.` or `..`.
//! - [`Name::Relative`]: a relative path that only descends (`textures/skin.png`), as an MTL
//!   or texture may be named; `.` components are skipped.
//!
//! Both refuse an empty name, a NUL or other control character, an absolute path (`/x`,
//! `\x`, `C:…`) and any `..` component. The error names the field; the caller adds the file
//! and the entry. [`ensure_inside`] checks, after folders are created, that a path's
//! resolved parent is still under its root, so a symlink inside an output folder cannot
//! send a write elsewhere.
//!
//! The threat model is in `docs/cli.md` ("What the tools trust").

use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};

/// What a name from a file may be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Name {
    /// One path component: a folder or file name, no separators.
    Plain,
    /// A relative path that only descends (`sub/file.png`).
    Relative,
}

/// Why `name` is refused as a `kind`, or `None` when it is safe.
pub fn refusal(name: &str, kind: Name) -> Option<&'static str> {
    if name.is_empty() {
        return Some("is empty");
    }
    if name.chars().any(char::is_control) {
        return Some("holds a NUL or another control character");
    }
    let b = name.as_bytes();
    let drive = b.len() >= 2 && b[0].is_ascii_alphabetic() && b[1] == b':';
    if name.starts_with('/') || name.starts_with('\\') || drive || Path::new(name).is_absolute() {
        return Some("is an absolute path");
    }
    let parts: Vec<&str> = name.split(['/', '\\']).collect();
    if parts.contains(&"..") {
        return Some("climbs out of its folder with '..'");
    }
    match kind {
        Name::Plain if parts.len() > 1 => Some("holds a folder separator where a plain name is expected"),
        Name::Plain if name == "." => Some("is '.', not a name"),
        Name::Relative if parts.iter().all(|p| p.is_empty() || *p == ".") => Some("names no file"),
        _ => None,
    }
}

/// `Ok` when `name` (a `field` read from a file) is safe as a `kind`; otherwise an error
/// naming the field and the name, the one wording of [`join`]'s refusal. For names checked
/// where they are read (with the line), before they are joined to a folder.
pub fn check(name: &str, kind: Name, field: &str) -> Result<()> {
    let Some(why) = refusal(name, kind) else { return Ok(()) };
    let expected = match kind {
        Name::Plain => "a plain name",
        Name::Relative => "a relative path inside the folder",
    };
    Err(Error::invalid_data(format!(
        "{field} {:?} {why}; it must be {expected}",
        name.chars().take(200).collect::<String>()
    ))
    .with_fix("fix the name in the file; names from files are never followed outside their folder"))
}

/// `root` joined with `name` (a `field` read from a file) when `name` is safe as a `kind`;
/// otherwise an error naming the field and the name. Relative names are split on `/` and
/// `\` alike, so a name written on Windows works here.
pub fn join(root: &Path, name: &str, kind: Name, field: &str) -> Result<PathBuf> {
    check(name, kind, field)?;
    let mut path = root.to_path_buf();
    for part in name.split(['/', '\\']).filter(|p| !p.is_empty() && *p != ".") {
        path.push(part);
    }
    Ok(path)
}

/// Checks, before it is opened, that `path` — a file named by a `field` inside another
/// file (an MTL, a texture) — is a regular file, links followed: opening a FIFO waits for
/// a writer that may never come, and a device (`/dev/zero`) or a folder is no material or
/// image. A path that does not exist passes (opening it says so, and a lenient read drops
/// what it held); anything else that is there is refused. The error names the field and
/// the path; the caller adds the file that named it.
pub fn ensure_regular(path: &Path, field: &str) -> Result<()> {
    let Ok(meta) = std::fs::metadata(path) else { return Ok(()) };
    if meta.is_file() {
        return Ok(());
    }
    Err(Error::invalid_data(format!(
        "{} (named by {field}) is {}, not a regular file",
        path.display(),
        file_kind(&meta.file_type())
    ))
    .with_fix("name a regular file; files named inside a file are never read from FIFOs, devices or folders"))
}

/// What a file type is, in words: `a folder`, `a FIFO`, `a character device`, ….
pub fn file_kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a folder"
    } else if t.is_file() {
        "a regular file"
    } else {
        "not a regular file"
    }
}

/// Checks that `path`'s parent folder, resolved (symlinks followed), lies under `root`,
/// resolved. Call it after the folders are created and before writing or renaming into
/// `path`.
pub fn ensure_inside(root: &Path, path: &Path) -> Result<()> {
    let resolve = |p: &Path| {
        std::fs::canonicalize(p).map_err(|e| Error::io(e).with_path(p).at("resolving the output folder"))
    };
    let root_real = resolve(root)?;
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let parent_real = resolve(parent)?;
    if !parent_real.starts_with(&root_real)
        || path.file_name().is_none()
        || path.components().any(|c| c == Component::ParentDir)
    {
        return Err(Error::invalid_data(format!(
            "refusing to write {}: its folder resolves to {}, outside {}",
            path.display(),
            parent_real.display(),
            root_real.display()
        ))
        .with_fix("remove the symbolic link (or the name) that leads outside the output folder"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_names() {
        for ok in ["0001", "A", "0001-A.obj", "a b", "ü.png", "..x", "x.."] {
            assert_eq!(refusal(ok, Name::Plain), None, "{ok}");
        }
        for bad in ["", ".", "..", "../x", "a/b", "a\\b", "/etc", "\\x", "C:x", "c:\\x", "a\0b", "a\nb"] {
            assert!(refusal(bad, Name::Plain).is_some(), "{bad:?} accepted");
        }
    }

    #[test]
    fn relative_names() {
        for ok in ["x.png", "tex/x.png", "./x.png", "a\\b.png", "a//b"] {
            assert_eq!(refusal(ok, Name::Relative), None, "{ok}");
        }
        for bad in ["", ".", "./", "..", "a/../../b", "a/..", "..\\x", "/abs/x.png", "D:/x.png", "x\0"] {
            assert!(refusal(bad, Name::Relative).is_some(), "{bad:?} accepted");
        }
        let root = Path::new("/data/set");
        assert_eq!(
            join(root, "./tex\\x.png", Name::Relative, "map_Kd").unwrap(),
            root.join("tex").join("x.png")
        );
        let e = join(root, "../../etc/passwd", Name::Relative, "map_Kd").unwrap_err().to_string();
        assert!(e.contains("map_Kd") && e.contains("'..'") && e.contains("../../etc/passwd"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_out_of_the_root_is_refused() {
        let base = std::env::temp_dir().join(format!("find-names-{}", std::process::id()));
        let (root, away) = (base.join("root"), base.join("away"));
        std::fs::create_dir_all(&root).unwrap();
        std::fs::create_dir_all(&away).unwrap();
        std::os::unix::fs::symlink(&away, root.join("link")).unwrap();
        std::fs::create_dir_all(root.join("real")).unwrap();
        assert!(ensure_inside(&root, &root.join("real").join("f.obj")).is_ok());
        let e = ensure_inside(&root, &root.join("link").join("f.obj")).unwrap_err().to_string();
        assert!(e.contains("outside"), "{e}");
        std::fs::remove_dir_all(&base).unwrap();
    }
}
