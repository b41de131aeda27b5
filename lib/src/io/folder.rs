//! Folder outputs built whole and swapped in (a `find-synth` dataset, a PCA model, a parts
//! folder): the one place that decides whether a folder already at the target may be
//! replaced, so that `--force` never deletes what the tool did not write.
//!
//! Every such folder gets a marker, [`MARKER`] (`.find-output`), written into it as the
//! last step of its atomic build: a JSON object naming the writer (`find-synth`,
//! `find-train pca`, `find-parts build`), the version, and every file and folder it wrote.
//! A folder already at the target is replaced only when it holds that writer's own earlier
//! output and nothing else:
//!
//! - it does not exist, or is empty: used;
//! - its marker names this writer and every entry in it is one the marker lists (or, for
//!   a folder written before markers existed, the writer's [`Legacy`] recogniser accounts
//!   for every entry from the folder's known layout): replaced with `force`, refused
//!   without it (the fix names `--force`);
//! - anything else (no marker and no recognisable layout, another writer's marker, a file
//!   the marker does not list — `keep.txt` added by hand): refused, naming the folder and
//!   the first such entry; `--force` does not change that.
//!
//! Whatever it holds, a target that is the current folder or holds it, the user's home
//! folder or one holding it, or `/`, is refused: replacing it would pull the ground from
//! under the shell. A target that is a symbolic link to a folder has the folder it leads to
//! replaced, the link kept. The check runs before the work ([`FolderOutput::prepare`]) and
//! again just before the swap ([`FolderOutput::commit`]), so files added while a long build
//! ran are not lost either.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The marker file in every folder output that is replaced whole.
pub const MARKER: &str = ".find-output";

/// Recognises a folder written before markers existed: the relative paths (files and
/// folders, `/`-separated) its writer would have put there, or `None` when the folder is
/// not recognisably that writer's (its identifying file missing or not its own).
pub type Legacy = fn(&Path) -> Option<BTreeSet<String>>;

/// A folder output checked before the work and swapped in after it.
#[derive(Debug, Clone)]
pub struct FolderOutput {
    /// Where the folder goes (a symbolic link followed to the folder it leads to).
    target: PathBuf,
    /// The writer, as the marker and the messages name it (`find-train pca`).
    writer: String,
    /// Whether an earlier output of the writer may be replaced (`--force`).
    force: bool,
    legacy: Option<Legacy>,
}

/// The marker's contents.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct Marker {
    writer: String,
    version: String,
    files: Vec<String>,
}

impl FolderOutput {
    /// Checks, before any work, that the folder `writer` is about to build may go to
    /// `target` (see the module docs): fails, naming the folder, when it is not free and
    /// does not hold only `writer`'s own earlier output, or holds it and `force` is not
    /// given.
    pub fn prepare(target: &Path, writer: &str, force: bool, legacy: Option<Legacy>) -> Result<FolderOutput> {
        let end = crate::io::paths::follow_links(target);
        let target = if end != target && end.is_dir() { end } else { target.to_path_buf() };
        let out = FolderOutput { target, writer: writer.to_string(), force, legacy };
        out.check()?;
        Ok(out)
    }

    /// Where the folder goes.
    pub fn path(&self) -> &Path {
        &self.target
    }

    /// A fresh temporary folder beside the target (created), to build the output in.
    pub fn temp(&self) -> Result<PathBuf> {
        let parent = match self.target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(|e| {
            Error::io(e).with_path(&parent).with_fix("choose an output folder in a writable place")
        })?;
        let name = self.target.file_name().map_or_else(|| "output".into(), |n| n.to_os_string());
        let tmp = crate::io::atomic::temp_dir_for(&parent.join(name));
        std::fs::create_dir(&tmp).map_err(|e| {
            Error::io(e).with_path(&tmp).with_fix("choose an output folder in a writable place")
        })?;
        Ok(tmp)
    }

    /// Builds the folder: `fill` writes its files into a fresh temporary folder beside the
    /// target ([`FolderOutput::temp`]), which is then moved into place
    /// ([`FolderOutput::commit`]); when `fill` fails the temporary folder is removed and the
    /// target left as it was.
    pub fn write<T>(&self, fill: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
        let tmp = self.temp()?;
        match fill(&tmp) {
            Ok(value) => {
                self.commit(&tmp)?;
                Ok(value)
            }
            Err(e) => {
                let _ = std::fs::remove_dir_all(&tmp);
                Err(e)
            }
        }
    }

    /// Writes the marker into the finished folder `tmp`, checks the target again (files
    /// may have been added while the work ran) and moves `tmp` into place
    /// ([`crate::io::atomic::replace_dir`]). On failure `tmp` is removed.
    pub fn commit(&self, tmp: &Path) -> Result<()> {
        let done = (|| {
            let mut files = Vec::new();
            walk(tmp, "", &mut files).map_err(|e| Error::io(e).with_path(tmp))?;
            files.retain(|f| f != MARKER);
            files.sort();
            let marker =
                Marker { writer: self.writer.clone(), version: env!("CARGO_PKG_VERSION").to_string(), files };
            let text = serde_json::to_string_pretty(&marker).expect("the marker serialises") + "\n";
            let path = tmp.join(MARKER);
            std::fs::write(&path, text).map_err(|e| Error::io(e).with_path(&path))?;
            self.check()
        })();
        if let Err(e) = done {
            let _ = std::fs::remove_dir_all(tmp);
            return Err(e);
        }
        crate::io::atomic::replace_dir(tmp, &self.target)
    }

