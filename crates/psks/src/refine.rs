//! The optional final refinement (see [`crate::Refine`]): affine identity and
//! expression weights with a ridge prior toward the path search's solution.
//!
//! One weight step solves, for centred columns `a_n` (the projected, centred
//! landmark set of candidate n, 2·68 numbers) and the centred image landmarks b,
//!
//! ```text
//! min_w ‖A w − b‖² + λ ‖w − w₀‖²   subject to 1ᵀw = 1,     λ = ridge · tr(P AᵀA P) / n,
//! ```
//!
//! `P = I − 11ᵀ/n` the projection onto the constraint plane, so
//! `tr(P AᵀA P) = Σ_n ‖a_n − ā‖²`: the spread of the candidates around their mean,
//! which is what w can change (`ā`, the common part of every face, is fixed by
//! `1ᵀw = 1`). Scaling by `tr(AᵀA)` instead would make the prior ~100× stronger,
//! since the candidates differ by a few per cent of a face.
//!
//! Centring eliminates the translation exactly: with `1ᵀw = 1` the centroid of
//! `Σ_n w_n P_n` is `Σ_n w_n centroid(P_n)`, so the best translation for any w is
//! the difference of centroids. The KKT system `[N 1; 1ᵀ 0] [w; μ] = [Aᵀb + λw₀; 1]`,
//! `N = AᵀA + λI` (symmetric positive definite for λ > 0), is solved with one
//! Cholesky factorisation: `w = u − μ v` with `u = N⁻¹(Aᵀb + λw₀)`, `v = N⁻¹1`,
//! `μ = (1ᵀu − 1) / 1ᵀv`.

use crate::camera::{Solved, solve};
use crate::energy::{K, Source, energy_of_score, moments, relative_shape, score};
use crate::options::Refine;
use crate::path::PathOutcome;
use crate::pose::{Vec3, camera_from_head, row, view_of_head};
use crate::view::ROTATION_ITERATIONS;
use model::FitError;
use nalgebra::{Cholesky, DMatrix, DVector};
use template::TemplateDb;

/// The final refinement of a solved path search `start` of `points`
/// ([`Refine`], whatever its `enabled`): affine α, then affine β, then the
/// view, roll, scale and translation, `rounds` times. Returns the round with
/// the lowest NME when it is lower than `start.nme` (its history has the
/// refined energy appended), otherwise `None`.
///
/// # Errors
/// [`FitError::DegenerateLandmarks`] when a round's projection has zero size.
pub(crate) fn refine(
    db: &TemplateDb,
    source: &Source,
    points: &[[f64; 2]; K],
    options: &Refine,
    start: &Solved,
) -> Result<Option<Solved>, FitError> {
    let (ni, ne) = (db.identity_count(), db.expression_count());
    let variant = source.variant;
    let mut target: Projected = [0.0; 2 * K];
    for (j, p) in points.iter().enumerate() {
        target[j] = p[0];
        target[K + j] = p[1];
    }
    centre(&mut target);
    let (alpha0, beta0) = (&start.outcome.alpha, &start.outcome.beta);
    let mut current = start.clone();
    let mut best: Option<Solved> = None;
    for _ in 0..options.rounds {
        // Candidates are blended in the head frame (Y_i = Σ_e β_e X_{i,e},
        // Z_e = Σ_i α_i X_{i,e}), then projected s·(q₁·Y, q₂·Y) and centred.
        let rotation = *current.placed.camera.rotation.matrix();
        let q = camera_from_head(&rotation);
        let (q1, q2) = (row(&q, 0), row(&q, 1));
        let s = current.placed.camera.scale;
        let column = |weights: &[f64], index: &dyn Fn(usize) -> (usize, usize)| {
            let mut y = [[0.0; 3]; K];
            for (n, &w) in weights.iter().enumerate() {
                if w != 0.0 {
                    let (i, e) = index(n);
                    for (acc, p) in y.iter_mut().zip(db.landmarks(i, e)) {
                        for (acc, p) in acc.iter_mut().zip(p) {
                            *acc += w * p;
                        }
                    }
                }
            }
            let mut p: Projected = [0.0; 2 * K];
            for (j, yj) in y.iter().enumerate() {
                let yj = Vec3::from(*yj);
                p[j] = s * q1.dot(&yj);
                p[K + j] = s * q2.dot(&yj);
            }
            centre(&mut p);
            (y, p)
        };
        let beta = current.outcome.beta.clone();
        let columns: Vec<Projected> = (0..ni).map(|i| column(&beta, &|e| (i, e)).1).collect();
        let Some(alpha) = constrained_ridge(&columns, &target, alpha0, options.ridge) else {
            break;
        };
        let (z, columns): (Vec<_>, Vec<Projected>) =
            (0..ne).map(|e| column(&alpha, &|i| (i, e))).unzip();
        let Some(beta) = constrained_ridge(&columns, &target, beta0, options.ridge) else {
            break;
        };
        // X(α, β) = Σ_e β_e Z_e.
        let mut x = [[0.0; 3]; K];
        for (ze, &b) in z.iter().zip(&beta) {
            for (acc, p) in x.iter_mut().zip(ze) {
                for (acc, p) in acc.iter_mut().zip(p) {
                    *acc += b * p;
                }
            }
        }
        // The view for the new shape, from the current one (as after a path step).
        let shape = relative_shape(variant, &x);
        let m = moments(source, &shape);
        let (view, sc) = crate::view::refine(
            |v| score(variant, &m, v),
            view_of_head(&rotation),
            ROTATION_ITERATIONS,
        );
        let mut history = start.outcome.history.clone();
        history.push(energy_of_score(variant, sc));
        current = solve(
            points,
            &x,
            PathOutcome {
                alpha,
                beta,
                view,
                path: start.outcome.path.clone(),
                history,
            },
        )?;
        if best.as_ref().is_none_or(|b| current.nme < b.nme) {
            best = Some(current.clone());
        }
    }
    Ok(best.filter(|b| b.nme < start.nme))
}

