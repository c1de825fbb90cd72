//! Synthetic video takes with ground truth: one hold-out identity, smooth
//! head motion and expression transitions, per-frame noise, dropped frames
//! and outlier frames.
//!
//! Take `k` of a set with seed `s` (a [`Generator`] with that seed):
//!
//! - **identity and camera**: those of hold-out scene `TAKE_OFFSET + 16k`
//!   ([`Generator::scene`]; even takes weak perspective, odd takes pinhole),
//!   so takes never share an identity with the test faces `k < 2²²`;
//! - **motion** ([`Motion`]): smooth sinusoids, e.g. yaw sweeps to ±50°
//!   ([`Motion::YawSweep`]), nods, rolls, or all three at once, plus a slow
//!   sideways drift of the head (±2 cm);
//! - **expression**: a sequence of hold-out expressions (those of scenes
//!   `TAKE_OFFSET + 16k + 1…`), neutral in between, each held
//!   [`TakeConfig::expression_hold_s`] and blended over
//!   [`TakeConfig::transition_s`] (smoothstep of the face-unit weights);
//! - **per frame**: [`Generator::realise_head`] with the frame's pose,
//!   expression and translation, noise [`crate::HoldoutConfig::noise_iod`] of the
//!   generator, from a stream of its own;
//! - **dropped frames**: each frame with probability
//!   [`TakeConfig::drop_rate`], plus one burst of [`TakeConfig::burst`]
//!   consecutive frames (the detector losing the face);
//! - **outliers**: [`TakeConfig::outliers`] frames whose landmarks are a bad
//!   detection: alternately scrambled (each point off by 15 % IOD) and
//!   displaced (the whole set moved by 0.6 IOD and turned by 20° in the image).

use crate::{Face, Generator, HoldoutError, Jaw, Pose};
use dlm::{LANDMARK_COUNT, Landmarks};
use kendall_core::Point;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use template::anny::sources::bbox_centre;
use template::rng::SplitMix64;

/// First scene index of the takes (above every test face the benchmarks use).
pub const TAKE_OFFSET: usize = 1 << 22;
/// Scene indices per take (identity and camera, then expressions).
pub const SCENES_PER_TAKE: usize = 16;
const TAKE_SALT: u64 = 0x7461_6b65_7461_6b65;

/// The head motion of a take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Motion {
    /// A constant pose (the scene's own, yaw within ±30°).
    Still,
    /// Yaw `50° sin(2πt/4 s)`, small pitch and roll.
    YawSweep,
    /// Pitch `20° sin(2πt/1.6 s)`, slow yaw ±15°.
    Nod,
    /// Roll `25° sin(2πt/3 s)`, slow yaw ±10°.
    Roll,
    /// Yaw ±50° (5 s), pitch ±15° (2.3 s), roll ±15° (3.7 s) together.
    Mixed,
    /// A fast head shake: yaw `35° sin(2πt/1 s)` (up to 220°/s).
    Shake,
}

impl Motion {
    /// Every motion but [`Motion::Still`], in the benchmark's order.
    pub const MOVING: [Self; 4] = [Self::YawSweep, Self::Nod, Self::Roll, Self::Mixed];

    /// Its name (`still`, `yaw-sweep`, `nod`, `roll`, `mixed`).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Still => "still",
            Self::YawSweep => "yaw-sweep",
            Self::Nod => "nod",
            Self::Roll => "roll",
            Self::Mixed => "mixed",
            Self::Shake => "shake",
        }
    }

    /// The pose at time `t` (seconds), `still` the pose of a still take.
    #[must_use]
    pub fn pose(self, t: f64, phase: f64, still: Pose) -> Pose {
        let s = |period: f64, amp: f64, ph: f64| {
            amp * (2.0 * std::f64::consts::PI * t / period + ph).sin()
        };
        match self {
            Self::Still => still,
            Self::YawSweep => Pose {
                yaw_deg: s(4.0, 50.0, phase),
                pitch_deg: s(7.0, 5.0, 1.0),
                roll_deg: s(9.0, 4.0, 2.0),
            },
            Self::Nod => Pose {
                yaw_deg: s(8.0, 15.0, phase),
                pitch_deg: s(1.6, 20.0, 0.5),
                roll_deg: s(9.0, 3.0, 2.0),
            },
            Self::Roll => Pose {
                yaw_deg: s(8.0, 10.0, phase),
                pitch_deg: s(7.0, 5.0, 1.0),
                roll_deg: s(3.0, 25.0, 0.3),
            },
            Self::Mixed => Pose {
                yaw_deg: s(5.0, 50.0, phase),
                pitch_deg: s(2.3, 15.0, 1.0),
                roll_deg: s(3.7, 15.0, 2.0),
            },
            Self::Shake => Pose {
                yaw_deg: s(1.0, 35.0, phase),
                pitch_deg: s(7.0, 5.0, 1.0),
                roll_deg: s(9.0, 3.0, 2.0),
            },
        }
    }
}

