//! Reading a mesh's bytes, bounded where the size is not known in advance.
//!
//! A regular file is read whole: its size is known. Anything else — stdin, a pipe, a FIFO,
//! a character device such as `/dev/zero` or `/dev/urandom`, a link to one — may never
//! end, so it is read in chunks, at most [`STREAM_LIMIT`] bytes, and each chunk is checked
//! as it arrives for what its format rules out:
//!
//! - a text mesh holds no NUL byte: an OBJ anywhere, a PLY in its header and, when the
//!   header says `format ascii`, in its body (an ASCII STL through the next rule);
//! - a PLY begins with `ply`;
//! - a binary STL is exactly as long as its triangle count says (84 + 50 n bytes), and a
//!   stream that has run past that length is refused at once unless it is text that
//!   begins with `solid` (an ASCII STL).
//!
//! So an endless or binary stream fed as a text mesh is refused after its first chunk,
//! and any other stream after at most [`STREAM_LIMIT`] bytes, rather than read until
//! memory runs out. The NUL rule holds for regular files too (one pass over the bytes).

use std::io::Read;
use std::path::Path;

use super::MeshFormat;
use crate::error::{Error, Result};

/// The most bytes read from an input that is not a regular file (stdin, a pipe, a FIFO, a
/// device): 1 GiB, several times the largest scan we know of (a 10-million-face ASCII
/// OBJ is about 600 MB). A larger mesh is read from a regular file, whatever its size.
pub const STREAM_LIMIT: u64 = 1 << 30;

/// The bytes of the mesh file at `path` in `format`. A regular file is read whole; anything
/// else is read as a stream ([`read_stream`]). Errors name `path`.
pub fn read_file(path: &Path, format: MeshFormat) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(e).with_path(path))?;
    if meta.is_file() {
        let bytes = std::fs::read(path).map_err(|e| Error::io(e).with_path(path))?;
        let mut sniff = Sniff::new(format, false);
        sniff.check(&bytes).map_err(|e| e.with_path(path))?;
        return Ok(bytes);
    }
    if meta.is_dir() {
        return Err(Error::invalid_argument("is a folder, not a mesh file")
            .with_path(path)
            .with_fix("give a mesh file (.obj, .ply or .stl)"));
    }
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(e).with_path(path))?;
    read_stream(&mut file, format).map_err(|e| e.with_path(path))
}

/// The bytes of a mesh in `format` read from a stream: at most [`STREAM_LIMIT`] of them,
/// each chunk checked as it arrives (see the module doc). The caller names the stream.
pub fn read_stream<R: Read + ?Sized>(reader: &mut R, format: MeshFormat) -> Result<Vec<u8>> {
    read_stream_with_limit(reader, format, STREAM_LIMIT)
}

/// [`read_stream`] with another bound than [`STREAM_LIMIT`] (for tests).
pub fn read_stream_with_limit<R: Read + ?Sized>(
    reader: &mut R,
    format: MeshFormat,
    limit: u64,
) -> Result<Vec<u8>> {
    let limit = usize::try_from(limit).unwrap_or(usize::MAX);
    let mut sniff = Sniff::new(format, true);
    let mut buf: Vec<u8> = Vec::new();
    let mut chunk = vec![0u8; 1 << 20];
    loop {
        let n = match reader.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(Error::io(e)),
        };
        if buf.len() + n > limit {
            return Err(Error::invalid_data(format!(
                "the input runs past {}, the most read from a stream, pipe, FIFO or device",
                size_in_words(limit as u64)
            ))
            .with_fix("write the mesh to a regular file and give its path (a regular file is read whatever its size)"));
        }
        // Grow by doubling, never past the bound (so the last growth is not twice it).
        if buf.len() + n > buf.capacity() {
            let want = (buf.len() + n).max(buf.capacity().saturating_mul(2)).min(limit);
            buf.reserve_exact(want - buf.len());
        }
        buf.extend_from_slice(&chunk[..n]);
        sniff.check(&buf)?;
    }
    Ok(buf)
}

