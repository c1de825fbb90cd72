//! Tracking frame by frame, causally: [`Stream`], for live input.
//!
//! [`Tracker::track`](crate::Tracker::track) sees the whole take: its
//! identity frames are spread over the take and its smoother looks at the
//! frames after each frame as well as before. A stream cannot: it returns
//! each frame as soon as it can, from the frames up to it.
//!
//! 1. **Warm-up.** The first frames are held until
//!    [`TrackOptions::identity_candidates`](crate::TrackOptions) of them have
//!    landmarks; the identity is then fitted on those as the whole-take
//!    tracker fits it on its candidates, and held fixed. [`Stream::push`]
//!    returns nothing during the warm-up and all held frames at its end; from
//!    then on, one frame per push.
//! 2. **Frames** are fitted as in a whole take (warm started from the last
//!    accepted frame; the same outlier tests, with the take's median residual
//!    replaced by the median of the last accepted frames, and the smoothed
//!    curve by the filter's prediction).
//! 3. **Smoothing** is causal: the forward half of the Kalman smoother
//!    ([`KalmanFilter`], without the backward pass, so it lags a little where
//!    the whole-take smoother does not), the One Euro filter, or none; the
//!    noise level of each channel is measured on the warm-up frames and again
//!    every [`NOISE_EVERY`] frames on the last [`NOISE_WINDOW`].

use crate::smooth::{self, KalmanFilter, OneEuroFilter, Smoother};
use crate::tracker::{Stepper, check_time, median_iod, noise_floors, residual_limit};
use crate::{Frame, FrameStatus, Take, TrackError, TrackedFrame, Tracker};
use bilinear::{FixedIdentity, FrameFit};
use model::Timings;
use nalgebra::Rotation3;
use std::collections::VecDeque;
use std::time::Instant;

/// A stream re-measures the noise of its channels every this many frames.
pub const NOISE_EVERY: usize = 30;
/// … on the last this many frames.
pub const NOISE_WINDOW: usize = 150;

/// A take tracked frame by frame (module docs); made by [`Tracker::stream`].
///
/// ```no_run
/// # fn demo(fitter: fit::Fitter, frames: Vec<track::Frame>) -> Result<(), track::TrackError> {
/// let tracker = track::Tracker::new(fitter, &track::TrackOptions::default())?;
/// let mut stream = tracker.stream();
/// for frame in frames {
///     for f in stream.push(frame)? {
///         println!("{:.3} s {:?} yaw {:.1}°", f.time, f.status, f.pose.yaw_deg);
///     }
/// }
/// for f in stream.finish()? {
///     println!("{:.3} s (held by the warm-up)", f.time);
/// }
/// # Ok(()) }
/// ```
#[derive(Debug, Clone)]
pub struct Stream {
    tracker: Tracker,
    /// Frames held until the identity is fitted.
    held: Vec<Frame>,
    live: Option<Live>,
    /// Frames pushed so far.
    pushed: usize,
    last_time: Option<f64>,
    /// [`Stream::finish`] was called: no more frames are taken.
    finished: bool,
}

/// The state after the warm-up.
#[derive(Debug, Clone)]
struct Live {
    identity: FixedIdentity,
    identity_weights: Vec<f64>,
    /// The held frames the identity was fitted on, and the best of them.
    identity_frames: Vec<usize>,
    best_frame: usize,
    reference: Rotation3<f64>,
    stepper: Stepper,
    channels: Vec<Channel>,
    /// The channels' values before their first measurement (the reference
    /// frame's).
    initial: Vec<f64>,
    /// The last accepted frame's fit (the pose correspondences of bridged frames).
    like: FrameFit,
    /// The median frame interval of the warm-up, seconds.
    dt0: f64,
    /// Frames in a row the gate rejected.
    rejected: usize,
    /// The smallest noise level of each channel ([`noise_floors`]).
    floors: Vec<f64>,
}

/// One smoothed channel.
#[derive(Debug, Clone)]
struct Channel {
    filter: Filter,
    sigma: f64,
    /// How many second differences `sigma` was measured on.
    samples: usize,
    /// The time of the last measurement taken.
    updated: Option<f64>,
    /// The last [`NOISE_WINDOW`] frames' measurements (`None`: not accepted).
    recent: VecDeque<Option<f64>>,
}

/// The filter's prediction gates a frame only when the noise was measured
/// on at least this many second differences (the warm-up's few frames give
/// a rough σ̂; gating on it would reject good frames).
const GATE_SAMPLES: usize = 20;
/// A third frame in a row off the prediction is taken (the head moved
/// faster than the filter expected): the filters restart on it.
const GATE_RUN: usize = 2;

