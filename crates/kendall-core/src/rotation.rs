//! Optimal Procrustes rotation in SO(M) (Eqs. 8–9), dispatched per dimension.
//!
//! Conventions: a configuration is a k×M matrix with one point per row, and a
//! rotation R acts on the right, X ↦ X·R, i.e. on each point (a column vector
//! here) as p ↦ Rᵀ·p. In 2D, R is the matrix of the angle θ returned by
//! [`crate::planar::rotation_angle`]: R = [[cos θ, −sin θ], [sin θ, cos θ]].

use crate::error::check_counts;
use crate::{KendallError, Point, PreShape, Rotation, planar, spatial};

/// The rotation R ∈ SO(M) minimising ‖Z_a − Z_b·R‖_F, so that a ≈ b·R (rows are points).
///
/// With the cross-covariance H = Z_bᵀ Z_a = Σⱼ z_b,j z_a,jᵀ and its SVD
/// H = U Σ Vᵀ, the minimiser over O(M) is U Vᵀ; when det(U Vᵀ) < 0 that is a
/// reflection, and the minimiser over SO(M) flips the singular vector of the
/// smallest singular value: R = U diag(1, …, 1, −1) Vᵀ (Kabsch). The result is
/// never a reflection, also when b is a mirror image of a.
///
/// - 2D uses the closed form (no SVD): R is the rotation by
///   θ = arg Σⱼ conj(z_a,j) z_b,j ([`crate::planar`]).
/// - 3D uses the polar factor of the 3×3 matrix H by Newton iteration when
///   det H > 0 (then U Vᵀ is already proper), and the SVD otherwise.
///
/// When H = 0 (in 2D: a and b orthogonal for every rotation) every rotation is
/// optimal and the identity is returned.
///
/// # Panics
/// When the point counts differ; see [`try_optimal_rotation`].
#[must_use]
pub fn optimal_rotation<const M: usize>(a: &PreShape<M>, b: &PreShape<M>) -> Rotation<M> {
    match try_optimal_rotation(a, b) {
        Ok(r) => r,
        Err(e) => panic!("optimal_rotation: {e}"),
    }
}

/// [`optimal_rotation`] that reports mismatched point counts as an error.
///
/// # Errors
/// [`KendallError::PointCountMismatch`].
pub fn try_optimal_rotation<const M: usize>(
    a: &PreShape<M>,
    b: &PreShape<M>,
) -> Result<Rotation<M>, KendallError> {
    check_counts(a.len(), b.len())?;
    Ok(rotation_of(a.points(), b.points()))
}

/// The optimal rotation of two equally long point slices (pre-shapes, unchecked).
///
/// `M` is a constant, so the branch is resolved at compile time.
pub(crate) fn rotation_of<const M: usize>(a: &[Point<M>], b: &[Point<M>]) -> Rotation<M> {
    if M == 2 {
        let (re, im) = planar::inner_of(a, b);
        let (c, s) = planar::unit_phase(re, im);
        let r2 = [[c, -s], [s, c]];
        Rotation::<M>::from_fn(|i, j| r2[i][j])
    } else {
        let r3 = spatial::rotation_of(a, b);
        Rotation::<M>::from_fn(|i, j| r3[(i, j)])
    }
}

/// The rows of `points` times R: each point p becomes Rᵀ·p.
pub(crate) fn apply<const M: usize>(points: &[Point<M>], r: &Rotation<M>) -> Vec<Point<M>> {
    points.iter().map(|p| r.tr_mul(p)).collect()
}

/// ‖Z_a − Z_b·R‖_F, the chord between a and the rotated b.
///
/// Four partial sums: a single accumulator would make the loop latency-bound.
pub(crate) fn chord<const M: usize>(a: &[Point<M>], b: &[Point<M>], r: &Rotation<M>) -> f64 {
    const LANES: usize = 4;
    let mut acc = [0.0; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (pa, pb) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += (pa[l] - r.tr_mul(&pb[l])).norm_squared();
        }
    }
    for (l, (pa, pb)) in ra.iter().zip(rb).enumerate() {
        acc[l] += (pa - r.tr_mul(pb)).norm_squared();
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])).sqrt()
}
