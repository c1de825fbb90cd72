//! The paper's Fig. 7: robustness of a fitting method to displaced landmarks.
//!
//! On hold-out faces ([`crate::Generator`], fixed jaw: new identities and
//! expressions outside the template, yaw ±60°, half in perspective, 1.5 % IOD
//! noise) `n` landmarks (0, 8, 16 by default) spread over the five facial
//! regions ([`REGIONS`]: jaw, brows, nose, eyes, mouth) are displaced in the
//! image by `d` millimetres of the face (0…5 mm), each in its own random
//! direction. The millimetres are the template's metric units (metres)
//! seen through the face's true camera: `d · s_j` pixels with `s_j` the
//! camera's pixels per metre at landmark `j` (weak perspective: its scale
//! `f/depth`; perspective: `f/(−z_j)`), so 5 mm is 5 mm on the face at any
//! distance.
//!
//! # The draws
//! Face `k`'s displacements come from one [`SplitMix64`] stream of the
//! distortion seed and `k` ([`offsets`]): the regions are visited in rounds,
//! each round in a fresh random order, and each visit picks a landmark not yet
//! picked in that region (uniformly) and a direction `θ` uniform in `[0, 2π)`.
//! The first 8 of face `k`'s 16 picks are its 8: the settings are nested (the
//! same landmarks and directions at every size and count), so the curves over
//! `n` and `d` differ by the displacement alone, not by new draws.
//!
//! # What is measured
//! Per method and setting `(n, d)`, over the faces: the pose error, the 3D
//! landmark error (similarity-aligned, over the 3D outer inter-ocular distance)
//! and the 2D NME against the *noise-free, undisplaced* landmarks
//! ([`crate::metrics`]; the pose error after the method's frame offset,
//! calibrated on frontal faces without displacement); and the method's energy
//! per iteration ([`fit::Fitter::fit_traced`]), normalised to its first value
//! and averaged over the faces (shorter traces held at their last value).

use crate::metrics::{self, FrameOffset};
use crate::run::estimate_input;
use crate::{Face, HoldoutError, Jaw, Projection};
use dlm::{LANDMARK_COUNT, Landmarks};
use kendall_core::Point;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use template::rng::SplitMix64;

/// The facial regions displaced landmarks are spread over (iBUG 68 indices).
pub const REGIONS: [(&str, Range<usize>); 5] = [
    ("jaw", 0..17),
    ("brows", 17..27),
    ("nose", 27..36),
    ("eyes", 36..48),
    ("mouth", 48..68),
];

/// Salt of the displacement streams.
const SALT: u64 = 0x6669_6737_6469_7374;

/// What a distortion benchmark runs (the faces come from a
/// [`crate::HoldoutConfig`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DistortionConfig {
    /// Test faces (hold-out faces `0…faces`).
    pub faces: usize,
    /// Frontal calibration faces (each method's frame offset).
    pub calibration: usize,
    /// Numbers of displaced landmarks (besides 0, always measured).
    pub counts: Vec<usize>,
    /// Displacement sizes, millimetres (besides 0, always measured).
    pub sizes_mm: Vec<f64>,
    /// The size of the sweep over the counts and of the energy curves, mm.
    pub size_mm: f64,
    /// Seed of the displacements.
    pub seed: u64,
}

impl Default for DistortionConfig {
    fn default() -> Self {
        Self {
            faces: 60,
            calibration: 20,
            counts: vec![8, 16],
            sizes_mm: vec![1.0, 2.0, 3.0, 4.0, 5.0],
            size_mm: 5.0,
            seed: 2019,
        }
    }
}

