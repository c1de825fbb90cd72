//! The iBUG 68-point scheme, landmark file formats and the discrete landmark model.
//!
//! - [`scheme`]: the 68 points, their groups, names and left/right mirror map.
//! - [`read_landmarks`] / [`parse_landmarks`]: the 68 landmarks of one face
//!   from the files detectors write (JSON in several shapes, iBUG `.pts`),
//!   validated into [`Landmarks`]; [`read_configuration`] /
//!   [`parse_configuration`]: any k ≥ 3 points in 2D or 3D, for distances.
//!   Every rejection is a typed [`InputError`] naming the file and, where one
//!   is at fault, the point. No input panics.
//! - [`Dlm`]: the paper's discrete landmark model L_sr (Eqs. 11–14), in the
//!   paper's construction or Kendall's ([`DlmVariant`]).
#![deny(missing_docs)]

mod dlm;
mod error;
mod input;
pub mod json;
mod landmarks;
pub mod pts;
pub mod scheme;
mod variant;

pub use dlm::{Dlm, Dlm2, Dlm3};
pub use error::{DlmError, InputError};
pub use input::{
    MAX_INPUT_BYTES, parse_configuration, parse_landmarks, read_configuration, read_landmarks,
};
pub use landmarks::{
    Configuration, IN_MEMORY_ORIGIN, ImageSize, Landmarks, MAX_COORDINATE, MIN_CONFIGURATION_POINTS,
};
pub use variant::{DlmVariant, ParseVariantError};

/// Number of landmarks in the iBUG 68-point scheme.
pub const LANDMARK_COUNT: usize = 68;
