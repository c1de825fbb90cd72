//! The fit: joint Levenberg–Marquardt over the camera, the identity
//! coefficients and the expression weights, with the jaw outline re-picked
//! at every pose.
//!
//! # Energy
//! For image landmarks `b_j` (pixels), model landmarks `X_j(a, β)` at the
//! current correspondences and camera π,
//!
//! ```text
//! E(a, β, π) = Σ_j ‖b_j − π(X_j(a, β))‖² + λ_a ‖a‖² + λ_β ‖β_{1..} − β⁰_{1..}‖²,
//! λ_a = w_a · n · σ²,   λ_β = w_β · E · σ²,   σ = noise_iod · IOD(b),
//! ```
//!
//! the MAP energy of Gaussian landmark noise σ with the template's own prior:
//! over the template, a has covariance `I/n` (see [`crate::basis`]) and a
//! one-hot β has per-coordinate variance ≈ `1/E`. `β₀ = 1 − Σ_{e≥1} β_e`, so
//! the expression weights sum to 1; the expression prior is centred on the
//! initial weights β⁰ ([`FitOptions::expression_prior_initial`], e.g. the
//! template expression PSKS's initial search found) or on the neutral face;
//! with [`FitOptions::expression_nonnegative`] the `β_{e≥1}` are kept ≥ 0
//! (bounded steps, below).
//!
//! # One iteration
//! 1. jaw outline: re-pick the jaw correspondences at the pose ([`crate::contour`]);
//! 2. the 136 × (6 or 7 + r + E − 1) Jacobian of the residuals in the pose
//!    (`ω`, then `s, t` or `T`, then `log f` or κ when free, see
//!    [`crate::camera`]), `a` and `β_{1..}`: the
//!    shape columns are `J_j Y_k` and `J_j (Z_e − Z_0)` with `J_j = ∂π/∂X` at
//!    the current shape, `Y_k = Σ_e β_e H_{k,e}` and `Z_e = V̄_e + Σ_k a_k H_{k,e}`
//!    at the 68 current rows only;
//! 3. the damped normal equations `(JᵀJ + Λ + μ·diag) δ = Jᵀr − Λ(θ − θ⁰)`
//!    (one Cholesky factorisation) with the bounds `β_e + δ_e ≥ 0`: weights
//!    on their bound that the gradient pushes below it leave the system,
//!    and weights the step would take below 0 are fixed on it and the rest
//!    re-solved with the same factor (`bounded_step`); the step is accepted
//!    when the energy falls (μ follows Nielsen's gain-ratio rule) and retried
//!    with a ten times larger μ otherwise.
//!
//! The loop starts from one Gauss–Newton pose update of the initial state
//! (after the in-plane rotation, scale and translation are fitted in closed
//! form when not given) and ends with an outline pick and a pose step.

use crate::BilinearError;
use crate::basis::{BilinearModel, check_weights};
use crate::camera::{
    Camera, CameraModel, InverseDepth, Projection, perspective_from, refine_pose_weighted,
    similarity_init,
};
use crate::contour::JAW_POINTS;
use dlm::LANDMARK_COUNT;
use nalgebra::{DMatrix, DVector, Rotation3};

const K: usize = LANDMARK_COUNT;