impl DistortionConfig {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`HoldoutError::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), HoldoutError> {
        let bad = |m: String| Err(HoldoutError::InvalidConfig(m));
        if self.faces == 0 || self.calibration == 0 {
            return bad("faces and calibration must be ≥ 1".into());
        }
        if self.counts.is_empty() || self.sizes_mm.is_empty() {
            return bad("counts and sizes_mm must not be empty".into());
        }
        if let Some(n) = self.counts.iter().find(|&&n| n == 0 || n > LANDMARK_COUNT) {
            return bad(format!("count {n} must be in 1…{LANDMARK_COUNT}"));
        }
        for &d in self.sizes_mm.iter().chain([&self.size_mm]) {
            if !(d > 0.0 && d <= 50.0) {
                return bad(format!("size {d} mm must be in (0, 50]"));
            }
        }
        Ok(())
    }

    /// The largest count.
    fn max_count(&self) -> usize {
        self.counts.iter().copied().max().unwrap_or(0)
    }

    /// Every setting measured: no displacement, each count at
    /// [`Self::size_mm`], and each count at each size; in that order,
    /// without repeats.
    #[must_use]
    pub fn settings(&self) -> Vec<Setting> {
        let mut out = vec![Setting::NONE];
        let mut push = |s: Setting| {
            if !out.contains(&s) {
                out.push(s);
            }
        };
        for &count in &self.counts {
            push(Setting {
                count,
                size_mm: self.size_mm,
            });
        }
        for &count in &self.counts {
            for &size_mm in &self.sizes_mm {
                push(Setting { count, size_mm });
            }
        }
        out
    }
}

/// One distortion setting: `count` landmarks displaced by `size_mm`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    /// Displaced landmarks.
    pub count: usize,
    /// Displacement, millimetres on the face.
    pub size_mm: f64,
}

impl Setting {
    /// No displacement.
    pub const NONE: Self = Self {
        count: 0,
        size_mm: 0.0,
    };

    /// True when nothing moves.
    #[must_use]
    pub fn is_none(&self) -> bool {
        self.count == 0 || self.size_mm == 0.0
    }
}

/// One displaced landmark: its index and the unit direction it moves in the
/// image (pixels: x right, y down).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Offset {
    /// iBUG 68 index.
    pub landmark: usize,
    /// Unit direction.
    pub direction: [f64; 2],
}

/// The first `n` displacement picks of face `face` under `seed` (see the
/// module docs): spread over [`REGIONS`] in rounds, no landmark twice.
///
/// # Panics
/// When `n > 68`.
#[must_use]
pub fn offsets(seed: u64, face: usize, n: usize) -> Vec<Offset> {
    assert!(n <= LANDMARK_COUNT, "{n} displaced landmarks of 68");
    let mut rng = SplitMix64::new(SALT ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ face as u64);
    rng.next_u64();
    let mut left: Vec<Vec<usize>> = REGIONS.iter().map(|(_, r)| r.clone().collect()).collect();
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let mut order: Vec<usize> = (0..REGIONS.len()).collect();
        for j in 0..order.len() {
            let pick = j + rng.index(order.len() - j);
            order.swap(j, pick);
        }
        for region in order {
            if out.len() == n {
                break;
            }
            let pool = &mut left[region];
            if pool.is_empty() {
                continue;
            }
            let landmark = pool.swap_remove(rng.index(pool.len()));
            let theta = std::f64::consts::TAU * rng.uniform();
            out.push(Offset {
                landmark,
                direction: [theta.cos(), theta.sin()],
            });
        }
    }
    out
}

/// Pixels per metre on the face at landmark `j`, from the face's true camera.
#[must_use]
pub fn pixels_per_metre(face: &Face, j: usize) -> f64 {
    match face.scene.camera.projection {
        Projection::WeakPerspective { scale } => scale,
        Projection::Perspective { focal } => focal / -face.landmarks_3d[j][2],
    }
}

/// Face `face`'s fit input (fixed jaw, with its noise) with the first
/// `setting.count` of `offsets` displaced by `setting.size_mm`.
///
/// # Errors
/// [`HoldoutError::InvalidConfig`] when there are fewer offsets than the
/// count; [`HoldoutError::Landmarks`] when a displaced point leaves the image.
pub fn displaced(
    face: &Face,
    offsets: &[Offset],
    setting: Setting,
) -> Result<Landmarks, HoldoutError> {
    let input = face.landmarks(Jaw::Fixed);
    if setting.is_none() {
        return Ok(input.clone());
    }
    let Some(moved) = offsets.get(..setting.count) else {
        return Err(HoldoutError::InvalidConfig(format!(
            "{} displaced landmarks with {} offsets",
            setting.count,
            offsets.len()
        )));
    };
    let mut points = *input.points();
    for o in moved {
        let px = 1e-3 * setting.size_mm * pixels_per_metre(face, o.landmark);
        let p = &mut points[o.landmark];
        *p = Point::<2>::new(p[0] + px * o.direction[0], p[1] + px * o.direction[1]);
    }
    Landmarks::try_new(points, input.image_size()).map_err(|source| HoldoutError::Landmarks {
        face: face.index,
        source,
    })
}

/// Mean and median of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Mean.
    pub mean: f64,
    /// Median (the upper middle value of an even sample).
    pub median: f64,
}

impl Stats {
    fn of(v: &[f64]) -> Self {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        Self {
            mean: s.iter().sum::<f64>() / s.len().max(1) as f64,
            median: s.get(s.len() / 2).copied().unwrap_or(f64::NAN),
        }
    }
}

/// A method's errors at one setting, over the faces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The setting.
    #[serde(flatten)]
    pub setting: Setting,
    /// Faces scored.
    pub faces: usize,
    /// Pose error, degrees.
    pub pose_deg: Stats,
    /// 3D landmark error / 3D IOD.
    pub landmark_3d: Stats,
    /// 2D NME against the noise-free, undisplaced landmarks.
    pub nme: Stats,
}

/// A method's energy over its iterations at one setting: `E_k / E_0`
/// averaged over the faces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnergyCurve {
    /// The setting.
    #[serde(flatten)]
    pub setting: Setting,
    /// Faces whose trace entered the mean (a trace with `E_0 ≤ 0` cannot be
    /// normalised).
    pub faces: usize,
    /// `mean_k E_k/E_0`, `k = 0…` the longest trace (1 at `k = 0`).
    pub normalised: Vec<f64>,
}

/// One method's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodResult {
    /// The method's label.
    pub method: String,
    /// Its frame offset (from the calibration faces).
    pub offset: FrameOffset,
    /// Per setting, in [`DistortionConfig::settings`] order.
    pub cells: Vec<Cell>,
    /// Per setting, the same order (empty curves for a method that records
    /// no energy).
    pub energy: Vec<EnergyCurve>,
}

/// The whole benchmark: the configuration and every method's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DistortionReport {
    /// The distortion settings.
    pub config: DistortionConfig,
    /// The hold-out set's seed.
    pub holdout_seed: u64,
    /// Per method.
    pub methods: Vec<MethodResult>,
}

/// The energy curve of some traces (see [`EnergyCurve`]).
fn curve(setting: Setting, traces: &[&Vec<f64>]) -> EnergyCurve {
    let usable: Vec<&Vec<f64>> = traces
        .iter()
        .copied()
        .filter(|t| t.first().is_some_and(|&e| e > 0.0 && e.is_finite()))
        .collect();
    let len = usable.iter().map(|t| t.len()).max().unwrap_or(0);
    let normalised = (0..len)
        .map(|k| {
            usable
                .iter()
                .map(|t| t[k.min(t.len() - 1)] / t[0])
                .sum::<f64>()
                / usable.len() as f64
        })
        .collect();
    EnergyCurve {
        setting,
        faces: usable.len(),
        normalised,
    }
}

/// Scores `fitter` (labelled `name`) on `faces` at every setting of
/// `config`, its frame offset calibrated on `calibration` (undisplaced,
/// fixed jaw); in parallel, `fitted` called after every fit (from any
/// thread; `calibration.len() + faces.len() · settings` calls).
///
/// # Errors
/// [`HoldoutError::InvalidConfig`]; the first failing fit or metric.
pub fn evaluate(
    name: &str,
    fitter: &fit::Fitter,
    faces: &[Face],
    calibration: &[Face],
    config: &DistortionConfig,
    fitted: &(dyn Fn() + Sync),
) -> Result<MethodResult, HoldoutError> {
    config.validate()?;
    let settings = config.settings();
    let cal: Vec<_> = calibration
        .par_iter()
        .map(|f| {
            let e = estimate_input(fitter, f.index, f.landmarks(Jaw::Fixed), None);
            fitted();
            e
        })
        .collect::<Result<_, _>>()?;
    let offset = FrameOffset::calibrate(calibration.iter().zip(&cal))?;
    let n = config.max_count();
    // (face, setting) → (pose, 3D, NME, trace)
    let runs: Vec<([f64; 3], Vec<f64>)> = faces
        .par_iter()
        .flat_map_iter(|face| {
            let picks = offsets(config.seed, face.index, n);
            settings.iter().map(move |&s| (face, picks.clone(), s))
        })
        .map(|(face, picks, setting)| {
            let input = displaced(face, &picks, setting)?;
            let mut trace = Vec::new();
            let e = estimate_input(fitter, face.index, &input, Some(&mut trace));
            fitted();
            let score = metrics::score(face, Jaw::Fixed, &e?, &offset)?;
            Ok(([score.pose_deg, score.landmark_3d, score.nme], trace))
        })
        .collect::<Result<_, HoldoutError>>()?;
    let per = settings.len();
    let mut cells = Vec::with_capacity(per);
    let mut energy = Vec::with_capacity(per);
    for (k, &setting) in settings.iter().enumerate() {
        let at: Vec<&([f64; 3], Vec<f64>)> = runs.iter().skip(k).step_by(per).collect();
        let col = |m: usize| Stats::of(&at.iter().map(|r| r.0[m]).collect::<Vec<_>>());
        cells.push(Cell {
            setting,
            faces: at.len(),
            pose_deg: col(0),
            landmark_3d: col(1),
            nme: col(2),
        });
        let traces: Vec<&Vec<f64>> = at.iter().map(|r| &r.1).collect();
        energy.push(curve(setting, &traces));
    }
    Ok(MethodResult {
        method: name.to_owned(),
        offset,
        cells,
        energy,
    })
}

impl DistortionReport {
    /// The cell of `method` at `setting`.
    #[must_use]
    pub fn cell(&self, method: &str, setting: Setting) -> Option<&Cell> {
        self.methods
            .iter()
            .find(|m| m.method == method)?
            .cells
            .iter()
            .find(|c| c.setting == setting)
    }

    /// A markdown table: one row per method and setting, mean errors (medians
    /// in brackets).
    #[must_use]
    pub fn to_markdown(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "| method | displaced | size mm | faces | pose ° mean (median) | 3D err mean (median) | 2D NME mean (median) |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|");
        for m in &self.methods {
            for c in &m.cells {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {:.2} ({:.2}) | {:.2} % ({:.2} %) | {:.2} % ({:.2} %) |",
                    m.method,
                    c.setting.count,
                    c.setting.size_mm,
                    c.faces,
                    c.pose_deg.mean,
                    c.pose_deg.median,
                    100.0 * c.landmark_3d.mean,
                    100.0 * c.landmark_3d.median,
                    100.0 * c.nme.mean,
                    100.0 * c.nme.median,
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_spread_over_the_regions_and_nest() {
        let o16 = offsets(7, 3, 16);
        assert_eq!(o16.len(), 16);
        let mut seen: Vec<usize> = o16.iter().map(|o| o.landmark).collect();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), 16, "no landmark twice");
        for (name, r) in REGIONS {
            let k = o16.iter().filter(|o| r.contains(&o.landmark)).count();
            assert!((3..=4).contains(&k), "{name}: {k} of 16");
        }
        let o8 = offsets(7, 3, 8);
        assert_eq!(&o16[..8], &o8[..], "the 8 are the first of the 16");
        assert_ne!(offsets(7, 4, 8), o8, "another face, other picks");
        for o in &o16 {
            let n = o.direction[0].hypot(o.direction[1]);
            assert!((n - 1.0).abs() < 1e-12);
        }
        // Every landmark when asked for all 68.
        assert_eq!(offsets(1, 0, 68).len(), 68);
    }

    #[test]
    fn settings_start_undisplaced_without_repeats() {
        let c = DistortionConfig::default();
        let s = c.settings();
        assert_eq!(s[0], Setting::NONE);
        assert_eq!(s.len(), 1 + 2 * 5, "{s:?}");
        assert!(c.validate().is_ok());
        let bad = DistortionConfig {
            counts: vec![69],
            ..DistortionConfig::default()
        };
        assert!(matches!(bad.validate(), Err(HoldoutError::InvalidConfig(m)) if m.contains("69")));
        let bad = DistortionConfig {
            sizes_mm: vec![f64::NAN],
            ..DistortionConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn curves_normalise_and_hold_short_traces() {
        let a = vec![4.0, 2.0, 1.0];
        let b = vec![2.0, 1.0];
        let z = vec![0.0, 0.0];
        let c = curve(Setting::NONE, &[&a, &b, &z]);
        assert_eq!(c.faces, 2);
        assert_eq!(c.normalised, vec![1.0, 0.5, 0.375]);
    }
}
