//! Kendall shape space for configurations of k points in R^m, m = 2 or 3.
//!
//! (skeleton: the kendall-core work fills this in; the signatures below are the
//! contract other crates code against.)
#![deny(missing_docs)]

mod error;
mod preshape;
mod rotation;
mod distance;

pub use error::KendallError;
pub use preshape::{PreShape, PreShape2, PreShape3};
pub use rotation::{optimal_rotation, try_optimal_rotation};
pub use distance::{distance, try_distance};

/// A point in R^M.
pub type Point<const M: usize> = nalgebra::SVector<f64, M>;
/// A rotation (or any linear map) of R^M.
pub type Rotation<const M: usize> = nalgebra::SMatrix<f64, M, M>;
