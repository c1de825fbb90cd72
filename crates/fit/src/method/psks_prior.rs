//! `psks-prior`, the default method: the paper's PSKS as the initialiser, then
//! the template's statistical prior beyond the convex hull (crate `bilinear`).
//!
//! 1. PSKS's factored initial search (`psks::Fitter::initial_search`): the
//!    closest template face `(i, e)` and its view;
//! 2. from there, `bilinear::BilinearModel::fit`: a joint Levenberg–Marquardt
//!    over the camera, `r` identity coefficients of a reduced identity basis
//!    (prior `a ~ N(0, I/(2.5n))`: the template's own covariance, weighted
//!    2.5, four times as wide along the identity direction that deepens the
//!    face, `bilinear::FitOptions::depth_mode_variance`)
//!    and the expression weights (non-negative, prior centred on the
//!    neutral face, weighted 8; on expression e with
//!    `expression_prior_initial`), with the jaw points 0–16 re-picked on the
//!    face's outline at each pose ([`Jaw::Outline`], the default) and
//!    weighed through a robust loss, and the camera of [`FocalLength`]: by
//!    default weak perspective extended by the inverse depth κ ≥ 0, so that
//!    the one fit moves into perspective as far as the landmarks ask
//!    ([`FocalLength::InverseDepth`]).
//!
//! The bilinear model is built once per template (≈ 0.2 s on the default
//! template) and stored next to the prepared template cache
//! (`cache_dir/templates/bilinear-…​.kfmb`, written atomically under
//! `cache_dir/locks/`), so later processes read it (≈ 3 ms); a missing or
//! unwritable cache only costs the build ([`ModelCache`]).
//!
//! The fit's `details` are a [`PsksPriorDetails`]; [`PsksPrior::face_model`]
//! is the template blended through the reduced basis
//! (`bilinear::ReducedFaceModel`), which regeneration uses so that dense
//! identity weights stay cheap.

use super::FitMethod;
use bilinear::{BasisOptions, BilinearModel, CameraModel, InitialState, ReducedFaceModel};
use model::{FIT_FORMAT_VERSION, FaceModel, Fit, FitError, Pose, Timings};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use template::TemplateDb;

/// Where the jaw points 0–16 of the input lie.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Jaw {
    /// On the face's visible outline, as landmark detectors report them: on
    /// the side turned away they are matched to the silhouette (the default).
    #[default]
    Outline,
    /// On fixed skin points (the template's jaw vertices), as in synthetic data.
    Fixed,
}

impl std::str::FromStr for Jaw {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "outline" => Ok(Jaw::Outline),
            "fixed" => Ok(Jaw::Fixed),
            _ => Err(format!(
                "unknown jaw mode {s:?}: expected \"outline\" or \"fixed\""
            )),
        }
    }
}

/// The camera model of the fit.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FocalLength {
    /// Weak perspective (scaled orthographic) only.
    WeakPerspective,
    /// Perspective with this focal length, pixels.
    Pixels(f64),
    /// Perspective with the focal length estimated per face, as a parameter
    /// of the joint fit (`bilinear::CameraModel::PerspectiveJoint`).
    Auto,
    /// Perspective with the focal length found by a golden-section search
    /// over the face's distance (ten whole fits: ~10× the time).
    AutoSearch,
    /// Both weak perspective and [`FocalLength::Auto`], keeping the fit with
    /// the lower RMS landmark residual: a face close to the camera gets
    /// perspective, and a joint focal estimate that went astray (large yaw,
    /// a distant face) falls back to weak perspective. The weak fit runs
    /// first, and the perspective one only when perspective lowers the
    /// energy at the weak fit (the inverse-depth derivative, see
    /// [`CameraChoice::WeakStationary`]): on hold-out seeds 7, 11, 23 and
    /// 2019 the skip changed pose medians by −0.14 … +0.03° and 3D errors by
    /// ≤ 0.03 points, and it saves a fifth of the CPU time on
    /// `cargo bench --bench fit`'s faces. Up to twice the fit's time.
    /// Chosen on hold-out seed 7 over a margin (keep perspective only below
    /// 0.8–0.95 × the weak residual, or above up to 1.1 ×): no margin was best.
    /// On the hold-out benchmark (seed 2019) it lowers the pose error median
    /// from 3.1° (weak) and 3.2° (`Auto`) to 2.0° (fixed jaw), and it has
    /// the lowest pose error at |yaw| > 30° with the jaw on the outline (see
    /// docs/measurements.md), at up to twice [`FocalLength::InverseDepth`]'s time.
    Select,
    /// Weak perspective extended by the inverse depth κ ≥ 0 as a parameter
    /// of the one joint fit (`bilinear::CameraModel::InverseDepth`): it
    /// starts orthographic and moves into perspective as far as the
    /// landmarks ask, so one fit does what [`FocalLength::Select`] does with
    /// two. The default: on the hold-out benchmark (seeds 7, 11, 23, 2019)
    /// it is about a third faster than `Select`, with lower 3D error, NME
    /// and pose error everywhere except at |yaw| > 30° with the jaw on the
    /// outline, where its pose error is 0.1–0.6° higher and within issue
    /// 9's 3.5° (see docs/measurements.md).
    #[default]
    InverseDepth,
}

