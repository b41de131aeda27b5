//! Where a path leads: the one place that decides whether two paths name one file, and
//! whether a path lies inside a folder, for the checks that keep a command from writing
//! over its own inputs or two of its outputs over each other (the binaries' path check,
//! [`crate::io::Outputs`], the folder outputs of [`crate::io::folder`]).
//!
//! A path that exists is known by its device and inode, so symbolic links, `.` and `..`
//! and hard links all lead to the same identity. A path that does not exist yet is known
//! by its resolved form: its nearest existing ancestor resolved (symbolic links followed),
//! the rest appended with `.` and `..` taken lexically. Devices, FIFOs and sockets have no
//! identity for these checks: writing to `/dev/null` twice, or reading a terminal that is
//! also written, loses nothing.

use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};

/// What a path names, for comparing with another.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Identity {
    /// An existing file or folder: its device and inode.
    Existing {
        /// The device.
        dev: u64,
        /// The inode.
        ino: u64,
    },
    /// A path where nothing exists yet, resolved ([`resolve`]).
    New(PathBuf),
    /// A device, FIFO or socket (or something that cannot be examined): never the same as
    /// anything.
    Special,
}

/// The identity of `path` (see the module docs).
pub fn identity(path: &Path) -> Identity {
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() || m.is_dir() => existing(&m),
        Ok(_) => Identity::Special,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => match std::fs::symlink_metadata(path) {
            // A dangling link: the file it would create.
            Ok(_) => Identity::New(resolve(&follow_links(path))),
            Err(_) => Identity::New(resolve(path)),
        },
        Err(_) => Identity::Special,
    }
}

#[cfg(unix)]
fn existing(m: &std::fs::Metadata) -> Identity {
    use std::os::unix::fs::MetadataExt;
    Identity::Existing { dev: m.dev(), ino: m.ino() }
}

#[cfg(not(unix))]
fn existing(_: &std::fs::Metadata) -> Identity {
    Identity::Special
}

/// True when `a` and `b` name one file or folder (see the module docs; devices, FIFOs and
/// sockets never do).
pub fn same(a: &Path, b: &Path) -> bool {
    match (identity(a), identity(b)) {
        (Identity::Special, _) | (_, Identity::Special) => false,
        (x, y) => x == y,
    }
}

/// `path` made absolute and resolved as far as it exists: its nearest existing ancestor
/// with symbolic links followed ([`std::fs::canonicalize`]), then the components that do
/// not exist yet, `.` skipped and `..` taken lexically.
pub fn resolve(path: &Path) -> PathBuf {
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().map(|d| d.join(path)).unwrap_or_else(|_| path.to_path_buf())
    };
    let mut rest = Vec::new();
    let mut base = absolute.as_path();
    loop {
        if let Ok(real) = std::fs::canonicalize(base) {
            let mut out = real;
            for c in rest.iter().rev() {
                match c {
                    Component::ParentDir => {
                        out.pop();
                    }
                    Component::Normal(n) => out.push(n),
                    _ => {}
                }
            }
            return out;
        }
        match (base.parent(), base.components().next_back()) {
            (Some(parent), Some(last)) => {
                rest.push(last);
                base = parent;
            }
            _ => return lexical(&absolute),
        }
    }
}

/// `.` and `..` taken lexically.
fn lexical(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => out.push(c.as_os_str()),
        }
    }
    out
}

/// Follows the symbolic links at `path` (a chain of up to 40) to the path at its end,
/// which may not exist. A link into `/proc` (such as `/dev/stdout`) is not followed: its
/// text is not a path the kernel would open.
pub fn follow_links(path: &Path) -> PathBuf {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        if p.starts_with("/proc") {
            return p;
        }
        let Ok(m) = std::fs::symlink_metadata(&p) else { return p };
        if !m.file_type().is_symlink() {
            return p;
        }
        let Ok(target) = std::fs::read_link(&p) else { return p };
        p = if target.is_absolute() {
            target
        } else {
            match p.parent() {
                Some(d) if !d.as_os_str().is_empty() => d.join(target),
                _ => target,
            }
        };
    }
    p
}

/// What replacing the folder `dir` whole would pull from under the user, if anything: `dir`
/// (resolved) is the root folder, or is the current folder or holds it, or is the user's
/// home folder or holds it. The one rule for every folder replaced whole (a folder output,
/// a folder of views swapped in at once).
pub fn holds_working_ground(dir: &Path) -> Option<&'static str> {
    let resolved = resolve(dir);
    if resolved.parent().is_none() {
        return Some("the root folder");
    }
    if let Ok(cwd) = std::env::current_dir().and_then(std::fs::canonicalize) {
        if cwd.starts_with(&resolved) {
            return Some("the current folder or holds it");
        }
    }
    if let Some(home) = std::env::var_os("HOME").filter(|h| !h.is_empty()) {
        if std::fs::canonicalize(&home).is_ok_and(|h| h.starts_with(&resolved)) {
            return Some("your home folder or holds it");
        }
    }
    None
}