/// Whether the filters restart on the frame that ends a run of rejections.
const RESTART_AFTER_RUN: bool = false;

/// The noise level of a curve ([`smooth::noise_level`], at least `floor`)
/// and the number of second differences it was measured on.
fn noise(values: &[Option<f64>], floor: f64) -> (f64, usize) {
    let samples = values
        .windows(3)
        .filter(|w| w.iter().all(Option::is_some))
        .count();
    (smooth::noise_level(values).max(floor), samples)
}

#[derive(Debug, Clone)]
enum Filter {
    Kalman(Option<KalmanFilter>),
    OneEuro(OneEuroFilter),
    /// No smoothing (or no noise measured yet): the last measurement.
    Hold(Option<f64>),
}

impl Channel {
    fn new(smoother: Smoother, (sigma, samples): (f64, usize), strength: f64) -> Self {
        let filter = match smoother {
            _ if !(sigma > 0.0) => Filter::Hold(None),
            Smoother::Kalman => Filter::Kalman(None),
            Smoother::OneEuro => Filter::OneEuro(OneEuroFilter::new(sigma, strength)),
            Smoother::Off => Filter::Hold(None),
        };
        Self {
            filter,
            sigma,
            samples,
            updated: None,
            recent: VecDeque::with_capacity(NOISE_WINDOW),
        }
    }

    /// The prediction at time `t` (Kalman: advances the state, unless the
    /// last measurement is more than `max_gap` seconds old: a long gap holds
    /// the last value rather than extrapolating the velocity).
    fn predict(&mut self, t: f64, max_gap: f64) -> Option<f64> {
        let fresh = self.updated.is_some_and(|u| t - u <= max_gap);
        match &mut self.filter {
            Filter::Kalman(Some(k)) => {
                if fresh {
                    k.predict(t);
                }
                Some(k.value())
            }
            Filter::Kalman(None) => None,
            Filter::OneEuro(f) => f.value(),
            Filter::Hold(v) => *v,
        }
    }

    /// Takes measurement `z` at time `t`; `restart`: forget the state first
    /// (also after a gap longer than `max_gap`).
    fn update(&mut self, t: f64, z: f64, strength: f64, dt0: f64, max_gap: f64, restart: bool) {
        let stale = restart || self.updated.is_none_or(|u| t - u > max_gap);
        self.updated = Some(t);
        match &mut self.filter {
            Filter::Kalman(k) if stale || k.is_none() => {
                *k = Some(KalmanFilter::new(t, z, self.sigma, strength, dt0));
            }
            Filter::Kalman(Some(k)) => k.update(z),
            Filter::Kalman(None) => {}
            Filter::OneEuro(f) => {
                f.update(t, z);
            }
            Filter::Hold(v) => *v = Some(z),
        }
    }

    fn value(&self) -> Option<f64> {
        match &self.filter {
            Filter::Kalman(k) => k.map(|k| k.value()),
            Filter::OneEuro(f) => f.value(),
            Filter::Hold(v) => *v,
        }
    }

    fn remember(&mut self, z: Option<f64>) {
        if self.recent.len() == NOISE_WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back(z);
    }
}

impl Tracker {
    /// A stream over this tracker's fitter and options, tracking frame by
    /// frame (see [`Stream`]).
    #[must_use]
    pub fn stream(&self) -> Stream {
        Stream {
            tracker: self.clone(),
            held: Vec::new(),
            live: None,
            pushed: 0,
            last_time: None,
            finished: false,
        }
    }
}

impl Tracker {
    /// Tracks a whole take frame by frame through a [`Stream`] (what a live
    /// caller would get, causally), collected as a [`Take`] to compare with
    /// [`Tracker::track`]'s.
    ///
    /// # Errors
    /// As [`Tracker::track`].
    pub fn track_stream(&self, frames: &[Frame]) -> Result<Take, TrackError> {
        let t0 = Instant::now();
        let mut stream = self.stream();
        let mut out = Vec::with_capacity(frames.len());
        for frame in frames {
            out.extend(stream.push(frame.clone())?);
        }
        out.extend(stream.finish()?);
        let Some(live) = stream.live else {
            return Err(TrackError::NoFace);
        };
        let db = self.fitter().template();
        Ok(Take {
            template: db.name().to_owned(),
            identity_weights: live.identity_weights,
            identity_coefficients: live.identity.identity_coefficients().to_vec(),
            identity_names: db.identity_names().to_vec(),
            expression_names: db.expression_names().to_vec(),
            identity_frames: live.identity_frames,
            best_frame: live.best_frame,
            frames: out,
            timings_ms: Timings {
                total: t0.elapsed().as_secs_f64() * 1e3,
                stages: Default::default(),
            },
        })
    }
}