/// Options of [`BilinearModel::fit`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct FitOptions {
    /// Levenberg–Marquardt iterations (each: outline pick, one damped joint
    /// step). 8 by default, with [`Self::stop`] 1e-5: a fit stopped at 4 and
    /// 1e-3 ended short of its minimum along the flat valley of pose and
    /// inverse depth, so moving every landmark by half a pixel turned 24 of
    /// the cross-model set's 300 fixed-jaw faces by more than 0.3° (up to
    /// 2.3°); 8 and 1e-5 leave 1 (0.43°), and 2 of the anny hold-out's 300
    /// (seed 7; 3 before), with every median within 0.04° and 0.01 points
    /// on both sources (docs/crossmodel.md), for about a quarter more time.
    pub iterations: usize,
    /// Gauss–Newton steps of the pose alone before the joint iterations.
    pub camera_steps: usize,
    /// The fit stops when a step lowers the energy by less than this
    /// fraction, or would by its quadratic model when it is rejected (see
    /// [`Self::iterations`]).
    pub stop: f64,
    /// The landmark noise σ the priors assume, as a fraction of the
    /// inter-ocular distance of the input (detector noise plus model misfit).
    pub noise_iod: f64,
    /// `w_a`: weight of the identity prior (1 = the template's own covariance).
    /// 3 by default: the landmarks' real misfit (detector noise plus what the
    /// model cannot follow) is larger than `noise_iod` says. On hold-out
    /// seeds 7 and 11 (`kfm eval holdout`), weights 0.5, 1, 2, 3, 4, 8, 16
    /// and 32 were tried, and 2, 3, 4 and 6 with the other defaults: 3 had
    /// the lowest 3D landmark error or within 0.03 points (seed 7, fixed
    /// jaw: 2.23 % at 1, 2.09 % at 3), with the NME unchanged; from 4 up the
    /// NME rises. 2.5 since the cross-model set (with [`Self::expression_prior`]
    /// 8; see there).
    pub identity_prior: f64,
    /// `w_β`: weight of the expression prior. 8 by default, with
    /// [`Self::identity_prior`] 2.5, chosen on the cross-model set (`kfm
    /// eval crossmodel`, Surrey Face Model faces; identity 1.5–3 ×
    /// expression 3–12 tried): another model's faces are fitted with
    /// expressions where their identity differs from the template's (its
    /// neutral faces got a median 1.8 expression weight), and those
    /// expressions turn the face. Against 3 and 3 the reported pose there
    /// fell 5.60 / 5.31 / 5.01 / 4.71° → 5.12 / 4.89 / 4.57 / 4.48° (fixed,
    /// silhouette × |yaw| ≤ / > 30°) and the calibration spread 3.55 →
    /// 3.41°. Confirmed on the anny hold-out's seeds 2019, 7, 11 and 23:
    /// every cell within 0.14° of pose and 0.1 points of 3D error of the
    /// defaults before the cross-model work (2 and 8 did better on the
    /// cross-model set, 4.92 / 4.57 / 4.37 / 4.40°, but cost seed 2019
    /// 0.23° at |yaw| ≤ 30°, fixed jaw); docs/crossmodel.md. Earlier, on the
    /// hold-out alone: 1, 3, 6 and 12 tried, 3 best or within 0.02 points.
    pub expression_prior: f64,
    /// `g`: the identity prior's variance along the depth mode, as a multiple
    /// of the template's own (`crate::prior`): above 1 the fit may deepen or
    /// flatten the face more cheaply than the template's identities vary.
    /// 4 by default, with [`Self::jaw_robust_scale`] 4, chosen on the
    /// cross-model set (`kfm eval crossmodel`; g 1, 2, 4, 8, 16, 50 × c 2,
    /// 3, 4, 6) among the pairs that keep every anny hold-out cell (seeds
    /// 2019, 7, 11, 23) within 0.2° of pose of the defaults before: the
    /// reported pose fell 5.12 / 4.89 / 4.57 / 4.48° → 4.43 / 3.90 / 3.96 /
    /// 3.86° (fixed, silhouette × |yaw| ≤ / > 30°). g 8 with c 3 did better
    /// there (4.30 / 3.84 / 3.87 / 3.68°) but cost seed 2019 0.25° at
    /// |yaw| ≤ 30°, fixed jaw; docs/crossmodel.md.
    pub depth_mode_variance: f64,
    /// Keep the expression weights `β_{e≥1}` non-negative.
    pub expression_nonnegative: bool,
    /// Centre the expression prior on the initial β instead of the neutral
    /// face. Off by default: a face's expression is rarely one of the
    /// template's, and centring on the one PSKS found held the fit near it
    /// (hold-out seeds 7 and 11, identity prior 3: 3D error 2.09 → 1.98 % and
    /// 2.04 → 2.01 %, fixed jaw; lower pose errors). The tracker centres each
    /// frame on the previous one.
    pub expression_prior_initial: bool,
    /// Re-pick the jaw correspondences on the outline at each pose (needs a
    /// model built with [`crate::BasisOptions::jaw_outline`]); off for landmark
    /// sets whose jaw points are fixed vertices.
    pub jaw_outline: bool,
    /// How a jaw point's correspondence is picked on the side turned away.
    pub jaw_pick: JawPick,
    /// `w_o ∈ [0, 1]`: weight of the residual of a jaw point whose
    /// correspondence left its fixed vertex for a strip candidate (on the
    /// outline), i.e. the noise σ/w_o: where on the cheek's silhouette a
    /// detector puts the point is less certain than a skin point, and the
    /// strip's discrete candidates only approximate the silhouette. Points on
    /// their fixed vertex keep weight 1, so fixed-vertex input is fitted as
    /// before. 0.6 by default: on hold-out seeds 7 and 11 (the default
    /// strips; means of the two seeds' medians) the 3D error with the jaw on
    /// the outline is 2.17 % at 1, 2.13 % at 0.8, and flat from 0.6 down to
    /// 0 (2.05–2.08 %; the larger pose error at |yaw| > 30°, outline, 2.64°
    /// at 1 and 2.3–2.5° there), the fixed-jaw cells within 0.01 points. On
    /// a real detector's outline (`examples/camera.json`, yaw 34°) lower
    /// weights turn the fitted yaw from 33.2° (1) to 32.4° (0.6) and 31.3°
    /// (0.3), and the baked far cheek moves off the photo's (its difference
    /// from the near cheek, `tests/bake_examples.rs`, 9.0 levels at 1, 9.5 at
    /// 0.6, 11.1 at 0.4 and 0.3): so the largest weight on the plateau.
    /// Confirmed on seeds 23 and 2019 (see docs/measurements.md).
    pub outline_weight: f64,
    /// `c`: the jaw points 0–16 enter the energy through Cauchy's robust
    /// loss `c²σ² log(1 + r²/(c²σ²))` instead of `r²` (fitted by
    /// iteratively reweighted steps), so a jaw point more than `c·σ` off
    /// the model weighs less. Where detectors and face models put the jaw
    /// differs most between models (the outline's points are spaced along
    /// it by convention, not anatomy), and on another model's faces the
    /// plain least squares let the jaw turn the face. First 6, chosen on
    /// the anny hold-out (seeds 7 and 11; 4, 6 and 8 tried: 6 had the
    /// lowest pose and 3D medians, also against none) and confirmed on the
    /// cross-model set (`kfm eval crossmodel`: pose at |yaw| > 30° 8.7° →
    /// 5.2° with the fixed jaw, 6.4° → 4.8° on the silhouette). 4 since the
    /// depth mode ([`Self::depth_mode_variance`], chosen with it): with a
    /// face free to deepen, a tighter jaw turns it less on the cross-model
    /// set (pose with g 4: 4.73 / 4.34 / 4.28 / 4.45° at c 6, 4.43 / 3.90 /
    /// 3.96 / 3.86° at 4), within 0.13° on the hold-out; see
    /// docs/crossmodel.md. `None`: plain least squares.
    pub jaw_robust_scale: Option<f64>,
    /// `w_f`: weight of the prior on log f around its start for
    /// [`CameraModel::PerspectiveJoint`] (`λ_f = w_f·σ²`, σ(log f) = 1/√w_f).
    pub focal_prior: f64,
    /// `w_κ`: weight of the prior on the inverse depth κ (per metre) of
    /// [`CameraModel::InverseDepth`], `λ_κ = w_κ·σ²` (σ(κ) = 1/√w_κ per
    /// metre). 4 was chosen on hold-out seed 7 among 1/16, 1/4, 1, 4, 11 and
    /// 44: weaker priors raise the pose error at |yaw| > 30° with the jaw on
    /// the outline (3.26° at 4, 3.57° at 1), stronger ones everywhere else.
    pub inverse_depth_prior: f64,
    /// The camera.
    pub camera: CameraModel,
}

/// How [`FitOptions::jaw_outline`] picks a jaw point's vertex among its strip
/// on the side turned away from the camera (see [`crate::contour`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JawPick {
    /// The candidate projecting furthest out (the silhouette of the strip;
    /// eos's contour fitting).
    Outermost,
    /// The candidate projecting nearest to the observed point: follows the
    /// outline when the detector reports it and stays on the fixed vertex
    /// when the landmarks are fixed points (the default: on the hold-out
    /// benchmark's fixed-jaw faces at |yaw| > 30° it keeps the pose error at
    /// 1.75° where the outermost pick gives 4.56°).
    #[default]
    Nearest,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            iterations: 8,
            camera_steps: 3,
            stop: 1e-5,
            noise_iod: 0.01,
            identity_prior: 2.5,
            expression_prior: 8.0,
            depth_mode_variance: 4.0,
            expression_nonnegative: true,
            expression_prior_initial: false,
            jaw_outline: true,
            jaw_pick: JawPick::Nearest,
            outline_weight: 0.6,
            jaw_robust_scale: Some(4.0),
            focal_prior: 1.0,
            inverse_depth_prior: 4.0,
            camera: CameraModel::Orthographic,
        }
    }
}

