//! Progress on stderr: a bar on a terminal, a plain line now and then in a log, nothing with
//! `--quiet`.

use super::TOOL_NAME;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// Where progress goes, unless `--quiet`: a bar on a terminal; plain lines every
/// [`log_every`] when stderr is a file or a pipe (a log, `make` output) or `TERM` is
/// `dumb`.
fn progress_target(quiet: bool) -> Option<bool> {
    if quiet {
        return None;
    }
    let terminal = std::io::stderr().is_terminal()
        && std::env::var("TERM").map_or(true, |t| t != "dumb")
        && std::env::var_os("NO_COLOR").is_none();
    Some(terminal)
}

/// How often progress is printed as a line when stderr is not a terminal: every 10 s, or
/// every `FIND_PROGRESS_EVERY` seconds when that is set to a positive number (at most a
/// day: `1e20` had panicked converting to a duration).
pub fn log_every() -> std::time::Duration {
    std::env::var("FIND_PROGRESS_EVERY")
        .ok()
        .and_then(|s| s.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .map_or(std::time::Duration::from_secs(10), |s| std::time::Duration::from_secs_f64(s.min(86_400.0)))
}

/// A draw target for stderr that is not a terminal: the latest state of the bar as one
/// plain line, `tool: message 120/400 (30%), 12s elapsed, about 28s left`, at most every
/// [`log_every`] and the first after [`log_every`], so short work prints nothing and long
/// work (training, batch fits) shows in a log that it is alive and how far it is.
#[derive(Debug)]
struct LogLines {
    /// When the last line was printed (or the work started), and the line being drawn.
    state: std::sync::Mutex<(std::time::Instant, String)>,
    /// [`log_every`].
    every: std::time::Duration,
}

impl indicatif::TermLike for LogLines {
    fn width(&self) -> u16 {
        160
    }
    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.write_str(s)
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        self.state.lock().expect("progress state").1.push_str(s);
        Ok(())
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        let mut st = self.state.lock().expect("progress state");
        let line = st.1.trim().to_string();
        st.1.clear();
        if !line.is_empty() && st.0.elapsed() >= self.every {
            let tool = TOOL_NAME.get().copied().unwrap_or("find");
            eprintln!("{tool}: {line}");
            st.0 = std::time::Instant::now();
        }
        Ok(())
    }
}

fn log_target() -> ProgressDrawTarget {
    let lines = LogLines {
        state: std::sync::Mutex::new((std::time::Instant::now(), String::new())),
        every: log_every(),
    };
    // Drawn at most 4 times a second; LogLines prints at most every `every`.
    ProgressDrawTarget::term_like_with_hz(Box::new(lines), 4)
}

/// Progress of `len` steps on stderr: a bar with the elapsed time and an ETA on a terminal,
/// a plain line every [`log_every`] otherwise (see `LogLines`), nothing with `--quiet`; call
/// sites never branch.
pub fn progress(len: u64, message: &str, quiet: bool) -> ProgressBar {
    let bar = match progress_target(quiet) {
        None => return ProgressBar::hidden(),
        Some(true) => {
            let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template("{prefix} {msg} [{bar:30}] {pos}/{len} {elapsed} (ETA {eta})")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            bar
        }
        Some(false) => {
            let bar = ProgressBar::with_draw_target(Some(len), log_target());
            bar.set_style(
                ProgressStyle::with_template(
                    "{msg} {pos}/{len} ({percent}%), {elapsed} elapsed, about {eta} left",
                )
                .expect("valid template"),
            );
            bar
        }
    };
    bar.set_message(message.to_string());
    bar
}

/// Progress of work without steps (one long call): a spinner with the elapsed time on a
/// terminal, a plain line every [`log_every`] otherwise, nothing with `--quiet`.
pub fn spinner(message: &str, quiet: bool) -> ProgressBar {
    let bar = match progress_target(quiet) {
        None => return ProgressBar::hidden(),
        Some(true) => {
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            bar.set_style(ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("valid template"));
            bar
        }
        Some(false) => {
            let bar = ProgressBar::with_draw_target(None, log_target());
            bar.set_style(ProgressStyle::with_template("{msg}, {elapsed} elapsed").expect("valid template"));
            bar
        }
    };
    bar.set_message(message.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

/// A progress bar that shows nothing: the placeholder before the work's size is known.
pub fn no_progress() -> ProgressBar {
    ProgressBar::hidden()
}

/// Shows a library fit's [`find::shape_model::Progress`] on `bar`: a phase starts a fresh
/// spinner or counted bar, a step moves it.
pub fn show_progress(bar: &mut ProgressBar, p: find::shape_model::Progress, quiet: bool) {
    use find::shape_model::Progress;
    match p {
        Progress::Phase(what) => {
            bar.finish_and_clear();
            *bar = spinner(what, quiet);
        }
        Progress::Counted(what, done, all) => {
            bar.finish_and_clear();
            *bar = progress(all as u64, what, quiet);
            bar.set_position(done as u64);
        }
        Progress::At(done, message) => {
            if let Some(m) = message {
                bar.set_message(m);
            }
            bar.set_position(done as u64);
        }
    }
}
