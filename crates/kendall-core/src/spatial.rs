//! The 3D Procrustes rotation from the 3×3 cross-covariance H.
//!
//! When det H > 0 (the usual case: b is not closer to a mirror image of a) the
//! optimal rotation is the orthogonal polar factor of H, found by a few scaled
//! Newton steps (about twice as fast as the SVD); otherwise, and for nearly
//! rank-deficient H, the SVD with Kabsch's reflection fix.

use nalgebra::{Matrix3, Rotation3, Vector3, linalg::SVD};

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
    polar_rotation(&h).unwrap_or_else(|| polished(svd_rotation(&h), &h))
}

/// One Newton step towards the optimum from a rotation R near it: the SVD
/// leaves errors of ~ε·σ₁/σ₂ in R when H is rank-deficient (e.g. three points,
/// or any planar configuration), which the distance of a configuration to
/// itself shows as ~10⁻¹² instead of 0.
///
/// At the optimum S = Rᵀ H is symmetric. With R ← R·exp([ω]×), S changes by
/// −[ω]× S to first order, and the antisymmetric part W = (S − Sᵀ)/2 vanishes
/// when [ω]× S + S [ω]× = 2W. For symmetric S that is
/// ((tr S) I − S) ω = 2 axial(W), whose matrix has eigenvalues σᵢ + σⱼ (the
/// smallest one signed when the reflection was removed): nonsingular unless
/// the points are collinear, where the rotation about the line is arbitrary
/// and R is returned as it is.
fn polished(r: Matrix3<f64>, h: &Matrix3<f64>) -> Matrix3<f64> {
    let s = r.transpose() * h;
    let sym = (s + s.transpose()) * 0.5;
    let w = s - s.transpose(); // 2W
    let rhs = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
    let lhs = Matrix3::identity() * sym.trace() - sym;
    // σ₂ + σ₃ relative to σ₁: below 10⁻⁸ the configuration is collinear to
    // within the step's own accuracy.
    let Some(chol) = lhs.cholesky() else {
        return r;
    };
    let d = chol.l_dirty().diagonal();
    if d.min() <= 1e-4 * d.max() {
        return r;
    }
    let omega = chol.solve(&rhs);
    r * Rotation3::new(omega).into_inner()
}

