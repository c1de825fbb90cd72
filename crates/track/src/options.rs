//! Options of the tracker.

use crate::TrackError;
use crate::smooth::Smoother;

/// Centre the per-frame expression prior on the previous frame's weights
/// (a temporal prior) rather than on the neutral face (see the crate docs
/// for the measurement).
pub(crate) const PRIOR_ON_PREVIOUS: bool = false;

/// Options of [`crate::Tracker`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct TrackOptions {
    /// The smoother of the pose and expression curves.
    pub smoother: Smoother,
    /// Smoothing strength: 1 the default, larger smoother (and slower to
    /// follow fast motion), smaller closer to the per-frame values; must be > 0.
    pub smoothing: f64,
    /// Frames the identity is fitted on jointly (well-spread poses).
    pub identity_frames: usize,
    /// Frames fitted alone to choose them from (evenly spaced over the take).
    pub identity_candidates: usize,
    /// Damped Gauss–Newton iterations of a warm-started frame.
    pub frame_iterations: usize,
    /// After a gap longer than this (seconds) a frame starts from a
    /// single-image fit instead of the previous frame.
    pub max_gap_s: f64,
    /// A frame whose landmark residual (NME) exceeds this multiple of the
    /// take's median is an outlier.
    pub outlier_nme: f64,
    /// A frame whose camera parameters lie further than this many noise
    /// standard deviations (RMS over the parameters) from the smoothed curve
    /// is an outlier.
    pub outlier_gate: f64,
}

impl Default for TrackOptions {
    fn default() -> Self {
        Self {
            smoother: Smoother::Kalman,
            smoothing: 1.0,
            identity_frames: 6,
            identity_candidates: 8,
            frame_iterations: 1,
            max_gap_s: 0.5,
            outlier_nme: 2.5,
            outlier_gate: 6.0,
        }
    }
}

impl TrackOptions {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`TrackError::InvalidOptions`] naming the option.
    pub fn validate(&self) -> Result<(), TrackError> {
        let bad = |m: String| Err(TrackError::InvalidOptions(m));
        if !(self.smoothing > 0.0 && self.smoothing.is_finite()) {
            return bad(format!("smoothing {} must be positive", self.smoothing));
        }
        if self.identity_frames == 0 || self.identity_candidates == 0 || self.frame_iterations == 0
        {
            return bad(
                "identity_frames, identity_candidates and frame_iterations must be ≥ 1".into(),
            );
        }
        for (name, v) in [
            ("max_gap_s", self.max_gap_s),
            ("outlier_nme", self.outlier_nme),
            ("outlier_gate", self.outlier_gate),
        ] {
            if !(v > 0.0) {
                return bad(format!("{name} = {v} must be positive"));
            }
        }
        Ok(())
    }
}
