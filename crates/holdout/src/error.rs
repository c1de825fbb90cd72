//! The errors of the hold-out benchmark.

use template::anny::AnnyError;

/// Why a hold-out set could not be made or scored.
#[derive(Debug, thiserror::Error)]
pub enum HoldoutError {
    /// The default model's sources could not be read (no wheel, bad wheel).
    #[error("cannot read the default model's sources: {0}")]
    Sources(#[from] AnnyError),
    /// A configuration value is out of its range.
    #[error("invalid hold-out configuration: {0}")]
    InvalidConfig(String),
    /// A generated landmark set was rejected by `dlm` (a face projected to a
    /// line or out of range: a configuration that puts the face behind or
    /// through the camera).
    #[error("face {face}: the generated landmarks are invalid: {source}")]
    Landmarks {
        /// The face index.
        face: usize,
        /// The cause.
        source: dlm::InputError,
    },
    /// Landmarks handed to a metric hold a NaN or an infinity.
    #[error("{what}: a coordinate is not finite")]
    NonFinite {
        /// Which input (e.g. "fitted 3D landmarks").
        what: &'static str,
    },
    /// Landmarks handed to a metric all coincide (no shape, no rotation).
    #[error("{what}: all points coincide")]
    Degenerate {
        /// Which input.
        what: &'static str,
    },
    /// A fitting method failed on a benchmark face.
    #[error("face {face}: {method} failed: {source}")]
    Fit {
        /// The face index.
        face: usize,
        /// The method's name.
        method: &'static str,
        /// The cause.
        source: model::FitError,
    },
    /// The face model could not blend its own mean neutral face (a model
    /// whose identity or expression counts do not match its blends).
    #[error("the face model's mean face: {0}")]
    MeanFace(#[source] model::FitError),
    /// A chart could not be drawn or encoded (no font registered, a bad font).
    #[error("cannot draw a chart: {0}")]
    Plot(String),
    /// A file of a cross-model set is missing, unreadable or not in the
    /// set's layout.
    #[error("{}: {problem}", path.display())]
    CrossModelFile {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// A metric was asked for a calibration from no faces.
    #[error("the frame-offset calibration needs at least one frontal face")]
    EmptyCalibration,
}
