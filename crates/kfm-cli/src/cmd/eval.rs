//! `kfm eval synthetic | holdout` (and `compare`, `distortion` in their modules): accuracy on ground truth.

use crate::args::{EvalCommand, HoldoutArgs};
use crate::error::{CliError, CliResult};
use anyhow::anyhow;
use std::sync::Arc;

/// Most faces one `kfm eval synthetic` run fits (their landmarks and fits are
/// held in memory; 100 000 take minutes already).
const MAX_FACES: usize = 100_000;

pub fn run(command: EvalCommand) -> CliResult<()> {
    match command {
        EvalCommand::Holdout(args) => holdout(&args),
        EvalCommand::Compare(args) => super::compare::run(&args),
        EvalCommand::Distortion(args) => super::distortion::run(&args),
        EvalCommand::Crossmodel(args) => super::crossmodel::run(&args),
        EvalCommand::Synthetic {
            faces,
            noise,
            seed,
            identities,
            held_out,
            vertices,
            json,
        } => {
            for (flag, n) in [
                ("--faces", faces),
                ("--identities", identities),
                ("--held-out", held_out),
            ] {
                if n == 0 {
                    return Err(CliError::input(anyhow::anyhow!(
                        "{flag} 0: give at least 1"
                    )));
                }
            }
            if faces > MAX_FACES {
                return Err(CliError::input(anyhow::anyhow!(
                    "--faces {faces}: at most {MAX_FACES} faces per run"
                )));
            }
            // The template plus the held-out identities, under the synthetic caps.
            let expressions = kfm::psks::eval::SyntheticEvalOptions::default().expressions;
            identities
                .checked_add(held_out)
                .map(|n| {
                    kfm::template::synthetic::SyntheticSpec::new(n, expressions, seed)
                        .with_vertices(vertices)
                })
                .ok_or_else(|| anyhow::anyhow!("too many identities"))
                .and_then(|s| s.check().map_err(anyhow::Error::from))
                .map_err(|e| {
                    CliError::input(e.context(format!(
                        "--identities {identities} --held-out {held_out} --vertices {vertices}"
                    )))
                })?;
            if !(0.0..=0.2).contains(&noise) {
                return Err(CliError::input(anyhow::anyhow!(
                    "--noise {noise}: give a fraction of the inter-ocular distance in [0, 0.2]"
                )));
            }
            let options = kfm::psks::eval::SyntheticEvalOptions {
                faces,
                noise_iod: noise,
                seed,
                identities,
                held_out,
                vertices,
                ..Default::default()
            };
            let bar = crate::progress::Bar::new();
            let report = kfm::psks::eval::try_run_synthetic_with(&options, &bar);
            bar.finish();
            let report = report.map_err(CliError::failure)?;
            if json {
                crate::out::print(&super::to_json_line(&report)?)?;
            } else {
                crate::out::print(&report.to_table())?;
            }
            Ok(())
        }
    }
}

/// The hold-out benchmark's generator of seed `seed` (the default model's
/// sources, from the template argument's anny wheel or the cache).
pub(crate) fn holdout_generator(
    template: &crate::args::TemplateArg,
    seed: u64,
) -> CliResult<holdout::Generator> {
    let config = holdout::HoldoutConfig {
        seed,
        ..holdout::HoldoutConfig::default()
    };
    let mut anny = kfm::template::anny::AnnyOptions {
        cache_dir: kfm::template::LoadOptions::from_env().cache_dir,
        wheel: None,
    };
    anny.wheel.clone_from(&template.anny_wheel);
    let bar = crate::progress::Bar::new();
    let generator = holdout::Generator::load(&anny, config, &bar);
    bar.finish();
    generator.map_err(CliError::failure)
}

/// Most hold-out faces per run.
pub(crate) const MAX_HOLDOUT_FACES: usize = 100_000;

fn holdout(args: &HoldoutArgs) -> CliResult<()> {
    for (flag, n) in [("--faces", args.faces), ("--calibration", args.calibration)] {
        if n == 0 {
            return Err(CliError::input(anyhow!("{flag} 0: give at least 1")));
        }
        if n > MAX_HOLDOUT_FACES {
            return Err(CliError::input(anyhow!(
                "{flag} {n}: at most {MAX_HOLDOUT_FACES} faces per run"
            )));
        }
    }
    let mut methods = Vec::new();
    for name in args
        .methods
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
    {
        let mut method: kfm::Method = name
            .parse()
            .map_err(|e| CliError::input(anyhow!("--methods {}: {e}", args.methods)))?;
        let mut label = method.name().to_owned();
        if let Some(o) = method.psks_prior_options_mut() {
            if let Some(jaw) = &args.jaw {
                o.jaw = jaw
                    .parse()
                    .map_err(|e| CliError::input(anyhow!("--jaw {jaw}: {e}")))?;
                label.push_str(&format!(" (jaw {jaw})"));
            }
            if let Some(f) = &args.focal_length {
                o.focal_length = f
                    .parse()
                    .map_err(|e| CliError::input(anyhow!("--focal-length {f}: {e}")))?;
                label.push_str(&format!(" (focal {f})"));
            }
        }
        methods.push((label, method));
    }
    if methods.is_empty() {
        return Err(CliError::input(anyhow!(
            "--methods: name at least one method"
        )));
    }
    let db = Arc::new(super::template::load(&args.template)?);
    let generator = holdout_generator(&args.template, args.seed)?;
    let bar = crate::progress::Bar::new();
    bar.start("making the hold-out faces", 0);
    let faces = generator.faces(args.faces).map_err(CliError::failure)?;
    let calibration = generator
        .calibration_faces(args.calibration)
        .map_err(CliError::failure)?;
    let mut table = holdout::Table::new();
    for (label, method) in methods {
        let fitter =
            kfm::Fitter::new(Arc::clone(&db), &method.into()).map_err(CliError::failure)?;
        bar.start(
            &format!("scoring {label}"),
            (calibration.len() + 2 * faces.len()) as u64,
        );
        holdout::run::evaluate_with_progress(
            &label,
            &fitter,
            &faces,
            &calibration,
            &mut table,
            &|| bar.inc(1),
        )
        .map_err(CliError::failure)?;
    }
    bar.finish();
    if args.json {
        print!("{}", super::to_json_line(&table)?);
    } else {
        print!("{table}");
    }
    Ok(())
}
