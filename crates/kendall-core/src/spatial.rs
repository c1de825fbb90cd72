//! The 3D Procrustes rotation through the SVD of the 3×3 cross-covariance.

use nalgebra::{Matrix3, linalg::SVD};

use crate::Point;

/// R ∈ SO(3) minimising ‖A − B·R‖_F for rows-as-points A, B (Kabsch).
///
/// Generic over M only so that the dimension dispatch in [`crate::rotation`]
/// can call it; it is reached for M = 3 alone.
pub(crate) fn rotation_of<const M: usize>(a: &[Point<M>], b: &[Point<M>]) -> Matrix3<f64> {
    debug_assert_eq!(M, 3);
    // H = Bᵀ A = Σⱼ bⱼ aⱼᵀ, accumulated in scalars (the compiler keeps them in registers).
    let mut h = [[0.0_f64; 3]; 3];
    for (pa, pb) in a.iter().zip(b) {
        for (i, row) in h.iter_mut().enumerate() {
            for (j, hij) in row.iter_mut().enumerate() {
                *hij += pb[i] * pa[j];
            }
        }
    }
    let h = Matrix3::from_fn(|i, j| h[i][j]);
    // Unordered: we only need the index of the smallest singular value.
    let svd = SVD::new_unordered(h, true, true);
    let (Some(mut u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Matrix3::identity();
    };
    if u.determinant() * v_t.determinant() < 0.0 {
        // The best proper rotation gives up the least: flip the direction of the
        // smallest singular value (Kabsch / Umeyama).
        let s = &svd.singular_values;
        let smallest = if s[0] <= s[1] && s[0] <= s[2] {
            0
        } else if s[1] <= s[2] {
            1
        } else {
            2
        };
        u.column_mut(smallest).neg_mut();
    }
    u * v_t
}
