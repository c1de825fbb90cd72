//! `kfm eval synthetic`: accuracy on ground truth.

use crate::args::EvalCommand;
use crate::error::{CliError, CliResult};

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
                print!("{}", super::to_json_line(&report)?);
            } else {
                print!("{}", report.to_table());
            }
            Ok(())
        }
    }
}