impl Stream {
    /// Adds the next frame; returns the frames that are ready: none during
    /// the warm-up, all held frames at its end, then this frame.
    ///
    /// # Errors
    /// [`TrackError::Finished`] after [`Stream::finish`];
    /// [`TrackError::InvalidOptions`] for a time that is not finite and after
    /// the previous frame's (the frame is not taken); at the end of the
    /// warm-up, the errors of [`Tracker::track`] when no held frame can be
    /// fitted (the stream then keeps waiting for frames it can fit).
    pub fn push(&mut self, frame: Frame) -> Result<Vec<TrackedFrame>, TrackError> {
        if self.finished {
            return Err(TrackError::Finished);
        }
        check_time(self.pushed, frame.time, self.last_time)?;
        self.last_time = Some(frame.time);
        self.pushed += 1;
        if self.live.is_some() {
            return Ok(vec![self.next(self.pushed - 1, &frame)?]);
        }
        self.held.push(frame);
        let faces = self.held.iter().filter(|f| f.landmarks.is_some()).count();
        if faces < self.tracker.options().identity_candidates.max(1) {
            return Ok(Vec::new());
        }
        self.start()
    }

    /// Ends the stream: the frames still held by the warm-up (a take shorter
    /// than it), tracked from what there is. Afterwards [`Stream::push`]
    /// refuses frames and `finish` returns nothing.
    ///
    /// # Errors
    /// [`TrackError::NoFace`] when a held frame exists but none has
    /// landmarks; otherwise as [`Stream::push`].
    pub fn finish(&mut self) -> Result<Vec<TrackedFrame>, TrackError> {
        let finished = std::mem::replace(&mut self.finished, true);
        if finished || self.live.is_some() || self.held.is_empty() {
            return Ok(Vec::new());
        }
        self.start()
    }

    /// Identity weights α of the take, once the warm-up is over.
    #[must_use]
    pub fn identity_weights(&self) -> Option<&[f64]> {
        self.live.as_ref().map(|l| &l.identity_weights[..])
    }

    /// The tracker.
    #[must_use]
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The end of the warm-up: identity, per-frame fits, noise, filters, then
    /// the held frames in order.
    fn start(&mut self) -> Result<Vec<TrackedFrame>, TrackError> {
        let tracker = &self.tracker;
        let (identity, identity_frames, best) = tracker.identity(&self.held)?;
        let mut stepper = Stepper::default();
        let fits: Vec<Result<FrameFit, ()>> = self
            .held
            .iter()
            .map(|f| stepper.step(tracker, &identity, f))
            .collect();
        // The held frames are judged together, as a whole take is: against
        // their median residual.
        let mut nmes: Vec<f64> = fits.iter().flatten().map(|f| f.nme).collect();
        nmes.sort_by(f64::total_cmp);
        let typical = nmes.get(nmes.len() / 2).copied().unwrap_or(f64::INFINITY);
        let raw: Vec<(Result<FrameFit, ()>, f64)> =
            fits.into_iter().map(|f| (f, typical)).collect();
        let Some(reference_fit) = raw[best]
            .0
            .as_ref()
            .ok()
            .or_else(|| raw.iter().find_map(|(r, _)| r.as_ref().ok()))
            .cloned()
        else {
            return Err(TrackError::NoFace);
        };
        let reference = reference_fit.camera.rotation;
        let measured: Vec<Option<Vec<f64>>> = raw
            .iter()
            .map(|(r, _)| r.as_ref().ok().map(|f| Tracker::measure(f, &reference)))
            .collect();
        let times: Vec<f64> = self.held.iter().map(|f| f.time).collect();
        let options = tracker.options();
        let floors = noise_floors(
            tracker.channels(),
            median_iod(&self.held),
            &reference_fit.camera,
        );
        let channels = (0..tracker.channels())
            .map(|c| {
                let column: Vec<Option<f64>> =
                    measured.iter().map(|m| m.as_ref().map(|v| v[c])).collect();
                Channel::new(
                    options.smoother,
                    noise(&column, floors[c]),
                    options.smoothing,
                )
            })
            .collect();
        let identity_weights = identity.identity_weights().to_vec();
        self.live = Some(Live {
            identity,
            identity_weights,
            identity_frames,
            best_frame: best,
            initial: Tracker::measure(&reference_fit, &reference),
            reference,
            stepper: Stepper::default(),
            channels,
            like: reference_fit,
            dt0: smooth::median_interval(&times),
            rejected: 0,
            floors,
        });
        let held = std::mem::take(&mut self.held);
        let out = held
            .iter()
            .zip(raw)
            .enumerate()
            .map(|(k, (frame, (fit, typical)))| self.filter(k, frame, fit, typical))
            .collect::<Result<Vec<_>, _>>();
        if let Some(live) = &mut self.live {
            live.stepper = stepper;
        }
        out
    }

