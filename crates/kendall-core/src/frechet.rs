//! The Fréchet (Karcher) mean of a set of shapes.

use crate::error::check_counts;
use crate::{KendallError, PreShape, Tangent, exp, log};

/// Stopping rule of [`frechet_mean`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrechetOptions {
    /// Stop when the gradient norm ‖(1/n) Σᵢ log_μ(xᵢ)‖ (radians) is at most this.
    pub tolerance: f64,
    /// Give up with [`KendallError::NotConverged`] after this many updates.
    pub max_iterations: usize,
}

impl Default for FrechetOptions {
    /// tolerance 1e-12 rad, 100 iterations: far more than landmark sets need
    /// (for spreads of ~0.1 rad each step gains several digits).
    fn default() -> Self {
        Self {
            tolerance: 1e-12,
            max_iterations: 100,
        }
    }
}

/// A converged Fréchet mean.
#[derive(Debug, Clone, PartialEq)]
pub struct FrechetMean<const M: usize> {
    /// The mean shape, in the frame of the first input shape.
    pub mean: PreShape<M>,
    /// Updates carried out.
    pub iterations: usize,
    /// The final gradient norm, at most the tolerance.
    pub residual: f64,
}

/// The Fréchet mean μ = argmin Σᵢ ρ(μ, xᵢ)² of shapes, by gradient descent on shape space.
///
/// Starting from μ₀ = x₀, repeat
///
/// ```text
/// V = (1/n) Σᵢ log_μ(xᵢ),   μ ← exp_μ(V)
/// ```
///
/// until ‖V‖ ≤ tolerance. log is horizontal ([`crate::log`]), so each xᵢ is aligned
/// to the current μ and the iteration runs on shapes, not on poses; the mean is
/// returned in the frame of x₀ (shape-space means are defined only up to
/// rotation). The mean is unique and the iteration converges for concentrated
/// sets — the classical sufficient condition for planar shape space, whose
/// sectional curvature lies in [1, 4], is that all shapes lie in a ball of radius
/// below π/8 — which landmark sets of faces are; it then takes a few steps.
/// Widely spread sets may end in [`KendallError::NotConverged`].
///
/// # Panics
/// On any error of [`try_frechet_mean`].
#[must_use]
pub fn frechet_mean<const M: usize>(
    shapes: &[PreShape<M>],
    options: FrechetOptions,
) -> FrechetMean<M> {
    match try_frechet_mean(shapes, options) {
        Ok(m) => m,
        Err(e) => panic!("frechet_mean: {e}"),
    }
}

/// [`frechet_mean`] that reports failure as an error.
///
/// # Errors
/// - [`KendallError::EmptySet`] for no shapes;
/// - [`KendallError::PointCountMismatch`] when the shapes differ in point count;
/// - [`KendallError::InvalidParameter`] for a tolerance that is negative or not finite;
/// - [`KendallError::NotConverged`] when `max_iterations` updates do not reach the tolerance.
pub fn try_frechet_mean<const M: usize>(
    shapes: &[PreShape<M>],
    options: FrechetOptions,
) -> Result<FrechetMean<M>, KendallError> {
    let Some(first) = shapes.first() else {
        return Err(KendallError::EmptySet);
    };
    for s in shapes {
        check_counts(first.len(), s.len())?;
    }
    if !(options.tolerance >= 0.0 && options.tolerance.is_finite()) {
        return Err(KendallError::InvalidParameter {
            name: "tolerance",
            value: options.tolerance,
            expected: "a finite number ≥ 0",
        });
    }
    let k = first.len();
    let n = shapes.len() as f64;
    let mut mean = first.clone();
    let mut iterations = 0;
    loop {
        let mut sum = Tangent::<M>::zero(k).into_vectors();
        for s in shapes {
            for (acc, v) in sum.iter_mut().zip(log(&mean, s).vectors()) {
                *acc += v;
            }
        }
        let gradient = Tangent::new(sum).scaled(1.0 / n);
        let residual = gradient.norm();
        if residual <= options.tolerance {
            return Ok(FrechetMean {
                mean,
                iterations,
                residual,
            });
        }
        if iterations == options.max_iterations {
            return Err(KendallError::NotConverged {
                iterations,
                residual,
                tolerance: options.tolerance,
            });
        }
        mean = exp(&mean, &gradient);
        iterations += 1;
    }
}
