//! Atomic writes: a file is written under a temporary name in its own folder and renamed
//! into place only when complete, so a reader (or make) never sees half a file and a failure
//! leaves the old target (or none). The one home of this for the library and the binaries
//! (`src/bin/common` wraps it).
//!
//! A command with several outputs stages them all in one [`Outputs`] and commits at the
//! end: nothing is renamed into place until every file is written, so a failure in the
//! last output leaves none of the others behind (and dropping an uncommitted set removes
//! its temporary files). A set that would write one file twice (two outputs naming it,
//! through links or `..` or not) is refused when the second is staged ([`crate::io::paths`]).
//!
//! A set can also write a whole folder ([`Outputs::whole_folder`], a folder of views): its
//! files are built in a temporary folder beside it and the finished folder is swapped in at
//! once, so a reader or a killed run sees the old folder or the new one, never some files
//! of each. The swap is Linux's `renameat2(RENAME_EXCHANGE)` (through rustix); where a
//! system cannot exchange, the files are renamed in one by one, as any set.
//!
//! Temporaries are named `.NAME.PID-K.tmp` (files), `.NAME.PID-K.tmpdir` (folders) and
//! `.NAME.PID-K.old` (a replaced folder being deleted) beside their target, so the next
//! write of the same target finds what a killed run left and removes it ([`sweep_stale`]).
//!
//! What the target is decides how it is written:
//! - nothing, or a regular file: the temporary file and the rename above;
//! - a symbolic link to a regular file (or a chain of them, or one that dangles): the file
//!   at the end of the links is replaced (or created), the links stay;
//! - a device, a FIFO, a socket, or a link into `/proc` (`/dev/stdout`): written directly,
//!   opened for writing at once when staged, like stdout — never renamed over, no
//!   temporary beside it (a failed write, `/dev/full`'s "no space", is an error naming it).
//!
//! Permissions: a new output has those of any file the user creates (0666 less the umask),
//! whatever the writer does (safetensors writes a private 0600 file and renames it): the
//! temporary is created here first and its mode put back on it once written. A file that is
//! replaced keeps its mode (and, where allowed, its owner), so rewriting a private 0600
//! output of a scan does not make it readable by others.
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// Makes the temporary names of one process unique.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A name beside `path`, `.NAME.PID-K.SUFFIX`, unique within the process.
fn beside(path: &Path, suffix: &str) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}-{k}.{suffix}", std::process::id()))
}

/// A temporary name beside `path`, unique within the process (pid and a counter).
pub fn temp_path(path: &Path) -> PathBuf {
    beside(path, "tmp")
}

/// A temporary folder name beside `target` (`.NAME.PID-K.tmpdir`), for a folder built whole
/// and moved into place with [`replace_dir`]. What a killed run left beside `target` is
/// removed first ([`sweep_stale`]).
pub fn temp_dir_for(target: &Path) -> PathBuf {
    sweep_stale(target);
    beside(target, "tmpdir")
}

/// The temporaries of suffixes `tmp`, `tmpdir` and `old` (see [`beside`]).
const SUFFIXES: [&str; 3] = ["tmp", "tmpdir", "old"];

/// Removes what runs that were killed left beside `path`: the files and folders named
/// `.NAME.PID-K.tmp`, `.NAME.PID-K.tmpdir` and `.NAME.PID-K.old` of processes that no longer
/// run (on systems with `/proc`; elsewhere nothing is removed, since a live writer cannot be
/// told from a dead one). A temporary of a live process, this one included, is left alone.
pub fn sweep_stale(path: &Path) {
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else { return };
    if let Some(stale) = stale_in(folder_of(path)).get(&name) {
        remove_all(stale);
    }
}

