//! `kfm`: fit a 3D face (identity, expression, head pose) to the 68 facial
//! landmarks of one photo and write it as glTF.
//!
//! This binary is the only place in kfm that reads arguments, prints and exits:
//! the libraries return typed errors, and [`error::CliError`] maps them to a
//! one-line message and an exit code.

mod args;
mod cmd;
mod error;
mod out;
mod progress;

use clap::Parser;
use std::process::ExitCode;

/// SIGINT and SIGTERM: remove this process's temporary files (after any
/// commit in flight has finished, so no output pair is left half replaced)
/// and exit 128 + the signal number (130, 143), as shells report it.
fn handle_signals() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        // Without a handler the default action still ends the process.
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            kfm::io::remove_live_temps();
            // A line of its own after the terminal's `^C`.
            out::eprint_line("");
            out::eprint_line(&format!(
                "kfm: {}; temporary files removed",
                if signal == SIGINT {
                    "interrupted"
                } else {
                    "terminated"
                }
            ));
            std::process::exit(128 + signal);
        }
    });
}

fn main() -> ExitCode {
    handle_signals();
    let cli = match args::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap's own rendering: help and version go to stdout with exit 0,
            // usage errors to stderr with exit 2. A closed or full stdout
            // ends quietly with a non-zero status.
            if e.use_stderr() {
                let _ = e.print();
                return ExitCode::from(error::EXIT_USAGE);
            }
            let text = if std::io::IsTerminal::is_terminal(&std::io::stdout()) {
                e.render().ansi().to_string()
            } else {
                e.render().to_string()
            };
            return match out::print(&text) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => report(&e),
            };
        }
    };
    match cmd::run(cli) {
        Ok(code) => code,
        Err(e) => report(&e),
    }
}

/// Prints `e` (unless standard output was merely closed) and gives its exit code.
fn report(e: &error::CliError) -> ExitCode {
    if !matches!(e, error::CliError::Closed) {
        out::eprint_line(&format!("kfm: {e}"));
    }
    ExitCode::from(e.exit_code())
}
