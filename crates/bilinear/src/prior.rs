//! The identity prior of the fit: `λ_a aᵀ P a` with `P = I` (the template's
//! own covariance, [`crate::basis`]) except along the **depth mode**.
//!
//! # The depth mode
//! `d` is the identity direction that best deepens the mean neutral face:
//! the least-squares coefficients of the displacement
//! `δ_j = (0, 0, z̄_j − z̄)` (every landmark row moved away from the landmarks'
//! mean depth in proportion to its own, a 1 % anisotropic depth scale per
//! unit) on the modes `H_{k,0}` at the 68 landmark rows. Along `d̂ = d/‖d‖`
//! the prior's variance is `g` times the template's
//! ([`crate::FitOptions::depth_mode_variance`]):
//!
//! ```text
//! P = I + (1/g − 1) d̂ d̂ᵀ.
//! ```
//!
//! Why: under a scaled orthographic camera a face's depth and its out-of-plane
//! angles trade against each other (a shallower face needs a larger turn for
//! the same foreshortening), and the landmarks hardly tell them apart, so
//! the prior decides. Another face model's landmarks sit deeper than the
//! template's (on the shared Surrey Face Model set the mouth corners lie
//! 0.065 IOD behind the inner landmarks' centroid, the template's 0.012), and
//! the template's prior held such faces near its own depth and turned them
//! further than they are (docs/crossmodel.md). The direction stays inside the
//! identity space, so the fitted mesh (regenerated through the identity
//! weights) is the face the fit scored.

use crate::basis::BilinearModel;
use dlm::LANDMARK_COUNT;
use nalgebra::{DMatrix, DVector};

/// The identity prior's precision `λ_a P` (see the module docs), applied to
/// the fit's normal equations and energy.
#[derive(Debug, Clone)]
pub(crate) struct IdentityPrior {
    lambda: f64,
    /// `d̂` and `1/g − 1`, or `None` when `g = 1` (`P = I`).
    depth: Option<(Vec<f64>, f64)>,
}

impl IdentityPrior {
    /// `λ_a P` for the model's depth mode at variance factor `g` (> 0).
    pub(crate) fn new(model: &BilinearModel, lambda: f64, g: f64) -> Self {
        let depth = if g == 1.0 {
            None
        } else {
            model.depth.clone().map(|d| (d, 1.0 / g - 1.0))
        };
        Self { lambda, depth }
    }

    /// `λ_a aᵀ P a`.
    pub(crate) fn energy(&self, a: &[f64]) -> f64 {
        let mut e: f64 = a.iter().map(|x| x * x).sum();
        if let Some((d, c)) = &self.depth {
            let p: f64 = d.iter().zip(a).map(|(d, a)| d * a).sum();
            e += c * p * p;
        }
        self.lambda * e
    }

    /// Adds `λ_a P` to the block of `normal` at `offset` and `−λ_a P a` to
    /// `grad` there.
    pub(crate) fn add_to(
        &self,
        normal: &mut DMatrix<f64>,
        grad: &mut DVector<f64>,
        offset: usize,
        a: &[f64],
    ) {
        let l = self.lambda;
        for (k, ak) in a.iter().enumerate() {
            normal[(offset + k, offset + k)] += l;
            grad[offset + k] -= l * ak;
        }
        if let Some((d, c)) = &self.depth {
            let p: f64 = d.iter().zip(a).map(|(d, a)| d * a).sum();
            for (k, dk) in d.iter().enumerate() {
                for (m, dm) in d.iter().enumerate() {
                    normal[(offset + k, offset + m)] += l * c * dk * dm;
                }
                grad[offset + k] -= l * c * dk * p;
            }
        }
    }
}

impl BilinearModel {
    /// The model with its depth mode ([`Self::depth_mode`]) filled in.
    pub(crate) fn with_depth_mode(mut self) -> Self {
        self.depth = self.depth_mode();
        self
    }

    /// The unit depth mode `d̂` of the module docs, or `None` when the
    /// identity modes cannot deepen the face at all.
    fn depth_mode(&self) -> Option<Vec<f64>> {
        let (r, s3) = (self.rank, 3 * self.row_count());
        let k3 = 3 * LANDMARK_COUNT;
        let mean = &self.mean[..k3];
        let zbar =
            (0..LANDMARK_COUNT).map(|j| mean[3 * j + 2]).sum::<f64>() / LANDMARK_COUNT as f64;
        // δ in units of 1 % of each row's depth from the centroid.
        let delta: Vec<f64> = (0..k3)
            .map(|o| {
                if o % 3 == 2 {
                    0.01 * (mean[o] - zbar)
                } else {
                    0.0
                }
            })
            .collect();
        let h = DMatrix::from_fn(r, k3, |k, o| self.h0[k * s3 + o]);
        let gram = &h * h.transpose();
        let rhs = &h * DVector::from_column_slice(&delta);
        let d = gram.cholesky()?.solve(&rhs);
        let norm = d.norm();
        (norm > 0.0 && norm.is_finite()).then(|| d.iter().map(|x| x / norm).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The prior's gradient and normal block are those of its energy: at
    /// `a`, `−½ ∂E/∂a = −λ P a` and `½ ∂²E/∂a² = λ P`, checked by central
    /// differences, with a depth variance factor below and above 1.
    #[test]
    fn the_normal_block_and_gradient_are_the_energys_derivatives() {
        use template::synthetic::{SyntheticSpec, generate};
        let db = generate(&SyntheticSpec::new(10, 4, 5).with_vertices(300));
        let model = BilinearModel::from_template(&db, &crate::BasisOptions::default());
        let r = model.rank;
        let a: Vec<f64> = (0..r).map(|k| 0.2 - 0.05 * k as f64).collect();
        for g in [0.5, 4.0] {
            let prior = IdentityPrior::new(&model, 3.0, g);
            assert!(prior.depth.is_some(), "no depth mode");
            let mut normal = DMatrix::zeros(r + 1, r + 1);
            let mut grad = DVector::zeros(r + 1);
            prior.add_to(&mut normal, &mut grad, 1, &a);
            let h = 1e-5;
            for k in 0..r {
                let at = |t: f64| {
                    let mut b = a.clone();
                    b[k] += t;
                    prior.energy(&b)
                };
                let de = (at(h) - at(-h)) / (2.0 * h);
                assert!((grad[1 + k] + 0.5 * de).abs() < 1e-6, "g {g}, k {k}");
                let d2 = (at(h) - 2.0 * at(0.0) + at(-h)) / (h * h);
                assert!(
                    (normal[(1 + k, 1 + k)] - 0.5 * d2).abs() < 1e-3,
                    "g {g}, k {k}"
                );
            }
        }
    }

    /// Along the depth mode the prior costs `1/g` of what it costs across it.
    #[test]
    fn the_depth_mode_costs_one_over_g() {
        use template::synthetic::{SyntheticSpec, generate};
        let db = generate(&SyntheticSpec::new(10, 4, 5).with_vertices(300));
        let model = BilinearModel::from_template(&db, &crate::BasisOptions::default());
        let d = model.depth.clone().unwrap();
        let prior = IdentityPrior::new(&model, 2.0, 4.0);
        assert!((prior.energy(&d) - 2.0 / 4.0).abs() < 1e-12);
        let flat = IdentityPrior::new(&model, 2.0, 1.0);
        assert!((flat.energy(&d) - 2.0).abs() < 1e-12);
    }
}
