//! Errors of shape-space operations.

/// Why a shape-space operation could not be carried out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KendallError {
    /// The configuration has fewer points than a shape needs (at least 2... see docs).
    #[error("a configuration needs at least {needed} points, this one has {got}")]
    TooFewPoints {
        /// Points needed.
        needed: usize,
        /// Points given.
        got: usize,
    },
    /// All points coincide: the configuration has zero size and no pre-shape.
    #[error("all points coincide: the configuration has zero size")]
    ZeroSize,
    /// A coordinate is NaN or infinite.
    #[error("point {index} has a non-finite coordinate")]
    NonFinite {
        /// Index of the offending point.
        index: usize,
    },
    /// Two configurations that must have the same number of points do not.
    #[error("the configurations have {left} and {right} points")]
    PointCountMismatch {
        /// Points in the first.
        left: usize,
        /// Points in the second.
        right: usize,
    },
}
