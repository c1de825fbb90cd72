//! `kfm`: fit a 3D face (identity, expression, head pose) to the 68 facial
//! landmarks of one photo and write it as glTF.
//!
//! This binary is the only place in kfm that reads arguments, prints and exits:
//! the libraries return typed errors, and [`error::CliError`] maps them to a
//! one-line message and an exit code.

mod args;
mod cmd;
mod error;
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
            eprintln!(
                "\nkfm: {}; temporary files removed",
                if signal == SIGINT {
                    "interrupted"
                } else {
                    "terminated"
                }
            );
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
            // usage errors to stderr with exit 2.
            let code = if e.use_stderr() { error::EXIT_USAGE } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cmd::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("kfm: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