/// The folder `path` is in (`.` for a bare name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The temporaries in `dir` that runs no longer running left ([`sweep_stale`]), by the name
/// of the target they were for: one listing of the folder for every target in it.
fn stale_in(dir: &Path) -> std::collections::HashMap<String, Vec<PathBuf>> {
    let mut out: std::collections::HashMap<String, Vec<PathBuf>> = Default::default();
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return out;
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return out };
    let me = std::process::id();
    for e in entries.flatten() {
        let file = e.file_name();
        // `.NAME.PID-K.SUFFIX`, NAME itself possibly holding dots.
        let Some(rest) = file.to_str().and_then(|f| f.strip_prefix('.')) else { continue };
        let Some((head, suffix)) = rest.rsplit_once('.') else { continue };
        let Some((name, stem)) = head.rsplit_once('.') else { continue };
        let Some((pid, k)) = stem.split_once('-') else { continue };
        let (Ok(pid), Ok(_)) = (pid.parse::<u32>(), k.parse::<u64>()) else { continue };
        if name.is_empty() || !SUFFIXES.contains(&suffix) || pid == me || proc.join(pid.to_string()).exists()
        {
            continue;
        }
        out.entry(name.to_string()).or_default().push(e.path());
    }
    out
}

fn remove_all(paths: &[PathBuf]) {
    for p in paths {
        let _ = if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) };
    }
}

/// Where a write to a path goes (see the module docs).
#[derive(Debug, Clone, PartialEq)]
enum Target {
    /// A regular file at the end of the links (or nothing there yet): replaced through a
    /// temporary file beside it.
    File(PathBuf),
    /// A folder: no file can be written there.
    Folder,
    /// A device, FIFO, socket or link into `/proc`: opened and written directly.
    Direct,
}

fn target(path: &Path) -> Target {
    let end = crate::io::paths::follow_links(path);
    match std::fs::metadata(&end) {
        Ok(_) if end.starts_with("/proc") => Target::Direct,
        Ok(m) if m.is_dir() => Target::Folder,
        Ok(m) if m.is_file() => Target::File(end),
        Ok(_) => Target::Direct,
        Err(_) => Target::File(end),
    }
}

/// True when a write to `path` goes straight into it rather than through a temporary file
/// and a rename: `path` is (or links to) a device, a FIFO or a socket, or links into `/proc`
/// (`/dev/stdout`). Files a tool would put beside such an output (an OBJ's MTL, sidecars)
/// have no folder of their own to go in.
pub fn is_direct(path: &Path) -> bool {
    target(path) == Target::Direct
}

/// The mode (and owner) a staged file gets before it is renamed into place.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(not(unix), allow(dead_code))]
struct Keep {
    /// Permission bits: the replaced file's, or what the umask gives a new file.
    mode: u32,
    /// The replaced file's owner and group.
    owner: Option<(u32, u32)>,
}

/// Creates the temporary file `tmp` for `target` (so that it has the mode of any new
/// file) and says what mode and owner the finished file gets.
fn create_temp(tmp: &Path, target: &Path) -> Result<Keep> {
    let file = std::fs::File::create(tmp).map_err(|e| {
        let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if e.kind() == std::io::ErrorKind::NotFound && !parent.exists() {
            return Error::io(e)
                .with_path(target)
                .at(format!("the folder {} does not exist", parent.display()))
                .with_fix(format!("create it first (mkdir -p {}) or write elsewhere", parent.display()));
        }
        Error::io(e)
            .with_path(target)
            .at("creating the temporary file beside it")
            .with_fix("write to a folder you can create files in")
    })?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let new = file.metadata().map_err(|e| Error::io(e).with_path(tmp))?;
        Ok(match std::fs::symlink_metadata(target) {
            Ok(old) if old.is_file() => {
                Keep { mode: old.mode() & 0o7777, owner: Some((old.uid(), old.gid())) }
            }
            _ => Keep { mode: new.mode() & 0o7777, owner: None },
        })
    }
    #[cfg(not(unix))]
    {
        let _ = file;
        Ok(Keep { mode: 0, owner: None })
    }
}

impl Keep {
    /// Gives the written temporary file its mode (and owner, where the system allows it).
    fn apply(&self, tmp: &Path) -> Result<()> {
        #[cfg(unix)]
        {
            use std::os::unix::fs::{MetadataExt, PermissionsExt};
            if let Some((uid, gid)) = self.owner {
                let now = std::fs::metadata(tmp).map_err(|e| Error::io(e).with_path(tmp))?;
                if (now.uid(), now.gid()) != (uid, gid) {
                    // Only root may give a file away; others keep their own.
                    let _ = std::os::unix::fs::chown(tmp, Some(uid), Some(gid));
                }
            }
            std::fs::set_permissions(tmp, std::fs::Permissions::from_mode(self.mode))
                .map_err(|e| Error::io(e).with_path(tmp).at("setting the permissions"))?;
        }
        #[cfg(not(unix))]
        let _ = tmp;
        Ok(())
    }
}