impl std::str::FromStr for FocalLength {
    type Err = String;
    /// `auto`, `none`/`weak`, or a positive number of pixels.
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" => Ok(FocalLength::Auto),
            "auto-search" => Ok(FocalLength::AutoSearch),
            "select" => Ok(FocalLength::Select),
            "inverse-depth" => Ok(FocalLength::InverseDepth),
            "none" | "weak" => Ok(FocalLength::WeakPerspective),
            v => match v.parse::<f64>() {
                Ok(f) if f > 0.0 && f.is_finite() => Ok(FocalLength::Pixels(f)),
                _ => Err(format!(
                    "focal length {s:?}: give a positive number of pixels, \"auto\", \"select\" or \"inverse-depth\""
                )),
            },
        }
    }
}

pub use crate::model_cache::ModelCache;

/// Options of [`PsksPrior`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct PsksPriorOptions {
    /// PSKS's options for the initial search (`search`, `dlm`, `view_grid`,
    /// `refine_top`; the path search and refinement are not run).
    ///
    /// By default PSKS's defaults but [`INITIAL_REFINE_TOP`] views refined,
    /// not 16 (a `psks` object given in JSON without `refine_top` takes
    /// PSKS's 16).
    pub psks: psks::PsksOptions,
    /// The reduced basis.
    pub basis: BasisOptions,
    /// The fit (its `jaw_outline` and `camera` are set from [`Self::jaw`] and
    /// [`Self::focal_length`]).
    pub fit: bilinear::FitOptions,
    /// Jaw outline correspondences or fixed jaw vertices.
    pub jaw: Jaw,
    /// The camera.
    pub focal_length: FocalLength,
    /// Where a perspective camera's principal point is.
    pub principal_point: super::principal_point::PrincipalPoint,
    /// Where the built model is kept.
    pub cache: ModelCache,
    /// The face the fit starts from.
    pub start: StartFace,
}

/// The face [`PsksPrior`]'s joint fit starts from (always at the view PSKS's
/// initial search found).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StartFace {
    /// The template face (identity, expression) the initial search found.
    #[default]
    Initial,
    /// The template's mean identity, neutral.
    Mean,
    /// Both, keeping the fit of lower energy.
    Both,
}

/// How many of the factored search's best templates the default fit refines
/// the view of (PSKS alone refines 16). The LM fit starts from the best one
/// and moves the pose anyway: on hold-out seeds 7 and 11 (300 faces, both
/// jaw variants) 8 changed no median by more than 0.04° or 0.01 points, and
/// 4 raised the |yaw| > 30° outline pose by up to 0.07°; seeds 23 and 2019
/// confirmed 8. It halves the initial search's refinement.
pub const INITIAL_REFINE_TOP: usize = 8;

impl Default for PsksPriorOptions {
    fn default() -> Self {
        Self {
            psks: psks::PsksOptions {
                refine_top: INITIAL_REFINE_TOP,
                ..psks::PsksOptions::default()
            },
            basis: BasisOptions::default(),
            fit: bilinear::FitOptions::default(),
            jaw: Jaw::default(),
            focal_length: FocalLength::default(),
            principal_point: super::principal_point::PrincipalPoint::default(),
            cache: ModelCache::default(),
            start: StartFace::default(),
        }
    }
}

