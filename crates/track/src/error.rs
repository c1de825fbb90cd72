//! The error type of the crate.

/// What can go wrong tracking a take.
#[derive(Debug, thiserror::Error)]
pub enum TrackError {
    /// The fitter's method fits no bilinear model (only `psks-prior` does).
    #[error(
        "tracking needs the psks-prior method (a bilinear model to hold the identity in), not {0}"
    )]
    NotBilinear(String),
    /// Out-of-range options or frame times.
    #[error("invalid tracking input: {0}")]
    InvalidOptions(String),
    /// No frame of the take has landmarks (or none could be tracked).
    #[error("no frame of the take has a face that could be fitted")]
    NoFace,
    /// No frame could be fitted: the first frame's error.
    #[error("frame {frame}: {source}")]
    Fit {
        /// The frame.
        frame: usize,
        /// The fit's error.
        source: model::FitError,
    },
    /// The bilinear model refused the take's data (e.g. the joint identity fit).
    #[error(transparent)]
    Bilinear(#[from] bilinear::BilinearError),
    /// A frame was pushed to a [`crate::Stream`] after its
    /// [`finish`](crate::Stream::finish).
    #[error("the stream is finished: it takes no more frames (start a new stream for a new take)")]
    Finished,
    /// A result the method should have produced was missing.
    #[error("internal: {0}")]
    Internal(String),
}
