//! The paper's competitors as classical, honestly tuned methods: a linear 3D
//! morphable model ([`threedmm`], fitted as eos and Bas et al. fit theirs)
//! and the FaceWarehouse bilinear model ([`tucker`], Tucker core, alternating
//! least squares), both built from a loaded template and fitted to 68
//! landmarks with a scaled orthographic camera and the jaw outline of
//! `bilinear::contour`.
//!
//! ```no_run
//! # fn demo(db: &template::TemplateDb, points: &[[f64; 2]; 68]) -> Result<(), baselines::BaselineError> {
//! use baselines::threedmm::{FitOptions, ModelOptions, MorphableModel};
//! let model = MorphableModel::try_from_template(db, &ModelOptions::default())?;
//! let fit = model.fit(points, &FitOptions::default())?;
//! println!("{:?}", fit.camera.rotation);
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
// `!(x > t)` is deliberate throughout: it rejects NaN along with small values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over coordinates and landmarks read like the math.
#![allow(clippy::needless_range_loop)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod error;
mod rows;
pub mod solve;
pub mod threedmm;
pub mod tucker;

pub use error::BaselineError;
pub use rows::Rows;
