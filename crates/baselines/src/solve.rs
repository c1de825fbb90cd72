//! The shared pieces of both fits: the landmark checks, the scaled
//! orthographic camera estimate (eos's affine camera), and the regularised
//! linear least-squares solves.

use crate::BaselineError;
use bilinear::{Camera, Projection};
use dlm::LANDMARK_COUNT;
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, Vector3};

const K: usize = LANDMARK_COUNT;

/// Checks the landmarks and returns their outer inter-ocular distance (pixels).
///
/// # Errors
/// [`BaselineError::DegenerateLandmarks`] for a non-finite point or coincident
/// outer eye corners (36, 45).
pub fn inter_ocular(points: &[[f64; 2]; K]) -> Result<f64, BaselineError> {
    if let Some(j) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(BaselineError::DegenerateLandmarks(format!(
            "point {j} = {:?} is not finite",
            points[j]
        )));
    }
    let iod = (points[36][0] - points[45][0]).hypot(points[36][1] - points[45][1]);
    if !(iod > 0.0) {
        return Err(BaselineError::DegenerateLandmarks(
            "the outer eye corners (36, 45) coincide: no inter-ocular distance".into(),
        ));
    }
    Ok(iod)
}

/// The checks both fits' options share: at least one iteration, and each
/// named weight finite and ≥ 0.
///
/// # Errors
/// [`BaselineError::InvalidFitOptions`] naming the first bad value.
pub fn check_options(iterations: usize, weights: &[(&str, f64)]) -> Result<(), BaselineError> {
    if iterations == 0 {
        return Err(BaselineError::InvalidFitOptions(
            "iterations must be ≥ 1".into(),
        ));
    }
    match weights.iter().find(|(_, v)| !(*v >= 0.0 && v.is_finite())) {
        Some((name, v)) => Err(BaselineError::InvalidFitOptions(format!(
            "{name} = {v} must be finite and ≥ 0"
        ))),
        None => Ok(()),
    }
}

/// The start both fits share: the landmarks' inter-ocular distance (checked,
/// [`inter_ocular`]) and the prior scale `σ² = (noise_iod · IOD)²` pixels².
///
/// # Errors
/// As [`inter_ocular`].
pub fn noise_scale(points: &[[f64; 2]; K], noise_iod: f64) -> Result<(f64, f64), BaselineError> {
    let iod = inter_ocular(points)?;
    Ok((iod, (noise_iod * iod).powi(2)))
}

/// The error of a camera or solve that found no extent in the landmarks.
pub(crate) fn no_extent() -> BaselineError {
    BaselineError::DegenerateLandmarks("the landmarks have no extent".into())
}

/// The model points `x` (all rows) at the correspondences `corr`, projected.
pub(crate) fn project_rows(camera: &Camera, x: &[f64], corr: &[usize; K]) -> Vec<[f64; 2]> {
    at_rows(x, corr)
        .into_iter()
        .map(|p| camera.project(p))
        .collect()
}

/// The scaled orthographic camera of model points `x` (head frame) seen at
/// `points`, as eos estimates it: the affine camera `b ≈ M X + t` by linear
/// least squares (`M = (Σ b̃ X̃ᵀ)(Σ X̃ X̃ᵀ)⁻¹` on centred points, the Gold
/// Standard algorithm's solution), then its rows made a scaled rotation: with
/// this project's convention `pixel = (s·(R X)_x + t_x, −s·(R X)_y + t_y)`,
/// `r₀ = m₀`, `r₁ = −m₁`, `s = (‖r₀‖ + ‖r₁‖)/2` and `R` the rotation nearest
/// (SVD) to `[r₀/‖r₀‖; r₁/‖r₁‖; r₀ × r₁/‖r₀ × r₁‖]`; then `t` the centroid
/// offset. `steps` Gauss–Newton steps of the six pose parameters follow
/// (`bilinear::camera::refine_pose`; 0 = the linear estimate alone).
///
/// `None` when the points have no 3D extent or the estimate is degenerate.
#[must_use]
pub fn scaled_orthographic(x: &[[f64; 3]], points: &[[f64; 2]], steps: usize) -> Option<Camera> {
    let n = x.len() as f64;
    let xm = x
        .iter()
        .fold(Vector3::zeros(), |a, p| a + Vector3::from(*p))
        / n;
    let bm = points
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0], a[1] + p[1]]);
    let bm = [bm[0] / n, bm[1] / n];
    let mut sxx = Matrix3::<f64>::zeros();
    let mut sbx = [Vector3::<f64>::zeros(); 2];
    for (p, b) in x.iter().zip(points) {
        let d = Vector3::from(*p) - xm;
        sxx += d * d.transpose();
        sbx[0] += d * (b[0] - bm[0]);
        sbx[1] += d * (b[1] - bm[1]);
    }
    let inv = sxx.try_inverse()?;
    let m0 = inv * sbx[0];
    let m1 = inv * sbx[1];
    let (r0, r1) = (m0, -m1);
    let (n0, n1) = (r0.norm(), r1.norm());
    let r2 = r0.cross(&r1);
    let n2 = r2.norm();
    if !(n0 > 0.0 && n1 > 0.0 && n2 > 0.0) {
        return None;
    }
    let a = Matrix3::from_rows(&[
        (r0 / n0).transpose(),
        (r1 / n1).transpose(),
        (r2 / n2).transpose(),
    ]);
    let svd = a.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u = u;
        u.column_mut(2).neg_mut();
        r = u * vt;
    }
    let rotation = Rotation3::from_matrix_unchecked(r);
    let scale = 0.5 * (n0 + n1);
    let y = rotation * xm;
    let translation = [bm[0] - scale * y.x, bm[1] + scale * y.y];
    let mut camera = Camera {
        rotation,
        projection: Projection::ScaledOrthographic { scale, translation },
    };
    if !(scale.is_finite() && translation.iter().all(|t| t.is_finite())) {
        return None;
    }
    bilinear::camera::refine_pose(&mut camera, x, points, steps);
    Some(camera)
}