/// Files written under temporary names, renamed into place together by [`Outputs::commit`].
#[derive(Debug, Default)]
pub struct Outputs {
    /// (temporary, final) in the order staged.
    staged: Vec<(PathBuf, PathBuf)>,
    /// What each output staged so far names (files written directly included), so that
    /// one file is never written twice by one set.
    written: std::collections::HashMap<crate::io::paths::Identity, PathBuf>,
    /// The stale temporaries of each folder written into, listed once ([`stale_in`]; a
    /// listing per file made 32,000 views take over 200 s).
    stale: std::collections::HashMap<PathBuf, std::collections::HashMap<String, Vec<PathBuf>>>,
    /// The folders written whole ([`Outputs::whole_folder`]).
    whole: Vec<Whole>,
}

/// A folder a set writes whole.
#[derive(Debug)]
struct Whole {
    /// The folder as given, and at the end of its links.
    given: PathBuf,
    dir: PathBuf,
    /// Where its files are staged: `.NAME.PID-K.tmpdir` beside it.
    tmp: PathBuf,
    /// The names staged into it.
    names: std::collections::BTreeSet<std::ffi::OsString>,
}

impl Whole {
    /// True when `dir` may be replaced by the staged folder: it does not exist, or holds
    /// nothing but regular files of the staged names (no other file, no folder or link, no
    /// live writer's temporary).
    fn replaceable(&self) -> bool {
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return !self.dir.exists();
        };
        entries.into_iter().all(|e| {
            e.is_ok_and(|e| e.file_type().is_ok_and(|t| t.is_file()) && self.names.contains(&e.file_name()))
        })
    }

    /// Puts the staged folder in place of `dir` when [`Whole::replaceable`]: renamed in
    /// where there is none, exchanged with it at once (its permissions kept, the old one then
    /// removed) where there is. False when it was not (the files are then renamed in one by
    /// one).
    fn swap_in(&self) -> Result<bool> {
        if !self.replaceable() {
            return Ok(false);
        }
        if !self.dir.exists() {
            std::fs::rename(&self.tmp, &self.dir)
                .map_err(|e| Error::io(e).with_path(&self.dir).at("moving the finished folder into place"))?;
            return Ok(true);
        }
        if let Ok(m) = std::fs::metadata(&self.dir) {
            let _ = std::fs::set_permissions(&self.tmp, m.permissions());
        }
        if exchange(&self.tmp, &self.dir).is_err() {
            return Ok(false);
        }
        std::fs::remove_dir_all(&self.tmp)
            .map_err(|e| Error::io(e).with_path(&self.tmp).at("removing the replaced folder"))?;
        Ok(true)
    }
}

/// Swaps two paths at once (Linux's `renameat2` with `RENAME_EXCHANGE`). An error where the
/// system or the file system cannot; the caller falls back.
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{renameat_with, RenameFlags, CWD};
        renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE).map_err(std::io::Error::from)
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = (a, b);
        Err(std::io::ErrorKind::Unsupported.into())
    }
}

impl Outputs {
    /// An empty set.
    pub fn new() -> Self {
        Outputs::default()
    }

    /// Declares that the files this set stages into `dir` make up the whole of that folder
    /// (a folder of views): they are staged in a temporary folder beside it, and at the
    /// commit, when `dir` holds nothing but files of the staged names (or does not exist),
    /// the finished folder replaces it at once (see the module docs). A `dir` that holds
    /// anything else has the files renamed in one by one, its other entries kept. A `dir`
    /// that cannot be replaced whole (the current, home or root folder or one holding them,
    /// a mount point) is written into file by file. `dir` is created where missing.
    pub fn whole_folder(&mut self, dir: &Path) -> Result<()> {
        let resolved = crate::io::paths::follow_links(dir);
        let meta = std::fs::metadata(&resolved);
        if meta.as_ref().is_ok_and(|m| !m.is_dir()) {
            return Err(Error::invalid_argument("exists and is not a folder")
                .with_path(dir)
                .with_fix("remove it or name a folder"));
        }
        let parent = folder_of(&resolved).to_path_buf();
        let create = |d: &Path| {
            std::fs::create_dir_all(d).map_err(|e| {
                Error::io(e)
                    .with_path(d)
                    .at("creating the folder")
                    .with_fix("write to a folder you can create")
            })
        };
        create(&parent)?;
        #[cfg(unix)]
        let mount_point = {
            use std::os::unix::fs::MetadataExt;
            let dev = |p: &Path| std::fs::metadata(p).map(|m| m.dev()).ok();
            meta.is_ok() && dev(&resolved) != dev(&parent)
        };
        #[cfg(not(unix))]
        let mount_point = false;
        if mount_point || crate::io::paths::holds_working_ground(&resolved).is_some() {
            return create(&resolved);
        }
        let tmp = temp_dir_for(&resolved);
        create(&tmp)?;
        self.whole.push(Whole { given: dir.to_path_buf(), dir: resolved, tmp, names: Default::default() });
        Ok(())
    }

