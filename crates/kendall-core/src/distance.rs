//! The Kendall distance in the chord form, and alignment with its distance.

use crate::error::check_counts;
use crate::numeric::chord_to_angle;
use crate::rotation::{chord, rotation_of};
use crate::{KendallError, Point, PreShape, Rotation, planar};

/// The Kendall (Procrustes geodesic) distance ρ ∈ [0, π/2] between two shapes.
///
/// ρ = min over R ∈ SO(M) of the great-circle angle between Z_a and Z_b·R
/// (Eqs. 7–9), computed in the chord form
///
/// ```text
/// ρ = 2·asin(½ ‖Z_a − Z_b·R*‖_F) ,   R* = optimal_rotation(a, b) ,
/// ```
///
/// which equals arccos Σᵢ σᵢ (the paper's Eq. 9, σᵢ the singular values of
/// Z_aᵀZ_b with the smallest negated when a reflection would be needed) but is
/// accurate near 0: arccos of a number within 1e-16 of 1 is only good to ~1e-8.
///
/// 2D uses the closed form of [`crate::planar::distance`] (no SVD); 3D the 3×3
/// rotation of [`crate::optimal_rotation`].
/// The distance is symmetric, invariant to translation, scale and rotation of
/// either configuration, and a metric (triangle inequality) on shapes.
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
    check_counts(a.len(), b.len())?;
    Ok(distance_of(a.points(), b.points()))
}

/// [`distance`] on equal-length pre-shape slices (unchecked).
pub(crate) fn distance_of<const M: usize>(a: &[Point<M>], b: &[Point<M>]) -> f64 {
    if M == 2 {
        planar::distance_of(a, b)
    } else {
        chord_to_angle(chord(a, b, &rotation_of(a, b)))
    }
}

/// The optimal rotation of b onto a together with the distance it achieves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment<const M: usize> {
    /// R ∈ SO(M) with a ≈ b·R (see [`crate::optimal_rotation`]).
    pub rotation: Rotation<M>,
    /// The Kendall distance ρ = 2·asin(½‖Z_a − Z_b·R‖_F) (see [`distance`]).
    pub distance: f64,
}

/// [`crate::optimal_rotation`] and [`distance`] together, sharing the 3×3 rotation (3D) or
/// the inner product (2D); the results equal those of the separate calls.
///
/// # Panics
/// When the point counts differ; see [`try_align`].
#[must_use]
pub fn align<const M: usize>(a: &PreShape<M>, b: &PreShape<M>) -> Alignment<M> {
    match try_align(a, b) {
        Ok(al) => al,
        Err(e) => panic!("align: {e}"),
    }
}

/// [`align`] that reports mismatched point counts as an error.
///
/// # Errors
/// [`KendallError::PointCountMismatch`].
pub fn try_align<const M: usize>(
    a: &PreShape<M>,
    b: &PreShape<M>,
) -> Result<Alignment<M>, KendallError> {
    check_counts(a.len(), b.len())?;
    let (a, b) = (a.points(), b.points());
    if M == 2 {
        // The closed form, bit for bit what `distance` returns.
        let (c, s, distance) = planar::align_of(a, b);
        let r2 = [[c, -s], [s, c]];
        return Ok(Alignment {
            rotation: Rotation::<M>::from_fn(|i, j| r2[i][j]),
            distance,
        });
    }
    let rotation = rotation_of(a, b);
    let distance = chord_to_angle(chord(a, b, &rotation));
    Ok(Alignment { rotation, distance })
}
