//! The iBUG 68-point scheme, landmark file formats and the discrete landmark model.
//!
//! (skeleton; the dlm work fills this in.)
#![deny(missing_docs)]

/// Number of landmarks in the iBUG 68-point scheme.
pub const LANDMARK_COUNT: usize = 68;
