//! Pre-shapes (Eq. 6): centred, unit Frobenius norm.

use crate::{KendallError, Point};

/// A pre-shape: k points in R^M with centroid 0 and Frobenius norm 1.
#[derive(Debug, Clone, PartialEq)]
pub struct PreShape<const M: usize> {
    points: Vec<Point<M>>,
}

/// A planar pre-shape.
pub type PreShape2 = PreShape<2>;
/// A spatial pre-shape.
pub type PreShape3 = PreShape<3>;

impl<const M: usize> PreShape<M> {
    /// Z = (X − centroid) / ‖X − centroid‖_F.
    ///
    /// # Errors
    /// [`KendallError::TooFewPoints`] below 2 points, [`KendallError::NonFinite`],
    /// [`KendallError::ZeroSize`] when all points coincide.
    pub fn try_new(points: &[Point<M>]) -> Result<Self, KendallError> {
        if points.len() < 2 {
            return Err(KendallError::TooFewPoints { needed: 2, got: points.len() });
        }
        if let Some(index) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(KendallError::NonFinite { index });
        }
        let centroid = points.iter().sum::<Point<M>>() / points.len() as f64;
        let centred: Vec<Point<M>> = points.iter().map(|p| p - centroid).collect();
        let norm = centred.iter().map(|p| p.norm_squared()).sum::<f64>().sqrt();
        let scale = centroid.amax().max(1.0);
        if !(norm > 1e-12 * scale) {
            return Err(KendallError::ZeroSize);
        }
        Ok(Self { points: centred.into_iter().map(|p| p / norm).collect() })
    }

    /// The points of the pre-shape.
    #[must_use]
    pub fn points(&self) -> &[Point<M>] {
        &self.points
    }

    /// Number of points k.
    #[must_use]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a pre-shape has at least two points.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}
