//! PSKS (crate `psks`) as a [`FitMethod`]: the paper's path search, with or
//! without the final refinement. The fit's `details` are a `psks::PsksDetails`.

use super::FitMethod;
use model::{Fit, FitError};
use std::sync::Arc;
use template::TemplateDb;

/// A prepared PSKS fitter.
#[derive(Debug)]
pub struct Psks {
    fitter: psks::Fitter,
}

impl Psks {
    /// Prepares PSKS over `model` with `options`, the refinement on or off
    /// whatever `options.refine.enabled` says.
    ///
    /// # Errors
    /// As `psks::Fitter::try_new`.
    pub fn try_new(
        model: Arc<TemplateDb>,
        options: &psks::PsksOptions,
        refine: bool,
    ) -> Result<Self, FitError> {
        let mut options = options.clone();
        options.refine.enabled = refine;
        Ok(Self {
            fitter: psks::Fitter::try_new(model, &options)?,
        })
    }

    /// The underlying PSKS fitter (for its stages: initial search, path search).
    #[must_use]
    pub fn fitter(&self) -> &psks::Fitter {
        &self.fitter
    }
}

impl FitMethod for Psks {
    fn name(&self) -> &str {
        psks::method_name(self.fitter.options())
    }

    fn fit(&self, landmarks: &dlm::Landmarks) -> Result<Fit, FitError> {
        self.fitter.fit(landmarks)
    }

    /// E_synthesis after the initial search and every accepted path step
    /// (`PsksDetails::energy_history`; the refinement does not change it).
    fn fit_traced(
        &self,
        landmarks: &dlm::Landmarks,
        energy: &mut Vec<f64>,
    ) -> Result<Fit, FitError> {
        let fit = self.fitter.fit(landmarks)?;
        if let Ok(d) = psks::PsksDetails::of(&fit) {
            energy.extend(d.energy_history);
        }
        Ok(fit)
    }
}