impl FitOptions {
    pub(crate) fn validate(&self) -> Result<(), BilinearError> {
        let bad = |m: String| Err(BilinearError::InvalidFitOptions(m));
        if self.iterations == 0 {
            return bad("iterations must be ≥ 1".into());
        }
        for (name, v) in [
            ("noise_iod", self.noise_iod),
            ("identity_prior", self.identity_prior),
            ("expression_prior", self.expression_prior),
            ("focal_prior", self.focal_prior),
            ("inverse_depth_prior", self.inverse_depth_prior),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(format!("{name} = {v} must be finite and ≥ 0"));
            }
        }
        let g = self.depth_mode_variance;
        if !(g > 0.0 && g.is_finite()) {
            return bad(format!(
                "depth_mode_variance = {g} must be positive and finite"
            ));
        }
        if let Some(c) = self.jaw_robust_scale {
            if !(c > 0.0 && c.is_finite()) {
                return bad(format!(
                    "jaw_robust_scale = {c} must be positive and finite"
                ));
            }
        }
        if !(self.stop > 0.0 && self.stop < 1.0) {
            return bad(format!("stop = {} must lie in (0, 1)", self.stop));
        }
        if !(0.0..=1.0).contains(&self.outline_weight) {
            return bad(format!(
                "outline_weight = {} must lie in [0, 1]",
                self.outline_weight
            ));
        }
        let point_ok = |c: [f64; 2]| c.iter().all(|v| v.is_finite());
        match self.camera {
            CameraModel::Orthographic => {}
            CameraModel::Perspective {
                focal_px,
                principal_point,
            } => {
                if !(focal_px > 0.0 && focal_px.is_finite()) {
                    return bad(format!("focal length {focal_px} px must be positive"));
                }
                if !point_ok(principal_point) {
                    return bad(format!("principal point {principal_point:?} is not finite"));
                }
            }
            CameraModel::PerspectiveEstimated { principal_point }
            | CameraModel::InverseDepth { principal_point } => {
                if !point_ok(principal_point) {
                    return bad(format!("principal point {principal_point:?} is not finite"));
                }
            }
            CameraModel::PerspectiveJoint {
                principal_point,
                distance_iod,
            } => {
                if !point_ok(principal_point) {
                    return bad(format!("principal point {principal_point:?} is not finite"));
                }
                if !(distance_iod > 0.0 && distance_iod.is_finite()) {
                    return bad(format!(
                        "starting distance {distance_iod} IOD must be positive"
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Where the fit starts: weights over the template (e.g. a template face
/// found by PSKS's initial search, one-hot, or a PSKS fit) and a head rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct InitialState {
    /// Identity weights α, one per template identity (projected onto the
    /// model's identity modes).
    pub identity_weights: Vec<f64>,
    /// Expression weights β, one per template expression (normalised to sum 1).
    pub expression_weights: Vec<f64>,
    /// The head rotation `R_head` (a rotation without roll is fine: the
    /// in-plane part is fitted first).
    pub rotation: Rotation3<f64>,
    /// Scale (pixels per metre) and translation (pixels) of the orthographic
    /// camera, when known; otherwise fitted with the in-plane rotation.
    pub scale_translation: Option<(f64, [f64; 2])>,
}

impl InitialState {
    /// Template face (identity, expression) under `rotation`.
    #[must_use]
    pub fn template_face(
        model: &BilinearModel,
        identity: usize,
        expression: usize,
        rotation: Rotation3<f64>,
    ) -> Self {
        let one_hot = |n: usize, k: usize| (0..n).map(|i| f64::from(u8::from(i == k))).collect();
        Self {
            identity_weights: one_hot(model.identity_count(), identity),
            expression_weights: one_hot(model.expression_count(), expression),
            rotation,
            scale_translation: None,
        }
    }
}

/// The result of [`BilinearModel::fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct BilinearFit {
    /// Identity coefficients a (r values, see [`crate::basis`]).
    pub identity_coefficients: Vec<f64>,
    /// Identity weights `α = 1/n + U_r a` over the template identities (sum 1, any sign).
    pub identity_weights: Vec<f64>,
    /// Expression weights β over the template expressions (sum 1).
    pub expression_weights: Vec<f64>,
    /// The camera.
    pub camera: Camera,
    /// The 68 model landmarks projected, pixels.
    pub fitted_landmarks: Vec<[f64; 2]>,
    /// The 68 model landmarks in the head frame (at the jaw correspondences used).
    pub landmarks_3d: Vec<[f64; 3]>,
    /// The template vertex each jaw point 0–16 corresponds to at the fitted pose.
    pub jaw_vertices: Vec<u32>,
    /// Mean landmark error / outer inter-ocular distance (36–45) of the input.
    pub nme: f64,
    /// Root-mean-square landmark residual, pixels, after the initial camera and
    /// after each iteration.
    pub rms_history: Vec<f64>,
    /// The energy `E(a, β, π)` of the module docs at the result (pixels²):
    /// what two fits of the same landmarks from different starts compare.
    pub energy: f64,
}

impl BilinearFit {
    /// For a weak-perspective fit, `−½ ∂E/∂κ` at κ = 0 of its landmark energy
    /// in the inverse-depth camera about the principal point c
    /// ([`InverseDepth`]: `∂p/∂κ = (p − c)·Y_z` there), `Σ_j (b_j − p_j)·(p_j − c)·Y_{z,j}`:
    /// positive when moving into perspective lowers the energy, ≤ 0 when the
    /// fit is stationary for κ on its bound (the other parameters are at
    /// their optimum, so this partial derivative is the reduced one). 0 for
    /// a perspective fit.
    #[must_use]
    pub fn inverse_depth_descent(&self, points: &[[f64; 2]; K], c: [f64; 2]) -> f64 {
        if !matches!(
            self.camera.projection,
            Projection::ScaledOrthographic { .. }
        ) {
            return 0.0;
        }
        self.landmarks_3d
            .iter()
            .zip(&self.fitted_landmarks)
            .zip(points)
            .map(|((x, p), b)| {
                let yz = (self.camera.rotation * nalgebra::Vector3::from(*x)).z;
                ((b[0] - p[0]) * (p[0] - c[0]) + (b[1] - p[1]) * (p[1] - c[1])) * yz
            })
            .sum()
    }
}

/// Scratch state of one fit.
struct State<'m> {
    model: &'m BilinearModel,
    a: Vec<f64>,
    beta: Vec<f64>,
    camera: Camera,
    corr: [usize; K],
    /// The model at all rows.
    x: Vec<f64>,
}

impl State<'_> {
    fn point(&self, r: usize) -> [f64; 3] {
        [self.x[3 * r], self.x[3 * r + 1], self.x[3 * r + 2]]
    }
    fn current(&self) -> Vec<[f64; 3]> {
        self.corr.iter().map(|&r| self.point(r)).collect()
    }
    fn camera_step(&mut self, points: &[[f64; 2]; K], steps: usize, w: &[f64; K]) {
        let x = self.current();
        refine_pose_weighted(&mut self.camera, &x, points, w, steps);
    }
    fn weights(&self, outline_weight: f64) -> [f64; K] {
        residual_weights(&self.corr, outline_weight)
    }
    /// [`State::weights`] times the jaw points' robust (Cauchy) factors at
    /// the current residuals ([`FitOptions::jaw_robust_scale`]): the
    /// weights of one iteratively reweighted step.
    fn robust_weights(
        &self,
        points: &[[f64; 2]; K],
        options: &FitOptions,
        sigma2: f64,
    ) -> [f64; K] {
        reweighted(&self.corr, options, sigma2, |j| self.residual2(points, j))
    }
    fn residual2(&self, points: &[[f64; 2]; K], j: usize) -> f64 {
        let p = self.camera.project(self.point(self.corr[j]));
        (p[0] - points[j][0]).powi(2) + (p[1] - points[j][1]).powi(2)
    }
    /// The landmark term of the energy: `Σ w_j² ρ(r_j)` with `ρ(r) = r²`,
    /// for the jaw points with [`FitOptions::jaw_robust_scale`] Cauchy's
    /// `ρ(r) = c²σ² log(1 + r²/(c²σ²))`.
    fn landmark_energy(&self, points: &[[f64; 2]; K], options: &FitOptions, sigma2: f64) -> f64 {
        let w = self.weights(options.outline_weight);
        (0..K)
            .map(|j| {
                let r2 = self.residual2(points, j);
                let rho = match options.jaw_robust_scale {
                    Some(c) if j < JAW_POINTS => {
                        let c2 = c * c * sigma2;
                        c2 * (r2 / c2).ln_1p()
                    }
                    _ => r2,
                };
                w[j] * w[j] * rho
            })
            .sum()
    }
    /// The model at every row.
    fn refresh_all(&mut self) {
        self.model
            .evaluate_rows(&self.model.full_view(), &self.a, &self.beta, &mut self.x);
    }
    /// The model at the rows the fit reads at the current camera: the 68
    /// landmark rows, the strips on the side turned away (the next pick's
    /// candidates, [`crate::contour::turned_away`]) and the strips holding
    /// a correspondence. The other strips keep older values, which nothing
    /// reads before their side turns away and this runs at that camera.
    fn refresh(&mut self) {
        let (model, view) = (self.model, self.model.full_view());
        model.evaluate_rows(&view, &self.a, &self.beta, &mut self.x[..3 * K]);
        let view_x = self.camera.view_direction().x;
        // Strips' candidate rows are consecutive (and consecutive strips
        // adjoin): one evaluation per run of strips read.
        let mut run: Option<std::ops::Range<usize>> = None;
        let flush = |run: &mut Option<std::ops::Range<usize>>, x: &mut [f64]| {
            if let Some(rows) = run.take() {
                let out = &mut x[3 * rows.start..3 * rows.end];
                model.evaluate_row_range(&view, &self.a, &self.beta, rows, out);
            }
        };
        for (j, strip) in model.strips[..JAW_POINTS].iter().enumerate() {
            let (Some(&first), Some(&last)) = (strip.get(1), strip.last()) else {
                continue;
            };
            if crate::contour::turned_away(self.x[3 * strip[0]], view_x) || self.corr[j] != j {
                match &mut run {
                    Some(rows) if rows.end == first => rows.end = last + 1,
                    _ => {
                        flush(&mut run, &mut self.x);
                        run = Some(first..last + 1);
                    }
                }
            }
        }
        flush(&mut run, &mut self.x);
    }
    fn rms(&self, points: &[[f64; 2]; K]) -> f64 {
        let s: f64 = self
            .corr
            .iter()
            .zip(points)
            .map(|(&r, b)| {
                let p = self.camera.project(self.point(r));
                (p[0] - b[0]).powi(2) + (p[1] - b[1]).powi(2)
            })
            .sum();
        (s / K as f64).sqrt()
    }
    fn pick_jaw(&mut self, on: bool, margin: f64, observed: Option<&[[f64; 2]]>) {
        if !on {
            return;
        }
        let camera = self.camera;
        let view_x = camera.view_direction().x;
        let strips = &self.model.strips[..JAW_POINTS];
        crate::contour::select(
            strips,
            &self.x,
            &|p| camera.project(p),
            view_x,
            margin,
            observed,
            &mut self.corr,
        );
    }
}

/// The weights of one iteratively reweighted step: [`residual_weights`]
/// times, for the jaw points with [`FitOptions::jaw_robust_scale`] `c`, the
/// Cauchy factor at their squared residual `r2(j)` (pixels²) and scale
/// `c²σ²` (`sigma2` = σ²).
pub(crate) fn reweighted(
    corr: &[usize; K],
    options: &FitOptions,
    sigma2: f64,
    r2: impl Fn(usize) -> f64,
) -> [f64; K] {
    let mut w = residual_weights(corr, options.outline_weight);
    if let Some(c) = options.jaw_robust_scale {
        let c2 = c * c * sigma2;
        for (j, w) in w.iter_mut().enumerate().take(JAW_POINTS) {
            *w *= cauchy_factor(r2(j), c2);
        }
    }
    w
}

/// `1/√(1 + r²/c²)`: the square root of Cauchy's IRLS weight, so that a
/// residual multiplied by it has the square `r²/(1 + r²/c²)`.
fn cauchy_factor(r2: f64, c2: f64) -> f64 {
    if c2 > 0.0 {
        1.0 / (1.0 + r2 / c2).sqrt()
    } else {
        1.0
    }
}

/// The residual weight of each landmark at the correspondences `corr`:
/// [`FitOptions::outline_weight`] for a jaw point off its fixed vertex (row
/// `j`, the landmark's own), else 1.
pub(crate) fn residual_weights(corr: &[usize; K], outline_weight: f64) -> [f64; K] {
    std::array::from_fn(|j| {
        if j < JAW_POINTS && corr[j] != j {
            outline_weight
        } else {
            1.0
        }
    })
}

/// The outer inter-ocular distance of finite landmarks.
///
/// # Errors
/// [`BilinearError::DegenerateLandmarks`] for a non-finite point or coincident
/// outer eye corners (36, 45).
pub(crate) fn check_points(points: &[[f64; 2]; K]) -> Result<f64, BilinearError> {
    if let Some(j) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(BilinearError::DegenerateLandmarks(format!(
            "point {j} = {:?} is not finite",
            points[j]
        )));
    }
    let iod = (points[36][0] - points[45][0]).hypot(points[36][1] - points[45][1]);
    if !(iod > 0.0) {
        return Err(BilinearError::DegenerateLandmarks(
            "the outer eye corners (36, 45) coincide: no inter-ocular distance".into(),
        ));
    }
    Ok(iod)
}

/// The model landmarks projected and their NME against `points` (mean
/// distance / `iod`).
///
/// # Errors
/// [`BilinearError::DegenerateLandmarks`] when a projection is not finite.
pub(crate) fn project_landmarks(
    camera: &Camera,
    landmarks_3d: &[[f64; 3]],
    points: &[[f64; 2]; K],
    iod: f64,
) -> Result<(Vec<[f64; 2]>, f64), BilinearError> {
    let fitted: Vec<[f64; 2]> = landmarks_3d.iter().map(|p| camera.project(*p)).collect();
    if !fitted.iter().flatten().all(|v| v.is_finite()) {
        return Err(BilinearError::DegenerateLandmarks(
            "the fit diverged (non-finite projection)".into(),
        ));
    }
    let nme = fitted
        .iter()
        .zip(points)
        .map(|(f, b)| (f[0] - b[0]).hypot(f[1] - b[1]))
        .sum::<f64>()
        / (K as f64 * iod);
    Ok((fitted, nme))
}

/// Solves `M x = b` for a symmetric positive definite M (`n × n` in `u`,
/// overwritten by its factor, see [`cholesky`]); `None` when M is not
/// (numerically) positive definite or the solution is not finite.
pub(crate) fn solve_spd(u: &mut [f64], b: &[f64]) -> Option<Vec<f64>> {
    cholesky(u, b.len())?;
    let x = solve_factored(u, b);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Factors a symmetric positive definite `n × n` M in place, `M = UᵀU`:
/// right-looking Cholesky on row-major rows (every update is a contiguous
/// axpy, so it vectorises); `None` when M is not (numerically) positive definite.
fn cholesky(u: &mut [f64], n: usize) -> Option<()> {
    debug_assert_eq!(u.len(), n * n);
    // M is symmetric: its column-major storage read row-major is M.
    for j in 0..n {
        let (head, tail) = u.split_at_mut((j + 1) * n);
        let rj = &mut head[j * n..];
        if !(rj[j] > 0.0) {
            return None;
        }
        let d = rj[j].sqrt();
        rj[j] = d;
        rj[j + 1..].iter_mut().for_each(|x| *x /= d);
        for (k, rk) in (j + 1..n).zip(tail.chunks_exact_mut(n)) {
            let f = rj[k];
            if f != 0.0 {
                for (x, y) in rk[k..].iter_mut().zip(&rj[k..]) {
                    *x -= f * y;
                }
            }
        }
    }
    Some(())
}

/// `x = M⁻¹ b` from the factor `U` of [`cholesky`]: `Uᵀ y = b` (column
/// sweeps), then `U x = y` (row dots).
fn solve_factored(u: &[f64], b: &[f64]) -> Vec<f64> {
    let n = b.len();
    let mut x = b.to_vec();
    for j in 0..n {
        let rj = &u[j * n..(j + 1) * n];
        x[j] /= rj[j];
        let xj = x[j];
        for (xk, ujk) in x[j + 1..].iter_mut().zip(&rj[j + 1..]) {
            *xk -= xj * ujk;
        }
    }
    for i in (0..n).rev() {
        let ri = &u[i * n..(i + 1) * n];
        x[i] = (x[i] - dot(&ri[i + 1..], &x[i + 1..])) / ri[i];
    }
    x
}

/// The damped step `(N + μD) δ = g` with bounds: a parameter k with
/// `lower(k) = Some(v)` (its value) may not step below 0, `δ_k ≥ −v`.
///
/// Parameters at their bound whose gradient points below it stay there
/// (they leave the system before it is factored). When the solve takes
/// others below their bound, they are fixed on it, `δ_F = −v_F`, and the
/// rest re-solved with the same factor `A = (N + μD)_{kept}`: with
/// `δ⁰ = A⁻¹g` and `X = A⁻¹E_Fᵀ` (the columns of `A⁻¹` at F),
/// `δ = δ⁰ − X S⁻¹(δ⁰_F + v_F)`, `S = X_F`, the minimiser of the damped
/// quadratic model with `δ_F` fixed; repeated until no parameter is below
/// its bound. `m`: scratch of at least `n²`.
fn bounded_step(
    normal: &DMatrix<f64>,
    diag: &[f64],
    grad: &DVector<f64>,
    mu: f64,
    m: &mut [f64],
    lower: impl Fn(usize) -> Option<f64>,
) -> Option<Vec<f64>> {
    let n = grad.len();
    let kept: Vec<usize> = (0..n)
        .filter(|&k| !lower(k).is_some_and(|v| v <= 0.0 && grad[k] <= 0.0))
        .collect();
    let nk = kept.len();
    for (a, &ka) in kept.iter().enumerate() {
        for (b, &kb) in kept.iter().enumerate() {
            m[a * nk + b] = normal[(kb, ka)];
        }
        m[a * nk + a] += mu * diag[ka];
    }
    let u = &mut m[..nk * nk];
    cholesky(u, nk)?;
    let g: Vec<f64> = kept.iter().map(|&k| grad[k]).collect();
    let d0 = solve_factored(u, &g);
    let bound: Vec<Option<f64>> = kept.iter().map(|&k| lower(k)).collect();
    // Positions in `kept` fixed on their bound, and A⁻¹'s columns there.
    let mut fixed: Vec<usize> = Vec::new();
    let mut columns: Vec<Vec<f64>> = Vec::new();
    let mut d = d0.clone();
    // Each round fixes at least one more parameter, so this ends.
    loop {
        let hits: Vec<usize> = (0..nk)
            .filter(|&a| !fixed.contains(&a) && bound[a].is_some_and(|v| v + d[a] < 0.0))
            .collect();
        if hits.is_empty() {
            break;
        }
        for a in hits {
            let mut e = vec![0.0; nk];
            e[a] = 1.0;
            columns.push(solve_factored(u, &e));
            fixed.push(a);
        }
        // S λ = δ⁰_F + v_F, S = X_F (symmetric positive definite).
        let nf = fixed.len();
        let mut sm: Vec<f64> = (0..nf * nf)
            .map(|q| columns[q / nf][fixed[q % nf]])
            .collect();
        let rhs: Vec<f64> = fixed
            .iter()
            .map(|&a| d0[a] + bound[a].unwrap_or(0.0))
            .collect();
        cholesky(&mut sm, nf)?;
        let lambda = solve_factored(&sm, &rhs);
        d.copy_from_slice(&d0);
        for (x, l) in columns.iter().zip(&lambda) {
            for (dk, xk) in d.iter_mut().zip(x) {
                *dk -= l * xk;
            }
        }
    }
    // The parameters left out stay on their bound.
    let mut delta: Vec<f64> = (0..n).map(|k| lower(k).map_or(0.0, |v| -v)).collect();
    for (&k, dk) in kept.iter().zip(&d) {
        delta[k] = *dk;
    }
    delta.iter().all(|v| v.is_finite()).then_some(delta)
}

/// `out[c·r + k] = y[k·s3 + c]`: the `r × s3` block `y` transposed.
fn transpose_into(y: &[f64], r: usize, s3: usize, out: &mut [f64]) {
    for k in 0..r {
        for (c, &val) in y[k * s3..(k + 1) * s3].iter().enumerate() {
            out[c * r + k] = val;
        }
    }
}

/// A dot product with four accumulators (so that it vectorises).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

impl BilinearModel {
    /// The template vertex of each jaw point 0–16 at `camera` for the face
    /// `(a, β)` (see [`crate::contour`]); the fixed landmark vertices when the
    /// model has no strips. `margin_px`: how much further out (pixels) a
    /// candidate must project to replace the fixed vertex.
    ///
    /// # Errors
    /// [`BilinearError::InvalidWeights`] as [`BilinearModel::landmarks`].
    pub fn jaw_correspondences(
        &self,
        a: &[f64],
        beta: &[f64],
        camera: &Camera,
        margin_px: f64,
    ) -> Result<Vec<u32>, BilinearError> {
        check_weights("identity coefficient", a, self.rank)?;
        check_weights("expression", beta, self.expressions)?;
        let mut x = vec![0.0; 3 * self.row_count()];
        self.evaluate_rows(&self.full_view(), a, beta, &mut x);
        let mut corr: [usize; K] = std::array::from_fn(|j| j);
        crate::contour::select(
            &self.strips[..JAW_POINTS],
            &x,
            &|p| camera.project(p),
            camera.view_direction().x,
            margin_px,
            None,
            &mut corr,
        );
        Ok((0..JAW_POINTS).map(|j| self.rows[corr[j]]).collect())
    }

    /// Fits the model to 68 landmarks (pixels, x right, y down, iBUG order)
    /// from `initial` (see the [`crate::fit`] module docs).
    ///
    /// # Errors
    /// [`BilinearError::InvalidFitOptions`]; [`BilinearError::InvalidWeights`]
    /// for initial weights of the wrong length or non-finite;
    /// [`BilinearError::InvalidInitialState`] for a non-finite rotation, scale
    /// or translation; [`BilinearError::DegenerateLandmarks`] for non-finite
    /// points, coincident eye corners (36, 45) or a projection of no size.
    pub fn fit(
        &self,
        points: &[[f64; 2]; K],
        initial: &InitialState,
        options: &FitOptions,
    ) -> Result<BilinearFit, BilinearError> {
        options.validate()?;
        check_weights("identity", &initial.identity_weights, self.identities)?;
        check_weights("expression", &initial.expression_weights, self.expressions)?;
        let iod = check_points(points)?;
        if !initial.rotation.matrix().iter().all(|v| v.is_finite()) {
            return Err(BilinearError::InvalidInitialState(
                "the rotation has a non-finite entry".into(),
            ));
        }
        let sb: f64 = initial.expression_weights.iter().sum();
        if !(sb.abs() > 1e-12) {
            return Err(BilinearError::InvalidWeights {
                kind: "expression",
                problem: "the weights sum to zero".into(),
            });
        }
        let beta: Vec<f64> = initial.expression_weights.iter().map(|b| b / sb).collect();
        let a = self.identity_coefficients(&initial.identity_weights)?;
        let mut s = State {
            model: self,
            a,
            beta,
            camera: Camera {
                rotation: initial.rotation,
                projection: Projection::ScaledOrthographic {
                    scale: 1.0,
                    translation: [0.0; 2],
                },
            },
            corr: std::array::from_fn(|j| j),
            x: vec![0.0; 3 * self.row_count()],
        };
        // The camera is not known yet: every row.
        s.refresh_all();
        let jaw = options.jaw_outline && self.has_jaw_outline();
        s.camera = match initial.scale_translation {
            Some((scale, translation)) => {
                if !(scale > 0.0 && scale.is_finite() && translation.iter().all(|t| t.is_finite()))
                {
                    return Err(BilinearError::InvalidInitialState(format!(
                        "scale {scale} / translation {translation:?}"
                    )));
                }
                Camera {
                    rotation: initial.rotation,
                    projection: Projection::ScaledOrthographic { scale, translation },
                }
            }
            None => similarity_init(&initial.rotation, &s.current(), points).ok_or_else(|| {
                BilinearError::DegenerateLandmarks("the landmarks have no extent".into())
            })?,
        };
        match options.camera {
            // The inverse-depth camera starts orthographic, at κ = 0.
            CameraModel::Orthographic | CameraModel::InverseDepth { .. } => {
                self.run(&mut s, points, options, iod, jaw, false)
            }
            CameraModel::Perspective {
                focal_px,
                principal_point,
            } => {
                s.camera = perspective_from(&s.camera, focal_px, principal_point);
                self.run(&mut s, points, options, iod, jaw, false)
            }
            CameraModel::PerspectiveEstimated { principal_point } => {
                self.estimate_focal(s, points, options, iod, jaw, principal_point)
            }
            CameraModel::PerspectiveJoint {
                principal_point,
                distance_iod,
            } => {
                let d = distance_iod * self.iod;
                let f = s.camera.scale_at_origin() * d;
                s.camera = perspective_from(&s.camera, f, principal_point);
                self.run(&mut s, points, options, iod, jaw, true)
            }
        }
    }

    /// The focal length by golden-section search over `log(d·IOD₃/IOD)`,
    /// the face's distance in inter-ocular distances, between 2 and 60 IODs
    /// (about 13 cm … 4 m for an adult); each probe is a whole fit.
    fn estimate_focal(
        &self,
        start: State<'_>,
        points: &[[f64; 2]; K],
        options: &FitOptions,
        iod: f64,
        jaw: bool,
        c: [f64; 2],
    ) -> Result<BilinearFit, BilinearError> {
        let s0 = start.camera.scale_at_origin();
        let probe = |log_d: f64| -> Result<(f64, BilinearFit), BilinearError> {
            let mut s = State {
                model: self,
                a: start.a.clone(),
                beta: start.beta.clone(),
                camera: start.camera,
                corr: start.corr,
                x: start.x.clone(),
            };
            let d = log_d.exp() * self.iod;
            s.camera = perspective_from(&s.camera, s0 * d, c);
            let fit = self.run(&mut s, points, options, iod, jaw, false)?;
            let last = fit.rms_history.last().copied().unwrap_or(f64::INFINITY);
            Ok((last, fit))
        };
        let (mut lo, mut hi) = (2f64.ln(), 60f64.ln());
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
        let (mut f1, mut f2) = (probe(x1)?, probe(x2)?);
        for _ in 0..8 {
            if f1.0 <= f2.0 {
                hi = x2;
                (x2, f2) = (x1, f1);
                x1 = hi - g * (hi - lo);
                f1 = probe(x1)?;
            } else {
                lo = x1;
                (x1, f1) = (x2, f2);
                x2 = lo + g * (hi - lo);
                f2 = probe(x2)?;
            }
        }
        Ok(if f1.0 <= f2.0 { f1.1 } else { f2.1 })
    }

    fn run(
        &self,
        s: &mut State<'_>,
        points: &[[f64; 2]; K],
        options: &FitOptions,
        iod: f64,
        jaw: bool,
        free_focal: bool,
    ) -> Result<BilinearFit, BilinearError> {
        let sigma2 = (options.noise_iod * iod).powi(2);
        let lambda_a = options.identity_prior * self.identities as f64 * sigma2;
        let identity_prior =
            crate::prior::IdentityPrior::new(self, lambda_a, options.depth_mode_variance);
        let lambda_b = options.expression_prior * self.expressions as f64 * sigma2;
        let margin = 0.003 * iod;
        let observed = match options.jaw_pick {
            JawPick::Outermost => None,
            JawPick::Nearest => Some(&points[..]),
        };
        let (r, ne, s3) = (self.rank, self.expressions, 3 * K);
        // A free focal length (log f) is the 7th pose parameter.
        let free = match (free_focal, s.camera.projection) {
            (
                true,
                Projection::Perspective {
                    focal_px,
                    principal_point,
                    ..
                },
            ) => Some((focal_px.ln(), principal_point)),
            _ => None,
        };
        // Or the inverse depth κ ≥ 0 (`CameraModel::InverseDepth`).
        let depth = match options.camera {
            CameraModel::InverseDepth { principal_point } => Some(principal_point),
            _ => None,
        };
        let pc = 6 + usize::from(free.is_some() || depth.is_some());
        let np = pc + r + (ne - 1);
        // σ(log f) = 1/√w_f: a weak prior towards the start.
        let lambda_f = options.focal_prior * sigma2;
        let log_f = |c: &Camera| match c.projection {
            Projection::Perspective { focal_px, .. } => focal_px.ln(),
            Projection::ScaledOrthographic { .. } => 0.0,
        };
        // σ(κ) = 1/√w_κ per metre: a prior towards weak perspective.
        let lambda_k = options.inverse_depth_prior * sigma2;
        let focal_prior = |c: &Camera| {
            free.map_or(0.0, |(l0, _)| lambda_f * (log_f(c) - l0).powi(2))
                + depth.map_or(0.0, |pp| lambda_k * InverseDepth::of(c, pp).kappa.powi(2))
        };
        let mut history = Vec::with_capacity(options.iterations + 1);
        let w = s.weights(options.outline_weight);
        s.camera_step(points, options.camera_steps, &w);
        s.pick_jaw(jaw, margin, observed);
        history.push(s.rms(points));
        let centre: Vec<f64> = if options.expression_prior_initial {
            s.beta.clone()
        } else {
            (0..ne).map(|e| f64::from(u8::from(e == 0))).collect()
        };
        let prior = |a: &[f64], beta: &[f64]| {
            identity_prior.energy(a)
                + lambda_b
                    * beta[1..]
                        .iter()
                        .zip(&centre[1..])
                        .map(|(x, c)| (x - c).powi(2))
                        .sum::<f64>()
        };
        let mut mu = 1e-3;
        let mut sub = self.subset(&s.corr);
        // Scratch, allocated once: Y_k and Z_e at the 68 current rows (Z kept
        // from the accepted trial), Yᵀ by coordinate, the transposed
        // Jacobian, the residual, the damped normal matrix.
        let mut y = vec![0.0; r * s3];
        let mut base = vec![0.0; s3];
        let mut z = vec![0.0; ne * s3];
        let mut zt = vec![0.0; ne * s3];
        let mut z_valid = false;
        let mut yt = vec![0.0; s3 * r];
        // Without identity-dependent expression deltas (ρ = 0), Y_k = (Σβ) H_{k,0}:
        // its transpose depends on the rows only.
        let mut yt_valid = false;
        let mut x68 = vec![0.0; s3];
        let mut xt = vec![0.0; s3];
        let mut jt = DMatrix::<f64>::zeros(np, 2 * K);
        let mut res = DVector::<f64>::zeros(2 * K);
        let mut m = vec![0.0; np * np];
        let mut normal = DMatrix::<f64>::zeros(np, np);
        // The last accepted step lowered the energy by less than `options.stop`.
        let mut converged = false;
        for it in 0..options.iterations {
            if jaw && it > 0 {
                let before = s.corr;
                s.pick_jaw(jaw, margin, observed);
                if s.corr != before {
                    self.update_subset(&mut sub, &before, &s.corr);
                    z_valid = false;
                    yt_valid = false;
                } else if converged {
                    // Converged at these correspondences.
                    break;
                }
            }
            let v = sub.view();
            let w = s.robust_weights(points, options, sigma2);
            // The camera in inverse-depth parameters, when κ is free.
            let id = depth.map(|c| InverseDepth::of(&s.camera, c));
            // Jacobian (transposed: one column per residual) of the 136
            // residuals in (pose, a, β_{1..}), at the 68 rows.
            let sb = if self.rho == 0 {
                if !yt_valid {
                    transpose_into(v.h0, r, s3, &mut yt);
                    yt_valid = true;
                }
                s.beta.iter().sum::<f64>()
            } else {
                self.identity_columns(&v, &s.beta, &mut y, &mut base);
                transpose_into(&y, r, s3, &mut yt);
                1.0
            };
            if !z_valid {
                self.expression_columns(&v, &s.a, &mut z);
            }
            crate::basis::combine(&mut x68, &s.beta, &z);
            for j in 0..K {
                let o = 3 * j;
                let x0 = [x68[o], x68[o + 1], x68[o + 2]];
                let jac = s.camera.jacobian(x0);
                let p = s.camera.project(x0);
                let pose: [[f64; 7]; 2] = match &id {
                    Some(id) => id.pose_rows(&s.camera.rotation, x0),
                    None => crate::camera::pose_rows(&s.camera, x0)
                        .map(|row| std::array::from_fn(|k| row.get(k).copied().unwrap_or(0.0))),
                };
                let (y0, y1, y2) = (
                    &yt[o * r..(o + 1) * r],
                    &yt[(o + 1) * r..(o + 2) * r],
                    &yt[(o + 2) * r..(o + 3) * r],
                );
                let z0 = &z[o..o + 3];
                for i in 0..2 {
                    let (ri, jr) = (2 * j + i, jac[i]);
                    res[ri] = w[j] * (points[j][i] - p[i]);
                    let col = &mut jt.as_mut_slice()[ri * np..(ri + 1) * np];
                    // pc is 6, or 7 with log f or κ free.
                    col[..pc].copy_from_slice(&pose[i][..pc]);
                    if let Some((_, c)) = free {
                        // ∂pixel/∂log f = pixel − c.
                        col[6] = p[i] - c[i];
                    }
                    let js = [sb * jr[0], sb * jr[1], sb * jr[2]];
                    for (k, out) in col[pc..pc + r].iter_mut().enumerate() {
                        *out = js[0] * y0[k] + js[1] * y1[k] + js[2] * y2[k];
                    }
                    for e in 1..ne {
                        let ze = &z[e * s3 + o..e * s3 + o + 3];
                        col[pc - 1 + r + e] = jr[0] * (ze[0] - z0[0])
                            + jr[1] * (ze[1] - z0[1])
                            + jr[2] * (ze[2] - z0[2]);
                    }
                    if w[j] != 1.0 {
                        col.iter_mut().for_each(|c| *c *= w[j]);
                    }
                }
            }
            // A general product (blocked, vectorised) beats tr_mul's dot products;
            // J is Jᵀ's storage read with swapped strides (no transposed copy).
            let j =
                nalgebra::DMatrixView::<f64, nalgebra::Dyn, nalgebra::Dyn>::from_slice_with_strides(
                    jt.as_slice(),
                    2 * K,
                    np,
                    np,
                    1,
                );
            normal.gemm(1.0, &jt, &j, 0.0);
            let mut grad = &jt * &res;
            identity_prior.add_to(&mut normal, &mut grad, pc, &s.a);
            for e in 1..ne {
                normal[(pc - 1 + r + e, pc - 1 + r + e)] += lambda_b;
                grad[pc - 1 + r + e] -= lambda_b * (s.beta[e] - centre[e]);
            }
            if let Some(id) = &id {
                normal[(6, 6)] += lambda_k;
                grad[6] -= lambda_k * id.kappa;
            }
            if let Some((l0, _)) = free {
                normal[(6, 6)] += lambda_f;
                grad[6] -= lambda_f * (log_f(&s.camera) - l0);
            }
            let cost0 = res.norm_squared() + prior(&s.a, &s.beta) + focal_prior(&s.camera);
            let diag: Vec<f64> = (0..np).map(|k| normal[(k, k)].max(1e-300)).collect();
            // The parameters a step may not take below 0, with their values:
            // κ when free, the expression weights when non-negative.
            let kappa = id.map(|id| id.kappa);
            let lower = |k: usize| {
                if k == 6 && kappa.is_some() {
                    return kappa;
                }
                (options.expression_nonnegative && k >= pc + r).then(|| s.beta[k + 1 - pc - r])
            };
            let mut accepted = false;
            for _ in 0..3 {
                let Some(delta) = bounded_step(&normal, &diag, &grad, mu, &mut m, lower) else {
                    mu *= 10.0;
                    continue;
                };
                // The quadratic model's decrease, E(θ) − E(θ + δ) ≈ 2δᵀg − δᵀNδ.
                let nd = &normal * DVector::from_column_slice(&delta);
                let predicted = delta
                    .iter()
                    .zip(grad.iter())
                    .zip(nd.iter())
                    .map(|((d, g), n)| d * (2.0 * g - n))
                    .sum::<f64>();
                let moved = match &id {
                    Some(id) => id.apply_delta(&s.camera.rotation, &delta),
                    None => crate::camera::apply_delta(&s.camera, &delta),
                };
                let Some(mut camera) = moved else {
                    mu *= 10.0;
                    continue;
                };
                if free.is_some() {
                    if let Projection::Perspective { focal_px, .. } = &mut camera.projection {
                        *focal_px *= delta[6].exp();
                        if !(focal_px.is_finite() && *focal_px > 0.0) {
                            mu *= 10.0;
                            continue;
                        }
                    }
                }
                let a: Vec<f64> = (0..r).map(|k| s.a[k] + delta[pc + k]).collect();
                let mut beta = s.beta.clone();
                for e in 1..ne {
                    beta[e] += delta[pc - 1 + r + e];
                    if options.expression_nonnegative {
                        beta[e] = beta[e].max(0.0);
                    }
                }
                beta[0] = 1.0 - beta[1..].iter().sum::<f64>();
                self.expression_columns(&v, &a, &mut zt);
                crate::basis::combine(&mut xt, &beta, &zt);
                let cost = xt
                    .chunks_exact(3)
                    .zip(points)
                    .zip(&w)
                    .map(|((q, b), w)| {
                        let p = camera.project([q[0], q[1], q[2]]);
                        w * w * ((p[0] - b[0]).powi(2) + (p[1] - b[1]).powi(2))
                    })
                    .sum::<f64>()
                    + prior(&a, &beta)
                    + focal_prior(&camera);
                if cost.is_finite() && cost <= cost0 {
                    converged = cost > cost0 * (1.0 - options.stop);
                    (s.a, s.beta, s.camera) = (a, beta, camera);
                    std::mem::swap(&mut z, &mut zt);
                    z_valid = true;
                    // Nielsen's rule: the better the quadratic model predicted
                    // the decrease, the less damping next time.
                    let gain = (cost0 - cost) / predicted.max(1e-300);
                    mu = (mu * (1.0 / 3.0f64).max(1.0 - (2.0 * gain - 1.0).powi(3))).max(1e-7);
                    accepted = true;
                    break;
                }
                if predicted < options.stop * cost0 {
                    // Rejected, and no damping could gain more than this.
                    break;
                }
                mu *= 10.0;
            }
            if !accepted {
                // Nothing moved: the rows and the residual are the last ones.
                history.push(s.rms(points));
                break;
            }
            // The rows at the accepted shape, for the residual (and the next pick).
            s.refresh();
            history.push(s.rms(points));
            if converged && !jaw {
                break;
            }
        }
        s.pick_jaw(jaw, margin, observed);
        let w = s.robust_weights(points, options, sigma2);
        s.camera_step(points, 1, &w);

        let landmarks_3d = s.current();
        let (fitted, nme) = project_landmarks(&s.camera, &landmarks_3d, points, iod)?;
        if let Some(last) = history.last_mut() {
            *last = s.rms(points);
        }
        let energy = s.landmark_energy(points, options, sigma2)
            + prior(&s.a, &s.beta)
            + focal_prior(&s.camera);
        Ok(BilinearFit {
            identity_weights: self.identity_weights(&s.a),
            identity_coefficients: s.a.clone(),
            expression_weights: s.beta.clone(),
            camera: s.camera,
            fitted_landmarks: fitted,
            landmarks_3d,
            jaw_vertices: (0..JAW_POINTS).map(|j| self.rows[s.corr[j]]).collect(),
            nme,
            rms_history: history,
            energy,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// `N = AᵀA + I` of a `rows × n` matrix with entries from `values`.
    fn normal_of(values: &[f64], n: usize) -> DMatrix<f64> {
        let a = DMatrix::from_column_slice(values.len() / n, n, values);
        a.transpose() * &a + DMatrix::identity(n, n)
    }

    fn damped(normal: &DMatrix<f64>, mu: f64) -> DMatrix<f64> {
        let mut m = normal.clone();
        for k in 0..m.nrows() {
            m[(k, k)] += mu * normal[(k, k)];
        }
        m
    }

    /// After the refresh that follows an accepted step, every row the fit
    /// reads — the landmark rows, the strips the next pick scans (the side
    /// turned away) and the strips holding a correspondence — is the whole
    /// evaluation's, to the bit, at yaws either way, frontal and with a
    /// correspondence left over from a pick (at one of the two yaws, on the
    /// side now turned towards the camera).
    #[test]
    fn the_refresh_holds_every_row_the_fit_reads() {
        use template::synthetic::{SyntheticSpec, generate};
        let db = generate(&SyntheticSpec::new(10, 6, 5).with_vertices(500));
        let model = BilinearModel::from_template(&db, &crate::BasisOptions::default());
        assert!(model.has_jaw_outline());
        let a: Vec<f64> = (0..model.rank).map(|k| 0.3 - 0.1 * k as f64).collect();
        let beta = vec![0.5, 0.1, 0.2, 0.0, 0.15, 0.05];
        let strip_of = |j: usize| &model.strips[j][1..];
        let picks = [
            (-0.6, None),
            (0.6, None),
            (0.0, None),
            (0.6, Some(2usize)),
            (-0.6, Some(2)),
        ];
        for (yaw, picked) in picks {
            let camera = Camera {
                rotation: Rotation3::from_euler_angles(0.0, yaw, 0.0),
                projection: Projection::ScaledOrthographic {
                    scale: 900.0,
                    translation: [320.0, 240.0],
                },
            };
            let mut corr: [usize; K] = std::array::from_fn(|j| j);
            if let Some(j) = picked {
                corr[j] = strip_of(j)[3];
            }
            let n = 3 * model.row_count();
            let mut whole = State {
                model: &model,
                a: a.clone(),
                beta: beta.clone(),
                camera,
                corr,
                x: vec![0.0; n],
            };
            whole.refresh_all();
            let mut s = State {
                x: vec![f64::NAN; n],
                a: a.clone(),
                beta: beta.clone(),
                ..whole
            };
            s.refresh();
            let mut read: Vec<usize> = (0..K).collect();
            let view_x = camera.view_direction().x;
            for j in 0..JAW_POINTS {
                let Some(&fixed) = model.strips[j].first() else {
                    continue;
                };
                if whole.x[3 * fixed].signum() * view_x < 0.0 || corr[j] != j {
                    read.extend_from_slice(strip_of(j));
                }
            }
            assert!(read.len() > K || yaw == 0.0, "yaw {yaw}: no strip read");
            for r in read {
                let (got, want) = (s.point(r), whole.point(r));
                assert_eq!(
                    got.map(f64::to_bits),
                    want.map(f64::to_bits),
                    "yaw {yaw}, row {r}"
                );
            }
        }
    }

    #[test]
    fn without_bounds_the_step_is_the_damped_solve() {
        let n = 7;
        let values: Vec<f64> = (0..3 * n * n)
            .map(|i| ((i * 37 % 23) as f64 - 11.0) / 7.0)
            .collect();
        let normal = normal_of(&values, n);
        let grad = DVector::from_fn(n, |k, _| (k as f64 - 3.0) * 0.5);
        let diag: Vec<f64> = (0..n).map(|k| normal[(k, k)]).collect();
        let mut m = vec![0.0; n * n];
        let step = bounded_step(&normal, &diag, &grad, 0.1, &mut m, |_| None).unwrap();
        let direct = damped(&normal, 0.1).cholesky().unwrap().solve(&grad);
        for (a, b) in step.iter().zip(direct.iter()) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    proptest! {
        /// The step keeps every bounded parameter at or above its bound, and
        /// the free parameters solve the damped equations given the fixed
        /// ones: `((N + μD) δ − g)_k = 0` for every k not on its bound.
        #[test]
        fn bounded_steps_respect_bounds_and_solve_the_rest(
            values in proptest::collection::vec(-1.0f64..1.0, 3 * 9 * 9),
            grad in proptest::collection::vec(-2.0f64..2.0, 9),
            at in proptest::collection::vec(0.0f64..0.3, 5),
            mu in 1e-4f64..1.0,
        ) {
            let n = 9;
            let normal = normal_of(&values, n);
            let grad = DVector::from_column_slice(&grad);
            let diag: Vec<f64> = (0..n).map(|k| normal[(k, k)]).collect();
            // The last five parameters are bounded, at values `at` (some on the bound).
            let value = |k: usize| (k >= 4).then(|| if at[k - 4] < 0.1 { 0.0 } else { at[k - 4] });
            let mut m = vec![0.0; n * n];
            let step = bounded_step(&normal, &diag, &grad, mu, &mut m, value).unwrap();
            let residual = damped(&normal, mu) * DVector::from_column_slice(&step) - &grad;
            for k in 0..n {
                match value(k) {
                    Some(v) if (v + step[k]).abs() <= 1e-12 => {}
                    Some(v) => {
                        prop_assert!(v + step[k] > 0.0, "k {k} below its bound: {}", v + step[k]);
                        prop_assert!(residual[k].abs() < 1e-9, "k {k}: residual {}", residual[k]);
                    }
                    None => prop_assert!(residual[k].abs() < 1e-9, "k {k}: residual {}", residual[k]),
                }
            }
        }
    }
}
