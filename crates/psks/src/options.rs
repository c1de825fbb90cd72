//! Options of a fit: which initial search, which DLM, the step and the grids.

use dlm::DlmVariant;
use model::FitError;
use std::fmt;
use std::str::FromStr;

/// How the initial DLM is found (Algorithm 3, step 4).
///
/// Serialised in snake case (`"paper"`, `"factored"`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum SearchKind {
    /// The paper's explicit DLM tensor: every template under every rotation of
    /// [`PsksOptions::rotation_grid`], projected, searched exhaustively.
    Paper,
    /// The factored search: per template the closed-form score on a coarse view
    /// grid, then Newton refinement of the best templates' view directions;
    /// roll and scale are analytic. The default: on the ground-truth benchmark it
    /// ties with the tensor in accuracy (median pose error 0.70° vs 0.74° at a
    /// 150 × 20 template, 0.5 % IOD noise) and is ~60× faster.
    #[default]
    Factored,
}

impl SearchKind {
    /// Both kinds.
    pub const ALL: [SearchKind; 2] = [SearchKind::Paper, SearchKind::Factored];

    /// The name used in files and on the command line.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            SearchKind::Paper => "paper",
            SearchKind::Factored => "factored",
        }
    }
}

impl fmt::Display for SearchKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing a [`SearchKind`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown search kind {0:?}: expected \"paper\" or \"factored\"")]
pub struct ParseSearchKindError(pub String);

impl FromStr for SearchKind {
    type Err = ParseSearchKindError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SearchKind::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| ParseSearchKindError(s.to_owned()))
    }
}

/// A grid of head rotations `Rz(roll) · Rx(pitch) · Ry(yaw)`, degrees; the
/// rotation axis of the paper's tensor (index order: yaw slowest, roll fastest).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RotationGrid {
    /// Yaw values, degrees.
    pub yaw_deg: Vec<f64>,
    /// Pitch values, degrees.
    pub pitch_deg: Vec<f64>,
    /// Roll values, degrees.
    pub roll_deg: Vec<f64>,
}

impl Default for RotationGrid {
    /// The paper's 125 rotations: each angle in {−30, −15, 0, 15, 30}°.
    fn default() -> Self {
        let g = vec![-30.0, -15.0, 0.0, 15.0, 30.0];
        Self {
            yaw_deg: g.clone(),
            pitch_deg: g.clone(),
            roll_deg: g,
        }
    }
}

impl RotationGrid {
    /// Number of rotations.
    #[must_use]
    pub fn len(&self) -> usize {
        self.yaw_deg.len() * self.pitch_deg.len() * self.roll_deg.len()
    }

    /// True when the grid has no rotation.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The (yaw, pitch, roll) in degrees of rotation `index`.
    ///
    /// # Panics
    /// When `index ≥ len()`.
    #[must_use]
    pub fn angles(&self, index: usize) -> (f64, f64, f64) {
        assert!(
            index < self.len(),
            "rotation {index} out of a grid of {}",
            self.len()
        );
        let (np, nr) = (self.pitch_deg.len(), self.roll_deg.len());
        (
            self.yaw_deg[index / (np * nr)],
            self.pitch_deg[(index / nr) % np],
            self.roll_deg[index % nr],
        )
    }
}

/// A coarse grid of view directions for the factored search, degrees
/// (the view of yaw y, pitch p, any roll).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ViewGrid {
    /// Yaw values, degrees.
    pub yaw_deg: Vec<f64>,
    /// Pitch values, degrees.
    pub pitch_deg: Vec<f64>,
}

impl Default for ViewGrid {
    /// Yaw −90…90° and pitch −60…60° in 30° steps (35 views).
    fn default() -> Self {
        Self {
            yaw_deg: vec![-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0],
            pitch_deg: vec![-60.0, -30.0, 0.0, 30.0, 60.0],
        }
    }
}

/// The optional final refinement of a fit (after the path search): affine
/// identity and expression weights with a ridge prior toward the PSKS solution.
///
/// With the pose fixed — camera rows `q₁, q₂` (rows 0, 1 of `F · R_head`), scale
/// `s` — the projected landmarks are linear in α for fixed β:
///
/// ```text
/// p_j(α) = s · Q · Σ_i α_i Y_{i,j} + t,      Y_i = Σ_e β_e X_{i,e}   (raw head frame)
/// ```
///
/// Each round solves, with the translation eliminated (landmarks and columns
/// centred),
///
/// ```text
/// min_α Σ_j ‖p_j(α) − x_j‖² + λ ‖α − α₀‖²   subject to Σ_i α_i = 1
/// ```
///
/// (α may go negative: the face may lie outside the convex hull of the template
/// identities), by the KKT system of the normal equations `N = AᵀA + λI` with a
/// Lagrange multiplier for the constraint; then the same for β with α fixed;
/// then the view is re-searched for the new shape (as after every path step),
/// and roll, scale and translation re-fitted in closed form. λ is relative:
/// `λ = ridge · Σ_n ‖a_n − ā‖² / n` (n weights, `a_n` the centred projected
/// candidates, ā their mean: the trace of the normal matrix on the constraint
/// plane `Σ w = 1`), so one value works across templates and image scales. α₀, β₀ are the path search's weights. The refined fit is kept
/// only when its NME is lower than the path search's.
///
/// Off by default, on with `enabled` (the defaults of the other fields, ridge 0.1
/// and 2 rounds, are the measured best). Measured on the ground-truth benchmark (held-out
/// identities, 150 × 20 template, 0.5 % IOD noise, 200 faces) it lowers the
/// median pose error from 0.70° to 0.57° (p90 1.45° → 1.27°) and the NME from
/// 0.0078 to 0.0059 (three seeds agree); on the default template with 10
/// identities held out, pose 1.81° → 1.75° (p90 4.28° → 4.16°), NME 0.0134 →
/// 0.0065. It costs ~1.6–2.7 ms per fit, more than the rest of the fit: that
/// would break kfm's 2 ms budget per fit, so it is the user's choice (`kfm fit
/// --refine`) until it is faster. Smaller ridges fit the landmarks still
/// closer but follow the noise: at 2 % noise ridge 0.003 drops expression top-1
/// from 89.5 % to 61 %, while 0.1 keeps it (89 %).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Refine {
    /// Run the refinement. Default off.
    pub enabled: bool,
    /// Relative ridge weight (> 0), see the type docs.
    pub ridge: f64,
    /// Alternations α → β → pose (≥ 1).
    pub rounds: usize,
}

