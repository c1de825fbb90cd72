//! `kfm eval synthetic`: accuracy on ground truth.

use crate::args::EvalCommand;
use crate::error::{CliError, CliResult};

pub fn run(command: EvalCommand) -> CliResult<()> {
    match command {
        EvalCommand::Synthetic {
            faces,
            noise,
            seed,
            json,
        } => {
            if !(0.0..=0.2).contains(&noise) {
                return Err(CliError::input(anyhow::anyhow!(
                    "--noise {noise}: give a fraction of the inter-ocular distance in [0, 0.2]"
                )));
            }
            let options = kfm::psks::eval::SyntheticEvalOptions {
                faces,
                noise_iod: noise,
                seed,
                ..Default::default()
            };
            let report = kfm::psks::eval::try_run_synthetic(&options).map_err(CliError::failure)?;
            if json {
                print!("{}", super::to_json_line(&report)?);
            } else {
                print!("{}", report.to_table());
            }
            Ok(())
        }
    }
}