/// True when `path` is `dir` or lies inside it, both resolved ([`resolve`]).
pub fn lies_in(path: &Path, dir: &Path) -> bool {
    resolve(path).starts_with(resolve(dir))
}

/// True for the path `-` (stdin for an input, stdout for an output).
pub fn is_stdio(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Refuses more than one input read from `-` (a usage error): stdin can be read once.
/// `inputs` are the flags and their paths.
pub fn one_stdin(inputs: &[(&str, &Path)]) -> crate::Result<()> {
    let mut from_stdin = inputs.iter().filter(|(_, p)| is_stdio(p)).map(|(flag, _)| *flag);
    match (from_stdin.next(), from_stdin.next()) {
        (Some(a), Some(b)) => Err(crate::Error::usage(format!(
            "{a} and {b} both read stdin (`-`), which can be read once: give one of them as a file"
        ))),
        _ => Ok(()),
    }
}

/// Where output `i` of `n` goes when one flag names them all: `output` itself for one,
/// else `OUT-000.ply`, `OUT-001.ply`, … beside it (the extension kept, `ply` without one).
/// `-` (stdout) holds one output only: more are refused as a usage error.
pub fn numbered(output: &Path, i: usize, n: usize) -> crate::Result<PathBuf> {
    if n == 1 {
        return Ok(output.to_path_buf());
    }
    if is_stdio(output) {
        return Err(crate::Error::usage(format!(
            "{n} codes make {n} meshes, and stdout (`-o -`) holds one: give -o OUT.ply"
        )));
    }
    let stem = output.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let ext = output.extension().map(|s| s.to_string_lossy().into_owned()).unwrap_or("ply".into());
    Ok(output.with_file_name(format!("{stem}-{i:03}.{ext}")))
}

/// What a command does with a path it was given, for [`CommandPaths`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A file read.
    Input,
    /// A folder whose files are read.
    InputFolder,
    /// A file written (replaced whole, atomically).
    Output,
    /// A folder the command writes files of its own naming into (`000.png`, …), keeping
    /// what else is there.
    OutputFolder,
    /// A folder built whole and swapped in: whatever was in it is replaced.
    ReplacedFolder,
}

/// The paths of one command with their flags and roles, checked once right after parsing,
/// before any work ([`CommandPaths::check`]): no two outputs may name one file and no output may
/// name an input, whatever the spelling (symbolic links, `.` and `..`, hard links:
/// this module). `-` (stdin, stdout) is exempt, and so are devices and FIFOs
/// (`/dev/null` twice loses nothing). Files a command derives from a flag (a sidecar
/// `T.json` beside `--transform T.npy`) are outputs too.
#[derive(Debug, Default)]
pub struct CommandPaths(Vec<(String, PathBuf, Role)>);

impl CommandPaths {
    /// No paths yet.
    pub fn new() -> Self {
        CommandPaths::default()
    }

    /// Adds `path`, given by `flag` (`-o`, `--map`, `the input`), in `role`.
    pub fn add(mut self, flag: impl Into<String>, path: impl AsRef<Path>, role: Role) -> Self {
        self.0.push((flag.into(), path.as_ref().to_path_buf(), role));
        self
    }

    /// [`CommandPaths::add`] of an optional path.
    pub fn opt(self, flag: impl Into<String>, path: Option<impl AsRef<Path>>, role: Role) -> Self {
        match path {
            Some(p) => self.add(flag, p, role),
            None => self,
        }
    }

    /// [`CommandPaths::add`] of several paths under one flag.
    pub fn all<P: AsRef<Path>>(mut self, flag: &str, paths: impl IntoIterator<Item = P>, role: Role) -> Self {
        for p in paths {
            self = self.add(flag, p, role);
        }
        self
    }

    /// [`CommandPaths::add`] of several paths, each under its own name.
    pub fn named(mut self, paths: impl IntoIterator<Item = (String, PathBuf)>, role: Role) -> Self {
        for (flag, p) in paths {
            self = self.add(flag, p, role);
        }
        self
    }

