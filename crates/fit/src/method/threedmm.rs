//! `3dmm`: the paper's first competitor, a linear 3D morphable model of the
//! template fitted as eos and Bas et al. fit theirs (crate `baselines`,
//! [`baselines::threedmm`]): the whole-mesh PCA of the template's neutral
//! identities with its variances as the prior, the template's mean
//! expression deltas as non-negative blendshapes, the scaled orthographic
//! camera from eos's affine estimate, and the jaw outline of
//! `bilinear::contour`. Classical from the start: no PSKS.
//!
//! The fit's weights are the template's (`α = 1/n + U_r c/√(n−1)`,
//! `β₀ = 1 − Σβ`), so the template regenerates it. The reported
//! `fitted_landmarks` (and the Kendall error and NME) are those of the
//! regenerated mesh, the template blend `Σ α_i β_e V_{i,e}` at the fitted
//! landmark and jaw vertices: the morphable model's own when the template's
//! expression deltas do not depend on the identity (the default template;
//! `MorphableModel::blendshapes_are_exact`, no blend computed), the blend
//! itself otherwise.
//! The `details` are a [`ThreeDmmDetails`].

use super::FitMethod;
use super::psks_prior::Jaw;
use crate::model_cache::{self, ModelCache, ModelKey};
use baselines::threedmm::{FitOptions, ModelOptions, MorphableModel};
use model::{FIT_FORMAT_VERSION, Fit, FitError, Pose, Timings};
use std::sync::Arc;
use std::time::Instant;
use template::TemplateDb;

/// Options of [`ThreeDmm`].
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ThreeDmmOptions {
    /// The model (components, jaw outline candidates).
    pub model: ModelOptions,
    /// The fit (its `jaw_outline` is set from [`Self::jaw`]).
    pub fit: FitOptions,
    /// Jaw outline correspondences or fixed jaw vertices.
    pub jaw: Jaw,
    /// Where the built model is kept between processes.
    pub cache: ModelCache,
}

/// The kind of the stored `3dmm` model (`fit::model_cache`).
const MODEL_KIND: &str = "3dmm";

/// The version of [`MorphableModel::try_from_template`]'s output: bump it
/// when the build changes what it gives for the same template and options,
/// so that stored models are rebuilt.
const MODEL_VERSION: u32 = 1;

/// What a `3dmm` fit records in `Fit::details`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ThreeDmmDetails {
    /// Shape components of the model.
    pub components: usize,
    /// The shape coefficients c (standard deviations of the PCA).
    pub shape_coefficients: Vec<f64>,
    /// `outline` or `fixed`.
    pub jaw: Jaw,
    /// The template vertex each jaw point 0–16 corresponds to at the fitted pose.
    pub jaw_vertices: Vec<u32>,
    /// RMS landmark residual (pixels) at the start of each iteration, then at the end.
    pub residual_history: Vec<f64>,
}

impl ThreeDmmDetails {
    /// The details of a `3dmm` fit.
    ///
    /// # Errors
    /// When `fit.details` is not a `3dmm` record.
    pub fn of(fit: &Fit) -> Result<Self, serde_json::Error> {
        serde_json::from_value(fit.details.clone())
    }
}

/// The error of a baseline as the method-neutral error.
pub(crate) fn baseline_error(e: baselines::BaselineError) -> FitError {
    use baselines::BaselineError as B;
    match e {
        B::DegenerateLandmarks(m) => FitError::DegenerateLandmarks(m),
        B::DegenerateTemplate { template, problem } => FitError::DegenerateTemplate {
            name: template,
            problem,
        },
        other => FitError::InvalidOptions(other.to_string()),
    }
}

/// The model camera of a baseline's scaled orthographic camera.
pub(crate) fn orthographic_camera(c: &bilinear::Camera) -> model::Camera {
    match c.projection {
        bilinear::Projection::ScaledOrthographic { scale, translation } => {
            model::Camera::orthographic(c.rotation, scale, translation)
        }
        // The baselines only make scaled orthographic cameras.
        bilinear::Projection::Perspective { .. } => {
            model::Camera::orthographic(c.rotation, c.scale_at_origin(), [0.0; 2])
        }
    }
}

/// What a baseline's fit becomes as the method-neutral [`Fit`].
pub(crate) struct BaselineResult<'a> {
    pub name: &'a str,
    pub db: &'a TemplateDb,
    pub points: &'a [[f64; 2]; 68],
    pub camera: &'a bilinear::Camera,
    pub identity_weights: Vec<f64>,
    pub expression_weights: Vec<f64>,
    pub fitted_landmarks: Vec<[f64; 2]>,
    /// The method's record (`Fit::details`).
    pub details: serde_json::Value,
    /// The fit's name for its one timed stage, and the milliseconds.
    pub stage: (&'static str, f64),
}

impl BaselineResult<'_> {
    /// The [`Fit`]: metrics of `fitted_landmarks` against `points`, the
    /// camera as a [`model::Camera`], the template's names.
    pub(crate) fn into_fit(self) -> Result<Fit, FitError> {
        let (kendall_error, nme) =
            model::metrics::landmark_errors(self.points, &self.fitted_landmarks)?;
        let camera = orthographic_camera(self.camera);
        let (stage, ms) = self.stage;
        Ok(Fit {
            version: FIT_FORMAT_VERSION,
            method: self.name.to_owned(),
            template: self.db.name().to_owned(),
            identity_weights: self.identity_weights,
            expression_weights: self.expression_weights,
            identity_names: self.db.identity_names().to_vec(),
            expression_names: self.db.expression_names().to_vec(),
            pose: Pose::of(&camera.rotation),
            camera,
            fitted_landmarks: self.fitted_landmarks,
            kendall_error,
            nme,
            timings_ms: Timings {
                total: ms,
                stages: [(stage.to_owned(), ms)].into_iter().collect(),
            },
            details: self.details,
        })
    }
}