/// The design matrix of a linear model part under a scaled orthographic
/// camera: row `2j + i` of column k is `(∂π/∂X)_i · col_k[corr_j]`, where
/// `cols` holds the columns at every row (`k·3S + 3·row + c`).
pub(crate) fn design(camera: &Camera, cols: &[f64], s3: usize, corr: &[usize; K]) -> DMatrix<f64> {
    let count = cols.len() / s3.max(1);
    let jac = camera.jacobian([0.0; 3]);
    DMatrix::from_fn(2 * K, count, |row, k| {
        let (j, i) = (row / 2, row % 2);
        let o = k * s3 + 3 * corr[j];
        jac[i][0] * cols[o] + jac[i][1] * cols[o + 1] + jac[i][2] * cols[o + 2]
    })
}

/// `y = b − π(base)` at the correspondences (136 values, x then y per point).
pub(crate) fn residual(
    camera: &Camera,
    base: &[f64],
    corr: &[usize; K],
    points: &[[f64; 2]; K],
) -> DVector<f64> {
    DVector::from_fn(2 * K, |row, _| {
        let (j, i) = (row / 2, row % 2);
        let o = 3 * corr[j];
        points[j][i] - camera.project([base[o], base[o + 1], base[o + 2]])[i]
    })
}

/// The regularised least-squares solution
/// `argmin ‖A w − y‖² + Σ_k λ_k (w_k − μ_k)²`:
/// `(AᵀA + Λ) w = Aᵀy + Λ μ` (Cholesky). `None` when the system is singular
/// or the solution not finite.
pub(crate) fn ridge(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    lambda: &[f64],
    mu: &[f64],
) -> Option<Vec<f64>> {
    let (m, rhs) = normal_equations(a, y, lambda, mu);
    let w = m.cholesky()?.solve(&rhs);
    w.iter()
        .all(|v| v.is_finite())
        .then(|| w.as_slice().to_vec())
}

fn normal_equations(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    lambda: &[f64],
    mu: &[f64],
) -> (DMatrix<f64>, DVector<f64>) {
    // Aᵀ A through the matrix product (blocked, vectorised).
    let at = a.transpose();
    let mut m = &at * a;
    let mut rhs = &at * y;
    for k in 0..lambda.len() {
        m[(k, k)] += lambda[k];
        rhs[k] += lambda[k] * mu[k];
    }
    (m, rhs)
}