    /// Fits and filters frame `k` after the warm-up.
    fn next(&mut self, k: usize, frame: &Frame) -> Result<TrackedFrame, TrackError> {
        let Some(live) = &mut self.live else {
            return Err(TrackError::Internal("stream: no identity yet".to_owned()));
        };
        let typical = live.stepper.typical();
        let fit = live.stepper.step(&self.tracker, &live.identity, frame);
        self.filter(k, frame, fit, typical)
    }

    /// Filters the fit of frame `k` (`typical`: the median residual before it).
    fn filter(
        &mut self,
        k: usize,
        frame: &Frame,
        fit: Result<FrameFit, ()>,
        typical: f64,
    ) -> Result<TrackedFrame, TrackError> {
        let tracker = &self.tracker;
        let options = tracker.options();
        let Some(live) = &mut self.live else {
            return Err(TrackError::Internal("stream: no identity yet".to_owned()));
        };
        let max_gap = options.max_gap_s;
        let predicted: Vec<Option<f64>> = live
            .channels
            .iter_mut()
            .map(|c| c.predict(frame.time, max_gap))
            .collect();
        let fit = fit.ok();
        let mut status = match (&frame.landmarks, &fit) {
            (None, _) => FrameStatus::Missing,
            (Some(_), None) => FrameStatus::Failed,
            (Some(_), Some(f)) if f.nme > residual_limit(options, typical) => FrameStatus::Outlier,
            _ => FrameStatus::Tracked,
        };
        let measured = fit.as_ref().map(|f| Tracker::measure(f, &live.reference));
        let mut restart = false;
        if let (FrameStatus::Tracked, Some(v)) = (status, &measured) {
            let camera = crate::tracker::CAMERA_CHANNELS;
            let gated: Vec<f64> = (0..camera)
                .filter_map(|c| {
                    let channel = &live.channels[c];
                    let p = predicted[c]?;
                    (channel.sigma > 0.0 && channel.samples >= GATE_SAMPLES)
                        .then(|| ((v[c] - p) / channel.sigma).powi(2))
                })
                .collect();
            // Only a Kalman filter predicts; the One Euro filter's value lags.
            let off = options.smoother == Smoother::Kalman
                && gated.len() == camera
                && (gated.iter().sum::<f64>() / camera as f64).sqrt() > options.outlier_gate;
            if off && live.rejected < GATE_RUN {
                status = FrameStatus::Outlier;
                live.rejected += 1;
            } else {
                restart = off && RESTART_AFTER_RUN;
                live.rejected = 0;
            }
        }
        let accepted = (status == FrameStatus::Tracked).then_some(()).and(measured);
        for (c, channel) in live.channels.iter_mut().enumerate() {
            let z = accepted.as_ref().map(|v| v[c]);
            if let Some(z) = z {
                channel.update(frame.time, z, options.smoothing, live.dt0, max_gap, restart);
            }
            channel.remember(z);
        }
        if let (Some(f), FrameStatus::Tracked) = (&fit, status) {
            live.like = f.clone();
        }
        if (k + 1) % NOISE_EVERY == 0 {
            for (channel, floor) in live.channels.iter_mut().zip(&live.floors) {
                let recent: Vec<Option<f64>> = channel.recent.iter().copied().collect();
                let measured = noise(&recent, *floor);
                if measured.0 > 0.0 && !(channel.sigma > 0.0) {
                    *channel = Channel {
                        recent: std::mem::take(&mut channel.recent),
                        ..Channel::new(options.smoother, measured, options.smoothing)
                    };
                } else if measured.0 > 0.0 {
                    channel.retune(measured, options.smoothing, live.dt0);
                }
            }
        }
        let values: Vec<f64> = live
            .channels
            .iter()
            .zip(&live.initial)
            .map(|(c, i)| c.value().unwrap_or(*i))
            .collect();
        tracker.assemble(
            &live.identity,
            &live.reference,
            k,
            frame,
            status,
            &live.like,
            fit.as_ref(),
            &values,
        )
    }
}

impl Channel {
    /// A new noise level for the filter, its state kept.
    fn retune(&mut self, (sigma, samples): (f64, usize), strength: f64, dt0: f64) {
        self.sigma = sigma;
        self.samples = samples;
        match &mut self.filter {
            Filter::Kalman(Some(k)) => k.set_noise(sigma, strength, dt0),
            Filter::OneEuro(f) => f.set_noise(sigma),
            Filter::Kalman(None) | Filter::Hold(_) => {}
        }
    }
}
