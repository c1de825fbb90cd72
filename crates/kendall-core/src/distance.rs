//! Kendall distance in the chord form.

use crate::{KendallError, PreShape, try_optimal_rotation};

/// ρ = 2·asin(‖Z_a − Z_b R‖_F / 2) ∈ [0, π/2].
///
/// # Panics
/// When the point counts differ; see [`try_distance`].
#[must_use]
pub fn distance<const M: usize>(a: &PreShape<M>, b: &PreShape<M>) -> f64 {
    match try_distance(a, b) {
        Ok(d) => d,
        Err(e) => panic!("distance: {e}"),
    }
}

/// [`distance`] that reports mismatched point counts as an error.
///
/// # Errors
/// [`KendallError::PointCountMismatch`].
pub fn try_distance<const M: usize>(a: &PreShape<M>, b: &PreShape<M>) -> Result<f64, KendallError> {
    let r = try_optimal_rotation(a, b)?;
    let chord = a
        .points()
        .iter()
        .zip(b.points())
        .map(|(pa, pb)| (pa - (pb.transpose() * r).transpose()).norm_squared())
        .sum::<f64>()
        .sqrt();
    Ok(2.0 * (chord / 2.0).min(1.0).asin())
}
