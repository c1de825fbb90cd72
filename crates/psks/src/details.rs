//! What a PSKS fit records beyond the method-neutral [`model::Fit`]: the path
//! list, the energy history and whether the refinement was kept, stored in
//! `Fit::details` as [`PsksDetails`].

use crate::options::SearchKind;
use dlm::DlmVariant;
use serde::{Deserialize, Serialize};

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
    /// candidate c and blend λ maps β ← (1 − λ)·β + λ·δ_c (or α likewise; see
    /// the `path` module docs); a rotation step re-optimises the view direction.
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

/// The method-specific part of a PSKS fit (`Fit::details`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PsksDetails {
    /// The initial search used.
    pub search: SearchKind,
    /// The DLM variant of the energy.
    pub dlm: DlmVariant,
    /// The accepted steps, in order.
    pub path: Vec<PathStep>,
    /// Energy (Eq. 15 in the chosen DLM variant, radians) after the initial
    /// search and after every accepted step: `energy_history[k]` is
    /// `path[k].energy_before`, and `path[k].energy_after` is `energy_history[k + 1]`.
    /// When the refinement was kept (`refined`), one more entry follows: the
    /// energy of the refined fit (which minimises the image residual, not
    /// Eq. 15, so it may be higher).
    pub energy_history: Vec<f64>,
    /// True when the final refinement ([`crate::Refine`]) ran and was kept:
    /// the weights are then affine (sum 1, possibly negative) rather than convex.
    pub refined: bool,
}

impl PsksDetails {
    /// The PSKS details of a fit.
    ///
    /// # Errors
    /// The serde error when `fit.details` is not a PSKS record (another
    /// method's fit, or an edited report).
    pub fn of(fit: &model::Fit) -> Result<Self, serde_json::Error> {
        Self::deserialize(&fit.details)
    }
}
