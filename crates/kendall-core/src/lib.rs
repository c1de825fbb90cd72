//! Kendall shape space for configurations of k points in R^m, m = 2 or 3 (f64).
//!
//! A configuration is a k×m matrix X, one point per row. Its *shape* is what is
//! left after removing translation, scale and rotation (Kendall 1984; Eqs. 4–10
//! of Lv et al. 2019):
//!
//! - [`PreShape`] removes translation and scale (Eq. 6): Z = (X − x̄)/‖X − x̄‖_F,
//!   a point on the unit sphere of centred configurations;
//! - [`optimal_rotation`] removes rotation (Eqs. 8–9): the R ∈ SO(m), never a
//!   reflection, with Z_a ≈ Z_b·R;
//! - [`distance()`] is the Kendall distance ρ ∈ [0, π/2] in the chord form
//!   2·asin(½‖Z_a − Z_b·R‖_F), exact near 0 where arccos is not;
//! - [`geodesic()`] is the shortest path between two shapes (Eq. 10);
//! - [`log`]/[`exp`] are the (horizontal) log and exp maps of the pre-shape
//!   sphere, and [`frechet_mean`] the mean shape of a set.
//!
//! [`planar`] has the closed forms of the 2D case through complex numbers (no SVD,
//! no allocation) and its rotation-angle convention: `rotation_angle(a, b) = θ`
//! with b ≈ R(θ)·a, counter-clockwise positive. The generic functions use those
//! closed forms for m = 2 and the polar factor (or SVD) of a 3×3 matrix for m = 3; other m do not
//! compile.
//!
//! ```
//! use kendall_core::{PreShape, Point, distance, planar};
//!
//! let a = [[0.0, 0.0], [1.0, 0.0], [0.0, 2.0], [1.5, 1.0]].map(|[x, y]| Point::<2>::new(x, y));
//! // The same set rotated by 30°, scaled by 3 and shifted.
//! let (s, c) = 30f64.to_radians().sin_cos();
//! let b = a.map(|p| Point::<2>::new(3.0 * (c * p.x - s * p.y) + 5.0, 3.0 * (s * p.x + c * p.y) - 1.0));
//! let (za, zb) = (PreShape::new(&a), PreShape::new(&b));
//! assert!(distance(&za, &zb) < 1e-12);
//! assert!((planar::rotation_angle(&za, &zb).to_degrees() - 30.0).abs() < 1e-9);
//! ```
#![deny(missing_docs)]

mod distance;
mod error;
mod frechet;
mod geodesic;
mod numeric;
pub mod planar;
mod preshape;
mod rotation;
mod spatial;
mod tangent;

pub use distance::{Alignment, align, distance, try_align, try_distance};
pub use error::KendallError;
pub use frechet::{FrechetMean, FrechetOptions, frechet_mean, try_frechet_mean};
pub use geodesic::{geodesic, try_geodesic};
pub use preshape::{PreShape, PreShape2, PreShape3};
pub use rotation::{optimal_rotation, try_optimal_rotation};
pub use tangent::{Tangent, exp, horizontal_part, log, try_exp, try_horizontal_part, try_log};

/// A point in R^M (a column vector; configurations hold one per row).
pub type Point<const M: usize> = nalgebra::SVector<f64, M>;
/// A rotation (or any linear map) of R^M, acting on configurations from the right.
pub type Rotation<const M: usize> = nalgebra::SMatrix<f64, M, M>;
