//! The library's one error type.
//!
//! Every failure the library reports is an [`Error`]: a [`ErrorKind`] saying what
//! sort of problem it is, the file it concerns (when there is one), the place in that
//! file or mesh (a line, an element, a face index), what went wrong, and — when there
//! is one — the fix. Its `Display` puts these on one line:
//!
//! ```text
//! scan.ply: face 12: vertex index 9001 is out of range (the mesh has 8000 vertices); fix: re-export the mesh
//! ```
//!
//! Binaries print that line once, prefixed with the tool's name, and map
//! [`Error::exit_code`] to the process exit status.

use std::fmt;
use std::path::{Path, PathBuf};

/// A specialised `Result` whose error is [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What sort of failure an [`Error`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// Reading or writing a file failed at the operating-system level.
    Io,
    /// A file's contents do not follow its format (truncated, garbage, wrong header).
    Parse,
    /// The data parsed but is not a usable mesh or array (indices out of range, NaN, empty).
    InvalidData,
    /// An argument or option is outside what the operation supports.
    InvalidArgument,
    /// The operation could not reach what was asked of it (e.g. a face count).
    Unreachable,
    /// The arguments cannot run together, whatever the files hold (two outputs naming one
    /// file, an output over an input): a usage error, exit status 2.
    Usage,
}

/// The library's error: what went wrong, where, and how to fix it.
#[derive(Debug)]
pub struct Error {
    kind: ErrorKind,
    path: Option<PathBuf>,
    place: Option<String>,
    message: String,
    fix: Option<String>,
    source: Option<Box<dyn std::error::Error + Send + Sync + 'static>>,
}

impl Error {
    /// A new error of `kind` with a message saying what went wrong.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Error { kind, path: None, place: None, message: message.into(), fix: None, source: None }
    }

    /// The same error as a usage error ([`ErrorKind::Usage`]): a value the caller's
    /// flags or keywords gave, not one read from a file.
    pub fn into_usage(mut self) -> Self {
        self.kind = ErrorKind::Usage;
        self
    }

    /// A [`ErrorKind::Parse`] error.
    pub fn parse(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Parse, message)
    }

    /// A [`ErrorKind::InvalidData`] error.
    pub fn invalid_data(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::InvalidData, message)
    }

    /// A [`ErrorKind::Usage`] error.
    pub fn usage(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::Usage, message)
    }

    /// A [`ErrorKind::InvalidArgument`] error.
    pub fn invalid_argument(message: impl Into<String>) -> Self {
        Self::new(ErrorKind::InvalidArgument, message)
    }

    /// An [`ErrorKind::Io`] error wrapping `source`.
    pub fn io(source: std::io::Error) -> Self {
        let message = source.to_string();
        let mut e = Self::new(ErrorKind::Io, message);
        e.source = Some(Box::new(source));
        e
    }

    /// Names the file the error concerns, unless one is named already.
    pub fn with_path(mut self, path: impl AsRef<Path>) -> Self {
        if self.path.is_none() {
            self.path = Some(path.as_ref().to_path_buf());
        }
        self
    }

    /// Names the place (a line, an element, a face) the error concerns, unless one is named already.
    pub fn at(mut self, place: impl Into<String>) -> Self {
        if self.place.is_none() {
            self.place = Some(place.into());
        }
        self
    }

    /// Puts the place inside a larger one: `row 3` around `entry 6` gives `row 3, entry 6`
    /// (or `row 3` when no place was named).
    pub fn within(mut self, outer: impl Into<String>) -> Self {
        let outer = outer.into();
        self.place = Some(match self.place.take() {
            Some(inner) => format!("{outer}, {inner}"),
            None => outer,
        });
        self
    }

    /// Says how to fix the problem.
    pub fn with_fix(mut self, fix: impl Into<String>) -> Self {
        self.fix = Some(fix.into());
        self
    }

    /// Keeps the underlying error as the source.
    pub fn with_source(mut self, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        self.source = Some(Box::new(source));
        self
    }

    /// What sort of failure this is.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The file this error concerns, if any.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The place in the file or mesh, if any.
    pub fn place(&self) -> Option<&str> {
        self.place.as_deref()
    }

    /// The message alone, without path, place or fix.
    pub fn message(&self) -> &str {
        &self.message
    }

    /// The process exit status a tool should return for this error: 2 for a usage error
    /// ([`ErrorKind::Usage`]), 1 for every failure caused by input data or the operating
    /// system.
    pub fn exit_code(&self) -> u8 {
        match self.kind {
            ErrorKind::Usage => 2,
            _ => 1,
        }
    }

    /// True when the error is a broken pipe (the reader of our output went away),
    /// which tools treat as success.
    pub fn is_broken_pipe(&self) -> bool {
        self.source
            .as_ref()
            .and_then(|s| s.downcast_ref::<std::io::Error>())
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    }
}

