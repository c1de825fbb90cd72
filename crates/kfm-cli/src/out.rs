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
/// Control characters in it are escaped ([`Escaped`]): messages quote file
/// names, and a name holding ESC or BEL must not drive the terminal.
pub fn eprint_line(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = write!(err, "{}", Escaped(line));
    let _ = err.write_all(b"\n");
}

/// Text with its control characters (C0, DEL and C1: ESC, BEL, CR, a newline
/// too) shown as Rust escapes, `\u{1b}`, `\u{7}`, `\r`, `\n`, the way
/// `char::escape_debug` shows them; everything else, non-ASCII letters
/// included, as it is. Every message kfm writes to standard error goes
/// through it ([`eprint_line`], the progress bar's messages). Standard output
/// is data (paths a script reads, JSON that escapes on its own) and is left
/// as it is.
pub struct Escaped<'a>(pub &'a str);

impl std::fmt::Display for Escaped<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use std::fmt::Write as _;
        for c in self.0.chars() {
            if c.is_control() {
                write!(f, "{}", c.escape_debug())?;
            } else {
                f.write_char(c)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::Escaped;

    #[test]
    fn control_characters_are_escaped_and_nothing_else() {
        let shown = Escaped("a\u{1b}[31mred\u{7}\r\n\u{9b}é ü\\.json").to_string();
        assert_eq!(shown, r"a\u{1b}[31mred\u{7}\r\n\u{9b}é ü\.json");
    }
}
