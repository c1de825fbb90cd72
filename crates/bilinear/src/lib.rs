//! The accurate fit of kfm: a bilinear (Tucker / HOSVD) model of the template
//! with singular-value priors, fitted by alternating least squares, with the
//! jaw outline, an optional perspective camera, and regeneration that stays
//! fast with dense identity weights.
//!
//! * [`BilinearModel::from_template`] ([`basis`]): the template as a reduced
//!   identity basis × its expressions, at the 68 landmarks, the jaw outline
//!   candidates ([`contour`]) and (for regeneration, [`regen`]) the whole mesh.
//! * [`BilinearModel::fit`] ([`fit`]): from an [`InitialState`] (e.g. PSKS's
//!   initial search: a template face and a head rotation), alternate the camera
//!   ([`camera`]), the jaw correspondences, the identity coefficients and the
//!   expression weights; each a small regularised least-squares solve.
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
pub mod fit;
pub mod regen;

pub use basis::{BasisOptions, BilinearModel};
pub use camera::{Camera, CameraModel, Projection};
pub use error::BilinearError;
pub use fit::{BilinearFit, FitOptions, InitialState};
pub use regen::MeshBlend;