/// How [`FocalLength::Select`] chose its camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraChoice {
    /// Weak perspective without trying perspective: at the weak fit, moving
    /// into perspective (the inverse depth κ above 0) does not lower the
    /// landmark energy (`bilinear::BilinearFit::inverse_depth_descent` ≤ 0).
    WeakStationary,
    /// Both fitted; weak perspective had the lower residual.
    WeakLowerResidual,
    /// Both fitted; perspective had the lower residual.
    PerspectiveLowerResidual,
}

/// What a `psks-prior` fit records in `Fit::details`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PsksPriorDetails {
    /// The template face (identity, expression) PSKS's initial search found.
    pub initial_template: [usize; 2],
    /// `outline` or `fixed`.
    pub jaw: Jaw,
    /// The template vertex each jaw point 0–16 corresponds to at the fitted pose.
    pub jaw_vertices: Vec<u32>,
    /// The camera model asked for.
    pub focal_length: FocalLength,
    /// Where the principal point of a perspective camera came from:
    /// `image_centre` (the landmarks' image size), `landmark_centroid` or
    /// `given` ([`super::principal_point::PrincipalPoint::resolve`]).
    pub principal_point_source: Option<String>,
    /// How [`FocalLength::Select`] chose the camera (`None` for the other
    /// camera models).
    pub camera_choice: Option<CameraChoice>,
    /// Identity modes of the basis.
    pub identity_rank: usize,
    /// The identity coefficients `a` (`α = 1/n + U_r a`).
    pub identity_coefficients: Vec<f64>,
    /// RMS landmark residual (pixels) after the initial camera and after each
    /// Levenberg–Marquardt iteration.
    pub residual_history: Vec<f64>,
    /// The fit's energy at the result (`bilinear::BilinearFit::energy`,
    /// pixels²): what the starts of [`StartFace::Both`] are compared by.
    #[serde(default)]
    pub energy: f64,
    /// The start(s) the fit was run from ([`StartFace`]).
    #[serde(default)]
    pub start: StartFace,
    /// With more than one start: the energy of the best fit not kept over
    /// the kept one's (≥ 1; near 1 when two minima are about as good, so a
    /// small change of the input may switch between them).
    #[serde(default)]
    pub runner_up_energy_ratio: Option<f64>,
}

impl PsksPriorDetails {
    /// The details of a `psks-prior` fit.
    ///
    /// # Errors
    /// When `fit.details` is not a `psks-prior` record.
    pub fn of(fit: &Fit) -> Result<Self, serde_json::Error> {
        serde_json::from_value(fit.details.clone())
    }
}

/// The prepared `psks-prior` method.
#[derive(Debug)]
pub struct PsksPrior {
    psks: psks::Fitter,
    model: Arc<BilinearModel>,
    face_model: Arc<ReducedFaceModel>,
    options: PsksPriorOptions,
}

fn bilinear_error(e: bilinear::BilinearError) -> FitError {
    match e {
        bilinear::BilinearError::DegenerateLandmarks(m) => FitError::DegenerateLandmarks(m),
        bilinear::BilinearError::DegenerateTemplate { template, problem } => {
            FitError::DegenerateTemplate {
                name: template,
                problem,
            }
        }
        other => FitError::InvalidOptions(other.to_string()),
    }
}

impl PsksPrior {
    /// One joint fit from `start` with the camera of `options` (for
    /// [`FocalLength::Select`]: weak perspective, and perspective too when
    /// the weak fit's energy falls into it, keeping the lower residual).
    fn fit_from(
        &self,
        points: &[[f64; 2]; model::LANDMARK_COUNT],
        start: &InitialState,
        options: &bilinear::FitOptions,
    ) -> Result<(bilinear::BilinearFit, Option<CameraChoice>), FitError> {
        if self.options.focal_length != FocalLength::Select {
            let fit = self
                .model
                .fit(points, start, options)
                .map_err(bilinear_error)?;
            return Ok((fit, None));
        }
        let weak = self
            .model
            .fit(
                points,
                start,
                &bilinear::FitOptions {
                    camera: CameraModel::Orthographic,
                    ..options.clone()
                },
            )
            .map_err(bilinear_error)?;
        let CameraModel::PerspectiveJoint {
            principal_point: c, ..
        } = options.camera
        else {
            unreachable!("camera_model gives select a joint perspective camera")
        };
        let descent = weak.inverse_depth_descent(points, c);
        // Stationary on the bound κ = 0 (or not finite): no perspective
        // lowers the energy near the weak fit.
        if descent <= 0.0 || !descent.is_finite() {
            return Ok((weak, Some(CameraChoice::WeakStationary)));
        }
        let perspective = self
            .model
            .fit(points, start, options)
            .map_err(bilinear_error)?;
        let rms =
            |f: &bilinear::BilinearFit| f.rms_history.last().copied().unwrap_or(f64::INFINITY);
        // A non-finite residual keeps weak perspective.
        Ok(if rms(&perspective) < rms(&weak) {
            (perspective, Some(CameraChoice::PerspectiveLowerResidual))
        } else {
            (weak, Some(CameraChoice::WeakLowerResidual))
        })
    }