/// A failure inside the network's tensor computations (candle): `?` turns it into an
/// [`ErrorKind::InvalidData`] error that keeps the candle error as its source.
impl From<candle_core::Error> for Error {
    fn from(e: candle_core::Error) -> Self {
        Error::invalid_data(format!("model computation failed: {}", candle_message(&e))).with_source(e)
    }
}

/// A candle error's message without the backtrace candle captures under `RUST_BACKTRACE`
/// (kilobytes of frames in what is printed as one line); the backtrace stays in the source.
fn candle_message(e: &candle_core::Error) -> String {
    match e {
        candle_core::Error::WithBacktrace { inner, .. } => candle_message(inner),
        candle_core::Error::Context { inner, context } => format!("{context}: {}", candle_message(inner)),
        candle_core::Error::WithPath { inner, path } => {
            format!("{}: {}", path.display(), candle_message(inner))
        }
        other => other.to_string().lines().next().unwrap_or_default().to_string(),
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(p) = &self.path {
            if crate::io::paths::is_stdio(p) {
                write!(f, "<stdin/stdout>: ")?;
            } else {
                write!(f, "{}: ", p.display())?;
            }
        }
        if let Some(place) = &self.place {
            write!(f, "{place}: ")?;
        }
        write!(f, "{}", self.message)?;
        if let Some(fix) = &self.fix {
            write!(f, "; fix: {fix}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source.as_deref().map(|e| e as &(dyn std::error::Error + 'static))
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::io(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A candle error carrying a backtrace (as candle captures under `RUST_BACKTRACE`) is one
    /// line: its message, with its context, and no frames.
    #[test]
    fn a_candle_error_is_one_line_without_its_backtrace() {
        let inner = candle_core::Error::Msg("shape mismatch in matmul".into());
        let traced = candle_core::Error::WithBacktrace {
            inner: Box::new(inner),
            backtrace: Box::new(std::backtrace::Backtrace::force_capture()),
        }
        .context("the trunk");
        let e = Error::from(traced).to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(e.contains("the trunk: shape mismatch in matmul"), "{e}");
    }

    #[test]
    fn display_names_file_place_and_fix() {
        let e = Error::parse("expected 3 vertex indices, found 2")
            .at("line 7")
            .with_path("scan.obj")
            .with_fix("re-export the mesh as triangles or polygons");
        assert_eq!(
            e.to_string(),
            "scan.obj: line 7: expected 3 vertex indices, found 2; fix: re-export the mesh as triangles or polygons"
        );
        assert_eq!(e.kind(), ErrorKind::Parse);
        assert_eq!(e.exit_code(), 1);
    }

    #[test]
    fn first_path_and_place_win() {
        let e = Error::invalid_data("bad").at("face 1").at("face 2").with_path("a").with_path("b");
        assert_eq!(e.to_string(), "a: face 1: bad");
    }

    #[test]
    fn broken_pipe_is_recognised() {
        let e = Error::io(std::io::Error::from(std::io::ErrorKind::BrokenPipe));
        assert!(e.is_broken_pipe());
        assert!(!Error::parse("x").is_broken_pipe());
    }
}
