//! Tangent vectors, and the log and exp maps of the pre-shape sphere (horizontal part).
//!
//! The pre-shape sphere S is the unit sphere of centred k×M configurations. At a
//! pre-shape Z its tangent space is T_Z S = {V : Σⱼ vⱼ = 0, ⟨V, Z⟩ = 0}. Rotating Z
//! moves it along its orbit; the tangents of the orbit are the *vertical* vectors
//! V = (ω × zⱼ)ⱼ (3D, ω ∈ R³) or V = ω·(−z_y, zₓ)ⱼ (2D, ω ∈ R). Their orthogonal
//! complement, the *horizontal* space, is
//!
//! ```text
//! H_Z = {V ∈ T_Z S : Σⱼ zⱼ × vⱼ = 0}        (zero "angular momentum")
//! ```
//!
//! (in 2D × is the scalar cross product zₓv_y − z_y vₓ). Horizontal vectors are
//! the tangent vectors of shape space: moving along them changes the shape, not
//! only the pose. [`log`] returns a horizontal vector; [`exp`] of a horizontal
//! vector traces the horizontal geodesic, i.e. the shape-space geodesic of
//! [`crate::geodesic()`].

use crate::error::check_counts;
use crate::numeric::{chord_to_angle, sinc};
use crate::preshape::frobenius_norm;
use crate::rotation::{apply, rotation_of};
use crate::{KendallError, Point, PreShape};

/// A tangent vector: one velocity vⱼ ∈ R^M per point of a configuration.
///
/// It does not remember its base point; [`log`], [`exp`] and [`horizontal_part`]
/// take the base pre-shape explicitly.
#[derive(Debug, Clone, PartialEq)]
pub struct Tangent<const M: usize> {
    vectors: Vec<Point<M>>,
}

impl<const M: usize> Tangent<M> {
    /// A tangent vector from per-point velocities.
    ///
    /// # Errors
    /// [`KendallError::NonFinite`] for a NaN or infinite component.
    pub fn try_new(vectors: Vec<Point<M>>) -> Result<Self, KendallError> {
        match vectors
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            Some(index) => Err(KendallError::NonFinite { index }),
            None => Ok(Self { vectors }),
        }
    }

    /// [`Self::try_new`] for velocities known to be finite.
    ///
    /// # Panics
    /// When a component is NaN or infinite.
    #[must_use]
    pub fn new(vectors: Vec<Point<M>>) -> Self {
        match Self::try_new(vectors) {
            Ok(v) => v,
            Err(e) => panic!("Tangent::new: {e}"),
        }
    }

    /// The zero vector for k points.
    #[must_use]
    pub fn zero(k: usize) -> Self {
        Self {
            vectors: vec![Point::<M>::zeros(); k],
        }
    }

    /// The per-point velocities vⱼ.
    #[must_use]
    pub fn vectors(&self) -> &[Point<M>] {
        &self.vectors
    }

    /// The velocities, consuming the vector.
    #[must_use]
    pub fn into_vectors(self) -> Vec<Point<M>> {
        self.vectors
    }

    /// Number of points k.
    #[must_use]
    pub fn len(&self) -> usize {
        self.vectors.len()
    }

    /// True for a vector of zero points.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.vectors.is_empty()
    }

    /// The Frobenius norm ‖V‖ = (Σⱼ ‖vⱼ‖²)^½; for [`log`]`(a, b)` it is ρ(a, b).
    #[must_use]
    pub fn norm(&self) -> f64 {
        frobenius_norm(&self.vectors)
    }

    /// s·V.
    #[must_use]
    pub fn scaled(&self, s: f64) -> Self {
        Self {
            vectors: self.vectors.iter().map(|v| v * s).collect(),
        }
    }
}

/// The log map: the horizontal tangent vector at a pointing to the shape of b.
///
/// With b* = Z_b·R* aligned to a and θ = ρ(a, b):
///
/// ```text
/// log_a(b) = θ · W / ‖W‖ ,   W = Z_b* − ⟨Z_a, Z_b*⟩·Z_a   (0 when W = 0) .
/// ```
///
/// W is tangent to the pre-shape sphere at a, and horizontal because the optimal
/// alignment makes Z_aᵀZ_b* symmetric, i.e. Σⱼ a_j × b*_j = 0. So
/// ‖log_a(b)‖ = ρ(a, b), and [`exp`]`(a, log_a(b))` is b aligned to a.
///
/// # Panics
/// When the point counts differ; see [`try_log`].
#[must_use]
pub fn log<const M: usize>(a: &PreShape<M>, b: &PreShape<M>) -> Tangent<M> {
    match try_log(a, b) {
        Ok(v) => v,
        Err(e) => panic!("log: {e}"),
    }
}

/// [`log`] that reports mismatched point counts as an error.
///
/// # Errors
/// [`KendallError::PointCountMismatch`].
pub fn try_log<const M: usize>(
    a: &PreShape<M>,
    b: &PreShape<M>,
) -> Result<Tangent<M>, KendallError> {
    check_counts(a.len(), b.len())?;
    let za = a.points();
    let r = rotation_of(za, b.points());
    let mut w = apply(b.points(), &r);
    let chord = za
        .iter()
        .zip(&w)
        .map(|(p, q)| (p - q).norm_squared())
        .sum::<f64>()
        .sqrt();
    let theta = chord_to_angle(chord);
    let cos = za.iter().zip(&w).map(|(p, q)| p.dot(q)).sum::<f64>();
    for (wj, aj) in w.iter_mut().zip(za) {
        *wj -= aj * cos;
    }
    let n = frobenius_norm(&w);
    let factor = if n > 0.0 && theta > 0.0 {
        theta / n
    } else {
        0.0
    };
    w.iter_mut().for_each(|wj| *wj *= factor);
    Ok(Tangent { vectors: w })
}

