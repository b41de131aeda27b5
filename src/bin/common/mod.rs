//! Glue shared by the `find-*` binaries: the `main` wrapper and exit codes, parse errors and
//! messages on stderr prefixed with the tool's name (here); the flag groups every tool shares
//! ([`args`]); reading from files or stdin and atomic writes to files or stdout ([`files`]);
//! progress bars that hide themselves when nobody is watching ([`mod@progress`]).

#![allow(dead_code)]

pub mod args;
pub mod counts;
pub mod files;
pub mod progress;

use anyhow::Result;
#[allow(unused_imports)] // each tool uses some
pub use args::*;
#[allow(unused_imports)]
pub use files::*;
#[allow(unused_imports)]
pub use progress::*;
use std::process::ExitCode;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Exit status: success.
pub const EXIT_OK: u8 = 0;
/// Exit status: bad input (a file that does not parse, a mesh that fails validation,
/// a target that cannot be reached).
pub const EXIT_BAD_INPUT: u8 = 1;
/// Exit status: usage error (clap's own status for bad flags).
pub const EXIT_USAGE: u8 = 2;

/// Runs `run`, prints any error once on stderr as `tool: message`, and turns it into the
/// exit status. A broken pipe (the reader of our stdout went away) counts as success.
pub fn main_with(tool: &'static str, run: impl FnOnce() -> Result<ExitCode>) -> ExitCode {
    let _ = TOOL_NAME.set(tool);
    // `--strict` belongs to the flattened InputFormat group; clap refuses it in a tool
    // without the group, so seeing it among the options (before any `--`) means it was
    // given. Set here, once, it holds for every read of the run, whichever comes first.
    if std::env::args_os().skip(1).take_while(|a| a != "--").any(|a| a == "--strict") {
        STRICT.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    match check_threads().and_then(|()| run()) {
        Ok(code) => code,
        Err(err) => {
            if is_broken_pipe(&err) {
                return ExitCode::from(EXIT_OK);
            }
            eprintln!("{tool}: {}", one_line(&err));
            // The library's errors say their own status (2 for usage, 1 for bad input).
            ExitCode::from(err.downcast_ref::<find::Error>().map_or(EXIT_BAD_INPUT, find::Error::exit_code))
        }
    }
}

/// A tool's `main` (its `run` through [`main_with`], named by its `TOOL`) and the test
/// that its flag definitions (`$args`, the clap parser) are consistent.
macro_rules! tool_main {
    ($args:ident) => {
        fn main() -> std::process::ExitCode {
            common::main_with(TOOL, run)
        }

        #[cfg(test)]
        mod flag_definitions {
            #[test]
            fn verify_cli() {
                use clap::CommandFactory;
                super::$args::command().debug_assert();
            }
        }
    };
}
pub(crate) use tool_main;

/// The command line parsed as `T`; on a parse error, the error on stderr after the tool's
/// name as every other message (`find-measure: unexpected argument '--cvs' found`), with a
/// suggestion where clap has none but a flag is one edit or one swapped pair of letters away
/// (`--cvs` → `--csv`), and exit 2. `--help` and `--version` print as clap prints them.
pub fn parse_args<T: clap::Parser>() -> T {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    let e = match T::try_parse() {
        Ok(args) => return args,
        Err(e) => e,
    };
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit();
    }
    let tool = TOOL_NAME.get().copied().unwrap_or("find");
    let text = e.render().to_string();
    let mut text = text.strip_prefix("error: ").unwrap_or(&text).to_string();
    let unknown = match e.get(ContextKind::InvalidArg) {
        Some(ContextValue::String(a)) if e.get(ContextKind::SuggestedArg).is_none() => a.strip_prefix("--"),
        _ => None,
    };
    if let Some(near) = unknown.and_then(|a| near_flag(&T::command(), a)) {
        if let Some(at) = text.find("\n\n") {
            text.insert_str(at, &format!("\n\n  tip: a similar argument exists: '--{near}'"));
        }
    }
    eprint!("{tool}: {text}");
    std::process::exit(EXIT_USAGE as i32)
}

/// The long flag of `cmd` or its subcommands one edit or one swapped pair away from `given`.
fn near_flag(cmd: &clap::Command, given: &str) -> Option<String> {
    let mut all = Vec::new();
    let mut stack = vec![cmd];
    while let Some(c) = stack.pop() {
        all.extend(c.get_arguments().filter_map(|a| a.get_long().map(str::to_string)));
        stack.extend(c.get_subcommands());
    }
    all.into_iter().filter(|l| strsim::osa_distance(l, given) == 1).min()
}

/// Fails with a usage error (flags that parse but do not fit together: exit 2), the
/// library's [`find::ErrorKind::Usage`], so that the tools' own checks and the library's
/// option checks are one kind of error.
pub fn usage<T>(message: impl Into<String>) -> Result<T> {
    Err(find::Error::usage(message).into())
}

/// True for a usage error ([`usage`], or the library's option checks).
#[allow(dead_code)] // the tools' flag tests ask it
pub fn is_usage(err: &anyhow::Error) -> bool {
    err.downcast_ref::<find::Error>().is_some_and(|e| e.kind() == find::ErrorKind::Usage)
}

/// The error and its causes on one line, leaving out causes whose text the line already
/// holds (our library errors quote the I/O error they wrap).
pub fn one_line(err: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line.replace('\n', " ")
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
            || e.downcast_ref::<find::Error>().is_some_and(|e| e.is_broken_pipe())
    })
}

#[allow(unused_imports)] // not every tool reads stdin
pub use find::io::paths::{is_stdio, one_stdin};

#[allow(unused_imports)] // not every tool checks paths
pub use find::io::paths::{CommandPaths as Paths, Role};

/// The running tool's name, for warnings printed from here.
static TOOL_NAME: std::sync::OnceLock<&'static str> = std::sync::OnceLock::new();

/// `--strict` was given (or `FIND_STRICT=1` is set): attribute problems are errors.
static STRICT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether reads are strict: `--strict`, or `FIND_STRICT` set to anything but `0` (for the
/// tools without the flag, and for whole pipelines).
pub fn strict() -> bool {
    STRICT.load(std::sync::atomic::Ordering::Relaxed)
        || std::env::var_os("FIND_STRICT").is_some_and(|v| v != "0" && !v.is_empty())
}

/// The most worker threads `RAYON_NUM_THREADS` may ask for: far more than any machine's
/// cores (100,000 had the tools spawn threads for minutes before any work).
pub const MAX_THREADS: usize = 1024;

/// Refuses (exit 2) a `RAYON_NUM_THREADS` over [`MAX_THREADS`]; other values are rayon's
/// to read (0 or unset: one thread a core).
fn check_threads() -> Result<()> {
    if let Some(n) = std::env::var("RAYON_NUM_THREADS").ok().and_then(|s| s.trim().parse::<u64>().ok()) {
        if n > MAX_THREADS as u64 {
            return usage(format!(
                "RAYON_NUM_THREADS={n}: at most {MAX_THREADS} worker threads (unset it for one a core)"
            ));
        }
    }
    Ok(())
}

/// Prints a message for people on stderr, prefixed with the tool's name, unless quiet.
pub fn note(tool: &str, quiet: bool, message: impl std::fmt::Display) {
    if !quiet {
        eprintln!("{tool}: {message}");
    }
}
