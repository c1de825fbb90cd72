//! Why a fit could not be made.

/// The errors of [`crate::Fitter`] and [`crate::fit`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// An option is out of its range (the message names it).
    #[error("invalid fit option: {0}")]
    InvalidOptions(String),
    /// The template database cannot be searched (the message names the mesh).
    #[error("template database {name:?}: {problem}")]
    DegenerateTemplate {
        /// Database name.
        name: String,
        /// What is wrong.
        problem: String,
    },
    /// The input landmarks have no DLM (e.g. all coincide, or no nose axis).
    #[error("the landmarks have no discrete landmark model: {0}")]
    DegenerateLandmarks(String),
}
