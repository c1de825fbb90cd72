//! `bilinear`: the paper's second competitor, the FaceWarehouse bilinear face
//! model (Cao et al. 2014; Vlasic et al. 2005) of the template: its HOSVD
//! (Tucker) core with chosen identity and expression ranks, fitted by
//! alternating least squares over pose, identity and expression weights with
//! Tikhonov priors ([`baselines::tucker`]). Classical from the start (mean
//! identity, neutral expression, affine camera): not PSKS, and not the
//! reduced basis of `psks-prior`.
//!
//! The fit's weights are the template's (`α = U_id w_id`, `β = U_exp w_exp`),
//! so the template regenerates it exactly; the `details` are a
//! [`BilinearDetails`].

use super::FitMethod;
use super::psks_prior::Jaw;
use super::threedmm::{BaselineResult, baseline_error, baseline_fit_method};
use crate::model_cache::{self, ModelCache, ModelKey};
use baselines::tucker::{FitOptions, ModelOptions, TuckerModel};
use model::{Fit, FitError};
use std::sync::Arc;
use std::time::Instant;
use template::TemplateDb;

/// Options of [`BilinearAls`].
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct BilinearAlsOptions {
    /// The model (core ranks, jaw outline candidates).
    pub model: ModelOptions,
    /// The fit (its `jaw_outline` is set from [`Self::jaw`]).
    pub fit: FitOptions,
    /// Jaw outline correspondences or fixed jaw vertices.
    pub jaw: Jaw,
    /// Where the built model is kept between processes.
    pub cache: ModelCache,
}

/// The kind of the stored `bilinear` model (`fit::model_cache`).
const MODEL_KIND: &str = "tucker";

/// The version of [`TuckerModel::try_from_template`]'s output: bump it when
/// the build changes what it gives for the same template and options, so
/// that stored models are rebuilt.
const MODEL_VERSION: u32 = 1;

/// What a `bilinear` fit records in `Fit::details`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BilinearDetails {
    /// `[r_id, r_exp]`, the core's ranks.
    pub ranks: [usize; 2],
    /// `w_id`.
    pub identity_coefficients: Vec<f64>,
    /// `w_exp`.
    pub expression_coefficients: Vec<f64>,
    /// `outline` or `fixed`.
    pub jaw: Jaw,
    /// The template vertex each jaw point 0–16 corresponds to at the fitted pose.
    pub jaw_vertices: Vec<u32>,
    /// RMS landmark residual (pixels) at the start of each sweep, then at the end.
    pub residual_history: Vec<f64>,
}

impl BilinearDetails {
    /// The details of a `bilinear` fit.
    ///
    /// # Errors
    /// When `fit.details` is not a `bilinear` record.
    pub fn of(fit: &Fit) -> Result<Self, serde_json::Error> {
        serde_json::from_value(fit.details.clone())
    }
}

/// The prepared `bilinear` method.
#[derive(Debug)]
pub struct BilinearAls {
    db: Arc<TemplateDb>,
    model: TuckerModel,
    options: BilinearAlsOptions,
}

impl BilinearAls {
    /// The Tucker model of `db`: read from the [`ModelCache`] when it holds
    /// a current one, otherwise built (≈ 0.4 s on the default template) and
    /// stored there.
    ///
    /// # Errors
    /// [`FitError::InvalidOptions`] for out-of-range options (checked here,
    /// before any face); [`FitError::DegenerateTemplate`] when the template
    /// cannot carry the model.
    pub fn try_new(db: Arc<TemplateDb>, options: &BilinearAlsOptions) -> Result<Self, FitError> {
        let key = ModelKey::new(MODEL_KIND, MODEL_VERSION, &db, &options.model);
        let model = model_cache::cached(
            &options.cache,
            MODEL_KIND,
            &key,
            &db,
            TuckerModel::is_finite,
            || TuckerModel::try_from_template(&db, &options.model).map_err(baseline_error),
        )?;
        let options = BilinearAlsOptions {
            fit: FitOptions {
                jaw_outline: options.jaw == Jaw::Outline,
                ..options.fit.clone()
            },
            ..options.clone()
        };
        options.fit.validate().map_err(baseline_error)?;
        Ok(Self { db, model, options })
    }

    /// The Tucker model.
    #[must_use]
    pub fn model(&self) -> &TuckerModel {
        &self.model
    }
}

baseline_fit_method!(BilinearAls, "bilinear");

impl BilinearAls {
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
        let details = BilinearDetails {
            ranks: [self.model.identity_rank(), self.model.expression_rank()],
            identity_coefficients: fit.identity_coefficients,
            expression_coefficients: fit.expression_coefficients,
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
            fitted_landmarks: fit.fitted_landmarks,
            // A derived Serialize of plain fields into a Value cannot fail.
            details: serde_json::to_value(details).unwrap_or_default(),
            stage: ("als", t0.elapsed().as_secs_f64() * 1e3),
        }
        .into_fit()
    }
}