/// `impl FitMethod` for a baseline adapter `$ty` named `$name` whose
/// inherent `fit_with(&self, &Landmarks, Option<&mut Vec<f64>>)` fits (the
/// trace, when given, receives the baseline's objective per iteration).
macro_rules! baseline_fit_method {
    ($ty:ty, $name:literal) => {
        impl FitMethod for $ty {
            fn name(&self) -> &str {
                $name
            }

            fn fit(&self, landmarks: &dlm::Landmarks) -> Result<Fit, FitError> {
                self.fit_with(landmarks, None)
            }

            fn fit_traced(
                &self,
                landmarks: &dlm::Landmarks,
                energy: &mut Vec<f64>,
            ) -> Result<Fit, FitError> {
                self.fit_with(landmarks, Some(energy))
            }
        }
    };
}
pub(crate) use baseline_fit_method;

/// The 68 landmarks of the template blend `Σ α_i β_e V_{i,e}` (head frame),
/// the jaw points 0–16 at `jaw_vertices`.
fn regenerated_landmarks(
    db: &TemplateDb,
    alpha: &[f64],
    beta: &[f64],
    jaw_vertices: &[u32],
) -> Result<Vec<[f64; 3]>, FitError> {
    use model::FaceModel;
    let mut x = db.try_landmarks(alpha, beta)?.to_vec();
    let lm = db.landmark_vertices();
    for (j, &v) in jaw_vertices.iter().enumerate() {
        if v == lm[j] {
            continue;
        }
        let mut p = [0.0; 3];
        for (i, &a) in alpha.iter().enumerate() {
            for (e, &b) in beta.iter().enumerate() {
                if a * b != 0.0 {
                    let q = db.vertices(i, e)[v as usize];
                    for c in 0..3 {
                        p[c] += a * b * f64::from(q[c]);
                    }
                }
            }
        }
        x[j] = p;
    }
    Ok(x)
}

/// The prepared `3dmm` method.
#[derive(Debug)]
pub struct ThreeDmm {
    db: Arc<TemplateDb>,
    model: MorphableModel,
    options: ThreeDmmOptions,
}

impl ThreeDmm {
    /// The morphable model of `db`: read from the [`ModelCache`] when it
    /// holds a current one, otherwise built (≈ 0.3 s on the default template,
    /// most of it the whole-mesh Gram matrix) and stored there.
    ///
    /// # Errors
    /// [`FitError::InvalidOptions`] for out-of-range options (checked here,
    /// before any face); [`FitError::DegenerateTemplate`] when the template
    /// cannot carry the model.
    pub fn try_new(db: Arc<TemplateDb>, options: &ThreeDmmOptions) -> Result<Self, FitError> {
        let key = ModelKey::new(MODEL_KIND, MODEL_VERSION, &db, &options.model);
        let model = model_cache::cached(
            &options.cache,
            MODEL_KIND,
            &key,
            &db,
            MorphableModel::is_finite,
            || MorphableModel::try_from_template(&db, &options.model).map_err(baseline_error),
        )?;
        let options = ThreeDmmOptions {
            fit: FitOptions {
                jaw_outline: options.jaw == Jaw::Outline,
                ..options.fit.clone()
            },
            ..options.clone()
        };
        options.fit.validate().map_err(baseline_error)?;
        Ok(Self { db, model, options })
    }

    /// The morphable model.
    #[must_use]
    pub fn model(&self) -> &MorphableModel {
        &self.model
    }
}

baseline_fit_method!(ThreeDmm, "3dmm");

impl ThreeDmm {
    /// The fit, its objective appended to `energy` when given.
    fn fit_with(
        &self,
        landmarks: &dlm::Landmarks,
        energy: Option<&mut Vec<f64>>,
    ) -> Result<Fit, FitError> {
        let t0 = Instant::now();
        let points = landmarks.to_arrays();
        let fit = self
            .model
            .fit_traced(&points, &self.options.fit, energy)
            .map_err(baseline_error)?;
        // The model's own landmarks are the template blend's when the
        // template's expression deltas do not depend on the identity (the
        // default template: no blend of 150 × 20 meshes per fit).
        let fitted_landmarks = if self.model.blendshapes_are_exact() {
            fit.fitted_landmarks
        } else {
            regenerated_landmarks(
                &self.db,
                &fit.identity_weights,
                &fit.expression_weights,
                &fit.jaw_vertices,
            )?
            .into_iter()
            .map(|p| fit.camera.project(p))
            .collect::<Vec<_>>()
        };
        let details = ThreeDmmDetails {
            components: self.model.components(),
            shape_coefficients: fit.shape_coefficients,
            jaw: self.options.jaw,
            jaw_vertices: fit.jaw_vertices,
            residual_history: fit.rms_history,
        };
        BaselineResult {
            name: self.name(),
            db: &self.db,
            points: &points,
            camera: &fit.camera,
            identity_weights: fit.identity_weights,
            expression_weights: fit.expression_weights,
            fitted_landmarks,
            // A derived Serialize of plain fields into a Value cannot fail.
            details: serde_json::to_value(details).unwrap_or_default(),
            stage: ("3dmm_fit", t0.elapsed().as_secs_f64() * 1e3),
        }
        .into_fit()
    }
}
