//! A static web page on disk (the browser viewer, `find-view`): copying its files, the two
//! decisions a local server makes for each request — which file a URL path names (never one
//! outside the page's folder) and the content type it is sent with (a browser runs a module
//! script only as JavaScript and streams WebAssembly only as `application/wasm`) — and the
//! server itself ([`serve`]).
//!
//! The server is written here rather than taken from tiny_http, which `find-view serve`
//! first used: its connection pool hands a new connection to a thread only when none is
//! waiting, and a thread that was about to wait can take one task while a second sits
//! queued behind the browser's idle keep-alive connections — a page load hung on one
//! request in 2 of 15 loads with both cores busy (none of 15 with Python's threading
//! server). Here every connection has its own thread, requests are parsed by httparse, and
//! each answer closes its connection, so no request ever waits for another.

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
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

/// Answers requests on `listener` with the files of the page folder `root` until the
/// process ends: GET and HEAD, each on its own thread, each answer closing its connection;
/// 404 for what [`resolve`] does not find, 405 for other methods, 400 for what is not HTTP.
pub fn serve(listener: TcpListener, root: &Path) -> Result<()> {
    for stream in listener.incoming() {
        let Ok(stream) = stream else { continue };
        let root = root.to_path_buf();
        std::thread::spawn(move || {
            // A browser that went away mid-answer is not the server's failure.
            let _ = answer(stream, &root);
        });
    }
    Ok(())
}

/// The longest request head read (a browser's is under 2 KB).
const MAX_HEAD: usize = 16 * 1024;

fn answer(mut stream: TcpStream, root: &Path) -> std::io::Result<()> {
    stream.set_read_timeout(Some(std::time::Duration::from_secs(30)))?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut head = Vec::new();
    while !head.ends_with(b"\r\n\r\n") && head.len() < MAX_HEAD {
        let mut line = Vec::new();
        if reader.read_until(b'\n', &mut line)? == 0 {
            return Ok(());
        }
        head.extend_from_slice(&line);
    }
    let mut headers = [httparse::EMPTY_HEADER; 64];
    let mut request = httparse::Request::new(&mut headers);
    let (method, path) = match request.parse(&head) {
        Ok(httparse::Status::Complete(_)) => (request.method.unwrap_or(""), request.path.unwrap_or("")),
        _ => {
            return respond(&mut stream, "400 Bad Request", "text/plain; charset=utf-8", b"bad request", true)
        }
    };
    if method != "GET" && method != "HEAD" {
        return respond(
            &mut stream,
            "405 Method Not Allowed",
            "text/plain; charset=utf-8",
            b"GET or HEAD",
            true,
        );
    }
    let body = method == "GET";
    match resolve(root, path).and_then(|p| std::fs::read(&p).ok().map(|b| (p, b))) {
        Some((p, bytes)) => respond(&mut stream, "200 OK", content_type(&p), &bytes, body),
        None => respond(&mut stream, "404 Not Found", "text/plain; charset=utf-8", b"not found", body),
    }
}

fn respond(
    stream: &mut TcpStream,
    status: &str,
    kind: &str,
    bytes: &[u8],
    body: bool,
) -> std::io::Result<()> {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-cache\r\n\
         Connection: close\r\n\r\n",
        bytes.len()
    );
    stream.write_all(head.as_bytes())?;
    if body {
        stream.write_all(bytes)?;
    }
    stream.flush()
}

/// Refuses a page folder `out` inside one of its `inputs` (flag, folder): the copy of the
/// page would copy itself, the page would land among the model's files. A usage error
/// naming both flags, before any work.
pub fn check_output(out: &Path, inputs: &[(&str, &Path)]) -> Result<()> {
    for (flag, dir) in inputs {
        if crate::io::paths::lies_in(out, dir) {
            return Err(Error::usage(format!(
                "-o {} lies in {flag} {}: the page would be written into its own input",
                out.display(),
                dir.display()
            ))
            .with_fix("write the page folder somewhere else"));
        }
    }
    Ok(())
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

    fn get(port: u16, request: &str) -> String {
        use std::io::Read;
        let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
        s.write_all(request.as_bytes()).unwrap();
        let mut out = String::new();
        s.read_to_string(&mut out).unwrap();
        out
    }

    /// The server answers files, refuses what is outside the page, and a connection left
    /// open without a request (a browser's idle one, or many) holds no other answer back.
    #[test]
    fn the_server_answers_every_connection_at_once() {
        let d = tempfile::tempdir().unwrap();
        let root = d.path().join("site");
        std::fs::create_dir_all(&root).unwrap();
        std::fs::write(root.join("index.html"), "<p>foot</p>").unwrap();
        std::fs::write(root.join("a.wasm"), [0u8, 97, 115, 109]).unwrap();
        std::fs::write(d.path().join("secret.txt"), "s").unwrap();
        let listener = TcpListener::bind(("127.0.0.1", 0)).unwrap();
        let port = listener.local_addr().unwrap().port();
        let served = root.clone();
        std::thread::spawn(move || serve(listener, &served));
        // Idle connections, as a browser keeps: more than any pool's minimum.
        let idle: Vec<TcpStream> =
            (0..12).map(|_| TcpStream::connect(("127.0.0.1", port)).unwrap()).collect();
        let page = get(port, "GET / HTTP/1.1\r\nHost: x\r\nConnection: keep-alive\r\n\r\n");
        assert!(page.starts_with("HTTP/1.1 200 OK\r\n") && page.ends_with("<p>foot</p>"), "{page}");
        assert!(
            page.contains("Content-Type: text/html; charset=utf-8\r\n") && page.contains("Connection: close")
        );
        let wasm = get(port, "GET /a.wasm HTTP/1.1\r\nHost: x\r\n\r\n");
        assert!(wasm.contains("Content-Type: application/wasm\r\nContent-Length: 4\r\n"), "{wasm}");
        let head = get(port, "HEAD /a.wasm HTTP/1.1\r\n\r\n");
        assert!(head.contains("Content-Length: 4") && head.ends_with("\r\n\r\n"), "{head:?}");
        for bad in ["GET /../secret.txt HTTP/1.1\r\n\r\n", "GET /%2e%2e/secret.txt HTTP/1.1\r\n\r\n"] {
            assert!(get(port, bad).starts_with("HTTP/1.1 404 "), "{bad}");
        }
        assert!(get(port, "POST / HTTP/1.1\r\nContent-Length: 0\r\n\r\n").starts_with("HTTP/1.1 405 "));
        assert!(get(port, "NOT HTTP\r\n\r\n").starts_with("HTTP/1.1 400 "));
        drop(idle);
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
