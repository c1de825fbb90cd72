//! The error type of the crate.

/// What can go wrong building a [`crate::BilinearModel`], fitting or regenerating.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BilinearError {
    /// The basis options are out of range (a zero rank, a non-finite tolerance, …).
    #[error("invalid basis options: {0}")]
    InvalidBasisOptions(String),
    /// The fit options are out of range (a negative prior, no iterations, a bad focal length, …).
    #[error("invalid fit options: {0}")]
    InvalidFitOptions(String),
    /// The template cannot carry a bilinear model (fewer than two identities,
    /// landmarks that do not vary, …).
    #[error("template {template}: {problem}")]
    DegenerateTemplate {
        /// The template's name.
        template: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A weight vector does not have one entry per template identity / expression,
    /// or holds a non-finite value.
    #[error("{kind} weights: {problem}")]
    InvalidWeights {
        /// `identity` or `expression`.
        kind: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// The initial camera is unusable (a non-finite rotation, scale or translation).
    #[error("invalid initial state: {0}")]
    InvalidInitialState(String),
    /// The landmarks cannot be fitted (a non-finite coordinate, no inter-ocular
    /// distance, all points coincident).
    #[error("degenerate landmarks: {0}")]
    DegenerateLandmarks(String),
    /// The template given to regeneration is not the one the model was built from.
    #[error("template mismatch: the model was built from {model}, regeneration was given {given}")]
    TemplateMismatch {
        /// The model's template (name and counts).
        model: String,
        /// The template passed in.
        given: String,
    },
    /// Reading or writing a stored model failed (the I/O error's message).
    #[error("model file I/O: {0}")]
    Io(String),
    /// A stored model is not in this crate's format or is inconsistent.
    #[error("invalid model file: {0}")]
    InvalidModelFile(String),
    /// The model was built without its mesh part ([`crate::BasisOptions::mesh`] false).
    #[error("the model was built without the mesh basis (BasisOptions::mesh = false)")]
    NoMeshBasis,
}
