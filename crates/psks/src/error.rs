//! Why a fit could not be made.

/// The errors of [`crate::Fitter`], [`crate::fit()`] and the `try_` functions of the crate.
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
    /// Weight vectors (e.g. of an edited fit) do not match the template database.
    #[error(
        "{alpha} identity and {beta} expression weights for a template of {identities} identities and {expressions} expressions"
    )]
    WeightCount {
        /// Length of α.
        alpha: usize,
        /// Length of β.
        beta: usize,
        /// Identities of the template.
        identities: usize,
        /// Expressions of the template.
        expressions: usize,
    },
    /// The input landmarks have no DLM (e.g. all coincide, or no nose axis).
    #[error("the landmarks have no discrete landmark model: {0}")]
    DegenerateLandmarks(String),
}