fn size_in_words(bytes: u64) -> String {
    match bytes {
        b if b >= 1 << 30 && b % (1 << 30) == 0 => format!("{} GiB", b >> 30),
        b if b >= 1 << 20 && b % (1 << 20) == 0 => format!("{} MiB", b >> 20),
        b => format!("{b} bytes"),
    }
}

/// What is known of the bytes read so far, checked incrementally.
struct Sniff {
    format: MeshFormat,
    /// A stream (the structural rules apply) rather than a whole regular file.
    stream: bool,
    /// Bytes already checked for NUL.
    checked: usize,
    /// PLY: where the body starts and whether it is text, once `end_header` is seen.
    ply_body: Option<(usize, bool)>,
    /// STL: a NUL byte has been seen (so it is not an ASCII STL).
    nul_seen: bool,
}

impl Sniff {
    fn new(format: MeshFormat, stream: bool) -> Self {
        Sniff { format, stream, checked: 0, ply_body: None, nul_seen: false }
    }

    /// Checks `buf` (all bytes so far; it only grows between calls).
    fn check(&mut self, buf: &[u8]) -> Result<()> {
        let from = self.checked;
        self.checked = buf.len();
        match self.format {
            MeshFormat::Obj => {
                if let Some(i) = buf[from..].iter().position(|&b| b == 0) {
                    return Err(nul_error(buf, from + i, "an OBJ file is text"));
                }
            }
            MeshFormat::Ply => self.check_ply(buf, from)?,
            MeshFormat::Stl => {
                if self.stream {
                    self.nul_seen |= buf[from..].contains(&0);
                    check_stl_stream(buf, self.nul_seen)?;
                }
            }
        }
        Ok(())
    }

    fn check_ply(&mut self, buf: &[u8], from: usize) -> Result<()> {
        if !b"ply".starts_with(&buf[..buf.len().min(3)]) {
            if !self.stream {
                return Ok(()); // The parser says what it is not.
            }
            return Err(Error::parse("not a PLY file: it does not begin with 'ply'")
                .with_fix("give a PLY file (it starts with 'ply' and a 'format' line), or name its format"));
        }
        if self.ply_body.is_none() {
            // The header: text until the line `end_header`. Look again from a little before
            // the new bytes, in case the keyword straddles two chunks.
            let start = from.saturating_sub(16);
            if let Some(i) = buf[start..].iter().position(|&b| b == 0) {
                let at = start + i;
                if find(&buf[..at], b"end_header").is_none() {
                    return Err(nul_error(buf, at, "a PLY header is text"));
                }
            }
            let Some(k) = find(&buf[start..], b"end_header").map(|k| k + start) else { return Ok(()) };
            let Some(nl) = buf[k..].iter().position(|&b| b == b'\n') else {
                // `end_header` without its newline yet: look again with the next chunk.
                self.checked = start;
                return Ok(());
            };
            let ascii = buf[..k].split(|&b| b == b'\n').any(|l| {
                let mut words = l.split(|b| b.is_ascii_whitespace()).filter(|w| !w.is_empty());
                words.next() == Some(b"format") && words.next() == Some(b"ascii")
            });
            self.ply_body = Some((k + nl + 1, ascii));
        }
        if let Some((body, true)) = self.ply_body {
            let from = from.max(body);
            if let Some(i) = buf.get(from..).and_then(|b| b.iter().position(|&c| c == 0)) {
                return Err(nul_error(buf, from + i, "an ASCII PLY is text"));
            }
        }
        Ok(())
    }
}

