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

fn main() -> ExitCode {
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