    /// Writes `path` now, by calling `write` on a temporary path in the same folder; it is
    /// renamed into place by [`Outputs::commit`]. On failure the temporary file is removed.
    /// A `path` that is a device, a FIFO or a socket ([`is_direct`]) is written directly
    /// now. A `path` this set has staged already (under any name) is refused.
    pub fn stage(&mut self, path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
        use crate::io::paths::Identity;
        let id = crate::io::paths::identity(path);
        if id != Identity::Special {
            if let Some(first) = self.written.get(&id) {
                return Err(Error::invalid_argument(format!(
                    "two outputs of this command name one file (also written as {})",
                    first.display()
                ))
                .with_path(path)
                .with_fix("give each output its own file"));
            }
        }
        let fin = match target(path) {
            Target::Direct => {
                write(path).map_err(|e| e.with_path(path).at("writing into it (not a regular file)"))?;
                self.written.insert(id, path.to_path_buf());
                return Ok(());
            }
            Target::Folder => {
                return Err(Error::invalid_argument("is a folder, not a file")
                    .with_path(path)
                    .with_fix("name a file to write (or remove the folder)"));
            }
            Target::File(fin) => fin,
        };
        let dir = folder_of(&fin).to_path_buf();
        let stale = self.stale.entry(dir).or_insert_with_key(|d| stale_in(d));
        if let Some(paths) = fin.file_name().and_then(|n| stale.remove(n.to_string_lossy().as_ref())) {
            remove_all(&paths);
        }
        let whole = self.whole.iter_mut().find(|w| {
            folder_of(&fin) == w.dir || (folder_of(path) == w.given && fin.parent() == path.parent())
        });
        let tmp = match (whole, fin.file_name()) {
            (Some(w), Some(name)) => {
                w.names.insert(name.to_os_string());
                w.tmp.join(name)
            }
            _ => temp_path(&fin),
        };
        let keep = create_temp(&tmp, &fin)?;
        if let Err(e) = write(&tmp).and_then(|()| keep.apply(&tmp)) {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
        self.staged.push((tmp, fin));
        self.written.insert(id, path.to_path_buf());
        Ok(())
    }

    /// Renames every staged file into place, in the order staged. A rename that fails
    /// stops there: the rest are removed, the error names the file.
    ///
    /// A set of more than one file is renamed holding an exclusive lock on each folder it
    /// goes into (`flock`, taken in path order), so that two runs writing the same outputs
    /// at once leave all of one run's files, never a mesh of one and a map of the other
    /// (4 of 20 rounds of two concurrent `find-template-resample -o m.ply --map m.npy`
    /// did). Where a folder cannot be locked the renames go ahead unlocked.
    ///
    /// A folder written whole ([`Outputs::whole_folder`]) is swapped in first, under a lock
    /// on the folder that holds it.
    pub fn commit(mut self) -> Result<()> {
        let mut staged = std::mem::take(&mut self.staged);
        let wholes = std::mem::take(&mut self.whole);
        let folders = staged.iter().map(|(_, fin)| folder_of(fin).to_path_buf());
        let folders = folders.map(|d| match wholes.iter().find(|w| w.dir == d) {
            Some(w) => folder_of(&w.dir).to_path_buf(),
            None => d,
        });
        let _locks = if staged.len() > 1 || !wholes.is_empty() { lock_folders(folders) } else { Vec::new() };
        let done = (|| {
            for w in &wholes {
                if w.swap_in()? {
                    staged.retain(|(tmp, _)| !tmp.starts_with(&w.tmp));
                }
            }
            Ok(())
        })();
        let remove_wholes = || {
            for w in &wholes {
                let _ = std::fs::remove_dir_all(&w.tmp);
            }
        };
        if let Err(e) = done {
            for (t, _) in &staged {
                let _ = std::fs::remove_file(t);
            }
            remove_wholes();
            return Err(e);
        }
        let renamed = Self::rename_all(staged);
        remove_wholes();
        renamed
    }

    /// Renames each staged file into place, in order (see [`Outputs::commit`]).
    fn rename_all(staged: Vec<(PathBuf, PathBuf)>) -> Result<()> {
        let pause = if staged.len() > 1 { debug_commit_pause() } else { None };
        let mut it = staged.into_iter();
        let mut first = true;
        while let Some((tmp, path)) = it.next() {
            if let Some(p) = pause.filter(|_| !first) {
                std::thread::sleep(p);
            }
            first = false;
            if let Err(e) = std::fs::rename(&tmp, &path) {
                let _ = std::fs::remove_file(&tmp);
                for (t, _) in it {
                    let _ = std::fs::remove_file(t);
                }
                return Err(Error::io(e).with_path(&path).at("moving the finished file into place"));
            }
        }
        Ok(())
    }
}

/// `FIND_DEBUG_COMMIT_PAUSE_MS`: a pause between the renames of a multi-file commit, for the
/// tests that run two writers at once (it widens the window the lock closes).
fn debug_commit_pause() -> Option<std::time::Duration> {
    let ms: u64 = std::env::var("FIND_DEBUG_COMMIT_PAUSE_MS").ok()?.parse().ok()?;
    Some(std::time::Duration::from_millis(ms.min(10_000)))
}

/// Exclusive locks on the folders the staged files go into, in path order (so two sets
/// never wait on each other crosswise); released when the files are dropped.
fn lock_folders(folders: impl Iterator<Item = PathBuf>) -> Vec<std::fs::File> {
    let folders: std::collections::BTreeSet<PathBuf> = folders.collect();
    folders
        .iter()
        .filter_map(|d| {
            let f = std::fs::File::open(d).ok()?;
            f.lock().ok()?;
            Some(f)
        })
        .collect()
}

impl Drop for Outputs {
    /// An uncommitted set leaves nothing behind.
    fn drop(&mut self) {
        for (tmp, _) in &self.staged {
            let _ = std::fs::remove_file(tmp);
        }
        for w in &self.whole {
            let _ = std::fs::remove_dir_all(&w.tmp);
        }
    }
}

/// Writes `path` by calling `write` on a temporary path in the same folder, then renaming
/// it into place; on failure the temporary file is removed and `path` is left as it was.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let mut o = Outputs::new();
    o.stage(path, write)?;
    o.commit()
}

