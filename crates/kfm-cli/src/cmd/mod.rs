//! One module per subcommand.

mod classify;
mod compare;
mod crossmodel;
mod distance;
mod distortion;
pub(crate) mod edit;
mod eval;
mod fit;
mod template;
mod track;

use crate::args::{Cli, Command};
use crate::error::{CliError, CliResult};
use std::process::ExitCode;

/// Runs the parsed command; `Ok` carries the exit code (a batch with failures
/// exits non-zero after its summary without being an error of its own).
pub fn run(cli: Cli) -> CliResult<ExitCode> {
    match cli.command {
        Command::Fit(args) => fit::run(&args),
        Command::Distance(args) => distance::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Template(command) => template::run(command).map(|()| ExitCode::SUCCESS),
        Command::Classify(args) => classify::run(&args),
        Command::Eval(command) => eval::run(command).map(|()| ExitCode::SUCCESS),
        Command::Track(args) => track::run(&args),
        Command::Edit(args) => edit::run(&args),
    }
}

/// `--jobs N` clamped to `kfm::fit::max_threads()` (four threads per CPU),
/// with a warning when over it: more threads than that only slow a batch
/// down, and a script written for a larger machine should still run.
pub(crate) fn capped_jobs(n: usize) -> usize {
    let max = kfm::fit::max_threads();
    if n <= max {
        return n;
    }
    crate::out::eprint_line(&format!(
        "kfm: warning: --jobs {n}: running on at most {max} threads ({} per CPU; more only slow the work down)",
        kfm::fit::THREADS_PER_CPU
    ));
    max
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

/// Refuses, before anything is written, an output that resolves to one of
/// `inputs`, to a file of the template `template` reads, into kfm's cache, or
/// to another output ([`kfm::io::OutputGuard`]).
pub(crate) fn guard_outputs(
    inputs: &[&std::path::Path],
    template: &crate::args::TemplateArg,
    outputs: &[&std::path::Path],
    hint: &str,
) -> CliResult<()> {
    let mut guard = template::protected(template)?.with_hint(hint);
    guard.inputs(inputs.iter().copied());
    guard
        .outputs(outputs.iter().copied())
        .map_err(crate::error::CliError::input)?;
    Ok(())
}

/// Removes stale temporary files of killed kfm runs next to the outputs.
pub(crate) fn clean_output_dirs<'a>(outputs: impl IntoIterator<Item = &'a std::path::Path>) {
    let mut seen = Vec::new();
    for out in outputs {
        let dir = match out.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => std::path::PathBuf::from("."),
        };
        if !seen.contains(&dir) {
            kfm::io::clean_stale_temps(&dir, kfm::io::STALE_AGE);
            seen.push(dir);
        }
    }
}

/// The ARKit units when `--morph-targets arkit` asks for them: the default
/// template only (its expressions are made of them), read from the anny wheel.
pub(crate) fn arkit_units(
    template: &crate::args::TemplateArg,
    morph_targets: &str,
) -> CliResult<Option<kfm::arkit::ArkitUnits>> {
    if morph_targets != "arkit" {
        return Ok(None);
    }
    let spec: Result<kfm::template::TemplateSpec, _> = template.template.parse();
    if !matches!(spec, Ok(kfm::template::TemplateSpec::Default)) {
        return Err(CliError::input(anyhow::anyhow!(
            "--morph-targets arkit needs the default template (its expressions are made of \
             ARKit's 52 units); --template {} has no ARKit decomposition",
            template.template
        )));
    }
    let mut options = kfm::template::LoadOptions::from_env();
    options.anny_wheel.clone_from(&template.anny_wheel);
    kfm::arkit::ArkitUnits::load(&options, &kfm::template::NoProgress)
        .map(Some)
        .map_err(CliError::failure)
}
