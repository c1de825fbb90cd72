//! Optimal Procrustes rotation in SO(M) (Eqs. 8–9).

use crate::{KendallError, PreShape, Rotation};

/// The rotation R in SO(M) minimising ‖a − b R‖_F (rows are points), never a reflection.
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
    if a.len() != b.len() {
        return Err(KendallError::PointCountMismatch { left: a.len(), right: b.len() });
    }
    // M = Z_bᵀ Z_a = Σ b_j a_jᵀ; R = U diag(1,…,det) Vᵀ maps b onto a as b R.
    let mut m = Rotation::<M>::zeros();
    for (pa, pb) in a.points().iter().zip(b.points()) {
        m += pb * pa.transpose();
    }
    // (skeleton: a dynamic SVD; const-generic SVD needs per-dimension impls.)
    let svd = nalgebra::DMatrix::from_fn(M, M, |i, j| m[(i, j)]).svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Ok(Rotation::<M>::identity());
    };
    let mut d = nalgebra::DMatrix::<f64>::identity(M, M);
    if (&u * &v_t).determinant() < 0.0 {
        d[(M - 1, M - 1)] = -1.0;
    }
    let r = u * d * v_t;
    Ok(Rotation::<M>::from_fn(|i, j| r[(i, j)]))
}
