//! The tracker: one identity per take, per-frame pose and expression warm
//! started from the previous frame, smoothed curves (see the crate docs).

use crate::smooth::{self, Smoother};
use crate::{TrackError, TrackOptions};
use bilinear::{BilinearModel, FixedIdentity, FrameFit, FrameStart};
use fit::Fitter;
use fit::method::psks_prior::{PsksPriorDetails, bilinear_camera, model_camera};
use model::{FIT_FORMAT_VERSION, Fit, LANDMARK_COUNT, Pose, Timings};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;

/// One frame of a take: its time and its landmarks, `None` when the detector
/// found no face.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Seconds from the start of the take.
    pub time: f64,
    /// The 68 landmarks, pixels.
    pub landmarks: Option<dlm::Landmarks>,
}

/// What happened to a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameStatus {
    /// Fitted and used by the smoother.
    Tracked,
    /// No landmarks: bridged by the smoother.
    Missing,
    /// Fitted, but rejected (its residual or its jump from the curve is too
    /// large): bridged.
    Outlier,
    /// The fit failed: bridged.
    Failed,
}

/// One frame of a tracked take.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedFrame {
    /// Frame index in the take.
    pub index: usize,
    /// Seconds.
    pub time: f64,
    /// What happened to it.
    pub status: FrameStatus,
    /// The smoothed camera.
    pub camera: model::Camera,
    /// The smoothed head pose.
    pub pose: Pose,
    /// The smoothed expression weights β (sum 1, `β_{e≥1} ≥ 0`).
    pub expression_weights: Vec<f64>,
    /// The 68 model landmarks (template landmark vertices) in the head frame.
    pub head_landmarks: [[f64; 3]; LANDMARK_COUNT],
    /// The smoothed model's landmarks projected, pixels.
    pub fitted_landmarks: Vec<[f64; 2]>,
    /// Mean distance of `fitted_landmarks` to the input / its outer
    /// inter-ocular distance; `None` without landmarks.
    pub nme: Option<f64>,
    /// The per-frame fit's pose before smoothing, when the frame was fitted.
    pub raw_pose: Option<Pose>,
    /// The per-frame fit's NME before smoothing, when the frame was fitted.
    pub raw_nme: Option<f64>,
}

/// A tracked take.
#[derive(Debug, Clone, PartialEq)]
pub struct Take {
    /// The template's name.
    pub template: String,
    /// Identity weights α of the take (one per template identity).
    pub identity_weights: Vec<f64>,
    /// Identity coefficients `a` of the reduced basis.
    pub identity_coefficients: Vec<f64>,
    /// Template identity names.
    pub identity_names: Vec<String>,
    /// Template expression names.
    pub expression_names: Vec<String>,
    /// The frames the identity was fitted on.
    pub identity_frames: Vec<usize>,
    /// The best frame (lowest single-image residual, frontal preferred).
    pub best_frame: usize,
    /// Every frame of the take, in order.
    pub frames: Vec<TrackedFrame>,
    /// Milliseconds: `identity`, `frames`, `smoothing`, and `total`.
    pub timings_ms: Timings,
}

impl Take {
    /// Frame `k` as a method-neutral [`model::Fit`] (method `track`), e.g. to
    /// regenerate its mesh or write its report.
    ///
    /// # Panics
    /// When `k` is out of range.
    #[must_use]
    pub fn fit(&self, k: usize) -> Fit {
        let f = &self.frames[k];
        Fit {
            version: FIT_FORMAT_VERSION,
            method: "track".to_owned(),
            template: self.template.clone(),
            identity_weights: self.identity_weights.clone(),
            expression_weights: f.expression_weights.clone(),
            identity_names: self.identity_names.clone(),
            expression_names: self.expression_names.clone(),
            camera: f.camera,
            pose: f.pose,
            fitted_landmarks: f.fitted_landmarks.clone(),
            kendall_error: f64::NAN,
            nme: f.nme.unwrap_or(f64::NAN),
            timings_ms: Timings::default(),
            details: serde_json::json!({
                "frame": f.index,
                "time": f.time,
                "status": f.status,
            }),
        }
    }

