//! The binary's errors: a message for the user and an exit code.
//!
//! Exit codes: 0 success; 1 the work failed (an output could not be written, a
//! template could not be built, some faces of a batch failed); 2 bad usage or
//! bad input (a landmark file, a template spec, an argument, a size over a
//! sanity cap); 141 standard output was closed by its reader (`| head`),
//! ended quietly, as a process killed by SIGPIPE; 130 interrupted (SIGINT), 143 terminated (SIGTERM), after the
//! temporary files are removed.

use std::fmt;

/// Exit code for failures of the work itself.
pub const EXIT_FAILURE: u8 = 1;
/// Exit code for bad usage or bad input.
pub const EXIT_USAGE: u8 = 2;
/// Exit code when standard output was closed by its reader: 128 + SIGPIPE,
/// what a shell reports for a tool that SIGPIPE killed.
pub const EXIT_PIPE: u8 = 141;

/// An error that ends the command.
#[derive(Debug)]
pub enum CliError {
    /// The user's input or arguments are at fault (exit 2).
    Input(anyhow::Error),
    /// The work failed (exit 1).
    Failure(anyhow::Error),
    /// Standard output was closed by its reader: end quietly (exit 141).
    Closed,
}

impl CliError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Input(_) => EXIT_USAGE,
            Self::Failure(_) => EXIT_FAILURE,
            Self::Closed => EXIT_PIPE,
        }
    }

    /// Wraps a bad-input error.
    pub fn input(e: impl Into<anyhow::Error>) -> Self {
        Self::Input(e.into())
    }

    /// Wraps a failure of the work.
    pub fn failure(e: impl Into<anyhow::Error>) -> Self {
        Self::Failure(e.into())
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // One line: the whole cause chain joined, as ripgrep does.
        let e = match self {
            Self::Input(e) | Self::Failure(e) => e,
            Self::Closed => return f.write_str("standard output was closed"),
        };
        // Errors that already quote their source in their own message are
        // not repeated.
        let mut shown = String::new();
        for cause in e.chain() {
            let text = cause.to_string().replace('\n', " ");
            if shown.contains(&text) {
                continue;
            }
            if !shown.is_empty() {
                shown.push_str(": ");
            }
            shown.push_str(&text);
        }
        f.write_str(&shown)
    }
}

/// Result of a command.
pub type CliResult<T> = Result<T, CliError>;