impl std::str::FromStr for Motion {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        [
            Self::Still,
            Self::YawSweep,
            Self::Nod,
            Self::Roll,
            Self::Mixed,
            Self::Shake,
        ]
        .into_iter()
        .find(|m| m.name() == s.trim())
        .ok_or_else(|| format!("unknown motion {s:?}"))
    }
}

/// How a take is drawn (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TakeConfig {
    /// Frames per second.
    pub fps: f64,
    /// Length, seconds.
    pub seconds: f64,
    /// The head motion.
    pub motion: Motion,
    /// Probability that a frame is dropped.
    pub drop_rate: f64,
    /// Length of the one burst of dropped frames (0: none).
    pub burst: usize,
    /// Number of outlier frames.
    pub outliers: usize,
    /// How long an expression is held, seconds.
    pub expression_hold_s: f64,
    /// How long a transition between expressions takes, seconds.
    pub transition_s: f64,
}

impl Default for TakeConfig {
    fn default() -> Self {
        Self {
            fps: 30.0,
            seconds: 10.0,
            motion: Motion::Mixed,
            drop_rate: 0.03,
            burst: 6,
            outliers: 3,
            expression_hold_s: 1.2,
            transition_s: 0.4,
        }
    }
}

/// What was done to a frame's input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Corruption {
    /// The noisy landmarks as generated.
    None,
    /// Dropped: no landmarks.
    Dropped,
    /// Every point moved by 15 % IOD in a random direction.
    Scrambled,
    /// The whole set moved by 0.6 IOD and turned by 20° about its centroid.
    Displaced,
}

/// One frame of a take.
#[derive(Debug, Clone)]
pub struct TakeFrame {
    /// Seconds.
    pub time: f64,
    /// The ground truth (and the uncorrupted noisy landmarks).
    pub face: Face,
    /// What the tracker is given, `None` for a dropped frame.
    pub input: Option<Landmarks>,
    /// What was done to the input.
    pub corruption: Corruption,
}

