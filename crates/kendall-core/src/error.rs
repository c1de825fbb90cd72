//! Errors of shape-space operations.

/// Why a shape-space operation could not be carried out.
///
/// The library does not know where a configuration came from; callers that read
/// files (the `dlm` crate, the CLI) wrap these with the file name.
/// Non-exhaustive: new operations may add causes.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KendallError {
    /// The configuration has fewer points than a pre-shape needs (two: with one
    /// point nothing is left after removing the translation).
    #[error("a configuration needs at least {needed} points, this one has {got}")]
    TooFewPoints {
        /// Points needed.
        needed: usize,
        /// Points given.
        got: usize,
    },
    /// All points coincide (to within 1e-12 of the largest coordinate): the
    /// configuration has zero size and therefore no pre-shape.
    #[error("all points coincide: the configuration has zero size and no shape")]
    ZeroSize,
    /// A coordinate is NaN or infinite.
    #[error("point {index} has a non-finite coordinate")]
    NonFinite {
        /// Index (0-based) of the offending point.
        index: usize,
    },
    /// Two configurations that must have the same number of points do not.
    #[error("the configurations have {left} and {right} points; they must have the same number")]
    PointCountMismatch {
        /// Points in the first.
        left: usize,
        /// Points in the second.
        right: usize,
    },
    /// A scalar argument (a geodesic parameter, a tolerance) is out of its domain.
    #[error("{name} = {value} is out of range: {expected}")]
    InvalidParameter {
        /// Name of the argument.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What the argument must be.
        expected: &'static str,
    },
    /// A mean of no shapes was asked for.
    #[error("the Fréchet mean of an empty set of shapes is undefined")]
    EmptySet,
    /// The Fréchet mean iteration did not reach the tolerance.
    #[error(
        "the Fréchet mean did not converge in {iterations} iterations \
         (gradient norm {residual:e} above the tolerance {tolerance:e})"
    )]
    NotConverged {
        /// Iterations carried out.
        iterations: usize,
        /// Norm of the last gradient (mean of the log maps), in radians.
        residual: f64,
        /// The tolerance asked for.
        tolerance: f64,
    },
}

/// `Ok(())` when two point counts agree.
pub(crate) fn check_counts(left: usize, right: usize) -> Result<(), KendallError> {
    if left == right {
        Ok(())
    } else {
        Err(KendallError::PointCountMismatch { left, right })
    }
}
