//! `kfm eval synthetic`: accuracy on ground truth.

use crate::args::EvalCommand;
use crate::error::{CliError, CliResult};

/// Most faces one `kfm eval synthetic` run fits (their landmarks and fits are
/// held in memory; 100 000 take minutes already).
const MAX_FACES: usize = 100_000;

pub fn run(command: EvalCommand) -> CliResult<()> {
    match command {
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
