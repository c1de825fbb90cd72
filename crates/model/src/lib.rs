//! The method-neutral contract of kfm.
//!
//! Every fitting method (crate `fit`, module `method`) turns 68 image landmarks
//! into a [`Fit`]; every writer (crate `regen`) reads a [`Fit`] and a
//! [`FaceModel`]. Nothing here knows how a fit was found:
//!
//! * [`Fit`]: template name, method name, identity and expression weights (any
//!   real values), their names, the [`Camera`], the [`Pose`] in degrees, the
//!   fitted landmarks, Kendall error, NME, [`Timings`] and a method-specific
//!   `details` JSON value (PSKS: its path list and energy history).
//! * [`Camera`]: `R_head` as an nalgebra [`nalgebra::Rotation3`], scale in
//!   pixels per metre, a 2D translation, and an optional [`Perspective`] part.
//! * [`FaceModel`]: "given identity weights α and expression weights β, give
//!   the 68 landmark vertices and the mesh", implemented by
//!   `template::TemplateDb` (`Σ_i Σ_e α_i β_e V_{i,e}`).
//! * [`FitError`]: the common error of every method.
//! * [`metrics`]: the Kendall error and the NME every method reports.
//!
//! See `docs/ARCHITECTURE.md` for the crate graph and the growth points.
#![deny(missing_docs)]
// `!(x > t)` is deliberate: it rejects NaN along with small values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod camera;
mod error;
mod face_model;
mod fit;
pub mod metrics;
mod part;

pub use camera::{
    Camera, Perspective, Pose, head_rotation, rotation_angle_between, rotation_problem,
    yaw_pitch_roll,
};
pub use error::FitError;
pub use face_model::{ExpressionOffsets, FaceModel};
pub use fit::{FIT_FORMAT_VERSION, Fit, Timings};
pub use part::{FacePart, PartMaterial};

/// Landmarks per face (the iBUG 68-point scheme of `dlm`).
pub const LANDMARK_COUNT: usize = dlm::LANDMARK_COUNT;
