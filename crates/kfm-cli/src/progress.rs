//! Progress: bars on a terminal; plain lines (template building) or silence
//! (fitting) elsewhere; nothing with `--quiet`.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Faces done before a batch shows an ETA: the first fits include warm-up
/// (page faults of the template, thread start), so a rate from them is noise.
const ETA_AFTER_FACES: u64 = 8;
/// Nor before this much time has passed.
const ETA_AFTER: Duration = Duration::from_millis(500);

/// What a [`Bar`] does when stderr is not a terminal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plain {
    /// Nothing (fitting: logs and pipes stay clean; a summary follows).
    Silent,
    /// Lines for the stages that take a while (template building, which
    /// takes seconds on first use and would otherwise look hung): a line at
    /// each quarter of a stage that has run [`PLAIN_AFTER`], and one when
    /// such a stage ends. Fast stages (opening a prepared cache) print nothing.
    Lines,
}

/// How long a stage runs before it is worth a plain line.
const PLAIN_AFTER: Duration = Duration::from_secs(1);

/// The stage being reported in plain lines.
#[derive(Debug)]
struct Stage {
    name: String,
    total: u64,
    quarters: u64,
    started: Instant,
}

impl Stage {
    /// The line that closes the stage, when it ran long enough to be worth one.
    fn done_line(&self) -> Option<String> {
        let t = self.started.elapsed();
        (!self.name.is_empty() && t >= PLAIN_AFTER)
            .then(|| format!("kfm: {}: done ({:.1} s)", self.name, t.as_secs_f64()))
    }
}

/// A [`kfm::template::Progress`] and batch counter on stderr.
#[derive(Debug)]
pub struct Bar {
    bar: ProgressBar,
    /// Plain-line state when stderr is not a terminal.
    plain: Option<Mutex<Stage>>,
    /// Counting faces: the ETA is computed here, not by indicatif.
    faces: Option<Mutex<Instant>>,
}

impl Bar {
    /// A bar that draws only when stderr is a terminal.
    pub fn new() -> Self {
        Self::with(false, Plain::Silent)
    }

    /// Progress of building a template: a bar on a terminal, plain lines
    /// otherwise; nothing when `quiet` (warnings are still printed).
    pub fn template(quiet: bool) -> Self {
        Self::with(quiet, Plain::Lines)
    }

    /// Progress of a batch of about `total` faces (a bar on a terminal only,
    /// none when `quiet`); the total is updated with [`Bar::set_length`].
    pub fn faces(quiet: bool, total: u64) -> Self {
        let mut bar = Self::with(quiet, Plain::Silent);
        if let Ok(style) =
            ProgressStyle::with_template("fitting [{bar:40}] {pos}/{len} faces, {elapsed}{msg}")
        {
            bar.bar.set_style(style.progress_chars("=> "));
        }
        bar.bar.set_length(total);
        bar.faces = Some(Mutex::new(Instant::now()));
        bar
    }

    fn with(quiet: bool, plain: Plain) -> Self {
        let terminal = !quiet && std::io::stderr().is_terminal();
        let target = if terminal {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        Self {
            bar: ProgressBar::with_draw_target(None, target),
            plain: (!terminal && !quiet && plain == Plain::Lines).then(|| {
                Mutex::new(Stage {
                    name: String::new(),
                    total: 0,
                    quarters: 0,
                    started: Instant::now(),
                })
            }),
            faces: None,
        }
    }

    /// Starts a stage of `total` units (0: unknown, a spinner).
    pub fn start(&self, name: &str, total: u64) {
        let style = if total == 0 {
            ProgressStyle::with_template("{spinner} {msg} {elapsed}")
        } else {
            ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {elapsed} (eta {eta})")
        };
        if let Ok(style) = style {
            self.bar.set_style(style.progress_chars("=> "));
        }
        self.bar.set_length(total);
        self.bar.set_position(0);
        self.bar.set_message(crate::out::Escaped(name).to_string());
        if let Some(plain) = &self.plain {
            let mut stage = plain
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            if let Some(line) = stage.done_line() {
                crate::out::eprint_line(&line);
            }
            *stage = Stage {
                name: name.to_owned(),
                total,
                quarters: 0,
                started: Instant::now(),
            };
        }
    }

    /// Advances by `n` units.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
        if let Some(plain) = &self.plain {
            let mut stage = plain
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            let position = self.bar.position().min(stage.total);
            if stage.total > 0 && stage.started.elapsed() >= PLAIN_AFTER {
                let quarters = position * 4 / stage.total;
                if quarters > stage.quarters && quarters < 4 {
                    stage.quarters = quarters;
                    crate::out::eprint_line(&format!(
                        "kfm: {}: {}% ({position}/{}, {:.1} s)",
                        stage.name,
                        quarters * 25,
                        stage.total,
                        stage.started.elapsed().as_secs_f64()
                    ));
                }
            }
        }
        if let Some(started) = &self.faces {
            let started = *started
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            self.bar.set_message(eta(
                self.bar.position(),
                self.bar.length().unwrap_or(0),
                started.elapsed(),
            ));
        }
    }

    /// Sets the expected number of faces (files read so far can hold
    /// several faces, or none).
    pub fn set_length(&self, n: u64) {
        self.bar.set_length(n);
    }

    /// Prints a line above the bar (or plainly when there is no bar).
    pub fn println(&self, line: &str) {
        if self.bar.is_hidden() {
            crate::out::eprint_line(line);
        } else {
            self.bar.suspend(|| crate::out::eprint_line(line));
        }
    }

    /// Removes the bar (and closes a long stage with a plain line).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
        if let Some(plain) = &self.plain {
            let mut stage = plain
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            if let Some(line) = stage.done_line() {
                crate::out::eprint_line(&line);
            }
            stage.name.clear();
        }
    }
}

/// `", eta 12s"` once `done` faces of `total` took `elapsed`, and enough of
/// them are done for a rate; empty before.
fn eta(done: u64, total: u64, elapsed: Duration) -> String {
    if done < ETA_AFTER_FACES || elapsed < ETA_AFTER || total <= done {
        return String::new();
    }
    let left = elapsed.as_secs_f64() / done as f64 * (total - done) as f64;
    let s = left.round() as u64;
    let text = match s {
        0 => "<1s".to_owned(),
        1..60 => format!("{s}s"),
        60..3600 => format!("{}m {:02}s", s / 60, s % 60),
        _ => format!("{}h {:02}m", s / 3600, (s % 3600) / 60),
    };
    format!(", eta {text}")
}

impl kfm::template::Progress for Bar {
    fn stage(&self, name: &str, total: u64) {
        self.start(name, total);
    }
    fn advance(&self, n: u64) {
        self.inc(n);
    }
    /// Printed even when the bar is hidden (not a terminal, `--quiet`).
    fn warn(&self, message: &str) {
        self.println(&format!("kfm: warning: {message}"));
    }
}

#[cfg(test)]
mod tests {
    use super::eta;
    use std::time::Duration;

    #[test]
    fn no_eta_until_a_few_faces_are_done_then_seconds_minutes_hours() {
        assert_eq!(eta(3, 100, Duration::from_secs(10)), "");
        assert_eq!(eta(20, 100, Duration::from_millis(100)), "");
        assert_eq!(eta(10, 20, Duration::from_secs(1)), ", eta 1s");
        assert_eq!(eta(10, 1000, Duration::from_secs(1)), ", eta 1m 39s");
        assert_eq!(eta(10, 100_000, Duration::from_secs(1)), ", eta 2h 46m");
        assert_eq!(eta(100, 100, Duration::from_secs(5)), "");
    }
}
