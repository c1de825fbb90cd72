//! Path search in Kendall shape space (PSKS).
//!
//! (skeleton; the psks work fills this in. [`Fit`] is the contract the
//! regeneration codes against.)
#![deny(missing_docs)]

mod fit;

pub use fit::{Direction, FIT_FORMAT_VERSION, Fit, PathStep, Pose, Timings};