    /// Fails with a usage error ([`Error::usage`], exit 2) naming both flags when two outputs name one file,
    /// an output names an input, or something lies inside a folder that is replaced whole;
    /// when an output folder is also an input folder (its files could be named alike).
    pub fn check(&self) -> Result<()> {
        struct Item<'a> {
            flag: &'a str,
            path: &'a Path,
            role: Role,
            id: Identity,
            resolved: PathBuf,
        }
        let items: Vec<Item> = self
            .0
            .iter()
            .filter(|(_, p, _)| p.as_os_str() != "-")
            .map(|(flag, path, role)| Item {
                flag,
                path,
                role: *role,
                id: identity(path),
                resolved: resolve(path),
            })
            .collect();
        // One file named twice: by identity, in the order given (linear in the paths, for
        // thousands of scans).
        let mut seen: std::collections::HashMap<&Identity, Vec<usize>> = std::collections::HashMap::new();
        for (j, y) in items.iter().enumerate() {
            if y.id == Identity::Special {
                continue;
            }
            let earlier = seen.entry(&y.id).or_default();
            for &i in earlier.iter() {
                let x = &items[i];
                let message = match (x.role, y.role) {
                    (Role::Output, Role::Output) => format!(
                        "{} and {} both name {}: give each output its own file",
                        x.flag,
                        y.flag,
                        x.path.display()
                    ),
                    (Role::Output, Role::Input) | (Role::Input, Role::Output) => {
                        let (o, i) = if x.role == Role::Output { (x, y) } else { (y, x) };
                        format!(
                            "{} and {} name one file, {}: an output must not overwrite an input; \
                             write {} to another file",
                            o.flag,
                            i.flag,
                            o.path.display(),
                            o.flag
                        )
                    }
                    (Role::OutputFolder, Role::InputFolder) | (Role::InputFolder, Role::OutputFolder) => {
                        let (o, i) = if x.role == Role::OutputFolder { (x, y) } else { (y, x) };
                        format!(
                            "{} and {} name one folder, {}: its files would be written over the inputs; \
                             choose another folder for {}",
                            o.flag,
                            i.flag,
                            o.path.display(),
                            o.flag
                        )
                    }
                    _ => continue,
                };
                return Err(Error::usage(message));
            }
            earlier.push(j);
        }
        // Anything inside a folder that is replaced whole (few such folders: one per tool).
        for (i, f) in items.iter().enumerate().filter(|(_, f)| f.role == Role::ReplacedFolder) {
            for (j, y) in items.iter().enumerate() {
                if i == j || !y.resolved.starts_with(&f.resolved) {
                    continue;
                }
                let fix = match y.role {
                    Role::Input | Role::InputFolder => format!("choose another folder for {}", f.flag),
                    _ => format!("write {} outside it", y.flag),
                };
                return Err(Error::usage(format!(
                    "{} {} lies inside {} {}, which is replaced whole: {fix}",
                    y.flag,
                    y.path.display(),
                    f.flag,
                    f.path.display()
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_outputs_lie_beside_the_one_named() {
        let out = Path::new("dir/s.obj");
        assert_eq!(numbered(out, 0, 1).unwrap(), out);
        assert_eq!(numbered(out, 7, 12).unwrap(), Path::new("dir/s-007.obj"));
        assert_eq!(numbered(Path::new("s"), 1, 2).unwrap(), Path::new("s-001.ply"));
        assert_eq!(numbered(Path::new("-"), 0, 1).unwrap(), Path::new("-"));
        assert_eq!(numbered(Path::new("-"), 0, 2).unwrap_err().kind(), crate::ErrorKind::Usage);
    }

    #[test]
    fn links_dots_and_hard_links_are_one_file() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("sub")).unwrap();
        std::fs::write(d.join("a.ply"), "x").unwrap();
        std::fs::hard_link(d.join("a.ply"), d.join("hard.ply")).unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(d.join("a.ply"), d.join("link.ply")).unwrap();
        let a = d.join("a.ply");
        for other in [d.join("sub/../a.ply"), d.join("./a.ply"), d.join("hard.ply"), d.join("link.ply")] {
            assert!(same(&a, &other), "{}", other.display());
        }
        assert!(!same(&a, &d.join("sub/a.ply")));
        // Files that do not exist yet: by their resolved folder and name.
        assert!(same(&d.join("new.npy"), &d.join("sub/../new.npy")));
        assert!(same(&d.join("x/y/new.npy"), &d.join("x/z/../y/./new.npy")));
        assert!(!same(&d.join("new.npy"), &d.join("new.json")));
        assert!(lies_in(&d.join("sub/new/x.png"), &d.join("sub")));
        assert!(lies_in(&d.join("sub"), &d.join("sub/.")));
        assert!(!lies_in(&d.join("subway"), &d.join("sub")));
    }

    #[cfg(unix)]
    #[test]
    fn devices_are_never_the_same_file() {
        assert!(!same(Path::new("/dev/null"), Path::new("/dev/null")));
    }
}
