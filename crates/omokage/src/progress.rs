//! A progress line on standard error for long commands: redrawn in place on a terminal; on
//! anything else (a log file, a pipe) whole lines, at most one per tenth of the work, so a log
//! never runs two reports together on one line.

use std::io::{IsTerminal, Write};

/// One progress line ("speaking: sentence 3/10"). Call [`update`](ProgressLine::update) as
/// work is done and [`finish`](ProgressLine::finish) at the end.
#[derive(Debug)]
pub struct ProgressLine {
    label: String,
    /// Show nothing at all.
    quiet: bool,
    /// Standard error is a terminal: redraw in place.
    terminal: bool,
    /// On a terminal, a line is on screen and needs its newline; elsewhere, the last tenth
    /// printed.
    drawn: bool,
    last_tenth: Option<u64>,
}

impl ProgressLine {
    /// A progress line labelled `label` (e.g. "speaking: sentence"); silent when `quiet`.
    pub fn new(label: impl Into<String>, quiet: bool) -> Self {
        ProgressLine {
            label: label.into(),
            quiet,
            terminal: std::io::stderr().is_terminal(),
            drawn: false,
            last_tenth: None,
        }
    }

    /// `done` of `total` units are done; `detail` is shown after the count (may be empty).
    pub fn update(&mut self, done: u64, total: u64, detail: &str) {
        if self.quiet {
            return;
        }
        let detail = if detail.is_empty() {
            String::new()
        } else {
            format!(" {detail}")
        };
        let mut err = std::io::stderr().lock();
        if self.terminal {
            // pad so a shorter line wipes a longer one
            let _ = write!(err, "\r{} {done}/{total}{detail}   ", self.label);
            let _ = err.flush();
            self.drawn = true;
        } else {
            let tenth = (done * 10).checked_div(total).unwrap_or(10);
            if self.last_tenth != Some(tenth) {
                self.last_tenth = Some(tenth);
                let _ = writeln!(err, "{} {done}/{total}{detail}", self.label);
            }
        }
    }

    /// Ends the line (a newline on a terminal).
    pub fn finish(&mut self) {
        if self.drawn {
            eprintln!();
            self.drawn = false;
        }
    }
}

impl Drop for ProgressLine {
    fn drop(&mut self) {
        self.finish();
    }
}