    /// The check of [`FolderOutput::prepare`].
    fn check(&self) -> Result<()> {
        let dir = &self.target;
        let refuse = |why: String, fix: &str| Err(Error::invalid_argument(why).with_path(dir).with_fix(fix));
        if let Some(what) = crate::io::paths::holds_working_ground(dir) {
            let fix = if what == "the root folder" {
                "choose another -o"
            } else {
                "choose another -o (a new folder)"
            };
            return refuse(format!("is {what}: a folder output replaces its target whole"), fix);
        }
        let meta = match std::fs::symlink_metadata(dir) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
            Err(e) => return Err(Error::io(e).with_path(dir)),
            Ok(m) => m,
        };
        if !meta.is_dir() {
            return refuse("exists and is not a folder".into(), "remove it or choose another -o");
        }
        let mut entries = Vec::new();
        walk(dir, "", &mut entries).map_err(|e| Error::io(e).with_path(dir))?;
        if entries.is_empty() {
            return Ok(());
        }
        let writer = &self.writer;
        let fix = "remove it yourself or choose another -o (a new or empty folder)";
        let known: BTreeSet<String> = match read_marker(dir) {
            Some(m) if &m.writer == writer => m.files.into_iter().collect(),
            Some(m) => return refuse(format!("holds the output of {}, not of {writer}", m.writer), fix),
            None => match self.legacy.and_then(|recognise| recognise(dir)) {
                Some(k) => k,
                None => return refuse(format!("holds files {writer} did not write"), fix),
            },
        };
        if let Some(extra) = entries.iter().find(|e| *e != MARKER && !known.contains(*e)) {
            return refuse(
                format!("holds files {writer} did not write ({})", dir.join(extra).display()),
                fix,
            );
        }
        if !self.force {
            return refuse(
                format!("holds an earlier output of {writer}"),
                "pass --force to replace it, or choose another -o",
            );
        }
        Ok(())
    }
}

/// The marker of `dir`, when it has one that parses.
fn read_marker(dir: &Path) -> Option<Marker> {
    serde_json::from_str(&std::fs::read_to_string(dir.join(MARKER)).ok()?).ok()
}

/// Every entry under `dir` (files, folders, links — links not followed) as a relative
/// `/`-separated path, parents before their contents.
fn walk(dir: &Path, prefix: &str, out: &mut Vec<String>) -> std::io::Result<()> {
    let mut names: Vec<_> = std::fs::read_dir(dir)?.collect::<std::io::Result<Vec<_>>>()?;
    names.sort_by_key(|e| e.file_name());
    for e in names {
        let name = e.file_name().to_string_lossy().into_owned();
        let rel = if prefix.is_empty() { name } else { format!("{prefix}/{name}") };
        let is_dir = e.file_type()?.is_dir();
        out.push(rel.clone());
        if is_dir {
            walk(&e.path(), &rel, out)?;
        }
    }
    Ok(())
}

/// A [`Legacy`] helper: `names` when `dir` holds `key` (the layout's identifying file).
pub fn layout_of(dir: &Path, key: &str, names: &[&str]) -> Option<BTreeSet<String>> {
    dir.join(key).is_file().then(|| names.iter().map(|s| s.to_string()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn build(out: &FolderOutput, files: &[&str]) {
        let tmp = out.temp().unwrap();
        for f in files {
            std::fs::write(tmp.join(f), f).unwrap();
        }
        out.commit(&tmp).unwrap();
    }

    #[test]
    fn only_the_writers_own_output_is_replaced() {
        let base = tempfile::tempdir().unwrap();
        let target = base.path().join("ds");
        let out = FolderOutput::prepare(&target, "find-test", false, None).unwrap();
        build(&out, &["a.txt"]);
        assert!(target.join(MARKER).is_file());
        // Ours, without force: refused, naming --force; with it: replaced.
        let e = FolderOutput::prepare(&target, "find-test", false, None).unwrap_err();
        assert!(e.to_string().contains("--force"), "{e}");
        build(&FolderOutput::prepare(&target, "find-test", true, None).unwrap(), &["b.txt"]);
        assert!(target.join("b.txt").is_file() && !target.join("a.txt").exists());
        // Another writer's, or a file added by hand: refused even with force.
        let e = FolderOutput::prepare(&target, "find-other", true, None).unwrap_err();
        assert!(e.to_string().contains("find-test"), "{e}");
        std::fs::create_dir(target.join("sub")).unwrap();
        std::fs::write(target.join("sub/keep.txt"), "mine").unwrap();
        let e = FolderOutput::prepare(&target, "find-test", true, None).unwrap_err();
        assert!(e.to_string().contains("sub"), "{e}");
        // A folder without a marker: refused unless its layout is recognised.
        let old = base.path().join("old");
        std::fs::create_dir(&old).unwrap();
        std::fs::write(old.join("model.json"), "{}").unwrap();
        assert!(FolderOutput::prepare(&old, "find-test", true, None).is_err());
        let legacy: Legacy = |d| layout_of(d, "model.json", &["model.json", "w.bin"]);
        assert!(FolderOutput::prepare(&old, "find-test", true, Some(legacy)).is_ok());
        std::fs::write(old.join("notes.txt"), "mine").unwrap();
        assert!(FolderOutput::prepare(&old, "find-test", true, Some(legacy)).is_err());
        // An empty folder is used.
        let empty = base.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        assert!(FolderOutput::prepare(&empty, "find-test", false, None).is_ok());
    }

    #[test]
    fn the_root_and_the_current_folder_are_refused() {
        assert!(FolderOutput::prepare(Path::new("/"), "find-test", true, None).is_err());
        let cwd = std::env::current_dir().unwrap();
        for p in [Path::new("."), cwd.as_path(), cwd.parent().unwrap()] {
            let e = FolderOutput::prepare(p, "find-test", true, None).unwrap_err();
            assert!(e.to_string().contains("current folder"), "{}: {e}", p.display());
        }
    }
}
