//! Standard output and standard error, without panics.
//!
//! `println!` panics when standard output is closed (`kfm … | head -0`) or
//! full (`> /dev/full`); every line kfm prints goes through here instead. A
//! closed pipe ends the command quietly with [`crate::error::EXIT_PIPE`]; any
//! other write error is a failure naming standard output. Standard error is
//! written best-effort: when it cannot be written there is nobody to tell.

use crate::error::{CliError, CliResult};
use std::io::Write;

/// Writes `text` to standard output and flushes it.
///
/// # Errors
/// [`CliError::Closed`] when the reader has gone (broken pipe), a failure
/// naming standard output otherwise.
pub fn print(text: &str) -> CliResult<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(stdout_error)
}

/// Standard output as a buffered writer for many lines (JSON Lines); call
/// [`Stdout::flush`] after each batch of lines.
pub struct Stdout {
    out: std::io::BufWriter<std::io::StdoutLock<'static>>,
}

impl Stdout {
    /// Locks standard output.
    pub fn lock() -> Self {
        Self {
            out: std::io::BufWriter::new(std::io::stdout().lock()),
        }
    }

    /// Writes one line (`line` plus a newline).
    ///
    /// # Errors
    /// As [`print`].
    pub fn line(&mut self, line: &str) -> CliResult<()> {
        self.out
            .write_all(line.as_bytes())
            .and_then(|()| self.out.write_all(b"\n"))
            .map_err(stdout_error)
    }

    /// Flushes the lines written so far.
    ///
    /// # Errors
    /// As [`print`].
    pub fn flush(&mut self) -> CliResult<()> {
        self.out.flush().map_err(stdout_error)
    }
}

/// The error of a failed write to standard output.
pub fn stdout_error(e: std::io::Error) -> CliError {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        CliError::Closed
    } else {
        CliError::failure(anyhow::anyhow!("cannot write to standard output: {e}"))
    }
}

/// Writes one line to standard error, ignoring errors (a closed stderr).
pub fn eprint_line(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_all(line.as_bytes());
    let _ = err.write_all(b"\n");
}
