//! Atomic writes: a file is written under a temporary name in its own folder and renamed
//! into place only when complete, so a reader (or make) never sees half a file and a failure
//! leaves the old target (or none). The one home of this for the library and the binaries
//! (`src/bin/common` wraps it).
//!
//! The temporary file is created by the writer like any other file, so the result has the
//! usual permissions (0666 less the umask), not the 0600 of a private temporary file.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// A temporary name beside `path`, unique within the process (pid and a counter).
pub fn temp_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}-{k}.tmp", std::process::id()))
}

/// Writes `path` by calling `write` on a temporary path in the same folder, then renaming
/// it into place; on failure the temporary file is removed and `path` is left as it was.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = temp_path(path);
    if let Err(e) = write(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(e).with_path(path).at("moving the finished file into place")
    })
}

/// [`write_atomic`] of a text.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |tmp| std::fs::write(tmp, text).map_err(|e| Error::io(e).with_path(tmp)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = std::env::temp_dir().join(format!("find-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("out.txt");
        write_text(&p, "old").unwrap();
        let e = write_atomic(&p, |tmp| {
            std::fs::write(tmp, "half").unwrap();
            Err(Error::invalid_data("failed half-way"))
        });
        assert!(e.is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "the temporary file is removed");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
