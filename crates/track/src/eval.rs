//! The tracking benchmark: per-frame fitting against tracking on synthetic
//! takes with ground truth (`holdout::take`: held-out identities and
//! expressions, smooth motion, 1.5 % IOD noise, dropped and outlier frames).
//!
//! Per take and method:
//! - **pose error** and **3D landmark error** (`holdout::metrics`, the frame
//!   offset calibrated once on frontal calibration faces with the per-frame
//!   fitter, whose model frame tracking shares), medians over the frames
//!   whose input is clean (neither dropped nor corrupted), and the pose
//!   error's median over the bridged frames (dropped or outlier) for tracking;
//! - **jitter**: the RMS over frames and the three angles (yaw, pitch, roll)
//!   of the second difference `θ_{t+1} − 2θ_t + θ_{t−1}`, degrees, over the
//!   triples of consecutive clean frames (the truth's own is reported too:
//!   the motion's share);
//! - **identity**: the neutral face's 68 landmarks of the identity weights,
//!   their error against the true identity's (3D landmark error, median
//!   over frames for per-frame fitting) and their spread over the take (the
//!   mean 3D landmark error of each frame's identity against the frames'
//!   mean; 0 for tracking by construction).

use crate::{Take, Tracker};
use holdout::metrics::{self, FrameOffset};
use holdout::take::{Corruption, Take as Truth};
use model::{FaceModel, Fit, LANDMARK_COUNT, Pose};
use nalgebra::{Rotation3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The scores of one method on one take (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MethodScore {
    /// Median pose error over the clean frames, degrees.
    pub pose_deg: f64,
    /// Median 3D landmark error / IOD over the clean frames.
    pub landmark_3d: f64,
    /// RMS second difference of the angles over clean triples, degrees.
    pub jitter_deg: f64,
    /// Identity error (neutral landmarks) / IOD.
    pub identity_error: f64,
    /// Spread of the identity over the take / IOD.
    pub identity_spread: f64,
    /// Median pose error over the dropped and outlier frames (NaN where the
    /// method gives nothing for them), degrees.
    pub bridged_pose_deg: f64,
}

/// Both methods on one take.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TakeScore {
    /// The take's index.
    pub take: usize,
    /// The motion's name.
    pub motion: &'static str,
    /// Frames.
    pub frames: usize,
    /// The true curves' own jitter, degrees.
    pub truth_jitter_deg: f64,
    /// Per-frame fitting.
    pub per_frame: MethodScore,
    /// Tracking.
    pub tracked: MethodScore,
    /// Tracking time per frame (identity included), milliseconds.
    pub track_ms_per_frame: f64,
}

/// Per-frame fits of a take's inputs (in parallel), `None` where there is no
/// input or the fit failed.
#[must_use]
pub fn per_frame_fits(fitter: &fit::Fitter, take: &Truth) -> Vec<Option<Fit>> {
    take.frames
        .par_iter()
        .map(|f| f.input.as_ref().and_then(|lm| fitter.fit(lm).ok()))
        .collect()
}

/// The frames of a take as the tracker's input.
#[must_use]
pub fn frames(take: &Truth) -> Vec<crate::Frame> {
    take.frames
        .iter()
        .map(|f| crate::Frame {
            time: f.time,
            landmarks: f.input.clone(),
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// RMS second difference of the angles over the triples `(k−1, k, k+1)`
/// where `keep` holds for all three, degrees.
#[must_use]
pub fn jitter(poses: &[Option<Pose>], keep: &[bool]) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for k in 1..poses.len().saturating_sub(1) {
        if !(keep[k - 1] && keep[k] && keep[k + 1]) {
            continue;
        }
        let (Some(a), Some(b), Some(c)) = (poses[k - 1], poses[k], poses[k + 1]) else {
            continue;
        };
        for (x, y, z) in [
            (a.yaw_deg, b.yaw_deg, c.yaw_deg),
            (a.pitch_deg, b.pitch_deg, c.pitch_deg),
            (a.roll_deg, b.roll_deg, c.roll_deg),
        ] {
            sum += (x - 2.0 * y + z).powi(2);
            n += 1;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

fn posed(head: &[[f64; 3]; LANDMARK_COUNT], r: &Rotation3<f64>) -> [[f64; 3]; LANDMARK_COUNT] {
    head.map(|x| (r * Vector3::from(x)).into())
}

fn neutral(n: usize) -> Vec<f64> {
    (0..n).map(|e| f64::from(u8::from(e == 0))).collect()
}

fn spread(shapes: &[[[f64; 3]; LANDMARK_COUNT]]) -> f64 {
    if shapes.len() < 2 {
        return 0.0;
    }
    let n = shapes.len() as f64;
    let mean: [[f64; 3]; LANDMARK_COUNT] = std::array::from_fn(|j| {
        std::array::from_fn(|c| shapes.iter().map(|s| s[j][c]).sum::<f64>() / n)
    });
    median(
        shapes
            .iter()
            .filter_map(|s| metrics::landmark_error_3d(s, &mean).ok())
            .collect(),
    )
}

/// Scores per-frame fits and a tracked take against the truth.
///
/// # Errors
/// The metrics' errors (a non-finite or degenerate estimate).
pub fn score_take(
    model: &dyn FaceModel,
    truth: &Truth,
    per_frame: &[Option<Fit>],
    tracked: &Take,
    offset: &FrameOffset,
    track_ms: f64,
) -> Result<TakeScore, holdout::HoldoutError> {
    let n = truth.frames.len();
    let clean: Vec<bool> = truth
        .frames
        .iter()
        .map(|f| f.corruption == Corruption::None)
        .collect();
    let truth_poses: Vec<Option<Pose>> = truth
        .frames
        .iter()
        .map(|f| Some(Pose::of(&f.face.rotation)))
        .collect();
    let truth_jitter = jitter(&truth_poses, &clean);
    let ne = model.expression_count();

    // Per-frame fitting.
    let mut pose = Vec::new();
    let mut l3d = Vec::new();
    let mut ids = Vec::new();
    let mut id_err = Vec::new();
    for (f, fit) in truth.frames.iter().zip(per_frame) {
        let Some(fit) = fit else { continue };
        let Ok(head) = model.try_landmarks(&fit.identity_weights, &fit.expression_weights) else {
            continue;
        };
        let est = posed(&head, &fit.camera.rotation);
        if f.corruption == Corruption::None {
            pose.push(metrics::pose_error_deg(
                &est,
                &f.face.landmarks_3d,
                &f.face.rotation,
                offset,
            )?);
            l3d.push(metrics::landmark_error_3d(&est, &f.face.landmarks_3d)?);
            if let Ok(id) = model.try_landmarks(&fit.identity_weights, &neutral(ne)) {
                id_err.push(metrics::landmark_error_3d(&id, &truth.neutral_landmarks)?);
                ids.push(id);
            }
        }
    }
    let pf_poses: Vec<Option<Pose>> = per_frame
        .iter()
        .map(|f| f.as_ref().map(|f| f.pose))
        .collect();
    let per_frame_score = MethodScore {
        pose_deg: median(pose),
        landmark_3d: median(l3d),
        jitter_deg: jitter(&pf_poses, &clean),
        identity_error: median(id_err),
        identity_spread: spread(&ids),
        bridged_pose_deg: f64::NAN,
    };

    // Tracking.
    let mut pose = Vec::new();
    let mut bridged = Vec::new();
    let mut l3d = Vec::new();
    for (f, t) in truth.frames.iter().zip(&tracked.frames) {
        let est = posed(&t.head_landmarks, &t.camera.rotation);
        let e = metrics::pose_error_deg(&est, &f.face.landmarks_3d, &f.face.rotation, offset)?;
        if f.corruption == Corruption::None {
            pose.push(e);
            l3d.push(metrics::landmark_error_3d(&est, &f.face.landmarks_3d)?);
        } else {
            bridged.push(e);
        }
    }
    let id = model
        .try_landmarks(&tracked.identity_weights, &neutral(ne))
        .map_err(|e| holdout::HoldoutError::Fit {
            face: truth.index,
            method: "track",
            source: e,
        })?;
    let tr_poses: Vec<Option<Pose>> = tracked.frames.iter().map(|f| Some(f.pose)).collect();
    let tracked_score = MethodScore {
        pose_deg: median(pose),
        landmark_3d: median(l3d),
        jitter_deg: jitter(&tr_poses, &clean),
        identity_error: metrics::landmark_error_3d(&id, &truth.neutral_landmarks)?,
        identity_spread: 0.0,
        bridged_pose_deg: median(bridged),
    };
    Ok(TakeScore {
        take: truth.index,
        motion: truth.motion.name(),
        frames: n,
        truth_jitter_deg: truth_jitter,
        per_frame: per_frame_score,
        tracked: tracked_score,
        track_ms_per_frame: track_ms / n.max(1) as f64,
    })
}

/// Tracks a take with `tracker` (the whole take at once, or frame by frame
/// through a [`crate::Stream`] when `stream`) and scores it against
/// `per_frame` fits.
///
/// # Errors
/// [`crate::TrackError`] from the tracker (boxed with the metric errors).
pub fn track_and_score(
    tracker: &Tracker,
    truth: &Truth,
    per_frame: &[Option<Fit>],
    offset: &FrameOffset,
    stream: bool,
) -> Result<(Take, TakeScore), Box<dyn std::error::Error + Send + Sync>> {
    let input = frames(truth);
    let t = std::time::Instant::now();
    let take = if stream {
        tracker.track_stream(&input)?
    } else {
        tracker.track(&input)?
    };
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let model = tracker.fitter().face_model();
    let score = score_take(&*model, truth, per_frame, &take, offset, ms)?;
    Ok((take, score))
}
