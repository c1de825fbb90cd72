//! One module per subcommand.

mod distance;
mod eval;
mod fit;
mod template;

use crate::args::{Cli, Command};
use crate::error::CliResult;
use std::process::ExitCode;

/// Runs the parsed command; `Ok` carries the exit code (a batch with failures
/// exits non-zero after its summary without being an error of its own).
pub fn run(cli: Cli) -> CliResult<ExitCode> {
    match cli.command {
        Command::Fit(args) => fit::run(&args),
        Command::Distance(args) => distance::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Template(command) => template::run(command).map(|()| ExitCode::SUCCESS),
        Command::Eval(command) => eval::run(command).map(|()| ExitCode::SUCCESS),
    }
}

/// Serialises `value` as pretty JSON plus a newline.
pub(crate) fn to_json_line<T: serde::Serialize>(value: &T) -> CliResult<String> {
    serde_json::to_string_pretty(value)
        .map(|mut s| {
            s.push('\n');
            s
        })
        .map_err(crate::error::CliError::failure)
}

/// Writes `text` to `path` atomically (temporary file, then rename).
pub(crate) fn write_text(path: &std::path::Path, text: &str) -> CliResult<()> {
    kfm::regen::write_atomically(path, |w| w.write_all(text.as_bytes()))
        .map_err(crate::error::CliError::failure)
}
