//! The error type of the crate.

/// What can go wrong building a baseline model or fitting it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BaselineError {
    /// The model options are out of range (no components, a rank above the
    /// template's, …).
    #[error("invalid model options: {0}")]
    InvalidModelOptions(String),
    /// The fit options are out of range (no iterations, a negative prior weight, …).
    #[error("invalid fit options: {0}")]
    InvalidFitOptions(String),
    /// The template cannot carry the model (fewer than two identities,
    /// shapes that do not vary, coincident eye corners, …).
    #[error("template {template}: {problem}")]
    DegenerateTemplate {
        /// The template's name.
        template: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The landmarks cannot be fitted (a non-finite coordinate, no
    /// inter-ocular distance, all points coincident).
    #[error("degenerate landmarks: {0}")]
    DegenerateLandmarks(String),
    /// A coefficient vector has the wrong length or a non-finite entry.
    #[error("{kind} coefficients: {problem}")]
    InvalidCoefficients {
        /// `shape`, `expression`, `identity`.
        kind: &'static str,
        /// What is wrong.
        problem: String,
    },
}
