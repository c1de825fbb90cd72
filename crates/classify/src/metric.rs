//! The pooled metric: distances to the labels measured against the spread of
//! the reference group itself.
//!
//! The paper's rule (nearest Fréchet mean in ρ) treats every direction of
//! shape space alike. A fitted face's expression model also moves where the
//! face model's identity basis cannot say the face's shape (on another face
//! model's neutral faces the fit puts a median 0.92 expression weight beyond
//! neutral), and a label such as `negative` is several expressions; both show
//! as spread of the label's members along a few directions. The pooled metric
//! discounts those directions:
//!
//! - coordinates: `c(x) = Qᵀ log_{x₀}(x)`, the log map at `x₀` (the common
//!   identity's first expression, neutral) projected onto an orthonormal
//!   basis `Q` of the directions the template's expressions move `x₀`
//!   (`log_{x₀}(x(e))` for each expression `e`), so only what expressions can
//!   move is compared;
//! - per label ℓ the mean `m_ℓ` of its members' coordinates, and the pooled
//!   within-label covariance `S = Σ_ℓ Σ_j (c_ℓj − m_ℓ)(c_ℓj − m_ℓ)ᵀ / (n − L)`;
//! - `S` shrunk toward `(tr S / p)·I` by Ledoit and Wolf's estimate of the
//!   intensity `a` (2004; no tuned constant): `Σ = (1 − a) S + a (tr S / p) I`;
//! - `d_ℓ(x) = √((c(x) − m_ℓ)ᵀ Σ⁻¹ (c(x) − m_ℓ))`, the nearest label wins.
//!
//! A group without spread (every label one member) has `S = 0`; the metric
//! is then Euclidean in the coordinates, ≈ ρ to the members.

use crate::ClassifyError;
use kendall_core::{PreShape3, Tangent};
use nalgebra::{DMatrix, DVector};

/// Singular values below this fraction of the largest are not directions.
const RANK_TOLERANCE: f64 = 1e-9;

/// Coordinates of expression models in the tangent space at `x₀`, restricted
/// to the template's expression directions.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ExpressionCoordinates {
    base: PreShape3,
    /// `3·68 × p`, orthonormal columns.
    basis: DMatrix<f64>,
}

fn flatten(t: &Tangent<3>) -> DVector<f64> {
    DVector::from_iterator(
        3 * t.len(),
        t.vectors().iter().flat_map(|v| [v[0], v[1], v[2]]),
    )
}

