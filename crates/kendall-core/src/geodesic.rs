//! Geodesics of shape space (Eq. 10).

use crate::error::check_counts;
use crate::numeric::{chord_to_angle, slerp_weights};
use crate::rotation::{apply, rotation_of};
use crate::{KendallError, Point, PreShape, planar, preshape::frobenius_norm};

/// The point γ(t) of the shape-space geodesic from a (t = 0) to b (t = 1), Eq. 10.
///
/// b is first aligned to a (Z_b* = Z_b·R*, R* the optimal rotation), which makes
/// the great circle from Z_a to Z_b* horizontal, so it projects to the shortest
/// path between the two shapes. With θ = ρ(a, b):
///
/// ```text
/// γ(t) = [sin((1−t)θ)·Z_a + sin(tθ)·Z_b*] / sin θ ,
/// ```
///
/// evaluated as (1−t)·sinc((1−t)θ)/sinc θ and t·sinc(tθ)/sinc θ, so that θ → 0
/// gives the linear limit (1−t)·Z_a + t·Z_b* without 0/0. γ has constant speed:
/// ρ(γ(s), γ(t)) = |s − t|·ρ(a, b) for s, t ∈ [0, 1]. γ(0) = Z_a point by point,
/// γ(1) = Z_b* (b in a's frame). t outside [0, 1] extrapolates along the same
/// great circle. The result is renormalised to unit norm (removing rounding drift).
///
/// # Panics
/// When the point counts differ or t is not finite; see [`try_geodesic`].
#[must_use]
pub fn geodesic<const M: usize>(a: &PreShape<M>, b: &PreShape<M>, t: f64) -> PreShape<M> {
    match try_geodesic(a, b, t) {
        Ok(g) => g,
        Err(e) => panic!("geodesic: {e}"),
    }
}

/// [`geodesic`] that reports bad arguments as errors.
///
/// # Errors
/// [`KendallError::PointCountMismatch`]; [`KendallError::InvalidParameter`] when
/// t is NaN or infinite.
pub fn try_geodesic<const M: usize>(
    a: &PreShape<M>,
    b: &PreShape<M>,
    t: f64,
) -> Result<PreShape<M>, KendallError> {
    check_counts(a.len(), b.len())?;
    if !t.is_finite() {
        return Err(KendallError::InvalidParameter {
            name: "t",
            value: t,
            expected: "a finite number",
        });
    }
    if M == 2 {
        let mut out = vec![Point::<M>::zeros(); a.len()];
        planar::geodesic_of(a.points(), b.points(), t, &mut out);
        return Ok(PreShape::from_unit(out));
    }
    let r = rotation_of(a.points(), b.points());
    let mut out = apply(b.points(), &r);
    let chord = a
        .points()
        .iter()
        .zip(&out)
        .map(|(p, q)| (p - q).norm_squared())
        .sum::<f64>()
        .sqrt();
    let (wa, wb) = slerp_weights(chord_to_angle(chord), t);
    for (o, p) in out.iter_mut().zip(a.points()) {
        *o = p * wa + *o * wb;
    }
    debug_assert!(frobenius_norm(&out) > 0.5);
    Ok(PreShape::from_centred(out))
}
