//! Pre-shapes (Eq. 6): centred, unit Frobenius norm.

use crate::{KendallError, Point};

/// Relative size below which a configuration counts as a single point.
///
/// The spread is measured in units of the largest absolute coordinate: below
/// about 1e-12 of it the centred coordinates are dominated by rounding, so the
/// "shape" would be noise.
const ZERO_SIZE_RELATIVE: f64 = 1e-12;

/// A pre-shape: k ≥ 2 points in R^M (M = 2 or 3) with centroid 0 and Frobenius norm 1.
///
/// For a configuration X (k×M, one point per row), Eq. 6 of the paper gives
///
/// ```text
/// Z = (X − 1ₖ x̄ᵀ) / s(X),   x̄ = (1/k) Σⱼ xⱼ,   s(X) = (Σⱼ ‖xⱼ − x̄‖²)^½ .
/// ```
///
/// Z removes translation and scale; what is left of the configuration's pose is a
/// rotation, which the distance ([`crate::distance()`]) quotients out. The points
/// keep their order: `points()[j]` comes from input point `j`.
///
/// Only M = 2 and M = 3 are supported; any other M is rejected at compile time:
///
/// ```compile_fail
/// let _ = kendall_core::PreShape::<4>::try_new(&[]);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PreShape<const M: usize> {
    points: Vec<Point<M>>,
}

/// A planar pre-shape.
pub type PreShape2 = PreShape<2>;
/// A spatial pre-shape.
pub type PreShape3 = PreShape<3>;

impl<const M: usize> PreShape<M> {
    /// Evaluated by every constructor: a post-monomorphisation error for M ∉ {2, 3}.
    const SUPPORTED_DIMENSION: () =
        assert!(M == 2 || M == 3, "kendall-core supports M = 2 and M = 3");

    /// The fewest points a pre-shape can have.
    pub const MIN_POINTS: usize = 2;

    /// The pre-shape of a configuration: Z = (X − x̄) / ‖X − x̄‖_F (Eq. 6).
    ///
    /// The computation is carried out in units of the largest absolute
    /// coordinate, so neither huge (1e300) nor tiny (1e-300) coordinates overflow
    /// or underflow, and the centring is done twice to remove the rounding of the
    /// first centroid.
    ///
    /// # Errors
    /// - [`KendallError::TooFewPoints`] below [`Self::MIN_POINTS`] points;
    /// - [`KendallError::NonFinite`] for a NaN or infinite coordinate (the first such point);
    /// - [`KendallError::ZeroSize`] when all points coincide (spread below 1e-12 of
    ///   the largest absolute coordinate).
    pub fn try_new(points: &[Point<M>]) -> Result<Self, KendallError> {
        let () = Self::SUPPORTED_DIMENSION;
        let k = points.len();
        if k < Self::MIN_POINTS {
            return Err(KendallError::TooFewPoints {
                needed: Self::MIN_POINTS,
                got: k,
            });
        }
        if let Some(index) = points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(KendallError::NonFinite { index });
        }
        let unit = points.iter().map(|p| p.amax()).fold(0.0_f64, f64::max);
        if unit == 0.0 {
            return Err(KendallError::ZeroSize);
        }
        let mut centred: Vec<Point<M>> = points.iter().map(|p| p / unit).collect();
        for _ in 0..2 {
            let centroid = centred.iter().sum::<Point<M>>() / k as f64;
            centred.iter_mut().for_each(|p| *p -= centroid);
        }
        let norm = frobenius_norm(&centred);
        // The coordinates are finite and at most 1 here, so norm is finite too.
        if norm <= ZERO_SIZE_RELATIVE {
            return Err(KendallError::ZeroSize);
        }
        centred.iter_mut().for_each(|p| *p /= norm);
        Ok(Self { points: centred })
    }

    /// [`Self::try_new`] for configurations known to be valid.
    ///
    /// # Panics
    /// When [`Self::try_new`] fails: fewer than two points, a non-finite
    /// coordinate, or a configuration of zero size.
    #[must_use]
    pub fn new(points: &[Point<M>]) -> Self {
        match Self::try_new(points) {
            Ok(z) => z,
            Err(e) => panic!("PreShape::new: {e}"),
        }
    }

    /// A pre-shape from points that are already centred (a linear combination of
    /// pre-shapes, a rotated pre-shape): only the norm is restored to 1, which
    /// removes the rounding drift of the computation that made them.
    pub(crate) fn from_centred(mut points: Vec<Point<M>>) -> Self {
        let norm = frobenius_norm(&points);
        if norm > 0.0 {
            points.iter_mut().for_each(|p| *p /= norm);
        }
        Self { points }
    }

    /// A pre-shape from points that are centred and of unit norm already.
    pub(crate) fn from_unit(points: Vec<Point<M>>) -> Self {
        debug_assert!((frobenius_norm(&points) - 1.0).abs() < 1e-9);
        Self { points }
    }

    /// The points zⱼ of the pre-shape, in input order.
    #[must_use]
    pub fn points(&self) -> &[Point<M>] {
        &self.points
    }

    /// The points, consuming the pre-shape.
    #[must_use]
    pub fn into_points(self) -> Vec<Point<M>> {
        self.points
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

    /// The Frobenius inner product ⟨Z_a, Z_b⟩ = Σⱼ z_a,j · z_b,j (no alignment).
    ///
    /// This is cos of the great-circle angle on the pre-shape sphere; the shape
    /// distance is the arc after the optimal rotation ([`crate::distance()`]).
    ///
    /// # Panics
    /// When the point counts differ.
    #[must_use]
    pub fn dot(&self, other: &Self) -> f64 {
        assert_eq!(
            self.len(),
            other.len(),
            "PreShape::dot: point counts differ"
        );
        self.points
            .iter()
            .zip(&other.points)
            .map(|(a, b)| a.dot(b))
            .sum()
    }

    /// This pre-shape rotated onto `target`: Z·R with R = [`crate::optimal_rotation`]`(target, self)`.
    ///
    /// The result is the representative of this shape closest to `target` on the
    /// pre-shape sphere; its points keep their order.
    ///
    /// # Panics
    /// When the point counts differ; see [`Self::try_aligned_to`].
    #[must_use]
    pub fn aligned_to(&self, target: &Self) -> Self {
        match self.try_aligned_to(target) {
            Ok(z) => z,
            Err(e) => panic!("PreShape::aligned_to: {e}"),
        }
    }

    /// [`Self::aligned_to`] that reports mismatched point counts as an error.
    ///
    /// # Errors
    /// [`KendallError::PointCountMismatch`].
    pub fn try_aligned_to(&self, target: &Self) -> Result<Self, KendallError> {
        let r = crate::try_optimal_rotation(target, self)?;
        Ok(Self::from_centred(crate::rotation::apply(&self.points, &r)))
    }
}

/// ‖X‖_F = (Σⱼ ‖xⱼ‖²)^½.
pub(crate) fn frobenius_norm<const M: usize>(points: &[Point<M>]) -> f64 {
    points.iter().map(|p| p.norm_squared()).sum::<f64>().sqrt()
}