    /// Prepares the method over `db`: PSKS's initial search and the bilinear
    /// model (read from, or built and written to, the [`ModelCache`]).
    ///
    /// # Errors
    /// [`FitError::InvalidOptions`] for out-of-range options;
    /// [`FitError::DegenerateTemplate`] when the template cannot carry the model.
    pub fn try_new(db: Arc<TemplateDb>, options: &PsksPriorOptions) -> Result<Self, FitError> {
        if let FocalLength::Pixels(f) = options.focal_length {
            if !(f > 0.0 && f.is_finite()) {
                return Err(FitError::InvalidOptions(format!(
                    "focal length {f} px must be positive"
                )));
            }
        }
        let mut psks_options = options.psks.clone();
        psks_options.refine.enabled = false;
        let basis = BasisOptions {
            mesh: true,
            jaw_outline: true,
            ..options.basis.clone()
        };
        // Built on the calling thread. Built side by side on rayon's threads
        // (`rayon::join`, tried), a process started as Dask starts its workers
        // (`MALLOC_TRIM_THRESHOLD_` set) faulted its freed 1 MiB buffers in
        // again after the first Fitter (225 faults each instead of < 20,
        // `test_worker_malloc_keeps_freed_buffers`): where the long-lived data
        // lands decides what glibc trims.
        let psks = psks::Fitter::try_new(Arc::clone(&db), &psks_options)?;
        let model = Arc::new(cached_model(&db, &basis, &options.cache)?);
        let face_model = Arc::new(
            ReducedFaceModel::try_new(Arc::clone(&db), Arc::clone(&model))
                .map_err(bilinear_error)?,
        );
        Ok(Self {
            psks,
            model,
            face_model,
            options: options.clone(),
        })
    }

    /// The bilinear model.
    #[must_use]
    pub fn model(&self) -> &Arc<BilinearModel> {
        &self.model
    }

    fn camera_model(
        &self,
        landmarks: &dlm::Landmarks,
        points: &[[f64; 2]; 68],
    ) -> (CameraModel, Option<String>) {
        let centre = || {
            let (point, source) = self
                .options
                .principal_point
                .resolve(landmarks.image_size(), points);
            (point, source.to_owned())
        };
        match self.options.focal_length {
            FocalLength::WeakPerspective => (CameraModel::Orthographic, None),
            FocalLength::Pixels(focal_px) => {
                let (principal_point, src) = centre();
                (
                    CameraModel::Perspective {
                        focal_px,
                        principal_point,
                    },
                    Some(src),
                )
            }
            FocalLength::Auto | FocalLength::Select => {
                let (principal_point, src) = centre();
                (
                    CameraModel::PerspectiveJoint {
                        principal_point,
                        distance_iod: START_DISTANCE_IOD,
                    },
                    Some(src),
                )
            }
            FocalLength::InverseDepth => {
                let (principal_point, src) = centre();
                (CameraModel::InverseDepth { principal_point }, Some(src))
            }
            FocalLength::AutoSearch => {
                let (principal_point, src) = centre();
                (
                    CameraModel::PerspectiveEstimated { principal_point },
                    Some(src),
                )
            }
        }
    }
}

/// Where [`FocalLength::Auto`] starts: the face this many inter-ocular
/// distances away (≈ 0.65 m for an adult).
const START_DISTANCE_IOD: f64 = 10.0;

