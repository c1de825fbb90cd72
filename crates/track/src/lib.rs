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
//!    channel, with the noise measured from the take itself (at least the
//!    change that moves the landmarks by 0.1 % IOD, so that noise-free data
//!    has a usable scale); frames without landmarks, failed fits and
//!    outliers (a residual above [`TrackOptions::outlier_nme`] × the take's
//!    median, the median at least 0.5 % IOD, or a jump off the curve beyond
//!    [`TrackOptions::outlier_gate`] noise units) are bridged.
//!
//! # Choices, by measurement
//! `cargo run --release -p kfm-track --example track_benchmark -- --seeds 7` (the
//! tuning seed; docs/measurements.md's table is seeds 2019 and 2020), medians over its
//! four 10 s takes (yaw sweep, nod, roll, mixed) unless said:
//!
//! * smoother: Kalman + RTS (time scales 0.03–0.3 s) against One Euro
//!   (minimum cutoffs 0.4–3 Hz): pose 1.64–1.68° against 1.85–2.42° for One Euro (a
//!   causal filter lags), jitter 3–36 % of per-frame fitting's against
//!   16–18 %; the default strength (τ = 0.18 s) is where a fast head shake
//!   (yaw ±35° at 1 Hz) still has its lowest pose error (1.40°; twice as
//!   strong: 1.48°, lagging) while the jitter of the slower takes is 5 %;
//! * the per-frame expression prior centred on the neutral face, not on the
//!   previous frame (a temporal prior that lags): pose 2.45° against 3.15°,
//!   3D 0.0133 against 0.0154 (measured early, on two 4 s takes of seed
//!   2019, the seed of docs/measurements.md: that one choice saw it);
//! * one Gauss–Newton iteration per warm-started frame: 1–4 iterations gave
//!   the same pose (1.67–1.69°), 3D error and jitter;
//! * 8 identity candidates and 6 joint frames, chosen for speed (the
//!   identity stage is about a third of the tracking time; not compared for
//!   accuracy against more); the identity prior counted once over the frames
//!   (3× or 6× it: identity error 0.0117, 0.0123 against 0.0114).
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
pub mod input;
mod options;
pub mod smooth;
pub mod stream;
mod tracker;

pub use error::TrackError;
pub use options::TrackOptions;
pub use smooth::Smoother;
pub use stream::Stream;
pub use tracker::{Frame, FrameStatus, Take, TrackedFrame, Tracker};

/// The method a [`Tracker`]'s fitter runs: `psks-prior` with a weak
/// perspective camera, the setting the tracking benchmark was measured with
/// (its frames are fitted in the camera model of the take's first fit, and the
/// single-image default `--focal-length inverse-depth` may move into
/// perspective for one frame and not the next), and the expression prior
/// centred on the initial expression (PSKS's template face): on the tracking
/// benchmark's seed 7 that gives tracking a median pose error of 1.44°
/// against 1.53° centred on the neutral face (the single-image default,
/// better on the hold-out benchmark), and 3D error 0.0117 against 0.0122 IOD.
#[must_use]
pub fn fit_method() -> fit::Method {
    let mut method = fit::Method::default();
    if let Some(o) = method.psks_prior_options_mut() {
        o.focal_length = fit::method::psks_prior::FocalLength::WeakPerspective;
        o.fit.expression_prior_initial = true;
    }
    method
}
