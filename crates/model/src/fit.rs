//! The fit result: the contract between fitting methods and writers.
//!
//! # Weights
//! `identity_weights` α and `expression_weights` β weigh the **raw** model
//! vertices `V_{i,e}` (head frame, as the [`crate::FaceModel`] stores them):
//! the fitted mesh is
//!
//! ```text
//! mesh = Σ_i Σ_e α_i · β_e · V_{i,e}
//! ```
//!
//! with any real weights (PSKS's path search keeps them convex, its refinement
//! makes them affine; other methods may do neither). Its 68 landmark vertices,
//! posed and projected with the [`Camera`], are `fitted_landmarks` (to rounding).
//!
//! # Determinism
//! A method given the same model, options and landmarks returns the same `Fit`
//! bit for bit, except `timings_ms`, which is wall-clock time.

use crate::{Camera, Pose};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Version of the serialised [`Fit`]; bumped on any incompatible change.
///
/// 2: the method-neutral fit (`method`, `identity_weights`,
/// `expression_weights`, `camera`, `details`); 1 was PSKS's own `Fit`.
pub const FIT_FORMAT_VERSION: u32 = 2;

/// The result of one fit, whatever the method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// [`FIT_FORMAT_VERSION`].
    pub version: u32,
    /// The method that made it (`fit::Method`'s name, e.g. `psks`).
    pub method: String,
    /// Face model (template database) name.
    pub template: String,
    /// Identity weights α, one per model identity (any real values).
    pub identity_weights: Vec<f64>,
    /// Expression weights β, one per model expression (any real values).
    pub expression_weights: Vec<f64>,
    /// Identity names, parallel to `identity_weights` (empty: not recorded).
    pub identity_names: Vec<String>,
    /// Expression names, parallel to `expression_weights` (empty: not recorded).
    pub expression_names: Vec<String>,
    /// The camera: `R_head`, scale, translation, optional perspective.
    pub camera: Camera,
    /// Head pose in degrees: the same rotation as `camera.rotation`.
    pub pose: Pose,
    /// The 68 fitted landmarks projected into the image, pixels.
    pub fitted_landmarks: Vec<[f64; 2]>,
    /// Kendall distance (radians, full Procrustes in 2D) between the input
    /// landmarks and `fitted_landmarks` ([`crate::metrics::kendall_error`]).
    pub kendall_error: f64,
    /// Mean landmark error in pixels / outer inter-ocular distance (36–45)
    /// ([`crate::metrics::normalised_mean_error`]).
    pub nme: f64,
    /// Wall-clock times, milliseconds.
    pub timings_ms: Timings,
    /// Method-specific details (PSKS: `psks::PsksDetails` — the path list,
    /// the energy history and whether the refinement was kept), plus
    /// `face_likeness`, the verdict of `fit::Fitter::fit` (`fit::verdict`:
    /// whether the points look like a face), and `warnings`, a list of
    /// strings, when the fit has any (`fit::warnings`: mirrored points,
    /// points that are not a face, a photo that disagrees).
    #[serde(default)]
    pub details: serde_json::Value,
}

impl Fit {
    /// Projects an unposed head-frame point with the fit's camera.
    #[must_use]
    pub fn project(&self, x: [f64; 3]) -> [f64; 2] {
        self.camera.project_head(x)
    }
}

/// Wall-clock times of a fit, milliseconds: the total and the method's stages
/// (PSKS: `initial_search`, `path_search`, `refine`), serialised flat
/// (`{"total": …, "initial_search": …}`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// The whole fit.
    pub total: f64,
    /// Per stage, by name.
    #[serde(flatten)]
    pub stages: BTreeMap<String, f64>,
}