/// The model camera of a bilinear camera: the orthographic part at the head
/// origin, and the perspective part when there is one.
#[must_use]
pub fn model_camera(c: &bilinear::Camera) -> model::Camera {
    match c.projection {
        bilinear::Projection::ScaledOrthographic { scale, translation } => {
            model::Camera::orthographic(c.rotation, scale, translation)
        }
        bilinear::Projection::Perspective {
            focal_px,
            principal_point,
            translation: t,
        } => {
            let depth = -t[2];
            let scale = focal_px / depth;
            let mut camera = model::Camera::orthographic(
                c.rotation,
                scale,
                [
                    principal_point[0] + scale * t[0],
                    principal_point[1] - scale * t[1],
                ],
            );
            camera.perspective = Some(model::Perspective {
                focal_px,
                principal_point,
                depth,
            });
            camera
        }
    }
}

/// The bilinear camera of a model camera ([`model_camera`]'s inverse): with a
/// perspective part `T = ((x₀ − c_x)/s, (c_y − y₀)/s, −depth)`, `s = f/depth`.
#[must_use]
pub fn bilinear_camera(c: &model::Camera) -> bilinear::Camera {
    let projection = match c.perspective {
        None => bilinear::Projection::ScaledOrthographic {
            scale: c.scale,
            translation: c.translation,
        },
        Some(p) => {
            let s = p.focal_px / p.depth;
            bilinear::Projection::Perspective {
                focal_px: p.focal_px,
                principal_point: p.principal_point,
                translation: [
                    (c.translation[0] - p.principal_point[0]) / s,
                    (p.principal_point[1] - c.translation[1]) / s,
                    -p.depth,
                ],
            }
        }
    };
    bilinear::Camera {
        rotation: c.rotation,
        projection,
    }
}

impl FitMethod for PsksPrior {
    fn name(&self) -> &str {
        "psks-prior"
    }

    /// The landmark term `Σ‖b − π(X)‖² = 68·rms²` after the initial camera
    /// and after each iteration (`PsksPriorDetails::residual_history`).
    fn fit_traced(
        &self,
        landmarks: &dlm::Landmarks,
        energy: &mut Vec<f64>,
    ) -> Result<Fit, FitError> {
        let fit = self.fit(landmarks)?;
        if let Ok(d) = PsksPriorDetails::of(&fit) {
            let k = model::LANDMARK_COUNT as f64;
            energy.extend(d.residual_history.iter().map(|r| k * r * r));
        }
        Ok(fit)
    }

    fn fit(&self, landmarks: &dlm::Landmarks) -> Result<Fit, FitError> {
        let t0 = Instant::now();
        let points = landmarks.to_arrays();
        let initial = self.psks.initial_search(&points)?;
        let t1 = Instant::now();
        let (camera, principal_point_source) = self.camera_model(landmarks, &points);
        let options = bilinear::FitOptions {
            jaw_outline: self.options.jaw == Jaw::Outline,
            camera,
            ..self.options.fit.clone()
        };
        let mean_start = || {
            let mut s = InitialState::template_face(&self.model, 0, 0, initial.rotation);
            let n = self.model.identity_count();
            s.identity_weights = vec![1.0 / n as f64; n];
            s
        };
        let initial_start = || {
            InitialState::template_face(
                &self.model,
                initial.identity,
                initial.expression,
                initial.rotation,
            )
        };
        let starts = match self.options.start {
            StartFace::Initial => vec![initial_start()],
            StartFace::Mean => vec![mean_start()],
            StartFace::Both => vec![initial_start(), mean_start()],
        };
        let mut fits = starts
            .iter()
            .map(|start| self.fit_from(&points, start, &options))
            .collect::<Result<Vec<_>, _>>()?;
        // The lowest energy wins; a tie keeps the earlier start, so the
        // choice is deterministic.
        let best = (0..fits.len())
            .min_by(|&a, &b| fits[a].0.energy.total_cmp(&fits[b].0.energy))
            .unwrap_or(0);
        let runner_up_energy_ratio = fits
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != best)
            .map(|(_, f)| f.0.energy / fits[best].0.energy)
            .min_by(f64::total_cmp);
        let (fit, choice) = fits.swap_remove(best);
        let mut principal_point_source = principal_point_source;
        if matches!(
            fit.camera.projection,
            bilinear::Projection::ScaledOrthographic { .. }
        ) {
            // Weak perspective (`InverseDepth` at κ = 0 too) has no principal point.
            principal_point_source = None;
        }
        let t2 = Instant::now();
        let (kendall_error, nme) = model::metrics::landmark_errors(&points, &fit.fitted_landmarks)?;
        let camera = model_camera(&fit.camera);
        let db = self.psks.template();
        let details = PsksPriorDetails {
            initial_template: [initial.identity, initial.expression],
            energy: fit.energy,
            start: self.options.start,
            runner_up_energy_ratio,
            jaw: self.options.jaw,
            jaw_vertices: fit.jaw_vertices,
            focal_length: self.options.focal_length,
            principal_point_source,
            camera_choice: choice,
            identity_rank: self.model.identity_rank(),
            identity_coefficients: fit.identity_coefficients,
            residual_history: fit.rms_history,
        };
        let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
        Ok(Fit {
            version: FIT_FORMAT_VERSION,
            method: self.name().to_owned(),
            template: db.name().to_owned(),
            identity_weights: fit.identity_weights,
            expression_weights: fit.expression_weights,
            identity_names: db.identity_names().to_vec(),
            expression_names: db.expression_names().to_vec(),
            pose: Pose::of(&camera.rotation),
            camera,
            fitted_landmarks: fit.fitted_landmarks,
            kendall_error,
            nme,
            timings_ms: Timings {
                total: ms(t0, t2),
                stages: [("initial_search", ms(t0, t1)), ("bilinear_fit", ms(t1, t2))]
                    .into_iter()
                    .map(|(k, v)| (k.to_owned(), v))
                    .collect(),
            },
            // A derived Serialize of plain fields into a Value cannot fail.
            details: serde_json::to_value(details).unwrap_or_default(),
        })
    }

    fn face_model(&self) -> Option<Arc<dyn FaceModel>> {
        Some(Arc::clone(&self.face_model) as Arc<dyn FaceModel>)
    }

    fn bilinear_model(&self) -> Option<Arc<BilinearModel>> {
        Some(Arc::clone(&self.model))
    }
}