/// One Gauss–Newton step of the pose and a linear model part together: the
/// face is `X = base + Σ_k w_k col_k` (`cols` at every row, as [`design`]), the
/// residual `b − π(X)` at the correspondences is linearised in the six pose
/// parameters (`bilinear::camera::pose_rows`) and is linear in `w`, and the
/// prior `Σ_k λ_k (w_k − μ_k)²` holds on `w`: one regularised least-squares
/// solve for `(δpose, w)`. Returns the moved camera and the new `w`; `None`
/// when the system is singular or the step leaves the valid range.
#[allow(clippy::too_many_arguments)]
pub(crate) fn pose_and_part(
    camera: &Camera,
    base: &[f64],
    cols: &[f64],
    s3: usize,
    corr: &[usize; K],
    points: &[[f64; 2]; K],
    w: &[f64],
    lambda: &[f64],
    mu: &[f64],
    nonnegative_from: Option<usize>,
) -> Option<(Camera, Vec<f64>)> {
    let k = w.len();
    let mut x = base.to_vec();
    for (c, &wc) in w.iter().enumerate() {
        for (x, v) in x.iter_mut().zip(&cols[c * s3..(c + 1) * s3]) {
            *x += wc * v;
        }
    }
    let part = design(camera, cols, s3, corr);
    let y = residual(camera, &x, corr, points);
    let mut a = DMatrix::<f64>::zeros(2 * K, 6 + k);
    for j in 0..K {
        let o = 3 * corr[j];
        let rows = bilinear::camera::pose_rows(camera, [x[o], x[o + 1], x[o + 2]]);
        for i in 0..2 {
            for p in 0..6 {
                a[(2 * j + i, p)] = rows[i][p];
            }
        }
    }
    a.columns_mut(6, k).copy_from(&part);
    // The pose is free (a whisker of damping); the part's prior is on w = w₀ + δw.
    let damp = 1e-9 * a.columns(0, 6).norm_squared().max(1e-300);
    let mut lam = vec![damp; 6];
    lam.extend_from_slice(lambda);
    let mut centre = vec![0.0; 6];
    centre.extend(mu.iter().zip(w).map(|(m, w)| m - w));
    let mut delta = ridge(&a, &y, &lam, &centre)?;
    if let Some(from) = nonnegative_from {
        // w_k ≥ 0 for k ≥ from: when the free solution breaks it, projected
        // coordinate descent on the same normal equations from its clamp.
        let lower: Vec<f64> = (0..6 + k)
            .map(|q| {
                if q >= 6 + from {
                    -w[q - 6]
                } else {
                    f64::NEG_INFINITY
                }
            })
            .collect();
        if delta.iter().zip(&lower).any(|(d, l)| d < l) {
            delta = bounded(&a, &y, &lam, &centre, &lower)?;
        }
    }
    let moved = bilinear::camera::apply_delta(camera, &delta[..6])?;
    let next = w.iter().zip(&delta[6..]).map(|(w, d)| w + d).collect();
    Some((moved, next))
}

/// [`ridge`] with `w ≥ lower` (entrywise; `−∞` for a free entry). The free
/// entries F are eliminated (Schur complement of the normal equations
/// `M w = g`: `S = M_BB − M_BF M_FF⁻¹ M_FB`, `h = g_B − M_BF M_FF⁻¹ g_F`), the
/// small bounded problem `S w_B = h, w_B ≥ lower_B` is solved by an active
/// set (entries that break their bound are fixed at it; a fixed entry whose
/// gradient points inwards is released, the largest first; at most `4|B|`
/// rounds), then `w_F = M_FF⁻¹ (g_F − M_FB w_B)`.
fn bounded(
    a: &DMatrix<f64>,
    y: &DVector<f64>,
    lambda: &[f64],
    mu: &[f64],
    lower: &[f64],
) -> Option<Vec<f64>> {
    let (m, g) = normal_equations(a, y, lambda, mu);
    let n = g.len();
    let (fi, bi): (Vec<usize>, Vec<usize>) = (0..n).partition(|&k| lower[k] == f64::NEG_INFINITY);
    let pick = |rows: &[usize], cols: &[usize]| {
        DMatrix::from_fn(rows.len(), cols.len(), |i, j| m[(rows[i], cols[j])])
    };
    let (mff, mfb) = (pick(&fi, &fi), pick(&fi, &bi));
    let gf = DVector::from_fn(fi.len(), |i, _| g[fi[i]]);
    let gb = DVector::from_fn(bi.len(), |i, _| g[bi[i]]);
    let chol = mff.cholesky()?;
    let x_fb = chol.solve(&mfb);
    let x_g = chol.solve(&gf);
    let sm = pick(&bi, &bi) - mfb.transpose() * &x_fb;
    let h = gb - mfb.transpose() * &x_g;
    let lb: Vec<f64> = bi.iter().map(|&k| lower[k]).collect();
    let nb = bi.len();
    let mut fixed = vec![false; nb];
    let mut wb = vec![0.0; nb];
    for _ in 0..4 * nb.max(1) {
        let open: Vec<usize> = (0..nb).filter(|&k| !fixed[k]).collect();
        for k in 0..nb {
            if fixed[k] {
                wb[k] = lb[k];
            }
        }
        let sub = DMatrix::from_fn(open.len(), open.len(), |i, j| sm[(open[i], open[j])]);
        let rhs = DVector::from_fn(open.len(), |i, _| {
            let k = open[i];
            h[k] - (0..nb)
                .filter(|&l| fixed[l])
                .map(|l| sm[(k, l)] * lb[l])
                .sum::<f64>()
        });
        let sol = if open.is_empty() {
            DVector::zeros(0)
        } else {
            sub.cholesky()?.solve(&rhs)
        };
        let mut broke = false;
        for (i, &k) in open.iter().enumerate() {
            wb[k] = sol[i];
            if sol[i] < lb[k] {
                fixed[k] = true;
                broke = true;
            }
        }
        if broke {
            continue;
        }
        let grad = &h - &sm * DVector::from_column_slice(&wb);
        let release = (0..nb)
            .filter(|&k| fixed[k] && grad[k] > 1e-12 * sm[(k, k)].abs().max(1e-300))
            .max_by(|&p, &q| grad[p].total_cmp(&grad[q]));
        match release {
            Some(k) => fixed[k] = false,
            None => break,
        }
    }
    let wbv = DVector::from_column_slice(&wb);
    let wf = &x_g - &x_fb * &wbv;
    let mut w = vec![0.0; n];
    for (i, &k) in fi.iter().enumerate() {
        w[k] = wf[i];
    }
    for (i, &k) in bi.iter().enumerate() {
        w[k] = wb[i];
    }
    w.iter().all(|v| v.is_finite()).then_some(w)
}