    /// The first frame's time, seconds: the time origin of the take's
    /// animation (its keyframe times are `time − time_origin`, see
    /// [`crate::animation`]); 0 for a take without frames.
    #[must_use]
    pub fn time_origin(&self) -> f64 {
        self.frames.first().map_or(0.0, |f| f.time)
    }

    /// Frames per status: tracked, missing, outlier, failed.
    #[must_use]
    pub fn counts(&self) -> [usize; 4] {
        let mut c = [0; 4];
        for f in &self.frames {
            c[match f.status {
                FrameStatus::Tracked => 0,
                FrameStatus::Missing => 1,
                FrameStatus::Outlier => 2,
                FrameStatus::Failed => 3,
            }] += 1;
        }
        c
    }
}

/// Tracks takes: owns a `psks-prior` [`Fitter`] (its bilinear model and options).
#[derive(Debug, Clone)]
pub struct Tracker {
    fitter: Fitter,
    model: Arc<BilinearModel>,
    fit_options: bilinear::FitOptions,
    /// The per-frame fit's (warm starts).
    frame_options: bilinear::FitOptions,
    options: TrackOptions,
}

/// The number of smoothed camera parameters: ω (3), then `ln s, t_x, t_y` or `T`.
pub(crate) const CAMERA_CHANNELS: usize = 6;

/// Frame `k`'s time must be finite and after the previous frame's.
pub(crate) fn check_time(k: usize, time: f64, previous: Option<f64>) -> Result<(), TrackError> {
    if !time.is_finite() || previous.is_some_and(|p| !(time > p)) {
        return Err(TrackError::InvalidOptions(format!(
            "frame {k}: time {time} is not finite and after the previous frame's"
        )));
    }
    Ok(())
}

/// The smallest measurement noise the smoother and the outlier gate assume,
/// as a landmark displacement in inter-ocular distances: 0.1 % of the IOD, a
/// tenth of a pixel on a face 100 px across the eyes, below the rounding
/// noise of whole-pixel landmarks (0.29 px RMS) and any detector's. Without
/// it a noise-free take measures a noise of 0 (or of the fits' rounding,
/// 10⁻⁹) and every frame lies "infinitely many noise units" off the curve.
pub(crate) const NOISE_FLOOR_IOD: f64 = 1e-3;

/// The smallest typical residual (NME) the residual outlier test multiplies
/// by [`TrackOptions::outlier_nme`]: on data the model fits exactly the
/// median residual is ~0 and a frame at 10⁻⁸ would be an outlier; 0.5 % IOD
/// is below any landmark detector's error.
pub(crate) const NME_FLOOR: f64 = 0.005;

/// The residual above which a fitted frame is an outlier, against the
/// typical residual `typical` (floored at [`NME_FLOOR`]).
pub(crate) fn residual_limit(options: &TrackOptions, typical: f64) -> f64 {
    options.outlier_nme * typical.max(NME_FLOOR)
}

/// The noise floor of each smoothed channel ([`Tracker::measure`]'s order):
/// the change of the channel that moves the landmarks by
/// [`NOISE_FLOOR_IOD`] · IOD, for a face `iod_px` pixels across the eyes
/// seen by `camera`. A rotation by δ and a relative change of scale δ move
/// points one IOD from the centre by δ IOD; a translation moves them by its
/// pixels (perspective: `f/d` pixels per unit across, a depth change by the
/// relative scale); an expression weight δ moves them by δ of the
/// expression's displacement (at most about an IOD).
pub(crate) fn noise_floors(channels: usize, iod_px: f64, camera: &bilinear::Camera) -> Vec<f64> {
    let f = NOISE_FLOOR_IOD;
    let px = f * if iod_px > 0.0 && iod_px.is_finite() {
        iod_px
    } else {
        1.0
    };
    let projection = match camera.projection {
        bilinear::Projection::ScaledOrthographic { .. } => [f, px, px],
        bilinear::Projection::Perspective {
            focal_px,
            translation,
            ..
        } => {
            let depth = translation[2].abs();
            [px * depth / focal_px, px * depth / focal_px, f * depth]
        }
    };
    let mut out = vec![f; channels];
    out[3..CAMERA_CHANNELS].copy_from_slice(&projection);
    out
}

