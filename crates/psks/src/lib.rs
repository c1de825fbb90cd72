//! Path search in Kendall shape space (PSKS): Section 5 of Lv et al. 2019.
//!
//! Given the 68 landmarks of a face in an image and a template database
//! (identities × expressions, one head frame), find identity weights α,
//! expression weights β and a head pose whose projected landmark set is
//! closest to the image's in shape space (the energy of Eq. 15):
//!
//! 1. **Initial search** (Algorithm 3, step 4): either the paper's explicit DLM
//!    tensor (every template under 125 rotations, exhaustive; [`SearchKind::Paper`])
//!    or the factored search ([`SearchKind::Factored`]), which uses the closed form
//!    of the energy in the view direction (see the `energy` module docs) and
//!    searches the view sphere continuously.
//! 2. **Path search** (Algorithms 1 and 3): geodesic steps of Eq. 10 along the
//!    expression and identity directions, each of which is exactly a new pair of
//!    weight vectors, alternating with the exact best view (rotation direction).
//! 3. **The camera** (roll, scale, translation in closed form) and, optionally,
//!    the **refinement** ([`Refine`]: affine weights, ridge toward PSKS).
//! 4. **The fit**: a method-neutral [`model::Fit`] (α, β, camera, pose, Kendall
//!    error, NME) whose `details` are a [`PsksDetails`]: the path list, the
//!    energy history, whether the refinement was kept.
//!
//! Modules, each importing only those before it: `pose` → `energy`, `view` →
//! `prepared`, `tensor` → `factored`, `path` → `camera` → `refine` → `fitter`
//! (the orchestration) → `eval`; `details` and `options` are plain data.
//!
//! ```no_run
//! # fn demo(db: std::sync::Arc<template::TemplateDb>, faces: &[dlm::Landmarks]) -> Result<(), model::FitError> {
//! let fitter = psks::Fitter::try_new(db, &psks::PsksOptions::default())?;
//! for face in faces {
//!     let fit = fitter.fit(face)?;
//!     println!("{:?} kendall error {:.4}", fit.pose, fit.kendall_error);
//! }
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
// `!(x > t)` is deliberate throughout: it rejects NaN along with small values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over the 3 coordinates and the 68 landmarks read like the math.
#![allow(clippy::needless_range_loop)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

mod camera;
mod details;
mod energy;
pub mod eval;
mod factored;
mod fitter;
mod options;
mod path;
mod pose;
mod prepared;
mod refine;
mod tensor;
mod view;

pub use details::{Direction, PathStep, PsksDetails};
pub use fitter::{Fitter, InitialDlm, fit, method_name};
pub use model::FitError;
pub use options::{ParseSearchKindError, PsksOptions, Refine, RotationGrid, SearchKind, ViewGrid};
