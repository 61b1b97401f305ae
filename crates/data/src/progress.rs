//! Progress reporting on stderr.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Receives what the cache is fetching and building.
///
/// A step begun with [`Progress::begin`] is ended with [`Progress::end`]; steps do not nest.
pub trait Progress {
    /// A line of information, such as what is being fetched.
    fn message(&self, msg: &str);
    /// A step begins: `total` units of work (a bar) or an unknown amount (`None`, a spinner).
    fn begin(&self, what: &str, total: Option<u64>);
    /// The current step has done `done` units of work.
    fn set_position(&self, done: u64);
    /// The current step has ended.
    fn end(&self);
    /// Whether the package clients' own output (pip, apt-get) should go to stderr.
    /// When `false` it is captured and only shown in errors.
    fn show_tool_output(&self) -> bool {
        false
    }
}

/// Shows progress on stderr: messages as lines, steps as a bar or spinner on a terminal
/// (as a start and an end line elsewhere), and the package clients' own output.
#[derive(Default)]
pub struct StderrProgress {
    current: Mutex<Option<(ProgressBar, String, Instant)>>,
}

impl StderrProgress {
    /// A new reporter.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Progress for StderrProgress {
    fn message(&self, msg: &str) {
        let guard = self.current.lock().unwrap_or_else(|e| e.into_inner());
        match guard.as_ref() {
            Some((bar, _, _)) if !bar.is_hidden() => bar.println(msg),
            _ => eprintln!("{msg}"),
        }
    }

    fn begin(&self, what: &str, total: Option<u64>) {
        let mut guard = self.current.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((bar, _, _)) = guard.take() {
            bar.finish_and_clear();
        }
        let bar = match total {
            Some(n) => ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr())
                .with_style(
                    ProgressStyle::with_template("{msg} [{bar:30}] {percent:>3}% ({elapsed})")
                        .unwrap_or_else(|_| ProgressStyle::default_bar())
                        .progress_chars("=> "),
                ),
            None => {
                let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr())
                    .with_style(
                        ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
                    );
                bar.enable_steady_tick(Duration::from_millis(120));
                bar
            }
        };
        bar.set_message(what.to_string());
        if bar.is_hidden() {
            eprintln!("{what}...");
        }
        *guard = Some((bar, what.to_string(), Instant::now()));
    }

    fn set_position(&self, done: u64) {
        let guard = self.current.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((bar, _, _)) = guard.as_ref() {
            bar.set_position(done);
        }
    }

    fn end(&self) {
        let mut guard = self.current.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((bar, what, start)) = guard.take() {
            bar.finish_and_clear();
            eprintln!("{what}: done in {:.1} s", start.elapsed().as_secs_f64());
        }
    }

    fn show_tool_output(&self) -> bool {
        true
    }
}

/// Reports nothing; the package clients' output is captured (and shown in errors only).
#[derive(Debug, Default, Clone, Copy)]
pub struct Quiet;

impl Progress for Quiet {
    fn message(&self, _msg: &str) {}
    fn begin(&self, _what: &str, _total: Option<u64>) {}
    fn set_position(&self, _done: u64) {}
    fn end(&self) {}
}
