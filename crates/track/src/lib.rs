//! Tracking a face through video landmarks: one identity for the whole take,
//! smooth pose and expression curves.
//!
//! 1. **Identity** ([`Tracker::track`]): single-image `psks-prior` fits of
//!    evenly spaced frames; the best frame (lowest residual, frontal
//!    preferred) and the frames of the most different poses (farthest-point
//!    selection in yaw, pitch, roll) are fitted jointly with one identity
//!    (`bilinear::BilinearModel::fit_shared_identity`), which is then held
//!    fixed.
//! 2. **Frames**: per frame only the camera and the expression weights are
//!    fitted (`bilinear::BilinearModel::fit_frame`, a 136 × 25 damped
//!    Gauss–Newton system), warm-started from the previous accepted frame;
//!    after a gap longer than [`TrackOptions::max_gap_s`], or when the warm
//!    start lost the face, from a single-image fit.
//! 3. **Smoothing** ([`smooth`]): the rotation (as `log(R R_refᵀ)`), the
//!    projection's scale and translation and the expression weights, per
//!    channel, with the noise measured from the take itself; frames without
//!    landmarks, failed fits and outliers (a residual above
//!    [`TrackOptions::outlier_nme`] × the take's median, or a jump off the
//!    curve beyond [`TrackOptions::outlier_gate`] noise units) are bridged.
//!
//! ```no_run
//! # fn demo(fitter: fit::Fitter, frames: Vec<track::Frame>) -> Result<(), track::TrackError> {
//! let tracker = track::Tracker::new(fitter, &track::TrackOptions::default())?;
//! let take = tracker.track(&frames)?;
//! for f in &take.frames {
//!     println!("{:.3} s {:?} yaw {:.1}°", f.time, f.status, f.pose.yaw_deg);
//! }
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
// `!(x > t)` is deliberate throughout: it rejects NaN along with small values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![allow(clippy::needless_range_loop)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod animation;
mod error;
pub mod eval;
mod options;
pub mod smooth;
mod tracker;

pub use error::TrackError;
pub use options::TrackOptions;
pub use smooth::Smoother;
pub use tracker::{Frame, FrameStatus, Take, TrackedFrame, Tracker};