/// The cache file of the model of `db` with `basis` under `dir`: named by the
/// template's name, counts, a few landmark coordinates and the options (the
/// file itself carries the full template fingerprint, checked on reading).
fn cache_file(dir: &Path, db: &TemplateDb, basis: &BasisOptions) -> PathBuf {
    // FNV-1a over the key's bytes.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    eat(db.name().as_bytes());
    for n in [
        db.identity_count(),
        db.expression_count(),
        db.vertex_count(),
    ] {
        eat(&(n as u64).to_le_bytes());
    }
    let (ni, ne) = (db.identity_count(), db.expression_count());
    for (i, e) in [(0, 0), (ni / 2, ne / 2), (ni - 1, ne - 1)] {
        for p in db.landmarks(i, e) {
            for c in p {
                eat(&c.to_le_bytes());
            }
        }
    }
    eat(serde_json::to_string(basis).unwrap_or_default().as_bytes());
    let kind = crate::model_cache::file_name_part(db);
    dir.join("templates")
        .join(format!("bilinear-{kind}-{h:016x}.kfmb"))
}

/// The largest model file read back (the default template's is ≈ 3 MB).
const MAX_MODEL_BYTES: u64 = 1 << 30;

fn read_model(path: &Path, db: &TemplateDb) -> Option<BilinearModel> {
    let bytes = kfm_io::read_bounded(path, MAX_MODEL_BYTES, "bilinear model").ok()?;
    BilinearModel::read_from(db, &mut bytes.as_slice())
        .ok()
        .filter(BilinearModel::is_finite)
}

/// The model of `db`: read from the cache when it holds a current one,
/// otherwise built (and written to the cache, best effort, under its lock).
fn cached_model(
    db: &TemplateDb,
    basis: &BasisOptions,
    cache: &ModelCache,
) -> Result<BilinearModel, FitError> {
    let build = || BilinearModel::try_from_template(db, basis).map_err(bilinear_error);
    let Some(dir) = cache.dir_for(db) else {
        return build();
    };
    let path = cache_file(&dir, db, basis);
    crate::model_cache::load_or_build(
        &dir,
        &path,
        || read_model(&path, db),
        build,
        |model| {
            // A damaged template (a non-finite vertex) gives a non-finite model:
            // used once (regeneration then reports the damage), never stored.
            let mut bytes = Vec::new();
            (model.is_finite() && model.write_to(db, &mut bytes).is_ok()).then_some(bytes)
        },
    )
}
