//! A static web page on disk (the browser viewer, `find-view`): copying its files and the
//! two decisions a local server makes for each request — which file a URL path names (never
//! one outside the page's folder) and the content type it is sent with (a browser runs a
//! module script only as JavaScript and streams WebAssembly only as `application/wasm`).

use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};

/// The file under `root` that the URL path `url` (`/model/config.json?x=1`) names: the
/// query and fragment dropped, `%XX` escapes decoded, a folder meaning its `index.html`.
/// `None` for a path that leaves `root` (`..`), names a hidden file (`.find-output`), is not
/// valid UTF-8 once decoded, or names nothing there.
pub fn resolve(root: &Path, url: &str) -> Option<PathBuf> {
    let path = url.split(['?', '#']).next().unwrap_or("");
    let decoded = percent_decode(path)?;
    let mut out = root.to_path_buf();
    for part in decoded.split('/').filter(|p| !p.is_empty()) {
        let mut c = Path::new(part).components();
        match (c.next(), c.next()) {
            (Some(Component::Normal(n)), None) if !part.starts_with('.') && !part.contains('\\') => {
                out.push(n)
            }
            _ => return None,
        }
    }
    if out.is_dir() {
        out.push("index.html");
    }
    out.is_file().then_some(out)
}

fn percent_decode(s: &str) -> Option<String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = std::str::from_utf8(b.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok().filter(|s| !s.contains('\0'))
}

/// The content type of a page's file, from its extension.
pub fn content_type(path: &Path) -> &'static str {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("html") => "text/html; charset=utf-8",
        Some("js" | "mjs") => "text/javascript; charset=utf-8",
        Some("json") => "application/json",
        Some("wasm") => "application/wasm",
        Some("css") => "text/css; charset=utf-8",
        Some("png") => "image/png",
        Some("obj" | "txt" | "csv" | "md") => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// Copies the folder `from` into the existing folder `to`, files and subfolders (symbolic
/// links followed); returns the bytes copied.
pub fn copy_tree(from: &Path, to: &Path) -> Result<u64> {
    let mut bytes = 0;
    let entries = std::fs::read_dir(from).map_err(|e| Error::io(e).with_path(from))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(e).with_path(from))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if src.is_dir() {
            std::fs::create_dir(&dst).map_err(|e| Error::io(e).with_path(&dst))?;
            bytes += copy_tree(&src, &dst)?;
        } else {
            bytes += std::fs::copy(&src, &dst).map_err(|e| Error::io(e).with_path(&src))?;
        }
    }
    Ok(bytes)
}

/// The bytes of every file under `dir`.
pub fn tree_size(dir: &Path) -> Result<u64> {
    let mut bytes = 0;
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(e).with_path(dir))? {
        let p = entry.map_err(|e| Error::io(e).with_path(dir))?.path();
        bytes += if p.is_dir() {
            tree_size(&p)?
        } else {
            p.metadata().map_err(|e| Error::io(e).with_path(&p))?.len()
        };
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_name_files_inside_the_page_only() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path().join("site");
        std::fs::create_dir_all(root.join("model")).unwrap();
        std::fs::write(root.join("index.html"), "x").unwrap();
        std::fs::write(root.join("model/config.json"), "{}").unwrap();
        std::fs::write(root.join("model/a b.json"), "{}").unwrap();
        std::fs::write(root.join(".find-output"), "{}").unwrap();
        std::fs::write(d.path().join("secret.txt"), "s").unwrap();
        assert_eq!(resolve(&root, "/"), Some(root.join("index.html")));
        assert_eq!(resolve(&root, "/?model=x#y"), Some(root.join("index.html")));
        assert_eq!(resolve(&root, "/model/config.json"), Some(root.join("model/config.json")));
        assert_eq!(resolve(&root, "/model/a%20b.json"), Some(root.join("model/a b.json")));
        for bad in [
            "/../secret.txt",
            "/model/../../secret.txt",
            "/%2e%2e/secret.txt",
            "/.find-output",
            "/model/missing.json",
            "/%zz",
            "/model/%00",
            "/%2Fetc%2Fpasswd",
        ] {
            assert_eq!(resolve(&root, bad), None, "{bad}");
        }
        assert_eq!(content_type(Path::new("a/find_web_bg.wasm")), "application/wasm");
        assert_eq!(content_type(Path::new("app.JS")), "text/javascript; charset=utf-8");
    }

    #[test]
    fn a_tree_is_copied_whole() {
        let d = tempfile::tempdir().unwrap();
        let (a, b) = (d.path().join("a"), d.path().join("b"));
        std::fs::create_dir_all(a.join("x/y")).unwrap();
        std::fs::write(a.join("x/y/f.txt"), "hello").unwrap();
        std::fs::write(a.join("g.txt"), "abc").unwrap();
        std::fs::create_dir(&b).unwrap();
        assert_eq!(copy_tree(&a, &b).unwrap(), 8);
        assert_eq!(std::fs::read_to_string(b.join("x/y/f.txt")).unwrap(), "hello");
        assert_eq!(tree_size(&b).unwrap(), 8);
    }
}