/// Moves the finished folder `new` to `target`, replacing a folder already there: the two
/// are exchanged at once where the system can (Linux's `renameat2` exchange; the old one, now at `new`,
/// then deleted); elsewhere, so that at every moment one of them is whole at `target` or
/// beside it, the old one is renamed aside first, the new one renamed in, and only then the
/// old one deleted (a kill during the delete leaves the new folder in place and a
/// `.NAME.PID-K.old` or `.NAME.PID-K.tmpdir` to remove). On
/// failure `new` is removed and the old folder put back. The new folder gets the old one's
/// permissions. Whether `target` may be replaced at all is [`crate::io::folder`]'s to say.
pub fn replace_dir(new: &Path, target: &Path) -> Result<()> {
    sweep_stale(target);
    let old = target.exists().then(|| beside(target, "old"));
    if let Some(old) = &old {
        // The new folder keeps the old one's permissions (a private folder stays private).
        if let Ok(m) = std::fs::metadata(target) {
            let _ = std::fs::set_permissions(new, m.permissions());
        }
        // Where the system can, the two are exchanged at once: no moment without a folder.
        if exchange(new, target).is_ok() {
            return std::fs::remove_dir_all(new)
                .map_err(|e| Error::io(e).with_path(new).at("removing the replaced folder"));
        }
        if let Err(e) = std::fs::rename(target, old) {
            let _ = std::fs::remove_dir_all(new);
            return Err(Error::io(e).with_path(target).at("moving the old folder aside"));
        }
    }
    if let Err(e) = std::fs::rename(new, target) {
        let _ = std::fs::remove_dir_all(new);
        if let Some(old) = &old {
            let _ = std::fs::rename(old, target);
        }
        return Err(Error::io(e).with_path(target).at("moving the finished folder into place"));
    }
    if let Some(old) = &old {
        std::fs::remove_dir_all(old)
            .map_err(|e| Error::io(e).with_path(old).at("removing the replaced folder"))?;
    }
    Ok(())
}

