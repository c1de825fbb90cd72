//! The accurate fit of kfm: a bilinear (Tucker / HOSVD) model of the template
//! with singular-value priors, fitted jointly with the camera by
//! Levenberg–Marquardt, with the jaw outline, an optional perspective camera, and regeneration that stays
//! fast with dense identity weights.
//!
//! * [`BilinearModel::from_template`] ([`basis`]): the template as a reduced
//!   identity basis × its expressions, at the 68 landmarks, the jaw outline
//!   candidates ([`contour`]) and (for regeneration, [`regen`]) the whole mesh.
//! * [`BilinearModel::fit`] ([`fit`]): from an [`InitialState`] (e.g. PSKS's
//!   initial search: a template face and a head rotation), re-pick the jaw
//!   correspondences and take a damped Gauss–Newton step in the camera
//!   ([`camera`]), the identity coefficients and the expression weights
//!   together: one small regularised least-squares solve per iteration.
//! * [`BilinearModel::blend_mesh`]: the base mesh and the 20 morph targets of
//!   any identity and expression weights.
//!
//! ```no_run
//! # fn demo(db: &template::TemplateDb, points: &[[f64; 2]; 68]) -> Result<(), bilinear::BilinearError> {
//! use bilinear::{BasisOptions, BilinearModel, FitOptions, InitialState};
//! let model = BilinearModel::try_from_template(db, &BasisOptions::default())?;
//! let start = InitialState::template_face(&model, 0, 0, nalgebra::Rotation3::identity());
//! let fit = model.fit(points, &start, &FitOptions::default())?;
//! let mesh = model.blend_mesh(db, &fit.identity_weights, &fit.expression_weights)?;
//! # let _ = mesh; Ok(()) }
//! ```
//!
//! # Choices, by measurement
//! `cargo run --release -p kfm-bilinear --example eval_holdout -- CACHE.kfmt 200`
//! (default template, 15 identities held out of the model; 200 faces at
//! |yaw| ≤ 60°, |pitch|, |roll| ≤ 30°, 1.5 % IOD noise; `EXPR_HOLD=6` also
//! holds 6 expressions out) and `… -- synthetic 200` (150 × 20, 20 held-out
//! identities) tuned the first defaults (this table; the choices made since
//! on the hold-out benchmark, `kfm eval holdout`, are documented on each
//! option and in docs/measurements.md); medians, this crate's default vs PSKS:
//!
//! | faces (default template) | NME | 3D error / IOD | pose ≤30° / >30° |
//! |---|---|---|---|
//! | fixed jaw, PSKS | 0.0223 | 0.0202 | 2.09° / 2.30° |
//! | fixed jaw, PSKS + refine | 0.0158 | 0.0152 | 1.97° / 2.37° |
//! | fixed jaw, bilinear (outline off) | 0.0170 | 0.0159 | 1.84° / 1.88° |
//! | jaw on the outline, PSKS | 0.0284 | 0.0231 | 2.63° / 6.33° |
//! | jaw on the outline, bilinear | 0.0200 | 0.0193 | 2.04° / 2.89° |
//! | same, outline fitting off | 0.0219 | 0.0241 | 2.37° / 5.90° |
//! | perspective 0.4–1 m, bilinear orthographic | 0.0205 | 0.0246 | 4.76° / 5.84° |
//! | perspective 0.4–1 m, bilinear, known focal length | 0.0173 | 0.0152 | 1.40° / 1.69° |
//!
//! * Initialiser: PSKS's factored initial search (one template face and its
//!   view). Starting from the whole PSKS fit instead measured no better (3D
//!   0.0165 vs 0.0159, pose 1.71°/1.93° vs 1.84°/1.88°) at twice the time.
//! * Identity rank 40 of the 134: rank 60 measured within 3 % (3D) at ~1.5×
//!   the fit time; rank 30 was 5–10 % worse.
//! * Priors: σ = 1 % IOD, `w_a = 1`; the expression prior (`w_β = 3`) is
//!   centred on the initial search's template expression: with 6 expressions
//!   held out of the model (faces wearing expressions it does not have), 3D
//!   0.0167 against 0.0184 for `w_β = 1` towards neutral (rank 60, 6
//!   iterations). Non-negative expression weights: 3D 0.0159 vs 0.0162.
//! * Four Levenberg–Marquardt iterations: six or ten measured the same (±1 %).
//! * Since then, on the hold-out benchmark: the identity prior `w_a = 3` and
//!   the expression prior on the neutral face ([`FitOptions::identity_prior`],
//!   [`FitOptions::expression_prior_initial`]), the inverse-depth camera, and
//!   a jaw point on the outline weighed 0.6 with strips reaching 0.9 of the
//!   way in ([`FitOptions::outline_weight`], [`BasisOptions::strip_reach`]).
//! * Since then, on the cross-model set (`kfm eval crossmodel`) and confirmed
//!   on the hold-out: the jaw through a robust loss
//!   ([`FitOptions::jaw_robust_scale`]), fits run to convergence (eight
//!   iterations, [`FitOptions::stop`]), `w_a = 2.5` and `w_β = 8`
//!   ([`FitOptions::expression_prior`]); the template itself in the
//!   canonical head frame (`template::frame`); a weaker identity prior
//!   along the depth mode ([`FitOptions::depth_mode_variance`], `prior`)
//!   with the jaw's robust scale 4.
#![deny(missing_docs)]
// `!(x > t)` is deliberate throughout: it rejects NaN along with small values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over coordinates and landmarks read like the math.
#![allow(clippy::needless_range_loop)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod basis;
pub mod camera;
pub mod contour;
mod error;
pub mod face_model;
pub mod fit;
mod prior;
pub mod regen;
pub mod sequence;
pub mod store;

pub use basis::{BasisOptions, BilinearModel};
pub use camera::{Camera, CameraModel, InverseDepth, Projection};
pub use error::BilinearError;
pub use face_model::ReducedFaceModel;
pub use fit::{BilinearFit, FitOptions, InitialState, JawPick};
pub use regen::MeshBlend;
pub use sequence::{FixedIdentity, FrameFit, FrameStart, SharedIdentityFit};
