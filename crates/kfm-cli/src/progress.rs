//! Progress bars on a terminal, silence elsewhere.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// A [`template::Progress`] (and batch counter) drawn with indicatif on stderr
/// when stderr is a terminal; hidden otherwise, so logs and pipes stay clean.
#[derive(Debug)]
pub struct Bar {
    bar: ProgressBar,
}

impl Bar {
    /// A bar that draws only when stderr is a terminal.
    pub fn new() -> Self {
        let bar = ProgressBar::with_draw_target(None, Self::target());
        Self { bar }
    }

    fn target() -> ProgressDrawTarget {
        if std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        }
    }

    /// Starts a stage of `total` units (0: unknown, a spinner).
    pub fn start(&self, name: &str, total: u64) {
        let style = if total == 0 {
            ProgressStyle::with_template("{spinner} {msg} {elapsed}")
        } else {
            ProgressStyle::with_template(
                "{msg} [{bar:40}] {human_pos}/{human_len} {elapsed} (eta {eta})",
            )
        };
        if let Ok(style) = style {
            self.bar.set_style(style.progress_chars("=> "));
        }
        self.bar.set_length(total);
        self.bar.set_position(0);
        self.bar.set_message(name.to_owned());
    }

    /// Advances by `n` units.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
    }

    /// Prints a line above the bar (or plainly when there is no bar).
    pub fn println(&self, line: &str) {
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl kfm::template::Progress for Bar {
    fn stage(&self, name: &str, total: u64) {
        self.start(name, total);
    }
    fn advance(&self, n: u64) {
        self.inc(n);
    }
    /// Printed even when the bar is hidden (not a terminal).
    fn warn(&self, message: &str) {
        self.println(&format!("kfm: warning: {message}"));
    }
}