/// [`write_atomic`] of a text.
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |tmp| std::fs::write(tmp, text).map_err(|e| Error::io(e).with_path(tmp)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_next_write_removes_what_a_killed_run_left() {
        let dir = std::env::temp_dir().join(format!("find-sweep-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("out.ply");
        // A pid that runs no process (above the kernel's pid_max, 2^22).
        let dead = 4_194_400u32;
        let stale = [format!(".out.ply.{dead}-0.tmp"), format!(".out.ply.{dead}-3.old")];
        std::fs::write(dir.join(&stale[0]), "half").unwrap();
        std::fs::create_dir_all(dir.join(&stale[1]).join("inner")).unwrap();
        // Not ours to remove: a live process's temporary, another target's, another name.
        let live = format!(".out.ply.{}-0.tmp", std::process::id());
        let keep = [format!(".other.ply.{dead}-0.tmp"), "out.ply.bak".to_string(), live];
        for k in &keep {
            std::fs::write(dir.join(k), "keep").unwrap();
        }
        write_text(&p, "new").unwrap();
        for s in &stale {
            assert!(!dir.join(s).exists(), "{s} is left");
        }
        for k in &keep {
            assert!(dir.join(k).exists(), "{k} was removed");
        }
        // A set of outputs in one folder, names with dots: the folder is listed once, each
        // target's own stale temporaries go.
        let more = [format!(".a.b.npy.{dead}-7.tmp"), format!(".c.{dead}-1.tmpdir")];
        for m in &more {
            std::fs::write(dir.join(m), "half").unwrap();
        }
        let mut o = Outputs::new();
        for name in ["a.b.npy", "c", "other.ply"] {
            o.stage(&dir.join(name), |t| std::fs::write(t, "x").map_err(Error::io)).unwrap();
        }
        o.commit().unwrap();
        for gone in more.iter().chain([&keep[0]]) {
            assert!(!dir.join(gone).exists(), "{gone} is left");
        }
        assert!(dir.join(&keep[2]).exists(), "the live temporary was removed");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn replacing_a_folder_keeps_one_whole() {
        let base = std::env::temp_dir().join(format!("find-replace-{}", std::process::id()));
        let (target, new) = (base.join("ds"), base.join(".ds.tmp"));
        for (dir, text) in [(&target, "old"), (&new, "new")] {
            std::fs::create_dir_all(dir).unwrap();
            std::fs::write(dir.join("f.txt"), text).unwrap();
        }
        replace_dir(&new, &target).unwrap();
        assert_eq!(std::fs::read_to_string(target.join("f.txt")).unwrap(), "new");
        assert_eq!(std::fs::read_dir(&base).unwrap().count(), 1, "the old folder and the temporary are gone");
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn a_whole_folder_is_created_swapped_or_written_into() {
        let base = tempfile::tempdir().unwrap();
        let views = base.path().join("views");
        let stage_all = |o: &mut Outputs, text: &str| {
            for name in ["0.txt", "1.txt"] {
                o.stage(&views.join(name), |t| std::fs::write(t, text).map_err(Error::io)).unwrap();
            }
        };
        // Dropped before the commit: no folder, no temporary.
        let mut o = Outputs::new();
        o.whole_folder(&views).unwrap();
        stage_all(&mut o, "a");
        drop(o);
        assert_eq!(std::fs::read_dir(base.path()).unwrap().count(), 0);
        // Missing: created with the files; then replaced whole (a new folder, the files new).
        let mut inodes = Vec::new();
        for text in ["a", "b"] {
            let mut o = Outputs::new();
            o.whole_folder(&views).unwrap();
            stage_all(&mut o, text);
            assert!(!views.join("0.txt").exists() || text == "b", "nothing in place before the commit");
            o.commit().unwrap();
            assert_eq!(std::fs::read_to_string(views.join("1.txt")).unwrap(), text);
            assert_eq!(std::fs::read_dir(base.path()).unwrap().count(), 1, "no temporary beside it");
            #[cfg(unix)]
            inodes.push(std::os::unix::fs::MetadataExt::ino(&std::fs::metadata(&views).unwrap()));
        }
        #[cfg(target_os = "linux")]
        assert_ne!(inodes[0], inodes[1], "the second folder was swapped in, not written into");
        // A subfolder of the user's: the files are renamed in beside it.
        std::fs::create_dir(views.join("mine")).unwrap();
        let mut o = Outputs::new();
        o.whole_folder(&views).unwrap();
        stage_all(&mut o, "c");
        o.commit().unwrap();
        assert!(views.join("mine").is_dir());
        assert_eq!(std::fs::read_to_string(views.join("0.txt")).unwrap(), "c");
        assert_eq!(std::fs::read_dir(base.path()).unwrap().count(), 1);
        // A file where the folder should be: refused.
        let file = base.path().join("file");
        std::fs::write(&file, "x").unwrap();
        assert!(Outputs::new().whole_folder(&file).is_err());
    }

    #[test]
    fn a_set_is_renamed_together_or_not_at_all() {
        let dir = std::env::temp_dir().join(format!("find-outputs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("a.txt"), dir.join("b.txt"));
        let mut o = Outputs::new();
        o.stage(&a, |t| std::fs::write(t, "a").map_err(Error::io)).unwrap();
        assert!(!a.exists(), "nothing in place before the commit");
        let e = o.stage(&b, |_| Err(Error::invalid_data("b fails")));
        assert!(e.is_err());
        drop(o);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "a failed set leaves nothing");
        let mut o = Outputs::new();
        o.stage(&a, |t| std::fs::write(t, "a").map_err(Error::io)).unwrap();
        o.stage(&b, |t| std::fs::write(t, "b").map_err(Error::io)).unwrap();
        o.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "b");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn one_file_is_never_staged_twice() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("sub")).unwrap();
        let mut o = Outputs::new();
        o.stage(&d.join("a.txt"), |t| std::fs::write(t, "a").map_err(Error::io)).unwrap();
        let e = o.stage(&d.join("sub/../a.txt"), |t| std::fs::write(t, "b").map_err(Error::io)).unwrap_err();
        assert!(e.to_string().contains("two outputs"), "{e}");
        o.commit().unwrap();
        assert_eq!(std::fs::read_to_string(d.join("a.txt")).unwrap(), "a");
    }

    #[cfg(unix)]
    #[test]
    fn links_devices_and_modes() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // A link to a file: the file is replaced, the link kept; a private file stays so.
        std::fs::write(d.join("real.txt"), "old").unwrap();
        std::fs::set_permissions(d.join("real.txt"), std::fs::Permissions::from_mode(0o600)).unwrap();
        std::os::unix::fs::symlink("real.txt", d.join("link.txt")).unwrap();
        // A writer that makes its own private file and renames it over the path (safetensors).
        let private = |t: &Path| {
            let p = t.with_extension("private");
            std::fs::write(&p, "new").map_err(Error::io)?;
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).map_err(Error::io)?;
            std::fs::rename(&p, t).map_err(Error::io)
        };
        write_atomic(&d.join("link.txt"), private).unwrap();
        assert!(std::fs::symlink_metadata(d.join("link.txt")).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read_to_string(d.join("real.txt")).unwrap(), "new");
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&d.join("real.txt")), 0o600);
        // A new file gets what the umask gives any file, not the writer's 0600.
        std::fs::write(d.join("plain"), "").unwrap();
        write_atomic(&d.join("new.txt"), private).unwrap();
        assert_eq!(mode(&d.join("new.txt")), mode(&d.join("plain")));
        // A link to a device is written into, with nothing beside it.
        std::os::unix::fs::symlink("/dev/null", d.join("null")).unwrap();
        assert!(is_direct(&d.join("null")) && !is_direct(&d.join("real.txt")) && !is_direct(&d.join("none")));
        let before = std::fs::read_dir(d).unwrap().count();
        write_text(&d.join("null"), "discarded").unwrap();
        assert_eq!(std::fs::read_dir(d).unwrap().count(), before);
        assert!(std::fs::symlink_metadata(d.join("null")).unwrap().file_type().is_symlink());
    }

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