/// The exp map of the pre-shape sphere at a.
///
/// v is first projected onto the tangent space T_a S (centred, then its
/// component along Z_a removed), which makes the map total and removes rounding
/// drift; then, with n = ‖v‖,
///
/// ```text
/// exp_a(v) = cos(n)·Z_a + sinc(n)·v .
/// ```
///
/// For horizontal v (such as [`log`] returns) t ↦ exp_a(t·v) is the shape-space
/// geodesic of [`crate::geodesic()`]; for other v it also rotates the pose (use
/// [`horizontal_part`] to drop that).
///
/// # Panics
/// When the point counts differ; see [`try_exp`].
#[must_use]
pub fn exp<const M: usize>(a: &PreShape<M>, v: &Tangent<M>) -> PreShape<M> {
    match try_exp(a, v) {
        Ok(z) => z,
        Err(e) => panic!("exp: {e}"),
    }
}

/// [`exp`] that reports mismatched point counts as an error.
///
/// # Errors
/// [`KendallError::PointCountMismatch`].
pub fn try_exp<const M: usize>(
    a: &PreShape<M>,
    v: &Tangent<M>,
) -> Result<PreShape<M>, KendallError> {
    check_counts(a.len(), v.len())?;
    let za = a.points();
    let v = project_to_sphere_tangent(za, v.vectors());
    let n = frobenius_norm(&v);
    let (ca, cv) = (n.cos(), sinc(n));
    Ok(PreShape::from_centred(
        za.iter().zip(&v).map(|(p, q)| p * ca + q * cv).collect(),
    ))
}

/// The horizontal part of v at a: v projected onto T_a S and then with its
/// vertical (rotational) component removed.
///
/// The vertical component is the rigid rotation velocity that best explains v:
/// ω = argmin ‖v − (ω × aⱼ)ⱼ‖, i.e. ω = (tr S·I − S)⁺ Σⱼ aⱼ × vⱼ with
/// S = Σⱼ aⱼaⱼᵀ (the inertia tensor; pseudo-inverse for collinear points, whose
/// spin about their own line is no motion at all). In 2D, ω = Σⱼ aⱼ × vⱼ / ‖Z_a‖².
/// The result satisfies Σⱼ aⱼ × hⱼ = 0.
///
/// # Panics
/// When the point counts differ; see [`try_horizontal_part`].
#[must_use]
pub fn horizontal_part<const M: usize>(a: &PreShape<M>, v: &Tangent<M>) -> Tangent<M> {
    match try_horizontal_part(a, v) {
        Ok(h) => h,
        Err(e) => panic!("horizontal_part: {e}"),
    }
}

/// [`horizontal_part`] that reports mismatched point counts as an error.
///
/// # Errors
/// [`KendallError::PointCountMismatch`].
pub fn try_horizontal_part<const M: usize>(
    a: &PreShape<M>,
    v: &Tangent<M>,
) -> Result<Tangent<M>, KendallError> {
    check_counts(a.len(), v.len())?;
    let za = a.points();
    let mut h = project_to_sphere_tangent(za, v.vectors());
    if M == 2 {
        let (norm2, cross) = za.iter().zip(&h).fold((0.0, 0.0), |(n, c), (p, q)| {
            (n + p.norm_squared(), c + p[0] * q[1] - p[1] * q[0])
        });
        let omega = cross / norm2;
        for (hj, p) in h.iter_mut().zip(za) {
            hj[0] += omega * p[1];
            hj[1] -= omega * p[0];
        }
    } else {
        let a3: Vec<nalgebra::Vector3<f64>> = za
            .iter()
            .map(|p| nalgebra::Vector3::new(p[0], p[1], p[2]))
            .collect();
        let mut momentum = nalgebra::Vector3::zeros();
        let mut s = nalgebra::Matrix3::zeros();
        for (p, q) in a3.iter().zip(&h) {
            momentum += p.cross(&nalgebra::Vector3::new(q[0], q[1], q[2]));
            s += p * p.transpose();
        }
        let inertia = nalgebra::Matrix3::identity() * s.trace() - s;
        // The inertia tensor of a pre-shape has trace 2; 1e-12 separates a true
        // zero eigenvalue (collinear points) from a small one.
        let omega = inertia
            .pseudo_inverse(1e-12)
            .map_or_else(|_| nalgebra::Vector3::zeros(), |inv| inv * momentum);
        for (hj, p) in h.iter_mut().zip(&a3) {
            let vertical = omega.cross(p);
            for i in 0..3 {
                hj[i] -= vertical[i];
            }
        }
    }
    Ok(Tangent { vectors: h })
}

/// v centred and with its component along Z_a removed (Z_a centred, unit norm).
fn project_to_sphere_tangent<const M: usize>(za: &[Point<M>], v: &[Point<M>]) -> Vec<Point<M>> {
    let k = v.len().max(1) as f64;
    let mean = v.iter().sum::<Point<M>>() / k;
    let mut out: Vec<Point<M>> = v.iter().map(|q| q - mean).collect();
    let along = za.iter().zip(&out).map(|(p, q)| p.dot(q)).sum::<f64>();
    for (o, p) in out.iter_mut().zip(za) {
        *o -= p * along;
    }
    out
}