impl Default for Refine {
    fn default() -> Self {
        Self {
            enabled: false,
            ridge: 0.1,
            rounds: 2,
        }
    }
}

/// Options of a PSKS fit. `PsksOptions::default()` is the measured best
/// configuration (the refinement off: `fit::Method::PsksRefine` turns it on).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct PsksOptions {
    /// The initial search.
    pub search: SearchKind,
    /// The DLM construction the energy uses. Default [`DlmVariant::Kendall`]:
    /// on the ground-truth benchmark (0.5 % IOD noise) it gives 40 % lower pose
    /// error (0.70° vs 1.23° median) and ~20 % lower NME than the paper's
    /// nose-frame DLM.
    pub dlm: DlmVariant,
    /// Geodesic step k of Eq. 10, in (0, 1]; the paper's 0.1.
    pub step: f64,
    /// How many times k is halved when no direction lowers the energy any more
    /// (0: the paper's fixed step). Default 1: on the ground-truth benchmark one
    /// halving lowers the Kendall error by ~2 % and the p90 pose error by ~0.1°;
    /// more halvings gain little more and cost ~3× the path-search time.
    pub step_halvings: usize,
    /// At most this many accepted steps in the path search.
    pub max_iterations: usize,
    /// A step is kept only when it lowers the energy by more than this (radians).
    pub tolerance: f64,
    /// The rotations of the explicit tensor ([`SearchKind::Paper`]).
    pub rotation_grid: RotationGrid,
    /// The coarse views of the factored search ([`SearchKind::Factored`]).
    pub view_grid: ViewGrid,
    /// The factored search refines the view of this many best templates.
    pub refine_top: usize,
    /// Refine the view continuously after every accepted step of the path search.
    pub refine_rotation: bool,
    /// The final refinement with affine weights (default off; ridge 0.1, 2 rounds).
    pub refine: Refine,
}

impl Default for PsksOptions {
    fn default() -> Self {
        Self {
            search: SearchKind::default(),
            dlm: DlmVariant::Kendall,
            step: 0.1,
            step_halvings: 1,
            max_iterations: 2000,
            tolerance: 1e-12,
            rotation_grid: RotationGrid::default(),
            view_grid: ViewGrid::default(),
            refine_top: 16,
            refine_rotation: true,
            refine: Refine::default(),
        }
    }
}

impl PsksOptions {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`FitError::InvalidOptions`] naming the option.
    pub fn validate(&self) -> Result<(), FitError> {
        let bad = |m: &str| Err(FitError::InvalidOptions(m.to_owned()));
        if !(self.step > 0.0 && self.step <= 1.0) {
            return bad("step must be in (0, 1]");
        }
        if !(self.tolerance >= 0.0 && self.tolerance.is_finite()) {
            return bad("tolerance must be finite and ≥ 0");
        }
        if self.search == SearchKind::Paper && self.rotation_grid.is_empty() {
            return bad("rotation_grid is empty");
        }
        if self.search == SearchKind::Factored
            && (self.view_grid.yaw_deg.is_empty() || self.view_grid.pitch_deg.is_empty())
        {
            return bad("view_grid is empty");
        }
        let grid = [
            &self.rotation_grid.yaw_deg,
            &self.rotation_grid.pitch_deg,
            &self.rotation_grid.roll_deg,
        ];
        let views = [&self.view_grid.yaw_deg, &self.view_grid.pitch_deg];
        if grid
            .iter()
            .chain(views.iter())
            .any(|g| g.iter().any(|a| !a.is_finite()))
        {
            return bad("grid angles must be finite");
        }
        if self.view_grid.pitch_deg.iter().any(|p| p.abs() >= 90.0) {
            return bad("view_grid pitch must be inside (−90°, 90°)");
        }
        if self.refine.enabled && !(self.refine.ridge > 0.0 && self.refine.ridge.is_finite()) {
            return bad("refine.ridge must be finite and > 0");
        }
        if self.refine.enabled && self.refine.rounds == 0 {
            return bad("refine.rounds must be ≥ 1");
        }
        if self.refine_top == 0 {
            return bad("refine_top must be ≥ 1");
        }
        Ok(())
    }
}
