//! The fit result and the path list: the contract between search and regeneration.
//!
//! # Camera convention
//! The template head frame has +x towards the subject's left, +y up, +z out of
//! the face (glTF axes, face looking down +z). Image pixels have x right, y down.
//! The head pose is `R_head = Rz(roll) · Rx(pitch) · Ry(yaw)` (angles in the head
//! frame: yaw turns the face to the image's right for positive angles about +y,
//! pitch about +x, roll about +z). A model point X maps to pixels as
//!
//! ```text
//! pixel = scale · P · F · R_head · X + translation,   F = diag(1, −1, −1),  P = [I₂ 0]
//! ```
//!
//! so `image_from_head = [scale · (F R_head)_{0..2} | translation]` for a point in
//! the template frame, and a mesh posed as `R_head · X` (glTF camera axes: +y up,
//! +z toward the camera) projects with `scale · diag(1, −1) · [x y] + translation`.
//!
//! # Weights
//! `alpha` and `beta` weigh the **raw** template vertices `V_{i,e}` (head frame,
//! as stored in the `TemplateDb`, not pre-shape normalised): the fitted mesh is
//!
//! ```text
//! mesh = Σ_i Σ_e alpha[i] · beta[e] · V_{i,e}        (alpha, beta ≥ 0, each summing to 1)
//! ```
//!
//! (after the optional refinement, [`crate::Refine`], the weights still sum to 1
//! but may be negative: see [`Fit::refined`])
//!
//! and its 68 landmark vertices, posed and projected with `rotation`, `scale` and
//! `translation` as above, are `fitted_landmarks` (to rounding). The path search
//! works on these raw weights directly: a geodesic step of Eq. 10 between
//! pre-shapes is, up to translation and scale, a convex blend of the raw shapes,
//! so no conversion is needed (see `psks::regenerate`).
//!
//! # Determinism
//! The same template, options and landmarks give the same `Fit` bit for bit,
//! except `timings_ms`, which is wall-clock time.

use serde::{Deserialize, Serialize};

/// Version of the serialised [`Fit`]; bump on any incompatible change.
pub const FIT_FORMAT_VERSION: u32 = 1;

/// A search direction of PSKS.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Towards a candidate expression, identity blend kept.
    Expression,
    /// Towards a candidate identity, expression blend kept.
    Identity,
    /// A change of head pose.
    Rotation,
}

/// One accepted step of the path search (an entry of the path list).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathStep {
    /// Which direction the step went. An expression or identity step with
    /// candidate c and blend λ (see `psks::regenerate`) maps β ← (1 − λ)·β + λ·δ_c
    /// (or α likewise); a rotation step re-optimises the view direction.
    pub direction: Direction,
    /// The candidate expression or identity index (rotation: 0).
    pub candidate: usize,
    /// Geodesic parameter k of Eq. 10 (rotation: 0).
    pub k: f64,
    /// Geodesic angle θ between the start and the candidate (rotation: the angle turned, radians).
    pub theta: f64,
    /// Energy (Eq. 15) before the step.
    pub energy_before: f64,
    /// Energy after the step.
    pub energy_after: f64,
}

/// Head pose in degrees; see the module docs for the convention.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation about the head's +y axis, degrees.
    pub yaw_deg: f64,
    /// Rotation about the head's +x axis, degrees.
    pub pitch_deg: f64,
    /// Rotation about the head's +z axis, degrees.
    pub roll_deg: f64,
}

/// The result of one fit: the path list plus everything regeneration needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// [`FIT_FORMAT_VERSION`].
    pub version: u32,
    /// Template database name.
    pub template: String,
    /// Identity weights α (sum 1), one per template identity.
    pub alpha: Vec<f64>,
    /// Expression weights β (sum 1), one per template expression.
    pub beta: Vec<f64>,
    /// Identity names, parallel to `alpha`.
    pub identity_names: Vec<String>,
    /// Expression names, parallel to `beta`.
    pub expression_names: Vec<String>,
    /// Head pose.
    pub pose: Pose,
    /// `R_head` as a row-major 3×3 matrix (the same rotation as `pose`).
    pub rotation: [[f64; 3]; 3],
    /// Pixels per template unit (metre) of the scaled orthographic camera.
    pub scale: f64,
    /// Image position (pixels) of the template origin.
    pub translation: [f64; 2],
    /// The accepted steps, in order.
    pub path: Vec<PathStep>,
    /// Energy (Eq. 15 in the chosen DLM variant, radians) after the initial
    /// search and after every accepted step: `energy_history[k]` is
    /// `path[k].energy_before`, and `path[k].energy_after` is `energy_history[k + 1]`.
    /// When the optional refinement ([`crate::Refine`]) was kept, one more entry
    /// follows: the energy of the refined fit (which minimises the image residual,
    /// not Eq. 15, so it may be higher); see [`Fit::refined`].
    pub energy_history: Vec<f64>,
    /// Kendall distance (radians, full Procrustes in 2D, whatever the DLM variant)
    /// between the input landmarks and `fitted_landmarks`.
    pub kendall_error: f64,
    /// Mean landmark error in pixels / outer inter-ocular distance (36–45).
    pub nme: f64,
    /// The 68 fitted landmarks projected into the image, pixels.
    pub fitted_landmarks: Vec<[f64; 2]>,
    /// Wall-clock times of the stages, milliseconds.
    pub timings_ms: Timings,
}

impl Fit {
    /// True when the final refinement ([`crate::Refine`]) was run and kept: the
    /// weights are then affine (sum 1, possibly negative) rather than convex, and
    /// `energy_history` has `path.len() + 2` entries instead of `path.len() + 1`.
    #[must_use]
    pub fn refined(&self) -> bool {
        self.energy_history.len() == self.path.len() + 2
    }
}

/// Stage times of a fit, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// The initial search.
    pub initial_search: f64,
    /// The path search.
    pub path_search: f64,
    /// The optional final refinement ([`crate::Refine`]; 0 when off).
    #[serde(default)]
    pub refine: f64,
    /// Everything.
    pub total: f64,
}