impl ExpressionCoordinates {
    /// The coordinates at `base` spanned by `directions` (the expression
    /// models of the template's expressions on the common identity).
    pub(crate) fn new(base: PreShape3, directions: &[PreShape3]) -> Result<Self, ClassifyError> {
        let shape = |source| ClassifyError::Shape {
            label: "expression directions".into(),
            source,
        };
        let columns = directions
            .iter()
            .map(|d| kendall_core::try_log(&base, d).map(|t| flatten(&t)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(shape)?;
        let dim = 3 * base.len();
        let basis = if columns.is_empty() {
            DMatrix::zeros(dim, 0)
        } else {
            let m = DMatrix::from_columns(&columns);
            let svd = m.svd(true, false);
            let top = svd.singular_values.iter().copied().fold(0.0, f64::max);
            let u = svd.u.ok_or_else(|| {
                ClassifyError::InvalidOptions("the expression directions have no basis".into())
            })?;
            let keep: Vec<usize> = (0..svd.singular_values.len())
                .filter(|&k| top > 0.0 && svd.singular_values[k] > RANK_TOLERANCE * top)
                .collect();
            DMatrix::from_fn(dim, keep.len(), |i, j| u[(i, keep[j])])
        };
        Ok(Self { base, basis })
    }

    /// The number of coordinates (the rank of the expression directions).
    pub(crate) fn dimension(&self) -> usize {
        self.basis.ncols()
    }

    /// `c(x) = Qᵀ log_{x₀}(x)`.
    pub(crate) fn of(&self, x: &PreShape3) -> Result<DVector<f64>, ClassifyError> {
        let t = kendall_core::try_log(&self.base, x).map_err(|source| ClassifyError::Shape {
            label: "input".into(),
            source,
        })?;
        Ok(self.basis.tr_mul(&flatten(&t)))
    }
}

/// The label means and the shrunk pooled covariance's inverse.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PooledMetric {
    coordinates: ExpressionCoordinates,
    means: Vec<DVector<f64>>,
    precision: DMatrix<f64>,
    shrinkage: f64,
}

/// Ledoit–Wolf's shrinkage intensity for centred samples `x` (one per row):
/// `min(b², d²) / d²` with `d² = ‖S_n − μI‖²`, `b² = Σ ‖x xᵀ − S_n‖² / n²`,
/// `S_n = XᵀX / n`, `μ = tr S_n / p` (Frobenius norms).
fn ledoit_wolf(x: &DMatrix<f64>) -> f64 {
    let (n, p) = x.shape();
    if n == 0 || p == 0 {
        return 1.0;
    }
    #[allow(clippy::cast_precision_loss)]
    let (nf, pf) = (n as f64, p as f64);
    let s = x.tr_mul(x) / nf;
    let mu = s.trace() / pf;
    let d2 = (&s - DMatrix::identity(p, p) * mu).norm_squared();
    if d2 <= 0.0 {
        return 1.0;
    }
    let b2 = x
        .row_iter()
        .map(|r| {
            let v = r.transpose();
            (&v * v.transpose() - &s).norm_squared()
        })
        .sum::<f64>()
        / (nf * nf);
    b2.min(d2) / d2
}

impl PooledMetric {
    /// The metric of a group: `members[ℓ]` are label ℓ's expression models.
    pub(crate) fn new(
        coordinates: ExpressionCoordinates,
        members: &[Vec<PreShape3>],
    ) -> Result<Self, ClassifyError> {
        let p = coordinates.dimension();
        let mut means = Vec::with_capacity(members.len());
        let mut centred: Vec<DVector<f64>> = Vec::new();
        for shapes in members {
            let c = shapes
                .iter()
                .map(|s| coordinates.of(s))
                .collect::<Result<Vec<_>, _>>()?;
            #[allow(clippy::cast_precision_loss)]
            let mean = c.iter().fold(DVector::zeros(p), |a, v| a + v) / c.len().max(1) as f64;
            centred.extend(c.iter().map(|v| v - &mean));
            means.push(mean);
        }
        let n = centred.len();
        let x = DMatrix::from_fn(n, p, |i, j| centred[i][j]);
        let dof = n.saturating_sub(members.len());
        let (covariance, shrinkage) = if dof == 0 || p == 0 {
            (DMatrix::identity(p, p), 1.0)
        } else {
            #[allow(clippy::cast_precision_loss)]
            let s = x.tr_mul(&x) / dof as f64;
            #[allow(clippy::cast_precision_loss)]
            let level = s.trace() / p as f64;
            if level > 0.0 {
                let a = ledoit_wolf(&x);
                (s * (1.0 - a) + DMatrix::identity(p, p) * (a * level), a)
            } else {
                (DMatrix::identity(p, p), 1.0)
            }
        };
        let precision = covariance.try_inverse().ok_or_else(|| {
            ClassifyError::InvalidOptions("the pooled covariance is singular".into())
        })?;
        Ok(Self {
            coordinates,
            means,
            precision,
            shrinkage,
        })
    }

    /// Ledoit–Wolf's intensity `a` the covariance was shrunk by.
    pub(crate) fn shrinkage(&self) -> f64 {
        self.shrinkage
    }

    /// `d_ℓ(x)` for every label, in group order.
    pub(crate) fn distances(&self, x: &PreShape3) -> Result<Vec<f64>, ClassifyError> {
        let c = self.coordinates.of(x)?;
        Ok(self
            .means
            .iter()
            .map(|m| {
                let d = &c - m;
                d.dot(&(&self.precision * &d)).max(0.0).sqrt()
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ledoit_wolf_is_small_for_many_isotropic_samples_and_large_for_few() {
        let mut rng = template::rng::SplitMix64::new(5);
        let sample = |n: usize, rng: &mut template::rng::SplitMix64| {
            DMatrix::from_fn(n, 4, |_, j| {
                let scale = [1.0, 2.0, 4.0, 8.0][j];
                scale * rng.range(-1.0, 1.0)
            })
        };
        let many = ledoit_wolf(&sample(4000, &mut rng));
        let few = ledoit_wolf(&sample(3, &mut rng));
        assert!(many < 0.05, "{many}");
        assert!(few > many, "{few} {many}");
        assert!((0.0..=1.0).contains(&few));
    }
}