/// A centred projected landmark set: x coordinates `[0, K)`, y coordinates `[K, 2K)`.
pub(crate) type Projected = [f64; 2 * K];

/// Subtracts the centroid of each coordinate.
pub(crate) fn centre(p: &mut Projected) {
    for c in 0..2 {
        let m = p[c * K..(c + 1) * K].iter().sum::<f64>() / K as f64;
        p[c * K..(c + 1) * K].iter_mut().for_each(|x| *x -= m);
    }
}

/// The constrained ridge solution of the module docs; `None` when the columns
/// are all zero or the solution is not finite.
pub(crate) fn constrained_ridge(
    columns: &[Projected],
    target: &Projected,
    prior: &[f64],
    ridge: f64,
) -> Option<Vec<f64>> {
    let n = columns.len();
    debug_assert_eq!(prior.len(), n);
    if n == 0 {
        return None;
    }
    let a = DMatrix::from_fn(2 * K, n, |r, c| columns[c][r]);
    // A general product (blocked, vectorised) is faster here than tr_mul's dot products.
    let mut normal = a.transpose() * &a;
    // tr(P N P) = tr N − 1ᵀN1 / n.
    let spread = normal.trace() - normal.sum() / n as f64;
    if !(spread > 0.0 && spread.is_finite()) {
        return None;
    }
    let lambda = ridge * spread / n as f64;
    for d in 0..n {
        normal[(d, d)] += lambda;
    }
    let b = DVector::from_column_slice(target);
    let w0 = DVector::from_column_slice(prior);
    let rhs = a.tr_mul(&b) + w0 * lambda;
    let chol = Cholesky::new(normal)?;
    let u = chol.solve(&rhs);
    let v = chol.solve(&DVector::from_element(n, 1.0));
    let (su, sv) = (u.sum(), v.sum());
    if !(sv.abs() > 0.0) {
        return None;
    }
    let mu = (su - 1.0) / sv;
    let w: Vec<f64> = (u - v * mu).iter().copied().collect();
    w.iter().all(|x| x.is_finite()).then_some(w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn column(seed: u64) -> Projected {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut p = [0.0; 2 * K];
        for x in &mut p {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            *x = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        }
        centre(&mut p);
        p
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// The solution sums to 1, recovers an exact affine combination when the
        /// ridge is tiny, and the objective is no worse than at the prior.
        #[test]
        fn solves_the_constrained_problem(seed in 0u64..1000, n in 2usize..12, ridge in 1e-6f64..10.0) {
            let cols: Vec<Projected> = (0..n).map(|i| column(seed * 31 + i as u64)).collect();
            let truth: Vec<f64> = (0..n).map(|i| if i == 0 { 2.0 } else if i == 1 { -1.0 } else { 0.0 }).collect();
            let mut target = [0.0; 2 * K];
            for (c, w) in cols.iter().zip(&truth) {
                for (t, x) in target.iter_mut().zip(c) { *t += w * x; }
            }
            let prior = vec![1.0 / n as f64; n];
            let w = constrained_ridge(&cols, &target, &prior, ridge).unwrap();
            prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            let mut mean = [0.0; 2 * K];
            for c in &cols {
                for (m, x) in mean.iter_mut().zip(c) { *m += x / n as f64; }
            }
            let spread: f64 = cols
                .iter()
                .map(|c| c.iter().zip(&mean).map(|(x, m)| (x - m).powi(2)).sum::<f64>())
                .sum();
            let lambda = ridge * spread / n as f64;
            let objective = |w: &[f64]| {
                let mut r = target;
                for (c, wi) in cols.iter().zip(w) {
                    for (t, x) in r.iter_mut().zip(c) { *t -= wi * x; }
                }
                r.iter().map(|x| x * x).sum::<f64>()
                    + lambda * w.iter().zip(&prior).map(|(a, b)| (a - b).powi(2)).sum::<f64>()
            };
            prop_assert!(objective(&w) <= objective(&prior) + 1e-9);
            // Optimality: a feasible perturbation (sum zero) never lowers the objective.
            for k in 1..n {
                let mut p = w.clone();
                p[0] += 1e-4;
                p[k] -= 1e-4;
                prop_assert!(objective(&p) >= objective(&w) - 1e-12);
            }
            if ridge < 1e-5 {
                for (a, b) in w.iter().zip(&truth) { prop_assert!((a - b).abs() < 1e-2, "{a} {b}"); }
            }
        }
    }

    #[test]
    fn equal_columns_have_no_solution() {
        // Nothing for the weights to choose between: no spread, no scale for λ.
        assert!(constrained_ridge(&[column(2); 3], &column(1), &[0.5, 0.25, 0.25], 0.1).is_none());
        assert!(constrained_ridge(&[], &column(1), &[], 0.1).is_none());
    }
}