/// The median inter-ocular distance of the frames with landmarks, pixels.
pub(crate) fn median_iod(frames: &[Frame]) -> f64 {
    median(
        frames
            .iter()
            .filter_map(|f| f.landmarks.as_ref().map(dlm::Landmarks::inter_ocular))
            .collect(),
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The camera parameters smoothed: `ω = log(R R_refᵀ)` and the projection's.
///
/// The logarithm is taken of the quaternion (angle `2 atan2(|v|, |w|)`), not
/// of the matrix: `Rotation3::scaled_axis` takes `acos((tr R − 1)/2)`, which
/// is NaN when rounding puts the trace of a rotation within a few ulps of the
/// identity above 3 — every frame of a noise-free still take.
fn pack(camera: &bilinear::Camera, reference: &Rotation3<f64>) -> [f64; CAMERA_CHANNELS] {
    let w = UnitQuaternion::from_rotation_matrix(&(camera.rotation * reference.inverse()))
        .scaled_axis();
    let p = match camera.projection {
        bilinear::Projection::ScaledOrthographic { scale, translation } => {
            [scale.ln(), translation[0], translation[1]]
        }
        bilinear::Projection::Perspective { translation, .. } => translation,
    };
    [w.x, w.y, w.z, p[0], p[1], p[2]]
}

fn unpack(
    v: &[f64; CAMERA_CHANNELS],
    like: &bilinear::Camera,
    reference: &Rotation3<f64>,
) -> bilinear::Camera {
    let rotation = Rotation3::new(Vector3::new(v[0], v[1], v[2])) * reference;
    let projection = match like.projection {
        bilinear::Projection::ScaledOrthographic { .. } => {
            bilinear::Projection::ScaledOrthographic {
                scale: v[3].exp(),
                translation: [v[4], v[5]],
            }
        }
        bilinear::Projection::Perspective {
            focal_px,
            principal_point,
            ..
        } => bilinear::Projection::Perspective {
            focal_px,
            principal_point,
            translation: [v[3], v[4], v[5].min(-1e-6)],
        },
    };
    bilinear::Camera {
        rotation,
        projection,
    }
}

impl Tracker {
    /// A tracker over `fitter`, which must fit a bilinear model (the default
    /// method `psks-prior`).
    ///
    /// # Errors
    /// [`TrackError::NotBilinear`] for another method;
    /// [`TrackError::InvalidOptions`] for out-of-range options.
    pub fn new(fitter: Fitter, options: &TrackOptions) -> Result<Self, TrackError> {
        options.validate()?;
        let (Some(model), fit::Method::PsksPrior(o)) =
            (fitter.method().bilinear_model(), &fitter.options().method)
        else {
            return Err(TrackError::NotBilinear(
                fitter.options().method.name().to_owned(),
            ));
        };
        let fit_options = bilinear::FitOptions {
            jaw_outline: o.jaw == fit::method::psks_prior::Jaw::Outline,
            expression_prior_initial: crate::options::PRIOR_ON_PREVIOUS,
            ..o.fit.clone()
        };
        let frame_options = bilinear::FitOptions {
            iterations: options.frame_iterations,
            camera_steps: 1,
            ..fit_options.clone()
        };
        Ok(Self {
            fitter,
            model,
            fit_options,
            frame_options,
            options: options.clone(),
        })
    }

    /// The fitter.
    #[must_use]
    pub fn fitter(&self) -> &Fitter {
        &self.fitter
    }

    /// The options.
    #[must_use]
    pub fn options(&self) -> &TrackOptions {
        &self.options
    }

    fn start_of(fit: &Fit) -> FrameStart {
        FrameStart {
            camera: bilinear_camera(&fit.camera),
            expression_weights: fit.expression_weights.clone(),
        }
    }

    /// The identity of a take: single-image fits of up to
    /// [`TrackOptions::identity_candidates`] evenly spaced frames, the best
    /// frame and up to [`TrackOptions::identity_frames`] well-spread poses
    /// among those whose residual is not an outlier's, then one identity
    /// fitted jointly to them. Returns the identity, the frames used and the
    /// best frame.
    pub(crate) fn identity(
        &self,
        frames: &[Frame],
    ) -> Result<(FixedIdentity, Vec<usize>, usize), TrackError> {
        let present: Vec<usize> = (0..frames.len())
            .filter(|&k| frames[k].landmarks.is_some())
            .collect();
        if present.is_empty() {
            return Err(TrackError::NoFace);
        }
        let n = self.options.identity_candidates.min(present.len()).max(1);
        let picks: Vec<usize> = (0..n)
            .map(|i| present[(i * present.len() + present.len() / (2 * n)) / n])
            .collect();
        let fits: Vec<(usize, Fit)> = picks
            .par_iter()
            .filter_map(|&k| {
                let lm = frames[k].landmarks.as_ref()?;
                self.fitter.fit(lm).ok().map(|f| (k, f))
            })
            .collect();
        let first_error = || {
            present
                .iter()
                .find_map(|&k| {
                    frames[k]
                        .landmarks
                        .as_ref()
                        .and_then(|lm| self.fitter.fit(lm).err())
                })
                .map_or(TrackError::NoFace, |e| TrackError::Fit {
                    frame: 0,
                    source: e,
                })
        };
        if fits.is_empty() {
            return Err(first_error());
        }
        let med = median(fits.iter().map(|(_, f)| f.nme).collect());
        let kept: Vec<&(usize, Fit)> = fits
            .iter()
            .filter(|(_, f)| f.nme <= residual_limit(&self.options, med))
            .collect();
        // Best: low residual, frontal preferred.
        let score = |f: &Fit| f.nme * (1.0 + (f.pose.yaw_deg / 45.0).powi(2));
        let Some(best) = kept
            .iter()
            .min_by(|a, b| score(&a.1).total_cmp(&score(&b.1)))
            .copied()
        else {
            return Err(first_error());
        };
        // Farthest-point selection in (yaw, pitch, roll).
        let angles = |f: &Fit| [f.pose.yaw_deg, f.pose.pitch_deg, f.pose.roll_deg];
        let dist =
            |a: [f64; 3], b: [f64; 3]| a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum::<f64>();
        let mut chosen = vec![best];
        while chosen.len() < self.options.identity_frames.min(kept.len()) {
            let next = kept
                .iter()
                .filter(|c| !chosen.iter().any(|s| s.0 == c.0))
                .max_by(|a, b| {
                    let d = |c: &(usize, Fit)| {
                        chosen
                            .iter()
                            .map(|s| dist(angles(&s.1), angles(&c.1)))
                            .fold(f64::INFINITY, f64::min)
                    };
                    d(a).total_cmp(&d(b))
                })
                .copied();
            match next {
                Some(c) => chosen.push(c),
                None => break,
            }
        }
        let a0 = PsksPriorDetails::of(&best.1)
            .map(|d| d.identity_coefficients)
            .map_err(|e| TrackError::Internal(format!("psks-prior details: {e}")))?;
        let points: Vec<[[f64; 2]; LANDMARK_COUNT]> = chosen
            .iter()
            .filter_map(|(k, _)| frames[*k].landmarks.as_ref().map(dlm::Landmarks::to_arrays))
            .collect();
        let starts: Vec<FrameStart> = chosen.iter().map(|(_, f)| Self::start_of(f)).collect();
        let options = bilinear::FitOptions {
            expression_prior_initial: true,
            iterations: self.fit_options.iterations.max(6),
            ..self.fit_options.clone()
        };
        let shared = self
            .model
            .fit_shared_identity(&points, &starts, &a0, &options)?;
        let mut used: Vec<usize> = chosen.iter().map(|c| c.0).collect();
        used.sort_unstable();
        Ok((shared.identity, used, best.0))
    }

    /// Tracks a whole take (see the crate docs). Frames without landmarks,
    /// failed fits and outliers are bridged; only a take in which no frame
    /// can be fitted is an error.
    ///
    /// # Errors
    /// [`TrackError::NoFace`] when no frame has landmarks; [`TrackError::Fit`]
    /// when no frame can be fitted; [`TrackError::Bilinear`] when the joint
    /// identity fit fails; [`TrackError::InvalidOptions`] for times that are
    /// not finite and increasing.
    pub fn track(&self, frames: &[Frame]) -> Result<Take, TrackError> {
        let t0 = Instant::now();
        for (k, f) in frames.iter().enumerate() {
            check_time(k, f.time, k.checked_sub(1).map(|j| frames[j].time))?;
        }
        let (identity, identity_frames, best_frame) = self.identity(frames)?;
        let t1 = Instant::now();
        let raw = self.fit_frames(frames, &identity);
        let t2 = Instant::now();
        let out = self.smooth_take(frames, &identity, &raw, best_frame)?;
        let t3 = Instant::now();
        let db = self.fitter.template();
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        Ok(Take {
            template: db.name().to_owned(),
            identity_weights: identity.identity_weights().to_vec(),
            identity_coefficients: identity.identity_coefficients().to_vec(),
            identity_names: db.identity_names().to_vec(),
            expression_names: db.expression_names().to_vec(),
            identity_frames,
            best_frame,
            frames: out,
            timings_ms: Timings {
                total: ms(t0, t3),
                stages: [
                    ("identity", ms(t0, t1)),
                    ("frames", ms(t1, t2)),
                    ("smoothing", ms(t2, t3)),
                ]
                .into_iter()
                .map(|(k, v)| (k.to_owned(), v))
                .collect(),
            },
        })
    }

    /// Per-frame fits with the identity fixed (see [`Stepper`]).
    fn fit_frames(&self, frames: &[Frame], identity: &FixedIdentity) -> Vec<Result<FrameFit, ()>> {
        let mut stepper = Stepper::default();
        frames
            .iter()
            .map(|frame| stepper.step(self, identity, frame))
            .collect()
    }

    fn smooth_take(
        &self,
        frames: &[Frame],
        identity: &FixedIdentity,
        raw: &[Result<FrameFit, ()>],
        best_frame: usize,
    ) -> Result<Vec<TrackedFrame>, TrackError> {
        let n = frames.len();
        let times: Vec<f64> = frames.iter().map(|f| f.time).collect();
        let ok: Vec<Option<&FrameFit>> = raw.iter().map(|r| r.as_ref().ok()).collect();
        let med = median(ok.iter().flatten().map(|f| f.nme).collect());
        let mut status: Vec<FrameStatus> = (0..n)
            .map(|k| match (&frames[k].landmarks, ok[k]) {
                (None, _) => FrameStatus::Missing,
                (Some(_), None) => FrameStatus::Failed,
                (Some(_), Some(f)) if f.nme > residual_limit(&self.options, med) => {
                    FrameStatus::Outlier
                }
                _ => FrameStatus::Tracked,
            })
            .collect();
        let Some(like_first) = (0..n).find(|&k| status[k] == FrameStatus::Tracked) else {
            return Err(TrackError::NoFace);
        };
        let reference_frame = if status[best_frame] == FrameStatus::Tracked {
            best_frame
        } else {
            like_first
        };
        let Some(reference_fit) = ok[reference_frame] else {
            return Err(TrackError::NoFace);
        };
        let reference = reference_fit.camera.rotation;
        let channels = self.channels();
        let measured: Vec<Option<Vec<f64>>> = (0..n)
            .map(|k| match (status[k], ok[k]) {
                (FrameStatus::Tracked, Some(f)) => Some(Self::measure(f, &reference)),
                _ => None,
            })
            .collect();
        let column = |c: usize, m: &[Option<Vec<f64>>]| -> Vec<Option<f64>> {
            m.iter().map(|v| v.as_ref().map(|v| v[c])).collect()
        };
        let floors = noise_floors(channels, median_iod(frames), &reference_fit.camera);
        let sigmas: Vec<f64> = (0..channels)
            .map(|c| smooth::noise_level(&column(c, &measured)).max(floors[c]))
            .collect();
        let run = |m: &[Option<Vec<f64>>]| -> Vec<Vec<f64>> {
            (0..channels)
                .map(|c| {
                    smooth::smooth(
                        self.options.smoother,
                        &times,
                        &column(c, m),
                        sigmas[c],
                        self.options.smoothing,
                    )
                })
                .collect()
        };
        let mut curves = run(&measured);
        // Frames far off the curve (in noise units of the camera channels) are
        // outliers: drop them and smooth again.
        if self.options.smoother != Smoother::Off {
            let mut second = measured.clone();
            let mut any = false;
            for k in 0..n {
                let Some(v) = &measured[k] else { continue };
                let d2 = (0..CAMERA_CHANNELS)
                    .filter(|&c| sigmas[c] > 0.0)
                    .map(|c| ((v[c] - curves[c][k]) / sigmas[c]).powi(2))
                    .sum::<f64>()
                    / CAMERA_CHANNELS as f64;
                if d2.sqrt() > self.options.outlier_gate {
                    second[k] = None;
                    status[k] = FrameStatus::Outlier;
                    any = true;
                }
            }
            if any {
                curves = run(&second);
            }
        }
        // Each frame borrows the correspondences of the nearest accepted frame.
        let tracked: Vec<usize> = (0..n)
            .filter(|&k| status[k] == FrameStatus::Tracked)
            .collect();
        let nearest = |k: usize| -> &FrameFit {
            let i = tracked.partition_point(|&t| t < k);
            let cand = [i.checked_sub(1), (i < tracked.len()).then_some(i)];
            let j = cand
                .into_iter()
                .flatten()
                .map(|i| tracked[i])
                .min_by_key(|&t| t.abs_diff(k))
                .unwrap_or(reference_frame);
            ok[j].unwrap_or(reference_fit)
        };
        (0..n)
            .map(|k| {
                let values: Vec<f64> = curves.iter().map(|c| c[k]).collect();
                self.assemble(
                    identity,
                    &reference,
                    k,
                    &frames[k],
                    status[k],
                    nearest(k),
                    ok[k],
                    &values,
                )
            })
            .collect()
    }

    /// Frame `k` of a take from its smoothed channel values (`values`: the
    /// camera's [`CAMERA_CHANNELS`], then `β_1…`), posed like `like` (the
    /// nearest accepted frame's fit, whose jaw correspondences it borrows).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn assemble(
        &self,
        identity: &FixedIdentity,
        reference: &Rotation3<f64>,
        k: usize,
        frame: &Frame,
        status: FrameStatus,
        like: &FrameFit,
        raw: Option<&FrameFit>,
        values: &[f64],
    ) -> Result<TrackedFrame, TrackError> {
        let ne = self.model.expression_count();
        let cam: [f64; CAMERA_CHANNELS] = std::array::from_fn(|c| values[c]);
        let camera = unpack(&cam, &like.camera, reference);
        let mut beta = vec![0.0; ne];
        for e in 1..ne {
            beta[e] = values[CAMERA_CHANNELS + e - 1].max(0.0);
        }
        beta[0] = 1.0 - beta[1..].iter().sum::<f64>();
        let points = frame.landmarks.as_ref().map(dlm::Landmarks::to_arrays);
        let f = self
            .model
            .frame_at(identity, like, camera, &beta, points.as_ref())?;
        let head = identity.landmarks(&f.expression_weights)?;
        let camera = model_camera(&f.camera);
        Ok(TrackedFrame {
            index: k,
            time: frame.time,
            status,
            pose: Pose::of(&camera.rotation),
            camera,
            expression_weights: f.expression_weights,
            head_landmarks: head,
            fitted_landmarks: f.fitted_landmarks,
            nme: points.is_some().then_some(f.nme),
            raw_pose: raw.map(|r| Pose::of(&r.camera.rotation)),
            raw_nme: raw.map(|r| r.nme),
        })
    }

    /// The number of smoothed channels: the camera's, then `β_1…`.
    pub(crate) fn channels(&self) -> usize {
        CAMERA_CHANNELS + self.model.expression_count() - 1
    }

    /// The smoothed channels of a frame fit, against the reference rotation.
    pub(crate) fn measure(fit: &FrameFit, reference: &Rotation3<f64>) -> Vec<f64> {
        let mut v = pack(&fit.camera, reference).to_vec();
        v.extend_from_slice(&fit.expression_weights[1..]);
        v
    }
}

/// The per-frame fitting state of a take: each frame is warm-started from
/// the last accepted one (a single-image fit after a gap longer than
/// [`TrackOptions::max_gap_s`], at the start, or when the warm start lost the
/// face), and judged against the typical residual of the last accepted ones.
#[derive(Debug, Clone, Default)]
pub(crate) struct Stepper {
    prev: Option<(f64, FrameFit)>,
    recent: Vec<f64>,
    bad_before: bool,
}

impl Stepper {
    /// Fits one frame (`Err` without landmarks or when no fit succeeds).
    pub(crate) fn step(
        &mut self,
        tracker: &Tracker,
        identity: &FixedIdentity,
        frame: &Frame,
    ) -> Result<FrameFit, ()> {
        let cold = |lm: &dlm::Landmarks, points: &[[f64; 2]; LANDMARK_COUNT]| {
            let fit = tracker.fitter.fit(lm).ok()?;
            tracker
                .model
                .fit_frame(
                    identity,
                    points,
                    &Tracker::start_of(&fit),
                    &tracker.fit_options,
                )
                .ok()
        };
        let Some(lm) = frame.landmarks.as_ref() else {
            return Err(());
        };
        let points = lm.to_arrays();
        let warm = self
            .prev
            .as_ref()
            .filter(|(t, _)| frame.time - t <= tracker.options.max_gap_s)
            .and_then(|(_, p)| {
                tracker
                    .model
                    .fit_frame(identity, &points, &p.start(), &tracker.frame_options)
                    .ok()
            });
        let limit = residual_limit(&tracker.options, self.typical());
        // A lone bad frame is a bad detection (an outlier, bridged later);
        // the second in a row means the warm start lost the face: start
        // again from a single-image fit.
        let fit = match warm {
            Some(w) if w.nme <= limit => Some(w),
            Some(w) if !self.bad_before => Some(w),
            Some(w) => match cold(lm, &points) {
                Some(c) if c.nme < w.nme => Some(c),
                _ => Some(w),
            },
            None => cold(lm, &points),
        };
        let fit = fit.ok_or(())?;
        self.bad_before = fit.nme > limit;
        if !self.bad_before || self.recent.is_empty() {
            self.recent.push(fit.nme);
            if self.recent.len() > 30 {
                self.recent.remove(0);
            }
            self.prev = Some((frame.time, fit.clone()));
        }
        Ok(fit)
    }

    /// The typical residual (median NME) of the last accepted frames;
    /// infinite before the first.
    pub(crate) fn typical(&self) -> f64 {
        if self.recent.is_empty() {
            f64::INFINITY
        } else {
            median(self.recent.clone())
        }
    }
}