/// A take with its ground truth.
#[derive(Debug, Clone)]
pub struct Take {
    /// Take index in its set.
    pub index: usize,
    /// The motion.
    pub motion: Motion,
    /// The frames.
    pub frames: Vec<TakeFrame>,
    /// The identity's 68 landmarks on the neutral face, head frame, metres.
    pub neutral_landmarks: [[f64; 3]; LANDMARK_COUNT],
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The face-unit weights of a blend `(1 − s)·a + s·b`.
fn blend(a: &[(usize, f64)], b: &[(usize, f64)], s: f64) -> Vec<(usize, f64)> {
    let mut out: Vec<(usize, f64)> = a.iter().map(|&(k, w)| (k, (1.0 - s) * w)).collect();
    for &(k, w) in b {
        match out.iter_mut().find(|u| u.0 == k) {
            Some(u) => u.1 += s * w,
            None => out.push((k, s * w)),
        }
    }
    out.retain(|u| u.1 != 0.0);
    out.sort_by_key(|u| u.0);
    out
}

impl Generator {
    /// Take `k` (see the module docs), `jaw` the jaw variant the inputs carry.
    ///
    /// # Errors
    /// [`HoldoutError::InvalidConfig`] for a non-positive frame rate or
    /// length or a rate outside [0, 1]; [`HoldoutError::Landmarks`] as
    /// [`Generator::face`].
    ///
    /// # Panics
    /// When `k` is so large that its scenes leave the test-face range.
    pub fn take(&self, k: usize, config: &TakeConfig, jaw: Jaw) -> Result<Take, HoldoutError> {
        let bad = |m: &str| Err(HoldoutError::InvalidConfig(m.to_owned()));
        if !(config.fps > 0.0 && config.seconds > 0.0 && config.seconds * config.fps < 1e6) {
            return bad("a take needs a positive frame rate and length");
        }
        if !(0.0..=1.0).contains(&config.drop_rate) {
            return bad("drop_rate must be in [0, 1]");
        }
        if !(config.expression_hold_s > 0.0 && config.transition_s > 0.0) {
            return bad("expression_hold_s and transition_s must be positive");
        }
        let base = TAKE_OFFSET + SCENES_PER_TAKE * k;
        assert!(
            base + SCENES_PER_TAKE < crate::generator::CALIBRATION_OFFSET,
            "take {k} out of range"
        );
        let scene = self.scene(base);
        let recipe = &scene.recipe;
        let identity = self
            .sources()
            .identity(&recipe.macro_model(), &recipe.local);
        let c = bbox_centre(&identity);
        let lv = self.sources().landmark_vertices();
        let neutral_landmarks = lv.map(|v| {
            let p = identity[v as usize];
            [p[0] - c[0], p[1] - c[1], p[2] - c[2]]
        });
        // The expression schedule: neutral, e₁, neutral, e₂, … (per segment).
        let expressions: Vec<Vec<(usize, f64)>> = (1..SCENES_PER_TAKE)
            .map(|j| self.scene(base + j).recipe.expression)
            .collect();
        let segment = |i: usize| -> &[(usize, f64)] {
            if i % 2 == 0 {
                &[]
            } else {
                &expressions[(i / 2) % expressions.len()]
            }
        };
        let period = config.expression_hold_s + config.transition_s;
        let mut rng = SplitMix64::new(
            TAKE_SALT ^ self.config().seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ k as u64,
        );
        rng.next_u64();
        let phase = rng.range(0.0, std::f64::consts::TAU);
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let n = (config.seconds * config.fps).round() as usize;
        let mut corruption = vec![Corruption::None; n];
        for c in &mut corruption {
            if rng.uniform() < config.drop_rate {
                *c = Corruption::Dropped;
            }
        }
        if config.burst > 0 && n > config.burst + 2 {
            let at = 1 + rng.index(n - config.burst - 1);
            for c in &mut corruption[at..at + config.burst] {
                *c = Corruption::Dropped;
            }
        }
        for j in 0..config.outliers.min(n) {
            let at = rng.index(n);
            corruption[at] = if j % 2 == 0 {
                Corruption::Scrambled
            } else {
                Corruption::Displaced
            };
        }
        let still = Pose {
            yaw_deg: scene.pose.yaw_deg * 0.5,
            pitch_deg: scene.pose.pitch_deg * 0.5,
            roll_deg: scene.pose.roll_deg * 0.5,
        };
        let motion = config.motion;
        let frames = (0..n)
            .into_par_iter()
            .map(|f| {
                #[allow(clippy::cast_precision_loss)]
                let t = f as f64 / config.fps;
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let i = (t / period).floor() as usize;
                let s = smoothstep(
                    (t - i as f64 * period - config.expression_hold_s) / config.transition_s,
                );
                let units = blend(segment(i), segment(i + 1), s);
                let delta = self.sources().expression(&units);
                let head: Vec<[f64; 3]> = identity
                    .iter()
                    .zip(&delta)
                    .map(|(p, d)| [p[0] + d[0] - c[0], p[1] + d[1] - c[1], p[2] + d[2] - c[2]])
                    .collect();
                let mut sc = scene.clone();
                sc.recipe.expression = units;
                sc.pose = motion.pose(t, phase, still);
                if motion != Motion::Still {
                    let drift = 0.02 * (std::f64::consts::TAU * t / 7.0).sin();
                    sc.camera.head_centre[0] += drift;
                }
                let mut frng = SplitMix64::new(
                    TAKE_SALT.rotate_left(17)
                        ^ self.config().seed.wrapping_mul(0x9e37_79b9_7f4a_7c15)
                        ^ ((k as u64) << 32)
                        ^ f as u64,
                );
                frng.next_u64();
                let face = self.realise_head(base, sc, &head, &mut frng)?;
                let input = corrupt(face.landmarks(jaw), corruption[f], &mut frng);
                Ok(TakeFrame {
                    time: t,
                    face,
                    input,
                    corruption: corruption[f],
                })
            })
            .collect::<Result<Vec<_>, HoldoutError>>()?;
        Ok(Take {
            index: k,
            motion,
            frames,
            neutral_landmarks,
        })
    }
}

/// The input of a frame after its corruption.
fn corrupt(lm: &Landmarks, c: Corruption, rng: &mut SplitMix64) -> Option<Landmarks> {
    let p = lm.to_arrays();
    let iod = lm.inter_ocular();
    let n = LANDMARK_COUNT as f64;
    let centroid = p
        .iter()
        .fold([0.0, 0.0], |a, q| [a[0] + q[0] / n, a[1] + q[1] / n]);
    let moved: [[f64; 2]; LANDMARK_COUNT] = match c {
        Corruption::None => return Some(lm.clone()),
        Corruption::Dropped => return None,
        Corruption::Scrambled => p.map(|q| {
            let a = rng.range(0.0, std::f64::consts::TAU);
            [q[0] + 0.15 * iod * a.cos(), q[1] + 0.15 * iod * a.sin()]
        }),
        Corruption::Displaced => {
            let (s, co) = 20f64.to_radians().sin_cos();
            p.map(|q| {
                let (x, y) = (q[0] - centroid[0], q[1] - centroid[1]);
                [
                    centroid[0] + co * x - s * y + 0.6 * iod,
                    centroid[1] + s * x + co * y,
                ]
            })
        }
    };
    let pts = moved.map(|q| Point::<2>::new(q[0], q[1]));
    Landmarks::try_new(pts, lm.image_size()).ok()
}