/// Root-mean-square pixel residual of the model `x` (all rows) at the
/// correspondences.
pub(crate) fn rms(camera: &Camera, x: &[f64], corr: &[usize; K], points: &[[f64; 2]; K]) -> f64 {
    let s: f64 = corr
        .iter()
        .zip(points)
        .map(|(&r, b)| {
            let p = camera.project([x[3 * r], x[3 * r + 1], x[3 * r + 2]]);
            (p[0] - b[0]).powi(2) + (p[1] - b[1]).powi(2)
        })
        .sum();
    (s / K as f64).sqrt()
}

/// The model points `x` (all rows) at the correspondences.
pub(crate) fn at_rows(x: &[f64], corr: &[usize; K]) -> Vec<[f64; 3]> {
    corr.iter()
        .map(|&r| [x[3 * r], x[3 * r + 1], x[3 * r + 2]])
        .collect()
}

/// The eigen-decomposition of a symmetric Gram matrix, eigenvalues descending:
/// `(values, vectors as columns)`.
pub(crate) fn eigen_descending(gram: DMatrix<f64>) -> (Vec<f64>, DMatrix<f64>) {
    let n = gram.nrows();
    let eig = nalgebra::SymmetricEigen::new(gram);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let values = order.iter().map(|&k| eig.eigenvalues[k]).collect();
    let vectors = DMatrix::from_fn(n, n, |i, k| eig.eigenvectors[(i, order[k])]);
    (values, vectors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn affine_estimate_recovers_a_scaled_orthographic_camera() {
        let truth = Camera {
            rotation: model::head_rotation(0.4, -0.2, 0.1),
            projection: Projection::ScaledOrthographic {
                scale: 2000.0,
                translation: [320.0, 240.0],
            },
        };
        let x: Vec<[f64; 3]> = (0..30)
            .map(|k| {
                let t = f64::from(k);
                [
                    0.05 * (t * 0.7).sin(),
                    0.04 * (t * 1.3).cos(),
                    0.03 * (t * 0.37).sin(),
                ]
            })
            .collect();
        let b: Vec<[f64; 2]> = x.iter().map(|p| truth.project(*p)).collect();
        let c = scaled_orthographic(&x, &b, 0).unwrap();
        let angle = model::rotation_angle_between(&c.rotation, &truth.rotation);
        assert!(angle < 1e-9, "{angle}");
        for (p, q) in x.iter().zip(&b) {
            let r = c.project(*p);
            assert!((r[0] - q[0]).abs() < 1e-6 && (r[1] - q[1]).abs() < 1e-6);
        }
    }

    #[test]
    fn nonnegative_ridge_matches_the_unconstrained_one_inside_and_clamps_outside() {
        let a = DMatrix::from_fn(6, 2, |r, c| f64::from((r * 3 + c * 5) as u32 % 7) + 1.0);
        let y = &a * DVector::from_vec(vec![0.5, 2.0]);
        let lower = [f64::NEG_INFINITY, 0.0];
        let w = bounded(&a, &y, &[0.0, 0.0], &[0.0, 0.0], &lower).unwrap();
        assert!(
            (w[0] - 0.5).abs() < 1e-6 && (w[1] - 2.0).abs() < 1e-6,
            "{w:?}"
        );
        let y = &a * DVector::from_vec(vec![2.0, -1.0]);
        let w = bounded(&a, &y, &[0.0, 0.0], &[0.0, 0.0], &lower).unwrap();
        assert_eq!(w[1], 0.0);
        // The free entry is then the least-squares fit of column 0 alone.
        let col = a.column(0);
        let best = col.dot(&y) / col.dot(&col);
        assert!((w[0] - best).abs() < 1e-9, "{w:?} vs {best}");
        let u = ridge(&a, &y, &[0.0, 0.0], &[0.0, 0.0]).unwrap();
        assert!((u[1] + 1.0).abs() < 1e-9);
    }
}