/// A binary STL is 84 + 50 n bytes for the n triangles its header declares; a stream past
/// that is refused unless it can still be an ASCII STL (begins with `solid`, no NUL).
fn check_stl_stream(buf: &[u8], nul_seen: bool) -> Result<()> {
    if buf.len() < 84 {
        return Ok(());
    }
    let n = u32::from_le_bytes([buf[80], buf[81], buf[82], buf[83]]) as u64;
    let size = 84 + 50 * n;
    let solid = buf[..5].eq_ignore_ascii_case(b"solid");
    if solid && !nul_seen {
        return Ok(());
    }
    if size > STREAM_LIMIT && !solid {
        return Err(Error::parse(format!(
            "a binary STL declaring {n} triangles would be {size} bytes, more than the {} read from a stream",
            size_in_words(STREAM_LIMIT)
        ))
        .with_fix("the stream is not an STL file (or write it to a regular file and give its path)"));
    }
    if buf.len() as u64 > size {
        return Err(Error::parse(format!(
            "a binary STL declaring {n} triangles must be {size} bytes long; the stream runs past that (at least {} bytes)",
            buf.len()
        ))
        .with_fix("give an STL file (this is not one, or its triangle count is wrong)"));
    }
    Ok(())
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// The error for a NUL byte at `at` of a text format.
fn nul_error(buf: &[u8], at: usize, why: &str) -> Error {
    let line = 1 + buf[..at].iter().filter(|&&b| b == b'\n').count();
    Error::parse(format!("byte {at} is a NUL byte: this is not text ({why})"))
        .at(format!("line {line}"))
        .with_fix(
        "give a text mesh file, or the binary file's own format (a device or a binary file is no text mesh)",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stream(bytes: &[u8], format: MeshFormat, limit: u64) -> std::result::Result<usize, String> {
        read_stream_with_limit(&mut &bytes[..], format, limit).map(|b| b.len()).map_err(|e| e.to_string())
    }

    /// An endless reader of one byte value, counting what was taken from it.
    struct Endless(u8, u64);

    impl Read for Endless {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            buf.fill(self.0);
            self.1 += buf.len() as u64;
            Ok(buf.len())
        }
    }

    #[test]
    fn an_endless_stream_is_refused_early_in_every_format() {
        for (format, byte, want) in [
            (MeshFormat::Obj, 0u8, "NUL"),
            (MeshFormat::Ply, 0, "does not begin with 'ply'"),
            (MeshFormat::Stl, 0, "declaring 0 triangles must be 84 bytes"),
            (MeshFormat::Obj, b'#', "runs past 4 MiB"),
        ] {
            let mut r = Endless(byte, 0);
            let e = read_stream_with_limit(&mut r, format, 4 << 20).unwrap_err().to_string();
            assert!(e.contains(want), "{format:?}: {e}");
            assert!(r.1 <= 5 << 20, "{format:?}: read {} bytes", r.1);
        }
    }

    #[test]
    fn text_meshes_hold_no_nul_and_binary_ones_may() {
        let obj = b"v 0 0 0\nv 1 0 0\n\nv 0 1\0 0\nf 1 2 3\n";
        let e = stream(obj, MeshFormat::Obj, STREAM_LIMIT).unwrap_err();
        assert!(e.contains("line 4") && e.contains("NUL"), "{e}");
        let e = read_file_bytes(obj, "x.obj").unwrap_err();
        assert!(e.contains("x.obj") && e.contains("line 4"), "{e}");
        let head = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n";
        let e = stream(format!("{head}1\0\n").as_bytes(), MeshFormat::Ply, STREAM_LIMIT).unwrap_err();
        assert!(e.contains("line 6") && e.contains("ASCII PLY"), "{e}");
        let bin = "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nend_header\n";
        let bytes = [bin.as_bytes(), &[0, 0, 0, 0]].concat();
        assert_eq!(stream(&bytes, MeshFormat::Ply, STREAM_LIMIT), Ok(bytes.len()));
        // A binary STL whose header begins with `solid`, of its declared length: taken.
        let mut stl = vec![0u8; 84 + 50];
        stl[..5].copy_from_slice(b"solid");
        stl[80] = 1;
        assert_eq!(stream(&stl, MeshFormat::Stl, STREAM_LIMIT), Ok(134));
        stl.push(0);
        assert!(stream(&stl, MeshFormat::Stl, STREAM_LIMIT).unwrap_err().contains("must be 134 bytes"));
        let ascii = b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n";
        assert_eq!(stream(ascii, MeshFormat::Stl, STREAM_LIMIT), Ok(ascii.len()));
    }

    fn read_file_bytes(bytes: &[u8], name: &str) -> std::result::Result<usize, String> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        read_file(&p, MeshFormat::from_path(&p).unwrap()).map(|b| b.len()).map_err(|e| e.to_string())
    }
}