/// R = U diag(1, 1, ±1) Vᵀ from the SVD H = U Σ Vᵀ: the general case, also for
/// det H ≤ 0 and rank-deficient H.
fn svd_rotation(h: &Matrix3<f64>) -> Matrix3<f64> {
    let h = *h;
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

/// The orthogonal polar factor U Vᵀ of H when det H > 0 (then it is the optimal
/// rotation itself, no reflection to remove), by scaled Newton iteration
/// X ← (γX + X⁻ᵀ/γ)/2, γ = (‖X⁻¹‖/‖X‖)^½ (Higham 1986): quadratic convergence,
/// a handful of 3×3 inversions instead of an SVD.
///
/// None — and the caller takes the SVD — when det H ≤ 0 (a reflection would be
/// nearer, the smallest singular direction must flip), when H is singular to
/// rounding, or if the iteration does not settle.
///
/// Ill-conditioned but nonsingular H (σ₃/σ₁ down to ~10⁻¹³, e.g. one point
/// far from all others) stays here on purpose: the iteration resolves the
/// small singular directions to full relative accuracy, where the SVD leaves
/// errors of ~ε·σ₁ in them (the distance of such a configuration to itself
/// came out 4·10⁻⁶ instead of 0).
fn polar_rotation(h: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let scale = h.norm();
    // det H / (‖H‖·‖cof H‖) ~ σ₃/σ₁: below 1e-13 H is rank-deficient to
    // rounding and the rotation ill-determined: the SVD handles that case.
    // H is finite (so are these): the comparison is total.
    let cof = cofactors(h);
    if h.row(0).dot(&cof.row(0)) <= 1e-13 * scale * cof.norm() {
        return None;
    }
    let mut x = h / scale;
    for _ in 0..MAX_NEWTON {
        // X⁻ᵀ = cof(X) / det X, with det X = Σⱼ x₀ⱼ cof₀ⱼ.
        let cof = cofactors(&x);
        let det = x.row(0).dot(&cof.row(0));
        if det <= 0.0 {
            return None;
        }
        let inv_t = cof * (1.0 / det);
        // γ = (‖X⁻¹‖/‖X‖)^½ from squared norms: one double square root.
        let gamma = (inv_t.norm_squared() / x.norm_squared()).sqrt().sqrt();
        let next = (x * gamma + inv_t * (1.0 / gamma)) * 0.5;
        let step2 = (next - x).norm_squared();
        x = next;
        if step2 < 1e-30 {
            return Some(x);
        }
    }
    None
}

/// The cofactor matrix C of X, Cᵢⱼ = (−1)^{i+j} minorᵢⱼ (so X⁻¹ = Cᵀ / det X).
fn cofactors(x: &Matrix3<f64>) -> Matrix3<f64> {
    let m = |r0: usize, r1: usize, c0: usize, c1: usize| {
        x[(r0, c0)] * x[(r1, c1)] - x[(r0, c1)] * x[(r1, c0)]
    };
    Matrix3::new(
        m(1, 2, 1, 2),
        -m(1, 2, 0, 2),
        m(1, 2, 0, 1),
        -m(0, 2, 1, 2),
        m(0, 2, 0, 2),
        -m(0, 2, 0, 1),
        m(0, 1, 1, 2),
        -m(0, 1, 0, 2),
        m(0, 1, 0, 1),
    )
}

/// Newton steps before giving up on [`polar_rotation`]; ~10 suffice for any
/// condition number the determinant test lets through.
const MAX_NEWTON: usize = 20;

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        #[test]
        fn polar_iteration_equals_the_svd_rotation(v in prop::array::uniform9(-1.0..1.0f64), e in -6.0..0.0f64) {
            // Random H, with its third column shrunk to spread the condition numbers.
            let mut h = Matrix3::from_column_slice(&v);
            h.column_mut(2).scale_mut(10f64.powf(e));
            let by_svd = svd_rotation(&h);
            let well_conditioned = h.determinant() > 1e-9 * h.norm().powi(3);
            match polar_rotation(&h) {
                // Where the SVD is accurate, both agree.
                Some(r) if well_conditioned => prop_assert!((r - by_svd).amax() < 1e-9, "{r} vs {by_svd}"),
                // Elsewhere the polar factor is still a rotation.
                Some(r) => {
                    prop_assert!((r.transpose() * r - Matrix3::identity()).amax() < 1e-12);
                    prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
                }
                None => prop_assert!(!well_conditioned),
            }
            prop_assert!((by_svd.determinant() - 1.0).abs() < 1e-12);
        }

        #[test]
        fn a_planar_configuration_is_rotated_onto_itself_to_rounding(
            pts in prop::collection::vec(prop::array::uniform2(-10.0..10.0f64), 3..12),
            axis in prop::array::uniform3(-1.0..1.0f64),
        ) {
            // Points in a tilted plane: H = Aᵀ A has rank 2, the SVD path runs,
            // and the rotation of a configuration onto itself is the identity,
            // to rounding amplified by H's in-plane condition σ₁/σ₂ (nearly
            // collinear points leave the rotation about their line barely
            // determined). Without the polish step, three points with
            // σ₁/σ₂ ≈ 176 came out at 7.8·10⁻¹³, over this bound's 2.6·10⁻¹³.
            let tilt = Rotation3::new(Vector3::from(axis));
            let a: Vec<Point<3>> = pts.iter().map(|p| tilt * Vector3::new(p[0], p[1], 0.0)).collect();
            let h: Matrix3<f64> = a.iter().map(|p| p * p.transpose()).sum();
            let mut sv = h.singular_values();
            sv.as_mut_slice().sort_by(|x, y| y.total_cmp(x));
            let condition = sv[0] / sv[1].max(f64::MIN_POSITIVE);
            let r = rotation_of(&a, &a);
            let err = (r - Matrix3::identity()).amax();
            let bound = 1e-13 + 4.0 * f64::EPSILON * condition;
            prop_assert!(err < bound, "R − I = {err:e}, σ₁/σ₂ = {condition:e}");
        }
    }
}
