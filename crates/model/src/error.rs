//! The common error of every fitting method.

/// Why a fit could not be made (or a fit's weights cannot be used); every
/// method of crate `fit` and the [`crate::FaceModel`] blends return it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// An option is out of its range (the message names it).
    #[error("invalid fit option: {0}")]
    InvalidOptions(String),
    /// The face model cannot be searched (the message names the mesh).
    #[error("template database {name:?}: {problem}")]
    DegenerateTemplate {
        /// Database name.
        name: String,
        /// What is wrong.
        problem: String,
    },
    /// The input landmarks cannot be fitted (e.g. all coincide, no nose axis,
    /// no inter-ocular distance).
    #[error("the landmarks cannot be fitted: {0}")]
    DegenerateLandmarks(String),
    /// Weight vectors (e.g. of an edited fit) do not match the face model.
    #[error(
        "{identity_weights} identity and {expression_weights} expression weights for a model of {identities} identities and {expressions} expressions"
    )]
    WeightCount {
        /// Length of the identity weights.
        identity_weights: usize,
        /// Length of the expression weights.
        expression_weights: usize,
        /// Identities of the model.
        identities: usize,
        /// Expressions of the model.
        expressions: usize,
    },
    /// A mesh buffer handed to [`crate::FaceModel::try_blend_mesh`] has the wrong length.
    #[error("a mesh buffer of {len} vertices for a model of {vertices} vertices")]
    BufferLength {
        /// Length of the buffer.
        len: usize,
        /// Vertices of the model.
        vertices: usize,
    },
}
